//! Checks of the paper's components beyond the scenarios: static
//! characteristics of the valve and the joints against their formulas, the
//! actuator's hydraulic natural frequency against the closed form, and
//! energy conservation with sources and dissipation removed.

#[path = "reference/mod.rs"]
mod reference;

use bg_runtime::{Method, Model, OutputTimes, SolverOptions, Trajectory};
use reference::{Params, Scenario};

fn compile(path: &str) -> bg_codegen::eval::Compiled {
    bg_testkit::evaluator_file(path)
}

fn run(
    model: &bg_codegen::eval::Compiled,
    t_end: f64,
    dt: f64,
    rtol: f64,
    atol: f64,
) -> Trajectory {
    let opts = SolverOptions::new(Method::Rodas, 0.0, t_end)
        .tol(rtol, atol)
        .output(OutputTimes::Every(dt));
    let r = bg_runtime::simulate(model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    r.traj
}

/// The valve's flows at fixed port pressures over the whole spool stroke
/// equal the sheet's Q_A, Q_B formulas (section 1) at the spool position.
#[test]
fn valve_static_characteristic() {
    let m = compile("models/characteristics/valve.bg");
    let tr = run(&m, 1.0, 1e-3, 1e-10, 1e-14);
    let (xv, qa, qb) = (
        tr.column("xv").unwrap(),
        tr.column("Q_A").unwrap(),
        tr.column("Q_B").unwrap(),
    );
    let p = Params::SHEET;
    let qmax = qa.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(qmax > 1e-3, "the sweep reaches the open valve: {qmax}");
    for i in 0..xv.len() {
        let (ea, eb) = reference::valve::valve_flows_p(&p, xv[i], 7e6, 14e6);
        assert!(
            (qa[i] - ea).abs() <= 1e-9 * qmax,
            "Q_A at xv = {}: {} vs {ea}",
            xv[i],
            qa[i]
        );
        assert!(
            (qb[i] - eb).abs() <= 1e-9 * qmax,
            "Q_B at xv = {}: {} vs {eb}",
            xv[i],
            qb[i]
        );
    }
    // the sweep covers the stroke in both directions
    let lo = xv.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xv.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(lo < -0.99 * p.xv_max && hi > 0.99 * p.xv_max, "{lo} {hi}");
}

/// The four joint springs' torque over the angle range equals tau_k of the
/// sheet's table (without the velocity terms).
#[test]
fn joint_static_characteristics() {
    let m = compile("models/characteristics/joints.bg");
    let tr = run(&m, std::f64::consts::FRAC_PI_2, 1e-3, 1e-10, 1e-14);
    let p = Params::SHEET;
    let phi = tr.column("phi").unwrap();
    let cases = [
        ("tau_ideal", Scenario::P1),
        ("tau_dead_zone", Scenario::P2),
        ("tau_saturation", Scenario::P3),
        ("tau_hard_stop", Scenario::P5),
    ];
    let lo = phi.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = phi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(lo < -0.1 && hi > 0.1, "sweep covers ±6°: {lo} {hi}");
    for (col, sc) in cases {
        let tau = tr.column(col).unwrap();
        for i in 0..phi.len() {
            let exact = reference::pendulum::tau_k(sc.joint(&p), phi[i], 0.0);
            assert!(
                (tau[i] - exact).abs() <= 1e-9 * exact.abs().max(1.0),
                "{col} at phi = {}: {} vs {exact}",
                phi[i],
                tau[i]
            );
        }
    }
}

/// The closed-port cylinder oscillates at the hydraulic natural frequency
/// omega_h = sqrt(beta A^2 (1/V1 + 1/V2) / m) (4320.5 rad/s for the sheet).
#[test]
fn hydraulic_natural_frequency() {
    let p = Params::SHEET;
    let omega_h = (p.beta * p.A_T * p.A_T * (1.0 / p.V_T10 + 1.0 / p.V_T20) / p.m_T).sqrt();
    let m = compile("models/characteristics/cylinder_mode.bg");
    let tr = run(&m, 0.02, 1e-6, 1e-11, 1e-16);
    let v = tr.column("v").unwrap();
    // zero crossings of v, interpolated
    let mut crossings = Vec::new();
    for i in 1..v.len() {
        if v[i - 1] > 0.0 && v[i] <= 0.0 || v[i - 1] < 0.0 && v[i] >= 0.0 {
            let f = v[i - 1] / (v[i - 1] - v[i]);
            crossings.push(tr.times[i - 1] + f * (tr.times[i] - tr.times[i - 1]));
        }
    }
    assert!(crossings.len() > 20, "{} crossings", crossings.len());
    let n = crossings.len() - 1;
    let half_period = (crossings[n] - crossings[0]) / n as f64;
    let omega = std::f64::consts::PI / half_period;
    assert!(
        (omega / omega_h - 1.0).abs() < 1e-4,
        "simulated {omega} rad/s vs omega_h {omega_h} rad/s"
    );
}

fn stored_energy_drift(path: &str, t_end: f64) -> (f64, f64) {
    let m = compile(path);
    let tr = run(&m, t_end, t_end / 1000.0, 1e-11, 1e-16);
    let e: Vec<f64> = tr
        .times
        .iter()
        .zip(&tr.states)
        .map(|(&t, y)| {
            let en = m.energy(t, y).expect("energy bookkeeping");
            assert_eq!(en.supplied, 0.0);
            assert_eq!(en.dissipated, 0.0);
            en.stored
        })
        .collect();
    let e0 = e[0];
    let drift = e.iter().map(|x| (x - e0).abs()).fold(0.0, f64::max);
    (e0, drift)
}

/// Without sources and dissipation the stored energy is constant:
/// the cylinder's oil and rod.
#[test]
fn energy_is_conserved_in_the_free_cylinder() {
    let (e0, drift) = stored_energy_drift("models/characteristics/cylinder_mode.bg", 0.02);
    // initial energy: rod kinetic energy m v0^2 / 2 plus the oil at 10.5 MPa
    let p = Params::SHEET;
    let oil = 2.0 * 0.5 * (p.V_T10 / p.beta) * (p.p_s / 2.0).powi(2);
    let kin = 0.5 * p.m_T * 0.01 * 0.01;
    assert!(
        (e0 - (oil + kin)).abs() < 1e-9 * e0,
        "{e0} vs {}",
        oil + kin
    );
    assert!(drift < 1e-8 * kin, "drift {drift} J of {kin} J kinetic");
}

/// The same for the pendulum with its three inertias (two in derivative
/// causality) and the rod mass, the spring and the oil.
#[test]
fn energy_is_conserved_in_the_free_pendulum() {
    let (e0, drift) = stored_energy_drift("models/characteristics/pendulum_free.bg", 0.2);
    let p = Params::SHEET;
    // at phi = 0, omega0 = 0.5: kinetic (J_C + m_N l_C^2 + m_T l_HC^2) omega^2 / 2
    let kin = 0.5 * (p.J_C + p.m_N * p.l_C * p.l_C + p.m_T * p.l_HC * p.l_HC) * 0.25;
    let oil = 2.0 * 0.5 * (p.V_T10 / p.beta) * (p.p_s / 2.0).powi(2);
    assert!(
        (e0 - (kin + oil)).abs() < 1e-9 * e0,
        "{e0} vs {}",
        kin + oil
    );
    assert!(drift < 1e-7 * kin, "drift {drift} J of {kin} J");
}
