//! Golden files of the derived equations (and, once emitted, the generated
//! Rust) for every runnable model in `models/`. A difference fails the test;
//! re-bless deliberately with `BLESS=1 cargo test --test golden`.

use std::path::{Path, PathBuf};

fn runnable_models() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    // tests/models: models that exercise the compiler rather than the paper
    for dir in ["models/scenarios", "models/characteristics", "tests/models"] {
        let mut v: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("bg"))
            .collect();
        v.sort();
        out.extend(v);
    }
    out
}

fn system(path: &Path) -> bg_codegen::EquationSystem {
    let (model, _) = bg_lang::load_file(path)
        .unwrap_or_else(|(s, d)| panic!("{}", bg_lang::diag::render(&s, &d)));
    let causal = bg_causality::assign(&model)
        .unwrap_or_else(|d| panic!("{}", bg_lang::diag::render(&model.sources, &d)));
    bg_codegen::derive(&model, &causal)
        .unwrap_or_else(|d| panic!("{}", bg_lang::diag::render(&model.sources, &d)))
}

/// Compare `actual` with the golden file, or write it when `BLESS=1`.
fn check_golden(golden: &Path, actual: &str, failures: &mut Vec<String>) {
    let bless = std::env::var("BLESS").is_ok_and(|v| v == "1");
    if bless {
        std::fs::write(golden, actual).unwrap();
        return;
    }
    match std::fs::read_to_string(golden) {
        Ok(expected) if expected == actual => {}
        Ok(expected) => {
            let line = expected
                .lines()
                .zip(actual.lines())
                .position(|(a, b)| a != b)
                .map_or(
                    expected.lines().count().min(actual.lines().count()) + 1,
                    |i| i + 1,
                );
            failures.push(format!(
                "{}: differs from the output at line {line}:\n  golden: {}\n  actual: {}\n(re-bless with BLESS=1 if the change is intended)",
                golden.display(),
                expected.lines().nth(line - 1).unwrap_or("<end>"),
                actual.lines().nth(line - 1).unwrap_or("<end>"),
            ));
        }
        Err(_) => failures.push(format!(
            "{}: missing golden file (create it with BLESS=1)",
            golden.display()
        )),
    }
}

#[test]
fn equations_match_golden_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut failures = Vec::new();
    for m in runnable_models() {
        let sys = system(&m);
        let stem = m.file_stem().unwrap().to_str().unwrap();
        let text = bg_codegen::print::equations_text(&sys);
        check_golden(
            &root.join(format!("tests/golden/{stem}.eqs")),
            &text,
            &mut failures,
        );
        let rel = m.strip_prefix(root).unwrap_or(&m).display().to_string();
        let code = bg_codegen::rust::emit(
            &sys,
            &bg_codegen::rust::EmitOptions {
                source: Some(rel),
                ..Default::default()
            },
        );
        check_golden(
            &root.join(format!("tests/golden/{stem}.rs")),
            &code,
            &mut failures,
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn derivation_is_deterministic() {
    for m in runnable_models() {
        let a = bg_codegen::print::equations_text(&system(&m));
        let b = bg_codegen::print::equations_text(&system(&m));
        assert_eq!(a, b, "{}", m.display());
    }
}
