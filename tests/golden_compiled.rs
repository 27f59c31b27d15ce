//! The golden generated Rust of every runnable model (tests/golden/*.rs,
//! written by tests/golden.rs) compiles warning-free, and computes the same
//! right side, Jacobian and outputs as the direct evaluator of the same
//! model (∂f/∂t too), bit for bit, at states along a simulated run.
#![deny(warnings)]

use bg_runtime::{Method, Model, OutputTimes, SolverOptions};

fn direct(path: &str) -> bg_codegen::eval::Compiled {
    bg_testkit::evaluator_file(path)
}

/// Bit-identical numbers from both, at 20 states sampled along a short run.
fn agree(generated: &dyn Model, direct: &dyn Model, t_end: f64) {
    assert_eq!(generated.n_states(), direct.n_states());
    assert_eq!(generated.state_names(), direct.state_names());
    assert_eq!(generated.output_names(), direct.output_names());
    let opts = SolverOptions::new(Method::Rodas, 0.0, t_end)
        .tol(1e-6, 1e-9)
        .output(OutputTimes::Every(t_end / 20.0));
    let r = bg_runtime::simulate(direct, &opts);
    let n = direct.n_states();
    for (k, y) in r.traj.states.iter().enumerate() {
        let t = r.traj.times[k];
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        generated.rhs(t, y, &mut a).unwrap();
        direct.rhs(t, y, &mut b).unwrap();
        for i in 0..n {
            assert!(
                a[i].to_bits() == b[i].to_bits(),
                "rhs[{i}] at t={t}: {} vs {}",
                a[i],
                b[i]
            );
        }
        let (mut ja, mut jb) = (vec![0.0; n * n], vec![0.0; n * n]);
        assert!(generated.jacobian(t, y, &mut ja).unwrap());
        assert!(direct.jacobian(t, y, &mut jb).unwrap());
        for i in 0..n * n {
            assert!(
                ja[i].to_bits() == jb[i].to_bits(),
                "jac[{i}] at t={t}: {} vs {}",
                ja[i],
                jb[i]
            );
        }
        let (mut ta, mut tb) = (vec![f64::NAN; n], vec![f64::NAN; n]);
        assert!(generated.time_derivative(t, y, &mut ta).unwrap());
        assert!(direct.time_derivative(t, y, &mut tb).unwrap());
        for i in 0..n {
            assert!(
                ta[i].to_bits() == tb[i].to_bits(),
                "dfdt[{i}] at t={t}: {} vs {}",
                ta[i],
                tb[i]
            );
        }
        // the sparse form holds exactly the dense matrix's entries
        let pat = generated.jacobian_pattern().expect("a Jacobian pattern");
        let mut vals = vec![f64::NAN; pat.len()];
        assert!(generated.jacobian_values(t, y, &mut vals).unwrap());
        let mut dense = vec![0.0; n * n];
        for (&(i, j), &v) in pat.iter().zip(&vals) {
            dense[i * n + j] = v;
        }
        assert_eq!(dense, ja, "jacobian_values at t={t}");
    }
}

mod h1 {
    include!("golden/h1.rs");
}

#[test]
fn h1_golden_rust_agrees_with_direct_evaluation() {
    let g = h1::Model::new(h1::Params::default());
    agree(&g, &direct("models/scenarios/h1.bg"), 0.3);
}

mod p1 {
    include!("golden/p1.rs");
}

/// The generated model's cache of parameter-only terms follows `set` and
/// `set_params`.
#[test]
fn p1_golden_rust_agrees_after_parameter_changes() {
    let mut g = p1::Model::default();
    let mut d = direct("models/scenarios/p1.bg");
    for (name, value) in [
        ("rig.act.beta", 1.0e9),
        ("rig.valve.rho", 870.0),
        ("rig.nozzle.J_C", 30.0),
        ("joint.k", 9.0e4),
    ] {
        g.set(name, value).unwrap();
        d.set_param(name, value).unwrap();
    }
    assert_eq!(g.params().get("joint.k"), Some(9.0e4));
    assert!(g.set("no.such", 1.0).is_err());
    agree(&g, &d, 0.5);
    let mut params = g.params().clone();
    params.set("rig.act.beta", 1.2e9).unwrap();
    g.set_params(params);
    d.set_param("rig.act.beta", 1.2e9).unwrap();
    agree(&g, &d, 0.5);
}

#[test]
fn p1_golden_rust_agrees_with_direct_evaluation() {
    let g = p1::Model::new(p1::Params::default());
    agree(&g, &direct("models/scenarios/p1.bg"), 0.5);
}

mod p2 {
    include!("golden/p2.rs");
}

#[test]
fn p2_golden_rust_agrees_with_direct_evaluation() {
    let g = p2::Model::new(p2::Params::default());
    agree(&g, &direct("models/scenarios/p2.bg"), 0.5);
}

mod p3 {
    include!("golden/p3.rs");
}

#[test]
fn p3_golden_rust_agrees_with_direct_evaluation() {
    let g = p3::Model::new(p3::Params::default());
    agree(&g, &direct("models/scenarios/p3.bg"), 0.5);
}

mod p4 {
    include!("golden/p4.rs");
}

#[test]
fn p4_golden_rust_agrees_with_direct_evaluation() {
    let g = p4::Model::new(p4::Params::default());
    agree(&g, &direct("models/scenarios/p4.bg"), 0.5);
}

mod p5 {
    include!("golden/p5.rs");
}

#[test]
fn p5_golden_rust_agrees_with_direct_evaluation() {
    let g = p5::Model::new(p5::Params::default());
    agree(&g, &direct("models/scenarios/p5.bg"), 0.5);
}

