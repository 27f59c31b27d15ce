//! The compile pipeline as the CLI runs it, and the commands that only compile.

use std::io::IsTerminal;
use std::path::Path;

use bg_causality::CausalModel;
use bg_codegen::EquationSystem;
use bg_lang::diag::{self, Diagnostic};
use bg_lang::ir::{FlatModel, SourceMap};

use crate::{EXIT_IO, EXIT_MODEL, EXIT_OK, EXIT_USAGE};

/// Print diagnostics to stderr (with colour on a terminal).
pub fn report(sources: &SourceMap, diags: &[Diagnostic]) {
    let color = std::io::stderr().is_terminal();
    eprint!("{}", diag::render_with(sources, diags, color));
}

/// A failed stage: the diagnostics are already printed; carry the exit code.
pub struct Failed(pub u8);

pub fn load(path: &Path) -> Result<FlatModel, Failed> {
    match bg_lang::load_file(path) {
        Ok((model, warnings)) => {
            if !warnings.is_empty() {
                report(&model.sources, &warnings);
            }
            Ok(model)
        }
        Err((sources, diags)) => {
            report(&sources, &diags);
            Err(Failed(EXIT_MODEL))
        }
    }
}

/// Parse `NAME=VALUE` overrides (SI values) and apply them to the flat model.
pub fn apply_sets(model: &mut FlatModel, sets: &[String]) -> Result<Vec<(String, f64)>, Failed> {
    let mut applied = Vec::new();
    for s in sets {
        let Some((name, value)) = s.split_once('=') else {
            eprintln!("error: `--set {s}` should be NAME=VALUE, for example `--set beta=1.2e9`");
            return Err(Failed(EXIT_USAGE));
        };
        let (name, value) = (name.trim(), value.trim());
        let v: f64 = match value.parse() {
            Ok(v) => v,
            Err(_) => {
                eprintln!(
                    "error: `--set {name}={value}`: `{value}` is not a number (values are SI, e.g. 1.2e9)"
                );
                return Err(Failed(EXIT_USAGE));
            }
        };
        if let Err(msg) = bg_lang::set_param(model, name, v) {
            eprintln!("error: `--set {name}={value}`: {msg}");
            return Err(Failed(EXIT_USAGE));
        }
        applied.push((name.to_string(), v));
    }
    Ok(applied)
}

pub fn causality(model: &FlatModel) -> Result<CausalModel, Failed> {
    match bg_causality::assign(model) {
        Ok(c) => {
            if !c.warnings.is_empty() {
                report(&model.sources, &c.warnings);
            }
            Ok(c)
        }
        Err(diags) => {
            report(&model.sources, &diags);
            Err(Failed(EXIT_MODEL))
        }
    }
}

pub fn equations(model: &FlatModel, causal: &CausalModel) -> Result<EquationSystem, Failed> {
    bg_codegen::derive(model, causal).map_err(|diags| {
        report(&model.sources, &diags);
        Failed(EXIT_MODEL)
    })
}

/// Load, apply overrides, assign causality and derive: the whole front half.
pub fn compile(path: &Path, sets: &[String]) -> Result<(FlatModel, EquationSystem), Failed> {
    let mut model = load(path)?;
    apply_sets(&mut model, sets)?;
    let causal = causality(&model)?;
    let sys = equations(&model, &causal)?;
    Ok((model, sys))
}

fn code(r: Result<u8, Failed>) -> u8 {
    match r {
        Ok(c) => c,
        Err(Failed(c)) => c,
    }
}

/// Create the folder a results file goes into (`bgc run -o`, `--plot`,
/// `bgc plot -o`), so that commands write where asked on a fresh clone.
pub fn create_parent_dir(path: &Path) -> Result<(), Failed> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: cannot create the folder {}: {e}", dir.display());
            return Err(Failed(EXIT_IO));
        }
    }
    Ok(())
}

/// Write `text` to `path` atomically, or to stdout when `path` is `None`.
pub fn write_out(path: Option<&Path>, text: &str) -> Result<(), Failed> {
    match path {
        None => {
            print!("{text}");
            Ok(())
        }
        Some(p) => bg_runtime::output::write_atomic(p, text.as_bytes()).map_err(|e| {
            eprintln!("error: cannot write {}: {e}", p.display());
            Failed(EXIT_IO)
        }),
    }
}

