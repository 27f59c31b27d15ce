//! Robustness of the whole compile pipeline (issue 8): random well-formed
//! models and mutated (ill-formed) ones, deeply nested expressions and huge
//! files never make the front end, causality, derivation or the direct
//! evaluator panic; every failure is a diagnostic with a place.
//!
//! The generator and mutator are shared with the fuzzers
//! (`bg_testkit::gen`); seeds are fixed, so a failure names a reproducible
//! case.

use bg_lang::diag::Diagnostic;
use bg_testkit::gen::{self, Rng};

/// Errors must have a place (file-level problems excepted) and never be
/// internal errors.
fn check_diags(what: &str, text: &str, diags: &[Diagnostic]) {
    assert!(
        diags.iter().any(|d| d.is_error()),
        "{what}: failed without an error\n{text}"
    );
    for d in diags {
        assert_ne!(
            d.code, "E0999",
            "{what}: internal error {}\n{text}",
            d.message
        );
        if d.is_error() && !matches!(d.code, "E0100" | "E0101") {
            assert!(
                d.span.is_some(),
                "{what}: {} without a span: {}\n{text}",
                d.code,
                d.message
            );
        }
    }
}

/// Text → equations → evaluator; `Ok(true)` when it compiled.
fn pipeline(what: &str, text: &str) -> bool {
    let base = std::path::Path::new("/nonexistent");
    let sys = match bg_testkit::pipeline::try_compile_str("gen.bg", text, Some(base)) {
        Ok(s) => s,
        Err((_, d)) => {
            check_diags(what, text, &d);
            return false;
        }
    };
    use bg_runtime::Model;
    let c = bg_codegen::eval::compile(&sys);
    let n = c.n_states();
    let mut y = vec![0.0; n];
    c.initial_state(&mut y);
    let mut dy = vec![0.0; n];
    let _ = c.rhs(0.0, &y, &mut dy);
    let mut o = bg_runtime::SolverOptions::new(bg_runtime::Method::Rodas, 0.0, 1e-3)
        .output(bg_runtime::OutputTimes::Every(1e-4));
    o.max_steps = 100;
    let _ = bg_runtime::simulate(&c, &o);
    true
}

#[test]
fn random_well_formed_models() {
    let mut compiled = 0;
    let total = 300;
    for seed in 0..total {
        let text = gen::model(&mut Rng::new(seed));
        if pipeline(&format!("well-formed seed {seed}"), &text) {
            compiled += 1;
        }
    }
    // most random graphs are causally fine; a few have conflicts
    assert!(compiled > total / 3, "only {compiled} of {total} compiled");
}

#[test]
fn random_mutations_of_models() {
    let mut seeds: Vec<String> = Vec::new();
    for dir in ["models", "models/scenarios", "tests/diagnostics"] {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "bg"))
            .collect();
        files.sort();
        seeds.extend(files.iter().filter_map(|p| std::fs::read_to_string(p).ok()));
    }
    let mut rng = Rng::new(8);
    for i in 0..600 {
        let base = if i % 3 == 0 {
            gen::model(&mut rng)
        } else {
            rng.pick(&seeds).clone()
        };
        let text = gen::mutate(&mut rng, &base);
        pipeline(&format!("mutation {i}"), &text);
        // fmt either refuses (syntax errors) or keeps the meaning
        if let Ok(f) = bg_lang::format_source(&text) {
            assert_eq!(
                bg_lang::format_source(&f).as_ref(),
                Ok(&f),
                "mutation {i}\n{text}"
            );
        }
    }
}

