//! Variable-order (1–5), variable-step BDF in Shampine's quasi-constant
//! step form (the method of MATLAB's `ode15s` and SciPy's `BDF`), with the
//! numerical differentiation formulas' κ (NDF: about a quarter larger steps
//! than plain BDF at the same error, orders 1–4).
//!
//! The solution is kept as backward differences `D_0 = y_n, D_1, …, D_q`
//! of the interpolating polynomial at steps of size `h`; a change of `h`
//! rescales them (`change_d`), a change of order uses `D_{q+1}`. Each step
//! predicts `Σ D_j`, corrects by a simplified Newton iteration with the
//! iteration matrix `I − cJ` (`c = h/α_q`), factorised again only when `c`
//! moves by more than 30 %, from a Jacobian that is re-evaluated only when
//! the iteration fails to converge (or grows old). The local error is
//! `err_q · (y − y_pred)`; the order is chosen after `q + 1` equal steps
//! from the estimates at `q − 1`, `q`, `q + 1`. Dense output is the
//! interpolating polynomial.
//!
//! References: L. F. Shampine, M. W. Reichelt, "The MATLAB ODE Suite",
//! SIAM J. Sci. Comput. 18 (1997); E. Hairer, G. Wanner, *Solving Ordinary
//! Differential Equations II*, §III.5 and §VI.

use super::work::{surely_finite, Attempt, Step, Work};
use crate::model::{Model, RhsError};

/// Highest order.
pub(super) const MAX_ORDER: usize = 5;
/// Newton iterations per attempt before it counts as not converging.
const NEWTON_MAXITER: usize = 4;
/// Bounds on the step-size factor.
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// The iteration matrix is kept while `c` stays within this relative
/// distance of the `c` it was factorised for (CVODE's 0.3).
const LU_KEEP: f64 = 0.3;
/// Newton's iteration has converged when its estimated remaining
/// correction is below this, in the error test's norm: a tenth or less of
/// what the error test allows the correction (`1/err_q`, 3.2–10 at orders
/// 1–5), as CVODE's. Tighter values (SciPy's √rtol) cost up to twice the
/// rhs on P1 and H1 and gave no smaller errors against the reference.
const NEWTON_TOL: f64 = 0.33;
/// After an accepted step the step size is kept unless it may grow by at
/// least this factor (CVODE's 1.5): each change rescales the differences
/// and, beyond [`LU_KEEP`], costs a factorisation.
const KEEP_H: f64 = 1.5;
/// Accepted steps after which the Jacobian is re-evaluated anyway.
const JAC_MAX_AGE: usize = 50;
/// NDF coefficients κ_q (Shampine–Reichelt; κ_5 = 0: BDF5).
const KAPPA: [f64; MAX_ORDER + 1] = [0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0];

/// The method's coefficients by order: γ_q = Σ_{j ≤ q} 1/j,
/// α_q = (1 − κ_q) γ_q, and the error constants κ_q γ_q + 1/(q + 1)
/// (at q = 6, for order 5's estimate of order 6, 1/7).
const fn coefficients() -> (
    [f64; MAX_ORDER + 1],
    [f64; MAX_ORDER + 1],
    [f64; MAX_ORDER + 2],
) {
    let (mut g, mut a, mut e) = (
        [0.0; MAX_ORDER + 1],
        [0.0; MAX_ORDER + 1],
        [0.0; MAX_ORDER + 2],
    );
    let mut q = 0;
    while q <= MAX_ORDER {
        if q > 0 {
            g[q] = g[q - 1] + 1.0 / q as f64;
        }
        a[q] = (1.0 - KAPPA[q]) * g[q];
        e[q] = KAPPA[q] * g[q] + 1.0 / (q as f64 + 1.0);
        q += 1;
    }
    e[MAX_ORDER + 1] = 1.0 / (MAX_ORDER as f64 + 2.0);
    (g, a, e)
}
const GAMMA: [f64; MAX_ORDER + 1] = coefficients().0;
const ALPHA: [f64; MAX_ORDER + 1] = coefficients().1;
const ERROR_CONST: [f64; MAX_ORDER + 2] = coefficients().2;

