//! ∂f/∂t from the derivation (`Model::time_derivative`), which RODAS uses
//! instead of a difference in t: checked against a hand derivation and
//! against central differences of the right side.

use bg_runtime::{Method, Model, OutputTimes, SolverOptions};

/// A series RC circuit driven by `A sin(w t)`: R q' = A sin(w t) − q / C.
const RC: &str = "param A = 2
param w = 50 [1/s]
param R0 = 10
param C0 = 1e-3
MSe src = A * sin(w * t)
1 j
R r = R0
C c = C0
src -> j
j -> r
j -> c
output q = q(c)
";

fn compiled(text: &str) -> bg_codegen::eval::Compiled {
    bg_testkit::evaluator_str("rc.bg", text)
}

/// ∂/∂t [(A sin(w t) − q / C) / R] = A w cos(w t) / R, whatever q.
#[test]
fn rc_time_derivative_is_the_hand_derived_one() {
    let m = compiled(RC);
    let (a, w, r) = (2.0_f64, 50.0_f64, 10.0_f64);
    for (t, q) in [(0.0, 0.0), (0.013, 1e-3), (0.1, -2e-3), (0.37, 5e-4)] {
        let mut d = [f64::NAN];
        assert!(m.time_derivative(t, &[q], &mut d).unwrap());
        let want = a * w * (w * t).cos() / r;
        assert!(
            (d[0] - want).abs() <= 1e-14 * want.abs().max(1.0),
            "t = {t}: {} vs {want}",
            d[0]
        );
    }
}

/// RODAS with the analytic ∂f/∂t follows the exact solution
/// q = (A/R) / (1/τ² + w²) · ((1/τ) sin wt − w cos wt + w e^(−t/τ)),
/// τ = R C, from q(0) = 0.
#[test]
fn rodas_with_the_time_derivative_follows_the_exact_solution() {
    let m = compiled(RC);
    let (a, w, r, c) = (2.0_f64, 50.0_f64, 10.0_f64, 1e-3_f64);
    let tau = r * c;
    let exact = |t: f64| {
        a / r / (1.0 / (tau * tau) + w * w)
            * ((w * t).sin() / tau - w * (w * t).cos() + w * (-t / tau).exp())
    };
    let opts = SolverOptions::new(Method::Rodas, 0.0, 0.3)
        .tol(1e-9, 1e-14)
        .output(OutputTimes::Every(0.01));
    let res = bg_runtime::simulate(&m, &opts);
    assert!(res.error.is_none(), "{:?}", res.error);
    let amp = a / r / (1.0 / (tau * tau) + w * w).sqrt();
    for (t, y) in res.traj.times.iter().zip(&res.traj.states) {
        let e = (y[0] - exact(*t)).abs();
        assert!(e <= 1e-6 * amp, "q({t}) = {}, exact {}", y[0], exact(*t));
    }
}

/// On the paper's hydraulic load simulator (a 20 Hz load force) and the
/// pendulum's (a step: ∂f/∂t = 0 between discontinuities), ∂f/∂t matches
/// central differences of the rhs in t, away from the input steps.
#[test]
fn time_derivative_matches_central_differences_on_paper_models() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (file, t_end) in [
        ("models/scenarios/h1.bg", 0.3),
        ("models/scenarios/p1.bg", 0.5),
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        let (_, _, sys) =
            bg_testkit::compile_str(file, &text, Some(&root.join("models/scenarios")));
        let m = bg_codegen::eval::compile(&sys);
        let n = m.n_states();
        let disc = m.discontinuities();
        let opts = SolverOptions::new(Method::Rodas, 0.0, t_end)
            .tol(1e-6, 1e-9)
            .output(OutputTimes::Every(t_end / 37.0));
        let res = bg_runtime::simulate(&m, &opts);
        assert!(res.error.is_none(), "{file}: {:?}", res.error);
        let mut nonzero = 0;
        for (&t, y) in res.traj.times.iter().zip(&res.traj.states) {
            let h = 1e-7;
            if disc.iter().any(|d| (t - d).abs() < 2.0 * h) || t < h {
                continue;
            }
            let mut an = vec![f64::NAN; n];
            assert!(m.time_derivative(t, y, &mut an).unwrap());
            let (mut fp, mut fm, mut f0) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            m.rhs(t + h, y, &mut fp).unwrap();
            m.rhs(t - h, y, &mut fm).unwrap();
            m.rhs(t, y, &mut f0).unwrap();
            for i in 0..n {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                // the difference's rounding: about eps |f| / h
                let tol = 1e-6 * an[i].abs().max(fd.abs()) + 1e-6 * f0[i].abs();
                assert!(
                    (an[i] - fd).abs() <= tol,
                    "{file}, t = {t}, ∂f{i}/∂t: analytic {:e}, differences {fd:e}",
                    an[i]
                );
                nonzero += usize::from(an[i] != 0.0);
            }
        }
        // the load force makes H1's time-dependent; the step makes none of P1's
        if file.contains("h1") {
            assert!(nonzero > 0, "{file}: ∂f/∂t never nonzero");
        } else {
            assert_eq!(nonzero, 0, "{file}");
        }
    }
}
