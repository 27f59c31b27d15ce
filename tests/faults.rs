//! Runtime faults (issue 8): each numerical failure gives an error naming
//! the time, the step and the variables involved, the results up to the
//! failure are written, and the exit status (3) tells it apart from success.
//! Also: the documented exit codes, Ctrl-C cancellation (library level) and
//! sweeps that keep the successful runs.

use std::path::PathBuf;
use std::process::Output;

mod common;

use common::{bgc, tmp, write};

fn run(model: &PathBuf, extra: &[&str]) -> (Output, PathBuf) {
    let csv = model.with_extension("csv");
    let _ = std::fs::remove_file(&csv);
    let out = bgc()
        .arg("run")
        .arg(model)
        .arg("-o")
        .arg(&csv)
        .args(extra)
        .output()
        .unwrap();
    (out, csv)
}

/// The last time in a results file, and its number of rows.
fn last_time(csv: &PathBuf) -> (f64, usize) {
    let text = std::fs::read_to_string(csv).expect("results written");
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let t = rows
        .last()
        .and_then(|r| r.split(',').next())
        .and_then(|x| x.parse().ok())
        .expect("a row");
    (t, rows.len())
}

/// Exit 3, the message names time, step and `vars`; results up to `t_fail`.
fn assert_fault(name: &str, text: &str, t_fail: f64, vars: &[&str]) -> String {
    let m = write(&format!("{name}.bg"), text);
    let (out, csv) = run(&m, &[]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(3), "{name}: {err}");
    assert!(err.contains("error: simulation failed"), "{name}: {err}");
    assert!(err.contains("t = "), "{name}: no time in {err}");
    assert!(err.contains("h = "), "{name}: no step in {err}");
    for v in vars {
        assert!(err.contains(v), "{name}: `{v}` not named in {err}");
    }
    assert!(err.contains("results up to t = "), "{name}: {err}");
    let (t, rows) = last_time(&csv);
    assert!(
        (t - t_fail).abs() < 1e-3 * t_fail.max(1.0),
        "{name}: last time {t}"
    );
    assert!(rows > 10, "{name}: {rows} rows");
    err
}

#[test]
fn nan_from_sqrt_of_a_negative() {
    assert_fault(
        "sqrt_negative",
        "param t1 = 0.5 [s]\nparam a = 1 [1/s]\nMSf pump = sqrt(a * (t1 - t))\n0 n\nC c = 1\npump -> n\nn -> c\noutput q = q(c)\nsim { t_end = 1, dt_out = 0.01 }\n",
        0.5,
        &["c.q", "non-finite"],
    );
}

#[test]
fn infinity_from_ln_of_zero() {
    assert_fault(
        "ln_zero",
        "param t1 = 0.5 [s]\nparam a = 1 [1/s]\nMSf pump = ln(max(a * (t1 - t), 0))\n0 n\nC c = 1\npump -> n\nn -> c\nsim { t_end = 1, dt_out = 0.01, solver = dopri5 }\n",
        0.5,
        &["c.q", "non-finite"],
    );
}

#[test]
fn step_underflow_at_a_finite_time_blow_up() {
    // x' = x^2, x(0) = 1: x = 1 / (1 - t) blows up at t = 1
    assert_fault(
        "blow_up",
        "param a = 1 [1/s]\nstate x = 1\nder(x) = a * x^2\nC c = 1\nMSe s = x\n0 n\ns -> n\nn -> c\noutput y = x\nsim { t_end = 2, dt_out = 0.01 }\n",
        1.0,
        &["step size underflow", "x"],
    );
}

#[test]
fn newton_failure_in_an_algebraic_loop() {
    // the relief must give its pressure from the imposed flow Q0 - a t, but
    // f = e^2 + 0.1 e + 1 has no root once the flow is below 1 - 0.0025
    let err = assert_fault(
        "newton",
        "param Q0 = 2\nparam a = 1 [1/s]\nMSf pump = Q0 - a * t\n1 j\nR relief { f = e^2 + 1 + 0.1 * e }\n0 n\nC chamber = 1\npump -> j\nj -> relief\nj -> n\nn -> chamber\noutput p = e(n)\nsim { t_end = 2, dt_out = 0.01 }\n",
        1.0025,
        &["Newton", "relief"],
    );
    assert!(err.contains("did not converge"), "{err}");
}