/// `$body` with the constant `$Q` equal to the order `$q` (1 to
/// [`MAX_ORDER`]): the loops over the differences unroll.
macro_rules! with_order {
    ($q:expr, $Q:ident => $body:expr) => {
        match $q {
            1 => {
                const $Q: usize = 1;
                $body
            }
            2 => {
                const $Q: usize = 2;
                $body
            }
            3 => {
                const $Q: usize = 3;
                $body
            }
            4 => {
                const $Q: usize = 4;
                $body
            }
            _ => {
                const $Q: usize = MAX_ORDER;
                $body
            }
        }
    };
}

/// The method's state between steps.
#[derive(Default)]
pub(super) struct Bdf {
    /// Number of states.
    n: usize,
    /// Backward differences `D_0 … D_{MAX_ORDER+2}`, row `j` at `j·n`.
    d: Vec<f64>,
    /// Current order.
    order: usize,
    /// Step size the differences are scaled to.
    h: f64,
    /// Steps taken at this `h` and order.
    n_equal: usize,
    /// The differences are to be started afresh (segment start).
    fresh: bool,
    /// A Jacobian is stored (dense `Work::jac` or the pattern's values).
    have_jac: bool,
    /// The stored Jacobian was evaluated at the current step's start.
    jac_fresh: bool,
    /// Accepted steps since the Jacobian was evaluated.
    jac_age: usize,
    /// `c` the factors are for (NaN: none).
    lu_c: f64,
    /// Newton's contraction rate, carried from step to step (CVODE's
    /// `crate`); 1 after a new factorisation.
    rate: f64,
    /// `f0` handed over by the driver is `f(t, y)` exactly (segment start).
    /// After a step it is Newton's last evaluation, not quite `f` at the
    /// new `y`, so a finite-difference Jacobian evaluates its base point.
    f_exact: bool,
    /// Of the last successful attempt: its correction `y − y_pred`, error
    /// norm, and Newton iterations.
    corr: Vec<f64>,
    err: f64,
    iters: usize,
    /// Reciprocal error scale `1/(atol + rtol·|y_n|)` at the step's start,
    /// for Newton's test and the error test of every attempt from there
    /// (as CVODE's weights); `scale_ok` false after a step.
    scale: Vec<f64>,
    scale_ok: bool,
    // scratch
    ypred: Vec<f64>,
    psi: Vec<f64>,
    dy: Vec<f64>,
    ybase: Vec<f64>,
}

impl Bdf {
    pub(super) fn new(n: usize) -> Self {
        Bdf {
            n,
            d: vec![0.0; (MAX_ORDER + 3) * n],
            order: 1,
            h: 0.0,
            n_equal: 0,
            fresh: true,
            have_jac: false,
            jac_fresh: false,
            jac_age: 0,
            lu_c: f64::NAN,
            rate: 1.0,
            f_exact: true,
            corr: vec![0.0; n],
            err: 0.0,
            iters: 1,
            scale: vec![0.0; n],
            scale_ok: false,
            ypred: vec![0.0; n],
            psi: vec![0.0; n],
            dy: vec![0.0; n],
            ybase: vec![0.0; n],
        }
    }

    /// Start afresh at the next attempt (a segment start): order 1, the
    /// differences from `y` and `h·f`.
    pub(super) fn restart(&mut self) {
        self.fresh = true;
        self.scale_ok = false;
        self.f_exact = true;
        self.jac_fresh = false;
    }

