//! Observed orders of convergence on a problem with a closed-form solution,
//! and accuracy of the dense output.

use bg_runtime::{simulate, Method, OutputTimes, RhsError, SolverOptions};
use bg_testkit::models::{FnModel, Linear};

const T_END: f64 = 2.0;

/// Max-norm global error at T_END with constant step `h`.
fn global_error(method: Method, h: f64, analytic_jac: bool) -> f64 {
    let mut o = SolverOptions::new(method, 0.0, T_END).output(OutputTimes::Times(vec![]));
    o.fixed_step = Some(h);
    let r = simulate(&Linear { analytic_jac }, &o);
    assert!(r.is_ok(), "{:?}", r.error);
    let y = r.traj.last_state().unwrap();
    let ex = Linear::exact(T_END);
    (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs())
}

/// Least-squares slope of log(err) against log(h).
fn observed_order(label: &str, method: Method, hs: &[f64], analytic_jac: bool) -> f64 {
    let pts: Vec<(f64, f64)> = hs
        .iter()
        .map(|&h| {
            let e = global_error(method.clone(), h, analytic_jac);
            eprintln!("{label}: h = {h:.5}, error = {e:.3e}");
            (h.ln(), e.ln())
        })
        .collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let p = num / den;
    eprintln!("{label}: observed order {p:.3}");
    p
}

#[test]
fn rk4_order_4() {
    let hs = [0.1, 0.05, 0.025, 0.0125];
    let pts: Vec<f64> = hs
        .iter()
        .map(|&h| {
            let o = SolverOptions::new(Method::Rk4 { h }, 0.0, T_END)
                .output(OutputTimes::Times(vec![]));
            let r = simulate(
                &Linear {
                    analytic_jac: false,
                },
                &o,
            );
            let y = r.traj.last_state().unwrap().to_vec();
            let ex = Linear::exact(T_END);
            (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs())
        })
        .collect();
    eprintln!("rk4 errors {pts:?}");
    for w in pts.windows(2) {
        let q = (w[0] / w[1]).log2();
        eprintln!("rk4 pairwise order {q:.3}");
        assert!((q - 4.0).abs() <= 0.2, "rk4 order {q}");
    }
}

#[test]
fn dopri5_order_5() {
    let p = observed_order(
        "dopri5",
        Method::Dopri5,
        &[0.05, 0.025, 0.0125, 0.00625],
        false,
    );
    assert!((p - 5.0).abs() <= 0.2, "dopri5 order {p}");
}

#[test]
fn tsit5_order_5() {
    let p = observed_order(
        "tsit5",
        Method::Tsit5,
        &[0.05, 0.025, 0.0125, 0.00625],
        false,
    );
    // Tsitouras chose the pair to make the 6th-order error terms small, so
    // at these steps the slope is still above 5 (the order conditions
    // themselves are checked exactly in the solver's unit tests)
    assert!((4.8..=5.6).contains(&p), "tsit5 order {p}");
}

/// A nonlinear, non-autonomous problem (the linear one only probes the
/// "tall" order conditions): y' = -2 t y², y(0) = 1, so y = 1 / (1 + t²);
/// z' = z (1 - z), z(0) = 0.1 (logistic), z = 1 / (1 + 9 e^{-t}).
#[test]
fn explicit_methods_order_5_on_a_nonlinear_problem() {
    let m = FnModel {
        name: "nonlinear",
        names: vec!["y", "z"],
        y0: vec![1.0, 0.1],
        f: |t, y, dy| {
            dy[0] = -2.0 * t * y[0] * y[0];
            dy[1] = y[1] * (1.0 - y[1]);
            Ok(())
        },
        disc: vec![],
    };
    let t_end: f64 = 3.0;
    let exact = [
        1.0 / (1.0 + t_end * t_end),
        1.0 / (1.0 + 9.0 * (-t_end).exp()),
    ];
    for method in [Method::Dopri5, Method::Tsit5] {
        let errs: Vec<f64> = [0.1, 0.05, 0.025, 0.0125]
            .iter()
            .map(|&h| {
                let mut o = SolverOptions::new(method.clone(), 0.0, t_end)
                    .output(OutputTimes::Times(vec![]));
                o.fixed_step = Some(h);
                let r = simulate(&m, &o);
                let y = r.traj.last_state().unwrap();
                (y[0] - exact[0]).abs().max((y[1] - exact[1]).abs())
            })
            .collect();
        eprintln!("{method:?} errors {errs:?}");
        // the pairwise slopes fall towards 5 (5.9, 5.5, 5.3 for DOPRI5)
        let q: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        assert!(q.windows(2).all(|p| p[1] < p[0] + 0.05), "{method:?} {q:?}");
        assert!(
            (4.8..=5.5).contains(&q[2]),
            "{method:?} pairwise orders {q:?}"
        );
    }
}

