//! RODAS4 with the banded LU (models that give their Jacobian's sparsity
//! pattern), against a closed-form solution.
//!
//! The model is the stiff heat chain `y_i' = c (y_{i−1} − 2 y_i + y_{i+1})`,
//! `y_0 = y_{n+1} = 0`, whose exact solution is a sum of the discrete sine
//! modes: `λ_k = −4c sin²(kπ / (2(n+1)))`, `v_k(i) = sin(ikπ / (n+1))`, so
//! `y(t) = Σ_k a_k e^{λ_k t} v_k` with `a_k = 2/(n+1) Σ_i y_i(0) v_k(i)`.
//! The states are stored in a shuffled order, so that the solver has to
//! find the band itself (reverse Cuthill–McKee).

use bg_runtime::{
    simulate, LinearSolver, Method, Model, OutputTimes, RhsError, SimErrorKind, SolverOptions,
};
use std::f64::consts::PI;

#[derive(Clone, Copy, PartialEq)]
enum Jac {
    /// `jacobian_pattern` and `jacobian_values`.
    Values,
    /// `jacobian_pattern` only: grouped finite differences.
    PatternOnly,
    /// No pattern: the dense path (with the dense analytic Jacobian).
    Dense,
}

struct Heat {
    n: usize,
    c: f64,
    /// `slot[i]`: where chain node `i` (0-based) is stored in the state.
    slot: Vec<usize>,
    jac: Jac,
    /// Testing aid: this chain node's Jacobian row is NaN.
    nan_row: Option<usize>,
}

