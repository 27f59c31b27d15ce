//! Stiff problems from the Test Set for IVP Solvers (F. Mazzia,
//! C. Magherini et al., University of Bari, https://archimede.uniba.it/~testset/),
//! compared with the published reference solutions.
//!
//! Reference values are copied from the Test Set's problem files (`hires.f`
//! routine `hiressol`, "computed using true double precision RADAU5 on Cray
//! C90, rtol = atol = h0 = 1.1d-18"; `rober.f`; `vdpol.f`) as reproduced in
//! the R package deTestSet (`reference()` in rforge/bvpsolve) and in
//! datagrok-ai/diff-grok (`vdpol.js`: VDPOL in unscaled form, mu = 1000,
//! t_end = 2000).
//!
//! Error criterion (mixed): |y_i - ref_i| <= 1e-6 * max(|ref_i|, floor_i), with
//! floor_i a typical magnitude of component i, so that components that are
//! tiny at the end time (Robertson's y2 ~ 8e-14) are judged against their
//! scale during the run (and the solver's atol), not against themselves.

// Reference values are kept digit for digit as published.
#![allow(clippy::excessive_precision)]

use bg_runtime::{simulate, Method, OutputTimes, SolverOptions, Stats};
use problems::{check_mixed, Hires, Robertson, VanDerPol};

fn opts(method: Method, t_end: f64, rtol: f64, atol: Vec<f64>) -> SolverOptions {
    let mut o = SolverOptions::new(method, 0.0, t_end).output(OutputTimes::Times(vec![]));
    o.rtol = rtol;
    o.atol = atol;
    o
}

// VDPOL reference at t = 2000 (unscaled): y1, y2 (Test Set: y2_scaled = -0.8928097010248125e0).
const VDPOL_REF: [f64; 2] = [0.1706167732170469e1, -0.8928097010248125e-3];

fn vdpol(method: Method, analytic_jac: bool) {
    let o = opts(method.clone(), 2000.0, 1e-9, vec![1e-9]);
    let r = simulate(
        &VanDerPol {
            mu: 1000.0,
            analytic_jac,
        },
        &o,
    );
    assert!(r.is_ok(), "{:?}", r.error);
    eprintln!(
        "vdpol ({method:?}, analytic J = {analytic_jac}): {:?}",
        r.stats
    );
    let y = r.traj.last_state().unwrap();
    // y2 is O(1e-3) on the slow manifold and O(1) in the fast jumps.
    check_mixed("vdpol", y, &VDPOL_REF, 1e-6, &[1.0, 1e-3]);
}

#[test]
fn van_der_pol_mu_1000_analytic_jacobian() {
    vdpol(Method::Rodas, true);
}

#[test]
fn van_der_pol_mu_1000_bdf() {
    vdpol(Method::Bdf, true);
    vdpol(Method::Bdf, false);
}

#[test]
fn van_der_pol_mu_1000_fd_jacobian() {
    vdpol(Method::Rodas, false);
}

// ROBER reference at t = 1e11.
const ROBER_REF: [f64; 3] = [
    0.2083340149701255e-7,
    0.8333360770334713e-13,
    0.9999999791665050,
];

#[test]
fn robertson_to_1e11() {
    let _ = robertson(Method::Rodas);
}

#[test]
fn robertson_to_1e11_bdf() {
    let _ = robertson(Method::Bdf);
}

fn robertson(method: Method) -> Stats {
    // y2 peaks at 3.65e-5; y1, y3 are O(1) for most of the run.
    let times: Vec<f64> = (0..=11).map(|k| 10f64.powi(k)).collect();
    let o = opts(method.clone(), 1e11, 1e-9, vec![1e-14, 1e-20, 1e-14])
        .output(OutputTimes::Times(times));
    let r = simulate(&Robertson, &o);
    assert!(r.is_ok(), "{:?}", r.error);
    eprintln!("rober ({method:?}): {:?}", r.stats);
    let mut worst: f64 = 0.0;
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let s = y[0] + y[1] + y[2];
        worst = worst.max((s - 1.0).abs());
        eprintln!("rober t = {t:e}: y = {y:?}, sum - 1 = {:e}", s - 1.0);
    }
    assert!(worst < 1e-10, "mass conservation violated by {worst:e}");
    let y = r.traj.last_state().unwrap();
    assert_eq!(*r.traj.times.last().unwrap(), 1e11);
    // floors: y1 judged at the scale of its last orders of magnitude (1e-7
    // ... 1e-8 over the last decade), y2 at 1e-13, y3 at 1.
    check_mixed("rober", y, &ROBER_REF, 1e-6, &[2e-8, 8e-14, 1.0]);
    r.stats
}

