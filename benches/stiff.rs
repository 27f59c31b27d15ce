//! Large stiff systems (issue 7, item 5): what a RODAS4 step costs on a
//! chain of N mass–spring–damper cells (2 N states) with the banded LU the
//! runtime picks from the compile-time sparsity pattern, for N = 100,
//! 1 000, 10 000 and 100 000, against the dense LU for the small sizes
//! (the same model with its pattern hidden), and where the time goes
//! (Jacobian, factorisation, solves, right-hand sides). Prints the ratios
//! of time per step between sizes beside the size ratios (linearity).
//!
//! `cargo bench --bench stiff` (`-- --n 300,3000` for chosen sizes, `-- --tree`
//! for a binary tree of cells, which takes the sparse LU,
//! `-- --dense-max 1000` for the largest dense comparison).
//!
//! `-- --adaptive [--rtol R]`: whole adaptive runs instead of fixed steps, RODAS4
//! against BDF on the same pattern (banded or sparse), their cost and their
//! error against a tight RODAS4 run (sizes up to 1 000 cells).

// Index loops over small fixed-size state vectors read best as they are.
#![allow(clippy::needless_range_loop)]

mod common;

use bg_runtime::linalg::{bandwidth, invert, rcm, BandLu, DenseLu, SparseLu};
use bg_runtime::{simulate, LinearSolver, Method, Model, OutputTimes, SimResult, SolverOptions};
use bg_testkit::models::stiff_chain_text;
use bg_testkit::wrappers::NoPattern;
use common::{fmt_time, table};
use std::hint::black_box;
use std::time::Instant;

fn build(n: usize, tree: bool) -> bg_codegen::eval::Compiled {
    bg_testkit::evaluator_str("stiff_chain.bg", &stiff_chain_text(n, tree))
}

/// Fixed RODAS4 steps of h = 1e-4: the result of `1 + steps` steps and the
/// seconds per step, from the difference to a 1-step run (so the set-up
/// of the simulation, pattern and ordering, is not counted in the step).
fn run(m: &dyn Model, steps: usize) -> (SimResult, f64) {
    let h = 1e-4;
    let time = |k: usize| {
        let mut opts = SolverOptions::new(Method::Rodas, 0.0, k as f64 * h)
            .tol(1e-6, 1e-9)
            .output(OutputTimes::Times(vec![]));
        opts.fixed_step = Some(h);
        let t0 = Instant::now();
        let r = simulate(m, &opts);
        let t = t0.elapsed().as_secs_f64();
        assert!(r.error.is_none(), "{:?}", r.error);
        (r, t)
    };
    let (_, t1) = time(1);
    let (r, t) = time(1 + steps);
    let per = ((t - t1) / steps as f64).max(1e-9);
    (r, per)
}

/// Where a step's time goes: (Jacobian values, assemble + factorise,
/// 6 solves, 6 rhs), measured at the initial state with the solver's own
/// pieces.
/// The rhs and the Jacobian's values timed at the initial state: (rhs,
/// values, the pattern, the values).
fn rhs_and_values(
    m: &bg_codegen::eval::Compiled,
    reps: usize,
) -> (f64, f64, Vec<(usize, usize)>, Vec<f64>) {
    let n = m.n_states();
    let mut y = vec![0.0; n];
    m.initial_state(&mut y);
    let mut dy = vec![0.0; n];
    let t_rhs = common::time_runs(reps, || m.rhs(0.0, &y, &mut dy).is_ok());
    let pat = m.jacobian_pattern().expect("pattern");
    let mut vals = vec![0.0; pat.len()];
    let t_jac = common::time_runs(reps, || m.jacobian_values(0.0, &y, &mut vals).is_ok());
    (t_rhs, t_jac, pat, vals)
}

/// `W = 1e4·I − J` into a factor's storage, as RODAS assembles it.
fn assemble(w: &mut [f64], pos: &[usize], dpos: &[usize], vals: &[f64]) {
    for (&p, &v) in pos.iter().zip(vals) {
        w[p] = -v;
    }
    for &p in dpos {
        w[p] += 1e4;
    }
}

