//! Shared checks for the fuzz targets and the stable fuzz driver.
//!
//! Each check runs one stage chain and *panics* on a robustness bug (an
//! internal-error diagnostic, an error without a span, a panic caught by the
//! front end's thread); a diagnostic for bad input is the expected outcome.

/// The seeded model generator and text mutator, shared with `tests/robustness.rs`.
pub use bg_testkit::gen;

use bg_lang::diag::Diagnostic;

fn check_diags(stage: &str, diags: &[Diagnostic]) {
    assert!(
        diags.iter().any(|d| d.is_error()),
        "{stage}: failed without an error diagnostic"
    );
    for d in diags {
        assert!(
            d.code != "E0999",
            "{stage}: internal error {}: {}",
            d.code,
            d.message
        );
        // file-level problems (unreadable file, library) may lack a span
        if d.is_error() && !matches!(d.code, "E0100" | "E0101") {
            assert!(
                d.span.is_some(),
                "{stage}: error without a place: {} {}",
                d.code,
                d.message
            );
        }
    }
}

/// The front end alone (parse, imports, elaboration) and the formatter.
pub fn front_end(text: &str) {
    if let Err((_, diags)) =
        bg_lang::load_str("fuzz.bg", text, Some(std::path::Path::new("/nonexistent")))
    {
        check_diags("front end", &diags);
    }
    let formatted = bg_lang::format_source(text);
    if let Err(diags) = &formatted {
        assert!(
            diags.iter().all(|d| d.code != "E0999"),
            "fmt would change more than whitespace"
        );
    }
    if let Ok(f) = formatted {
        // formatting is idempotent and keeps the text parseable
        let again = bg_lang::format_source(&f).expect("formatted text must parse");
        assert_eq!(again, f, "fmt is not idempotent");
    }
}

/// Front end → causality → derivation → direct evaluator: one rhs, the
/// outputs, the Jacobian, and a short simulation with a step limit.
pub fn pipeline(text: &str) {
    let base = std::path::Path::new("/nonexistent");
    let sys = match bg_testkit::pipeline::try_compile_str("fuzz.bg", text, Some(base)) {
        Ok(s) => s,
        Err((stage, diags)) => {
            check_diags(stage.name(), &diags);
            return;
        }
    };
    let _ = bg_codegen::print::equations_text(&sys);
    evaluate(&sys);
}

/// Run the direct evaluator briefly: it must not panic whatever the values.
pub fn evaluate(sys: &bg_codegen::EquationSystem) {
    use bg_runtime::Model;
    let c = bg_codegen::eval::compile(sys);
    let n = c.n_states();
    let mut y = vec![0.0; n];
    c.initial_state(&mut y);
    let mut dy = vec![0.0; n];
    let _ = c.rhs(0.0, &y, &mut dy);
    let mut out = vec![0.0; c.output_names().len()];
    let _ = c.outputs(0.0, &y, &mut out);
    let mut jac = vec![0.0; n * n];
    let _ = c.jacobian(0.0, &y, &mut jac);
    let _ = c.energy(0.0, &y);
    for method in [bg_runtime::Method::Rodas, bg_runtime::Method::Bdf] {
        let mut o = bg_runtime::SolverOptions::new(method, 0.0, 1e-3)
            .output(bg_runtime::OutputTimes::Every(1e-4));
        o.max_steps = 200;
        let _ = bg_runtime::simulate(&c, &o);
    }
}