    /// Start from past solution points instead of afresh (`Method::Auto`
    /// switching from Tsit5): `pts[0]` is the newest `(t, y)`, the others
    /// earlier. The differences of order `q = pts.len() − 1` at spacing `h`
    /// come from the polynomial through the points, evaluated at
    /// `t_0 − j·h` (Lagrange form; `q ≤ 4`, once per switch).
    pub(super) fn start_from(&mut self, pts: &[(f64, &[f64])], h: f64) {
        assert!(pts.len() >= 2, "BDF's start needs two points at least");
        let n = self.n;
        let q = (pts.len() - 1).clamp(1, MAX_ORDER);
        let pts = &pts[..=q];
        let mut v = vec![0.0; (q + 1) * n];
        for j in 0..=q {
            let s = pts[0].0 - j as f64 * h;
            let vj = &mut v[j * n..(j + 1) * n];
            for (i, &(ti, yi)) in pts.iter().enumerate() {
                let mut l = 1.0;
                for (m, &(tm, _)) in pts.iter().enumerate() {
                    if m != i {
                        l *= (s - tm) / (ti - tm);
                    }
                }
                for (a, &b) in vj.iter_mut().zip(&yi[..n]) {
                    *a += l * b;
                }
            }
        }
        // D_k = ∇^k v_0 = Σ_m (−1)^m C(k, m) v_m
        self.d.fill(0.0);
        for k in 0..=q {
            let mut c = 1.0;
            for m in 0..=k {
                let (row, vm) = (&mut self.d[k * n..(k + 1) * n], &v[m * n..(m + 1) * n]);
                for (a, &b) in row.iter_mut().zip(vm) {
                    *a += c * b;
                }
                c *= -((k - m) as f64) / (m + 1) as f64;
            }
        }
        self.order = q;
        self.h = h;
        self.n_equal = 0;
        self.fresh = false;
        self.have_jac = false;
        self.jac_fresh = false;
        self.lu_c = f64::NAN;
        self.rate = 1.0;
        self.scale_ok = false;
        self.f_exact = true;
    }

    /// The driver has just evaluated the Jacobian at the step's start
    /// (`Method::Auto`, confirming the switch): the first attempt uses it.
    pub(super) fn jacobian_given(&mut self) {
        self.have_jac = true;
        self.jac_fresh = true;
        self.jac_age = 0;
        self.lu_c = f64::NAN;
    }

    /// Safety factor of the step-size choice, smaller when Newton needed
    /// many iterations.
    fn safety(&self) -> f64 {
        0.9 * (2 * NEWTON_MAXITER + 1) as f64 / (2 * NEWTON_MAXITER + self.iters) as f64
    }

    /// Rescale the differences of order `q` from step `h` to `factor·h`:
    /// `D ← (R·U)ᵀ D` (Shampine–Reichelt). `D_0` is unchanged (the first
    /// column of `R·U` is `e_0`).
    fn change_d<const N: usize>(&mut self, n: usize, factor: f64) {
        with_order!(self.order, Q => self.change_d_q::<N, Q>(n, factor))
    }

    /// The prediction `Σ D_j` and `ψ/c = Σ γ_j D_j/(α_q c)`.
    fn predict<const N: usize, const Q: usize>(&mut self, w: f64) {
        let n = if N == 0 { self.n } else { N };
        let (ypred, psi) = (&mut self.ypred[..n], &mut self.psi[..n]);
        let d = &self.d[..(Q + 1) * n];
        for i in 0..n {
            let mut yp = d[i];
            let mut ps = 0.0;
            for j in 1..=Q {
                let v = d[j * n + i];
                yp += v;
                ps += GAMMA[j] * v;
            }
            ypred[i] = yp;
            psi[i] = ps * w;
        }
    }

    /// [`Self::change_d`] at order `Q`.
    fn change_d_q<const N: usize, const Q: usize>(&mut self, n: usize, factor: f64) {
        let r = r_matrix(Q, factor);
        let u = &U[Q];
        // RU[k][j] for 1 ≤ k, j ≤ Q (R[k][0] = 0 for k ≥ 1, U[0][j] = 1)
        let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
        for k in 1..=Q {
            for j in 1..=Q {
                let mut s = 0.0;
                for m in 1..=Q {
                    s += r[k][m] * u[m][j];
                }
                ru[k][j] = s;
            }
        }
        let d = &mut self.d[..(Q + 1) * n];
        for i in 0..n {
            let mut old = [0.0; MAX_ORDER + 1];
            for k in 1..=Q {
                old[k] = d[k * n + i];
            }
            for j in 1..=Q {
                let mut s = 0.0;
                for k in 1..=Q {
                    s += ru[k][j] * old[k];
                }
                d[j * n + i] = s;
            }
        }
    }
}

/// `U[q] = R(q, 1)`, which [`Bdf::change_d`] multiplies by.
const U: [[[f64; MAX_ORDER + 1]; MAX_ORDER + 1]; MAX_ORDER + 1] = {
    let mut u = [[[0.0; MAX_ORDER + 1]; MAX_ORDER + 1]; MAX_ORDER + 1];
    let mut q = 1;
    while q <= MAX_ORDER {
        u[q] = r_matrix(q, 1.0);
        q += 1;
    }
    u
};

