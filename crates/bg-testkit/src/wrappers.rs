//! Models seen through a narrower window: the same model with its analytic
//! Jacobian or its sparsity pattern hidden, so a test or bench can compare
//! the solver's paths (differences, dense LU) on one model.

use bg_runtime::Model;

/// Methods of [`Model`] that a wrapper passes through to the model in its
/// field: `forward_model!(0 => name, n_states, rhs)` in an
/// `impl Model for` block writes `fn name(&self) -> &str { self.0.name() }`
/// and so on, for any of the methods below.
#[macro_export]
macro_rules! forward_model {
    ($field:tt => $($method:ident),* $(,)?) => {
        $($crate::forward_model!(@ $field $method);)*
    };
    (@ $f:tt name) => {
        fn name(&self) -> &str {
            self.$f.name()
        }
    };
    (@ $f:tt n_states) => {
        fn n_states(&self) -> usize {
            self.$f.n_states()
        }
    };
    (@ $f:tt state_names) => {
        fn state_names(&self) -> Vec<String> {
            self.$f.state_names()
        }
    };
    (@ $f:tt initial_state) => {
        fn initial_state(&self, y: &mut [f64]) {
            self.$f.initial_state(y)
        }
    };
    (@ $f:tt rhs) => {
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), $crate::runtime::RhsError> {
            self.$f.rhs(t, y, dy)
        }
    };
    (@ $f:tt jacobian) => {
        fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, $crate::runtime::RhsError> {
            self.$f.jacobian(t, y, jac)
        }
    };
    (@ $f:tt time_derivative) => {
        fn time_derivative(&self, t: f64, y: &[f64], dfdt: &mut [f64]) -> Result<bool, $crate::runtime::RhsError> {
            self.$f.time_derivative(t, y, dfdt)
        }
    };
    (@ $f:tt discontinuities) => {
        fn discontinuities(&self) -> Vec<f64> {
            self.$f.discontinuities()
        }
    };
    (@ $f:tt energy) => {
        fn energy(&self, t: f64, y: &[f64]) -> Option<$crate::runtime::Energy> {
            self.$f.energy(t, y)
        }
    };
}

/// The model with only its right-hand side (and its discontinuities): no
/// analytic Jacobian, no pattern, so the solver differences densely.
pub struct RhsOnly<'a, M: ?Sized>(pub &'a M);

impl<M: Model + ?Sized> Model for RhsOnly<'_, M> {
    crate::forward_model!(0 => name, n_states, state_names, initial_state, rhs, discontinuities);
}

/// The model with its sparsity pattern hidden (its dense Jacobian, time
/// derivative and energy kept): RODAS takes the dense LU.
pub struct NoPattern<'a, M: ?Sized>(pub &'a M);

impl<M: Model + ?Sized> Model for NoPattern<'_, M> {
    crate::forward_model!(0 => name, n_states, state_names, initial_state, rhs);
    crate::forward_model!(0 => jacobian, time_derivative, energy);
}
