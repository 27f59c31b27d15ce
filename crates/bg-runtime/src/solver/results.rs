//! What a simulation hands back: the sampled [`Trajectory`], the solver's [`Stats`] and the [`SimResult`] around them.

use super::{LinearSolver, SimError};
use crate::rows::Rows;
use serde::{Deserialize, Serialize};

/// The sampled solution.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Output times.
    pub times: Vec<f64>,
    /// `states[k]` is the state at `times[k]`.
    pub states: Rows,
    /// `outputs[k]` are the model outputs at `times[k]`.
    pub outputs: Rows,
    /// State names.
    pub state_names: Vec<String>,
    /// Output names.
    pub output_names: Vec<String>,
}

impl Trajectory {
    /// All column names: `t`, then states, then outputs.
    pub fn column_names(&self) -> Vec<String> {
        let mut v = vec!["t".to_string()];
        v.extend(self.state_names.iter().cloned());
        v.extend(self.output_names.iter().cloned());
        v
    }

    /// One column by name (`t`, a state or an output).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        if name == "t" {
            return Some(self.times.clone());
        }
        if let Some(i) = self.state_names.iter().position(|s| s == name) {
            return Some(self.states.iter().map(|r| r[i]).collect());
        }
        if let Some(i) = self.output_names.iter().position(|s| s == name) {
            return Some(self.outputs.iter().map(|r| r[i]).collect());
        }
        None
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Last recorded state, if any.
    pub fn last_state(&self) -> Option<&[f64]> {
        self.states.last()
    }
}

/// Solver statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected step attempts (error test, recoverable rhs error, non-finite
    /// values, singular iteration matrix).
    pub rejected: usize,
    /// Right-hand-side evaluations (including finite-difference Jacobians).
    pub rhs_evals: usize,
    /// Jacobian evaluations (analytic or finite-difference).
    pub jac_evals: usize,
    /// LU factorisations.
    pub factorizations: usize,
    /// The linear solver RODAS used for the iteration matrix (`None` for
    /// the explicit methods).
    #[serde(default)]
    pub linear_solver: LinearSolver,
    /// Right-hand sides per finite-difference Jacobian: `n` without a
    /// sparsity pattern, the number of column groups with one; 0 when the
    /// Jacobian is analytic or not needed.
    #[serde(default)]
    pub fd_groups: usize,
    /// DOPRI5 and Tsit5: accepted steps tested for stiffness (every
    /// [`STIFF_TEST_EVERY`](super::STIFF_TEST_EVERY)-th; the test costs about 2 % of a step).
    #[serde(default)]
    pub stiff_tests: usize,
    /// Of those, the steps whose size was at the method's stability limit,
    /// `h·ρ ≥` [`STIFF_H_RHO`](super::STIFF_H_RHO) with `ρ` estimated from the two stages at
    /// `t + h` (Hairer's test, in the plain or the error test's weighted
    /// norm). Most of them so: the model is stiff there,
    /// the step size is set by stability rather than by the tolerance.
    #[serde(default)]
    pub stiff_steps: usize,
    /// [`Method::Auto`](super::Method::Auto): switches between Tsit5 and BDF.
    #[serde(default)]
    pub switches: usize,
}

/// Result of [`simulate`](super::simulate): the trajectory (up to the failure, if any), the
/// statistics and the error.
///
/// On failure the trajectory holds every requested output time before the
/// failure, followed by one extra sample: the last accepted state at
/// `error.time` (unless that time was already recorded).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    /// Sampled solution.
    pub traj: Trajectory,
    /// Statistics.
    pub stats: Stats,
    /// Failure, if the simulation did not reach `t_end`.
    pub error: Option<SimError>,
}

impl SimResult {
    /// True when `t_end` was reached.
    pub fn is_ok(&self) -> bool {
        self.error.is_none()
    }
}
