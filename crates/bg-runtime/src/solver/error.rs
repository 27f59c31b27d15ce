//! Why a simulation stopped early: [`SimError`] and its [`SimErrorKind`].

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why a simulation stopped early.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SimErrorKind {
    /// NaN or infinity in these states (or their derivatives) persisted
    /// while the step size was reduced to its limit.
    NonFinite {
        /// Names of the offending states.
        states: Vec<String>,
    },
    /// The step size fell below `1e-14·max(|t|, 1e-12·(t_end − t_start))`.
    StepUnderflow,
    /// The model reported a fatal error.
    RhsFatal(String),
    /// `max_steps` reached.
    TooManySteps,
    /// The options are inconsistent (message says which).
    InvalidOptions(String),
    /// Stopped by [`SolverOptions::cancel`](super::SolverOptions::cancel) (e.g. Ctrl-C).
    Cancelled,
}

/// A failed simulation: where, with which step, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimError {
    /// Time of the last accepted state (the failing step started there).
    pub time: f64,
    /// Step size of the failing attempt.
    pub step: f64,
    /// Kind of failure.
    pub kind: SimErrorKind,
    /// Human-readable message naming time, step size and states.
    pub message: String,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for SimError {}
