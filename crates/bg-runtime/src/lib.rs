//! `bg-runtime`: the small simulation runtime generated models link against.
//!
//! Takes anything implementing [`Model`] (generated Rust, or the direct
//! evaluator of `bgc run`) and integrates it with [`simulate`]: fixed-step
//! RK4, Dormand–Prince 5(4) and Tsitouras 5(4) with PI step control and
//! dense output, and two stiff methods using the model's Jacobian (or finite
//! differences): the Rosenbrock method RODAS4 and a variable-order BDF (NDF
//! form, Jacobian and factors kept over many steps). Their iteration matrix
//! is factorised densely, or, when the model gives its sparsity
//! pattern, with a banded LU in reverse Cuthill–McKee order or a sparse LU
//! in minimum-degree order ([`linalg`]). Hands back a [`SimResult`]: a [`Trajectory`] sampled at the
//! requested output times (states and outputs each in one buffer,
//! [`Rows`]), solver [`Stats`], and on failure a [`SimError`]
//! that says where and why, together with the trajectory computed up to that
//! point. Declared input discontinuities are hit exactly and the method is
//! restarted there.
//!
//! [`output`] writes trajectories as CSV or JSON (atomically: temporary file,
//! fsync, rename); [`plot`](mod@plot) draws chosen variables against time into PNG or
//! SVG with an embedded font (no system font libraries); it is the feature
//! `plot`, which generated models need not carry.
//!
//! Architecture invariant: this crate does not depend on the compiler.

// Every public item documented; every declared dependency used (optional
// ones are passed to the compiler only with their feature, so none fires;
// the unit tests are left out: they see every dev-dependency of the tests).
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(unused_crate_dependencies))]

/// The primitives' value functions generated code calls (`bg_runtime::math::pow`, …):
/// the same definitions the compiler evaluates constants and the direct evaluator with.
pub use bg_math as math;

pub mod linalg;
pub mod model;
pub mod newton;
pub mod output;
#[cfg(feature = "plot")]
pub mod plot;
pub mod rows;
pub mod solver;
pub mod write;

pub use model::*;
pub use output::{read_csv, write_csv, write_json, RunInfo};
#[cfg(feature = "plot")]
pub use plot::{plot, plot_runs, PlotError, PlotFormat, PlotLayout, PlotSpec, Series};
pub use rows::Rows;
pub use solver::{
    simulate, simulate_from, simulate_with, CancelFlag, LinearSolver, Method, OutputTimes,
    Progress, SimError, SimErrorKind, SimResult, SolverOptions, Stats, Trajectory,
    DEFAULT_MAX_ROWS, STIFF_H_RHO,
};
