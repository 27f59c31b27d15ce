//! `bg-testkit`: what the tests and benchmarks of bgc share (a
//! dev-dependency only, not published).
//!
//! * [`golden`]: golden files and blessing them (`BLESS=1`).
//! * [`pipeline`]: the compile pipeline in one call (`compile_file`,
//!   `compile_str`, `evaluator_file`, ...), panicking with rendered
//!   diagnostics.
//! * [`causality`]: the invariants of a causal model, and the exhaustive
//!   reference for the fewest derivative-causality storage elements.
//! * [`equations`]: builders of hand-made equation systems.
//! * [`models`]: small ODE test problems for the solvers, and the stiff
//!   chain of mass–spring–damper cells in text.
//! * [`wrappers`]: a model with its Jacobian or its pattern hidden.
//! * [`gen`]: the seeded random model generator and text mutator (also the
//!   fuzzers', `fuzz/`).
//!
//! The hand-written reference models of the paper stay in `tests/reference/`
//! (included by path): the benchmarks time them against the generated code,
//! and across a crate boundary they would no longer be inlined.

pub mod causality;
pub mod equations;
pub mod gen;
pub mod golden;
pub mod models;
pub mod pipeline;
pub mod wrappers;

/// The runtime, for the paths in [`forward_model!`]'s expansion.
#[doc(hidden)]
pub use bg_runtime as runtime;

pub use pipeline::{
    compile_file, compile_str, evaluator_file, evaluator_str, repo_root, system_file, system_str,
};
