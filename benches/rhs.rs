//! Right-hand side and Jacobian per evaluation (issue 7, items 1 and 2).
//!
//! For P1 and H1: the generated Rust (the golden files `tests/golden/*.rs`, written by
//! `tests/golden.rs` with `BLESS=1`) against the sheet's equations written by hand in Rust
//! (`tests/reference`), and the direct evaluator of `bgc run`
//! (`bg_codegen::eval`) against the generated Rust. Every contender is
//! evaluated at the same 64 physical states taken along a simulated
//! trajectory (each in its own state variables: the generated code stores
//! chamber volumes and momenta, the hand-written code pressures and
//! velocities). Then the analytic Jacobian against forward differences of
//! the same right-hand side, and what a stiff run (RODAS4) saves with it.
//!
//! `cargo bench --bench rhs`; in test mode (`cargo test --bench rhs`) every
//! timing runs once.

// Index loops over small fixed-size state vectors read best as they are.
#![allow(clippy::needless_range_loop)]

mod common;
mod paper;

use paper::{gen_h1, gen_p1, reference};

use bg_runtime::{simulate, Method, Model, OutputTimes, RhsError, SolverOptions};
use bg_testkit::wrappers::RhsOnly;
use common::{compare, fmt_time, table, Budget};
use reference::{Params, Scenario};
use std::hint::black_box;

/// States sampled along a trajectory: generated-order states and the same
/// instants in the reference's variables (the models' outputs are exactly
/// the reference's states, in its order).
struct Samples<const N: usize> {
    t: Vec<f64>,
    gen: Vec<[f64; N]>,
    reference: Vec<[f64; N]>,
    /// Typical magnitude of each generated state (its range on the run).
    scale: Vec<f64>,
}

fn samples<const N: usize>(
    sys: &bg_codegen::EquationSystem,
    names: &[&str],
    t_end: f64,
    k: usize,
) -> Samples<N> {
    let model = bg_codegen::eval::compile(sys);
    let opts = SolverOptions::new(Method::Rodas, 0.0, t_end)
        .tol(1e-8, 1e-14)
        .output(OutputTimes::Every(t_end / k as f64));
    let r = simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    let scale = common::ranges(&r.traj.states);
    let mut s = Samples {
        t: Vec::new(),
        gen: Vec::new(),
        reference: Vec::new(),
        scale,
    };
    // Skip t = 0 (all at rest: not a representative state).
    let cols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| {
            r.traj
                .column(n)
                .unwrap_or_else(|| panic!("no output `{n}`"))
        })
        .collect();
    for i in 1..r.traj.len() {
        s.t.push(r.traj.times[i]);
        s.gen.push(r.traj.states[i].try_into().unwrap());
        s.reference.push(std::array::from_fn(|j| cols[j][i]));
    }
    s
}

/// Forward-difference Jacobian of `m` at (t, y), `f0 = f(t, y)` given, as
/// the runtime's RODAS does it (n extra right-hand sides).
#[allow(clippy::too_many_arguments)]
fn fd_jacobian<M: Model>(
    m: &M,
    t: f64,
    y: &[f64],
    f0: &[f64],
    scale: &[f64],
    yt: &mut [f64],
    ft: &mut [f64],
    jac: &mut [f64],
) -> Result<(), RhsError> {
    let n = y.len();
    let sq = f64::EPSILON.sqrt();
    yt.copy_from_slice(y);
    for j in 0..n {
        let mut d = sq * y[j].abs().max(scale[j]).max(f64::MIN_POSITIVE);
        let yj = y[j];
        yt[j] = yj + d;
        d = yt[j] - yj;
        m.rhs(t, yt, ft)?;
        for i in 0..n {
            jac[i * n + j] = (ft[i] - f0[i]) / d;
        }
        yt[j] = yj;
    }
    Ok(())
}

struct Row {
    rhs: Vec<String>,
    jac: Vec<String>,
}

