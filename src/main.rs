//! `bgc`, the bond-graph compiler command line: parse the arguments, run
//! the command, turn its outcome into an exit status.
//!
//! Each subcommand (`commands/`, one file each) runs the pipeline as far as
//! it needs, through the one driver of `pipeline.rs`:
//! text → `bg_lang` (flat model) → `bg_causality` (causal graph) →
//! `bg_codegen` (equation system → Rust, or a compiled program for direct
//! evaluation) → `bg_runtime` (trajectory, files, plots).

mod args;
mod columns;
mod commands;
mod limits;
mod native;
mod output;
mod pipeline;
mod progress;
mod signals;
mod simulation;

use std::process::ExitCode;

use clap::Parser;

use args::{Cli, Cmd};

/// Exit status: success.
pub const EXIT_OK: u8 = 0;
/// Exit status: the model has errors (syntax, names, units, causality).
pub const EXIT_MODEL: u8 = 1;
/// Exit status: the command line is wrong (unknown option, bad value).
pub const EXIT_USAGE: u8 = 2;
/// Exit status: the simulation failed (results up to the failure are written).
pub const EXIT_SIM: u8 = 3;
/// Exit status: a file could not be written.
pub const EXIT_IO: u8 = 4;
/// Exit status: interrupted by Ctrl-C (`bgc run` writes the results so far);
/// SIGTERM is 143 and SIGHUP 129 (128 + the signal, `signals.rs`).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A command stopped early: what went wrong is already printed; this
/// carries the exit status.
pub struct Failed(pub u8);

fn main() -> ExitCode {
    signals::install();
    quiet_on_closed_stdout();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { EXIT_OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    ExitCode::from(dispatch(cli.cmd))
}

/// `bgc equations FILE | head`: when the reader of stdout goes away, the
/// standard library's `print!` panics on the broken pipe. End quietly
/// instead, as the other programs of a pipeline do; every other panic
/// keeps the default report.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(i32::from(EXIT_OK));
        }
        default(info);
    }));
}

/// Run a command; its exit status.
fn dispatch(cmd: Cmd) -> u8 {
    let outcome = match &cmd {
        Cmd::Check(args) => commands::check::run(args),
        Cmd::Fmt(args) => commands::fmt::run(args),
        Cmd::Causality(args) => commands::causality::run(args),
        Cmd::Dot(args) => commands::dot::run(args),
        Cmd::Equations(args) => commands::equations::run(args),
        Cmd::Compile(args) => commands::compile::run(args),
        Cmd::Run(args) => commands::run::run(args),
        Cmd::Sweep(args) => commands::sweep::run(args),
        Cmd::Plot(args) => commands::plot::run(args),
    };
    let status = outcome.unwrap_or_else(|Failed(code)| code);
    // a signal that came once the simulation was done: what was computed
    // is written, and the status says it was interrupted
    match signals::received() {
        Some((interrupted, _)) if status == EXIT_OK => interrupted,
        _ => status,
    }
}
