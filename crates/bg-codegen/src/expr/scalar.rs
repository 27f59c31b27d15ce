//! Scalar semantics of the DAG's operators, shared by every back end: the
//! language's own ([`bg_lang::builtins::f1_eval`], [`bg_lang::builtins::f2_eval`],
//! `bg_math::pow`), re-exported under their old names.

pub use bg_lang::builtins::{f1_eval, f2_eval};
pub use bg_math::pow as pow_eval;
