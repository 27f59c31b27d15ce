//! Golden files of the derived equations (and, once emitted, the generated
//! Rust) for every runnable model in `models/`. A difference fails the test;
//! re-bless deliberately with `BLESS=1 cargo test --test golden`.

use std::path::{Path, PathBuf};

use bg_testkit::golden::Golden;
use bg_testkit::system_file as system;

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

/// Compare `actual` with the golden file, or write it when `BLESS=1`.
fn check_golden(golden: &Path, actual: &str, failures: &mut Vec<String>) {
    match bg_testkit::golden::check(golden, actual) {
        Golden::Same | Golden::Blessed => {}
        Golden::Differs(expected) => {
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
        Golden::Missing => failures.push(format!(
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
