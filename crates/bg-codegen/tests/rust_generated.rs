//! The golden files of `tests/gen/` compiled into this test (under
//! `#![deny(warnings)]` via the crate lint settings below) and checked against
//! the reference semantics: `Arena::eval` and the direct evaluator
//! `eval::Compiled` (bit for bit), and hand-written equations.

#![deny(warnings)]

#[path = "gen/systems.rs"]
mod systems;

mod oscillator {
    include!("gen/oscillator.rs");
}
mod newton {
    include!("gen/newton.rs");
}
mod zoo {
    include!("gen/zoo.rs");
}
mod empty {
    include!("gen/empty.rs");
}

use bg_codegen::expr::Sym;
use bg_codegen::EquationSystem;
use bg_runtime::Model;

/// The value of each symbol at `(t, y)` with parameters `p` (no unknowns).
fn sym_values<'a>(t: f64, y: &'a [f64], p: &'a [f64]) -> impl Fn(Sym) -> f64 + 'a {
    move |s: Sym| match s {
        Sym::State(i) => y[i as usize],
        Sym::Param(i) => p[i as usize],
        Sym::Time => t,
        Sym::Unknown(_) => f64::NAN,
    }
}

fn reference_rhs(sys: &EquationSystem, t: f64, y: &[f64]) -> Vec<f64> {
    let p = sys.param_values();
    let env = sym_values(t, y, &p);
    sys.derivs
        .iter()
        .map(|&d| sys.arena.eval(d, &env))
        .collect()
}

fn reference_jac(sys: &EquationSystem, t: f64, y: &[f64]) -> Vec<f64> {
    let n = sys.states.len();
    let p = sys.param_values();
    let env = sym_values(t, y, &p);
    let mut j = vec![0.0; n * n];
    for &(r, c, e) in sys.jacobian.as_ref().unwrap() {
        j[r * n + c] = sys.arena.eval(e, &env);
    }
    j
}

/// Bit patterns, with every NaN the same (its sign and payload depend on
/// whether LLVM folded the operation at compile time).
fn bits(v: &[f64]) -> Vec<u64> {
    v.iter()
        .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
        .collect()
}

/// Generated model vs direct evaluator on a grid of points: rhs, outputs,
/// jacobian, energy, initial state, discontinuities — bit for bit.
fn agree_with_evaluator(sys: &EquationSystem, gen: &dyn Model, points: &[(f64, Vec<f64>)]) {
    let ev = bg_codegen::eval::compile(sys);
    let n = sys.states.len();
    assert_eq!(gen.n_states(), n);
    assert_eq!(gen.state_names(), sys.state_names());
    assert_eq!(gen.output_names(), sys.output_names());
    assert_eq!(gen.name(), sys.name);
    let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
    gen.initial_state(&mut a);
    ev.initial_state(&mut b);
    assert_eq!(bits(&a), bits(&b), "initial state");
    assert_eq!(bits(&gen.discontinuities()), bits(&ev.discontinuities()));
    for (t, y) in points {
        let (ra, rb) = (gen.rhs(*t, y, &mut a), ev.rhs(*t, y, &mut b));
        assert_eq!(
            ra.is_ok(),
            rb.is_ok(),
            "rhs at t={t} y={y:?}: {ra:?} vs {rb:?}"
        );
        if ra.is_ok() {
            assert_eq!(bits(&a), bits(&b), "rhs at t={t} y={y:?}: {a:?} vs {b:?}");
        }
        let m = sys.outputs.len();
        let (mut oa, mut ob) = (vec![0.0; m], vec![0.0; m]);
        if gen.outputs(*t, y, &mut oa).is_ok() {
            ev.outputs(*t, y, &mut ob).unwrap();
            assert_eq!(bits(&oa), bits(&ob), "outputs at t={t} y={y:?}");
        }
        let (mut ja, mut jb) = (vec![7.0; n * n], vec![7.0; n * n]);
        let (ha, hb) = (gen.jacobian(*t, y, &mut ja), ev.jacobian(*t, y, &mut jb));
        assert_eq!(ha, hb);
        if ha == Ok(true) {
            assert_eq!(bits(&ja), bits(&jb), "jacobian at t={t} y={y:?}");
            // the sparse form: each structural nonzero once, the dense
            // matrix exactly the pattern's entries
            let pat = gen.jacobian_pattern().expect("a pattern with the Jacobian");
            let mut uniq = pat.clone();
            uniq.sort_unstable();
            uniq.dedup();
            assert_eq!(uniq.len(), pat.len(), "pattern entries repeat");
            let mut vals = vec![f64::NAN; pat.len()];
            assert_eq!(gen.jacobian_values(*t, y, &mut vals), Ok(true));
            let mut dense = vec![0.0; n * n];
            for (&(i, j), &v) in pat.iter().zip(&vals) {
                assert!(i < n && j < n);
                dense[i * n + j] = v;
            }
            assert_eq!(bits(&dense), bits(&ja), "jacobian_values at t={t} y={y:?}");
            assert!(gen.jacobian_values(*t, y, &mut [0.0; 1000]).is_err());
        } else {
            assert!(gen.jacobian_pattern().is_none());
        }
        let (ea, eb) = (gen.energy(*t, y), ev.energy(*t, y));
        assert_eq!(ea.is_some(), eb.is_some());
        if let (Some(ea), Some(eb)) = (ea, eb) {
            assert_eq!(
                bits(&[ea.stored, ea.supplied, ea.dissipated]),
                bits(&[eb.stored, eb.supplied, eb.dissipated])
            );
        }
    }
}