#[test]
fn rodas_order_4_analytic_jacobian() {
    let p = observed_order(
        "rodas (analytic J)",
        Method::Rodas,
        &[0.2, 0.1, 0.05, 0.025],
        true,
    );
    assert!((p - 4.0).abs() <= 0.2, "rodas order {p}");
}

#[test]
fn rodas_order_4_fd_jacobian() {
    let p = observed_order(
        "rodas (FD J)",
        Method::Rodas,
        &[0.2, 0.1, 0.05, 0.025],
        false,
    );
    assert!((p - 4.0).abs() <= 0.2, "rodas order {p}");
}

#[test]
fn bdf_with_fixed_steps_is_ndf1_of_order_1() {
    // with constant steps the order is never raised: the first-order NDF
    let p = observed_order(
        "bdf (fixed steps)",
        Method::Bdf,
        &[0.02, 0.01, 0.005, 0.0025],
        true,
    );
    assert!((p - 1.0).abs() <= 0.1, "bdf order {p}");
}

/// Dense output at many interior times, adaptive steps.
fn dense_error(method: Method, rtol: f64) -> (f64, usize) {
    let times: Vec<f64> = (0..=400).map(|k| k as f64 * 0.0123).collect();
    let o = SolverOptions::new(method, 0.0, 5.0)
        .tol(rtol, rtol)
        .output(OutputTimes::Times(times));
    let r = simulate(&Linear { analytic_jac: true }, &o);
    assert!(r.is_ok());
    let mut e: f64 = 0.0;
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let ex = Linear::exact(*t);
        e = e.max((y[0] - ex[0]).abs()).max((y[1] - ex[1]).abs());
    }
    // outputs are evaluated at the interpolated states
    for (y, out) in r.traj.states.iter().zip(&r.traj.outputs) {
        assert_eq!(out[0], y[0] + y[1]);
    }
    assert_eq!(*r.traj.times.last().unwrap(), 5.0);
    (e, r.stats.steps)
}

#[test]
fn dense_output_accuracy() {
    let (e, steps) = dense_error(Method::Dopri5, 1e-10);
    eprintln!("dopri5 dense output max error {e:.3e} in {steps} steps");
    assert!(e < 2e-9, "dopri5 dense error {e}");
    // output times do not influence the step sequence
    let o = SolverOptions::new(Method::Dopri5, 0.0, 5.0)
        .tol(1e-10, 1e-10)
        .output(OutputTimes::Times(vec![]));
    let r = simulate(&Linear { analytic_jac: true }, &o);
    assert_eq!(r.stats.steps, steps, "dense output must not force steps");
    let (e, steps) = dense_error(Method::Tsit5, 1e-10);
    eprintln!("tsit5 dense output max error {e:.3e} in {steps} steps");
    assert!(e < 2e-9, "tsit5 dense error {e}");
    let (e, steps) = dense_error(Method::Rodas, 1e-10);
    eprintln!("rodas dense output max error {e:.3e} in {steps} steps");
    assert!(e < 2e-8, "rodas dense error {e}");
    let (e, steps) = dense_error(Method::Bdf, 1e-10);
    eprintln!("bdf dense output max error {e:.3e} in {steps} steps");
    assert!(e < 2e-8, "bdf dense error {e}");
    let (e, _) = dense_error(Method::Rk4 { h: 0.01 }, 1e-10);
    eprintln!("rk4 (h = 0.01) Hermite output max error {e:.3e}");
    assert!(e < 1e-6, "rk4 dense error {e}");
}

/// Tolerance proportionality of the adaptive methods: error shrinks with rtol.
#[test]
fn tolerance_proportionality() {
    for m in [Method::Dopri5, Method::Tsit5, Method::Rodas, Method::Bdf] {
        let mut prev = f64::INFINITY;
        for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let o = SolverOptions::new(m.clone(), 0.0, T_END)
                .tol(rtol, rtol)
                .output(OutputTimes::Times(vec![]));
            let r = simulate(&Linear { analytic_jac: true }, &o);
            let y = r.traj.last_state().unwrap();
            let ex = Linear::exact(T_END);
            let e = (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs());
            eprintln!("{m:?} rtol {rtol:e}: error {e:.3e}, {:?}", r.stats);
            assert!(e < 20.0 * rtol, "{m:?}: error {e} at rtol {rtol}");
            assert!(e < prev);
            prev = e;
        }
    }
}

