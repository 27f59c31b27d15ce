//! The work state the methods share (stage vectors, Jacobian, factors, statistics) and what every
//! method does with it: evaluate the rhs, measure errors, find non-finite values, choose the first step.

use super::bdf::Bdf;
use super::jacobian::SparseJac;
use super::linear::{setup_linear, Lin, LinearSolver};
use super::{Method, SolverOptions, Stats};
use crate::model::{Model, RhsError};

/// The error scale of one component, `atol + rtol·max(|a|, |b|)`.
#[inline(always)]
pub(super) fn err_scale(atol: f64, rtol: f64, a: f64, b: f64) -> f64 {
    atol + rtol * a.abs().max(b.abs())
}

/// A quick test that `v` holds no NaN or infinity: a NaN or an infinity
/// makes the sum non-finite. A finite sum proves every entry finite; a
/// non-finite one (also when large finite entries overflow) only means
/// "look closer", which the callers do entry by entry.
#[inline(always)]
pub(super) fn surely_finite(v: &[f64]) -> bool {
    v.iter().sum::<f64>().is_finite()
}

/// The indices where `a` or `b` (of equal length) is NaN or infinite.
#[cold]
pub(super) fn non_finite_entries(a: &[f64], b: &[f64]) -> Vec<usize> {
    (0..a.len())
        .filter(|&i| !a[i].is_finite() || !b[i].is_finite())
        .collect()
}

/// What one step attempt starts from and writes: from `(t, y)` with
/// `f0 = f(t, y)` and step `h`, into `ynew` and `fnew = f(t + h, ynew)`.
pub(super) struct Step<'a> {
    pub t: f64,
    pub h: f64,
    pub y: &'a [f64],
    pub f0: &'a [f64],
    pub ynew: &'a mut [f64],
    pub fnew: &'a mut [f64],
}

/// The parts of a [`Step`], for a method's stage loops.
type StepParts<'a> = (f64, f64, &'a [f64], &'a [f64], &'a mut [f64], &'a mut [f64]);

impl<'a> Step<'a> {
    /// `(t, h, y, f0, ynew, fnew)`.
    #[inline(always)]
    pub(super) fn into_parts(self) -> StepParts<'a> {
        (self.t, self.h, self.y, self.f0, self.ynew, self.fnew)
    }
}

/// Outcome of one step attempt that did not raise an [`RhsError`].
pub(super) enum Attempt {
    /// Finished; scaled error norm (0 for methods without estimate).
    Done(f64),
    /// NaN/inf found in these states.
    NonFinite(Vec<usize>),
    /// Iteration matrix singular.
    Singular,
    /// BDF: Newton's iteration did not converge, with a fresh Jacobian.
    NotConverged,
}

pub(super) struct Work<'m, M: Model + ?Sized> {
    pub(super) model: &'m M,
    pub(super) n: usize,
    pub(super) stats: Stats,
    pub(super) rtol: f64,
    pub(super) atol: Vec<f64>,
    /// Stage vectors (RK4: 4, DOPRI5: 6 + k7 lives in `fnew`).
    pub(super) k: Vec<Vec<f64>>,
    pub(super) ytmp: Vec<f64>,
    /// Dense-output coefficients of the last accepted step.
    pub(super) cont: Vec<Vec<f64>>,
    // Rodas
    /// Dense row-major Jacobian (dense linear solver only; else empty).
    pub(super) jac: Vec<f64>,
    /// The sparsity pattern and the Jacobian's values in its order.
    pub(super) sp: Option<SparseJac>,
    /// The factorised iteration matrix.
    pub(super) lin: Lin,
    pub(super) ft: Vec<f64>,
    pub(super) ftmp: Vec<f64>,
    pub(super) rhsv: Vec<f64>,
    pub(super) jac_current: bool,
    pub(super) analytic_jac: Option<bool>,
    /// Whether the model gives `∂f/∂t` ([`Model::time_derivative`](crate::Model::time_derivative));
    /// `None` until first asked.
    pub(super) analytic_dfdt: Option<bool>,
    /// Largest time the rhs may see in the current segment.
    pub(super) t_cap: f64,
    /// States with non-finite derivatives in the current attempt.
    pub(super) bad_f: Vec<usize>,
    /// Whether the next DOPRI5/Tsit5 attempt runs [`stability_bound`]
    /// (every [`STIFF_TEST_EVERY`]-th accepted step), and its answer.
    pub(super) test_stiff: bool,
    pub(super) stiff: bool,
}

