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
//!   3rd-order dense output. Uses [`Model::jacobian`] when it returns
//!   `Ok(true)`, else forward finite differences; `∂f/∂t` from
//!   [`Model::time_derivative`] when it returns `Ok(true)` (the generated
//!   models do), else by a forward (or, at the end of a segment, backward)
//!   difference, one more rhs per Jacobian.
//!
//!   When the model gives its Jacobian's sparsity pattern
//!   ([`Model::jacobian_pattern`]), the Jacobian is kept as values in
//!   pattern order ([`Model::jacobian_values`], else finite differences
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
//! The driver splits `[t_start, t_end]` at [`Model::discontinuities`] and
//! restarts the method at each (fresh initial step, fresh `f(t, y)`), so no
//! step straddles a jump. Output times are interpolated with each method's
//! dense output, never stepped to.

// Method coefficients are kept digit for digit as published.
#![allow(clippy::excessive_precision)]

use crate::linalg::{bandwidth, color_columns, invert, rcm, BandLu, DenseLu, SparseLu};
use crate::model::{Model, RhsError};
pub use crate::rows::Rows;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// A flag that stops a running simulation at its next step (set it from
/// another thread, e.g. a Ctrl-C handler). Clones share the flag.
#[derive(Clone, Debug, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

impl CancelFlag {
    /// A new, unset flag.
    pub fn new() -> Self {
        CancelFlag::default()
    }
    /// Ask the simulations watching this flag to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Has [`CancelFlag::cancel`] been called?
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

impl PartialEq for CancelFlag {
    /// Two flags are equal when they are the same flag.
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// The time a running simulation has reached, readable from another thread
/// (for a progress display). Clones share the value.
#[derive(Clone, Debug, Default)]
pub struct Progress(Arc<AtomicU64>);

impl Progress {
    pub fn new() -> Self {
        Progress::default()
    }
    /// Record the time reached (called by the integrator once per step).
    pub fn set(&self, t: f64) {
        self.0.store(t.to_bits(), Ordering::Relaxed);
    }
    /// The time reached so far.
    pub fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
}

impl PartialEq for Progress {
    /// Two progress values are equal when they are the same shared value.
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// Integration method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Method {
    /// Classical Runge–Kutta 4 with fixed step `h` (last step of each segment
    /// shortened to land on the segment end).
    Rk4 {
        /// Step size.
        h: f64,
    },
    /// Dormand–Prince 5(4), adaptive, with dense output.
    Dopri5,
    /// Tsitouras 5(4), adaptive, with dense output: usually fewer steps
    /// than DOPRI5 for the same error.
    Tsit5,
    /// RODAS4 (Hairer–Wanner) Rosenbrock method for stiff problems.
    Rodas,
    /// Variable-order (1–5) BDF in the NDF form of Shampine and Reichelt
    /// (MATLAB's `ode15s`, SciPy's `BDF`), for stiff problems: one or two
    /// rhs and no Jacobian per step on most steps, the iteration matrix
    /// factorised again only when the step or order changes it by more
    /// than 30 %.
    Bdf,
    /// Tsit5 while the problem is not stiff, BDF where it is (LSODA's idea):
    /// Tsit5's stiffness test (Hairer's, on every fourth step), positive
    /// three times in a row, hands over to BDF (with a dense Jacobian only
    /// if `h·ρ ≥ 1` there, and BDF's first step uses that Jacobian),
    /// started from Tsit5's last five points at order 4; BDF hands back
    /// when its step stays below
    /// 0.7 × the step Tsit5 could take stably (3/ρ, ρ the dense Jacobian's
    /// spectral radius; with a banded or sparse Jacobian BDF keeps the
    /// segment). Each segment starts with Tsit5; on a model that is never
    /// stiff this is Tsit5, step for step.
    Auto,
}

impl Method {
    /// Short solver name used in results files.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Tsit5 => "tsit5",
            Method::Rodas => "rodas4",
            Method::Bdf => "bdf",
            Method::Auto => "auto",
        }
    }
}

/// When to record the solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum OutputTimes {
    /// Exactly these times (sorted by the driver; values outside
    /// `[t_start, t_end]` dropped; `t_start` and `t_end` always added).
    Times(Vec<f64>),
    /// `t_start, t_start + dt, …` and `t_end`.
    Every(f64),
    /// Every accepted step end (plus `t_start`).
    Steps,
}

/// Options common to all methods.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Integration method.
    pub method: Method,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance: one value for all states, or one per state.
    pub atol: Vec<f64>,
    /// Initial step size (default: Hairer's automatic choice).
    pub h0: Option<f64>,
    /// Largest step size allowed (default: the segment length).
    pub max_step: Option<f64>,
    /// Limit on the number of accepted + rejected steps.
    pub max_steps: usize,
    /// Start time.
    pub t_start: f64,
    /// End time.
    pub t_end: f64,
    /// Output times.
    pub output: OutputTimes,
    /// Testing aid: if set, `Dopri5`, `Tsit5`, `Rodas` and `Bdf` take
    /// constant steps of this size (last step of a segment shortened) and
    /// never reject on the error estimate (`Bdf` then stays at order 1).
    /// Used to measure orders of convergence.
    pub fixed_step: Option<f64>,
    /// Checked once per step: when set, the simulation stops with
    /// [`SimErrorKind::Cancelled`], keeping the trajectory computed so far.
    #[serde(skip)]
    pub cancel: Option<CancelFlag>,
    /// Updated once per step with the time reached (a progress display reads it).
    #[serde(skip)]
    pub progress: Option<Progress>,
}

impl SolverOptions {
    /// Defaults: `rtol = 1e-6`, `atol = 1e-9`, 1e6 steps, output every
    /// `(t_end - t_start) / 500`.
    pub fn new(method: Method, t_start: f64, t_end: f64) -> Self {
        SolverOptions {
            method,
            rtol: 1e-6,
            atol: vec![1e-9],
            h0: None,
            max_step: None,
            max_steps: 1_000_000,
            t_start,
            t_end,
            output: OutputTimes::Every((t_end - t_start) / 500.0),
            fixed_step: None,
            cancel: None,
            progress: None,
        }
    }

    /// Builder: set tolerances (scalar atol).
    pub fn tol(mut self, rtol: f64, atol: f64) -> Self {
        self.rtol = rtol;
        self.atol = vec![atol];
        self
    }

    /// Builder: set the output times.
    pub fn output(mut self, output: OutputTimes) -> Self {
        self.output = output;
        self
    }
}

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
    /// [`STIFF_TEST_EVERY`]-th; the test costs about 2 % of a step).
    #[serde(default)]
    pub stiff_tests: usize,
    /// Of those, the steps whose size was at the method's stability limit,
    /// `h·ρ ≥` [`STIFF_H_RHO`] with `ρ` estimated from the two stages at
    /// `t + h` (Hairer's test, in the plain or the error test's weighted
    /// norm). Most of them so: the model is stiff there,
    /// the step size is set by stability rather than by the tolerance.
    #[serde(default)]
    pub stiff_steps: usize,
    /// [`Method::Auto`]: switches between Tsit5 and BDF.
    #[serde(default)]
    pub switches: usize,
}

/// [`Method::Auto`]: positive stiffness tests in a row (one every
/// [`STIFF_TEST_EVERY`] steps) before Tsit5 hands over to BDF.
const AUTO_STIFF_TESTS: usize = 3;
/// [`Method::Auto`]: Tsit5's points kept for BDF's start (order one less).
const AUTO_HIST: usize = 5;
/// [`Method::Auto`]: `h·ρ` of a stable Tsit5 step (its real stability
/// limit is about 3.5), from which BDF's estimate of Tsit5's step comes.
const AUTO_H_RHO: f64 = 3.0;
/// [`Method::Auto`]: BDF hands back when its step is below this share of
/// Tsit5's stable step (a Tsit5 step costs about 1.4 BDF steps on the
/// paper's models), on [`AUTO_BACK_STEPS`] steps in a row.
const AUTO_BACK: f64 = 0.7;
const AUTO_BACK_STEPS: usize = 5;
/// [`Method::Auto`]: steps with one method before the next switch (on H1,
/// which switches most, 10 took 5 % more instructions at equal error, 30
/// and 40 more still).
const AUTO_MIN_STEPS: usize = 20;
/// [`Method::Auto`]: with a dense Jacobian, Tsit5 hands over to BDF only
/// when `h·ρ(J)` at the switch is at least this (ρ by power iteration):
/// the stiffness test's estimate is a quotient of two stages, which a
/// badly scaled or non-normal model can make too high.
const AUTO_CONFIRM_H_RHO: f64 = 1.0;

/// `h·ρ` from which an explicit step counts as stability-bound: about the
/// real stability limit of DOPRI5 (3.3) and Tsit5 (3.5), Hairer's 3.25.
pub const STIFF_H_RHO: f64 = 3.25;

/// DOPRI5 and Tsit5 run the stiffness test on every this many accepted steps.
pub const STIFF_TEST_EVERY: usize = 4;

/// Hairer's stiffness test from two stages at the same time `t + h`:
/// whether `h·‖f(y₁) − f(y₂)‖ / ‖y₁ − y₂‖ ≥` [`STIFF_H_RHO`], in the
/// plain norm (Hairer's) or in the error test's weighted norm
/// (`1/(atol_i + rtol·|y₁ᵢ|)`; a diagonal scaling keeps the eigenvalues).
/// The weighted quotient sees a stiff component that is small in size:
/// Robertson's y₂ ~ 1e-5, whose plain quotient stayed below the limit for
/// 43,000 Tsit5 steps in `auto` (250,000 rhs; 27,000 with both). On P1
/// and H1 it changes no result. Compared squared: no root in the hot path.
#[inline]
fn stability_bound(
    h: f64,
    f1: &[f64],
    f2: &[f64],
    y1: &[f64],
    y2: &[f64],
    atol: &[f64],
    rtol: f64,
) -> bool {
    let n = f1.len();
    let (f2, y1, y2, atol) = (&f2[..n], &y1[..n], &y2[..n], &atol[..n]);
    let (mut num, mut den) = (0.0, 0.0);
    let (mut wnum, mut wden) = (0.0, 0.0);
    for i in 0..n {
        let w = 1.0 / (atol[i] + rtol * y1[i].abs());
        let (df, dy) = (f1[i] - f2[i], y1[i] - y2[i]);
        num += df * df;
        den += dy * dy;
        wnum += df * df * w * w;
        wden += dy * dy * w * w;
    }
    if wden > 0.0 && h * h * wnum >= STIFF_H_RHO * STIFF_H_RHO * wden {
        return true;
    }
    den > 0.0 && h * h * num >= STIFF_H_RHO * STIFF_H_RHO * den
}

/// How RODAS solves with its iteration matrix `W = I/(γh) − J`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinearSolver {
    /// No linear algebra (explicit method).
    #[default]
    None,
    /// Dense LU with partial pivoting (`n²` storage, `n³/3` per
    /// factorisation): models without a sparsity pattern, small models, and
    /// patterns with a wide band.
    Dense,
    /// Banded LU with partial pivoting after a reverse Cuthill–McKee
    /// reordering of the Jacobian's sparsity pattern: `lower` sub- and
    /// `upper` superdiagonals in that order (cost linear in `n` for a fixed
    /// bandwidth).
    Banded {
        /// Subdiagonals.
        lower: usize,
        /// Superdiagonals.
        upper: usize,
    },
    /// Sparse LU after a minimum-degree ordering of the pattern, pivots on
    /// the diagonal (patterns a band does not fit: trees, meshes); `fill`
    /// entries in L and U (none beyond the pattern for a tree).
    Sparse {
        /// Stored entries of L and U besides the diagonal.
        fill: usize,
    },
}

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
    /// Stopped by [`SolverOptions::cancel`] (e.g. Ctrl-C).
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

