//! Newton's method for the algebraic loops of a model: the one iteration that
//! both the direct evaluator of `bgc run` and generated Rust call, so that
//! both back ends iterate bit for bit alike.
//!
//! A loop of one unknown is solved by [`scalar`], a coupled block of several
//! unknowns by [`coupled`] (a dense LU with partial pivoting per step). Both
//! start from the given guess, halve a step up to [`MAX_HALVINGS`] times while
//! the residual grows, and stop after [`MAX_ITER`] steps or when every
//! unknown moved by at most [`TOL`]` · (1 + |z|)`.
//!
//! Laws such as an orifice's `Q = c·sign(Δp)·√|Δp|` have an infinite slope
//! where the flow vanishes, which is where a loop's iteration often starts.
//! There a Newton step is zero or not a number. [`scalar`] then looks for a
//! sign change of the residual around the iterate and finishes inside that
//! bracket (Newton steps while they stay inside it, Illinois steps
//! otherwise). [`coupled`] takes its Jacobian a little off such a point.

/// Most Newton steps per solve.
pub const MAX_ITER: usize = 60;
/// Step halvings tried per step while the residual grows.
pub const MAX_HALVINGS: usize = 4;
/// Relative step tolerance: converged when `|Δz| <= TOL · (1 + |z|)`.
pub const TOL: f64 = 1e-12;
/// Trial points of the search for a sign change, growing by 4 from
/// `1e-9 · (1 + |z|)` on either side: up to about 1e27 times that.
const BRACKET_TRIES: usize = 52;

/// Solve `R(z) = 0` for one unknown from `guess`; `eval(z)` returns
/// `(R(z), dR/dz)`.
///
/// Newton's iteration with step halving; where its step is not finite or
/// zero (an infinite or undefined slope) or leaves a bracket of the root
/// found on the way, the bracket takes over (see the module's text).
///
/// # Errors
/// When the iteration does not converge: `[z, |R(z)|, dR/dz]` at the last
/// iterate.
///
/// # Example
/// ```
/// let z = bg_runtime::newton::scalar(1.0, |z| (z * z - 2.0, 2.0 * z)).unwrap();
/// assert!((z - 2f64.sqrt()).abs() < 1e-15);
/// // an orifice in series with a linear resistance: the slope is infinite at the guess
/// let q = |dp: f64| dp.signum() * dp.abs().sqrt();
/// let z = bg_runtime::newton::scalar(0.0, |z| (q(z) + z - 2.0, f64::INFINITY)).unwrap();
/// assert!((z - 1.0).abs() < 1e-12);
/// ```
// inlined into each residual closure's caller, as the emitted helper was
#[inline(always)]
pub fn scalar(guess: f64, mut eval: impl FnMut(f64) -> (f64, f64)) -> Result<f64, [f64; 3]> {
    let mut z = guess;
    let (mut res, mut dres) = eval(z);
    let mut bracket: Option<Bracket> = None;
    for _ in 0..MAX_ITER {
        if !res.is_finite() || !z.is_finite() {
            break;
        }
        if res == 0.0 {
            return Ok(z);
        }
        let step = res / dres;
        let newton_ok = step.is_finite() && step != 0.0;
        let (zn, rn, dn) = match bracket.as_mut() {
            Some(b) if !(newton_ok && b.contains(z - step)) => {
                let zn = b.next_point();
                let (rn, dn) = eval(zn);
                (zn, rn, dn)
            }
            None if !newton_ok => {
                let Some(b) = Bracket::search(z, res, &mut eval) else {
                    break;
                };
                let zn = b.next_point();
                bracket = Some(b);
                let (rn, dn) = eval(zn);
                (zn, rn, dn)
            }
            _ => {
                let mut lambda = 1.0;
                let mut halvings = 0;
                loop {
                    let zn = z - lambda * step;
                    let (rn, dn) = eval(zn);
                    if (rn.is_finite() && rn.abs() <= res.abs()) || halvings == MAX_HALVINGS {
                        break (zn, rn, dn);
                    }
                    lambda *= 0.5;
                    halvings += 1;
                }
            }
        };
        let dz = (zn - z).abs();
        match bracket.as_mut() {
            Some(b) => b.update(zn, rn),
            None if rn.is_finite() && rn != 0.0 && rn.signum() != res.signum() => {
                bracket = Some(Bracket::new((z, res), (zn, rn)));
            }
            None => {}
        }
        z = zn;
        res = rn;
        dres = dn;
        let narrow = bracket.is_some_and(|b| b.width() <= TOL * (1.0 + z.abs()));
        if (dz <= TOL * (1.0 + z.abs()) || narrow) && res.is_finite() && z.is_finite() {
            return Ok(z);
        }
    }
    Err([z, res.abs(), dres])
}

/// Two points where the residual has opposite signs, the root between them.
#[derive(Clone, Copy)]
struct Bracket {
    /// `(z, R(z))` at each end.
    a: (f64, f64),
    b: (f64, f64),
    /// Which end the last update kept (`Some(true)` for `a`), for Illinois'
    /// halving of the kept end's residual.
    kept_a: Option<bool>,
}