impl<'m, M: Model + ?Sized> Work<'m, M> {
    /// The work state for `opts.method` on `model` with the validated
    /// per-state `atol`: vectors sized for the method, and for the stiff
    /// methods the linear solver chosen from the sparsity pattern (an
    /// error when none fits).
    pub(super) fn new(model: &'m M, opts: &SolverOptions, atol: Vec<f64>) -> Result<Self, String> {
        let n = model.n_states();
        // `Auto` starts as Tsit5
        let method = if opts.method == Method::Auto {
            Method::Tsit5
        } else {
            opts.method.clone()
        };
        let nk = match opts.method {
            Method::Rk4 { .. } => 4,
            Method::Dopri5 | Method::Tsit5 | Method::Auto => 6,
            Method::Rodas => 6,
            Method::Bdf => 0,
        };
        let implicit = matches!(opts.method, Method::Rodas | Method::Bdf | Method::Auto);
        let (lin, sp, linear_solver) = if implicit {
            setup_linear(model, n)?
        } else {
            (Lin::None, None, LinearSolver::None)
        };
        let nn = if matches!(lin, Lin::Dense(_)) { n } else { 0 };
        let nr = if method == Method::Rodas { n } else { 0 };
        Ok(Work {
            model,
            n,
            stats: Stats {
                linear_solver,
                ..Stats::default()
            },
            rtol: opts.rtol,
            atol,
            k: vec![vec![0.0; n]; nk],
            ytmp: vec![0.0; n],
            cont: vec![
                vec![0.0; n];
                if matches!(method, Method::Tsit5 | Method::Bdf) {
                    0
                } else {
                    5
                }
            ],
            jac: vec![0.0; nn * nn],
            sp,
            lin,
            ft: vec![0.0; nr],
            ftmp: vec![0.0; n],
            rhsv: vec![0.0; nr],
            jac_current: false,
            analytic_jac: None,
            analytic_dfdt: None,
            t_cap: f64::INFINITY,
            bad_f: Vec::new(),
            test_stiff: false,
            stiff: false,
        })
    }

