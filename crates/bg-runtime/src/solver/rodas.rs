//! RODAS4, the stiffly accurate Rosenbrock method of Hairer & Wanner: its coefficients, one step
//! (six stages, one LU) and its 3rd-order dense output.

// Method coefficients are kept digit for digit as published.
#![allow(clippy::excessive_precision)]

use super::work::{Attempt, Step, Work};
use crate::model::{Model, RhsError};

// RODAS4: Hairer & Wanner, "Solving ODEs II", sect. VI.4, coefficients of
// rodas.f (METH = 1), in the formulation W = I/(γh) − J,
// W k_i = f(t + c_i h, y + Σ a_ij k_j) + d_i h f_t + Σ c_ij k_j / h.
pub(super) const RO_GAMMA: f64 = 0.25;
pub(super) const RO_C2: f64 = 0.386;
pub(super) const RO_C3: f64 = 0.21;
pub(super) const RO_C4: f64 = 0.63;
pub(super) const RO_D1: f64 = 0.25;
pub(super) const RO_D2: f64 = -0.1043;
pub(super) const RO_D3: f64 = 0.1035;
pub(super) const RO_D4: f64 = -0.3620000000000023e-01;
pub(super) const RO_A21: f64 = 0.1544000000000000e+01;
pub(super) const RO_A31: f64 = 0.9466785280815826e+00;
pub(super) const RO_A32: f64 = 0.2557011698983284e+00;
pub(super) const RO_A41: f64 = 0.3314825187068521e+01;
pub(super) const RO_A42: f64 = 0.2896124015972201e+01;
pub(super) const RO_A43: f64 = 0.9986419139977817e+00;
pub(super) const RO_A51: f64 = 0.1221224509226641e+01;
pub(super) const RO_A52: f64 = 0.6019134481288629e+01;
pub(super) const RO_A53: f64 = 0.1253708332932087e+02;
pub(super) const RO_A54: f64 = -0.6878860361058950e+00;
pub(super) const RO_C21: f64 = -0.5668800000000000e+01;
pub(super) const RO_C31: f64 = -0.2430093356833875e+01;
pub(super) const RO_C32: f64 = -0.2063599157091915e+00;
pub(super) const RO_C41: f64 = -0.1073529058151375e+00;
pub(super) const RO_C42: f64 = -0.9594562251023355e+01;
pub(super) const RO_C43: f64 = -0.2047028614809616e+02;
pub(super) const RO_C51: f64 = 0.7496443313967647e+01;
pub(super) const RO_C52: f64 = -0.1024680431464352e+02;
pub(super) const RO_C53: f64 = -0.3399990352819905e+02;
pub(super) const RO_C54: f64 = 0.1170890893206160e+02;
pub(super) const RO_C61: f64 = 0.8083246795921522e+01;
pub(super) const RO_C62: f64 = -0.7981132988064893e+01;
pub(super) const RO_C63: f64 = -0.3152159432874371e+02;
pub(super) const RO_C64: f64 = 0.1631930543123136e+02;
pub(super) const RO_C65: f64 = -0.6058818238834054e+01;
pub(super) const RO_D21: f64 = 0.1012623508344586e+02;
pub(super) const RO_D22: f64 = -0.7487995877610167e+01;
pub(super) const RO_D23: f64 = -0.3480091861555747e+02;
pub(super) const RO_D24: f64 = -0.7992771707568823e+01;
pub(super) const RO_D25: f64 = 0.1025137723295662e+01;
pub(super) const RO_D31: f64 = -0.6762803392801253e+00;
pub(super) const RO_D32: f64 = 0.6087714651680015e+01;
pub(super) const RO_D33: f64 = 0.1643084320892478e+02;
pub(super) const RO_D34: f64 = 0.2476722511418386e+02;
pub(super) const RO_D35: f64 = -0.6594389125716872e+01;