// HIRES reference at t = 321.8122.
const HIRES_REF: [f64; 8] = [
    0.7371312573325668e-3,
    0.1442485726316185e-3,
    0.5888729740967575e-4,
    0.1175651343283149e-2,
    0.2386356198831331e-2,
    0.6238968252742796e-2,
    0.2849998395185769e-2,
    0.2850001604814231e-2,
];

fn hires(method: Method, analytic_jac: bool) {
    let o = opts(method.clone(), 321.8122, 1e-9, vec![1e-13]);
    let r = simulate(&Hires { analytic_jac }, &o);
    assert!(r.is_ok(), "{:?}", r.error);
    eprintln!(
        "hires ({method:?}, analytic J = {analytic_jac}): {:?}",
        r.stats
    );
    let y = r.traj.last_state().unwrap();
    // all components are >= 5.9e-5 at the end: pure relative criterion.
    check_mixed("hires", y, &HIRES_REF, 1e-6, &[0.0; 8]);
    if method == Method::Bdf {
        // the multistep method keeps its Jacobian and factors over many steps
        assert!(
            10 * r.stats.jac_evals < r.stats.steps && 5 * r.stats.factorizations < r.stats.steps,
            "{:?}",
            r.stats
        );
    }
}

#[test]
fn hires_analytic_jacobian() {
    hires(Method::Rodas, true);
}

#[test]
fn hires_bdf() {
    hires(Method::Bdf, true);
    hires(Method::Bdf, false);
}

#[test]
fn hires_fd_jacobian() {
    hires(Method::Rodas, false);
}

/// `Method::Auto` on the stiff problems: Tsit5's stiffness test hands them
/// to BDF, which meets the published references as BDF alone does, and the
/// run costs a fraction of what Tsit5 alone would (whose steps stay at its
/// stability limit: h ≤ 3.5/ρ, ρ = 1e3…1e4 for these problems over spans of
/// 300–2000, hundreds of thousands of steps).
#[test]
fn auto_switches_to_bdf_on_the_stiff_problems() {
    let o = opts(Method::Auto, 2000.0, 1e-9, vec![1e-9]);
    let r = simulate(
        &VanDerPol {
            mu: 1000.0,
            analytic_jac: true,
        },
        &o,
    );
    assert!(r.is_ok(), "{:?}", r.error);
    eprintln!("vdpol (Auto): {:?}", r.stats);
    check_mixed(
        "vdpol auto",
        r.traj.last_state().unwrap(),
        &VDPOL_REF,
        1e-6,
        &[1.0, 1e-3],
    );
    assert!(
        r.stats.switches >= 1 && r.stats.rhs_evals < 50_000,
        "{:?}",
        r.stats
    );

    let o = opts(Method::Auto, 321.8122, 1e-9, vec![1e-13]);
    let r = simulate(
        &Hires {
            analytic_jac: false,
        },
        &o,
    );
    assert!(r.is_ok(), "{:?}", r.error);
    eprintln!("hires (Auto): {:?}", r.stats);
    check_mixed(
        "hires auto",
        r.traj.last_state().unwrap(),
        &HIRES_REF,
        1e-6,
        &[0.0; 8],
    );
    assert!(
        r.stats.switches >= 1 && r.stats.rhs_evals < 50_000,
        "{:?}",
        r.stats
    );
}

/// Robertson with `Auto` meets the reference too, but dearly: Tsit5's
/// stiffness test turns positive three times in a row only after about
/// 4,100 steps of the initial transient (about 27,000 rhs, against BDF's
/// 2,900 alone; 43,000 steps and 250,000 rhs before the test also used the
/// weighted norm). The guide says so: on a model stiff throughout pick `bdf`.
/// The bound below guards the weighted test, as the one above does for Van
/// der Pol and HIRES: without it the cost returns to a quarter million rhs.
#[test]
fn robertson_to_1e11_auto() {
    let stats = robertson(Method::Auto);
    assert!(stats.switches >= 1 && stats.rhs_evals < 50_000, "{stats:?}");
}

/// The Test Set's problems, with their Jacobians, and the mixed error test.
mod problems {
    use bg_runtime::{Model, RhsError};

    /// Van der Pol, unscaled: y1' = y2, y2' = mu (1 - y1^2) y2 - y1, mu = 1000,
    /// y(0) = (2, 0). (The Test Set's VDPOL problem with eps = 1e-6, t_end = 2,
    /// is this problem in the time scale t/mu; at t = 2000 the unscaled y2 is the
    /// scaled one divided by mu.)
    pub struct VanDerPol {
        pub mu: f64,
        pub analytic_jac: bool,
    }

