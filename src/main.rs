//! `bgc`, the bond-graph compiler command line.
//!
//! Each subcommand runs the pipeline as far as it needs:
//! text → `bg_lang` (flat model) → `bg_causality` (causal graph) →
//! `bg_codegen` (equation system → Rust, or a compiled program for direct
//! evaluation) → `bg_runtime` (trajectory, files, plots).

mod native;
mod pipeline;
mod plotcmd;
mod run;
mod sweep;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
/// Exit status: interrupted by Ctrl-C (`bgc run` writes the results so far).
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Parser)]
#[command(
    name = "bgc",
    version,
    about = "The bond-graph compiler: .bg models to causal state equations, Rust code and simulations",
    after_help = "Exit status:\n  \
                  0    success\n  \
                  1    model error (syntax, names, units, causality, invalid parameter values)\n  \
                  2    usage error (command line)\n  \
                  3    simulation failure (results up to the failure are still written;\n       \
                  for a sweep: some runs failed, the others are in the table)\n  \
                  4    output file error (nothing half-written: files are replaced atomically)\n  \
                  130  interrupted by Ctrl-C (`bgc run` writes the results computed so far)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Check a model or library: syntax, names, units, structure.
    Check { file: PathBuf },
    /// Format a file canonically (in place, or check only).
    Fmt {
        file: PathBuf,
        /// Do not write; exit 1 if the file is not formatted.
        #[arg(long)]
        check: bool,
    },
    /// Show the causal analysis: strokes, states, derivative causality, loops.
    Causality {
        file: PathBuf,
        /// Also show the order in which strokes were placed and why.
        #[arg(long)]
        explain: bool,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Write the bond graph as Graphviz DOT (with causal strokes).
    Dot {
        file: PathBuf,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Draw without causal strokes.
        #[arg(long)]
        no_causality: bool,
    },
    /// Print the derived state equations.
    Equations {
        file: PathBuf,
        /// LaTeX instead of text.
        #[arg(long)]
        latex: bool,
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
    /// Generate Rust code for the model.
    Compile {
        file: PathBuf,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Simulate a model and write its results.
    Run(run::RunArgs),
    /// Run a model over a grid or random sample of parameters, in parallel.
    Sweep(sweep::SweepArgs),
    /// Plot the CSV results of several runs on shared axes.
    Plot(plotcmd::PlotArgs),
}

fn main() -> ExitCode {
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

fn dispatch(cmd: Cmd) -> u8 {
    match cmd {
        Cmd::Check { file } => pipeline::cmd_check(&file),
        Cmd::Fmt { file, check } => pipeline::cmd_fmt(&file, check),
        Cmd::Causality {
            file,
            explain,
            json,
        } => pipeline::cmd_causality(&file, explain, json),
        Cmd::Dot {
            file,
            output,
            no_causality,
        } => pipeline::cmd_dot(&file, output.as_deref(), !no_causality),
        Cmd::Equations { file, latex, set } => pipeline::cmd_equations(&file, latex, &set),
        Cmd::Compile { file, output } => pipeline::cmd_compile(&file, output.as_deref()),
        Cmd::Run(args) => run::cmd_run(&args),
        Cmd::Sweep(args) => sweep::cmd_sweep(&args),
        Cmd::Plot(args) => plotcmd::cmd_plot(&args),
    }
}
