//! The model interface: what generated code and the direct evaluator implement ([`Model`]), and
//! what they report ([`RhsError`], [`Energy`]).

use std::fmt;

/// A right-hand side that could not be evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum RhsError {
    /// The integrator may retry with a smaller step (for example Newton in an
    /// algebraic loop did not converge from this state).
    Recoverable(String),
    /// The simulation must stop (for example a singular mass matrix).
    Fatal(String),
}

impl fmt::Display for RhsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RhsError::Recoverable(m) => write!(f, "{m} (recoverable)"),
            RhsError::Fatal(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for RhsError {}

/// Energy bookkeeping at one instant (all in SI: J and W).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Total energy stored in C and I elements.
    pub stored: f64,
    /// Power delivered into the graph by sources (Se, Sf, MSe, MSf).
    pub supplied: f64,
    /// Power dissipated by R elements.
    pub dissipated: f64,
}

/// An explicit ODE model `dy/dt = f(t, y)` with named states and outputs.
///
/// Implementations must be deterministic and must not allocate in `rhs`.
/// Only the first five methods are required; the others let the stiff
/// integrators, the output writers and `bgc` do more (an analytic or
/// sparse Jacobian, outputs, discontinuities, energy).
///
/// # Example
///
/// Exponential decay `dy/dt = −k·y`, `y(0) = 1`, written by hand (the
/// code generator writes the same trait for a bond graph), with its
/// Jacobian and one output, then simulated:
///
/// ```
/// use bg_runtime::{simulate, Method, Model, RhsError, SolverOptions};
///
/// struct Decay {
///     k: f64,
/// }
///
/// impl Model for Decay {
///     fn name(&self) -> &str {
///         "decay"
///     }
///     fn n_states(&self) -> usize {
///         1
///     }
///     fn state_names(&self) -> Vec<String> {
///         vec!["y".into()]
///     }
///     fn initial_state(&self, y: &mut [f64]) {
///         y[0] = 1.0;
///     }
///     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
///         dy[0] = -self.k * y[0];
///         Ok(())
///     }
///     // optional: the analytic Jacobian (else finite differences)
///     fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
///         jac[0] = -self.k;
///         Ok(true)
///     }
///     // optional: outputs, recorded beside the states
///     fn output_names(&self) -> Vec<String> {
///         vec!["half_y".into()]
///     }
///     fn outputs(&self, _t: f64, y: &[f64], out: &mut [f64]) -> Result<(), RhsError> {
///         out[0] = 0.5 * y[0];
///         Ok(())
///     }
/// }
///
/// let model = Decay { k: 2.0 };
/// let opts = SolverOptions::new(Method::Dopri5, 0.0, 1.0).tol(1e-8, 1e-10);
/// let res = simulate(&model, &opts);
/// assert!(res.is_ok());
/// let y_end = res.traj.last_state().unwrap()[0];
/// assert!((y_end - (-2.0f64).exp()).abs() < 1e-7);
/// assert_eq!(res.traj.column_names(), ["t", "y", "half_y"]);
/// ```
pub trait Model {
    /// Model name (for results and messages).
    fn name(&self) -> &str;
    /// Number of states.
    fn n_states(&self) -> usize;
    /// State names, `n_states()` of them.
    fn state_names(&self) -> Vec<String>;
    /// Write the initial state into `y` (length `n_states()`).
    fn initial_state(&self, y: &mut [f64]);
    /// Evaluate `dy = f(t, y)`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError>;
    /// Analytic Jacobian `jac[i][j] = ∂f_i/∂y_j`, row-major, length n²;
    /// returns `Ok(false)` when the model has none (the integrator then uses
    /// finite differences of `rhs`).
    fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut [f64]) -> Result<bool, RhsError> {
        Ok(false)
    }
    /// Structural nonzeros of `∂f/∂y` as `(row, column)` pairs, each once,
    /// or `None` when the model does not know them (the integrator then
    /// treats the Jacobian as dense). Called once per simulation; stiff
    /// integrators use it to pick a banded or sparse factorisation and to
    /// group columns for finite differences.
    fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> {
        None
    }
    /// Analytic Jacobian entries in the order of [`Model::jacobian_pattern`]
    /// (`vals.len()` equals the pattern's length); returns `Ok(false)` when
    /// the model has none (the integrator then uses finite differences,
    /// grouping columns by the pattern).
    fn jacobian_values(&self, _t: f64, _y: &[f64], _vals: &mut [f64]) -> Result<bool, RhsError> {
        Ok(false)
    }
    /// The explicit time derivative `∂f_i/∂t` at `(t, y)` into `dfdt`
    /// (length `n_states()`), between discontinuities (a step input's
    /// derivative is 0 there); returns `Ok(false)` when the model has none
    /// (RODAS then takes a one-sided difference in `t`, one more rhs per
    /// Jacobian).
    fn time_derivative(&self, _t: f64, _y: &[f64], _dfdt: &mut [f64]) -> Result<bool, RhsError> {
        Ok(false)
    }
    /// Names of the declared outputs.
    fn output_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// Evaluate the declared outputs at `(t, y)` into `out`.
    fn outputs(&self, _t: f64, _y: &[f64], _out: &mut [f64]) -> Result<(), RhsError> {
        Ok(())
    }
    /// Times at which inputs jump or kink (steps, pulses); integrators stop
    /// and restart there.
    fn discontinuities(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Stored energy and source / dissipated power at `(t, y)`, if known.
    fn energy(&self, _t: f64, _y: &[f64]) -> Option<Energy> {
        None
    }
}
