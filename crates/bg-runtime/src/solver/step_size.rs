//! Step-size control after each attempt: Hairer's PI controller (DOPRI5, Tsit5), Gustafsson's
//! predictive controller (RODAS), BDF's own; and the order each method's first step is chosen for.

use super::bdf::Bdf;
use super::Method;

/// Safety factor on every controller's new step.
const SAFE: f64 = 0.9;
/// DOPRI5 and Tsit5: bounds on the step-size factor, and the PI
/// controller's weight of the previous error.
const DP_FACMIN: f64 = 0.2;
const DP_FACMAX: f64 = 10.0;
const DP_BETA: f64 = 0.04;
/// The exponent of the error in DOPRI5's PI controller, 1/5 − 0.75 β.
const DP_EXPO1: f64 = 0.2 - DP_BETA * 0.75;
/// ln 1e-4: the floor of the error remembered by the PI controller.
const LN_FACOLD_MIN: f64 = -9.210_340_371_976_182;
/// RODAS: bounds on the step-size factor.
const RO_FACMIN: f64 = 0.2;
const RO_FACMAX: f64 = 6.0;

/// The order Hairer's starting step is chosen for.
pub(super) fn initial_step_order(method: &Method) -> f64 {
    match method {
        Method::Rk4 { .. } => 4.0,
        Method::Dopri5 | Method::Tsit5 => 5.0,
        Method::Rodas => 4.0,
        // order 1 with its error estimate of order 2, as SciPy's BDF
        Method::Bdf => 2.0,
        Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
    }
}

/// The controllers' memory of past steps, reset at each segment start.
pub(super) struct StepControl {
    /// DOPRI5's PI memory, ln(facold): the controller's powers are taken
    /// as exp(a·ln err − β·ln facold), one ln and one exp a step instead
    /// of two powf, which cost twice as much.
    ln_facold: f64,
    /// RODAS: the last accepted step and its error (Gustafsson).
    ro_hold: f64,
    ro_errold: f64,
    ro_first: bool,
}

impl StepControl {
    pub(super) fn new() -> Self {
        StepControl {
            ln_facold: LN_FACOLD_MIN,
            ro_hold: 0.0,
            ro_errold: 0.0,
            ro_first: true,
        }
    }

    /// Forget the PI controller's previous error (after BDF hands back to Tsit5).
    pub(super) fn reset_pi(&mut self) {
        self.ln_facold = LN_FACOLD_MIN;
    }

    /// The step to try after an attempt of size `h` failed the error test
    /// with the scaled error `err > 1`.
    #[inline]
    pub(super) fn rejected(&self, method: &Method, bdf: &Bdf, h: f64, err: f64) -> f64 {
        match method {
            Method::Dopri5 | Method::Tsit5 => {
                let fac11 = (DP_EXPO1 * err.ln()).exp(); // err^expo1
                h / (1.0 / DP_FACMIN).min(fac11 / SAFE)
            }
            Method::Bdf => bdf.reject_h(h, err),
            _ => {
                let fac = (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(err.powf(0.25) / SAFE));
                h / fac
            }
        }
    }

    /// The next step after an accepted step of size `h` with the scaled
    /// error `err` (not yet bounded by the segment's largest step).
    #[inline]
    pub(super) fn accepted(&mut self, method: &Method, bdf: &mut Bdf, h: f64, err: f64) -> f64 {
        match method {
            Method::Dopri5 | Method::Tsit5 => {
                // err^expo1 / facold^β
                let ln_err = err.ln();
                let fac = (DP_EXPO1 * ln_err - DP_BETA * self.ln_facold).exp();
                let fac = (1.0 / DP_FACMAX).max((1.0 / DP_FACMIN).min(fac / SAFE));
                self.ln_facold = ln_err.max(LN_FACOLD_MIN);
                h / fac
            }
            Method::Bdf => bdf.next_h(h),
            _ => {
                let mut fac = (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(err.powf(0.25) / SAFE));
                if !self.ro_first {
                    let facpred =
                        (self.ro_hold / h) * (err * err / self.ro_errold).powf(0.25) / SAFE;
                    let facpred = (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(facpred));
                    fac = fac.max(facpred);
                }
                self.ro_first = false;
                self.ro_hold = h;
                self.ro_errold = err.max(1e-2);
                h / fac
            }
        }
    }
}