/// Hairer's stiffness test: on `y' = −λ y` with `λ = 1e4` the mode dies
/// out within a millisecond, and from then on DOPRI5's and Tsit5's steps
/// sit at their real stability limits (h·λ ≈ 3.3 and 3.5), so nearly every
/// step of the 0.1 s run counts as stiff; on `λ = 1` none does.
#[test]
fn explicit_methods_count_their_stability_bound_steps() {
    fn fast(_: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -1e4 * y[0];
        Ok(())
    }
    fn slow(_: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -y[0];
        Ok(())
    }
    let model = |f: bg_testkit::models::RhsFn| FnModel {
        name: "decay",
        names: vec!["y"],
        y0: vec![1.0],
        f,
        disc: vec![],
    };
    for method in [Method::Dopri5, Method::Tsit5] {
        let o = SolverOptions::new(method.clone(), 0.0, 0.1).tol(1e-6, 1e-9);
        let r = simulate(&model(fast), &o);
        assert!(r.is_ok());
        let (stiff, tests, steps) = (r.stats.stiff_steps, r.stats.stiff_tests, r.stats.steps);
        // the steps after the transient: about 0.1 · 1e4 / 3.4 ≈ 290, every
        // fourth of them tested
        assert!(
            steps > 250 && tests == steps / 4,
            "{method:?}: {tests} of {steps}"
        );
        assert!(10 * stiff > 8 * tests, "{method:?}: {stiff} of {tests}");
        let r = simulate(&model(slow), &o.clone());
        assert!(r.is_ok());
        assert_eq!(r.stats.stiff_steps, 0, "{method:?}");
    }
    // RODAS does not count them
    let o = SolverOptions::new(Method::Rodas, 0.0, 0.1).tol(1e-6, 1e-9);
    assert_eq!(simulate(&model(fast), &o).stats.stiff_steps, 0);
}

/// `y_i' = −(1 + i/n) y_i`, `y_i(0) = 1`: n uncoupled decays, each
/// `y_i = e^{−(1 + i/n) t}`.
struct Decays(usize);

impl bg_runtime::Model for Decays {
    fn name(&self) -> &str {
        "decays"
    }
    fn n_states(&self) -> usize {
        self.0
    }
    fn state_names(&self) -> Vec<String> {
        (0..self.0).map(|i| format!("y{i}")).collect()
    }
    fn initial_state(&self, y: &mut [f64]) {
        y.fill(1.0);
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        let n = self.0 as f64;
        for (i, (d, v)) in dy.iter_mut().zip(y).enumerate() {
            *d = -(1.0 + i as f64 / n) * v;
        }
        Ok(())
    }
}

/// Tsit5 runs models of up to 16 states through copies of its step and of
/// its dense output with the size a constant, larger ones through the
/// general code: each size, at steps and between them, meets the closed
/// form.
#[test]
fn tsit5_is_accurate_at_every_model_size() {
    let times: Vec<f64> = (0..=300).map(|k| k as f64 * 0.0101).collect();
    for n in [1, 2, 5, 8, 15, 16, 17, 24] {
        let o = SolverOptions::new(Method::Tsit5, 0.0, 3.1)
            .tol(1e-10, 1e-12)
            .output(OutputTimes::Times(times.clone()));
        let r = simulate(&Decays(n), &o);
        assert!(r.is_ok(), "n = {n}: {:?}", r.error);
        assert_eq!(r.traj.times.len(), times.len() + 1); // and t_end
        let mut e: f64 = 0.0;
        for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
            for (i, v) in y.iter().enumerate() {
                let exact = (-(1.0 + i as f64 / n as f64) * t).exp();
                e = e.max((v - exact).abs());
            }
        }
        eprintln!(
            "tsit5, {n} states: max error {e:.2e} in {} steps",
            r.stats.steps
        );
        assert!(e < 2e-9, "tsit5 with {n} states: error {e}");
    }
}

/// `Method::Auto` on a problem that is not stiff is Tsit5, step for step:
/// the stiffness test never fires, so the same trajectory, bit for bit,
/// and no switch; both against the closed form.
#[test]
fn auto_on_a_non_stiff_problem_is_tsit5() {
    let times: Vec<f64> = (0..=400).map(|k| k as f64 * 0.0123).collect();
    let run = |m: Method| {
        let o = SolverOptions::new(m, 0.0, 5.0)
            .tol(1e-9, 1e-9)
            .output(OutputTimes::Times(times.clone()));
        let r = simulate(&Linear { analytic_jac: true }, &o);
        assert!(r.is_ok(), "{:?}", r.error);
        r
    };
    let (a, t) = (run(Method::Auto), run(Method::Tsit5));
    assert_eq!(a.stats.switches, 0, "{:?}", a.stats);
    assert_eq!(a.stats.steps, t.stats.steps);
    assert_eq!(a.traj.states, t.traj.states);
    for (tt, y) in a.traj.times.iter().zip(&a.traj.states) {
        let ex = Linear::exact(*tt);
        assert!((y[0] - ex[0]).abs() < 1e-7 && (y[1] - ex[1]).abs() < 1e-7);
    }
}