/// Result of [`simulate`]: the trajectory (up to the failure, if any), the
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

// ---------------------------------------------------------------------------
// Coefficients

// Dormand & Prince (1980), as in Hairer's DOPRI5.
const DP_C2: f64 = 1.0 / 5.0;
const DP_C3: f64 = 3.0 / 10.0;
const DP_C4: f64 = 4.0 / 5.0;
const DP_C5: f64 = 8.0 / 9.0;
const DP_A21: f64 = 1.0 / 5.0;
const DP_A31: f64 = 3.0 / 40.0;
const DP_A32: f64 = 9.0 / 40.0;
const DP_A41: f64 = 44.0 / 45.0;
const DP_A42: f64 = -56.0 / 15.0;
const DP_A43: f64 = 32.0 / 9.0;
const DP_A51: f64 = 19372.0 / 6561.0;
const DP_A52: f64 = -25360.0 / 2187.0;
const DP_A53: f64 = 64448.0 / 6561.0;
const DP_A54: f64 = -212.0 / 729.0;
const DP_A61: f64 = 9017.0 / 3168.0;
const DP_A62: f64 = -355.0 / 33.0;
const DP_A63: f64 = 46732.0 / 5247.0;
const DP_A64: f64 = 49.0 / 176.0;
const DP_A65: f64 = -5103.0 / 18656.0;
const DP_A71: f64 = 35.0 / 384.0;
const DP_A73: f64 = 500.0 / 1113.0;
const DP_A74: f64 = 125.0 / 192.0;
const DP_A75: f64 = -2187.0 / 6784.0;
const DP_A76: f64 = 11.0 / 84.0;
const DP_E1: f64 = 71.0 / 57600.0;
const DP_E3: f64 = -71.0 / 16695.0;
const DP_E4: f64 = 71.0 / 1920.0;
const DP_E5: f64 = -17253.0 / 339200.0;
const DP_E6: f64 = 22.0 / 525.0;
const DP_E7: f64 = -1.0 / 40.0;
// Dense output (Hairer, DOPRI5 CONTD5).
const DP_D1: f64 = -12715105075.0 / 11282082432.0;
const DP_D3: f64 = 87487479700.0 / 32700410799.0;
const DP_D4: f64 = -10690763975.0 / 1880347072.0;
const DP_D5: f64 = 701980252875.0 / 199316789632.0;
const DP_D6: f64 = -1453857185.0 / 822651844.0;
const DP_D7: f64 = 69997945.0 / 29380423.0;

// RODAS4: Hairer & Wanner, "Solving ODEs II", sect. VI.4, coefficients of
// rodas.f (METH = 1), in the formulation W = I/(γh) − J,
// W k_i = f(t + c_i h, y + Σ a_ij k_j) + d_i h f_t + Σ c_ij k_j / h.
const RO_GAMMA: f64 = 0.25;
const RO_C2: f64 = 0.386;
const RO_C3: f64 = 0.21;
const RO_C4: f64 = 0.63;
const RO_D1: f64 = 0.25;
const RO_D2: f64 = -0.1043;
const RO_D3: f64 = 0.1035;
const RO_D4: f64 = -0.3620000000000023e-01;
const RO_A21: f64 = 0.1544000000000000e+01;
const RO_A31: f64 = 0.9466785280815826e+00;
const RO_A32: f64 = 0.2557011698983284e+00;
const RO_A41: f64 = 0.3314825187068521e+01;
const RO_A42: f64 = 0.2896124015972201e+01;
const RO_A43: f64 = 0.9986419139977817e+00;
const RO_A51: f64 = 0.1221224509226641e+01;
const RO_A52: f64 = 0.6019134481288629e+01;
const RO_A53: f64 = 0.1253708332932087e+02;
const RO_A54: f64 = -0.6878860361058950e+00;
const RO_C21: f64 = -0.5668800000000000e+01;
const RO_C31: f64 = -0.2430093356833875e+01;
const RO_C32: f64 = -0.2063599157091915e+00;
const RO_C41: f64 = -0.1073529058151375e+00;
const RO_C42: f64 = -0.9594562251023355e+01;
const RO_C43: f64 = -0.2047028614809616e+02;
const RO_C51: f64 = 0.7496443313967647e+01;
const RO_C52: f64 = -0.1024680431464352e+02;
const RO_C53: f64 = -0.3399990352819905e+02;
const RO_C54: f64 = 0.1170890893206160e+02;
const RO_C61: f64 = 0.8083246795921522e+01;
const RO_C62: f64 = -0.7981132988064893e+01;
const RO_C63: f64 = -0.3152159432874371e+02;
const RO_C64: f64 = 0.1631930543123136e+02;
const RO_C65: f64 = -0.6058818238834054e+01;
const RO_D21: f64 = 0.1012623508344586e+02;
const RO_D22: f64 = -0.7487995877610167e+01;
const RO_D23: f64 = -0.3480091861555747e+02;
const RO_D24: f64 = -0.7992771707568823e+01;
const RO_D25: f64 = 0.1025137723295662e+01;
const RO_D31: f64 = -0.6762803392801253e+00;
const RO_D32: f64 = 0.6087714651680015e+01;
const RO_D33: f64 = 0.1643084320892478e+02;
const RO_D34: f64 = 0.2476722511418386e+02;
const RO_D35: f64 = -0.6594389125716872e+01;

// Step-size control.
const SAFE: f64 = 0.9;
const DP_FACMIN: f64 = 0.2;
const DP_FACMAX: f64 = 10.0;
const DP_BETA: f64 = 0.04;
/// The exponent of the error in DOPRI5's PI controller, 1/5 − 0.75 β.
const DP_EXPO1: f64 = 0.2 - DP_BETA * 0.75;
/// ln 1e-4: the floor of the error remembered by the PI controller.
const LN_FACOLD_MIN: f64 = -9.210_340_371_976_182;

// Tsitouras 5(4): Ch. Tsitouras, Runge–Kutta pairs of order 5(4) satisfying
// only the first column simplifying assumption, Comput. Math. Appl. 62
// (2011) 770–775. Row 7 is the 5th-order solution (FSAL); `TS_E` gives the
// error estimate h·Σ e_i k_i; `ts_dense` the continuous extension. The
// order conditions are checked in the tests below.
const TS_C: [f64; 7] = [0.0, 0.161, 0.327, 0.9, 0.980_025_540_904_509_7, 1.0, 1.0];
const TS_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.161, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        -0.008_480_655_492_356_989,
        0.335_480_655_492_357,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        2.897_153_057_105_493,
        -6.359_448_489_975_075,
        4.362_295_432_869_581_5,
        0.0,
        0.0,
        0.0,
    ],
    [
        5.325_864_828_439_257,
        -11.748_883_564_062_828,
        7.495_539_342_889_836_5,
        -0.092_495_066_361_755_25,
        0.0,
        0.0,
    ],
    [
        5.861_455_442_946_42,
        -12.920_969_317_847_11,
        8.159_367_898_576_159,
        -0.071_584_973_281_401,
        -0.028_269_050_394_068_383,
        0.0,
    ],
    [
        0.096_460_766_818_065_23,
        0.01,
        0.479_889_650_414_499_6,
        1.379_008_574_103_742,
        -3.290_069_515_436_081,
        2.324_710_524_099_774,
    ],
];
const TS_E: [f64; 7] = [
    -0.001_780_011_052_225_777_1,
    -0.000_816_434_459_656_746_9,
    0.007_880_878_010_261_995,
    -0.144_711_007_173_262_9,
    0.582_357_165_452_555_2,
    -0.458_082_105_929_186_97,
    1.0 / 66.0,
];

/// Weights of the continuous extension of Tsit5 at `θ ∈ [0, 1]`
/// (`y(t + θh) ≈ y + h Σ b_i(θ) k_i`, order 4; `b_i(1)` are the weights).
fn ts_dense(th: f64) -> [f64; 7] {
    let t2 = th * th;
    [
        -1.053_088_497_729_021_6
            * th
            * (th - 1.329_989_018_975_141_2)
            * (t2 - 1.436_402_854_171_635_1 * th + 0.713_981_691_707_420_9),
        0.1017 * t2 * (t2 - 2.196_656_833_824_975_4 * th + 1.294_985_250_737_463_1),
        2.490_627_285_651_252_8
            * t2
            * (t2 - 2.385_356_454_720_616_6 * th + 1.578_034_682_080_924_9),
        -16.548_102_889_244_902
            * (th - 1.217_129_272_955_332_4)
            * (th - 0.616_204_060_378_000_9)
            * t2,
        47.379_521_962_819_28
            * (th - 1.203_071_208_372_362_6)
            * (th - 0.658_047_292_653_547_4)
            * t2,
        -34.870_657_861_496_61 * (th - 1.2) * (th - 2.0 / 3.0) * t2,
        2.5 * (th - 1.0) * (th - 0.6) * t2,
    ]
}
const RO_FACMIN: f64 = 0.2;
const RO_FACMAX: f64 = 6.0;
/// Largest model RODAS takes with the dense LU: it stores two dense n×n
/// matrices (the Jacobian and the iteration matrix) and factorises one per
/// step. Models with a narrow-banded sparsity pattern
/// ([`Model::jacobian_pattern`]) take the banded LU, and patterns of little
/// fill the sparse LU; those have no such limit.
pub const RODAS_MAX_STATES: usize = 5000;
/// Smallest model for which RODAS considers the banded LU.
pub const BANDED_MIN_STATES: usize = 32;

/// Largest number of update operations per factorisation of RODAS's sparse
/// LU (12 bytes of index each); beyond it, dense or an error.
pub const SPARSE_MAX_UPDATES: usize = 50_000_000;
/// Relative step-size floor: `h < UNDERFLOW·|t|` is an underflow.
const UNDERFLOW: f64 = 1e-14;

// ---------------------------------------------------------------------------
// Work space

/// The error scale of one component, `atol + rtol·max(|a|, |b|)`.
#[inline(always)]
fn err_scale(atol: f64, rtol: f64, a: f64, b: f64) -> f64 {
    atol + rtol * a.abs().max(b.abs())
}

/// A quick test that `v` holds no NaN or infinity: a NaN or an infinity
/// makes the sum non-finite. A finite sum proves every entry finite; a
/// non-finite one (also when large finite entries overflow) only means
/// "look closer", which the callers do entry by entry.
#[inline(always)]
fn surely_finite(v: &[f64]) -> bool {
    v.iter().sum::<f64>().is_finite()
}

/// The indices where `a` or `b` (of equal length) is NaN or infinite.
#[cold]
fn non_finite_entries(a: &[f64], b: &[f64]) -> Vec<usize> {
    (0..a.len())
        .filter(|&i| !a[i].is_finite() || !b[i].is_finite())
        .collect()
}

/// `out = base + h·Σ_j c_j k_j` (or `h·Σ_j c_j k_j` without a base) over
/// the first `n` entries, summed left to right. The vectors are arguments
/// of their own function so the compiler knows they do not overlap and
/// vectorises the loop, and the sums are kept in a local array, which the
/// compiler holds in registers: one block of `N` entries (then `n = N`),
/// or with `N = 0` blocks of 16.
#[inline(always)]
fn lin_comb<const N: usize, const J: usize>(
    n: usize,
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    c: [f64; J],
    k: [&[f64]; J],
) {
    if N > 0 {
        lin_comb_block::<N, J>(0, N, out, base, h, &c, &k);
        return;
    }
    let mut start = 0;
    while start < n {
        let len = (n - start).min(16);
        lin_comb_block::<16, J>(start, len, out, base, h, &c, &k);
        start += len;
    }
}