/// One solve with a vector of ones (refilled each time: repeated solves
/// would shrink it to subnormals).
fn solve_time(reps: usize, n: usize, mut solve: impl FnMut(&mut [f64])) -> f64 {
    let mut b = vec![1.0; n];
    let t = common::time_runs(reps, || {
        b.fill(1.0);
        solve(&mut b)
    });
    black_box(&b);
    t
}

fn pieces_banded(m: &bg_codegen::eval::Compiled, reps: usize) -> [f64; 4] {
    let n = m.n_states();
    let (t_rhs, t_jac, pat, vals) = rhs_and_values(m, reps);
    let perm = rcm(n, &pat);
    let inv = invert(&perm);
    let (kl, ku) = bandwidth(&pat, Some(&inv));
    let mut lu = BandLu::new(n, kl, ku);
    let pos: Vec<usize> = pat
        .iter()
        .map(|&(i, j)| lu.index(inv[i], inv[j]).unwrap())
        .collect();
    let dpos: Vec<usize> = (0..n).map(|a| lu.index(a, a).unwrap()).collect();
    let t_lu = common::time_runs(reps, || {
        lu.clear();
        assemble(lu.values_mut(), &pos, &dpos, &vals);
        lu.factor()
    });
    let mut b = vec![1.0; n];
    let mut tmp = vec![0.0; n];
    let t_solve = common::time_runs(reps, || {
        b.fill(1.0); // (repeated solves would shrink b to subnormals)
        for (t, &p) in tmp.iter_mut().zip(&perm) {
            *t = b[p];
        }
        lu.solve(&mut tmp);
        for (t, &p) in tmp.iter().zip(&perm) {
            b[p] = *t;
        }
    });
    black_box(&b);
    [t_jac, t_lu, 6.0 * t_solve, 6.0 * t_rhs]
}

fn pieces_sparse(m: &bg_codegen::eval::Compiled, reps: usize) -> [f64; 4] {
    let n = m.n_states();
    let (t_rhs, t_jac, pat, vals) = rhs_and_values(m, reps);
    let mut lu = SparseLu::analyse(n, &pat, usize::MAX).expect("sparse");
    let pos: Vec<usize> = pat.iter().map(|&(i, j)| lu.index(i, j).unwrap()).collect();
    let dpos: Vec<usize> = (0..n).map(|a| lu.index(a, a).unwrap()).collect();
    let t_lu = common::time_runs(reps, || {
        lu.clear();
        assemble(lu.values_mut(), &pos, &dpos, &vals);
        lu.factor()
    });
    let t_solve = solve_time(reps, n, |b| {
        lu.solve(b);
    });
    [t_jac, t_lu, 6.0 * t_solve, 6.0 * t_rhs]
}

fn pieces_dense(m: &bg_codegen::eval::Compiled, reps: usize) -> [f64; 4] {
    let n = m.n_states();
    let mut y = vec![0.0; n];
    m.initial_state(&mut y);
    let mut dy = vec![0.0; n];
    let t_rhs = common::time_runs(reps, || m.rhs(0.0, &y, &mut dy).is_ok());
    let mut jac = vec![0.0; n * n];
    let t_jac = common::time_runs(reps, || m.jacobian(0.0, &y, &mut jac).is_ok());
    let mut lu = DenseLu::new(n);
    let t_lu = common::time_runs(reps, || {
        for j in 0..n {
            for i in 0..n {
                *lu.at(i, j) = -jac[i * n + j];
            }
            *lu.at(j, j) += 1e4;
        }
        lu.factor()
    });
    let t_solve = solve_time(reps, n, |b| {
        lu.solve(b);
    });
    [t_jac, t_lu, 6.0 * t_solve, 6.0 * t_rhs]
}

fn solver_name(s: LinearSolver) -> String {
    match s {
        LinearSolver::None => "none".into(),
        LinearSolver::Dense => "dense".into(),
        LinearSolver::Banded { lower, upper } => format!("banded ({lower}, {upper})"),
        LinearSolver::Sparse { fill } => format!("sparse ({fill} in L, U)"),
    }
}

