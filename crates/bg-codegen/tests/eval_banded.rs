//! The direct evaluator's sparsity pattern and Jacobian values, and RODAS4
//! with the banded LU on a compiled chain of mass–spring–damper cells:
//! against the dense path on the same model, and against the matrix
//! exponential of the chain's equations written down by hand.

use bg_codegen::eval::{compile, Compiled};
use bg_runtime::{simulate, LinearSolver, Method, Model, OutputTimes, SolverOptions};
use bg_testkit::models::stiff_chain_text;
use bg_testkit::wrappers::NoPattern;
use nalgebra::{DMatrix, DVector};

const F0: f64 = 1.0;
const B: f64 = 50.0;
const K: f64 = 1e7;

fn mass(i: usize) -> f64 {
    (1 + i % 7) as f64
}

fn build(n: usize) -> Compiled {
    build_shape(n, false)
}

fn build_shape(n: usize, tree: bool) -> Compiled {
    bg_testkit::evaluator_str("chain.bg", &stiff_chain_text(n, tree))
}

fn opts(t_end: f64, rtol: f64) -> SolverOptions {
    let mut o =
        SolverOptions::new(Method::Rodas, 0.0, t_end).output(OutputTimes::Every(t_end / 20.0));
    o.rtol = rtol;
    o.atol = vec![rtol * 1e-6];
    o
}

#[test]
fn pattern_and_values_agree_with_the_dense_jacobian() {
    let m = build(30);
    let n = m.n_states();
    let pat = m.jacobian_pattern().expect("a pattern");
    let mut y = vec![0.0; n];
    m.initial_state(&mut y);
    for (i, v) in y.iter_mut().enumerate() {
        *v += 1e-3 * (i as f64 + 1.0).sin();
    }
    let mut dense = vec![0.0; n * n];
    assert!(m.jacobian(0.0, &y, &mut dense).unwrap());
    let mut vals = vec![0.0; pat.len()];
    assert!(m.jacobian_values(0.0, &y, &mut vals).unwrap());
    let mut scattered = vec![0.0; n * n];
    let mut seen = std::collections::HashSet::new();
    for (&(i, j), &v) in pat.iter().zip(&vals) {
        assert!(i < n && j < n);
        assert!(seen.insert((i, j)), "({i}, {j}) twice");
        scattered[i * n + j] = v;
    }
    assert_eq!(scattered, dense);
    // the chain is banded: about 5 non-zeros per cell, not n²
    assert!(pat.len() <= 6 * 30, "{} entries", pat.len());
}

/// RODAS4 with the model's pattern against the same model without it (the
/// dense LU): the largest difference of the samples, of each state's range.
fn pattern_vs_dense(m: &Compiled) -> (LinearSolver, f64) {
    let o = opts(2e-3, 1e-8);
    let rb = simulate(m, &o);
    let rd = simulate(&NoPattern(m), &o);
    assert!(rb.is_ok() && rd.is_ok(), "{:?} {:?}", rb.error, rd.error);
    eprintln!("pattern: {:?}\ndense:  {:?}", rb.stats, rd.stats);
    assert_eq!(rd.stats.linear_solver, LinearSolver::Dense);
    let scale: Vec<f64> = (0..m.n_states())
        .map(|j| {
            rd.traj
                .states
                .iter()
                .map(|r| r[j].abs())
                .fold(0.0, f64::max)
                .max(1e-12)
        })
        .collect();
    let mut worst: f64 = 0.0;
    for (a, b) in rb.traj.states.iter().zip(&rd.traj.states) {
        for j in 0..a.len() {
            worst = worst.max((a[j] - b[j]).abs() / scale[j]);
        }
    }
    eprintln!("largest pattern − dense difference: {worst:e} of the state's range");
    (rb.stats.linear_solver, worst)
}