pub fn cmd_check(path: &Path) -> u8 {
    use bg_lang::names::counted;
    match bg_lang::check_file(path) {
        Ok(s) => {
            if !s.warnings.is_empty() {
                report(&s.sources, &s.warnings);
            }
            let mut states = format!(
                "{} and signal states",
                counted(s.states_hint, "storage element", "storage elements")
            );
            if s.kind == "model" {
                // a model also gets its causality checked
                if let Ok((model, _)) = bg_lang::load_file(path) {
                    let causal = match causality(&model) {
                        Ok(c) => c,
                        Err(Failed(c)) => return c,
                    };
                    // parameter validation and derivation problems too
                    if let Err(Failed(c)) = equations(&model, &causal) {
                        return c;
                    }
                    let integral = causal.integral_states().count();
                    let derivative = causal.derivative_storage().count();
                    let signal = model
                        .signals
                        .iter()
                        .filter(|s| matches!(s.kind, bg_lang::ir::SignalKind::State { .. }))
                        .count();
                    states = format!(
                        "{}, {} in derivative causality",
                        counted(integral + signal, "state", "states"),
                        counted(derivative, "storage element", "storage elements")
                    );
                }
            }
            println!(
                "{}: ok ({}; {}, {}, {}, {}, {states})",
                path.display(),
                s.kind,
                counted(s.components, "component", "components"),
                counted(s.elements, "element", "elements"),
                counted(s.junctions, "junction", "junctions"),
                counted(s.bonds, "bond", "bonds"),
            );
            EXIT_OK
        }
        Err((sources, diags)) => {
            report(&sources, &diags);
            EXIT_MODEL
        }
    }
}

pub fn cmd_fmt(path: &Path, check: bool) -> u8 {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read {}: {e}", path.display());
            return EXIT_MODEL;
        }
    };
    match bg_lang::format_source(&text) {
        Ok(formatted) => {
            if check {
                if formatted == text {
                    EXIT_OK
                } else {
                    eprintln!(
                        "{}: not formatted (run `bgc fmt {}`)",
                        path.display(),
                        path.display()
                    );
                    EXIT_MODEL
                }
            } else if formatted != text {
                code(write_out(Some(path), &formatted).map(|_| EXIT_OK))
            } else {
                EXIT_OK
            }
        }
        Err(diags) => {
            let mut sources = SourceMap::default();
            sources.add(path.to_path_buf(), text);
            report(&sources, &diags);
            EXIT_MODEL
        }
    }
}

pub fn cmd_causality(path: &Path, explain: bool, json: bool) -> u8 {
    code((|| {
        let model = load(path)?;
        let causal = causality(&model)?;
        if json {
            let v = bg_causality::to_json(&model, &causal);
            println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        } else {
            print!("{}", bg_causality::table(&model, &causal));
            if explain {
                println!();
                print!("{}", bg_causality::explain(&model, &causal));
            }
        }
        Ok(EXIT_OK)
    })())
}

pub fn cmd_dot(path: &Path, output: Option<&Path>, with_causality: bool) -> u8 {
    code((|| {
        let model = load(path)?;
        let causal = if with_causality {
            Some(causality(&model)?)
        } else {
            None
        };
        let dot = bg_causality::to_dot(&model, causal.as_ref());
        write_out(output, &dot)?;
        Ok(EXIT_OK)
    })())
}

pub fn cmd_equations(path: &Path, latex: bool, sets: &[String]) -> u8 {
    code((|| {
        let (_, sys) = compile(path, sets)?;
        let text = if latex {
            bg_codegen::print::equations_latex(&sys)
        } else {
            bg_codegen::print::equations_text(&sys)
        };
        print!("{text}");
        Ok(EXIT_OK)
    })())
}

pub fn cmd_compile(path: &Path, output: Option<&Path>) -> u8 {
    code((|| {
        let (_, sys) = compile(path, &[])?;
        let opts = bg_codegen::rust::EmitOptions {
            source: Some(path.display().to_string()),
            ..Default::default()
        };
        let text = bg_codegen::rust::emit(&sys, &opts);
        write_out(output, &text)?;
        Ok(EXIT_OK)
    })())
}
