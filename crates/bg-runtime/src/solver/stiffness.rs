//! Stiffness detection: Hairer's test on two explicit stages, and the spectral radius of a dense Jacobian.

/// `h·ρ` from which an explicit step counts as stability-bound: about the
/// real stability limit of DOPRI5 (3.3) and Tsit5 (3.5), Hairer's 3.25.
pub const STIFF_H_RHO: f64 = 3.25;

/// DOPRI5 and Tsit5 run the stiffness test on every this many accepted steps.
pub const STIFF_TEST_EVERY: usize = 4;

/// Hairer's stiffness test from two stages at the same time `t + h`:
/// whether `h·‖f(y₁) − f(y₂)‖ / ‖y₁ − y₂‖ ≥` [`STIFF_H_RHO`], in the
/// plain norm (Hairer's) or in the error test's weighted norm
/// (`1/(atol_i + rtol·|y₁ᵢ|)`; a diagonal scaling keeps the eigenvalues).
/// The weighted quotient sees a stiff component that is small in size:
/// Robertson's y₂ ~ 1e-5, whose plain quotient stayed below the limit for
/// 43,000 Tsit5 steps in `auto` (250,000 rhs; 27,000 with both). On P1
/// and H1 it changes no result. Compared squared: no root in the hot path.
#[inline]
pub(super) fn stability_bound(
    h: f64,
    f1: &[f64],
    f2: &[f64],
    y1: &[f64],
    y2: &[f64],
    atol: &[f64],
    rtol: f64,
) -> bool {
    let n = f1.len();
    let (f2, y1, y2, atol) = (&f2[..n], &y1[..n], &y2[..n], &atol[..n]);
    let (mut num, mut den) = (0.0, 0.0);
    let (mut wnum, mut wden) = (0.0, 0.0);
    for i in 0..n {
        let w = 1.0 / (atol[i] + rtol * y1[i].abs());
        let (df, dy) = (f1[i] - f2[i], y1[i] - y2[i]);
        num += df * df;
        den += dy * dy;
        wnum += df * df * w * w;
        wden += dy * dy * w * w;
    }
    if wden > 0.0 && h * h * wnum >= STIFF_H_RHO * STIFF_H_RHO * wden {
        return true;
    }
    den > 0.0 && h * h * num >= STIFF_H_RHO * STIFF_H_RHO * den
}

/// The spectral radius of the dense `n × n` row-major `jac`, estimated by
/// eight power iterations: the geometric mean of the last four growth
/// factors, which also settles for a complex pair. Good to some tens of
/// percent, which is all the switch needs. Up to 16 states the vectors
/// are arrays and the loops unroll (H1: 3.8 k instructions a call with
/// two vectors allocated, which made it half the cost of a Jacobian
/// evaluation in `auto`).
pub(super) fn spectral_radius(jac: &[f64], n: usize) -> f64 {
    with_size!(n, N => if N == 0 {
        let mut v = vec![0.0; 2 * n];
        let (v, w) = v.split_at_mut(n);
        power_iteration(jac, v, w)
    } else {
        let (mut v, mut w) = ([0.0; N], [0.0; N]);
        power_iteration(&jac[..N * N], &mut v, &mut w)
    })
}

/// [`spectral_radius`] on the vectors `v` and `w` of length `n`.
#[inline(always)]
pub(super) fn power_iteration(jac: &[f64], v: &mut [f64], w: &mut [f64]) -> f64 {
    let n = v.len();
    let w = &mut w[..n];
    for (i, a) in v.iter_mut().enumerate() {
        *a = 1.0 + i as f64 / n as f64;
    }
    let mut growth = 1.0;
    let mut r_prev = v.iter().map(|a| a * a).sum::<f64>().sqrt();
    for it in 0..8 {
        for (row, wi) in jac.chunks_exact(n).zip(w.iter_mut()) {
            let mut acc = 0.0;
            for (a, b) in row.iter().zip(v.iter()) {
                acc += a * b;
            }
            *wi = acc;
        }
        let r = w.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(r > 0.0 && r.is_finite()) {
            return if r == 0.0 { 0.0 } else { f64::INFINITY };
        }
        if it >= 4 {
            growth *= r / r_prev;
        }
        // v has norm 1 from here on
        let inv = 1.0 / r;
        for (a, b) in v.iter_mut().zip(w.iter()) {
            *a = b * inv;
        }
        r_prev = 1.0;
    }
    growth.sqrt().sqrt()
}