/// [`lin_comb`] over the entries `start .. start + len`, `len ≤ W`.
#[inline(always)]
fn lin_comb_block<const W: usize, const J: usize>(
    start: usize,
    len: usize,
    out: &mut [f64],
    base: Option<&[f64]>,
    h: f64,
    c: &[f64; J],
    k: &[&[f64]; J],
) {
    let r = start..start + len;
    let mut acc = [0.0; W];
    let acc = &mut acc[..len];
    let k0 = &k[0][r.clone()];
    for i in 0..len {
        acc[i] = c[0] * k0[i];
    }
    for j in 1..J {
        let (cj, kj) = (c[j], &k[j][r.clone()]);
        for i in 0..len {
            acc[i] += cj * kj[i];
        }
    }
    let out = &mut out[r.clone()];
    match base {
        Some(y) => {
            let y = &y[r];
            for i in 0..len {
                out[i] = y[i] + h * acc[i];
            }
        }
        None => {
            for i in 0..len {
                out[i] = h * acc[i];
            }
        }
    }
}

/// Outcome of one step attempt that did not raise an [`RhsError`].
enum Attempt {
    /// Finished; scaled error norm (0 for methods without estimate).
    Done(f64),
    /// NaN/inf found in these states.
    NonFinite(Vec<usize>),
    /// Iteration matrix singular.
    Singular,
    /// BDF: Newton's iteration did not converge, with a fresh Jacobian.
    NotConverged,
}

/// Why the last attempt was rejected.
#[derive(Clone, Debug)]
enum Reject {
    Error,
    Recoverable(String),
    NonFinite(Vec<usize>),
    Singular,
    NotConverged,
}

/// A Jacobian given by its sparsity pattern: values in pattern order and
/// what finite differences need, computed once per simulation.
struct SparseJac {
    pattern: Vec<(usize, usize)>,
    vals: Vec<f64>,
    /// Columns of each finite-difference group (no two share a row);
    /// computed at the first finite-difference Jacobian (a model with
    /// `jacobian_values` never needs them).
    groups: Vec<Vec<usize>>,
    /// The order the groups are coloured in: the band's (RCM) when the
    /// solver is banded, else the columns' (empty).
    group_order: Vec<usize>,
    /// Pattern entries of column `j`: `col_ent[col_ptr[j]..col_ptr[j + 1]]`.
    col_ptr: Vec<usize>,
    col_ent: Vec<usize>,
    /// Finite-difference increment per column (scratch).
    dj: Vec<f64>,
}

impl SparseJac {
    /// The finite-difference groups, once: a greedy colouring of the
    /// columns in [`SparseJac::group_order`].
    fn colour(&mut self, n: usize) {
        if !self.groups.is_empty() || n == 0 {
            return;
        }
        let valid: Vec<(usize, usize)> = self
            .pattern
            .iter()
            .copied()
            .filter(|&(i, j)| i < n && j < n)
            .collect();
        let order: Vec<usize> = if self.group_order.is_empty() {
            (0..n).collect()
        } else {
            self.group_order.clone()
        };
        let (color, ncolors) = color_columns(n, &valid, &order);
        self.groups = vec![Vec::new(); ncolors];
        for &j in &order {
            self.groups[color[j]].push(j);
        }
    }
}

/// The iteration matrix and its factors.
#[derive(Default)]
enum Lin {
    /// Explicit methods.
    #[default]
    None,
    /// Assembled from the dense `Work::jac`.
    Dense(DenseLu),
    /// Assembled from the pattern values, rows and columns renumbered by
    /// `perm` (`perm[new] = old`).
    Banded {
        lu: BandLu,
        perm: Vec<usize>,
        /// Storage position of each pattern entry (`usize::MAX`: ignored).
        pos: Vec<usize>,
        /// Storage position of each diagonal entry.
        dpos: Vec<usize>,
        tmp: Vec<f64>,
    },
    /// Assembled from the pattern values into the sparse factor's storage.
    Sparse {
        lu: SparseLu,
        /// Storage position of each pattern entry (`usize::MAX`: ignored).
        pos: Vec<usize>,
        /// Storage position of each diagonal entry.
        dpos: Vec<usize>,
    },
}

impl Lin {
    /// Solve with the factors in place; `false` on a zero pivot.
    fn solve(&mut self, b: &mut [f64]) -> bool {
        match self {
            Lin::None => true,
            Lin::Dense(lu) => lu.solve(b),
            Lin::Banded { lu, perm, tmp, .. } => {
                for (t, &p) in tmp.iter_mut().zip(perm.iter()) {
                    *t = b[p];
                }
                lu.solve(tmp);
                for (t, &p) in tmp.iter().zip(perm.iter()) {
                    b[p] = *t;
                }
                true
            }
            Lin::Sparse { lu, .. } => {
                lu.solve(b);
                true
            }
        }
    }
}

/// `W = fac·I − J` into a factor's storage: the pattern's values at
/// `pos` (`usize::MAX`: not stored), `fac` added at the diagonal's `dpos`.
fn assemble_w(w: &mut [f64], pos: &[usize], dpos: &[usize], vals: &[f64], fac: f64) {
    for (&p, &v) in pos.iter().zip(vals) {
        if p != usize::MAX {
            w[p] = -v;
        }
    }
    for &p in dpos {
        w[p] += fac;
    }
}

