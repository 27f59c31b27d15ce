// Newton's method on the m = z.len() unknowns of a coupled block, iterated
// as `bg_newton` iterates one: `eval(z, r, jac)` writes the residuals R(z)
// and ∂R/∂z (row-major m x m); each step solves ∂R/∂z · s = R by a dense LU
// with partial pivoting, halves the step up to 4 times while the residual
// norm grows, and stops when every component moved by at most
// 1e-12 (1 + |z_i|). `work` holds at least 2 m² + 4 m values. On failure z
// holds the last iterate and the error is its residual norm ‖R‖₂.
// This file is compiled into the direct evaluator and emitted verbatim into
// generated code, so both iterate bit for bit alike.
#[allow(clippy::needless_range_loop)]
fn bg_newton_vec(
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
    for _ in 0..60 {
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
            if (finite(rn) && nn <= nres) || halvings == 4 {
                break nn;
            }
            lambda *= 0.5;
            halvings += 1;
        };
        let mut small = true;
        for i in 0..m {
            small &= (zn[i] - z[i]).abs() <= 1e-12 * (1.0 + zn[i].abs());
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