    impl Model for VanDerPol {
        fn name(&self) -> &str {
            "vdpol"
        }
        fn n_states(&self) -> usize {
            2
        }
        fn state_names(&self) -> Vec<String> {
            vec!["y1".into(), "y2".into()]
        }
        fn initial_state(&self, y: &mut [f64]) {
            y[0] = 2.0;
            y[1] = 0.0;
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            dy[0] = y[1];
            dy[1] = self.mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
            Ok(())
        }
        fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
            if !self.analytic_jac {
                return Ok(false);
            }
            jac[0] = 0.0;
            jac[1] = 1.0;
            jac[2] = -2.0 * self.mu * y[0] * y[1] - 1.0;
            jac[3] = self.mu * (1.0 - y[0] * y[0]);
            Ok(true)
        }
    }

    /// Robertson chemical kinetics (Test Set problem ROBER).
    pub struct Robertson;

    impl Model for Robertson {
        fn name(&self) -> &str {
            "rober"
        }
        fn n_states(&self) -> usize {
            3
        }
        fn state_names(&self) -> Vec<String> {
            vec!["y1".into(), "y2".into(), "y3".into()]
        }
        fn initial_state(&self, y: &mut [f64]) {
            y.copy_from_slice(&[1.0, 0.0, 0.0]);
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            let r1 = 0.04 * y[0];
            let r2 = 1e4 * y[1] * y[2];
            let r3 = 3e7 * y[1] * y[1];
            dy[0] = -r1 + r2;
            dy[1] = r1 - r2 - r3;
            dy[2] = r3;
            Ok(())
        }
        fn jacobian(&self, _t: f64, y: &[f64], j: &mut [f64]) -> Result<bool, RhsError> {
            j.copy_from_slice(&[
                -0.04,
                1e4 * y[2],
                1e4 * y[1],
                0.04,
                -1e4 * y[2] - 6e7 * y[1],
                -1e4 * y[1],
                0.0,
                6e7 * y[1],
                0.0,
            ]);
            Ok(true)
        }
    }

    /// HIRES (Test Set problem HIRES), 8 states.
    pub struct Hires {
        pub analytic_jac: bool,
    }

    impl Model for Hires {
        fn name(&self) -> &str {
            "hires"
        }
        fn n_states(&self) -> usize {
            8
        }
        fn state_names(&self) -> Vec<String> {
            (1..=8).map(|i| format!("y{i}")).collect()
        }
        fn initial_state(&self, y: &mut [f64]) {
            y.copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0057]);
        }
        fn rhs(&self, _t: f64, y: &[f64], f: &mut [f64]) -> Result<(), RhsError> {
            f[0] = -1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007;
            f[1] = 1.71 * y[0] - 8.75 * y[1];
            f[2] = -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4];
            f[3] = 8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3];
            f[4] = -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6];
            f[5] = -280.0 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6];
            f[6] = 280.0 * y[5] * y[7] - 1.81 * y[6];
            f[7] = -280.0 * y[5] * y[7] + 1.81 * y[6];
            Ok(())
        }
        fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
            if !self.analytic_jac {
                return Ok(false);
            }
            jac.iter_mut().for_each(|v| *v = 0.0);
            let mut s = |i: usize, j: usize, v: f64| jac[i * 8 + j] = v;
            s(0, 0, -1.71);
            s(0, 1, 0.43);
            s(0, 2, 8.32);
            s(1, 0, 1.71);
            s(1, 1, -8.75);
            s(2, 2, -10.03);
            s(2, 3, 0.43);
            s(2, 4, 0.035);
            s(3, 1, 8.32);
            s(3, 2, 1.71);
            s(3, 3, -1.12);
            s(4, 4, -1.745);
            s(4, 5, 0.43);
            s(4, 6, 0.43);
            s(5, 3, 0.69);
            s(5, 4, 1.71);
            s(5, 5, -280.0 * y[7] - 0.43);
            s(5, 6, 0.69);
            s(5, 7, -280.0 * y[5]);
            s(6, 5, 280.0 * y[7]);
            s(6, 6, -1.81);
            s(6, 7, 280.0 * y[5]);
            s(7, 5, -280.0 * y[7]);
            s(7, 6, 1.81);
            s(7, 7, -280.0 * y[5]);
            Ok(true)
        }
    }

    /// Mixed error test used against published references: passes when
    /// |y - ref| <= rel * max(|ref|, floor) for every component.
    pub fn check_mixed(label: &str, y: &[f64], reference: &[f64], rel: f64, floor: &[f64]) {
        for i in 0..y.len() {
            let err = (y[i] - reference[i]).abs();
            let scale = reference[i].abs().max(floor[i]);
            eprintln!(
                "{label} y{}: got {:.16e}, ref {:.16e}, abs err {:.3e}, rel err {:.3e}",
                i + 1,
                y[i],
                reference[i],
                err,
                err / reference[i].abs()
            );
            assert!(
                err <= rel * scale,
                "{label}: component {} error {err:e} > {rel:e} * {scale:e}",
                i + 1
            );
        }
    }
}