/// Shampine–Reichelt's `R(q, ρ)`: `R[0][j] = 1`, and for `i ≥ 1`
/// `R[i][j] = Π_{m=1..i} (m − 1 − ρ j)/m` (with `R[i][0] = 0`).
const fn r_matrix(q: usize, rho: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    let mut j = 0;
    while j <= q {
        r[0][j] = 1.0;
        j += 1;
    }
    let mut i = 1;
    while i <= q {
        let mut j = 1;
        while j <= q {
            let m = (i as f64 - 1.0 - rho * j as f64) / i as f64;
            r[i][j] = r[i - 1][j] * m;
            j += 1;
        }
        i += 1;
    }
    r
}

impl<M: Model + ?Sized> Work<'_, M> {
    /// One BDF attempt from `(t, y)` with step `h`; `ynew` the corrected
    /// solution, `fnew` the rhs of Newton's last iterate.
    pub(super) fn bdf_attempt(&mut self, b: &mut Bdf, step: Step<'_>) -> Result<Attempt, RhsError> {
        with_size!(self.n, N => self.bdf_step::<N>(b, step))
    }

    /// [`Self::bdf_attempt`] for `N = self.n` states, or any number with
    /// `N = 0`.
    fn bdf_step<const N: usize>(
        &mut self,
        b: &mut Bdf,
        step: Step<'_>,
    ) -> Result<Attempt, RhsError> {
        let (t, h, y, f0, ynew, fnew) = step.into_parts();
        let n = if N == 0 { self.n } else { N };
        if b.fresh {
            b.d.fill(0.0);
            b.d[..n].copy_from_slice(&y[..n]);
            let d1 = &mut b.d[n..2 * n];
            for i in 0..n {
                d1[i] = h * f0[i];
            }
            b.order = 1;
            b.h = h;
            b.n_equal = 0;
            b.fresh = false;
        } else if h != b.h {
            b.change_d::<N>(n, h / b.h);
            b.h = h;
            b.n_equal = 0;
        }
        if b.jac_age >= JAC_MAX_AGE {
            b.have_jac = false;
        }
        let q = b.order;
        let c = h / ALPHA[q];
        let ci = 1.0 / c;
        // ψ/c enters the residual with the correction's d/c
        let w = ci / ALPHA[q];
        with_order!(q, Q => b.predict::<N, Q>(w));
        if !b.scale_ok {
            let (scale, atol) = (&mut b.scale[..n], &self.atol[..n]);
            for i in 0..n {
                scale[i] = 1.0 / (atol[i] + self.rtol * y[i].abs());
            }
            b.scale_ok = true;
        }
        let t_new = t + h;
        loop {
            if !b.have_jac {
                let r = if b.f_exact || self.analytic_jac == Some(true) {
                    self.jacobian(t, y, f0)?
                } else {
                    // finite differences need f(t, y) itself, and `f0` is
                    // Newton's last evaluation, not quite at `y`
                    self.eval(t, y, &mut b.ybase)?;
                    self.jacobian(t, y, &b.ybase)?
                };
                if !matches!(r, Attempt::Done(_)) {
                    return Ok(r);
                }
                b.have_jac = true;
                b.jac_fresh = true;
                b.jac_age = 0;
                b.lu_c = f64::NAN;
            }
            if !(b.lu_c == c || (b.lu_c / c - 1.0).abs() <= LU_KEEP) {
                if !self.factor_w::<N>(ci) {
                    b.lu_c = f64::NAN;
                    return Ok(Attempt::Singular);
                }
                b.lu_c = c;
                b.rate = 1.0;
            }
            match self.bdf_newton::<N>(b, t_new, ci, ynew, fnew)? {
                Some(iters) => {
                    b.iters = iters;
                    break;
                }
                None if !self.bad_f.is_empty() => {
                    return Ok(Attempt::NonFinite(std::mem::take(&mut self.bad_f)));
                }
                None if b.jac_fresh => {
                    // refactor at the exact c before giving up on this h
                    if b.lu_c != c {
                        b.lu_c = f64::NAN;
                        continue;
                    }
                    return Ok(Attempt::NotConverged);
                }
                None => b.have_jac = false,
            }
        }
        let (corr, scale) = (&b.corr[..n], &b.scale[..n]);
        let mut s = 0.0;
        for i in 0..n {
            let e = corr[i] * scale[i];
            s += e * e;
        }
        b.err = ERROR_CONST[q] * (s / n.max(1) as f64).sqrt();
        if !b.err.is_finite() {
            let bad = self.non_finite(ynew, fnew);
            if !bad.is_empty() {
                return Ok(Attempt::NonFinite(bad));
            }
        }
        Ok(Attempt::Done(b.err))
    }

    /// Simplified Newton iteration from the prediction: the number of
    /// iterations when it converged, `None` when it did not (diverging,
    /// too slow, or a non-finite rhs). The correction is left in `b.corr`,
    /// the iterate in `y`.
    fn bdf_newton<const N: usize>(
        &mut self,
        b: &mut Bdf,
        t_new: f64,
        ci: f64,
        y: &mut [f64],
        f: &mut [f64],
    ) -> Result<Option<usize>, RhsError> {
        let n = if N == 0 { self.n } else { N };
        // the factors are for c_lu = h_lu/α: scale the step towards the
        // exact Newton step (CVODE's 2/(1 + γ/γ_lu))
        let damp = 2.0 / (1.0 + b.lu_c * ci);
        // the rhs as `Work::eval`, on the fields apart from the factors
        let (model, t_cap) = (self.model, self.t_cap);
        let (stats, bad_f, lin) = (&mut self.stats, &mut self.bad_f, &mut self.lin);
        let (y, f, dy) = (&mut y[..n], &mut f[..n], &mut b.dy[..n]);
        let (ypred, psi, corr) = (&b.ypred[..n], &b.psi[..n], &mut b.corr[..n]);
        let scale = &b.scale[..n];
        y.copy_from_slice(ypred);
        corr.fill(0.0);
        let mut old = f64::NAN;
        for k in 0..NEWTON_MAXITER {
            stats.rhs_evals += 1;
            model.rhs(t_new.min(t_cap), y, f)?;
            if !surely_finite(f) {
                if bad_f.is_empty() {
                    *bad_f = (0..n).filter(|&i| !f[i].is_finite()).collect();
                }
                return Ok(None);
            }
            for i in 0..n {
                dy[i] = f[i] - psi[i] - corr[i] * ci;
            }
            if !lin.solve(dy) {
                return Ok(None);
            }
            if damp != 1.0 {
                for v in dy.iter_mut() {
                    *v *= damp;
                }
            }
            let mut s = 0.0;
            for i in 0..n {
                let e = dy[i] * scale[i];
                s += e * e;
            }
            let norm = (s / n.max(1) as f64).sqrt();
            if !norm.is_finite() {
                return Ok(None);
            }
            if k > 0 {
                let rate = norm / old;
                if rate >= 1.0
                    || rate.powi((NEWTON_MAXITER - k) as i32) / (1.0 - rate) * norm > NEWTON_TOL
                {
                    return Ok(None);
                }
                b.rate = rate.max(0.3 * b.rate);
            }
            for i in 0..n {
                y[i] += dy[i];
                corr[i] += dy[i];
            }
            // converged on the rate carried over from earlier iterations
            // and steps (as CVODE's test)
            if norm == 0.0 || b.rate.min(1.0) * norm < NEWTON_TOL {
                return Ok(Some(k + 1));
            }
            old = norm;
        }
        Ok(None)
    }
}

