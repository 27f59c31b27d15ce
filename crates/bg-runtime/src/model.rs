//! The model interface: what generated code and the direct evaluator implement.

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