fn grid() -> Vec<(f64, Vec<f64>)> {
    let mut v = vec![];
    for &t in &[0.0, 0.2, 0.25, 1.0, 3.7] {
        for &x in &[-1.5, -0.3, 0.0, 0.1, 0.5, 1.2, 2.5] {
            for &y in &[-0.7, 0.0, 0.3, 1.1] {
                v.push((t, vec![x, y]));
            }
        }
    }
    v
}

#[test]
fn oscillator_matches_hand_written_equations() {
    let m = oscillator::Model::default();
    let p = m.params();
    assert_eq!(
        (p.rig__act__m, p.k, p.c, p.t0, p.type_, p.Q_0),
        (2.0, 800.0, 0.1, 0.25, 1e-3, 0.01)
    );
    let mut y0 = [0.0; 2];
    m.initial_state(&mut y0);
    assert_eq!(y0, [0.01, 0.0]);
    let (q, pm) = (0.003, -0.4);
    let mut dy = [0.0; 2];
    for t in [0.0, 1.0] {
        m.rhs(t, &[q, pm], &mut dy).unwrap();
        let f = if t >= 0.25 { 1e-3 } else { 0.0 };
        let v = pm / 2.0;
        assert!((dy[0] - v).abs() < 1e-15);
        assert!((dy[1] - (f - 800.0 * q - 0.1 * v)).abs() < 1e-12);
    }
    assert_eq!(m.discontinuities(), vec![0.25]);
    let mut jac = [9.0; 4];
    assert_eq!(m.jacobian(0.0, &[q, pm], &mut jac), Ok(true));
    assert_eq!(jac, [0.0, 0.5, -800.0, -0.05]);
    assert_eq!(
        jac.to_vec(),
        reference_jac(&systems::oscillator(), 0.0, &[q, pm])
    );
    // parameters by dotted name
    let mut m2 = oscillator::MassSpring::new(oscillator::Params::default());
    m2.set("rig.act.m", 4.0).unwrap();
    assert_eq!(m2.params().get("rig.act.m"), Some(4.0));
    assert!(m2.set("nope", 1.0).is_err());
    assert_eq!(oscillator::Params::NAMES.len(), 6);
    m2.rhs(0.0, &[q, pm], &mut dy).unwrap();
    assert_eq!(dy[0], pm / 4.0);
    // the cached parameter-only terms (1/m here) follow the parameters
    m2.jacobian(0.0, &[q, pm], &mut jac).unwrap();
    assert_eq!(jac, [0.0, 0.25, -800.0, -0.025]);
    let mut p4 = m2.params().clone();
    p4.set("rig.act.m", 2.0).unwrap();
    m2.set_params(p4);
    assert_eq!(m2, m);
    m2.jacobian(0.0, &[q, pm], &mut jac).unwrap();
    assert_eq!(jac, [0.0, 0.5, -800.0, -0.05]);
    assert!(m.jacobian(0.0, &[q, pm], &mut [0.0; 3]).is_err());
    // wrong lengths are errors, not panics
    assert!(m.rhs(0.0, &[1.0], &mut dy).is_err());
    assert!(m.energy(0.0, &[1.0]).is_none());
}

