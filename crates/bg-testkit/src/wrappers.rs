//! Models seen through a narrower window: the same model with its analytic
//! Jacobian or its sparsity pattern hidden, so a test or bench can compare
//! the solver's paths (differences, dense LU) on one model.

use bg_runtime::{Energy, Model, RhsError};

/// The methods every window passes through to the model it wraps.
macro_rules! forward_to_the_model {
    () => {
        fn name(&self) -> &str {
            self.0.name()
        }
        fn n_states(&self) -> usize {
            self.0.n_states()
        }
        fn state_names(&self) -> Vec<String> {
            self.0.state_names()
        }
        fn initial_state(&self, y: &mut [f64]) {
            self.0.initial_state(y)
        }
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
            self.0.rhs(t, y, dy)
        }
    };
}

/// The model with only its right-hand side (and its discontinuities): no
/// analytic Jacobian, no pattern, so the solver differences densely.
pub struct RhsOnly<'a, M: ?Sized>(pub &'a M);

impl<M: Model + ?Sized> Model for RhsOnly<'_, M> {
    forward_to_the_model!();
    fn discontinuities(&self) -> Vec<f64> {
        self.0.discontinuities()
    }
}

/// The model with its sparsity pattern hidden (its dense Jacobian, time
/// derivative and energy kept): RODAS takes the dense LU.
pub struct NoPattern<'a, M: ?Sized>(pub &'a M);

impl<M: Model + ?Sized> Model for NoPattern<'_, M> {
    forward_to_the_model!();
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        self.0.jacobian(t, y, jac)
    }
    fn time_derivative(&self, t: f64, y: &[f64], dfdt: &mut [f64]) -> Result<bool, RhsError> {
        self.0.time_derivative(t, y, dfdt)
    }
    fn energy(&self, t: f64, y: &[f64]) -> Option<Energy> {
        self.0.energy(t, y)
    }
}