/// Time the contenders of one model.
#[allow(clippy::too_many_arguments)]
fn bench_model<const N: usize, G: Model>(
    name: &str,
    names: &[&str],
    gen: &G,
    sys: &bg_codegen::EquationSystem,
    hand: impl Fn(f64, &[f64; N], &mut [f64; N]),
    hand_rt: impl Fn(f64, &[f64; N], &mut [f64; N]),
    s: &Samples<N>,
    budget: Budget,
) -> Row {
    let eval = bg_codegen::eval::compile(sys);
    let k = s.t.len() as f64;
    let onames = eval.output_names();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| onames.iter().position(|o| o == n).expect("output"))
        .collect();

    // Consistency: the hand-written derivatives equal d/dt of the generated
    // model's outputs along its own derivatives (outputs are linear in the
    // states here, so a difference quotient is exact to rounding).
    let (mut dev, mut mag) = ([0.0f64; N], [0.0f64; N]);
    for i in 0..s.t.len() {
        let (t, y) = (s.t[i], &s.gen[i]);
        let mut f = [0.0; N];
        gen.rhs(t, y, &mut f).unwrap();
        let no = eval.output_names().len();
        let (mut o0, mut o1, mut yp) = (vec![0.0; no], vec![0.0; no], [0.0; N]);
        let eps = 1e-7;
        for j in 0..N {
            yp[j] = y[j] + eps * f[j];
        }
        eval.outputs(t, y, &mut o0).unwrap();
        eval.outputs(t, &yp, &mut o1).unwrap();
        let (o0, o1): (Vec<f64>, Vec<f64>) = idx.iter().map(|&k| (o0[k], o1[k])).unzip();
        let mut fh = [0.0; N];
        hand(t, &s.reference[i], &mut fh);
        for j in 0..N {
            dev[j] = dev[j].max(((o1[j] - o0[j]) / eps - fh[j]).abs());
            mag[j] = mag[j].max(fh[j].abs());
        }
    }
    // Largest deviation of a derivative relative to its largest magnitude.
    let worst = (0..N)
        .map(|j| {
            if mag[j] > 0.0 {
                dev[j] / mag[j]
            } else {
                dev[j]
            }
        })
        .fold(0.0, f64::max);

    let mut f_hand = || {
        for (t, y) in s.t.iter().zip(&s.reference) {
            let mut dy = [0.0; N];
            hand(*t, black_box(y), &mut dy);
            black_box(&dy);
        }
    };
    let mut f_hand_rt = || {
        for (t, y) in s.t.iter().zip(&s.reference) {
            let mut dy = [0.0; N];
            hand_rt(*t, black_box(y), &mut dy);
            black_box(&dy);
        }
    };
    let mut f_gen = || {
        for (t, y) in s.t.iter().zip(&s.gen) {
            let mut dy = [0.0; N];
            let _ = gen.rhs(*t, black_box(y), &mut dy);
            black_box(&dy);
        }
    };
    let mut f_eval = || {
        for (t, y) in s.t.iter().zip(&s.gen) {
            let mut dy = [0.0; N];
            let _ = eval.rhs(*t, black_box(y), &mut dy);
            black_box(&dy);
        }
    };
    let tm = compare(
        budget,
        &mut [&mut f_hand, &mut f_hand_rt, &mut f_gen, &mut f_eval],
    );
    let (th, thr, tg, te) = (tm[0] / k, tm[1] / k, tm[2] / k, tm[3] / k);
    let rhs = vec![
        name.to_string(),
        fmt_time(th),
        fmt_time(thr),
        fmt_time(tg),
        fmt_time(te),
        format!("{:.2}×", tg / th),
        format!("{:.2}×", tg / thr),
        format!("{:.2}×", te / tg),
        format!("{worst:.0e}"),
    ];

    // Jacobians.
    let mut jac = vec![0.0; N * N];
    let mut jfd = vec![0.0; N * N];
    let (mut yt, mut ft) = (vec![0.0; N], vec![0.0; N]);
    // Accuracy of the differences against the analytic Jacobian (relative
    // to each row's largest entry).
    let mut jerrs: Vec<f64> = Vec::new();
    for (t, y) in s.t.iter().zip(&s.gen) {
        let mut jerr: f64 = 0.0;
        let mut f0 = [0.0; N];
        gen.rhs(*t, y, &mut f0).unwrap();
        assert!(
            gen.jacobian(*t, y, &mut jac).unwrap(),
            "{name}: no analytic Jacobian"
        );
        fd_jacobian(gen, *t, y, &f0, &s.scale, &mut yt, &mut ft, &mut jfd).unwrap();
        for i in 0..N {
            let row = (0..N).map(|j| jac[i * N + j].abs()).fold(0.0, f64::max);
            for j in 0..N {
                if row > 0.0 {
                    let e = (jac[i * N + j] - jfd[i * N + j]).abs() / row;
                    if e > 1e-3 && std::env::var_os("BGC_BENCH_DEBUG").is_some() {
                        eprintln!(
                            "{name}: t = {t}, J[{i}][{j}]: analytic {:e}, differences {:e}",
                            jac[i * N + j],
                            jfd[i * N + j]
                        );
                    }
                    jerr = jerr.max(e);
                }
            }
        }
        jerrs.push(jerr);
    }
    jerrs.sort_by(f64::total_cmp);
    let (jerr_med, jerr_max) = (jerrs[jerrs.len() / 2], jerrs[jerrs.len() - 1]);
    let mut j_an = || {
        let mut jac = [0.0; 64];
        for (t, y) in s.t.iter().zip(&s.gen) {
            let _ = gen.jacobian(*t, black_box(y), &mut jac[..N * N]);
            black_box(&jac);
        }
    };
    let mut j_fd = || {
        let (mut jac, mut yt, mut ft) = ([0.0; 64], [0.0; N], [0.0; N]);
        for (t, y) in s.t.iter().zip(&s.gen) {
            // f0 is at hand in a solver (it needs f(t, y) anyway).
            let f0 = [0.0; N];
            let _ = fd_jacobian(
                gen,
                *t,
                black_box(y),
                &f0,
                &s.scale,
                &mut yt,
                &mut ft,
                &mut jac[..N * N],
            );
            black_box(&jac);
        }
    };
    let mut j_ev = || {
        let mut jac = [0.0; 64];
        for (t, y) in s.t.iter().zip(&s.gen) {
            let _ = eval.jacobian(*t, black_box(y), &mut jac[..N * N]);
            black_box(&jac);
        }
    };
    let tj = compare(budget, &mut [&mut j_an, &mut j_fd, &mut j_ev]);
    let (ta, tf, tev) = (tj[0] / k, tj[1] / k, tj[2] / k);

    // A stiff run with and without the analytic Jacobian.
    let t_end = *s.t.last().unwrap();
    let mut opts = SolverOptions::new(Method::Rodas, 0.0, t_end)
        .tol(1e-6, 1e-6)
        .output(OutputTimes::Every(t_end / 100.0));
    opts.atol = common::atol_from_scale(1e-6, &s.scale);
    let with = simulate(gen, &opts);
    let without = simulate(&RhsOnly(gen), &opts);
    assert!(with.error.is_none() && without.error.is_none());
    let reps = if common::bench_mode() { 21 } else { 1 };
    let mut tw = 0.0;
    let mut two = 0.0;
    for _ in 0..reps.max(1) {
        // interleaved
        tw += common::time_runs(1, || simulate(gen, &opts).stats.steps);
        two += common::time_runs(1, || simulate(&RhsOnly(gen), &opts).stats.steps);
    }
    let jac = vec![
        name.to_string(),
        fmt_time(ta),
        fmt_time(tf),
        fmt_time(tev),
        format!("{:.2}×", tf / ta),
        format!("{jerr_med:.0e} / {jerr_max:.0e}"),
        format!(
            "{} / {} ({} J)",
            with.stats.rhs_evals, with.stats.steps, with.stats.jac_evals
        ),
        format!(
            "{} / {} ({} J)",
            without.stats.rhs_evals, without.stats.steps, without.stats.jac_evals
        ),
        format!(
            "{:.0}%",
            100.0 * (1.0 - with.stats.rhs_evals as f64 / without.stats.rhs_evals as f64)
        ),
        format!(
            "{} / {} = {:.2}×",
            fmt_time(two / reps as f64),
            fmt_time(tw / reps as f64),
            two / tw
        ),
    ];
    Row { rhs, jac }
}

