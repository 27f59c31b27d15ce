//! The subcommands of `bgc`, one file each; each `run` takes its parsed
//! arguments (`args.rs`) and returns the exit status, or [`crate::Failed`]
//! once it has said what went wrong.

pub mod causality;
pub mod check;
pub mod compile;
pub mod dot;
pub mod equations;
pub mod fmt;
pub mod plot;
pub mod run;
pub mod sweep;