impl Bracket {
    fn new(a: (f64, f64), b: (f64, f64)) -> Self {
        Bracket { a, b, kept_a: None }
    }

    /// A sign change of `R` around `z` (where `R(z) = r`): trial points on
    /// either side at distances growing by 4. `None` when there is none
    /// within reach or `R` stops being finite.
    fn search(z: f64, r: f64, eval: &mut impl FnMut(f64) -> (f64, f64)) -> Option<Bracket> {
        let mut h = 1e-9 * (1.0 + z.abs());
        for _ in 0..BRACKET_TRIES {
            for zt in [z + h, z - h] {
                let (rt, _) = eval(zt);
                if rt.is_finite() && (rt == 0.0 || rt.signum() != r.signum()) {
                    return Some(Bracket::new((z, r), (zt, rt)));
                }
            }
            h *= 4.0;
        }
        None
    }

    fn contains(&self, z: f64) -> bool {
        let (lo, hi) = (self.a.0.min(self.b.0), self.a.0.max(self.b.0));
        z > lo && z < hi
    }

    fn width(&self) -> f64 {
        (self.a.0 - self.b.0).abs()
    }

    /// The regula falsi point (the secant through the ends), or the
    /// midpoint where that is not strictly inside.
    fn next_point(&self) -> f64 {
        let ((za, ra), (zb, rb)) = (self.a, self.b);
        if ra == 0.0 {
            return za;
        }
        if rb == 0.0 {
            return zb;
        }
        let z = zb - rb * (zb - za) / (rb - ra);
        if self.contains(z) {
            z
        } else {
            0.5 * (za + zb)
        }
    }

