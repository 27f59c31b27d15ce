//! The explicit Runge–Kutta steps: RK4 (cubic Hermite output), DOPRI5 and Tsit5 (their own dense
//! output), each with Hairer's stiffness test on the steps that run it.

use super::stiffness::stability_bound;
use super::tableau::*;
use super::work::{Attempt, Step, Work};
use crate::model::{Model, RhsError};

/// `out = base + h·Σ_j c_j k_j` (or `h·Σ_j c_j k_j` without a base) over
/// the first `n` entries, summed left to right. The vectors are arguments
/// of their own function so the compiler knows they do not overlap and
/// vectorises the loop, and the sums are kept in a local array, which the
/// compiler holds in registers: one block of `N` entries (then `n = N`),
/// or with `N = 0` blocks of 16.
#[inline(always)]
pub(super) fn lin_comb<const N: usize, const J: usize>(
    n: usize,
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    c: [f64; J],
    k: [&[f64]; J],
) {
    if N > 0 {
        lin_comb_block::<N, J>(0, N, out, base, h, &c, &k);
        return;
    }
    let mut start = 0;
    while start < n {
        let len = (n - start).min(16);
        lin_comb_block::<16, J>(start, len, out, base, h, &c, &k);
        start += len;
    }
}

/// [`lin_comb`] over the entries `start .. start + len`, `len ≤ W`.
#[inline(always)]
pub(super) fn lin_comb_block<const W: usize, const J: usize>(
    start: usize,
    len: usize,
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    c: &[f64; J],
    k: &[&[f64]; J],
) {
    let r = start..start + len;
    let mut acc = [0.0; W];
    let acc = &mut acc[..len];
    let k0 = &k[0][r.clone()];
    for i in 0..len {
        acc[i] = c[0] * k0[i];
    }
    for j in 1..J {
        let (cj, kj) = (c[j], &k[j][r.clone()]);
        for i in 0..len {
            acc[i] += cj * kj[i];
        }
    }
    let out = &mut out[r.clone()];
    match base {
        Some(y) => {
            let y = &y[r];
            for i in 0..len {
                out[i] = y[i] + h * acc[i];
            }
        }
        None => {
            for i in 0..len {
                out[i] = h * acc[i];
            }
        }
    }
}