mod s1 {
    include!("golden/s1.rs");
}

#[test]
fn s1_golden_rust_agrees_with_direct_evaluation() {
    let g = s1::Model::new(s1::Params::default());
    agree(&g, &direct("models/scenarios/s1.bg"), 1.0);
}

mod joints {
    include!("golden/joints.rs");
}

#[test]
fn joints_golden_rust_agrees_with_direct_evaluation() {
    let g = joints::Model::new(joints::Params::default());
    agree(&g, &direct("models/characteristics/joints.bg"), 1.5);
}

mod valve {
    include!("golden/valve.rs");
}

#[test]
fn valve_golden_rust_agrees_with_direct_evaluation() {
    let g = valve::Model::new(valve::Params::default());
    agree(&g, &direct("models/characteristics/valve.bg"), 1.0);
}

mod cylinder_mode {
    include!("golden/cylinder_mode.rs");
}

#[test]
fn cylinder_mode_golden_rust_agrees_with_direct_evaluation() {
    let g = cylinder_mode::Model::new(cylinder_mode::Params::default());
    agree(&g, &direct("models/characteristics/cylinder_mode.bg"), 0.02);
}

mod pendulum_free {
    include!("golden/pendulum_free.rs");
}

#[test]
fn pendulum_free_golden_rust_agrees_with_direct_evaluation() {
    let g = pendulum_free::Model::new(pendulum_free::Params::default());
    agree(&g, &direct("models/characteristics/pendulum_free.bg"), 0.2);
}

mod valve_load {
    include!("golden/valve_load.rs");
}

/// A coupled algebraic loop (the bridge's two port pressures): the generated
/// `bg_newton_vec` and the evaluator's iterate alike, and so do the
/// sensitivities of the analytic Jacobian through the block.
#[test]
fn valve_load_golden_rust_agrees_with_direct_evaluation() {
    let g = valve_load::Model::new(valve_load::Params::default());
    agree(&g, &direct("models/characteristics/valve_load.bg"), 0.02);
}

mod coupled_network {
    include!("golden/coupled_network.rs");
}

/// Loops solved in the order scalar, coupled, scalar: the generated code
/// nests the blocks as the evaluator orders them.
#[test]
fn coupled_network_golden_rust_agrees_with_direct_evaluation() {
    let g = coupled_network::Model::new(coupled_network::Params::default());
    agree(&g, &direct("tests/models/coupled_network.bg"), 1.0);
}

mod ladder10 {
    include!("golden/ladder10.rs");
}

/// A block of ten unknowns (the evaluator's heap path; no analytic
/// Jacobian beyond three): the generated `bg_newton_vec` and the evaluator
/// give the same right side and outputs, bit for bit.
#[test]
fn ladder10_golden_rust_agrees_with_direct_evaluation() {
    let g = ladder10::Model::new(ladder10::Params::default());
    let d = direct("tests/models/ladder10.bg");
    let mut jac = [0.0];
    assert!(!g.jacobian(0.0, &[0.0], &mut jac).unwrap());
    assert!(!d.jacobian(0.0, &[0.0], &mut jac).unwrap());
    // the structural pattern instead, the same from both
    assert_eq!(g.jacobian_pattern(), Some(vec![(0, 0)]));
    assert_eq!(g.jacobian_pattern(), d.jacobian_pattern());
    for x in [0.0, 0.3, 0.9, -2.0] {
        let (mut a, mut b) = ([0.0], [0.0]);
        g.rhs(0.5, &[x], &mut a).unwrap();
        d.rhs(0.5, &[x], &mut b).unwrap();
        assert_eq!(a[0].to_bits(), b[0].to_bits(), "rhs at x = {x}");
        let (mut oa, mut ob) = ([0.0; 10], [0.0; 10]);
        g.outputs(0.5, &[x], &mut oa).unwrap();
        d.outputs(0.5, &[x], &mut ob).unwrap();
        for i in 0..10 {
            assert_eq!(oa[i].to_bits(), ob[i].to_bits(), "output {i} at x = {x}");
        }
    }
}

mod five_masses {
    include!("golden/five_masses.rs");
}

/// Derivative causality solved as a block of four (no analytic Jacobian
/// beyond three): the generated code and the evaluator give the same right
/// side and outputs, bit for bit.
#[test]
fn five_masses_golden_rust_agrees_with_direct_evaluation() {
    let g = five_masses::Model::new(five_masses::Params::default());
    let d = direct("tests/models/five_masses.bg");
    let mut jac = [0.0; 16];
    assert!(!g.jacobian(0.0, &[0.0; 4], &mut jac).unwrap());
    assert!(!d.jacobian(0.0, &[0.0; 4], &mut jac).unwrap());
    assert_eq!(g.jacobian_pattern(), d.jacobian_pattern());
    assert_eq!(g.jacobian_pattern().map(|p| p.len()), Some(16));
    for y in [[0.0; 4], [0.3, -0.2, 0.1, 0.4], [-1.0, 2.0, 0.05, -0.7]] {
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        g.rhs(0.5, &y, &mut a).unwrap();
        d.rhs(0.5, &y, &mut b).unwrap();
        for i in 0..4 {
            assert_eq!(a[i].to_bits(), b[i].to_bits(), "rhs[{i}] at {y:?}");
        }
        let (mut oa, mut ob) = ([0.0; 6], [0.0; 6]);
        g.outputs(0.5, &y, &mut oa).unwrap();
        d.outputs(0.5, &y, &mut ob).unwrap();
        for i in 0..6 {
            assert_eq!(oa[i].to_bits(), ob[i].to_bits(), "output {i} at {y:?}");
        }
    }
}