impl Bdf {
    /// After the driver accepted the attempt: the differences take the
    /// new point.
    pub(super) fn accept(&mut self) {
        with_size!(self.n, N => with_order!(self.order, Q => self.accept_n::<N, Q>()))
    }

    fn accept_n<const N: usize, const Q: usize>(&mut self) {
        let n = if N == 0 { self.n } else { N };
        let b = self;
        let corr = &b.corr[..n];
        let d = &mut b.d[..(Q + 3) * n];
        for i in 0..n {
            // D_{q+2} = d − D_{q+1}, D_{q+1} = d, D_j += D_{j+1} downwards
            let mut acc = corr[i];
            d[(Q + 2) * n + i] = acc - d[(Q + 1) * n + i];
            d[(Q + 1) * n + i] = acc;
            for j in (0..=Q).rev() {
                acc += d[j * n + i];
                d[j * n + i] = acc;
            }
        }
        b.n_equal += 1;
        b.scale_ok = false;
        b.jac_age += 1;
        b.jac_fresh = false;
        b.f_exact = false;
    }

    /// Step size after a rejection on the error test.
    pub(super) fn reject_h(&self, h: f64, err: f64) -> f64 {
        let b = self;
        let p = -1.0 / (b.order as f64 + 1.0);
        h * MIN_FACTOR.max(b.safety() * err.powf(p))
    }

