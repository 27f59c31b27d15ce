//! RODAS4 with the sparse LU (patterns a band does not fit), against a
//! closed-form solution.
//!
//! The model is stiff heat conduction on a complete binary tree of `n`
//! nodes, `y' = −c (L + g I) y` with `L` the tree's graph Laplacian and a
//! leak `g` to ground. `A = −c (L + g I)` is symmetric, so
//! `y(t) = V e^{Λt} Vᵀ y(0)` from its eigendecomposition (nalgebra's
//! symmetric eigensolver, which shares nothing with the integrator). A
//! binary tree's reverse Cuthill–McKee bandwidth is about the width of its
//! widest level, so the band does not fit and RODAS takes the sparse LU;
//! a tree has no fill under the minimum-degree ordering.

use bg_runtime::{simulate, LinearSolver, Method, Model, OutputTimes, RhsError, SolverOptions};
use nalgebra::DMatrix;

struct Tree {
    n: usize,
    c: f64,
    g: f64,
    /// `false`: no pattern (the dense path, with the dense Jacobian).
    pattern: bool,
}

impl Tree {
    /// With its sparsity pattern.
    fn new(n: usize, c: f64, g: f64) -> Self {
        Tree {
            n,
            c,
            g,
            pattern: true,
        }
    }
    /// `(i, j, value)` of `A`, each edge both ways, and the diagonal.
    fn entries(&self) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 0..self.n {
            let mut deg = 0.0;
            let mut nb = Vec::new();
            if i > 0 {
                nb.push((i - 1) / 2);
            }
            for ch in [2 * i + 1, 2 * i + 2] {
                if ch < self.n {
                    nb.push(ch);
                }
            }
            for &j in &nb {
                e.push((i, j, self.c));
                deg += 1.0;
            }
            e.push((i, i, -self.c * (deg + self.g)));
        }
        e
    }
    fn matrix(&self) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(self.n, self.n);
        for (i, j, v) in self.entries() {
            a[(i, j)] = v;
        }
        a
    }
    fn y0(&self, i: usize) -> f64 {
        // rough: excites the stiff modes
        1.0 + 0.5 * ((i * 7919) % 13) as f64 / 13.0
    }
    fn exact(&self, t: f64) -> Vec<f64> {
        let eig = self.matrix().symmetric_eigen();
        let y0 = nalgebra::DVector::from_iterator(self.n, (0..self.n).map(|i| self.y0(i)));
        let c = eig.eigenvectors.transpose() * y0;
        let e = nalgebra::DVector::from_iterator(
            self.n,
            (0..self.n).map(|k| c[k] * (eig.eigenvalues[k] * t).exp()),
        );
        (eig.eigenvectors * e).iter().copied().collect()
    }
}

impl Model for Tree {
    fn name(&self) -> &str {
        "tree"
    }
    fn n_states(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        (0..self.n).map(|i| format!("u{i}")).collect()
    }
    fn initial_state(&self, y: &mut [f64]) {
        for (i, v) in y.iter_mut().enumerate() {
            *v = self.y0(i);
        }
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy.fill(0.0);
        for (i, j, v) in self.entries() {
            dy[i] += v * y[j];
        }
        Ok(())
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        jac.fill(0.0);
        for (i, j, v) in self.entries() {
            jac[i * self.n + j] = v;
        }
        Ok(true)
    }
    fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> {
        self.pattern
            .then(|| self.entries().into_iter().map(|(i, j, _)| (i, j)).collect())
    }
    fn jacobian_values(&self, _t: f64, _y: &[f64], vals: &mut [f64]) -> Result<bool, RhsError> {
        for (v, (_, _, x)) in vals.iter_mut().zip(self.entries()) {
            *v = x;
        }
        Ok(true)
    }
}

fn run(m: &Tree, t_end: f64, rtol: f64) -> bg_runtime::SimResult {
    let mut o = SolverOptions::new(Method::Rodas, 0.0, t_end).output(OutputTimes::Times(vec![
        0.1 * t_end,
        0.5 * t_end,
        t_end,
    ]));
    o.rtol = rtol;
    o.atol = vec![rtol * 1e-3];
    simulate(m, &o)
}

#[test]
fn sparse_heat_tree_matches_the_closed_form() {
    // n = 255 (8 levels), c = 1e4: eigenvalues about −1e2 … −5e4 (stiff)
    let m = Tree::new(255, 1e4, 0.01);
    let r = run(&m, 0.05, 1e-8);
    assert!(r.is_ok(), "{:?}", r.error);
    // a tree: L and U hold the pattern's off-diagonal entries, no fill
    assert_eq!(
        r.stats.linear_solver,
        LinearSolver::Sparse {
            fill: 2 * (m.n - 1)
        }
    );
    let mut worst: f64 = 0.0;
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        for (a, b) in y.iter().zip(m.exact(*t)) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-6, "error {worst:e}");
}

#[test]
fn bdf_on_the_sparse_path_matches_the_closed_form() {
    let m = Tree::new(255, 1e4, 0.01);
    let mut o = SolverOptions::new(Method::Bdf, 0.0, 0.05)
        .output(OutputTimes::Times(vec![0.0125, 0.025, 0.05]));
    o.rtol = 1e-8;
    o.atol = vec![1e-11];
    let r = simulate(&m, &o);
    assert!(r.is_ok(), "{:?}", r.error);
    assert!(matches!(r.stats.linear_solver, LinearSolver::Sparse { .. }));
    let mut worst: f64 = 0.0;
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        for (a, b) in y.iter().zip(m.exact(*t)) {
            worst = worst.max((a - b).abs());
        }
    }
    eprintln!("tree, bdf: error {worst:e}, {:?}", r.stats);
    assert!(worst < 1e-6, "error {worst:e}");
}

#[test]
fn sparse_and_dense_agree() {
    let sparse = Tree::new(127, 1e3, 0.1);
    let dense = Tree {
        pattern: false,
        ..sparse
    };
    let (rs, rd) = (run(&sparse, 0.2, 1e-8), run(&dense, 0.2, 1e-8));
    assert!(rs.is_ok() && rd.is_ok());
    assert!(matches!(
        rs.stats.linear_solver,
        LinearSolver::Sparse { .. }
    ));
    assert_eq!(rd.stats.linear_solver, LinearSolver::Dense);
    // the same method, the matrix factorised two ways: the same steps, and
    // the solutions to round-off
    assert_eq!(rs.stats.steps, rd.stats.steps);
    for (a, b) in rs.traj.states.iter().zip(&rd.traj.states) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-11, "{x} vs {y}");
        }
    }
}

#[test]
fn a_large_tree_needs_no_state_limit() {
    // 8191 nodes: beyond the dense path's limit of 5000 states
    let m = Tree::new(8191, 1e3, 0.1);
    let r = run(&m, 0.01, 1e-6);
    assert!(r.is_ok(), "{:?}", r.error);
    assert!(matches!(r.stats.linear_solver, LinearSolver::Sparse { .. }));
    // 1ᵀL = 0, so the total obeys S' = −c g S exactly: S(t) = S(0) e^{−c g t}
    let s0: f64 = (0..m.n).map(|i| m.y0(i)).sum();
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let s: f64 = y.iter().sum();
        let exact = s0 * (-m.c * m.g * t).exp();
        assert!((s - exact).abs() <= 1e-6 * s0, "t = {t}: {s} vs {exact}");
    }
}
