//! Integrators and the common driver: options, results, statistics, errors.
//!
//! Five methods share one driver ([`simulate`]):
//!
//! * [`Method::Rk4`]: classical fixed-step Runge–Kutta of order 4; output
//!   between steps by cubic Hermite interpolation.
//! * [`Method::Dopri5`]: Dormand–Prince 5(4) with Hairer's PI step-size
//!   control (`beta = 0.04`) and the 4th-order continuous extension of
//!   DOPRI5 for output times.
//! * [`Method::Tsit5`]: Tsitouras' 5(4) pair (2011), seven stages with
//!   FSAL like DOPRI5 but with smaller error constants, the same PI
//!   controller, and its own 4th-order continuous extension.
//! * [`Method::Rodas`]: the stiffly accurate Rosenbrock method RODAS4 of
//!   Hairer & Wanner (order 4, embedded order 3, six stages, one LU per
//!   step), with Gustafsson's predictive step-size controller and RODAS's
//!   3rd-order dense output. Uses [`Model::jacobian`](crate::Model::jacobian) when it returns
//!   `Ok(true)`, else forward finite differences; `∂f/∂t` from
//!   [`Model::time_derivative`](crate::Model::time_derivative) when it returns `Ok(true)` (the generated
//!   models do), else by a forward (or, at the end of a segment, backward)
//!   difference, one more rhs per Jacobian.
//!
//!   When the model gives its Jacobian's sparsity pattern
//!   ([`Model::jacobian_pattern`](crate::Model::jacobian_pattern)), the Jacobian is kept as values in
//!   pattern order ([`Model::jacobian_values`](crate::Model::jacobian_values), else finite differences
//!   with one rhs per group of columns sharing no row), the states are
//!   renumbered by reverse Cuthill–McKee, and when the resulting band is
//!   narrow (`4·(2·kl + ku + 1) ≤ n`, `n ≥` [`BANDED_MIN_STATES`]) the
//!   iteration matrix is factorised by a banded LU
//!   ([`crate::linalg::BandLu`]): memory and cost per step linear in `n`,
//!   no state limit. When the band is wide, a sparse LU in minimum-degree
//!   order ([`crate::linalg::SparseLu`]) is used if its update count stays
//!   below the dense LU's `n³/12` and [`SPARSE_MAX_UPDATES`] (a tree of
//!   cells has no fill: linear in `n`). Otherwise the dense LU
//!   ([`crate::linalg::DenseLu`], nalgebra's factorisation, in place, with
//!   the pivots' reciprocals kept for the solves) is used, up to [`RODAS_MAX_STATES`] states.
//!   [`Stats::linear_solver`] says which.
//! * [`Method::Bdf`]: variable-order (1–5), variable-step BDF in the NDF
//!   form of Shampine and Reichelt (module `bdf`): a multistep method,
//!   on most steps one or two rhs and no Jacobian; the iteration matrix
//!   (the same linear solvers as RODAS's) is factorised again only when
//!   `h/α_q` moves by more than 30 %, the Jacobian re-evaluated only when
//!   Newton's iteration stalls or after 50 steps. Dense output by the
//!   interpolating polynomial.
//!
//! The driver splits `[t_start, t_end]` at [`Model::discontinuities`](crate::Model::discontinuities) and
//! restarts the method at each (fresh initial step, fresh `f(t, y)`), so no
//! step straddles a jump. Output times are interpolated with each method's
//! dense output, never stepped to.
//!
//! # Choosing and calling a method
//!
//! | the model is | take |
//! |---|---|
//! | not stiff, or not known to be | [`Method::Auto`] (Tsit5, BDF where stiff) or [`Method::Tsit5`] |
//! | stiff, small, an accurate answer wanted | [`Method::Rodas`] |
//! | stiff and large, or a loose tolerance | [`Method::Bdf`] |
//! | a fixed step wanted (teaching, checks) | [`Method::Rk4`] |
//!
//! ```
//! use bg_runtime::{simulate, simulate_with, Method, Model, OutputTimes, RhsError, SolverOptions};
//! # struct Decay;
//! # impl Model for Decay {
//! #     fn name(&self) -> &str { "decay" }
//! #     fn n_states(&self) -> usize { 1 }
//! #     fn state_names(&self) -> Vec<String> { vec!["y".into()] }
//! #     fn initial_state(&self, y: &mut [f64]) { y[0] = 1.0 }
//! #     fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
//! #         dy[0] = -1000.0 * y[0];
//! #         Ok(())
//! #     }
//! # }
//! // `Decay` implements `Model`: dy/dt = −1000·y, a stiff decay
//! let model = Decay;
//! for method in [Method::Auto, Method::Rodas, Method::Bdf] {
//!     let opts = SolverOptions::new(method, 0.0, 1.0)
//!         .tol(1e-6, 1e-9)
//!         .output(OutputTimes::Every(0.1));
//!     let res = simulate(&model, &opts);
//!     assert!(res.is_ok(), "{:?}", res.error);
//!     assert_eq!(res.traj.len(), 11); // t = 0, 0.1, …, 1
//!     println!("{}: {} steps, {} rhs", opts.method.name(), res.stats.steps, res.stats.rhs_evals);
//! }
//! // a fixed step; the samples streamed to a closure instead of stored
//! let opts = SolverOptions::new(Method::Rk4 { h: 1e-4 }, 0.0, 0.01);
//! let mut last = 1.0;
//! let (stats, error) = simulate_with(&model, &[1.0], &opts, |_t, y| last = y[0]);
//! assert!(error.is_none() && stats.steps == 100);
//! assert!((last - (-10.0f64).exp()).abs() < 1e-6);
//! ```
//!
//! # Layout
//!
//! [`simulate`] and its variants are in `driver` (the step loop) with
//! `sink` (where samples go) and `step_size` (the controllers); the state
//! the methods share is `work`; one file per method (`explicit_rk` with
//! the coefficients in `tableau`, `rodas`, `bdf`), and beside them the
//! Jacobian (`jacobian`), the iteration matrix's linear solver (`linear`),
//! stiffness detection (`stiffness`) and `auto`'s switching (`auto`);
//! the public types are in `options`, `results` and `error`.

// The macro first: textual scope, the method files below use it.
/// `$body` with the constant `$N` equal to the model's size `$n` for
/// 1 ≤ n ≤ 16 (a copy of the code per size, loops unrolled to it), and
/// `$N = 0` beyond (the code then reads the size at run time).
macro_rules! with_size {
    ($n:expr, $N:ident => $body:expr) => {
        with_size!(@arms $n, $N, $body, 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    };
    (@arms $n:expr, $N:ident, $body:expr, $($k:literal)*) => {
        match $n {
            $($k => {
                const $N: usize = $k;
                $body
            })*
            _ => {
                const $N: usize = 0;
                $body
            }
        }
    };
}

mod auto;
mod bdf;
mod driver;
mod error;
mod explicit_rk;
mod jacobian;
mod linear;
mod options;
mod results;
mod rodas;
mod sink;
mod step_size;
mod stiffness;
mod tableau;
mod work;

pub use crate::rows::Rows;
pub use driver::{simulate, simulate_from, simulate_with};
pub use error::{SimError, SimErrorKind};
pub use linear::{LinearSolver, BANDED_MIN_STATES, RODAS_MAX_STATES, SPARSE_MAX_UPDATES};
pub use options::{CancelFlag, Method, OutputTimes, Progress, SolverOptions, DEFAULT_MAX_ROWS};
pub use results::{SimResult, Stats, Trajectory};
pub use stiffness::{STIFF_H_RHO, STIFF_TEST_EVERY};
