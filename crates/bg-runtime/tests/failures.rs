//! Failure handling, recoverable errors, discontinuities.

use bg_runtime::{
    simulate, simulate_with, Method, OutputTimes, RhsError, SimErrorKind, SolverOptions,
};
use bg_testkit::models::FnModel;

const ALL: [Method; 5] = [
    Method::Rk4 { h: 0.01 },
    Method::Dopri5,
    Method::Rodas,
    Method::Bdf,
    Method::Auto,
];

fn decay_nan_after_half() -> FnModel {
    FnModel {
        name: "nan",
        names: vec!["x", "v"],
        y0: vec![1.0, 0.0],
        f: |t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = -y[0];
            dy[1] = if t >= 0.5 { f64::NAN } else { 0.0 };
            Ok(())
        },
        disc: vec![],
    }
}

#[test]
fn nan_rhs_reports_time_states_and_keeps_trajectory() {
    for m in ALL {
        let o = SolverOptions::new(m.clone(), 0.0, 1.0)
            .tol(1e-8, 1e-8)
            .output(OutputTimes::Every(0.1));
        let r = simulate(&decay_nan_after_half(), &o);
        let e = r.error.as_ref().expect("must fail");
        eprintln!("{m:?}: {}  ({:?})", e.message, r.stats);
        assert_eq!(
            e.kind,
            SimErrorKind::NonFinite {
                states: vec!["v".into()]
            }
        );
        assert!((e.time - 0.5).abs() < 1e-6, "time {}", e.time);
        assert!(e.message.contains('v') && e.message.contains("t = "));
        assert!(e.message.contains("h = "));
        // outputs 0.0 ... 0.4 plus the last good state
        let tr = &r.traj;
        assert_eq!(tr.len(), 6, "{:?}", tr.times);
        for (k, t) in tr.times.iter().take(5).enumerate() {
            assert!((t - 0.1 * k as f64).abs() < 1e-12);
            assert!((tr.states[k][0] - (-t).exp()).abs() < 1e-6);
        }
        assert_eq!(*tr.times.last().unwrap(), e.time);
        assert!(tr.states.iter().flatten().all(|v| v.is_finite()));
    }
}

#[test]
fn fatal_error_stops() {
    for m in ALL {
        let model = FnModel {
            name: "fatal",
            names: vec!["x"],
            y0: vec![1.0],
            f: |t: f64, y: &[f64], dy: &mut [f64]| {
                if t > 0.3 {
                    return Err(RhsError::Fatal("singular mass matrix".into()));
                }
                dy[0] = -y[0];
                Ok(())
            },
            disc: vec![],
        };
        let o = SolverOptions::new(m.clone(), 0.0, 1.0).output(OutputTimes::Every(0.1));
        let r = simulate(&model, &o);
        let e = r.error.expect("must fail");
        eprintln!("{m:?}: {}", e.message);
        assert_eq!(
            e.kind,
            SimErrorKind::RhsFatal("singular mass matrix".into())
        );
        assert!(e.time <= 0.3 && e.time > 0.1, "{}", e.time);
        assert!(r.traj.len() >= 3);
    }
}

#[test]
fn recoverable_error_rejects_and_halves() {
    // "Newton fails" when a stage value strays from the true solution by
    // more than 1e-3: a large first step is rejected, smaller ones pass.
    for m in [Method::Dopri5, Method::Rodas, Method::Bdf] {
        let model = FnModel {
            name: "recover",
            names: vec!["x"],
            y0: vec![1.0],
            f: |t: f64, y: &[f64], dy: &mut [f64]| {
                if (y[0] - (-t).exp()).abs() > 1e-3 {
                    return Err(RhsError::Recoverable("no convergence".into()));
                }
                dy[0] = -y[0];
                Ok(())
            },
            disc: vec![],
        };
        let mut o = SolverOptions::new(m.clone(), 0.0, 2.0).tol(1e-10, 1e-10);
        o.h0 = Some(1.0);
        let r = simulate(&model, &o);
        assert!(r.is_ok(), "{:?}", r.error);
        assert!(r.stats.rejected > 0);
        let y = r.traj.last_state().unwrap()[0];
        assert!((y - (-2f64).exp()).abs() < 1e-8);
    }
}

#[test]
fn too_many_steps_and_invalid_options() {
    let model = decay_nan_after_half();
    let mut o = SolverOptions::new(Method::Dopri5, 0.0, 0.4).tol(1e-12, 1e-12);
    o.max_steps = 5;
    let r = simulate(&model, &o);
    assert_eq!(r.error.unwrap().kind, SimErrorKind::TooManySteps);
    let mut o = SolverOptions::new(Method::Dopri5, 0.0, 0.4);
    o.atol = vec![1.0, 2.0, 3.0];
    let r = simulate(&model, &o);
    assert!(matches!(
        r.error.unwrap().kind,
        SimErrorKind::InvalidOptions(_)
    ));
}

#[test]
fn blow_up_fails_near_singularity() {
    // x' = x^2, x(0) = 1: x = 1/(1 - t) blows up at t = 1.
    for m in [Method::Dopri5, Method::Rodas, Method::Bdf] {
        let model = FnModel {
            name: "blowup",
            names: vec!["x"],
            y0: vec![1.0],
            f: |_t: f64, y: &[f64], dy: &mut [f64]| {
                dy[0] = y[0] * y[0];
                Ok(())
            },
            disc: vec![],
        };
        let o = SolverOptions::new(m.clone(), 0.0, 2.0).tol(1e-8, 1e-8);
        let r = simulate(&model, &o);
        let e = r.error.expect("must fail");
        eprintln!("{m:?}: {}", e.message);
        assert!((e.time - 1.0).abs() < 1e-3, "{}", e.time);
    }
}