/// Adaptive runs over `[0, 0.02 s]` at rtol 1e-6 (`--rtol`), RODAS4 and BDF: time
/// (median of 3, in turn), work, and the largest error of the end state
/// against RODAS4 at rtol 1e-10 relative to the largest state (N ≤ 1 000).
fn adaptive(sizes: &[usize], tree: bool, bench: bool) {
    let t_end = 0.02;
    let rtol: f64 = common::arg("--rtol").map_or(1e-6, |s| s.parse().expect("--rtol R"));
    let opts = |method: Method, rtol: f64| {
        SolverOptions::new(method, 0.0, t_end)
            .tol(rtol, rtol * 1e-3)
            .output(OutputTimes::Times(vec![t_end]))
    };
    let mut rows = Vec::new();
    for &cells in sizes {
        let m = build(cells, tree);
        let n = m.n_states();
        let reference = (cells <= 1_000).then(|| simulate(&m, &opts(Method::Rodas, 1e-10)));
        let reps = if bench { 3 } else { 1 };
        let mut times = [Vec::new(), Vec::new()];
        let mut results = Vec::new();
        for _ in 0..reps {
            results.clear();
            for (k, method) in [Method::Rodas, Method::Bdf].into_iter().enumerate() {
                let t0 = Instant::now();
                let r = simulate(&m, &opts(method, rtol));
                times[k].push(t0.elapsed().as_secs_f64());
                assert!(r.error.is_none(), "{:?}", r.error);
                results.push(r);
            }
        }
        for (k, r) in results.iter().enumerate() {
            let t = &mut times[k];
            t.sort_by(f64::total_cmp);
            let err = reference.as_ref().map_or("–".to_string(), |rf| {
                let (a, b) = (r.traj.last_state().unwrap(), rf.traj.last_state().unwrap());
                let big = b.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
                let e = a
                    .iter()
                    .zip(b)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                format!("{:.1e}", e / big)
            });
            let st = r.stats;
            rows.push(vec![
                format!("{cells}"),
                format!("{n}"),
                if k == 0 { "rodas4" } else { "bdf" }.into(),
                solver_name(st.linear_solver),
                fmt_time(t[t.len() / 2]),
                format!("{}", st.steps),
                format!("{}", st.rhs_evals),
                format!("{}", st.jac_evals),
                format!("{}", st.factorizations),
                err,
            ]);
        }
    }
    println!(
        "## Adaptive runs on a {} of N cells, 0–20 ms at rtol {rtol:e}\n",
        if tree { "tree" } else { "chain" }
    );
    table(
        &[
            "N cells",
            "states n",
            "method",
            "linear solver",
            "time (median of 3)",
            "steps",
            "rhs",
            "Jacobians",
            "LU",
            "end-state error (of the largest state)",
        ],
        &rows,
    );
}