impl<M: Model + ?Sized> Work<'_, M> {
    /// One RODAS step: a fresh Jacobian and `∂f/∂t` unless current, `W`
    /// factorised, six stages, the error estimate in `k[5]`. Models of up
    /// to 16 states get a copy with their size a constant.
    pub(super) fn rodas_attempt(
        &mut self,
        step: Step<'_>,
        seg_end: f64,
    ) -> Result<Attempt, RhsError> {
        with_size!(self.n, N => self.rodas_core::<N>(step, seg_end))
    }

    /// [`Self::rodas_attempt`] for `N = self.n` states, or any number with
    /// `N = 0` (the stage loops then run to a size known at compile time).
    pub(super) fn rodas_core<const N: usize>(
        &mut self,
        step: Step<'_>,
        seg_end: f64,
    ) -> Result<Attempt, RhsError> {
        let (t, h, y, f0, ynew, fnew) = step.into_parts();
        let n = if N == 0 { self.n } else { N };
        if !self.jac_current {
            match self.jacobian(t, y, f0)? {
                Attempt::Done(_) => {}
                other => return Ok(other),
            }
            self.time_derivative(t, y, f0, seg_end)?;
            self.jac_current = true;
        }
        if !self.factor_w::<N>(1.0 / (RO_GAMMA * h)) {
            return Ok(Attempt::Singular);
        }
        let mut lin = std::mem::take(&mut self.lin);
        let mut k = std::mem::take(&mut self.k);
        let mut yt = std::mem::take(&mut self.ytmp);
        let mut ftmp = std::mem::take(&mut self.ftmp);
        let mut rv = std::mem::take(&mut self.rhsv);
        let ft = std::mem::take(&mut self.ft);
        let hi = 1.0 / h;
        let r = (|| -> Result<bool, RhsError> {
            // a literal again: the closure does not see the outer `n` as one
            let n = if N == 0 { self.n } else { N };
            // every vector as a slice of length n, so the stage loops
            // below carry no bounds checks
            let [k0, k1, k2, k3, k4, k5] = &mut k[..] else {
                unreachable!("rodas keeps six stage vectors")
            };
            let (k0, k1, k2) = (&mut k0[..n], &mut k1[..n], &mut k2[..n]);
            let (k3, k4, k5) = (&mut k3[..n], &mut k4[..n], &mut k5[..n]);
            let (y, f0, ft) = (&y[..n], &f0[..n], &ft[..n]);
            let (yt, ftmp, rv) = (&mut yt[..n], &mut ftmp[..n], &mut rv[..n]);
            let ynew = &mut ynew[..n];
            macro_rules! solve_into {
                ($dst:expr) => {{
                    if !lin.solve(rv) {
                        return Ok(false);
                    }
                    $dst.copy_from_slice(rv);
                }};
            }
            // stage 1
            for i in 0..n {
                rv[i] = f0[i] + h * RO_D1 * ft[i];
            }
            solve_into!(k0);
            // stage 2
            for i in 0..n {
                yt[i] = y[i] + RO_A21 * k0[i];
            }
            self.eval(t + RO_C2 * h, yt, ftmp)?;
            for i in 0..n {
                rv[i] = ftmp[i] + h * RO_D2 * ft[i] + RO_C21 * k0[i] * hi;
            }
            solve_into!(k1);
            // stage 3
            for i in 0..n {
                yt[i] = y[i] + RO_A31 * k0[i] + RO_A32 * k1[i];
            }
            self.eval(t + RO_C3 * h, yt, ftmp)?;
            for i in 0..n {
                rv[i] = ftmp[i] + h * RO_D3 * ft[i] + (RO_C31 * k0[i] + RO_C32 * k1[i]) * hi;
            }
            solve_into!(k2);
            // stage 4
            for i in 0..n {
                yt[i] = y[i] + RO_A41 * k0[i] + RO_A42 * k1[i] + RO_A43 * k2[i];
            }
            self.eval(t + RO_C4 * h, yt, ftmp)?;
            for i in 0..n {
                rv[i] = ftmp[i]
                    + h * RO_D4 * ft[i]
                    + (RO_C41 * k0[i] + RO_C42 * k1[i] + RO_C43 * k2[i]) * hi;
            }
            solve_into!(k3);
            // stage 5
            for i in 0..n {
                yt[i] = y[i] + RO_A51 * k0[i] + RO_A52 * k1[i] + RO_A53 * k2[i] + RO_A54 * k3[i];
            }
            self.eval(t + h, yt, ftmp)?;
            for i in 0..n {
                rv[i] = ftmp[i]
                    + (RO_C51 * k0[i] + RO_C52 * k1[i] + RO_C53 * k2[i] + RO_C54 * k3[i]) * hi;
            }
            solve_into!(k4);
            // stage 6 (embedded error)
            for i in 0..n {
                yt[i] += k4[i];
            }
            self.eval(t + h, yt, ftmp)?;
            for i in 0..n {
                rv[i] = ftmp[i]
                    + (RO_C61 * k0[i]
                        + RO_C62 * k1[i]
                        + RO_C63 * k2[i]
                        + RO_C64 * k3[i]
                        + RO_C65 * k4[i])
                        * hi;
            }
            solve_into!(k5);
            for i in 0..n {
                ynew[i] = yt[i] + k5[i];
            }
            self.eval(t + h, ynew, fnew)?;
            Ok(true)
        })();
        self.lin = lin;
        self.k = k;
        self.ytmp = yt;
        self.ftmp = ftmp;
        self.rhsv = rv;
        self.ft = ft;
        if !r? {
            return Ok(Attempt::Singular);
        }
        Ok(self.judge_step(n, Some(&self.k[5]), y, ynew, fnew))
    }

    /// RODAS's 3rd-order dense output coefficients of the step just taken.
    pub(super) fn rodas_dense_prepare(&mut self, y: &[f64], ynew: &[f64]) {
        let k = &self.k;
        for i in 0..self.n {
            self.cont[0][i] = y[i];
            self.cont[1][i] = ynew[i];
            self.cont[2][i] = RO_D21 * k[0][i]
                + RO_D22 * k[1][i]
                + RO_D23 * k[2][i]
                + RO_D24 * k[3][i]
                + RO_D25 * k[4][i];
            self.cont[3][i] = RO_D31 * k[0][i]
                + RO_D32 * k[1][i]
                + RO_D33 * k[2][i]
                + RO_D34 * k[3][i]
                + RO_D35 * k[4][i];
        }
    }
}