/// Choose RODAS's linear solver from the model's sparsity pattern: banded
/// when the pattern exists and its reverse Cuthill–McKee bandwidth is small
/// beside `n`, dense otherwise (refused beyond [`RODAS_MAX_STATES`]).
fn setup_linear<M: Model + ?Sized>(
    model: &M,
    n: usize,
) -> Result<(Lin, Option<SparseJac>, LinearSolver), String> {
    let too_big = |n: usize| {
        format!(
            "rodas works with dense {n}×{n} matrices ({:.1} GB) and is limited to {RODAS_MAX_STATES} states \
             unless the model's Jacobian pattern is banded or sparse with little fill; use dopri5 or rk4 for this model",
            2.0 * 8.0 * (n as f64).powi(2) / 1e9
        )
    };
    let Some(pattern) = model.jacobian_pattern() else {
        if n > RODAS_MAX_STATES {
            return Err(too_big(n));
        }
        return Ok((Lin::Dense(DenseLu::new(n)), None, LinearSolver::Dense));
    };
    let valid: Vec<(usize, usize)> = pattern
        .iter()
        .copied()
        .filter(|&(i, j)| i < n && j < n)
        .collect();
    // below BANDED_MIN_STATES the matrix is dense whatever its band: no
    // ordering to compute (it was a third of a small model's set-up)
    let small = n < BANDED_MIN_STATES;
    let (perm, inv, kl, ku) = if small {
        (Vec::new(), Vec::new(), 0, 0)
    } else {
        let perm = rcm(n, &valid);
        let inv = invert(&perm);
        let (kl, ku) = bandwidth(&valid, Some(&inv));
        (perm, inv, kl, ku)
    };
    let width = 2 * kl + ku + 1;
    let banded = !small
        && (4 * width <= n
            || (n > RODAS_MAX_STATES && width * n <= 2 * RODAS_MAX_STATES * RODAS_MAX_STATES));
    // beyond a band: a sparse LU when its fill keeps it cheaper than dense
    let sparse = if !banded && n >= BANDED_MIN_STATES {
        let dense_cost = (n as f64).powi(3) / 12.0;
        let cap = (SPARSE_MAX_UPDATES as f64).min(dense_cost) as usize;
        SparseLu::analyse(n, &valid, cap)
    } else {
        None
    };
    if !banded && sparse.is_none() && n > RODAS_MAX_STATES {
        return Err(too_big(n));
    }
    let group_order = if banded { perm.clone() } else { Vec::new() };
    let mut col_ptr = vec![0usize; n + 1];
    for &(i, j) in &pattern {
        if i < n && j < n {
            col_ptr[j + 1] += 1;
        }
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    let mut fill = col_ptr.clone();
    let mut col_ent = vec![0usize; col_ptr[n]];
    for (k, &(i, j)) in pattern.iter().enumerate() {
        if i < n && j < n {
            col_ent[fill[j]] = k;
            fill[j] += 1;
        }
    }
    let sp = SparseJac {
        vals: vec![0.0; pattern.len()],
        pattern,
        groups: Vec::new(),
        group_order,
        col_ptr,
        col_ent,
        dj: vec![0.0; n],
    };
    if let Some(lu) = sparse {
        let pos = sp
            .pattern
            .iter()
            .map(|&(i, j)| {
                if i < n && j < n {
                    lu.index(i, j).expect("entry of the pattern")
                } else {
                    usize::MAX
                }
            })
            .collect();
        let dpos = (0..n).map(|a| lu.index(a, a).expect("diagonal")).collect();
        let fill = lu.fill();
        return Ok((
            Lin::Sparse { lu, pos, dpos },
            Some(sp),
            LinearSolver::Sparse { fill },
        ));
    }
    if !banded {
        return Ok((Lin::Dense(DenseLu::new(n)), Some(sp), LinearSolver::Dense));
    }
    let lu = BandLu::new(n, kl, ku);
    let pos = sp
        .pattern
        .iter()
        .map(|&(i, j)| {
            if i < n && j < n {
                lu.index(inv[i], inv[j]).expect("entry inside the band")
            } else {
                usize::MAX
            }
        })
        .collect();
    let dpos = (0..n).map(|a| lu.index(a, a).expect("diagonal")).collect();
    Ok((
        Lin::Banded {
            lu,
            perm,
            pos,
            dpos,
            tmp: vec![0.0; n],
        },
        Some(sp),
        LinearSolver::Banded {
            lower: kl,
            upper: ku,
        },
    ))
}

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

/// [`Method::Auto`]: Tsit5's last [`AUTO_HIST`] points `(t, y)`, a ring
/// whose vectors are allocated once and reused.
struct History {
    t: [f64; AUTO_HIST],
    y: Vec<f64>,
    n: usize,
    /// Slot of the newest point.
    head: usize,
    len: usize,
}

impl History {
    fn new(n: usize) -> Self {
        History {
            t: [0.0; AUTO_HIST],
            y: vec![0.0; AUTO_HIST * n],
            n,
            head: 0,
            len: 0,
        }
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    fn len(&self) -> usize {
        self.len
    }

    /// A newest point; the oldest goes when the ring is full.
    fn push_front(&mut self, t: f64, y: &[f64]) {
        self.head = (self.head + AUTO_HIST - 1) % AUTO_HIST;
        self.len = (self.len + 1).min(AUTO_HIST);
        self.t[self.head] = t;
        self.y[self.head * self.n..(self.head + 1) * self.n].copy_from_slice(&y[..self.n]);
    }

    /// The `k`-th newest point (0: the newest).
    fn get(&self, k: usize) -> (f64, &[f64]) {
        let s = (self.head + k) % AUTO_HIST;
        (self.t[s], &self.y[s * self.n..(s + 1) * self.n])
    }
}

/// The spectral radius of the dense `n × n` row-major `jac`, estimated by
/// eight power iterations: the geometric mean of the last four growth
/// factors, which also settles for a complex pair. Good to some tens of
/// percent, which is all the switch needs. Up to 16 states the vectors
/// are arrays and the loops unroll (H1: 3.8 k instructions a call with
/// two vectors allocated, which made it half the cost of a Jacobian
/// evaluation in `auto`).
fn spectral_radius(jac: &[f64], n: usize) -> f64 {
    with_size!(n, N => if N == 0 {
        let mut v = vec![0.0; 2 * n];
        let (v, w) = v.split_at_mut(n);
        power_iteration(jac, v, w)
    } else {
        let (mut v, mut w) = ([0.0; N], [0.0; N]);
        power_iteration(&jac[..N * N], &mut v, &mut w)
    })
}

/// [`spectral_radius`] on the vectors `v` and `w` of length `n`.
#[inline(always)]
fn power_iteration(jac: &[f64], v: &mut [f64], w: &mut [f64]) -> f64 {
    let n = v.len();
    let w = &mut w[..n];
    for (i, a) in v.iter_mut().enumerate() {
        *a = 1.0 + i as f64 / n as f64;
    }
    let mut growth = 1.0;
    let mut r_prev = v.iter().map(|a| a * a).sum::<f64>().sqrt();
    for it in 0..8 {
        for (row, wi) in jac.chunks_exact(n).zip(w.iter_mut()) {
            let mut acc = 0.0;
            for (a, b) in row.iter().zip(v.iter()) {
                acc += a * b;
            }
            *wi = acc;
        }
        let r = w.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !(r > 0.0 && r.is_finite()) {
            return if r == 0.0 { 0.0 } else { f64::INFINITY };
        }
        if it >= 4 {
            growth *= r / r_prev;
        }
        // v has norm 1 from here on
        let inv = 1.0 / r;
        for (a, b) in v.iter_mut().zip(w.iter()) {
            *a = b * inv;
        }
        r_prev = 1.0;
    }
    growth.sqrt().sqrt()
}

mod bdf;

struct Work<'m, M: Model + ?Sized> {
    model: &'m M,
    n: usize,
    stats: Stats,
    rtol: f64,
    atol: Vec<f64>,
    /// Stage vectors (RK4: 4, DOPRI5: 6 + k7 lives in `fnew`).
    k: Vec<Vec<f64>>,
    ytmp: Vec<f64>,
    /// Dense-output coefficients of the last accepted step.
    cont: Vec<Vec<f64>>,
    // Rodas
    /// Dense row-major Jacobian (dense linear solver only; else empty).
    jac: Vec<f64>,
    /// The sparsity pattern and the Jacobian's values in its order.
    sp: Option<SparseJac>,
    /// The factorised iteration matrix.
    lin: Lin,
    ft: Vec<f64>,
    ftmp: Vec<f64>,
    rhsv: Vec<f64>,
    jac_current: bool,
    analytic_jac: Option<bool>,
    /// Whether the model gives `∂f/∂t` ([`Model::time_derivative`]);
    /// `None` until first asked.
    analytic_dfdt: Option<bool>,
    /// Largest time the rhs may see in the current segment.
    t_cap: f64,
    /// States with non-finite derivatives in the current attempt.
    bad_f: Vec<usize>,
    /// Whether the next DOPRI5/Tsit5 attempt runs [`stability_bound`]
    /// (every [`STIFF_TEST_EVERY`]-th accepted step), and its answer.
    test_stiff: bool,
    stiff: bool,
}

impl<'m, M: Model + ?Sized> Work<'m, M> {
    /// Evaluate the rhs; times are capped just below a discontinuity ending
    /// the current segment (left limit), and the first non-finite
    /// derivatives of an attempt are remembered in `bad_f`.
    #[inline(always)]
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        self.stats.rhs_evals += 1;
        self.model.rhs(t.min(self.t_cap), y, dy)?;
        if !surely_finite(dy) && self.bad_f.is_empty() {
            self.bad_f = (0..self.n).filter(|&i| !dy[i].is_finite()).collect();
        }
        Ok(())
    }

    fn sk(&self, i: usize, a: f64, b: f64) -> f64 {
        err_scale(self.atol[i], self.rtol, a, b)
    }

    /// RMS of `e_i / (atol_i + rtol·max(|y0_i|, |y1_i|))`.
    fn err_norm(&self, e: &[f64], y0: &[f64], y1: &[f64]) -> f64 {
        self.err_norm_n(self.n, e, y0, y1)
    }

    /// [`Self::err_norm`] over the first `n = self.n` entries, for callers
    /// where `n` is a constant.
    #[inline(always)]
    fn err_norm_n(&self, n: usize, e: &[f64], y0: &[f64], y1: &[f64]) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let (e, y0, y1, atol) = (&e[..n], &y0[..n], &y1[..n], &self.atol[..n]);
        let mut s = 0.0;
        for i in 0..n {
            let q = e[i] / err_scale(atol[i], self.rtol, y0[i], y1[i]);
            s += q * q;
        }
        (s / n as f64).sqrt()
    }

    fn non_finite(&self, a: &[f64], b: &[f64]) -> Vec<usize> {
        self.non_finite_n(self.n, a, b)
    }

    /// [`Self::non_finite`] over the first `n = self.n` entries.
    #[inline(always)]
    fn non_finite_n(&self, n: usize, a: &[f64], b: &[f64]) -> Vec<usize> {
        let (a, b) = (&a[..n], &b[..n]);
        if surely_finite(a) && surely_finite(b) {
            return Vec::new();
        }
        non_finite_entries(a, b)
    }

    /// Hairer's starting step (`hinit` of DOPRI5), order `p`.
    fn initial_step(&mut self, t: f64, y: &[f64], f0: &[f64], p: f64, hmax: f64) -> f64 {
        let n = self.n;
        if n == 0 {
            return hmax;
        }
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..n {
            let sk = self.sk(i, y[i], y[i]);
            dnf += (f0[i] / sk).powi(2);
            dny += (y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(hmax);
        let mut y1 = std::mem::take(&mut self.ytmp);
        let mut f1 = std::mem::take(&mut self.ftmp);
        for i in 0..n {
            y1[i] = y[i] + h * f0[i];
        }
        let ok = self.eval(t + h, &y1, &mut f1).is_ok();
        let mut der2 = 0.0;
        for i in 0..n {
            der2 += ((f1[i] - f0[i]) / self.sk(i, y[i], y[i])).powi(2);
        }
        self.ytmp = y1;
        self.ftmp = f1;
        if !ok || !der2.is_finite() {
            return (h * 1e-3).min(hmax);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / p)
        };
        (100.0 * h).min(h1).min(hmax)
    }

    // ---- RK4 ---------------------------------------------------------------

    fn rk4_attempt(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
    ) -> Result<Attempt, RhsError> {
        let n = self.n;
        let mut k = std::mem::take(&mut self.k);
        let mut yt = std::mem::take(&mut self.ytmp);
        let r = (|| {
            for i in 0..n {
                yt[i] = y[i] + 0.5 * h * f0[i];
            }
            self.eval(t + 0.5 * h, &yt, &mut k[1])?;
            for i in 0..n {
                yt[i] = y[i] + 0.5 * h * k[1][i];
            }
            self.eval(t + 0.5 * h, &yt, &mut k[2])?;
            for i in 0..n {
                yt[i] = y[i] + h * k[2][i];
            }
            self.eval(t + h, &yt, &mut k[3])?;
            for i in 0..n {
                ynew[i] = y[i] + h / 6.0 * (f0[i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
            self.eval(t + h, ynew, fnew)?;
            Ok(())
        })();
        self.k = k;
        self.ytmp = yt;
        r?;
        let bad = self.non_finite(ynew, fnew);
        Ok(if bad.is_empty() {
            Attempt::Done(0.0)
        } else {
            Attempt::NonFinite(bad)
        })
    }

    // ---- DOPRI5 ------------------------------------------------------------

    #[allow(clippy::too_many_arguments)]
    fn dopri_attempt(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
    ) -> Result<Attempt, RhsError> {
        let n = self.n;
        let mut k = std::mem::take(&mut self.k);
        let mut yt = std::mem::take(&mut self.ytmp);
        let r = (|| {
            for i in 0..n {
                yt[i] = y[i] + h * DP_A21 * f0[i];
            }
            self.eval(t + DP_C2 * h, &yt, &mut k[1])?;
            for i in 0..n {
                yt[i] = y[i] + h * (DP_A31 * f0[i] + DP_A32 * k[1][i]);
            }
            self.eval(t + DP_C3 * h, &yt, &mut k[2])?;
            for i in 0..n {
                yt[i] = y[i] + h * (DP_A41 * f0[i] + DP_A42 * k[1][i] + DP_A43 * k[2][i]);
            }
            self.eval(t + DP_C4 * h, &yt, &mut k[3])?;
            for i in 0..n {
                yt[i] = y[i]
                    + h * (DP_A51 * f0[i] + DP_A52 * k[1][i] + DP_A53 * k[2][i] + DP_A54 * k[3][i]);
            }
            self.eval(t + DP_C5 * h, &yt, &mut k[4])?;
            for i in 0..n {
                yt[i] = y[i]
                    + h * (DP_A61 * f0[i]
                        + DP_A62 * k[1][i]
                        + DP_A63 * k[2][i]
                        + DP_A64 * k[3][i]
                        + DP_A65 * k[4][i]);
            }
            self.eval(t + h, &yt, &mut k[5])?;
            for i in 0..n {
                ynew[i] = y[i]
                    + h * (DP_A71 * f0[i]
                        + DP_A73 * k[2][i]
                        + DP_A74 * k[3][i]
                        + DP_A75 * k[4][i]
                        + DP_A76 * k[5][i]);
            }
            self.eval(t + h, ynew, fnew)?;
            // stages 6 and 7 are both at t + h
            if self.test_stiff {
                self.stiff = stability_bound(
                    h,
                    &fnew[..n],
                    &k[5][..n],
                    &ynew[..n],
                    &yt[..n],
                    &self.atol,
                    self.rtol,
                );
            }
            // error estimate into yt
            for i in 0..n {
                yt[i] = h
                    * (DP_E1 * f0[i]
                        + DP_E3 * k[2][i]
                        + DP_E4 * k[3][i]
                        + DP_E5 * k[4][i]
                        + DP_E6 * k[5][i]
                        + DP_E7 * fnew[i]);
            }
            Ok(())
        })();
        self.k = k;
        self.ytmp = yt;
        r?;
        let mut bad = self.non_finite(ynew, fnew);
        let err = self.err_norm(&self.ytmp, y, ynew);
        if bad.is_empty() && !err.is_finite() {
            bad = self.non_finite(&self.ytmp, &self.ytmp);
        }
        Ok(if bad.is_empty() {
            Attempt::Done(err)
        } else {
            Attempt::NonFinite(bad)
        })
    }

    /// One Tsit5 step: stages in `k[1..6]`, `fnew` = f(t + h, ynew) (FSAL),
    /// the error estimate in `ytmp`. Models of up to 16 states get a copy
    /// of the step with their size a constant ([`Self::tsit5_core`]):
    /// the compiler unrolls its loops, which were a quarter of a step's
    /// instructions besides the rhs at the paper's sizes.
    fn tsit5_attempt(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
    ) -> Result<Attempt, RhsError> {
        with_size!(self.n, N => self.tsit5_core::<N>(t, h, y, f0, ynew, fnew))
    }

    /// [`Self::tsit5_attempt`] for `N = self.n` states, or any number
    /// with `N = 0`.
    fn tsit5_core<const N: usize>(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
    ) -> Result<Attempt, RhsError> {
        let n = if N == 0 { self.n } else { N };
        let mut k = std::mem::take(&mut self.k);
        let mut yt = std::mem::take(&mut self.ytmp);
        // The stages written out, on slices of length n (no bounds checks
        // in the loops); the sums in the order of the tableau's rows.
        let r = (|| {
            // a literal again: the closure does not see the outer `n` as one
            let n = if N == 0 { self.n } else { N };
            let [_, k1, k2, k3, k4, k5] = &mut k[..] else {
                unreachable!("tsit5 has six stage vectors")
            };
            let a = &TS_A;
            let y = Some(&y[..n]);
            lin_comb::<N, _>(n, &mut yt, y, h, [a[1][0]], [f0]);
            self.eval(t + TS_C[1] * h, &yt[..n], &mut k1[..n])?;
            lin_comb::<N, _>(n, &mut yt, y, h, [a[2][0], a[2][1]], [f0, k1]);
            self.eval(t + TS_C[2] * h, &yt[..n], &mut k2[..n])?;
            let r3 = [a[3][0], a[3][1], a[3][2]];
            lin_comb::<N, _>(n, &mut yt, y, h, r3, [f0, k1, k2]);
            self.eval(t + TS_C[3] * h, &yt[..n], &mut k3[..n])?;
            let r4 = [a[4][0], a[4][1], a[4][2], a[4][3]];
            lin_comb::<N, _>(n, &mut yt, y, h, r4, [f0, k1, k2, k3]);
            self.eval(t + TS_C[4] * h, &yt[..n], &mut k4[..n])?;
            let r5 = [a[5][0], a[5][1], a[5][2], a[5][3], a[5][4]];
            lin_comb::<N, _>(n, &mut yt, y, h, r5, [f0, k1, k2, k3, k4]);
            self.eval(t + TS_C[5] * h, &yt[..n], &mut k5[..n])?;
            let b = &a[6];
            let r6 = [b[0], b[1], b[2], b[3], b[4], b[5]];
            lin_comb::<N, _>(n, ynew, y, h, r6, [f0, k1, k2, k3, k4, k5]);
            self.eval(t + h, &ynew[..n], &mut fnew[..n])?;
            // stages 6 and 7 are both at t + h
            if self.test_stiff {
                self.stiff = stability_bound(
                    h,
                    &fnew[..n],
                    &k5[..n],
                    &ynew[..n],
                    &yt[..n],
                    &self.atol,
                    self.rtol,
                );
            }
            let e = &TS_E;
            let re = [e[0], e[6], e[1], e[2], e[3], e[4], e[5]];
            lin_comb::<N, _>(n, &mut yt, None, h, re, [f0, fnew, k1, k2, k3, k4, k5]);
            Ok(())
        })();
        self.k = k;
        self.ytmp = yt;
        r?;
        let mut bad = self.non_finite_n(n, ynew, fnew);
        let err = self.err_norm_n(n, &self.ytmp, y, ynew);
        if bad.is_empty() && !err.is_finite() {
            bad = self.non_finite_n(n, &self.ytmp, &self.ytmp);
        }
        Ok(if bad.is_empty() {
            Attempt::Done(err)
        } else {
            Attempt::NonFinite(bad)
        })
    }

    /// Tsit5's dense output at `theta ∈ [0, 1]` of the step just taken
    /// (`y`, `f0` at its start, `fnew` at its end, the stages in `k`):
    /// `y + h·Σ_j b_j(θ) k_j`, straight from the stages, which are still
    /// in place when the samples inside the step are taken.
    #[allow(clippy::too_many_arguments)]
    fn tsit5_dense(
        &self,
        theta: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        fnew: &[f64],
        out: &mut [f64],
    ) {
        let b = ts_dense(theta);
        let [_, k1, k2, k3, k4, k5] = &self.k[..] else {
            unreachable!("tsit5 has six stage vectors")
        };
        let k = [f0, k1, k2, k3, k4, k5, fnew];
        with_size!(self.n, N => lin_comb::<N, 7>(self.n, out, Some(y), h, b, k))
    }

    fn dopri_dense_prepare(&mut self, h: f64, y: &[f64], f0: &[f64], ynew: &[f64], fnew: &[f64]) {
        let k = &self.k;
        for i in 0..self.n {
            let ydiff = ynew[i] - y[i];
            let bspl = h * f0[i] - ydiff;
            self.cont[0][i] = y[i];
            self.cont[1][i] = ydiff;
            self.cont[2][i] = bspl;
            self.cont[3][i] = ydiff - h * fnew[i] - bspl;
            self.cont[4][i] = h
                * (DP_D1 * f0[i]
                    + DP_D3 * k[2][i]
                    + DP_D4 * k[3][i]
                    + DP_D5 * k[4][i]
                    + DP_D6 * k[5][i]
                    + DP_D7 * fnew[i]);
        }
    }

    // ---- RODAS4 ------------------------------------------------------------

    /// Whether the Jacobian is kept dense in `jac` (`n × n`, row-major):
    /// with the dense LU, the only case `spectral_radius` can read.
    fn dense_jac(&self) -> bool {
        self.n > 0 && matches!(self.lin, Lin::Dense(_))
    }

    fn jacobian(&mut self, t: f64, y: &[f64], f0: &[f64]) -> Result<Attempt, RhsError> {
        self.stats.jac_evals += 1;
        if let Some(mut sp) = self.sp.take() {
            let r = self.sparse_jacobian(&mut sp, t, y, f0);
            self.sp = Some(sp);
            return r;
        }
        let n = self.n;
        if self.analytic_jac != Some(false) {
            let has = self.model.jacobian(t, y, &mut self.jac)?;
            self.analytic_jac = Some(has);
            if !has {
                self.stats.fd_groups = n;
            }
        }
        if self.analytic_jac != Some(true) {
            // Forward differences, column by column.
            let sq = f64::EPSILON.sqrt();
            let mut yt = std::mem::take(&mut self.ytmp);
            let mut ft = std::mem::take(&mut self.ftmp);
            yt.copy_from_slice(y);
            let mut res = Ok(());
            for j in 0..n {
                let scale = y[j].abs().max(self.atol[j] / self.rtol.max(f64::EPSILON));
                let mut d = sq * scale.max(f64::MIN_POSITIVE);
                let yj = y[j];
                yt[j] = yj + d;
                d = yt[j] - yj;
                if let Err(e) = self.eval(t, &yt, &mut ft) {
                    res = Err(e);
                    break;
                }
                for i in 0..n {
                    self.jac[i * n + j] = (ft[i] - f0[i]) / d;
                }
                yt[j] = yj;
            }
            self.ytmp = yt;
            self.ftmp = ft;
            res?;
        }
        if self.jac.iter().any(|v| !v.is_finite()) {
            let bad: Vec<usize> = (0..n)
                .filter(|&i| (0..n).any(|j| !self.jac[i * n + j].is_finite()))
                .collect();
            return Ok(Attempt::NonFinite(bad));
        }
        Ok(Attempt::Done(0.0))
    }

    /// The Jacobian in pattern order: [`Model::jacobian_values`], else
    /// forward differences with one rhs per column group. Scattered into
    /// the dense `jac` when the linear solver is dense.
    fn sparse_jacobian(
        &mut self,
        sp: &mut SparseJac,
        t: f64,
        y: &[f64],
        f0: &[f64],
    ) -> Result<Attempt, RhsError> {
        let n = self.n;
        if self.analytic_jac != Some(false) {
            let has = self.model.jacobian_values(t, y, &mut sp.vals)?;
            self.analytic_jac = Some(has);
            if !has {
                sp.colour(n);
                self.stats.fd_groups = sp.groups.len();
            }
        }
        if self.analytic_jac != Some(true) {
            sp.colour(n);
            let sq = f64::EPSILON.sqrt();
            let mut yt = std::mem::take(&mut self.ytmp);
            let mut ft = std::mem::take(&mut self.ftmp);
            yt.copy_from_slice(y);
            let mut res = Ok(());
            for g in &sp.groups {
                for &j in g {
                    let scale = y[j].abs().max(self.atol[j] / self.rtol.max(f64::EPSILON));
                    let d = sq * scale.max(f64::MIN_POSITIVE);
                    yt[j] = y[j] + d;
                    sp.dj[j] = yt[j] - y[j];
                }
                if let Err(e) = self.eval(t, &yt, &mut ft) {
                    res = Err(e);
                    break;
                }
                for &j in g {
                    for &k in &sp.col_ent[sp.col_ptr[j]..sp.col_ptr[j + 1]] {
                        let i = sp.pattern[k].0;
                        sp.vals[k] = (ft[i] - f0[i]) / sp.dj[j];
                    }
                    yt[j] = y[j];
                }
            }
            self.ytmp = yt;
            self.ftmp = ft;
            res?;
        }
        if sp.vals.iter().any(|v| !v.is_finite()) {
            let mut bad: Vec<usize> = sp
                .pattern
                .iter()
                .zip(&sp.vals)
                .filter(|(p, v)| !v.is_finite() && p.0 < n)
                .map(|(p, _)| p.0)
                .collect();
            bad.sort_unstable();
            bad.dedup();
            return Ok(Attempt::NonFinite(bad));
        }
        if matches!(self.lin, Lin::Dense(_)) {
            self.jac.fill(0.0);
            for (&(i, j), &v) in sp.pattern.iter().zip(&sp.vals) {
                if i < n && j < n {
                    self.jac[i * n + j] = v;
                }
            }
        }
        Ok(Attempt::Done(0.0))
    }

    /// `∂f/∂t` into `self.ft`: the model's own ([`Model::time_derivative`])
    /// where it has one, else a one-sided difference that stays inside
    /// `[t, seg_end]`.
    fn time_derivative(
        &mut self,
        t: f64,
        y: &[f64],
        f0: &[f64],
        seg_end: f64,
    ) -> Result<(), RhsError> {
        if self.analytic_dfdt != Some(false) {
            let n = self.n;
            let mut ft = std::mem::take(&mut self.ft);
            let r = self
                .model
                .time_derivative(t.min(self.t_cap), y, &mut ft[..n]);
            if let Ok(true) = r {
                // as for the difference below: a non-finite entry would
                // poison every stage; the error test sees the rhs anyway
                for v in &mut ft[..n] {
                    if !v.is_finite() {
                        *v = 0.0;
                    }
                }
            }
            self.ft = ft;
            let has = r?;
            self.analytic_dfdt = Some(has);
            if has {
                return Ok(());
            }
        }
        let mut d = f64::EPSILON.sqrt() * t.abs().max(1e-5);
        if t + d > seg_end {
            d = -d;
        }
        let t2 = t + d;
        let d = t2 - t;
        let mut ft = std::mem::take(&mut self.ft);
        let r = self.eval(t2, y, &mut ft);
        if r.is_ok() {
            for i in 0..self.n {
                ft[i] = (ft[i] - f0[i]) / d;
                if !ft[i].is_finite() {
                    ft[i] = 0.0;
                }
            }
        }
        self.ft = ft;
        r
    }

    /// Factorise the iteration matrix `W = fac·I − J` from the current
    /// Jacobian (RODAS: `fac = 1/(γh)`; BDF: `1/c`); `false` on a zero pivot.
    #[inline(always)]
    fn factor_w<const N: usize>(&mut self, fac: f64) -> bool {
        let n = if N == 0 { self.n } else { N };
        self.stats.factorizations += 1;
        match &mut self.lin {
            Lin::None => true,
            Lin::Dense(lu) => {
                for j in 0..n {
                    for i in 0..n {
                        *lu.at(i, j) = -self.jac[i * n + j];
                    }
                    *lu.at(j, j) += fac;
                }
                lu.factor()
            }
            Lin::Banded { lu, pos, dpos, .. } => {
                lu.clear();
                let vals = &self.sp.as_ref().expect("banded needs the pattern").vals;
                assemble_w(lu.values_mut(), pos, dpos, vals, fac);
                lu.factor()
            }
            Lin::Sparse { lu, pos, dpos } => {
                lu.clear();
                let vals = &self.sp.as_ref().expect("sparse needs the pattern").vals;
                assemble_w(lu.values_mut(), pos, dpos, vals, fac);
                lu.factor()
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn rodas_attempt(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
        seg_end: f64,
    ) -> Result<Attempt, RhsError> {
        with_size!(self.n, N => self.rodas_core::<N>(t, h, y, f0, ynew, fnew, seg_end))
    }

    /// [`Self::rodas_attempt`] for `N = self.n` states, or any number with
    /// `N = 0` (the stage loops then run to a size known at compile time).
    #[allow(clippy::too_many_arguments)]
    fn rodas_core<const N: usize>(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64],
        f0: &[f64],
        ynew: &mut [f64],
        fnew: &mut [f64],
        seg_end: f64,
    ) -> Result<Attempt, RhsError> {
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
        let mut bad = self.non_finite_n(n, ynew, fnew);
        let err = self.err_norm_n(n, &self.k[5], y, ynew);
        if bad.is_empty() && !err.is_finite() {
            bad = self.non_finite_n(n, &self.k[5], &self.k[5]);
        }
        Ok(if bad.is_empty() {
            Attempt::Done(err)
        } else {
            Attempt::NonFinite(bad)
        })
    }

    fn rodas_dense_prepare(&mut self, y: &[f64], ynew: &[f64]) {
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

    fn hermite_prepare(&mut self, h: f64, y: &[f64], f0: &[f64], ynew: &[f64], fnew: &[f64]) {
        for i in 0..self.n {
            self.cont[0][i] = y[i];
            self.cont[1][i] = ynew[i];
            self.cont[2][i] = h * f0[i];
            self.cont[3][i] = h * fnew[i];
        }
    }

    /// Dense output at `theta ∈ [0, 1]` of the last accepted step.
    fn dense(&self, method: &Method, theta: f64, out: &mut [f64]) {
        let s = theta;
        let s1 = 1.0 - s;
        let c = &self.cont;
        match method {
            Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
            Method::Dopri5 => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = c[0][i] + s * (c[1][i] + s1 * (c[2][i] + s * (c[3][i] + s1 * c[4][i])));
                }
            }
            Method::Tsit5 => unreachable!("tsit5's dense output is Work::tsit5_dense"),
            Method::Bdf => unreachable!("bdf's dense output is Work::bdf_dense"),
            Method::Rodas => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = c[0][i] * s1 + s * (c[1][i] + s1 * (c[2][i] + s * c[3][i]));
                }
            }
            Method::Rk4 { .. } => {
                // cubic Hermite
                let h00 = (1.0 + 2.0 * s) * s1 * s1;
                let h10 = s * s1 * s1;
                let h01 = s * s * (3.0 - 2.0 * s);
                let h11 = -s * s * s1;
                for (i, o) in out.iter_mut().enumerate() {
                    *o = h00 * c[0][i] + h10 * c[2][i] + h01 * c[1][i] + h11 * c[3][i];
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Driver

/// Where the driver puts the samples.
trait Sink {
    /// Record the state `y` at time `t` (an output time, or on failure the
    /// last accepted state).
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError>;
    /// The last recorded time.
    fn last_time(&self) -> Option<f64>;
    /// Record `y` at `t` after [`Sink::record`] failed (outputs as NaN).
    fn record_failed(&mut self, t: f64, y: &[f64]);
    /// The number of samples to expect (a capacity hint).
    fn reserve(&mut self, _samples: usize) {}
}

/// The sink of [`simulate`]: the trajectory with the model's outputs.
struct Recorder<'a, M: Model + ?Sized> {
    model: &'a M,
    traj: Trajectory,
    n_out: usize,
    out_buf: Vec<f64>,
}

impl<M: Model + ?Sized> Sink for Recorder<'_, M> {
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError> {
        if self.n_out > 0 {
            self.model.outputs(t, y, &mut self.out_buf)?;
        }
        self.traj.times.push(t);
        self.traj.states.push(y);
        self.traj.outputs.push(&self.out_buf);
        Ok(())
    }
    fn last_time(&self) -> Option<f64> {
        self.traj.times.last().copied()
    }
    fn record_failed(&mut self, t: f64, y: &[f64]) {
        self.out_buf.iter_mut().for_each(|v| *v = f64::NAN);
        self.traj.times.push(t);
        self.traj.states.push(y);
        self.traj.outputs.push(&self.out_buf);
    }
    fn reserve(&mut self, samples: usize) {
        self.traj.times.reserve(samples);
        self.traj.states.reserve(samples);
        self.traj.outputs.reserve(samples);
    }
}

/// The sink of [`simulate_with`]: a callback, no outputs.
struct Callback<F> {
    f: F,
    last: Option<f64>,
}

impl<F: FnMut(f64, &[f64])> Sink for Callback<F> {
    fn record(&mut self, t: f64, y: &[f64]) -> Result<(), RhsError> {
        (self.f)(t, y);
        self.last = Some(t);
        Ok(())
    }
    fn last_time(&self) -> Option<f64> {
        self.last
    }
    fn record_failed(&mut self, t: f64, y: &[f64]) {
        let _ = self.record(t, y);
    }
}

/// The largest double below `x` (finite `x`).
fn next_below(x: f64) -> f64 {
    if x == 0.0 {
        -f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() - 1)
    } else {
        f64::from_bits(x.to_bits() + 1)
    }
}

fn output_grid(opts: &SolverOptions) -> Option<Vec<f64>> {
    let (a, b) = (opts.t_start, opts.t_end);
    let mut v = match &opts.output {
        OutputTimes::Steps => return None,
        OutputTimes::Times(ts) => ts
            .iter()
            .copied()
            .filter(|&t| t > a && t < b && t.is_finite())
            .collect::<Vec<f64>>(),
        OutputTimes::Every(dt) => {
            let mut v = Vec::new();
            if *dt > 0.0 && dt.is_finite() {
                let n = ((b - a) / dt).floor() as usize;
                for k in 1..=n {
                    let t = a + k as f64 * dt;
                    if t < b - 1e-9 * dt {
                        v.push(t);
                    }
                }
            }
            v
        }
    };
    // `v` holds times strictly inside (a, b): usually already sorted
    if !v.windows(2).all(|w| w[0] < w[1]) {
        v.sort_by(|x, y| x.total_cmp(y));
        v.dedup();
    }
    v.insert(0, a);
    v.push(b);
    Some(v)
}

fn validate<M: Model + ?Sized>(model: &M, opts: &SolverOptions) -> Result<Vec<f64>, String> {
    let n = model.n_states();
    if !(opts.t_start.is_finite() && opts.t_end.is_finite() && opts.t_end > opts.t_start) {
        return Err(format!(
            "need finite t_start < t_end, got [{}, {}]",
            opts.t_start, opts.t_end
        ));
    }
    if !(opts.rtol > 0.0 && opts.rtol.is_finite()) {
        return Err(format!("rtol must be positive, got {}", opts.rtol));
    }
    let atol = match opts.atol.len() {
        1 => vec![opts.atol[0]; n],
        l if l == n => opts.atol.clone(),
        l => {
            return Err(format!(
                "atol has {l} entries; give 1 or one per state ({n})"
            ))
        }
    };
    if atol.iter().any(|a| !(*a >= 0.0 && a.is_finite())) {
        return Err("atol entries must be finite and >= 0".into());
    }
    let check_h = |name: &str, h: Option<f64>| -> Result<(), String> {
        match h {
            Some(h) if !(h > 0.0 && h.is_finite()) => {
                Err(format!("{name} must be positive, got {h}"))
            }
            _ => Ok(()),
        }
    };
    check_h("h0", opts.h0)?;
    check_h("max_step", opts.max_step)?;
    check_h("fixed_step", opts.fixed_step)?;
    if let Method::Rk4 { h } = opts.method {
        check_h("Rk4 h", Some(h))?;
    }
    Ok(atol)
}

/// Integrate `model` from its initial state over `[opts.t_start, opts.t_end]`.
///
/// Never panics on model failures: the returned [`SimResult`] carries the
/// trajectory computed so far and, on failure, a [`SimError`].
pub fn simulate<M: Model + ?Sized>(model: &M, opts: &SolverOptions) -> SimResult {
    let n = model.n_states();
    let mut y = vec![0.0; n];
    model.initial_state(&mut y);
    simulate_from(model, &y, opts)
}

/// Like [`simulate`] but starting from the state `y0` instead of
/// [`Model::initial_state`].
pub fn simulate_from<M: Model + ?Sized>(model: &M, y0: &[f64], opts: &SolverOptions) -> SimResult {
    let output_names = model.output_names();
    let n_out = output_names.len();
    let mut rec = Recorder {
        model,
        traj: Trajectory {
            state_names: model.state_names(),
            output_names,
            states: Rows::new(model.n_states()),
            outputs: Rows::new(n_out),
            ..Default::default()
        },
        n_out,
        out_buf: vec![0.0; n_out],
    };
    let (stats, error) = drive(model, y0, opts, &mut rec);
    SimResult {
        traj: rec.traj,
        stats,
        error,
    }
}

/// Like [`simulate_from`], but hands each sample `(t, y)` to `on_sample`
/// instead of building a [`Trajectory`], and does not evaluate the model's
/// outputs. The samples are those [`simulate_from`] would record, in the
/// same order and with the same values (on failure, the last accepted
/// state too). For streaming results, or storing them in one's own layout.
pub fn simulate_with<M, F>(
    model: &M,
    y0: &[f64],
    opts: &SolverOptions,
    on_sample: F,
) -> (Stats, Option<SimError>)
where
    M: Model + ?Sized,
    F: FnMut(f64, &[f64]),
{
    let mut sink = Callback {
        f: on_sample,
        last: None,
    };
    drive(model, y0, opts, &mut sink)
}

/// The driver behind [`simulate_from`] and [`simulate_with`].
fn drive<M: Model + ?Sized, S: Sink>(
    model: &M,
    y0: &[f64],
    opts: &SolverOptions,
    rec: &mut S,
) -> (Stats, Option<SimError>) {
    let n = model.n_states();
    let fail = |_rec: &mut S, stats, time: f64, step: f64, kind, message| {
        (
            stats,
            Some(SimError {
                time,
                step,
                kind,
                message,
            }),
        )
    };
    let atol = match validate(model, opts) {
        Ok(a) => a,
        Err(m) => {
            return fail(
                rec,
                Stats::default(),
                opts.t_start,
                0.0,
                SimErrorKind::InvalidOptions(m.clone()),
                format!("invalid solver options: {m}"),
            )
        }
    };
    if y0.len() != n {
        let m = format!(
            "initial state has {} entries, model has {n} states",
            y0.len()
        );
        return fail(
            rec,
            Stats::default(),
            opts.t_start,
            0.0,
            SimErrorKind::InvalidOptions(m.clone()),
            m,
        );
    }
    let auto = opts.method == Method::Auto;
    // `Auto` runs as Tsit5 or BDF, switching between them
    let mut method = if auto {
        Method::Tsit5
    } else {
        opts.method.clone()
    };
    let nk = match opts.method {
        Method::Rk4 { .. } => 4,
        Method::Dopri5 | Method::Tsit5 | Method::Auto => 6,
        Method::Rodas => 6,
        Method::Bdf => 0,
    };
    let implicit = matches!(opts.method, Method::Rodas | Method::Bdf | Method::Auto);
    let (lin, sp, linear_solver) = if implicit {
        match setup_linear(model, n) {
            Ok(x) => x,
            Err(m) => {
                return fail(
                    rec,
                    Stats::default(),
                    opts.t_start,
                    0.0,
                    SimErrorKind::InvalidOptions(m.clone()),
                    format!("invalid solver options: {m}"),
                )
            }
        }
    } else {
        (Lin::None, None, LinearSolver::None)
    };
    let nn = if matches!(lin, Lin::Dense(_)) { n } else { 0 };
    let nr = if method == Method::Rodas { n } else { 0 };
    let mut wk = Work {
        model,
        n,
        stats: Stats {
            linear_solver,
            ..Stats::default()
        },
        rtol: opts.rtol,
        atol,
        k: vec![vec![0.0; n]; nk],
        ytmp: vec![0.0; n],
        cont: vec![
            vec![0.0; n];
            if matches!(method, Method::Tsit5 | Method::Bdf) {
                0
            } else {
                5
            }
        ],
        jac: vec![0.0; nn * nn],
        sp,
        lin,
        ft: vec![0.0; nr],
        ftmp: vec![0.0; n],
        rhsv: vec![0.0; nr],
        jac_current: false,
        analytic_jac: None,
        analytic_dfdt: None,
        t_cap: f64::INFINITY,
        bad_f: Vec::new(),
        test_stiff: false,
        stiff: false,
    };
    let mut bdf = if matches!(opts.method, Method::Bdf | Method::Auto) {
        bdf::Bdf::new(n)
    } else {
        bdf::Bdf::default()
    };
    // the state names, asked of the model only for a message
    let name_list = |idx: &[usize]| -> Vec<String> {
        let state_names = model.state_names();
        idx.iter()
            .map(|&i| {
                state_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("#{i}"))
            })
            .collect()
    };

    let (t0, tend) = (opts.t_start, opts.t_end);
    let grid = output_grid(opts);
    let mut next_out = 0usize; // index into grid
    let mut t = t0;
    let mut y = y0.to_vec();
    let mut f0 = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut fnew = vec![0.0; n];
    let mut yout = vec![0.0; n];

    // Finishes with an error, appending the last accepted state.
    macro_rules! bail {
        ($h:expr, $kind:expr, $msg:expr) => {{
            if rec.last_time() != Some(t) && rec.record(t, &y).is_err() {
                // outputs failed: record the state with NaN outputs
                rec.record_failed(t, &y);
            }
            return fail(rec, wk.stats, t, $h, $kind, $msg);
        }};
    }
    macro_rules! output_err {
        ($e:expr, $tt:expr) => {{
            let m = format!("evaluating outputs at t = {:e}: {}", $tt, $e);
            return fail(rec, wk.stats, t, 0.0, SimErrorKind::RhsFatal(m.clone()), m);
        }};
    }

    // initial sample
    if let Some(g) = &grid {
        rec.reserve(g.len());
        if g[0] == t0 {
            next_out = 1;
        }
    }
    if let Err(e) = rec.record(t0, &y) {
        output_err!(e, t0);
    }
    if let Some(bad) = Some(wk.non_finite(&y, &y)).filter(|b| !b.is_empty()) {
        let names = name_list(&bad);
        let m = format!(
            "non-finite initial value at t = {t0:e} in state(s) {}",
            names.join(", ")
        );
        return fail(
            rec,
            wk.stats,
            t0,
            0.0,
            SimErrorKind::NonFinite { states: names },
            m,
        );
    }

    // segment ends: discontinuities inside (t0, tend), then tend
    let mut breaks: Vec<f64> = model
        .discontinuities()
        .into_iter()
        .filter(|&d| d > t0 && d < tend && d.is_finite())
        .collect();
    breaks.sort_by(|a, b| a.total_cmp(b));
    breaks.dedup();
    breaks.push(tend);

    let fixed_h = match method {
        Method::Rk4 { h } => Some(h),
        _ => opts.fixed_step,
    };
    let order = match method {
        Method::Rk4 { .. } => 4.0,
        Method::Dopri5 | Method::Tsit5 => 5.0,
        Method::Rodas => 4.0,
        // order 1 with its error estimate of order 2, as SciPy's BDF
        Method::Bdf => 2.0,
        Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
    };
    let mut attempts = 0usize;
    // `Auto`: Tsit5's last points, newest first (BDF's start), the run of
    // stiff tests, BDF's estimate of Tsit5's stable step (0: none yet), the
    // run of BDF steps below it, and the steps since the last switch
    let mut hist = History::new(if auto { n } else { 0 });
    let (mut stiff_run, mut back_run, mut since_switch) = (0usize, 0usize, 0usize);
    let mut h_explicit = 0.0f64;
    // `Auto`: the Jacobian was evaluated at the switch to BDF (dense)
    let mut jac_ready = false;

    for &seg_end in &breaks {
        // ---- restart ----
        wk.t_cap = f64::INFINITY;
        wk.bad_f.clear();
        match wk.eval(t, &y, &mut f0) {
            Ok(()) => {}
            Err(RhsError::Fatal(m)) => bail!(
                0.0,
                SimErrorKind::RhsFatal(m.clone()),
                format!("fatal model error at t = {t:e} (segment start): {m}")
            ),
            Err(RhsError::Recoverable(m)) => bail!(
                0.0,
                SimErrorKind::RhsFatal(m.clone()),
                format!("model error at t = {t:e} (segment start), no smaller step possible: {m}")
            ),
        }
        let bad = wk.non_finite(&f0, &f0);
        if !bad.is_empty() {
            let names = name_list(&bad);
            bail!(
                0.0,
                SimErrorKind::NonFinite {
                    states: names.clone()
                },
                format!(
                    "non-finite derivative at t = {t:e} (segment start) of state(s) {}",
                    names.join(", ")
                )
            );
        }
        // stages of the segment's last step see the left limit of the inputs
        wk.t_cap = if seg_end < tend {
            next_below(seg_end)
        } else {
            f64::INFINITY
        };
        let seg_len = seg_end - t;
        let hmax = opts.max_step.unwrap_or(seg_len).min(seg_len);
        let mut h = match fixed_h {
            Some(h) => h,
            None => match opts.h0 {
                Some(h) => h.min(hmax),
                None => wk.initial_step(t, &y, &f0, order, hmax),
            },
        };
        wk.jac_current = false;
        bdf.restart();
        if auto {
            // every segment starts explicit
            method = Method::Tsit5;
            hist.clear();
            hist.push_front(t, &y);
            (stiff_run, back_run, since_switch) = (0, 0, 0);
        }
        // DOPRI5's PI memory, ln(facold): the controller's powers are
        // taken as exp(a·ln err − β·ln facold), one ln and one exp a step
        // instead of two powf, which cost twice as much
        let mut ln_facold: f64 = LN_FACOLD_MIN;
        let mut ro_hold = 0.0;
        let mut ro_errold: f64 = 0.0;
        let mut ro_first = true;
        let mut last_rejected = false;
        let mut last_reason: Option<Reject> = None;

        while t < seg_end {
            if let Some(p) = &opts.progress {
                p.set(t);
            }
            if opts.cancel.as_ref().is_some_and(CancelFlag::is_cancelled) {
                bail!(
                    h,
                    SimErrorKind::Cancelled,
                    format!("interrupted at t = {t:e} (step h = {h:e})")
                );
            }
            if attempts >= opts.max_steps {
                bail!(
                    h,
                    SimErrorKind::TooManySteps,
                    format!(
                        "too many steps ({}) at t = {t:e}, step h = {h:e}",
                        opts.max_steps
                    )
                );
            }
            attempts += 1;
            // land exactly on the segment end
            let last = if fixed_h.is_some() {
                t + h * (1.0 + 1e-9) >= seg_end
            } else {
                t + 1.01 * h >= seg_end
            };
            if last {
                h = seg_end - t;
            }
            let hmin = UNDERFLOW * t.abs().max((tend - t0) * 1e-12);
            if h < hmin {
                let hs = format!("{h:e}");
                match last_reason.clone() {
                    Some(Reject::NonFinite(idx)) => {
                        let names = name_list(&idx);
                        bail!(
                            h,
                            SimErrorKind::NonFinite {
                                states: names.clone()
                            },
                            format!(
                                "non-finite values in state(s) {} at t = {t:e}: step reduced to h = {hs} without success",
                                names.join(", ")
                            )
                        )
                    }
                    Some(Reject::Recoverable(m)) => bail!(
                        h,
                        SimErrorKind::StepUnderflow,
                        format!(
                            "step size underflow at t = {t:e}, h = {hs}: model keeps failing: {m}"
                        )
                    ),
                    Some(Reject::Singular) => bail!(
                        h,
                        SimErrorKind::StepUnderflow,
                        format!(
                            "step size underflow at t = {t:e}, h = {hs}: singular iteration matrix"
                        )
                    ),
                    Some(Reject::NotConverged) => bail!(
                        h,
                        SimErrorKind::StepUnderflow,
                        format!(
                            "step size underflow at t = {t:e}, h = {hs}: Newton's iteration does not converge, even with a fresh Jacobian"
                        )
                    ),
                    _ => {
                        // name the states that change fastest in the
                        // failing attempt (where the error test fails)
                        let mut idx: Vec<(f64, usize)> = (0..n)
                            .map(|i| {
                                let d = (ynew[i] - y[i]).abs() / wk.sk(i, y[i], y[i]);
                                (if d.is_nan() { f64::INFINITY } else { d }, i)
                            })
                            .collect();
                        idx.sort_by(|a, b| b.0.total_cmp(&a.0));
                        let names =
                            name_list(&idx.iter().take(3).map(|&(_, i)| i).collect::<Vec<_>>());
                        let which = if names.is_empty() {
                            String::new()
                        } else {
                            format!(" (fastest-changing state(s): {})", names.join(", "))
                        };
                        bail!(
                            h,
                            SimErrorKind::StepUnderflow,
                            format!(
                                "step size underflow at t = {t:e}, h = {hs}: error test keeps failing{which}; the solution may blow up, jump, or the equations become singular here"
                            )
                        )
                    }
                }
            }
            wk.bad_f.clear();
            let res = match method {
                Method::Rk4 { .. } => wk.rk4_attempt(t, h, &y, &f0, &mut ynew, &mut fnew),
                Method::Dopri5 => wk.dopri_attempt(t, h, &y, &f0, &mut ynew, &mut fnew),
                Method::Tsit5 => wk.tsit5_attempt(t, h, &y, &f0, &mut ynew, &mut fnew),
                Method::Rodas => wk.rodas_attempt(t, h, &y, &f0, &mut ynew, &mut fnew, seg_end),
                Method::Bdf => {
                    let jacs = wk.stats.jac_evals;
                    let r = wk.bdf_attempt(&mut bdf, t, h, &y, &f0, &mut ynew, &mut fnew);
                    if auto && wk.stats.jac_evals > jacs && wk.dense_jac() {
                        h_explicit = AUTO_H_RHO / spectral_radius(&wk.jac, n);
                    }
                    r
                }
                Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
            };
            let err = match res {
                Err(RhsError::Fatal(m)) => bail!(
                    h,
                    SimErrorKind::RhsFatal(m.clone()),
                    format!("fatal model error in step from t = {t:e} with h = {h:e}: {m}")
                ),
                Err(RhsError::Recoverable(m)) => Err(Reject::Recoverable(m)),
                Ok(Attempt::NonFinite(idx)) => {
                    // name the states whose derivative went bad, if known
                    let idx = if wk.bad_f.is_empty() {
                        idx
                    } else {
                        std::mem::take(&mut wk.bad_f)
                    };
                    Err(Reject::NonFinite(idx))
                }
                Ok(Attempt::Singular) => Err(Reject::Singular),
                Ok(Attempt::NotConverged) => Err(Reject::NotConverged),
                Ok(Attempt::Done(e)) => Ok(e),
            };
            // an attempt that failed before its error test: half the step
            let err = match err {
                Ok(e) => e,
                Err(reason) => {
                    last_reason = Some(reason);
                    wk.stats.rejected += 1;
                    last_rejected = true;
                    h *= 0.5;
                    continue;
                }
            };
            let accept = fixed_h.is_some() || err <= 1.0;
            if !accept {
                last_reason = Some(Reject::Error);
                wk.stats.rejected += 1;
                last_rejected = true;
                h = match method {
                    Method::Dopri5 | Method::Tsit5 => {
                        let fac11 = (DP_EXPO1 * err.ln()).exp(); // err^expo1
                        h / (1.0 / DP_FACMIN).min(fac11 / SAFE)
                    }
                    Method::Bdf => bdf.reject_h(h, err),
                    _ => {
                        let fac =
                            (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(err.powf(0.25) / SAFE));
                        h / fac
                    }
                };
                continue;
            }
            // ---- accepted ----
            let t_new = if last { seg_end } else { t + h };
            if method == Method::Bdf {
                bdf.accept();
            }
            // the dense output is needed only for output times inside the step
            let dense_needed = grid
                .as_ref()
                .is_some_and(|g| next_out < g.len() && g[next_out] < t_new);
            if dense_needed {
                match method {
                    Method::Rk4 { .. } => wk.hermite_prepare(h, &y, &f0, &ynew, &fnew),
                    Method::Dopri5 => wk.dopri_dense_prepare(h, &y, &f0, &ynew, &fnew),
                    Method::Tsit5 => {} // straight from the stages
                    Method::Rodas => wk.rodas_dense_prepare(&y, &ynew),
                    Method::Bdf => {} // the differences are the polynomial
                    Method::Auto => unreachable!("auto runs as tsit5 or bdf"),
                }
            }
            match &grid {
                Some(g) => {
                    while next_out < g.len() && g[next_out] <= t_new {
                        let to = g[next_out];
                        let r = if to == t_new {
                            rec.record(to, &ynew)
                        } else {
                            let theta = (to - t) / h;
                            if method == Method::Tsit5 {
                                wk.tsit5_dense(theta, h, &y, &f0, &fnew, &mut yout);
                            } else if method == Method::Bdf {
                                bdf.dense(to, t_new, h, &mut yout);
                            } else {
                                wk.dense(&method, theta, &mut yout);
                            }
                            rec.record(to, &yout)
                        };
                        if let Err(e) = r {
                            output_err!(e, to);
                        }
                        next_out += 1;
                    }
                }
                None => {
                    if let Err(e) = rec.record(t_new, &ynew) {
                        output_err!(e, t_new);
                    }
                }
            }
            std::mem::swap(&mut y, &mut ynew);
            std::mem::swap(&mut f0, &mut fnew);
            t = t_new;
            wk.stats.steps += 1;
            if wk.test_stiff && matches!(method, Method::Dopri5 | Method::Tsit5) {
                wk.stats.stiff_tests += 1;
                wk.stats.stiff_steps += usize::from(wk.stiff);
            }
            let mut switch = None;
            if auto && !last && fixed_h.is_none() {
                since_switch += 1;
                if method == Method::Tsit5 {
                    hist.push_front(t, &y);
                    if wk.test_stiff {
                        stiff_run = if wk.stiff { stiff_run + 1 } else { 0 };
                    }
                    if stiff_run >= AUTO_STIFF_TESTS
                        && since_switch >= AUTO_MIN_STEPS
                        && hist.len() >= 2
                    {
                        switch = Some(Method::Bdf);
                        jac_ready = false;
                        // with a dense Jacobian: confirm on its spectral
                        // radius (the test's estimate can be high), and
                        // BDF's first step uses this Jacobian
                        if wk.dense_jac() {
                            if let Ok(Attempt::Done(_)) = wk.jacobian(t, &y, &f0) {
                                let rho = spectral_radius(&wk.jac, n);
                                if h * rho >= AUTO_CONFIRM_H_RHO {
                                    jac_ready = true;
                                    h_explicit = AUTO_H_RHO / rho;
                                } else {
                                    switch = None;
                                    stiff_run = 0;
                                }
                            }
                        }
                    }
                } else {
                    back_run = if h < AUTO_BACK * h_explicit {
                        back_run + 1
                    } else {
                        0
                    };
                    if back_run >= AUTO_BACK_STEPS && since_switch >= AUTO_MIN_STEPS {
                        switch = Some(Method::Tsit5);
                    }
                }
            }
            wk.test_stiff = wk.stats.steps.is_multiple_of(STIFF_TEST_EVERY);
            wk.jac_current = false;
            last_reason = None;
            if let Some(m) = switch {
                wk.stats.switches += 1;
                (stiff_run, back_run, since_switch) = (0, 0, 0);
                if m == Method::Bdf {
                    // f0 is f(t, y) (Tsit5's last stage): BDF starts from
                    // Tsit5's points at its last step size
                    let mut pts = [(0.0, &[][..]); AUTO_HIST];
                    for (k, p) in pts.iter_mut().enumerate().take(hist.len()) {
                        *p = hist.get(k);
                    }
                    bdf.start_from(&pts[..hist.len()], h);
                    if jac_ready {
                        bdf.jacobian_given();
                    }
                } else {
                    // after BDF, f0 is Newton's last evaluation: f(t, y) anew
                    if let Err(e) = wk.eval(t, &y, &mut f0) {
                        let m = match e {
                            RhsError::Fatal(m) | RhsError::Recoverable(m) => m,
                        };
                        bail!(
                            h,
                            SimErrorKind::RhsFatal(m.clone()),
                            format!("model error at t = {t:e} (switching to tsit5): {m}")
                        );
                    }
                    ln_facold = LN_FACOLD_MIN;
                    hist.clear();
                    hist.push_front(t, &y);
                }
                method = m;
                h = h.min(hmax);
                last_rejected = false;
                continue;
            }
            // new step size
            if fixed_h.is_none() {
                let mut hnew = match method {
                    Method::Dopri5 | Method::Tsit5 => {
                        // err^expo1 / facold^β
                        let ln_err = err.ln();
                        let fac = (DP_EXPO1 * ln_err - DP_BETA * ln_facold).exp();
                        let fac = (1.0 / DP_FACMAX).max((1.0 / DP_FACMIN).min(fac / SAFE));
                        ln_facold = ln_err.max(LN_FACOLD_MIN);
                        h / fac
                    }
                    Method::Bdf => bdf.next_h(h),
                    _ => {
                        let mut fac =
                            (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(err.powf(0.25) / SAFE));
                        if !ro_first {
                            let facpred = (ro_hold / h) * (err * err / ro_errold).powf(0.25) / SAFE;
                            let facpred = (1.0 / RO_FACMAX).max((1.0 / RO_FACMIN).min(facpred));
                            fac = fac.max(facpred);
                        }
                        ro_first = false;
                        ro_hold = h;
                        ro_errold = err.max(1e-2);
                        h / fac
                    }
                };
                if last_rejected {
                    hnew = hnew.min(h);
                }
                h = hnew.min(hmax);
            } else if let Some(hf) = fixed_h {
                h = hf;
            }
            last_rejected = false;
        }
        // make sure the segment end is exact
        t = seg_end;
    }
    // any grid points left (only t_end, if rounding) are recorded now
    if let Some(g) = &grid {
        while next_out < g.len() {
            if let Err(e) = rec.record(g[next_out], &y) {
                output_err!(e, g[next_out]);
            }
            next_out += 1;
        }
    }
    (wk.stats, None)
}

#[cfg(test)]
mod tsit5_tests {
    use super::{ts_dense, TS_A, TS_C, TS_E};

    /// Σ_j a_ij v_j for the 7-stage matrix (row 7 = the weights).
    fn a_times(v: &[f64; 7]) -> [f64; 7] {
        let mut r = [0.0; 7];
        for i in 0..7 {
            for j in 0..i.min(6) {
                r[i] += TS_A[i][j] * v[j];
            }
        }
        r
    }

    fn dot(b: &[f64; 7], v: &[f64; 7]) -> f64 {
        b.iter().zip(v).map(|(x, y)| x * y).sum()
    }

    fn mul(a: &[f64; 7], b: &[f64; 7]) -> [f64; 7] {
        let mut r = [0.0; 7];
        for i in 0..7 {
            r[i] = a[i] * b[i];
        }
        r
    }

    /// The order conditions (elementary weights of the rooted trees) up to
    /// `order`, as `(value, 1/γ)` pairs, for weights `b`, scaled by θ^k
    /// for the continuous extension at θ (θ = 1: the plain conditions).
    fn conditions(b: &[f64; 7], order: usize, th: f64) -> Vec<(f64, f64)> {
        let c = TS_C;
        let one = [1.0; 7];
        let c2 = mul(&c, &c);
        let c3 = mul(&c2, &c);
        let ac = a_times(&c);
        let ac2 = a_times(&c2);
        let aac = a_times(&ac);
        let mut v = vec![(dot(b, &one), th)];
        if order >= 2 {
            v.push((dot(b, &c), th.powi(2) / 2.0));
        }
        if order >= 3 {
            v.push((dot(b, &c2), th.powi(3) / 3.0));
            v.push((dot(b, &ac), th.powi(3) / 6.0));
        }
        if order >= 4 {
            let t4 = th.powi(4);
            v.push((dot(b, &c3), t4 / 4.0));
            v.push((dot(b, &mul(&c, &ac)), t4 / 8.0));
            v.push((dot(b, &ac2), t4 / 12.0));
            v.push((dot(b, &aac), t4 / 24.0));
        }
        if order >= 5 {
            let t5 = th.powi(5);
            v.push((dot(b, &mul(&c3, &c)), t5 / 5.0));
            v.push((dot(b, &mul(&c2, &ac)), t5 / 10.0));
            v.push((dot(b, &mul(&c, &ac2)), t5 / 15.0));
            v.push((dot(b, &mul(&ac, &ac)), t5 / 20.0));
            v.push((dot(b, &mul(&c, &aac)), t5 / 30.0));
            v.push((dot(b, &a_times(&c3)), t5 / 20.0));
            v.push((dot(b, &a_times(&mul(&c, &ac))), t5 / 40.0));
            v.push((dot(b, &a_times(&ac2)), t5 / 60.0));
            v.push((dot(b, &a_times(&aac)), t5 / 120.0));
        }
        v
    }

    #[test]
    fn rows_sum_to_the_nodes() {
        for i in 1..7 {
            let s: f64 = TS_A[i].iter().sum();
            assert!((s - TS_C[i]).abs() < 1e-14, "row {i}: {s} vs {}", TS_C[i]);
        }
    }

    #[test]
    fn weights_have_order_5_and_the_embedded_pair_order_4() {
        let mut b = [0.0; 7];
        b[..6].copy_from_slice(&TS_A[6]);
        let conds = conditions(&b, 5, 1.0);
        assert_eq!(conds.len(), 17);
        for (k, (v, want)) in conds.iter().enumerate() {
            assert!((v - want).abs() < 1e-13, "condition {k}: {v} vs {want}");
        }
        let mut bhat = [0.0; 7];
        for i in 0..7 {
            bhat[i] = b[i] - TS_E[i];
        }
        for (k, (v, want)) in conditions(&bhat, 4, 1.0).iter().enumerate() {
            assert!(
                (v - want).abs() < 1e-13,
                "embedded condition {k}: {v} vs {want}"
            );
        }
        // and the embedded pair is really of order 4 only
        let fifth = conditions(&bhat, 5, 1.0);
        assert!(fifth[8..].iter().any(|(v, w)| (v - w).abs() > 1e-6));
    }

    #[test]
    fn continuous_extension_has_order_4_and_ends_on_the_weights() {
        let end = ts_dense(1.0);
        for i in 0..6 {
            assert!((end[i] - TS_A[6][i]).abs() < 1e-12, "b_{i}(1) = {}", end[i]);
        }
        assert!(end[6].abs() < 1e-15);
        for th in [0.1, 0.25, 0.5, 0.77, 0.9] {
            for (k, (v, want)) in conditions(&ts_dense(th), 4, th).iter().enumerate() {
                assert!(
                    (v - want).abs() < 1e-12,
                    "θ = {th}, condition {k}: {v} vs {want}"
                );
            }
        }
    }
}
