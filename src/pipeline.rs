//! The one pipeline driver: every command runs the compiler's stages through
//! it, as far as the command needs and each stage once, with the
//! diagnostics of each printed as it ends.
//!
//! Stages: elaboration (`bg_lang`, text → [`FlatModel`]), causality
//! (`bg_causality`, → [`CausalModel`]), derivation (`bg_codegen`, →
//! [`EquationSystem`]). Parameter overrides (`--set`) apply to the flat
//! model, before causality.

use std::path::Path;

use bg_causality::CausalModel;
use bg_codegen::EquationSystem;
use bg_lang::ir::FlatModel;
use bg_lang::CheckSummary;

use crate::output::report;
use crate::{Failed, EXIT_MODEL, EXIT_USAGE};

/// How far a command runs the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    /// The flat model only (`bgc dot --no-causality`, `bgc plot --model`).
    Elaborated,
    /// And its causal analysis (`bgc causality`, `bgc dot`).
    Causality,
    /// And the derived equations (`bgc equations`, `compile`, `run`, ...).
    Equations,
}

/// A model on its way through the pipeline: each stage's result, once run.
pub struct Compilation {
    pub model: FlatModel,
    pub causal: Option<CausalModel>,
    pub system: Option<EquationSystem>,
}

impl Compilation {
    /// Elaborate a model file (and its imports); its warnings are printed.
    pub fn load(path: &Path) -> Result<Compilation, Failed> {
        match bg_lang::load_file(path) {
            Ok((model, warnings)) => {
                if !warnings.is_empty() {
                    report(&model.sources, &warnings);
                }
                Ok(Compilation::of(model))
            }
            Err((sources, diags)) => {
                report(&sources, &diags);
                Err(Failed(EXIT_MODEL))
            }
        }
    }

    /// A model elaborated already (`bgc check`'s), no stage after it run yet.
    pub fn of(model: FlatModel) -> Compilation {
        Compilation {
            model,
            causal: None,
            system: None,
        }
    }

    /// Run the stages not run yet up to `until`. Warnings are printed; an
    /// error ends the pipeline (printed, exit status 1).
    pub fn until(mut self, until: Stage) -> Result<Compilation, Failed> {
        if until >= Stage::Causality && self.causal.is_none() {
            self.causal = Some(self.run_causality()?);
        }
        if until >= Stage::Equations && self.system.is_none() {
            self.system = Some(self.run_derivation()?);
        }
        Ok(self)
    }

    fn run_causality(&self) -> Result<CausalModel, Failed> {
        match bg_causality::assign(&self.model) {
            Ok(c) => {
                if !c.warnings.is_empty() {
                    report(&self.model.sources, &c.warnings);
                }
                Ok(c)
            }
            Err(diags) => {
                report(&self.model.sources, &diags);
                Err(Failed(EXIT_MODEL))
            }
        }
    }

    fn run_derivation(&self) -> Result<EquationSystem, Failed> {
        bg_codegen::derive(&self.model, self.causal()).map_err(|diags| {
            report(&self.model.sources, &diags);
            Failed(EXIT_MODEL)
        })
    }

    /// The causal analysis; run to [`Stage::Causality`] first.
    pub fn causal(&self) -> &CausalModel {
        self.causal
            .as_ref()
            .expect("the pipeline was run to the causality stage")
    }

    /// The derived equations; run to [`Stage::Equations`] first.
    pub fn system(&self) -> &EquationSystem {
        self.system
            .as_ref()
            .expect("the pipeline was run to the equations stage")
    }

    /// Parse `NAME=VALUE` overrides (SI values) and apply them to the flat
    /// model; before causality, which reads the values.
    pub fn apply_sets(&mut self, sets: &[String]) -> Result<Vec<(String, f64)>, Failed> {
        debug_assert!(self.causal.is_none(), "overrides after causality");
        let mut applied = Vec::new();
        for s in sets {
            let Some((name, value)) = s.split_once('=') else {
                eprintln!(
                    "error: `--set {s}` should be NAME=VALUE, for example `--set beta=1.2e9`"
                );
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
            if let Err(msg) = bg_lang::set_param(&mut self.model, name, v) {
                eprintln!("error: `--set {name}={value}`: {msg}");
                return Err(Failed(EXIT_USAGE));
            }
            applied.push((name.to_string(), v));
        }
        Ok(applied)
    }
}

/// Load `path`, apply the `--set` overrides and run to `until`: the front
/// half of most commands.
pub fn compile(path: &Path, sets: &[String], until: Stage) -> Result<Compilation, Failed> {
    let mut c = Compilation::load(path)?;
    c.apply_sets(sets)?;
    c.until(until)
}

/// `bgc check`: check a model or a library; for a model, go on with the
/// model the check elaborated through causality and derivation (parameter
/// validation and derivation problems are errors too).
pub fn check(path: &Path) -> Result<(CheckSummary, Option<Compilation>), Failed> {
    let mut summary = match bg_lang::check_file(path) {
        Ok(s) => s,
        Err((sources, diags)) => {
            report(&sources, &diags);
            return Err(Failed(EXIT_MODEL));
        }
    };
    if !summary.warnings.is_empty() {
        report(&summary.sources, &summary.warnings);
    }
    let compiled = match summary.model.take() {
        Some(mut model) => {
            model.sources = std::mem::take(&mut summary.sources);
            Some(Compilation::of(model).until(Stage::Equations)?)
        }
        None => None,
    };
    Ok((summary, compiled))
}
