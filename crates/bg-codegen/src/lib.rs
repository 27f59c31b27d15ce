//! `bg-codegen`: from a causal bond graph to state equations and Rust.
//!
//! Takes a [`bg_lang::ir::FlatModel`] and its [`bg_causality::CausalModel`]
//! and hands on an equation system: states, parameters, and sorted
//! assignments over a hash-consed expression DAG (constant folding and
//! common-subexpression elimination by construction), with derivative
//! causality and algebraic loops resolved (Newton blocks of one unknown, and
//! coupled blocks of several solved together with a dense LU); then its
//! symbolic Jacobian,
//! emitted Rust (for build.rs and the proc macro) or a compact program for
//! direct evaluation by `bgc run` (module `eval`, the default feature `eval`,
//! the only part that depends on `bg-runtime`).

#![warn(missing_docs)]

pub mod build;
pub mod collect;
pub mod derive;
#[cfg(feature = "eval")]
pub mod eval;
pub mod expr;
pub mod print;
pub mod rust;
pub mod system;
pub mod validate;

pub use derive::derive;
pub use system::EquationSystem;