#[test]
fn banded_chain_equals_the_dense_chain() {
    let (solver, worst) = pattern_vs_dense(&build(100));
    assert!(matches!(
        solver,
        LinearSolver::Banded { lower, upper } if lower <= 4 && upper <= 4
    ));
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn sparse_tree_equals_the_dense_tree() {
    // a binary tree of 100 cells: the band is too wide, the sparse LU has
    // no fill (L and U hold the pattern's off-diagonal entries)
    let m = build_shape(100, true);
    let offdiag = m
        .jacobian_pattern()
        .unwrap()
        .iter()
        .filter(|(i, j)| i != j)
        .count();
    let (solver, worst) = pattern_vs_dense(&m);
    assert_eq!(solver, LinearSolver::Sparse { fill: offdiag });
    assert!(worst < 1e-9, "{worst:e}");
}

/// Hand-derived equations of the chain: states `p_i` (momentum of `m_i`)
/// and `q_i` (deflection of spring `k_i`), `v_i = p_i / m_i`,
/// `p_i' = e_i − b v_i − k q_i` with `e_0 = F0`, `e_i = k q_{i−1}`, and
/// `q_i' = v_i − v_{i+1}` (`v_N = 0`). Returns `(A, c)` of `y' = A y + c`
/// with `y = (p_0, q_0, p_1, q_1, …)`.
fn chain_equations(cells: usize) -> (DMatrix<f64>, DVector<f64>) {
    let n = 2 * cells;
    let (p, q) = (|i: usize| 2 * i, |i: usize| 2 * i + 1);
    let mut a = DMatrix::zeros(n, n);
    let mut c = DVector::zeros(n);
    for i in 0..cells {
        let mi = mass(i);
        if i == 0 {
            c[p(0)] = F0;
        } else {
            a[(p(i), q(i - 1))] = K;
        }
        a[(p(i), p(i))] = -B / mi;
        a[(p(i), q(i))] = -K;
        a[(q(i), p(i))] = 1.0 / mi;
        if i + 1 < cells {
            a[(q(i), p(i + 1))] = -1.0 / mass(i + 1);
        }
    }
    (a, c)
}

#[test]
fn banded_chain_matches_the_matrix_exponential() {
    let cells = 20; // 40 states: above the banded threshold
    let m = build(cells);
    let names = m.state_names();
    // map the compiled model's states to (p_i, q_i)
    let index = |name: &str| -> usize {
        for tok in name.split(|c: char| !c.is_ascii_alphanumeric()) {
            if let Some(i) = tok.strip_prefix('m').and_then(|d| d.parse::<usize>().ok()) {
                return 2 * i;
            }
            if let Some(i) = tok.strip_prefix('k').and_then(|d| d.parse::<usize>().ok()) {
                return 2 * i + 1;
            }
        }
        panic!("unexpected state name {name}")
    };
    let map: Vec<usize> = names.iter().map(|s| index(s)).collect();
    let mut sorted = map.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..2 * cells).collect::<Vec<_>>(), "{names:?}");

    let t_end = 5e-3;
    let o = opts(t_end, 1e-10);
    let r = simulate(&m, &o);
    assert!(r.is_ok(), "{:?}", r.error);
    assert!(matches!(r.stats.linear_solver, LinearSolver::Banded { .. }));

    // y(t) = exp(M t) (y0, 1) with M = [[A, c], [0, 0]]; y0 = 0 (at rest)
    let (a, c) = chain_equations(cells);
    let n = 2 * cells;
    let mut mm = DMatrix::zeros(n + 1, n + 1);
    mm.view_mut((0, 0), (n, n)).copy_from(&a);
    mm.view_mut((0, n), (n, 1)).copy_from(&c);
    let mut worst: f64 = 0.0;
    let mut scale = vec![0.0f64; n];
    let mut exact_all = Vec::new();
    for &t in &r.traj.times {
        let mut z0 = DVector::zeros(n + 1);
        z0[n] = 1.0;
        let z = (&mm * t).exp() * z0;
        for k in 0..n {
            scale[k] = scale[k].max(z[k].abs());
        }
        exact_all.push(z);
    }
    for (y, z) in r.traj.states.iter().zip(&exact_all) {
        for (s, &k) in map.iter().enumerate() {
            worst = worst.max((y[s] - z[k]).abs() / scale[k].max(1e-300));
        }
    }
    eprintln!("chain of {cells} cells vs exp(At): largest error {worst:e} of the range");
    assert!(worst < 1e-6, "{worst:e}");
}

/// The chain with each damper's law written for its flow, `f = e/b·(1 + e²/F0²)`,
/// where causality asks for the effort: a Newton block per cell, and the
/// analytic Jacobian goes through every block's sensitivities dz/dx (sparse
/// rows). Against central differences of the right-hand side (which solves
/// the blocks by Newton's method at each evaluation).
#[test]
fn jacobian_through_many_newton_blocks_matches_finite_differences() {
    let cells = 30;
    let text: String = stiff_chain_text(cells, false)
        .lines()
        .map(|l| {
            if l.starts_with("R b") {
                let name = l.split_whitespace().nth(1).unwrap();
                format!("R {name} {{ f = e / b * (1 + e * e / (F0 * F0)) }}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let sys = bg_testkit::system_str("newton_chain.bg", &text);
    assert_eq!(sys.newton.len(), cells, "a Newton block per damper");
    let m = compile(&sys);
    let n = m.n_states();
    // away from rest, so the cubic terms matter
    let y: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64 + 1.0).sin()).collect();
    let mut jac = vec![0.0; n * n];
    assert!(m.jacobian(0.0, &y, &mut jac).unwrap());
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut worst: f64 = 0.0;
    for j in 0..n {
        // the right-hand side solves each block to Newton's tolerance, whose
        // noise divided by h dominates below h = 1e-4 relative (6.5e-4 at
        // 1e-6, 6.6e-6 at 1e-4, 1.1e-6 at 1e-3): a wrong sensitivity errs
        // by O(1)
        let h = 1e-3 * y[j].abs().max(1e-3);
        let (mut yp, mut ym) = (y.clone(), y.clone());
        yp[j] += h;
        ym[j] -= h;
        m.rhs(0.0, &yp, &mut fp).unwrap();
        m.rhs(0.0, &ym, &mut fm).unwrap();
        for i in 0..n {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let an = jac[i * n + j];
            worst = worst.max((fd - an).abs() / an.abs().max(1.0));
        }
    }
    assert!(worst < 1e-5, "largest relative difference {worst:e}");
}
