// Golden tests for the diagnostics of every compile stage.
//
// Every `tests/diagnostics/NAME.bg` is elaborated and, when that succeeds,
// taken through causality assignment and derivation (which starts with the
// parameter validation of `bg_codegen::validate`); its rendered diagnostics
// (plain `bg_lang::diag::render`, paths relative to the repository root:
// warnings of the front end, then the first failing stage's errors) are
// compared with `tests/diagnostics/NAME.stderr`. Files in subfolders are
// helpers (imported by the tests), not tests themselves.
//
// Run with `BLESS=1` to (re)write the golden files; a mismatch never
// rewrites them by itself.

use std::path::{Path, PathBuf};

use bg_testkit::golden::Golden;

fn render_case(rel: &Path) -> String {
    let (model, mut diags) = match bg_lang::load_file(rel) {
        Ok(loaded) => loaded,
        Err((sources, diags)) => return bg_lang::diag::render(&sources, &diags),
    };
    match bg_causality::assign(&model) {
        Err(d) => diags.extend(d),
        Ok(causal) => {
            diags.extend(causal.warnings.iter().cloned());
            if let Err(d) = bg_codegen::derive(&model, &causal) {
                diags.extend(d);
            }
        }
    }
    bg_lang::diag::render(&model.sources, &diags)
}

/// A short line diff: the first lines that differ, with context.
fn diff(expected: &str, actual: &str) -> String {
    let e: Vec<&str> = expected.lines().collect();
    let a: Vec<&str> = actual.lines().collect();
    let mut out = String::new();
    let n = e.len().max(a.len());
    let mut shown = 0;
    for i in 0..n {
        let (x, y) = (e.get(i), a.get(i));
        if x != y {
            if let Some(x) = x {
                out.push_str(&format!("{:4} - {x}\n", i + 1));
            }
            if let Some(y) = y {
                out.push_str(&format!("{:4} + {y}\n", i + 1));
            }
            shown += 1;
            if shown >= 12 {
                out.push_str("     ...\n");
                break;
            }
        }
    }
    out
}

#[test]
fn diagnostics_golden() {
    let root = bg_testkit::repo_root();
    std::env::set_current_dir(&root).expect("cd to the repository root");
    let dir = Path::new("tests/diagnostics");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("read tests/diagnostics")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "bg"))
        .collect();
    cases.sort();
    assert!(!cases.is_empty(), "no cases in tests/diagnostics");
    let mut failures = Vec::new();
    for case in &cases {
        let actual = render_case(case);
        let golden = case.with_extension("stderr");
        if actual.trim().is_empty() {
            failures.push(format!("{}: produced no diagnostics", case.display()));
            continue;
        }
        match bg_testkit::golden::check(&golden, &actual) {
            Golden::Same | Golden::Blessed => {}
            Golden::Differs(expected) => failures.push(format!(
                "{}: diagnostics differ from {} (- expected, + actual):\n{}",
                case.display(),
                golden.display(),
                diff(&expected, &actual)
            )),
            Golden::Missing => failures.push(format!(
                "{}: missing golden file {} (run with BLESS=1 to create it); actual output:\n{actual}",
                case.display(),
                golden.display()
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} diagnostics cases failed:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