    /// Step size (and order) after an accepted step: unchanged until
    /// `q + 1` steps at this size, then the order among `q − 1, q, q + 1`
    /// that allows the largest step.
    pub(super) fn next_h(&mut self, h: f64) -> f64 {
        let n = self.n;
        let b = self;
        let q = b.order;
        if b.n_equal < q + 1 {
            return h;
        }
        let norm = |row: usize, c: f64| {
            let d = &b.d[row * n..][..n];
            let scale = &b.scale[..n];
            let mut s = 0.0;
            for i in 0..n {
                let e = d[i] * scale[i];
                s += e * e;
            }
            c * (s / n.max(1) as f64).sqrt()
        };
        let fac = |e: f64, k: usize| {
            if e.is_finite() {
                e.powf(-1.0 / (k as f64 + 1.0))
            } else {
                0.0
            }
        };
        let down = if q > 1 {
            fac(norm(q, ERROR_CONST[q - 1]), q - 1)
        } else {
            0.0
        };
        let same = fac(b.err, q);
        let up = if q < MAX_ORDER {
            fac(norm(q + 2, ERROR_CONST[q + 1]), q + 1)
        } else {
            0.0
        };
        let (best, dq) = if up > same && up > down {
            (up, 1isize)
        } else if down > same {
            (down, -1)
        } else {
            (same, 0)
        };
        let mut factor = MAX_FACTOR.min(b.safety() * best);
        // a step that could grow by less than KEEP_H is kept (CVODE's
        // rule): fewer rescalings and factorisations
        if factor < KEEP_H {
            factor = 1.0;
        }
        // a new order: the next attempt rescales the differences of that
        // order, and q + 1 steps pass before the next choice
        b.order = (q as isize + dq) as usize;
        b.n_equal = 0;
        h * factor
    }

    /// Dense output at `to` in the last accepted step, which ended at
    /// `t_new` with step `h`: the interpolating polynomial.
    pub(super) fn dense(&self, to: f64, t_new: f64, h: f64, out: &mut [f64]) {
        with_size!(self.n, N => with_order!(self.order, Q => self.dense_n::<N, Q>(to, t_new, h, out)))
    }