fn main() {
    let bench = common::bench_mode();
    let sizes: Vec<usize> = if let Some(n) = common::arg("--n") {
        n.split(',')
            .map(|s| s.parse().expect("--n N,N,…"))
            .collect()
    } else if bench {
        vec![100, 1_000, 10_000, 100_000]
    } else {
        vec![20, 40]
    };
    let dense_max: usize = common::arg("--dense-max")
        .map(|s| s.parse().expect("--dense-max N"))
        .unwrap_or(if bench { 1_000 } else { 40 });
    let tree = common::flag("--tree");
    if common::flag("--adaptive") {
        let sizes: Vec<usize> = match common::arg("--n") {
            Some(_) => sizes,
            None if bench => vec![100, 1_000, 10_000],
            None => sizes,
        };
        adaptive(&sizes, tree, bench);
        return;
    }
    let shape = if tree { "tree" } else { "chain" };
    let mut rows = Vec::new();
    let mut per_step = Vec::new(); // (cells, banded time/step, dense time/step)
    for &cells in &sizes {
        let t0 = Instant::now();
        let m = build(cells, tree);
        let t_build = t0.elapsed().as_secs_f64();
        let n = m.n_states();
        let nnz = m.jacobian_pattern().map_or(0, |p| p.len());
        // enough steps for about a second of banded work, at least 3
        let steps = if bench {
            (2_000_000 / n).clamp(3, 200)
        } else {
            2
        };
        let reps = if bench {
            (2_000_000 / n).clamp(3, 50)
        } else {
            1
        };
        let (rb, tb) = run(&m, steps);
        let t_setup = {
            let t0 = Instant::now();
            let pat = m.jacobian_pattern().expect("pattern");
            let inv = invert(&rcm(n, &pat));
            black_box(bandwidth(&pat, Some(&inv)));
            t0.elapsed().as_secs_f64()
        };
        let pb = match rb.stats.linear_solver {
            LinearSolver::Sparse { .. } => pieces_sparse(&m, reps),
            _ => pieces_banded(&m, reps),
        };
        let mut dense = None;
        if cells <= dense_max {
            let dsteps = if !bench {
                2
            } else if n <= 300 {
                20
            } else {
                2
            };
            let (rd, td) = run(&NoPattern(&m), dsteps);
            assert_eq!(rd.stats.linear_solver, LinearSolver::Dense);
            let pd = pieces_dense(&m, if n <= 300 { reps } else { 1 });
            dense = Some((rd, td, pd));
        }
        per_step.push((cells, tb, dense.as_ref().map(|d| d.1)));
        let mem = common::peak_rss().map_or("?".into(), |b| format!("{:.0} MB", b as f64 / 1e6));
        let mut row = |solver: String, t: f64, p: [f64; 4], st: usize| {
            rows.push(vec![
                format!("{cells}"),
                format!("{n}"),
                format!("{nnz}"),
                solver,
                fmt_time(t),
                fmt_time(t / n as f64),
                fmt_time(p[0]),
                fmt_time(p[1]),
                fmt_time(p[2]),
                fmt_time(p[3]),
                format!("{st}"),
            ]);
        };
        row(solver_name(rb.stats.linear_solver), tb, pb, rb.stats.steps);
        if let Some((rd, td, pd)) = &dense {
            row("dense".into(), *td, *pd, rd.stats.steps);
        }
        eprintln!(
            "N = {cells}: model built in {}, pattern + RCM once {}, {} / step ({:?}), peak RSS {mem}",
            fmt_time(t_build),
            fmt_time(t_setup),
            fmt_time(tb),
            rb.stats.linear_solver
        );
    }
    println!("## RODAS4 on a {shape} of N cells (fixed steps h = 1e-4)\n");
    table(
        &[
            "N cells",
            "states n",
            "Jacobian non-zeros",
            "linear solver (kl, ku)",
            "time / step",
            "per state",
            "Jacobian (eval)",
            "assemble + LU",
            "6 solves",
            "6 rhs",
            "steps run",
        ],
        &rows,
    );
    if per_step.len() >= 2 {
        let mut r = Vec::new();
        for w in per_step.windows(2) {
            let ((c0, t0, _), (c1, t1, _)) = (w[0], w[1]);
            let size = c1 as f64 / c0 as f64;
            r.push(vec![
                format!("{c0} → {c1}"),
                format!("{size:.0}×"),
                format!("{:.2}×", t1 / t0),
                format!("{:.2}", (t1 / t0).ln() / size.ln()),
            ]);
        }
        println!(
            "## {}: time per step between sizes (linear: ratio = size ratio, exponent 1)\n",
            if tree { "Sparse" } else { "Banded" }
        );
        table(
            &["sizes", "size ratio", "time / step ratio", "exponent"],
            &r,
        );
        let mut d = Vec::new();
        for &(c, tb, td) in &per_step {
            if let Some(td) = td {
                d.push(vec![format!("{c}"), format!("{:.0}×", td / tb)]);
            }
        }
        if !d.is_empty() {
            println!(
                "## Dense / {} time per step, same model\n",
                if tree { "sparse" } else { "banded" }
            );
            table(&["N cells", "dense / pattern"], &d);
        }
    }
}
