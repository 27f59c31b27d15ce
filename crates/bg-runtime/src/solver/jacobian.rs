//! The Jacobian `∂f/∂y` (dense, or in the order of the model's sparsity pattern; the model's own or by
//! finite differences, one rhs per group of columns sharing no row) and `∂f/∂t`.

use super::linear::Lin;
use super::work::{Attempt, Work};
use crate::linalg::color_columns;
use crate::model::{Model, RhsError};

/// A Jacobian given by its sparsity pattern: values in pattern order and
/// what finite differences need, computed once per simulation.
pub(super) struct SparseJac {
    pub(super) pattern: Vec<(usize, usize)>,
    pub(super) vals: Vec<f64>,
    /// Columns of each finite-difference group (no two share a row);
    /// computed at the first finite-difference Jacobian (a model with
    /// `jacobian_values` never needs them).
    pub(super) groups: Vec<Vec<usize>>,
    /// The order the groups are coloured in: the band's (RCM) when the
    /// solver is banded, else the columns' (empty).
    pub(super) group_order: Vec<usize>,
    /// Pattern entries of column `j`: `col_ent[col_ptr[j]..col_ptr[j + 1]]`.
    pub(super) col_ptr: Vec<usize>,
    pub(super) col_ent: Vec<usize>,
    /// Finite-difference increment per column (scratch).
    pub(super) dj: Vec<f64>,
}

impl SparseJac {
    /// The finite-difference groups, once: a greedy colouring of the
    /// columns in [`SparseJac::group_order`].
    pub(super) fn colour(&mut self, n: usize) {
        if !self.groups.is_empty() || n == 0 {
            return;
        }
        let valid: Vec<(usize, usize)> = self
            .pattern
            .iter()
            .copied()
            .filter(|&(i, j)| i < n && j < n)
            .collect();
        let order: Vec<usize> = if self.group_order.is_empty() {
            (0..n).collect()
        } else {
            self.group_order.clone()
        };
        let (color, ncolors) = color_columns(n, &valid, &order);
        self.groups = vec![Vec::new(); ncolors];
        for &j in &order {
            self.groups[color[j]].push(j);
        }
    }
}

