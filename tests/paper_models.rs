//! The paper's scenarios, compiled from `models/scenarios/*.bg` by the whole
//! pipeline and simulated, against the independent hand-written references
//! of `tests/reference` (the sheet's equations integrated by fixed-step RK4).
//! Agreement must be better than 1e-4 of each state's range over the run
//! (reference sheet, section 5).

#[path = "reference/mod.rs"]
mod reference;

use bg_runtime::{Method, OutputTimes, SolverOptions};
use reference::{Case, Scenario};

const DT_OUT: f64 = 1e-3;

/// Compile a scenario file through the whole pipeline.
fn compile(path: &str) -> bg_codegen::EquationSystem {
    bg_testkit::system_file(path)
}

fn simulate(
    sys: &bg_codegen::EquationSystem,
    method: Method,
    t_end: f64,
    rtol: f64,
) -> bg_runtime::SimResult {
    let model = bg_codegen::eval::compile(sys);
    let mut opts = SolverOptions::new(method, 0.0, t_end)
        .tol(rtol, rtol * 1e-3)
        .output(OutputTimes::Every(DT_OUT));
    opts.max_step = Some(1e-3);
    // per-state absolute tolerances scaled to the states' magnitudes
    opts.atol = sys
        .states
        .iter()
        .map(|s| {
            let n = &s.name;
            if n.ends_with("c1.q") || n.ends_with("c2.q") {
                rtol * 1e-9 // chamber volumes stored, ~1e-12 m^3 per 10 Pa
            } else {
                rtol * 1e-6
            }
        })
        .collect();
    let r = bg_runtime::simulate(&model, &opts);
    if let Some(e) = &r.error {
        panic!("simulation failed: {}", e.message);
    }
    r
}

fn check(case: Case, file: &str) {
    check_with(case, file, Method::Rodas);
}

fn check_with(case: Case, file: &str, method: Method) {
    let sys = compile(file);
    let names = case.state_names();
    let (times, refs) = reference::reference_trajectory(case, DT_OUT);
    let t_end = *times.last().unwrap();
    let r = simulate(&sys, method.clone(), t_end, 1e-8);
    assert_eq!(r.traj.times.len(), times.len(), "sample times");
    let cols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| {
            r.traj
                .column(n)
                .unwrap_or_else(|| panic!("{file}: no column `{n}` in {:?}", r.traj.column_names()))
        })
        .collect();
    let rows: Vec<Vec<f64>> = (0..times.len())
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect();
    let devs = reference::compare(&times, &refs, &rows, names);
    for (name, dev) in &devs {
        eprintln!("{file} ({method:?}): {name}: max deviation {dev:.2e} of range");
    }
    for (name, dev) in devs {
        assert!(
            dev < 1e-4,
            "{file} ({method:?}): state {name} deviates by {dev:.3e} of its range"
        );
    }
}

#[test]
fn h1_hydraulic_load_simulator() {
    check(Case::H1, "models/scenarios/h1.bg");
}

#[test]
fn h1_and_p1_with_bdf() {
    check_with(Case::H1, "models/scenarios/h1.bg", Method::Bdf);
    check_with(
        Case::Pendulum(Scenario::P1),
        "models/scenarios/p1.bg",
        Method::Bdf,
    );
}

/// `auto` (Tsit5, BDF where Tsit5's steps sit at its stability limit) at
/// the scenarios' tolerances, against the same hand-written reference.
#[test]
fn h1_and_p1_with_auto() {
    check_with(Case::H1, "models/scenarios/h1.bg", Method::Auto);
    check_with(
        Case::Pendulum(Scenario::P1),
        "models/scenarios/p1.bg",
        Method::Auto,
    );
}

#[test]
fn p1_ideal_spring() {
    check(Case::Pendulum(Scenario::P1), "models/scenarios/p1.bg");
}

#[test]
fn p2_dead_zone() {
    check(Case::Pendulum(Scenario::P2), "models/scenarios/p2.bg");
}

#[test]
fn p3_saturation() {
    check(Case::Pendulum(Scenario::P3), "models/scenarios/p3.bg");
}

#[test]
fn p4_reduced_damping() {
    check(Case::Pendulum(Scenario::P4), "models/scenarios/p4.bg");
}

#[test]
fn p5_hard_stop() {
    check(Case::Pendulum(Scenario::P5), "models/scenarios/p5.bg");
}

#[test]
fn s1_sine_reference() {
    check(Case::Pendulum(Scenario::S1), "models/scenarios/s1.bg");
}

/// The derived equations of the pendulum load simulator equal the sheet's
/// equation of motion, M(φ) ω̇ = ..., centripetal term included, at random
/// states: the generated ω̇ (from the rotation's momentum) against
/// `reference::pendulum::rhs`.
#[test]
fn pendulum_equations_match_sheet_at_random_states() {
    let sys = compile("models/scenarios/p1.bg");
    let model = bg_codegen::eval::compile(&sys);
    use bg_runtime::Model;
    let n = model.n_states();
    let names = model.state_names();
    let find = |suffix: &str| {
        names
            .iter()
            .position(|s| s.ends_with(suffix))
            .unwrap_or_else(|| panic!("no state ending in {suffix}: {names:?}"))
    };
    let i_phi = find("spring.q");
    let i_pj = find("nozzle.J.p");
    let i_q1 = find("act.c1.q");
    let i_q2 = find("act.c2.q");
    let i_xv = find("valve.xv");
    let p = reference::Params::SHEET;
    let c1 = p.V_T10 / p.beta;
    let c2 = p.V_T20 / p.beta;
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    for _ in 0..50 {
        let phi = (rnd() - 0.5) * 0.2;
        let omega = (rnd() - 0.5) * 2.0;
        let p1 = 2e6 + rnd() * 17e6;
        let p2 = 2e6 + rnd() * 17e6;
        let xv = (rnd() - 0.5) * 1e-3;
        let t = 0.1 + rnd() * 0.3;
        let mut y = vec![0.0; n];
        y[i_phi] = phi;
        y[i_pj] = p.J_C * omega;
        y[i_q1] = c1 * p1;
        y[i_q2] = c2 * p2;
        y[i_xv] = xv;
        let mut dy = vec![0.0; n];
        model.rhs(t, &y, &mut dy).unwrap();
        let yr = [phi, omega, p1, p2, xv];
        let mut dr = [0.0; 5];
        reference::pendulum::rhs(&p, Scenario::P1, t, &yr, &mut dr);
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1e-300) + 1e-12,
                "{what}: derived {a} vs sheet {b} at phi={phi}, omega={omega}"
            );
        };
        close(dy[i_phi], dr[0], "dphi/dt");
        close(dy[i_pj] / p.J_C, dr[1], "domega/dt");
        close(dy[i_q1] / c1, dr[2], "dp1/dt");
        close(dy[i_q2] / c2, dr[3], "dp2/dt");
        close(dy[i_xv], dr[4], "dxv/dt");
    }
}