#[test]
fn singular_mass_matrix_from_derivative_causality() {
    // M = 1 + m1 cos(w t) / m2 vanishes at t = 2 pi / 3
    let err = assert_fault(
        "singular_m",
        "param w = 1 [1/s]\nparam m1 = 2 [kg]\nparam m2 = 1 [kg]\nparam k = 100 [N/m]\n1 a\n1 b\nI mass1 { p = m1 * cos(w * t) * f }\nI mass2 = m2\nC spring = 1 / k { init q = 0.01 }\nTF lever = 1\na |-> mass1\na -> spring\nb -> lever -> a\nb ->| mass2\noutput x = q(spring)\nsim { t_end = 3, dt_out = 0.01 }\n",
        2.0 * std::f64::consts::PI / 3.0,
        &["mass2.p"],
    );
    assert!(err.contains("singular"), "{err}");
}

const OK_MODEL: &str = "param m = 1 [kg]\nparam k = 4 [N/m]\n1 v\nI mass = m\nC spring = 1 / k { init q = 0.1 }\nv -> mass\nv -> spring\noutput x = q(spring)\nsim { t_end = 1, dt_out = 0.01 }\n";

#[test]
fn exit_codes() {
    let ok = write("ok.bg", OK_MODEL);
    let (out, csv) = run(&ok, &["-q"]);
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(last_time(&csv).0, 1.0);
    // model error: 1
    let bad = write("bad.bg", "param m = 0 [kg]\n1 v\nI mass = m\nv -> mass\n");
    let (out, _) = run(&bad, &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("E0702") && err.contains("bad.bg:3:3"), "{err}");
    // a --set that makes the model singular is a model error too
    let (out, _) = run(&ok, &["--set", "k=0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("division by zero"));
    // usage: 2
    let (out, _) = run(&ok, &["--set", "k"]);
    assert_eq!(out.status.code(), Some(2));
    let out = bgc().arg("run").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    // output file: 4 (a folder that cannot exist: its parent is a file)
    let out = bgc()
        .arg("run")
        .arg(&ok)
        .args(["-o", "/dev/null/x.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4));
    // documented in --help
    let out = bgc().arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for code in ["0 ", "1 ", "2 ", "3 ", "4 ", "130 "] {
        assert!(
            help.contains(&format!("  {code}")),
            "{code} not in --help:\n{help}"
        );
    }
}

#[test]
fn sweep_keeps_the_runs_that_succeeded() {
    // Q0 = 2 runs to the end; Q0 = 0.5 fails (no root for the relief)
    let m = write(
        "sweep.bg",
        "param Q0 = 2\nparam a = 0.1 [1/s]\nMSf pump = Q0 - a * t\n1 j\nR relief { f = e^2 + 1 + 0.1 * e }\n0 n\nC chamber = 1\npump -> j\nj -> relief\nj -> n\nn -> chamber\noutput p = e(n)\nsim { t_end = 1, dt_out = 0.01 }\n",
    );
    let table = tmp("sweep.csv");
    let out = bgc()
        .arg("sweep")
        .arg(&m)
        .args(["--set", "Q0=2,0.5,3", "-o"])
        .arg(&table)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    let text = std::fs::read_to_string(&table).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{text}");
    assert_eq!(
        rows.iter().filter(|r| r.contains("failed")).count(),
        1,
        "{text}"
    );
}

// ---- cancellation (library level; no real signals) ----

fn slow_model() -> bg_codegen::eval::Compiled {
    let p = bg_codegen::build::pipeline_str("slow.bg", OK_MODEL, None).expect("compiles");
    bg_codegen::eval::compile(&p.system)
}

#[test]
fn cancel_flag_set_before_the_run_stops_at_once() {
    let m = slow_model();
    let flag = bg_runtime::CancelFlag::new();
    flag.cancel();
    let mut o = bg_runtime::SolverOptions::new(bg_runtime::Method::Rk4 { h: 1e-3 }, 0.0, 1.0);
    o.cancel = Some(flag);
    let r = bg_runtime::simulate(&m, &o);
    let e = r.error.expect("cancelled");
    assert_eq!(e.kind, bg_runtime::SimErrorKind::Cancelled);
    assert_eq!(e.time, 0.0);
    assert_eq!(r.traj.len(), 1, "the initial sample is kept");
}

/// A model that raises the cancel flag itself after a given number of rhs
/// evaluations, as a Ctrl-C would in the middle of a run (deterministic,
/// unlike a timer on a loaded machine).
struct CancelAfter {
    inner: bg_codegen::eval::Compiled,
    flag: bg_runtime::CancelFlag,
    calls: std::cell::Cell<usize>,
    after: usize,
}

impl bg_runtime::Model for CancelAfter {
    bg_testkit::forward_model!(inner => name, n_states, state_names, initial_state);
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), bg_runtime::RhsError> {
        self.calls.set(self.calls.get() + 1);
        if self.calls.get() == self.after {
            self.flag.cancel();
        }
        self.inner.rhs(t, y, dy)
    }
}

#[test]
fn cancel_flag_raised_during_the_run_keeps_the_trajectory() {
    use bg_runtime::Model as _;
    let flag = bg_runtime::CancelFlag::new();
    let m = CancelAfter {
        inner: slow_model(),
        flag: flag.clone(),
        calls: std::cell::Cell::new(0),
        after: 4 * 5000,
    };
    // RK4 (4 rhs calls a step) with h = 1e-5 on [0, 1]: cancelled after ~5000 steps
    let mut o = bg_runtime::SolverOptions::new(bg_runtime::Method::Rk4 { h: 1e-5 }, 0.0, 1.0)
        .output(bg_runtime::OutputTimes::Every(1e-3));
    o.cancel = Some(flag);
    let r = bg_runtime::simulate(&m, &o);
    let e = r.error.expect("cancelled");
    assert_eq!(e.kind, bg_runtime::SimErrorKind::Cancelled);
    assert!(e.time > 0.04 && e.time < 0.06, "{}", e.time);
    assert!(e.message.contains("interrupted at t = "), "{}", e.message);
    assert!(r.traj.len() > 40, "{} samples", r.traj.len());
    assert_eq!(*r.traj.times.last().unwrap(), e.time);
    assert!(r.traj.states.iter().flatten().all(|v| v.is_finite()));
    assert!(m.n_states() > 0);
}

#[test]
fn newton_failure_in_a_coupled_algebraic_loop() {
    // the pump's flow Q0 - a t feeds node a, which drains through r4 and,
    // through r2 (f = e + e^3), node b, which drains through r3; r3 and r4
    // have f = h(e) = e^2 + 0.1 e + 1, so the two node efforts are one
    // coupled block. The balances have a solution only while Q0 - a t is
    // above min over e_b of h(e_a) + h(e_b), with e_a = e_b + g^-1(h(e_b)),
    // g(x) = x + x^3: the fold, found here by a ternary search.
    let h = |e: f64| e * e + 1.0 + 0.1 * e;
    let g_inv = |y: f64| {
        let (mut lo, mut hi) = (-10.0, 10.0);
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if m + m * m * m < y {
                lo = m;
            } else {
                hi = m;
            }
        }
        0.5 * (lo + hi)
    };
    let q = |b: f64| h(b + g_inv(h(b))) + h(b);
    let (mut lo, mut hi) = (-1.0, 1.0);
    for _ in 0..200 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if q(m1) < q(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let t_fold = 4.0 - q(0.5 * (lo + hi));
    let err = assert_fault(
        "coupled_newton",
        "param Q0 = 4\nparam a = 1 [1/s]\nMSf pump = Q0 - a * t\n0 na, nb\n1 j2\nR r2 { f = e + e^3 }\nR r3 { f = e^2 + 1 + 0.1 * e }\nR r4 { f = e^2 + 1 + 0.1 * e }\npump -> na\nna -> j2 -> nb\nj2 -> r2\nna -> r4\nnb -> r3\nstate x = 0\nder(x) = e(na)\noutput p_a = e(na)\nsim { t_end = 4, dt_out = 0.01 }\n",
        t_fold,
        &["Newton", "coupled loop", "`r3`", "`r4`", "‖R‖ = ", "at z = ["],
    );
    assert!(err.contains("did not converge"), "{err}");
}