    /// The names of the states `idx`, asked of the model only for a message.
    pub(super) fn state_names(&self, idx: &[usize]) -> Vec<String> {
        let state_names = self.model.state_names();
        idx.iter()
            .map(|&i| {
                state_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("#{i}"))
            })
            .collect()
    }

    /// Evaluate the rhs; times are capped just below a discontinuity ending
    /// the current segment (left limit), and the first non-finite
    /// derivatives of an attempt are remembered in `bad_f`.
    #[inline(always)]
    pub(super) fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        self.stats.rhs_evals += 1;
        self.model.rhs(t.min(self.t_cap), y, dy)?;
        if !surely_finite(dy) && self.bad_f.is_empty() {
            self.bad_f = (0..self.n).filter(|&i| !dy[i].is_finite()).collect();
        }
        Ok(())
    }

    pub(super) fn sk(&self, i: usize, a: f64, b: f64) -> f64 {
        err_scale(self.atol[i], self.rtol, a, b)
    }

    /// RMS of `e_i / (atol_i + rtol·max(|y0_i|, |y1_i|))` over the first
    /// `n = self.n` entries (`n` a constant where the caller's size is).
    #[inline(always)]
    pub(super) fn err_norm_n(&self, n: usize, e: &[f64], y0: &[f64], y1: &[f64]) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let (e, y0, y1, atol) = (&e[..n], &y0[..n], &y1[..n], &self.atol[..n]);
        let mut s = 0.0;
        for i in 0..n {
            let q = e[i] / err_scale(atol[i], self.rtol, y0[i], y1[i]);
            s += q * q;
        }
        (s / n as f64).sqrt()
    }

    pub(super) fn non_finite(&self, a: &[f64], b: &[f64]) -> Vec<usize> {
        self.non_finite_n(self.n, a, b)
    }

    /// [`Self::non_finite`] over the first `n = self.n` entries.
    #[inline(always)]
    pub(super) fn non_finite_n(&self, n: usize, a: &[f64], b: &[f64]) -> Vec<usize> {
        let (a, b) = (&a[..n], &b[..n]);
        if surely_finite(a) && surely_finite(b) {
            return Vec::new();
        }
        non_finite_entries(a, b)
    }

    /// Run a method's `stages` with the stage vectors `k` and the scratch
    /// vector `ytmp` lent out of the work state; they come back whether
    /// the stages succeed or not.
    #[inline(always)]
    pub(super) fn with_stages(
        &mut self,
        stages: impl FnOnce(&mut Self, &mut Vec<Vec<f64>>, &mut Vec<f64>) -> Result<(), RhsError>,
    ) -> Result<(), RhsError> {
        let mut k = std::mem::take(&mut self.k);
        let mut yt = std::mem::take(&mut self.ytmp);
        let r = stages(self, &mut k, &mut yt);
        self.k = k;
        self.ytmp = yt;
        r
    }

    /// The outcome of a step into `ynew`, `fnew` whose error estimate is
    /// `estimate` (`None` for a method without one): its scaled error
    /// norm, or the states that came out NaN or infinite (in the estimate
    /// too, when only the norm is not finite).
    #[inline(always)]
    pub(super) fn judge_step(
        &self,
        n: usize,
        estimate: Option<&[f64]>,
        y: &[f64],
        ynew: &[f64],
        fnew: &[f64],
    ) -> Attempt {
        let mut bad = self.non_finite_n(n, ynew, fnew);
        let err = match estimate {
            Some(estimate) => {
                let err = self.err_norm_n(n, estimate, y, ynew);
                if bad.is_empty() && !err.is_finite() {
                    bad = self.non_finite_n(n, estimate, estimate);
                }
                err
            }
            None => 0.0,
        };
        if bad.is_empty() {
            Attempt::Done(err)
        } else {
            Attempt::NonFinite(bad)
        }
    }

    /// Hairer's starting step (`hinit` of DOPRI5), order `p`.
    pub(super) fn initial_step(&mut self, t: f64, y: &[f64], f0: &[f64], p: f64, hmax: f64) -> f64 {
        let n = self.n;
        if n == 0 {
            return hmax;
        }
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..n {
            let sk = self.sk(i, y[i], y[i]);
            dnf += (f0[i] / sk).powi(2);
            dny += (y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(hmax);
        let mut y1 = std::mem::take(&mut self.ytmp);
        let mut f1 = std::mem::take(&mut self.ftmp);
        for i in 0..n {
            y1[i] = y[i] + h * f0[i];
        }
        let ok = self.eval(t + h, &y1, &mut f1).is_ok();
        let mut der2 = 0.0;
        for i in 0..n {
            der2 += ((f1[i] - f0[i]) / self.sk(i, y[i], y[i])).powi(2);
        }
        self.ytmp = y1;
        self.ftmp = f1;
        if !ok || !der2.is_finite() {
            return (h * 1e-3).min(hmax);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / p)
        };
        (100.0 * h).min(h1).min(hmax)
    }

    /// Dense output at `theta ∈ [0, 1]` of the last accepted step.
    pub(super) fn dense(&self, method: &Method, theta: f64, out: &mut [f64]) {
        let s = theta;
        let s1 = 1.0 - s;
        let c = &self.cont;
        match method {
            Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
            Method::Dopri5 => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = c[0][i] + s * (c[1][i] + s1 * (c[2][i] + s * (c[3][i] + s1 * c[4][i])));
                }
            }
            Method::Tsit5 => unreachable!("tsit5's dense output is Work::tsit5_dense"),
            Method::Bdf => unreachable!("bdf's dense output is Work::bdf_dense"),
            Method::Rodas => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = c[0][i] * s1 + s * (c[1][i] + s1 * (c[2][i] + s * c[3][i]));
                }
            }
            Method::Rk4 { .. } => {
                // cubic Hermite
                let h00 = (1.0 + 2.0 * s) * s1 * s1;
                let h10 = s * s1 * s1;
                let h01 = s * s * (3.0 - 2.0 * s);
                let h11 = -s * s * s1;
                for (i, o) in out.iter_mut().enumerate() {
                    *o = h00 * c[0][i] + h10 * c[2][i] + h01 * c[1][i] + h11 * c[3][i];
                }
            }
        }
    }

    /// One attempt of `method` from `(t, y)` with `f0 = f(t, y)` and step
    /// `h`, into `ynew` and `fnew = f(t + h, ynew)`.
    #[inline]
    pub(super) fn attempt(
        &mut self,
        method: &Method,
        bdf: &mut Bdf,
        step: Step<'_>,
        seg_end: f64,
    ) -> Result<Attempt, RhsError> {
        match method {
            Method::Rk4 { .. } => self.rk4_attempt(step),
            Method::Dopri5 => self.dopri_attempt(step),
            Method::Tsit5 => self.tsit5_attempt(step),
            Method::Rodas => self.rodas_attempt(step, seg_end),
            Method::Bdf => self.bdf_attempt(bdf, step),
            Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
        }
    }

    /// Ready the dense output of the step `(t, y) → (t + h, ynew)` just
    /// accepted (Tsit5 and BDF read theirs straight from the stages and
    /// the differences).
    #[inline]
    pub(super) fn prepare_dense(
        &mut self,
        method: &Method,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &[f64],
        fnew: &[f64],
    ) {
        match method {
            Method::Rk4 { .. } => self.hermite_prepare(h, y, f0, ynew, fnew),
            Method::Dopri5 => self.dopri_dense_prepare(h, y, f0, ynew, fnew),
            Method::Tsit5 => {} // straight from the stages
            Method::Rodas => self.rodas_dense_prepare(y, ynew),
            Method::Bdf => {} // the differences are the polynomial
            Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
        }
    }
}