    fn dense_n<const N: usize, const Q: usize>(
        &self,
        to: f64,
        t_new: f64,
        h: f64,
        out: &mut [f64],
    ) {
        let n = if N == 0 { self.n } else { N };
        let out = &mut out[..n];
        let d = &self.d[..(Q + 1) * n];
        let x = (to - t_new) / h;
        let mut p = [0.0; MAX_ORDER + 1];
        let mut acc = 1.0;
        for (j, pj) in p.iter_mut().enumerate().take(Q + 1).skip(1) {
            let m = (j - 1) as f64;
            acc *= (x + m) / (m + 1.0);
            *pj = acc;
        }
        for i in 0..n {
            let mut v = d[i];
            for j in 1..=Q {
                v += p[j] * d[j * n + i];
            }
            out[i] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Backward differences `∇^j p(t_n)`, `j = 0..=q`, of `p` on the grid
    /// `t_n, t_n − h, …`.
    fn differences(p: impl Fn(f64) -> f64, tn: f64, h: f64, q: usize) -> Vec<f64> {
        let mut v: Vec<f64> = (0..=q).map(|k| p(tn - k as f64 * h)).collect();
        let mut d = vec![v[0]];
        for _ in 1..=q {
            v = v.windows(2).map(|w| w[0] - w[1]).collect();
            d.push(v[0]);
        }
        d
    }

    fn bdf_with(d: &[f64], q: usize) -> Bdf {
        let mut b = Bdf::new(1);
        b.order = q;
        b.d[..d.len()].copy_from_slice(d);
        b
    }

    #[test]
    fn a_start_from_points_has_the_differences_of_their_polynomial() {
        // q + 1 points of a polynomial of degree q, unevenly spaced (as
        // Tsit5's steps are): the differences at spacing h are those of the
        // polynomial itself, to round-off
        let p = |t: f64| 0.4 + 1.1 * t - 0.9 * t * t + 0.25 * t.powi(3) - 0.08 * t.powi(4);
        let ts = [1.0, 0.93, 0.85, 0.8, 0.71];
        let ys: Vec<[f64; 1]> = ts.iter().map(|&t| [p(t)]).collect();
        let pts: Vec<(f64, &[f64])> = ts.iter().zip(&ys).map(|(&t, y)| (t, &y[..])).collect();
        let h = 0.06;
        let mut b = Bdf::new(1);
        b.start_from(&pts, h);
        assert_eq!(b.order, 4);
        assert!(!b.fresh && !b.have_jac && b.h == h);
        let want = differences(p, 1.0, h, 4);
        for (j, w) in want.iter().enumerate() {
            assert!((b.d[j] - w).abs() < 1e-13, "D_{j}: {} vs {w}", b.d[j]);
        }
        assert!(b.d[5..].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn rescaling_gives_the_differences_of_the_same_polynomial() {
        // a polynomial of degree q is represented exactly by q + 1
        // differences, so rescaling must be exact up to round-off
        let p = |t: f64| 1.5 - 2.0 * t + 0.7 * t * t - 0.3 * t.powi(3) + 0.05 * t.powi(4);
        for q in 4..=MAX_ORDER {
            for rho in [0.2, 0.5, 1.7, 10.0] {
                let (tn, h) = (0.8, 0.1);
                let mut b = bdf_with(&differences(p, tn, h, q), q);
                b.change_d::<1>(1, rho);
                let want = differences(p, tn, rho * h, q);
                // round-off in the highest differences grows as ρ^q
                let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let tol = 1e-14 * rho.max(1.0).powi(q as i32) * scale;
                for (j, (got, want)) in b.d.iter().zip(&want).enumerate() {
                    assert!(
                        (got - want).abs() <= tol,
                        "q {q}, rho {rho}, D_{j}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn rescaling_a_low_order_interpolant_is_exact_too() {
        // a quadratic with q = 2: its interpolant is itself
        let p = |t: f64| 3.0 + t - 4.0 * t * t;
        let mut b = bdf_with(&differences(p, 2.0, 0.05, 2), 2);
        b.change_d::<1>(1, 0.3);
        let want = differences(p, 2.0, 0.015, 2);
        for (j, (got, want)) in b.d.iter().zip(&want).enumerate() {
            assert!((got - want).abs() <= 1e-12, "D_{j}: {got} vs {want}");
        }
    }

    #[test]
    fn dense_output_is_the_interpolating_polynomial() {
        let p = |t: f64| 0.5 + 2.0 * t - t.powi(3) + 0.25 * t.powi(5);
        let (tn, h) = (1.0, 0.02);
        let b = bdf_with(&differences(p, tn, h, MAX_ORDER), MAX_ORDER);
        for th in [0.0, 0.1, 0.37, 0.5, 0.99, 1.0] {
            let t = tn - h + th * h;
            let mut out = [0.0];
            b.dense(t, tn, h, &mut out);
            assert!(
                (out[0] - p(t)).abs() <= 1e-12,
                "t {t}: {} vs {}",
                out[0],
                p(t)
            );
        }
    }

    #[test]
    fn method_coefficients() {
        // γ_q = Σ 1/j; BDF5 has κ = 0, so its α and error constant are
        // the plain BDF's; NDF2's error constant is 1/3 − 0.1111·1.5
        assert!((GAMMA[3] - 11.0 / 6.0).abs() < 1e-15);
        assert!((ALPHA[5] - GAMMA[5]).abs() < 1e-15);
        assert!((ERROR_CONST[5] - 1.0 / 6.0).abs() < 1e-15);
        assert!((ERROR_CONST[2] - (1.0 / 3.0 - 1.5 / 9.0)).abs() < 1e-15);
    }
}