impl Heat {
    fn new(n: usize, c: f64, jac: Jac) -> Self {
        // a fixed scrambling permutation: i -> (i * p) mod n, p coprime to n
        let p = (n / 2..n).find(|p| gcd(*p, n) == 1).unwrap_or(1);
        Heat {
            n,
            c,
            slot: (0..n).map(|i| (i * p) % n.max(1)).collect(),
            jac,
            nan_row: None,
        }
    }
    fn y0_chain(&self, i: usize) -> f64 {
        // a smooth bump plus a rough part (excites the stiff modes)
        let x = (i + 1) as f64 / (self.n + 1) as f64;
        (PI * x).sin() + 0.3 * if i & 1 == 0 { 1.0 } else { -1.0 } * x * (1.0 - x)
    }
    /// The closed form at `t`, in storage order.
    fn exact(&self, t: f64) -> Vec<f64> {
        let n = self.n;
        let m = (n + 1) as f64;
        let mut y = vec![0.0; n];
        for k in 1..=n {
            let v = |i: usize| (((i + 1) * k) as f64 * PI / m).sin();
            let a: f64 = (0..n).map(|i| self.y0_chain(i) * v(i)).sum::<f64>() * 2.0 / m;
            let lam = -4.0 * self.c * (k as f64 * PI / (2.0 * m)).sin().powi(2);
            let e = a * (lam * t).exp();
            for i in 0..n {
                y[self.slot[i]] += e * v(i);
            }
        }
        y
    }
    /// Chain entries `(i, j, value)` of the Jacobian (chain numbering).
    fn entries(&self) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 0..self.n {
            if i > 0 {
                e.push((i, i - 1, self.c));
            }
            e.push((i, i, -2.0 * self.c));
            if i + 1 < self.n {
                e.push((i, i + 1, self.c));
            }
        }
        e
    }
    fn value(&self, i: usize, v: f64) -> f64 {
        if Some(i) == self.nan_row {
            f64::NAN
        } else {
            v
        }
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

impl Model for Heat {
    fn name(&self) -> &str {
        "heat"
    }
    fn n_states(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        let mut names = vec![String::new(); self.n];
        for i in 0..self.n {
            names[self.slot[i]] = format!("u{i}");
        }
        names
    }
    fn initial_state(&self, y: &mut [f64]) {
        for i in 0..self.n {
            y[self.slot[i]] = self.y0_chain(i);
        }
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        let s = &self.slot;
        for i in 0..self.n {
            let l = if i > 0 { y[s[i - 1]] } else { 0.0 };
            let r = if i + 1 < self.n { y[s[i + 1]] } else { 0.0 };
            dy[s[i]] = self.c * (l - 2.0 * y[s[i]] + r);
        }
        Ok(())
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        if self.jac != Jac::Dense {
            return Ok(false);
        }
        jac.fill(0.0);
        for (i, j, v) in self.entries() {
            jac[self.slot[i] * self.n + self.slot[j]] = self.value(i, v);
        }
        Ok(true)
    }
    fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> {
        (self.jac != Jac::Dense).then(|| {
            self.entries()
                .into_iter()
                .map(|(i, j, _)| (self.slot[i], self.slot[j]))
                .collect()
        })
    }
    fn jacobian_values(&self, _t: f64, _y: &[f64], vals: &mut [f64]) -> Result<bool, RhsError> {
        if self.jac != Jac::Values {
            return Ok(false);
        }
        for (v, (i, _, x)) in vals.iter_mut().zip(self.entries()) {
            *v = self.value(i, x);
        }
        Ok(true)
    }
}

fn opts(t_end: f64, rtol: f64) -> SolverOptions {
    opts_with(Method::Rodas, t_end, rtol)
}

fn opts_with(method: Method, t_end: f64, rtol: f64) -> SolverOptions {
    let mut o = SolverOptions::new(method, 0.0, t_end)
        .output(OutputTimes::Times(vec![0.25 * t_end, 0.5 * t_end]));
    o.rtol = rtol;
    o.atol = vec![rtol * 1e-3];
    o
}

/// Largest error over the samples, relative to the initial maximum (1).
fn max_err(m: &Heat, r: &bg_runtime::SimResult) -> f64 {
    let mut worst: f64 = 0.0;
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let ex = m.exact(*t);
        for (a, b) in y.iter().zip(&ex) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

#[test]
fn banded_heat_chain_matches_the_closed_form() {
    // n = 200, c = 1e4: eigenvalues from about −2.4 to −4e4 (stiff)
    for jac in [Jac::Values, Jac::PatternOnly, Jac::Dense] {
        let m = Heat::new(200, 1e4, jac);
        let r = simulate(&m, &opts(0.1, 1e-8));
        assert!(r.is_ok(), "{:?}", r.error);
        let e = max_err(&m, &r);
        eprintln!("heat {:?}: error {e:e}, {:?}", jac as u8, r.stats);
        assert!(e < 2e-7, "error {e:e}");
        match jac {
            Jac::Dense => {
                assert_eq!(r.stats.linear_solver, LinearSolver::Dense);
                assert_eq!(r.stats.fd_groups, 0);
            }
            _ => {
                assert_eq!(
                    r.stats.linear_solver,
                    LinearSolver::Banded { lower: 1, upper: 1 }
                );
                let groups = if jac == Jac::Values { 0 } else { 3 };
                assert_eq!(r.stats.fd_groups, groups);
            }
        }
    }
}

#[test]
fn bdf_on_the_banded_path_matches_the_closed_form() {
    let m = Heat::new(200, 1e4, Jac::Values);
    let r = simulate(&m, &opts_with(Method::Bdf, 0.1, 1e-8));
    assert!(r.is_ok(), "{:?}", r.error);
    let e = max_err(&m, &r);
    eprintln!("heat, bdf: error {e:e}, {:?}", r.stats);
    assert!(e < 2e-7, "error {e:e}");
    assert_eq!(
        r.stats.linear_solver,
        LinearSolver::Banded { lower: 1, upper: 1 }
    );
    // a linear problem: Newton never stalls, so the Jacobian is evaluated
    // only at the start and then every 50 steps by age
    assert_eq!(r.stats.jac_evals, 1 + r.stats.steps / 50, "{:?}", r.stats);
}

#[test]
fn banded_and_dense_agree() {
    let banded = Heat::new(100, 1e3, Jac::Values);
    let dense = Heat::new(100, 1e3, Jac::Dense);
    let o = opts(1.0, 1e-8);
    let (rb, rd) = (simulate(&banded, &o), simulate(&dense, &o));
    assert!(rb.is_ok() && rd.is_ok());
    assert!(matches!(
        rb.stats.linear_solver,
        LinearSolver::Banded { .. }
    ));
    assert_eq!(rd.stats.linear_solver, LinearSolver::Dense);
    // the same method on the same matrix, factorised two ways: the steps
    // taken agree and the solutions to round-off
    assert_eq!(rb.stats.steps, rd.stats.steps);
    for (a, b) in rb.traj.states.iter().zip(&rd.traj.states) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-12, "{x} vs {y}");
        }
    }
}

#[test]
fn no_state_limit_with_a_band() {
    // beyond the dense limit (5000 states): banded with a pattern, refused
    // without one
    let n = 6000;
    let m = Heat::new(n, 1.0, Jac::Values);
    let r = simulate(&m, &opts(0.5, 1e-6));
    assert!(r.is_ok(), "{:?}", r.error);
    let ex = m.exact(0.5);
    let e = r
        .traj
        .last_state()
        .unwrap()
        .iter()
        .zip(&ex)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(e < 1e-4, "error {e:e}");
    let d = Heat::new(n, 1.0, Jac::Dense);
    let r = simulate(&d, &opts(0.5, 1e-6));
    match r.error.map(|e| e.kind) {
        Some(SimErrorKind::InvalidOptions(m)) => assert!(m.contains("limited to 5000"), "{m}"),
        other => panic!("expected the dense limit, got {other:?}"),
    }
}

#[test]
fn non_finite_jacobian_entries_are_reported_on_the_banded_path() {
    let mut m = Heat::new(64, 10.0, Jac::Values);
    m.nan_row = Some(17);
    let r = simulate(&m, &opts(1.0, 1e-6));
    assert!(matches!(r.stats.linear_solver, LinearSolver::Banded { .. }));
    match r.error.map(|e| e.kind) {
        Some(SimErrorKind::NonFinite { states }) => assert_eq!(states, vec!["u17".to_string()]),
        other => panic!("expected a non-finite error, got {other:?}"),
    }
}