/// One pass of a hand-written rhs over the samples (the sum of the
/// derivatives, so nothing is optimised away).
fn run_hand<const N: usize>(s: &Samples<N>, hand: impl Fn(f64, &[f64; N], &mut [f64; N])) -> f64 {
    let mut acc = 0.0;
    for (t, y) in s.t.iter().zip(&s.reference) {
        let mut dy = [0.0; N];
        hand(*t, black_box(y), &mut dy);
        acc += black_box(dy).iter().sum::<f64>();
    }
    acc
}

/// One pass of a model's rhs over the samples.
fn run_model<const N: usize, M: Model>(s: &Samples<N>, m: &M) -> f64 {
    let mut acc = 0.0;
    for (t, y) in s.t.iter().zip(&s.gen) {
        let mut dy = [0.0; N];
        let _ = m.rhs(*t, black_box(y), &mut dy);
        acc += black_box(dy).iter().sum::<f64>();
    }
    acc
}

fn main() {
    let budget = Budget::default_for_mode();
    let k = if common::bench_mode() { 64 } else { 8 };
    let p = Params::SHEET;
    // The same parameters as a value the compiler cannot see through, as in
    // a model whose parameters are set at run time (the generated `Model`).
    let p_rt = black_box(Params::SHEET);

    let sys_p1 = bg_testkit::system_file("models/scenarios/p1.bg");
    let sys_h1 = bg_testkit::system_file("models/scenarios/h1.bg");
    let s_p1: Samples<5> = samples(&sys_p1, &reference::pendulum::STATE_NAMES, 0.5, k);
    let s_h1: Samples<8> = samples(&sys_h1, &reference::hydraulic::STATE_NAMES, 0.3, k);
    let g_p1 = gen_p1::Model::default();
    let g_h1 = gen_h1::Model::default();

    // `--loop WHO:MODEL:REPS` (WHO = hand, hand-rt, gen or eval; MODEL = p1 or h1):
    // only that contender's loop over the samples, REPS times, for a cycle
    // counter (`perf stat -e cycles:u`; subtract a run with REPS = 0).
    if let Some(spec) = common::arg("--loop") {
        let parts: Vec<&str> = spec.split(':').collect();
        let reps: usize = parts.get(2).and_then(|r| r.parse().ok()).unwrap_or(1);
        let (ev1, ev2) = (
            bg_codegen::eval::compile(&sys_p1),
            bg_codegen::eval::compile(&sys_h1),
        );
        let mut acc = 0.0;
        for _ in 0..reps {
            match (parts[0], parts.get(1).copied()) {
                ("hand", Some("p1")) => {
                    acc += run_hand(&s_p1, |t, y, dy| {
                        reference::pendulum::rhs(&p, Scenario::P1, t, y, dy)
                    })
                }
                ("hand", Some("h1")) => {
                    acc += run_hand(&s_h1, |t, y, dy| reference::hydraulic::rhs(&p, t, y, dy))
                }
                ("hand-rt", Some("p1")) => {
                    acc += run_hand(&s_p1, |t, y, dy| {
                        reference::pendulum::rhs(black_box(&p_rt), Scenario::P1, t, y, dy)
                    })
                }
                ("hand-rt", Some("h1")) => {
                    acc += run_hand(&s_h1, |t, y, dy| {
                        reference::hydraulic::rhs(black_box(&p_rt), t, y, dy)
                    })
                }
                ("gen", Some("p1")) => acc += run_model(&s_p1, &g_p1),
                ("gen", Some("h1")) => acc += run_model(&s_h1, &g_h1),
                ("eval", Some("p1")) => acc += run_model(&s_p1, &ev1),
                ("eval", Some("h1")) => acc += run_model(&s_h1, &ev2),
                _ => panic!("--loop hand|hand-rt|gen|eval:p1|h1:REPS, not `{spec}`"),
            }
        }
        println!("{acc}");
        return;
    }

    let r1 = bench_model(
        "P1",
        &reference::pendulum::STATE_NAMES,
        &g_p1,
        &sys_p1,
        |t, y, dy| reference::pendulum::rhs(&p, Scenario::P1, t, y, dy),
        |t, y, dy| reference::pendulum::rhs(black_box(&p_rt), Scenario::P1, t, y, dy),
        &s_p1,
        budget,
    );
    let r2 = bench_model(
        "H1",
        &reference::hydraulic::STATE_NAMES,
        &g_h1,
        &sys_h1,
        |t, y, dy| reference::hydraulic::rhs(&p, t, y, dy),
        |t, y, dy| reference::hydraulic::rhs(black_box(&p_rt), t, y, dy),
        &s_h1,
        budget,
    );

    println!("## Right-hand side, per evaluation ({k} states along the run)\n");
    table(
        &[
            "model",
            "hand-written",
            "hand-written, parameters at run time",
            "generated",
            "direct eval",
            "generated / hand (goal ≤ 1.10)",
            "generated / hand, parameters at run time",
            "eval / generated (goal ≤ 5)",
            "max rel. diff. of derivatives",
        ],
        &[r1.rhs, r2.rhs],
    );
    println!("## Jacobian, per evaluation; RODAS4 at rtol 1e-6 with and without it\n");
    table(
        &[
            "model",
            "analytic (generated)",
            "fwd. differences of generated rhs",
            "analytic (direct eval)",
            "FD / analytic",
            "FD error: median / max",
            "rhs evals / steps, analytic J",
            "rhs evals / steps, FD J",
            "rhs evals saved",
            "run time FD / analytic",
        ],
        &[r1.jac, r2.jac],
    );
}