/// x' = -x + u(t), u = step of height 1 at t = 1, x(0) = 0:
/// x = 0 for t < 1, 1 - exp(-(t - 1)) after.
fn step_model() -> FnModel {
    FnModel {
        name: "step",
        names: vec!["x"],
        y0: vec![0.0],
        f: |t: f64, y: &[f64], dy: &mut [f64]| {
            let u = if t >= 1.0 { 1.0 } else { 0.0 };
            dy[0] = -y[0] + u;
            Ok(())
        },
        disc: vec![1.0],
    }
}

#[test]
fn discontinuity_hit_exactly() {
    for m in [
        Method::Rk4 { h: 0.003 },
        Method::Dopri5,
        Method::Rodas,
        Method::Bdf,
        Method::Auto,
    ] {
        let o = SolverOptions::new(m.clone(), 0.0, 4.0)
            .tol(1e-10, 1e-12)
            .output(OutputTimes::Every(0.05));
        let r = simulate(&step_model(), &o);
        assert!(r.is_ok(), "{:?}", r.error);
        let mut worst: f64 = 0.0;
        for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
            let ex = if *t < 1.0 {
                0.0
            } else {
                1.0 - (-(t - 1.0)).exp()
            };
            worst = worst.max((y[0] - ex).abs());
        }
        eprintln!("{m:?}: worst error {worst:.3e}, {:?}", r.stats);
        assert!(worst < 1e-9, "{m:?}: {worst}");
        // the state at the jump is exactly 0 (u = 0 before it)
        let k = r.traj.times.iter().position(|&t| t == 1.0).unwrap();
        assert_eq!(r.traj.states[k][0], 0.0);
    }
}

#[test]
fn simulate_with_hands_over_the_samples_of_simulate() {
    // a run that succeeds (with a discontinuity) and one that fails
    for (model, t_end) in [(step_model(), 2.0), (decay_nan_after_half(), 1.0)] {
        for m in [
            Method::Rk4 { h: 0.01 },
            Method::Dopri5,
            Method::Tsit5,
            Method::Rodas,
            Method::Bdf,
            Method::Auto,
        ] {
            let o = SolverOptions::new(m.clone(), 0.0, t_end)
                .tol(1e-7, 1e-9)
                .output(OutputTimes::Every(0.07));
            let r = simulate(&model, &o);
            let mut y0 = vec![0.0; model.y0.len()];
            y0.copy_from_slice(&model.y0);
            let (mut times, mut states) = (Vec::new(), Vec::new());
            let (stats, error) = simulate_with(&model, &y0, &o, |t, y| {
                times.push(t);
                states.push(y.to_vec());
            });
            assert_eq!(times, r.traj.times, "{m:?}");
            assert_eq!(states, r.traj.states, "{m:?}");
            assert_eq!(stats, r.stats, "{m:?}");
            assert_eq!(error, r.error, "{m:?}");
        }
    }
}

/// A model without states (only inputs and outputs): every method runs to
/// the end and records the samples.
#[test]
fn a_model_without_states_runs_with_every_method() {
    fn none(_: f64, _: &[f64], _: &mut [f64]) -> Result<(), RhsError> {
        Ok(())
    }
    let m = FnModel {
        name: "empty",
        names: vec![],
        y0: vec![],
        f: none,
        disc: vec![0.5],
    };
    for method in [
        Method::Rk4 { h: 0.1 },
        Method::Dopri5,
        Method::Tsit5,
        Method::Rodas,
        Method::Bdf,
        Method::Auto,
    ] {
        let o = SolverOptions::new(method.clone(), 0.0, 1.0).output(OutputTimes::Every(0.25));
        let r = simulate(&m, &o);
        assert!(r.is_ok(), "{method:?}: {:?}", r.error);
        assert_eq!(r.traj.times, vec![0.0, 0.25, 0.5, 0.75, 1.0], "{method:?}");
    }
}

/// An output grid too fine for memory is refused before anything is
/// allocated: an error a library caller can read, not an aborted process.
#[test]
fn an_output_grid_over_the_row_limit_is_an_error() {
    let o = SolverOptions::new(Method::Dopri5, 0.0, 1e12).output(OutputTimes::Every(1e-6));
    // 1e12 / 1e-6 + 1 rows
    assert_eq!(o.output_rows(), Some(1e18 + 1.0));
    let r = simulate(&decay_nan_after_half(), &o);
    let e = r.error.as_ref().expect("must be refused");
    assert!(matches!(e.kind, SimErrorKind::InvalidOptions(_)), "{e:?}");
    assert!(e.message.contains("max_rows"), "{}", e.message);
    assert!(r.traj.times.len() <= 1);
    // raised, a grid of 101 rows runs
    let mut o = SolverOptions::new(Method::Dopri5, 0.0, 0.4).output(OutputTimes::Every(0.004));
    assert_eq!(o.output_rows(), Some(101.0));
    o.max_rows = 100;
    assert!(simulate(&decay_nan_after_half(), &o).error.is_some());
    o.max_rows = 101;
    let r = simulate(&decay_nan_after_half(), &o);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.traj.times.len(), 101);
}