impl<M: Model + ?Sized> Work<'_, M> {
    /// Whether the Jacobian is kept dense in `jac` (`n × n`, row-major):
    /// with the dense LU, the only case `spectral_radius` can read.
    pub(super) fn dense_jac(&self) -> bool {
        self.n > 0 && matches!(self.lin, Lin::Dense(_))
    }

    pub(super) fn jacobian(&mut self, t: f64, y: &[f64], f0: &[f64]) -> Result<Attempt, RhsError> {
        self.stats.jac_evals += 1;
        if let Some(mut sp) = self.sp.take() {
            let r = self.sparse_jacobian(&mut sp, t, y, f0);
            self.sp = Some(sp);
            return r;
        }
        let n = self.n;
        if self.analytic_jac != Some(false) {
            let has = self.model.jacobian(t, y, &mut self.jac)?;
            self.analytic_jac = Some(has);
            if !has {
                self.stats.fd_groups = n;
            }
        }
        if self.analytic_jac != Some(true) {
            // Forward differences, column by column.
            let sq = f64::EPSILON.sqrt();
            let mut yt = std::mem::take(&mut self.ytmp);
            let mut ft = std::mem::take(&mut self.ftmp);
            yt.copy_from_slice(y);
            let mut res = Ok(());
            for j in 0..n {
                let scale = y[j].abs().max(self.atol[j] / self.rtol.max(f64::EPSILON));
                let mut d = sq * scale.max(f64::MIN_POSITIVE);
                let yj = y[j];
                yt[j] = yj + d;
                d = yt[j] - yj;
                if let Err(e) = self.eval(t, &yt, &mut ft) {
                    res = Err(e);
                    break;
                }
                for i in 0..n {
                    self.jac[i * n + j] = (ft[i] - f0[i]) / d;
                }
                yt[j] = yj;
            }
            self.ytmp = yt;
            self.ftmp = ft;
            res?;
        }
        if self.jac.iter().any(|v| !v.is_finite()) {
            let bad: Vec<usize> = (0..n)
                .filter(|&i| (0..n).any(|j| !self.jac[i * n + j].is_finite()))
                .collect();
            return Ok(Attempt::NonFinite(bad));
        }
        Ok(Attempt::Done(0.0))
    }

    /// The Jacobian in pattern order: [`Model::jacobian_values`](crate::Model::jacobian_values), else
    /// forward differences with one rhs per column group. Scattered into
    /// the dense `jac` when the linear solver is dense.
    pub(super) fn sparse_jacobian(
        &mut self,
        sp: &mut SparseJac,
        t: f64,
        y: &[f64],
        f0: &[f64],
    ) -> Result<Attempt, RhsError> {
        let n = self.n;
        if self.analytic_jac != Some(false) {
            let has = self.model.jacobian_values(t, y, &mut sp.vals)?;
            self.analytic_jac = Some(has);
            if !has {
                sp.colour(n);
                self.stats.fd_groups = sp.groups.len();
            }
        }
        if self.analytic_jac != Some(true) {
            sp.colour(n);
            let sq = f64::EPSILON.sqrt();
            let mut yt = std::mem::take(&mut self.ytmp);
            let mut ft = std::mem::take(&mut self.ftmp);
            yt.copy_from_slice(y);
            let mut res = Ok(());
            for g in &sp.groups {
                for &j in g {
                    let scale = y[j].abs().max(self.atol[j] / self.rtol.max(f64::EPSILON));
                    let d = sq * scale.max(f64::MIN_POSITIVE);
                    yt[j] = y[j] + d;
                    sp.dj[j] = yt[j] - y[j];
                }
                if let Err(e) = self.eval(t, &yt, &mut ft) {
                    res = Err(e);
                    break;
                }
                for &j in g {
                    for &k in &sp.col_ent[sp.col_ptr[j]..sp.col_ptr[j + 1]] {
                        let i = sp.pattern[k].0;
                        sp.vals[k] = (ft[i] - f0[i]) / sp.dj[j];
                    }
                    yt[j] = y[j];
                }
            }
            self.ytmp = yt;
            self.ftmp = ft;
            res?;
        }
        if sp.vals.iter().any(|v| !v.is_finite()) {
            let mut bad: Vec<usize> = sp
                .pattern
                .iter()
                .zip(&sp.vals)
                .filter(|(p, v)| !v.is_finite() && p.0 < n)
                .map(|(p, _)| p.0)
                .collect();
            bad.sort_unstable();
            bad.dedup();
            return Ok(Attempt::NonFinite(bad));
        }
        if matches!(self.lin, Lin::Dense(_)) {
            self.jac.fill(0.0);
            for (&(i, j), &v) in sp.pattern.iter().zip(&sp.vals) {
                if i < n && j < n {
                    self.jac[i * n + j] = v;
                }
            }
        }
        Ok(Attempt::Done(0.0))
    }

    /// `∂f/∂t` into `self.ft`: the model's own ([`Model::time_derivative`](crate::Model::time_derivative))
    /// where it has one, else a one-sided difference that stays inside
    /// `[t, seg_end]`.
    pub(super) fn time_derivative(
        &mut self,
        t: f64,
        y: &[f64],
        f0: &[f64],
        seg_end: f64,
    ) -> Result<(), RhsError> {
        if self.analytic_dfdt != Some(false) {
            let n = self.n;
            let mut ft = std::mem::take(&mut self.ft);
            let r = self
                .model
                .time_derivative(t.min(self.t_cap), y, &mut ft[..n]);
            if let Ok(true) = r {
                // as for the difference below: a non-finite entry would
                // poison every stage; the error test sees the rhs anyway
                for v in &mut ft[..n] {
                    if !v.is_finite() {
                        *v = 0.0;
                    }
                }
            }
            self.ft = ft;
            let has = r?;
            self.analytic_dfdt = Some(has);
            if has {
                return Ok(());
            }
        }
        let mut d = f64::EPSILON.sqrt() * t.abs().max(1e-5);
        if t + d > seg_end {
            d = -d;
        }
        let t2 = t + d;
        let d = t2 - t;
        let mut ft = std::mem::take(&mut self.ft);
        let r = self.eval(t2, y, &mut ft);
        if r.is_ok() {
            for i in 0..self.n {
                ft[i] = (ft[i] - f0[i]) / d;
                if !ft[i].is_finite() {
                    ft[i] = 0.0;
                }
            }
        }
        self.ft = ft;
        r
    }
}
