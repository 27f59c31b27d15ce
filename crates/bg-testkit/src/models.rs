//! Small ODE test problems for the solvers (bg-runtime's tests): a model
//! made of a function, and a linear problem with a closed-form solution.

use bg_runtime::{Model, RhsError};

/// Right-hand side of a [`FnModel`].
pub type RhsFn = fn(f64, &[f64], &mut [f64]) -> Result<(), RhsError>;

/// A small function-backed model.
pub struct FnModel {
    pub name: &'static str,
    pub names: Vec<&'static str>,
    pub y0: Vec<f64>,
    pub f: RhsFn,
    pub disc: Vec<f64>,
}

impl Model for FnModel {
    fn name(&self) -> &str {
        self.name
    }
    fn n_states(&self) -> usize {
        self.y0.len()
    }
    fn state_names(&self) -> Vec<String> {
        self.names.iter().map(|s| s.to_string()).collect()
    }
    fn initial_state(&self, y: &mut [f64]) {
        y.copy_from_slice(&self.y0);
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        (self.f)(t, y, dy)
    }
    fn discontinuities(&self) -> Vec<f64> {
        self.disc.clone()
    }
}

/// Non-autonomous linear test problem with closed form:
/// a' = -a + sin t, a(0) = 1  ->  a = 1.5 e^{-t} + (sin t - cos t)/2
/// b' = -10 (b - cos t), b(0) = 0  ->  b = -(100/101) e^{-10 t} + (100 cos t + 10 sin t)/101
/// Also exposes an output `s = a + b`.
pub struct Linear {
    pub analytic_jac: bool,
}

impl Linear {
    pub fn exact(t: f64) -> [f64; 2] {
        let a = 1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos());
        let b = -(100.0 / 101.0) * (-10.0 * t).exp() + (100.0 * t.cos() + 10.0 * t.sin()) / 101.0;
        [a, b]
    }
}

impl Model for Linear {
    fn name(&self) -> &str {
        "linear"
    }
    fn n_states(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        vec!["a".into(), "b".into()]
    }
    fn initial_state(&self, y: &mut [f64]) {
        y[0] = 1.0;
        y[1] = 0.0;
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -y[0] + t.sin();
        dy[1] = -10.0 * (y[1] - t.cos());
        Ok(())
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        if !self.analytic_jac {
            return Ok(false);
        }
        jac.copy_from_slice(&[-1.0, 0.0, 0.0, -10.0]);
        Ok(true)
    }
    fn output_names(&self) -> Vec<String> {
        vec!["s".into()]
    }
    fn outputs(&self, _t: f64, y: &[f64], out: &mut [f64]) -> Result<(), RhsError> {
        out[0] = y[0] + y[1];
        Ok(())
    }
}

/// A stiff chain of `n` mass–spring–damper cells in the language (2 `n`
/// states): a force `F0 = 1` on the first cell, each cell a mass `1 + i % 7`
/// and a damper `b = 50` on one velocity, joined to its parent by a spring
/// `k = 1e7`; with `tree`, cell `i` hangs from cell `(i − 1) / 2` instead of
/// `i − 1` (a binary tree, whose band is as wide as its widest level: the
/// sparse LU). The chain of `benches/stiff.rs` and `eval_banded.rs`.
pub fn stiff_chain_text(n: usize, tree: bool) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(n * 120);
    s.push_str("param F0 = 1 [N]\nparam b = 50 [N*s/m]\nparam k = 1e7 [N/m]\nSe F = F0\n");
    for i in 0..n {
        let _ = writeln!(
            s,
            "1 v{i}\n0 n{i}\nI m{i} = {}\nR b{i} = b\nC k{i} = 1 / k",
            1 + i % 7
        );
        let parent = match i {
            0 => "F".to_string(),
            _ if tree => format!("n{}", (i - 1) / 2),
            _ => format!("n{}", i - 1),
        };
        let _ = writeln!(
            s,
            "{parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i} -> k{i}"
        );
    }
    s
}
