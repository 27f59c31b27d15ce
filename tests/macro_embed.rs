//! (In the root package, so that the compile-fail cases of bg-macros, which
//! trybuild builds as a crate of their own, need not build the runtime.)
//! `bond_graph!` with an inline model and with a model file, checked against
//! hand-written equations.

use bg_runtime::Model as _;

mod msd_inline {
    bg_macros::bond_graph! {
        // mass-spring (no damper): q' = p/m, p' = -k q
        param m = 2 [kg]
        param k = 800 [N/m]
        I mass = m
        C spring = 1/k { init q = 0.01 }
        1 v
        v -> mass
        v -> spring
    }
}

mod msd_file {
    bg_macros::bond_graph!("crates/bg-macros/tests/models/msd.bg");
}

fn state_index(names: &[&str], suffix: &str) -> usize {
    names.iter().position(|n| n.ends_with(suffix)).unwrap()
}

#[test]
fn inline_model_matches_hand_written_equations() {
    let model = msd_inline::Model::default();
    assert_eq!(model.params().m, 2.0);
    assert_eq!(model.params().k, 800.0);
    let names = msd_inline::Model::STATE_NAMES;
    assert_eq!(names.len(), 2);
    let (iq, ip) = (state_index(names, ".q"), state_index(names, ".p"));
    let mut y = [0.0; 2];
    model.initial_state(&mut y);
    assert_eq!(y[iq], 0.01);
    assert_eq!(y[ip], 0.0);
    for (q, p) in [(0.01, 0.0), (-0.003, 0.7), (0.2, -1.5)] {
        let mut yy = [0.0; 2];
        yy[iq] = q;
        yy[ip] = p;
        let mut dy = [0.0; 2];
        model.rhs(0.0, &yy, &mut dy).unwrap();
        assert!((dy[iq] - p / 2.0).abs() <= 1e-15 * (1.0 + p.abs()));
        assert!((dy[ip] - (-q * 800.0)).abs() <= 1e-12 * (1.0 + q.abs()));
    }
}

#[test]
fn file_model_matches_hand_written_equations() {
    let mut model = msd_file::Model::default();
    model.set("b", 10.0).unwrap();
    let names = msd_file::Model::STATE_NAMES;
    let (iq, ip) = (state_index(names, ".q"), state_index(names, ".p"));
    let (q, p) = (0.004, 0.3);
    let mut yy = [0.0; 2];
    yy[iq] = q;
    yy[ip] = p;
    let mut dy = [0.0; 2];
    model.rhs(0.0, &yy, &mut dy).unwrap();
    let v = p / 2.0;
    assert!((dy[iq] - v).abs() < 1e-15);
    assert!((dy[ip] - (-800.0 * q - 10.0 * v)).abs() < 1e-12);
    let mut out = [0.0; 1];
    model.outputs(0.0, &yy, &mut out).unwrap();
    assert_eq!(out[0], q);
    assert_eq!(msd_file::Model::OUTPUT_NAMES, &["x"]);
}

mod ladder4 {
    bg_macros::bond_graph!("tests/models/ladder4.bg");
}

/// A coupled block of four unknowns in generated code: `bg_newton_vec`
/// finds the manufactured node efforts 4, 3, 2, 1 (tests/models/ladder4.bg),
/// and the model declares no analytic Jacobian.
#[test]
fn generated_coupled_block_of_four_solves_and_has_no_jacobian() {
    const { assert!(!ladder4::Model::HAS_JACOBIAN) };
    let model = ladder4::Model::default();
    let mut out = [0.0; 4];
    model.outputs(0.0, &[0.0], &mut out).unwrap();
    for (got, want) in out.iter().zip([4.0, 3.0, 2.0, 1.0]) {
        assert!((got - want).abs() <= 1e-12 * want, "{out:?}");
    }
    let mut jac = [0.0];
    assert!(!model.jacobian(0.0, &[0.0], &mut jac).unwrap());
    // the same iterates as the direct evaluator, bit for bit
    let direct = bg_testkit::evaluator_file("tests/models/ladder4.bg");
    for (t, x) in [(0.0, 0.0), (0.3, 0.25), (0.9, 0.6)] {
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        model.outputs(t, &[x], &mut a).unwrap();
        direct.outputs(t, &[x], &mut b).unwrap();
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "outputs at t = {t}"
        );
        let (mut da, mut db) = ([0.0], [0.0]);
        model.rhs(t, &[x], &mut da).unwrap();
        direct.rhs(t, &[x], &mut db).unwrap();
        assert_eq!(da[0].to_bits(), db[0].to_bits(), "rhs at t = {t}");
    }
}