#[test]
fn deep_nesting_gets_a_diagnostic() {
    for (open, close) in [
        ("(", ")"),
        ("-(", ")"),
        ("sqrt(", ")"),
        ("[", "]"),
        ("{", "}"),
    ] {
        let depth = 10_000;
        let text = format!(
            "param x = {}1{}\nC c = 1\n0 n\nn -> c\n",
            open.repeat(depth),
            close.repeat(depth)
        );
        assert!(!pipeline("deep nesting", &text), "{open}: accepted");
    }
    // unary chains and power towers
    let text = format!("param x = {}1\nC c = 1\n0 n\nn -> c\n", "-".repeat(10_000));
    assert!(!pipeline("unary chain", &text));
    let text = format!("param x = 1{}\nC c = 1\n0 n\nn -> c\n", "^1".repeat(10_000));
    pipeline("power tower", &text);
    // operator chains count as nesting (docs/language.md): 200 terms are
    // fine, 10,000 get E0005
    let text = format!("param x = 1{}\nC c = x\n0 n\nn -> c\n", " + 1".repeat(200));
    assert!(pipeline("sum of 200 terms", &text));
    let text = format!(
        "param x = 1{}\nC c = x\n0 n\nn -> c\n",
        " + 1".repeat(10_000)
    );
    assert!(!pipeline("sum of 10,000 terms", &text));
}

/// Run on a thread with the stack of the CLI's main thread (8 MiB): the
/// derivation recurses along causal paths (see the report of issue 8).
fn with_cli_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(8 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn huge_files() {
    with_cli_stack(huge_files_inner);
}

fn huge_files_inner() {
    // 50,000 elements: 25,000 springs on one 0-junction
    let mut s = String::from("Sf pump = 1\n0 n\npump -> n\n");
    for i in 0..25_000 {
        s.push_str(&format!("C c{i} = 1\nn -> c{i}\n"));
    }
    let _ = pipeline("25,000 parallel springs", &s);
    // a chain of 50,000 elements and junctions: deep causal paths
    let mut s = String::from("Se s = 1\n1 j0\ns -> j0\n");
    for i in 0..12_500 {
        s.push_str(&format!("R r{i} = 1\nj{i} -> r{i}\nI m{i} = 1\nj{i} -> m{i}\n0 z{i}\nj{i} -> z{i}\nC c{i} = 1\nz{i} -> c{i}\n1 j{}\nz{i} -> j{}\n", i + 1, i + 1));
    }
    let _ = pipeline("a chain of 50,000 elements", &s);
    // a chain of 5,000 signals, each reading the previous one
    let mut s = String::from("signal u0 = step(0.1, 1)\n");
    for i in 1..5_000 {
        s.push_str(&format!("signal u{i} = u{} + 1\n", i - 1));
    }
    s.push_str("MSe e = u4999\n0 n\nC c = 1\ne -> n\nn -> c\n");
    let _ = pipeline("5,000 chained signals", &s);
}

/// Library callers on small stacks (a rayon worker, a proc macro) derive
/// long chains too: the front end and the derivation run on big stacks of
/// their own. 256 KiB here, a 12,500-cell chain and 5,000 chained signals.
#[test]
fn small_caller_stack() {
    std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(|| {
            let mut s = String::from("Se s = 1\n1 j0\ns -> j0\n");
            for i in 0..12_500 {
                s.push_str(&format!("R r{i} = 1\nj{i} -> r{i}\nI m{i} = 1\nj{i} -> m{i}\n0 z{i}\nj{i} -> z{i}\nC c{i} = 1\nz{i} -> c{i}\n1 j{}\nz{i} -> j{}\n", i + 1, i + 1));
            }
            assert!(pipeline("a chain of 50,000 elements", &s));
            let mut s = String::from("signal u0 = step(0.1, 1)\n");
            for i in 1..5_000 {
                s.push_str(&format!("signal u{i} = u{} + 1\n", i - 1));
            }
            s.push_str("MSe e = u4999\n0 n\nC c = 1\ne -> n\nn -> c\n");
            assert!(pipeline("5,000 chained signals", &s));
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn multibyte_characters_before_a_brace() {
    // found by `cargo fuzz run parse`: a BOM (or any multi-byte character)
    // just before `{` made the statement splitter slice inside it
    for text in [
        "C c\u{feff}{ e = q }\n",
        "C c\u{e9}{ e = q }\n0 n\nn -> c\n",
        "\u{feff}{\n",
    ] {
        pipeline("multi-byte before a brace", text);
    }
}
