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

mod common;

use bg_runtime::{simulate, Method, OutputTimes, SolverOptions, Stats};
use common::{check_mixed, Hires, Robertson, VanDerPol};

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
