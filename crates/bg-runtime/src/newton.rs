//! Newton's method for the algebraic loops of a model: the one iteration that
//! both the direct evaluator of `bgc run` and generated Rust call, so that
//! both back ends iterate bit for bit alike.
//!
//! A loop of one unknown is solved by [`scalar`], a coupled block of several
//! unknowns by [`coupled`] (a dense LU with partial pivoting per step). Both
//! start from the given guess, halve a step up to [`MAX_HALVINGS`] times while
//! the residual grows, and stop after [`MAX_ITER`] steps or when every
//! unknown moved by at most [`TOL`]` · (1 + |z|)`.

/// Most Newton steps per solve.
pub const MAX_ITER: usize = 60;
/// Step halvings tried per step while the residual grows.
pub const MAX_HALVINGS: usize = 4;
/// Relative step tolerance: converged when `|Δz| <= TOL · (1 + |z|)`.
pub const TOL: f64 = 1e-12;

/// Solve `R(z) = 0` for one unknown from `guess`; `eval(z)` returns
/// `(R(z), dR/dz)`.
///
/// # Errors
/// When the iteration does not converge: `[z, |R(z)|, dR/dz]` at the last
/// iterate.
///
/// # Example
/// ```
/// let z = bg_runtime::newton::scalar(1.0, |z| (z * z - 2.0, 2.0 * z)).unwrap();
/// assert!((z - 2f64.sqrt()).abs() < 1e-15);
/// ```
// inlined into each residual closure's caller, as the emitted helper was
#[inline(always)]
pub fn scalar(guess: f64, mut eval: impl FnMut(f64) -> (f64, f64)) -> Result<f64, [f64; 3]> {
    let mut z = guess;
    let (mut res, mut dres) = eval(z);
    for _ in 0..MAX_ITER {
        if !res.is_finite() || !z.is_finite() {
            break;
        }
        if res == 0.0 {
            return Ok(z);
        }
        let step = res / dres;
        if !step.is_finite() {
            break;
        }
        let mut lambda = 1.0;
        let mut halvings = 0;
        let (zn, rn, dn) = loop {
            let zn = z - lambda * step;
            let (rn, dn) = eval(zn);
            if (rn.is_finite() && rn.abs() <= res.abs()) || halvings == MAX_HALVINGS {
                break (zn, rn, dn);
            }
            lambda *= 0.5;
            halvings += 1;
        };
        let dz = (zn - z).abs();
        z = zn;
        res = rn;
        dres = dn;
        if dz <= TOL * (1.0 + z.abs()) && res.is_finite() && z.is_finite() {
            return Ok(z);
        }
    }
    Err([z, res.abs(), dres])
}

/// Solve `R(z) = 0` for the `m = z.len()` unknowns of a coupled block,
/// iterated as [`scalar`] iterates one: `eval(z, r, jac)` writes the
/// residuals R(z) into `r` and ∂R/∂z (row-major m × m) into `jac`. Each step
/// solves ∂R/∂z · s = R by a dense LU with partial pivoting. `work` holds at
/// least 2 m² + 4 m values; `z` holds the guess on entry and the solution
/// (or, on failure, the last iterate) on return.
///
/// # Errors
/// When the iteration does not converge: the residual norm ‖R‖₂ at the last
/// iterate.
///
/// # Example
/// ```
/// // x + y = 3, x - y = 1
/// let mut z = [0.0; 2];
/// let mut work = [0.0; 2 * 4 + 4 * 2];
/// bg_runtime::newton::coupled(&mut z, &mut work, |z, r, jac| {
///     r[0] = z[0] + z[1] - 3.0;
///     r[1] = z[0] - z[1] - 1.0;
///     jac.copy_from_slice(&[1.0, 1.0, 1.0, -1.0]);
/// })
/// .unwrap();
/// assert_eq!(z, [2.0, 1.0]);
/// ```
#[allow(clippy::needless_range_loop)]
pub fn coupled(
    z: &mut [f64],
    work: &mut [f64],
    mut eval: impl FnMut(&[f64], &mut [f64], &mut [f64]),
) -> Result<(), f64> {
    let m = z.len();
    let (res, rest) = work.split_at_mut(m);
    let (jac, rest) = rest.split_at_mut(m * m);
    let (rn, rest) = rest.split_at_mut(m);
    let (lu, rest) = rest.split_at_mut(m * m);
    let (step, rest) = rest.split_at_mut(m);
    let zn = &mut rest[..m];
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    eval(z, res, jac);
    let mut nres = norm(res);
    for _ in 0..MAX_ITER {
        if !finite(res) || !finite(z) {
            break;
        }
        if res.iter().all(|&x| x == 0.0) {
            return Ok(());
        }
        // step = (∂R/∂z)⁻¹ R
        lu.copy_from_slice(jac);
        step.copy_from_slice(res);
        for k in 0..m {
            let mut p = k;
            for i in k + 1..m {
                if lu[i * m + k].abs() > lu[p * m + k].abs() {
                    p = i;
                }
            }
            if p != k {
                for j in 0..m {
                    lu.swap(k * m + j, p * m + j);
                }
                step.swap(k, p);
            }
            let piv = lu[k * m + k];
            for i in k + 1..m {
                let f = lu[i * m + k] / piv;
                for j in k + 1..m {
                    lu[i * m + j] -= f * lu[k * m + j];
                }
                step[i] -= f * step[k];
            }
        }
        for k in (0..m).rev() {
            let mut s = step[k];
            for j in k + 1..m {
                s -= lu[k * m + j] * step[j];
            }
            step[k] = s / lu[k * m + k];
        }
        if !finite(step) {
            break;
        }
        let mut lambda = 1.0;
        let mut halvings = 0;
        let nn = loop {
            for i in 0..m {
                zn[i] = z[i] - lambda * step[i];
            }
            eval(zn, rn, lu);
            let nn = norm(rn);
            if (finite(rn) && nn <= nres) || halvings == MAX_HALVINGS {
                break nn;
            }
            lambda *= 0.5;
            halvings += 1;
        };
        let mut small = true;
        for i in 0..m {
            small &= (zn[i] - z[i]).abs() <= TOL * (1.0 + zn[i].abs());
        }
        z.copy_from_slice(zn);
        res.copy_from_slice(rn);
        jac.copy_from_slice(lu);
        nres = nn;
        if small && finite(res) && finite(z) {
            return Ok(());
        }
    }
    Err(nres)
}