impl<M: Model + ?Sized> Work<'_, M> {
    /// Hairer's stiffness test on a step whose last two stages are both at
    /// `t + h` (`fnew` at `ynew`, `k_last` at `y_last`), when it is asked for.
    #[inline(always)]
    fn test_stiffness(
        &mut self,
        n: usize,
        h: f64,
        fnew: &[f64],
        k_last: &[f64],
        ynew: &[f64],
        y_last: &[f64],
    ) {
        if self.test_stiff {
            let (rtol, atol) = (self.rtol, &self.atol);
            self.stiff = stability_bound(
                h,
                &fnew[..n],
                &k_last[..n],
                &ynew[..n],
                &y_last[..n],
                atol,
                rtol,
            );
        }
    }

    /// One RK4 step (stages in `k[1..4]`, no error estimate).
    pub(super) fn rk4_attempt(&mut self, step: Step<'_>) -> Result<Attempt, RhsError> {
        let (t, h, y, f0, ynew, fnew) = step.into_parts();
        let n = self.n;
        self.with_stages(|w, k, yt| {
            for i in 0..n {
                yt[i] = y[i] + 0.5 * h * f0[i];
            }
            w.eval(t + 0.5 * h, &yt, &mut k[1])?;
            for i in 0..n {
                yt[i] = y[i] + 0.5 * h * k[1][i];
            }
            w.eval(t + 0.5 * h, &yt, &mut k[2])?;
            for i in 0..n {
                yt[i] = y[i] + h * k[2][i];
            }
            w.eval(t + h, &yt, &mut k[3])?;
            for i in 0..n {
                ynew[i] = y[i] + h / 6.0 * (f0[i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
            w.eval(t + h, ynew, fnew)?;
            Ok(())
        })?;
        Ok(self.judge_step(n, None, y, ynew, fnew))
    }

    /// One DOPRI5 step: stages in `k[1..6]`, `fnew` = f(t + h, ynew)
    /// (FSAL), the error estimate in `ytmp`.
    pub(super) fn dopri_attempt(&mut self, step: Step<'_>) -> Result<Attempt, RhsError> {
        let (t, h, y, f0, ynew, fnew) = step.into_parts();
        let n = self.n;
        self.with_stages(|w, k, yt| {
            for i in 0..n {
                yt[i] = y[i] + h * DP_A21 * f0[i];
            }
            w.eval(t + DP_C2 * h, &yt, &mut k[1])?;
            // the other stages as Tsit5's: `y + h·Σ_j a_j k_j`, left to right
            let [_, k1, k2, k3, k4, k5] = &mut k[..] else {
                unreachable!("dopri5 has six stage vectors")
            };
            let y = Some(y);
            lin_comb::<0, _>(n, yt, y, h, [DP_A31, DP_A32], [f0, k1]);
            w.eval(t + DP_C3 * h, yt, k2)?;
            lin_comb::<0, _>(n, yt, y, h, [DP_A41, DP_A42, DP_A43], [f0, k1, k2]);
            w.eval(t + DP_C4 * h, yt, k3)?;
            let r5 = [DP_A51, DP_A52, DP_A53, DP_A54];
            lin_comb::<0, _>(n, yt, y, h, r5, [f0, k1, k2, k3]);
            w.eval(t + DP_C5 * h, yt, k4)?;
            let r6 = [DP_A61, DP_A62, DP_A63, DP_A64, DP_A65];
            lin_comb::<0, _>(n, yt, y, h, r6, [f0, k1, k2, k3, k4]);
            w.eval(t + h, yt, k5)?;
            let r7 = [DP_A71, DP_A73, DP_A74, DP_A75, DP_A76];
            lin_comb::<0, _>(n, ynew, y, h, r7, [f0, k2, k3, k4, k5]);
            w.eval(t + h, ynew, fnew)?;
            w.test_stiffness(n, h, fnew, k5, ynew, yt);
            // the error estimate into yt
            let re = [DP_E1, DP_E3, DP_E4, DP_E5, DP_E6, DP_E7];
            lin_comb::<0, _>(n, yt, None, h, re, [f0, k2, k3, k4, k5, fnew]);
            Ok(())
        })?;
        Ok(self.judge_step(n, Some(&self.ytmp), y, ynew, fnew))
    }

    /// One Tsit5 step: stages in `k[1..6]`, `fnew` = f(t + h, ynew) (FSAL),
    /// the error estimate in `ytmp`. Models of up to 16 states get a copy
    /// of the step with their size a constant ([`Self::tsit5_core`]):
    /// the compiler unrolls its loops, which were a quarter of a step's
    /// instructions besides the rhs at the paper's sizes.
    pub(super) fn tsit5_attempt(&mut self, step: Step<'_>) -> Result<Attempt, RhsError> {
        with_size!(self.n, N => self.tsit5_core::<N>(step))
    }

    /// [`Self::tsit5_attempt`] for `N = self.n` states, or any number
    /// with `N = 0`.
    pub(super) fn tsit5_core<const N: usize>(
        &mut self,
        step: Step<'_>,
    ) -> Result<Attempt, RhsError> {
        let (t, h, y, f0, ynew, fnew) = step.into_parts();
        let n = if N == 0 { self.n } else { N };
        // The stages written out, on slices of length n (no bounds checks
        // in the loops); the sums in the order of the tableau's rows.
        self.with_stages(|w, k, yt| {
            // a literal again: the closure does not see the outer `n` as one
            let n = if N == 0 { w.n } else { N };
            let [_, k1, k2, k3, k4, k5] = &mut k[..] else {
                unreachable!("tsit5 has six stage vectors")
            };
            let a = &TS_A;
            let y = Some(&y[..n]);
            lin_comb::<N, _>(n, yt, y, h, [a[1][0]], [f0]);
            w.eval(t + TS_C[1] * h, &yt[..n], &mut k1[..n])?;
            lin_comb::<N, _>(n, yt, y, h, [a[2][0], a[2][1]], [f0, k1]);
            w.eval(t + TS_C[2] * h, &yt[..n], &mut k2[..n])?;
            let r3 = [a[3][0], a[3][1], a[3][2]];
            lin_comb::<N, _>(n, yt, y, h, r3, [f0, k1, k2]);
            w.eval(t + TS_C[3] * h, &yt[..n], &mut k3[..n])?;
            let r4 = [a[4][0], a[4][1], a[4][2], a[4][3]];
            lin_comb::<N, _>(n, yt, y, h, r4, [f0, k1, k2, k3]);
            w.eval(t + TS_C[4] * h, &yt[..n], &mut k4[..n])?;
            let r5 = [a[5][0], a[5][1], a[5][2], a[5][3], a[5][4]];
            lin_comb::<N, _>(n, yt, y, h, r5, [f0, k1, k2, k3, k4]);
            w.eval(t + TS_C[5] * h, &yt[..n], &mut k5[..n])?;
            let b = &a[6];
            let r6 = [b[0], b[1], b[2], b[3], b[4], b[5]];
            lin_comb::<N, _>(n, ynew, y, h, r6, [f0, k1, k2, k3, k4, k5]);
            w.eval(t + h, &ynew[..n], &mut fnew[..n])?;
            w.test_stiffness(n, h, fnew, k5, ynew, yt);
            let e = &TS_E;
            let re = [e[0], e[6], e[1], e[2], e[3], e[4], e[5]];
            lin_comb::<N, _>(n, yt, None, h, re, [f0, fnew, k1, k2, k3, k4, k5]);
            Ok(())
        })?;
        Ok(self.judge_step(n, Some(&self.ytmp), y, ynew, fnew))
    }

    /// Tsit5's dense output at `theta ∈ [0, 1]` of the step just taken
    /// (`y`, `f0` at its start, `fnew` at its end, the stages in `k`):
    /// `y + h·Σ_j b_j(θ) k_j`, straight from the stages, which are still
    /// in place when the samples inside the step are taken.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn tsit5_dense(
        &self,
        theta: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        fnew: &[f64],
        out: &mut [f64],
    ) {
        let b = ts_dense(theta);
        let [_, k1, k2, k3, k4, k5] = &self.k[..] else {
            unreachable!("tsit5 has six stage vectors")
        };
        let k = [f0, k1, k2, k3, k4, k5, fnew];
        with_size!(self.n, N => lin_comb::<N, 7>(self.n, out, Some(y), h, b, k))
    }

    /// DOPRI5's dense output coefficients of the step just taken (CONTD5).
    pub(super) fn dopri_dense_prepare(
        &mut self,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &[f64],
        fnew: &[f64],
    ) {
        let k = &self.k;
        for i in 0..self.n {
            let ydiff = ynew[i] - y[i];
            let bspl = h * f0[i] - ydiff;
            self.cont[0][i] = y[i];
            self.cont[1][i] = ydiff;
            self.cont[2][i] = bspl;
            self.cont[3][i] = ydiff - h * fnew[i] - bspl;
            self.cont[4][i] = h
                * (DP_D1 * f0[i]
                    + DP_D3 * k[2][i]
                    + DP_D4 * k[3][i]
                    + DP_D5 * k[4][i]
                    + DP_D6 * k[5][i]
                    + DP_D7 * fnew[i]);
        }
    }

    /// RK4's cubic Hermite output of the step just taken, from its ends.
    pub(super) fn hermite_prepare(
        &mut self,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &[f64],
        fnew: &[f64],
    ) {
        for i in 0..self.n {
            self.cont[0][i] = y[i];
            self.cont[1][i] = ynew[i];
            self.cont[2][i] = h * f0[i];
            self.cont[3][i] = h * fnew[i];
        }
    }
}