#[test]
fn generated_rhs_matches_arena_eval() {
    let points = grid();
    for (sys, gen) in [
        (
            systems::oscillator(),
            &oscillator::Model::default() as &dyn Model,
        ),
        (systems::zoo(), &zoo::Model::default() as &dyn Model),
    ] {
        let mut dy = vec![0.0; sys.states.len()];
        for (t, y) in &points {
            gen.rhs(*t, y, &mut dy).unwrap();
            let r = reference_rhs(&sys, *t, y);
            assert_eq!(
                bits(&dy),
                bits(&r),
                "{} at t={t} y={y:?}: {dy:?} vs {r:?}",
                sys.name
            );
            let mut j = vec![0.0; sys.states.len().pow(2)];
            gen.jacobian(*t, y, &mut j).unwrap();
            assert_eq!(bits(&j), bits(&reference_jac(&sys, *t, y)));
        }
    }
}

#[test]
fn generated_models_agree_with_direct_evaluator() {
    let points = grid();
    agree_with_evaluator(
        &systems::oscillator(),
        &oscillator::Model::default(),
        &points,
    );
    agree_with_evaluator(&systems::zoo(), &zoo::Model::default(), &points);
    agree_with_evaluator(&systems::newton(), &newton::Model::default(), &points);
    agree_with_evaluator(
        &systems::empty_model(),
        &empty::Model::default(),
        &[(0.0, vec![])],
    );
}

#[test]
fn newton_blocks_solve_their_residuals() {
    let m = newton::NewtonPair::default();
    let mut dy = [0.0; 2];
    let mut out = [0.0; 2];
    for x in [-3.0, -0.5, 0.0, 0.7, 10.0] {
        m.rhs(0.5, &[x, 2.0], &mut dy).unwrap();
        m.outputs(0.5, &[x, 2.0], &mut out).unwrap();
        let (z, w) = (out[0], out[1]);
        assert!((z + z * z * z - x).abs() <= 1e-12 * (1.0 + x.abs()));
        assert!((w - 0.5 * (z + w).tanh() - 0.3).abs() < 1e-12);
        assert_eq!(dy[0], 0.5f64.sin() - z);
    }
    // a state where the residual is NaN: a recoverable error naming the block
    let e = m.rhs(0.0, &[f64::NAN, 1.0], &mut dy).unwrap_err();
    match e {
        bg_runtime::RhsError::Recoverable(msg) => {
            assert!(msg.contains("effort of bond a -> {b}"), "{msg}")
        }
        other => panic!("{other:?}"),
    }
    assert!(m.energy(0.0, &[0.0, 0.0]).is_none());
    let mut jac = [0.0; 4];
    assert_eq!(m.jacobian(0.0, &[0.0, 0.0], &mut jac), Ok(false));
}

/// The division by the mass is a product with its hoisted reciprocal,
/// which follows the parameter.
#[test]
fn hoisted_reciprocals_follow_the_parameters() {
    let mut m = oscillator::Model::default();
    m.set("rig.act.m", 4.0).unwrap();
    let mut dy = [0.0; 2];
    m.rhs(0.0, &[0.003, -0.4], &mut dy).unwrap();
    assert_eq!(dy[0], -0.4 / 4.0);
}