    /// Replace the end whose residual has the sign of `R(z) = r`; the end
    /// kept twice in a row has its residual halved (Illinois), so that the
    /// secant does not stall on one side of a curved residual.
    fn update(&mut self, z: f64, r: f64) {
        if !r.is_finite() {
            // no sign to keep: the iteration stops at this iterate
            return;
        }
        if r.signum() == self.a.1.signum() {
            self.a = (z, r);
            if self.kept_a == Some(false) {
                self.b.1 *= 0.5;
            }
            self.kept_a = Some(false);
        } else {
            self.b = (z, r);
            if self.kept_a == Some(true) {
                self.a.1 *= 0.5;
            }
            self.kept_a = Some(true);
        }
    }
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
        if !finite(jac) || !solve_step(m, jac, res, lu, step) {
            // an infinite or undefined slope here (an orifice at zero flow):
            // the Jacobian a little off the iterate (the residual stays the
            // iterate's)
            for i in 0..m {
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                zn[i] = z[i] + sign * 1e-9 * (1.0 + z[i].abs());
            }
            eval(zn, rn, jac);
            if !finite(jac) || !solve_step(m, jac, res, lu, step) {
                break;
            }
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

/// `step = (∂R/∂z)⁻¹ R` by a dense LU of `jac` (row-major `m × m`) with
/// partial pivoting, in the scratch `lu`; false when the step is not finite
/// (a singular or non-finite Jacobian).
#[allow(clippy::needless_range_loop)]
fn solve_step(m: usize, jac: &[f64], res: &[f64], lu: &mut [f64], step: &mut [f64]) -> bool {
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
    step.iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An orifice: `Q = c·sign(Δp)·√|Δp|`, and its slope (infinite at 0).
    fn orifice(c: f64, dp: f64) -> (f64, f64) {
        let q = c * dp.signum() * dp.abs().sqrt();
        (q, 0.5 * c / dp.abs().sqrt())
    }

    /// The paper's regularised orifice `Q = K·Δp / (Δp² + p_tr²)^¼`.
    fn regularised(k: f64, p_tr: f64, dp: f64) -> (f64, f64) {
        let s = dp * dp + p_tr * p_tr;
        let q = k * dp / s.powf(0.25);
        (q, k * (s.powf(-0.25) - 0.5 * dp * dp * s.powf(-1.25)))
    }

    struct Case {
        name: &'static str,
        guess: f64,
        /// The residual and its slope.
        residual: fn(f64) -> (f64, f64),
        /// The root, from the closed form.
        root: f64,
    }

    const PS: f64 = 1e7;
    const C1: f64 = 1e-6;
    const C2: f64 = 2e-6;

    /// Two orifices in series, the unknown the pressure drop over the second.
    fn series(z: f64) -> (f64, f64) {
        let (q1, d1) = orifice(C1, PS - z);
        let (q2, d2) = orifice(C2, z);
        (q2 - q1, d2 + d1)
    }

    #[test]
    fn scalar_loops_of_orifices_against_closed_forms() {
        let cases = [
            // two orifices in series, the unknown the pressure drop over
            // the second: c1 √(ps − Δp2) = c2 √Δp2, Δp2 = ps c1² / (c1² + c2²)
            Case {
                name: "series, from zero",
                guess: 0.0,
                residual: series,
                root: PS * C1 * C1 / (C1 * C1 + C2 * C2),
            },
            Case {
                name: "series, from the supply pressure",
                guess: PS,
                residual: series,
                root: PS * C1 * C1 / (C1 * C1 + C2 * C2),
            },
            // an orifice in series with a linear resistance R: the flow
            // q = c √(ps − R q): q = (−R c² + c √(R² c² + 4 ps)) / 2
            Case {
                name: "orifice and linear resistance, unknown the flow",
                guess: 0.0,
                residual: |q| {
                    let r = 1e9;
                    let (qo, dqo) = orifice(C1, PS - r * q);
                    (q - qo, 1.0 + r * dqo)
                },
                root: {
                    let r = 1e9;
                    (-r * C1 * C1 + C1 * (r * r * C1 * C1 + 4.0 * PS).sqrt()) / 2.0
                },
            },
            // the regularised law, two equal orifices in series: Δp2 = ps / 2
            Case {
                name: "regularised, equal orifices in series",
                guess: 0.0,
                residual: |z| {
                    let (q1, d1) = regularised(1e-6, 1e5, PS - z);
                    let (q2, d2) = regularised(1e-6, 1e5, z);
                    (q2 - q1, d2 + d1)
                },
                root: PS / 2.0,
            },
            // a pneumatic-style law (isothermal: Q = c √(p_up² − p_down²)),
            // the unknown the middle pressure of two in series between ps
            // and p0: pm² = (c1² ps² + c2² p0²) / (c1² + c2²)
            Case {
                name: "pneumatic-style, middle pressure",
                guess: 1e5,
                residual: |pm| {
                    let (p0, ps) = (1e5, 8e5);
                    let (q1, d1) = orifice(C1, ps * ps - pm * pm);
                    let (q2, d2) = orifice(C2, pm * pm - p0 * p0);
                    (q1 - q2, -2.0 * pm * d1 - 2.0 * pm * d2)
                },
                root: {
                    let (p0, ps) = (1e5f64, 8e5f64);
                    ((C1 * C1 * ps * ps + C2 * C2 * p0 * p0) / (C1 * C1 + C2 * C2)).sqrt()
                },
            },
        ];
        for case in cases {
            let z = scalar(case.guess, case.residual)
                .unwrap_or_else(|e| panic!("{}: no convergence, {e:?}", case.name));
            let tol = 1e-10 * case.root.abs();
            assert!(
                (z - case.root).abs() <= tol,
                "{}: {z:e}, closed form {:e}",
                case.name,
                case.root
            );
        }
    }

    #[test]
    fn scalar_does_not_stop_at_a_zero_step() {
        // the slope is infinite at the guess and the residual is not zero
        let r = scalar(0.0, |z| orifice(1.0, z)).map(|z| z.abs());
        assert_eq!(r, Ok(0.0));
        let r = scalar(0.0, |z| {
            let (q, d) = orifice(1.0, z);
            (q - 3.0, d)
        });
        assert!((r.unwrap() - 9.0).abs() < 1e-9);
    }

    #[test]
    fn scalar_reports_a_residual_without_a_root() {
        let r = scalar(0.0, |z| (z * z + 1.0, 2.0 * z));
        assert!(r.is_err());
    }

    #[test]
    fn coupled_network_of_orifices_from_zero_flow() {
        // supply → o1 → node a → o2 → node b → o3 → tank, and o4 from a to
        // the tank: unknowns the pressures of a and b. With c2 = c3 the
        // branch a→b→tank is one orifice of c23 = c2/√2, so pa solves
        // c1 √(ps − pa) = (c4 + c23) √pa and pb = pa / 2.
        let (ps, c1, c2, c4) = (1e7, 1e-6, 2e-6, 0.5e-6);
        let residual = |z: &[f64], r: &mut [f64], jac: &mut [f64]| {
            let (pa, pb) = (z[0], z[1]);
            let (q1, d1) = orifice(c1, ps - pa);
            let (q2, d2) = orifice(c2, pa - pb);
            let (q3, d3) = orifice(c2, pb);
            let (q4, d4) = orifice(c4, pa);
            r[0] = q1 - q2 - q4;
            r[1] = q2 - q3;
            jac.copy_from_slice(&[-d1 - d2 - d4, d2, d2, -d2 - d3]);
        };
        let mut z = [0.0; 2];
        let mut work = [0.0; 2 * 4 + 4 * 2];
        coupled(&mut z, &mut work, residual).expect("converges");
        let c23 = c2 / 2f64.sqrt();
        let k = (c4 + c23) / c1;
        let pa = ps / (1.0 + k * k);
        assert!((z[0] - pa).abs() <= 1e-9 * pa, "pa {:e} vs {pa:e}", z[0]);
        assert!(
            (z[1] - pa / 2.0).abs() <= 1e-9 * pa,
            "pb {:e} vs {:e}",
            z[1],
            pa / 2.0
        );
    }
}
