//! The command line of `bgc`: clap definitions of every subcommand and its options.
//!
//! The doc comments are the `--help` text; the commands themselves are in
//! `commands/`, one file each.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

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
                  130  interrupted by Ctrl-C (`bgc run` writes the results computed so far);\n       \
                  143 for SIGTERM, 129 for SIGHUP, 128 + N for another signal N"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand)]
pub enum Cmd {
    /// Check a model or library: syntax, names, units, structure.
    Check(CheckArgs),
    /// Format a file canonically (in place, or check only).
    Fmt(FmtArgs),
    /// Show the causal analysis: strokes, states, derivative causality, loops.
    Causality(CausalityArgs),
    /// Write the bond graph as Graphviz DOT (with causal strokes).
    Dot(DotArgs),
    /// Print the derived state equations.
    Equations(EquationsArgs),
    /// Generate Rust code for the model.
    Compile(CompileArgs),
    /// Simulate a model and write its results.
    Run(RunArgs),
    /// Run a model over a grid or random sample of parameters, in parallel.
    Sweep(SweepArgs),
    /// Plot the CSV results of several runs on shared axes.
    Plot(PlotArgs),
}

// An argument struct's summary line in `--help` is its variant's doc
// comment in `Cmd`; the structs need none of their own.

#[derive(Args)]
pub struct CheckArgs {
    pub file: PathBuf,
}

#[derive(Args)]
pub struct FmtArgs {
    pub file: PathBuf,
    /// Do not write; exit 1 if the file is not formatted.
    #[arg(long)]
    pub check: bool,
}

#[derive(Args)]
pub struct CausalityArgs {
    pub file: PathBuf,
    /// Also show the order in which strokes were placed and why.
    #[arg(long)]
    pub explain: bool,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct DotArgs {
    pub file: PathBuf,
    /// Output file (default: standard output).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Draw without causal strokes.
    #[arg(long)]
    pub no_causality: bool,
}

#[derive(Args)]
pub struct EquationsArgs {
    pub file: PathBuf,
    /// LaTeX instead of text.
    #[arg(long)]
    pub latex: bool,
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

#[derive(Args)]
pub struct CompileArgs {
    pub file: PathBuf,
    /// Output file (default: standard output).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// The options of a simulation, shared by `bgc run` and `bgc sweep`.
#[derive(Args, Clone, Debug)]
pub struct SimArgs {
    /// The model file.
    pub file: PathBuf,
    /// Override a parameter (SI value), e.g. `--set beta=1.2e9`; repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// End time in seconds (default: the model's `sim { t_end }`, else 1).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Output interval in seconds (default: the model's `dt_out`, else t_end / 500).
    #[arg(long)]
    pub dt_out: Option<f64>,
    /// Integrator: rodas, bdf, auto (tsit5 switching to bdf where stiff), tsit5, dopri5 or rk4 (default: the model's, else rodas).
    #[arg(long)]
    pub solver: Option<String>,
    /// Relative tolerance (default: the model's, else 1e-6).
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance (default: the model's, else 1e-9).
    #[arg(long)]
    pub atol: Option<f64>,
    /// Largest step in seconds; for rk4 the fixed step (default dt_out / 10).
    #[arg(long)]
    pub max_step: Option<f64>,
    /// Results file: .csv or .json (`bgc sweep`: its table, .csv); without it, a summary on stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Columns to write and plot, comma-separated (default: the declared outputs, else all states).
    #[arg(long, value_delimiter = ',')]
    pub vars: Vec<String>,
    /// No progress or summary on stderr.
    #[arg(short, long)]
    pub quiet: bool,
    /// Most rows of output a run may have ((t_end − t_start) / dt_out + 1), checked before it starts.
    #[arg(long, value_name = "N", default_value_t = crate::limits::MAX_ROWS)]
    pub max_rows: u64,
}

/// `bgc run`: a simulation, and what only a single run does with it (a
/// plot, the energy balance, the generated Rust compiled natively).
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Plot file: .png or .svg.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Plot against this column instead of time (characteristics, phase plots).
    #[arg(long, value_name = "COLUMN")]
    pub x: Option<String>,
    /// Print the energy balance over the run.
    #[arg(long)]
    pub energy: bool,
    /// Compile the generated Rust through cargo (cached per model, built for
    /// this machine's CPU unless RUSTFLAGS is set) and run that instead of
    /// evaluating the equations directly.
    #[arg(long)]
    pub native: bool,
}

#[derive(Args, Clone, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub run: SimArgs,
    /// Random draws instead of the full grid: ranges `a..b` are sampled uniformly.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Seed of the random draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write each run's trajectory into this folder (run_0001.csv, ...).
    #[arg(long)]
    pub traj_dir: Option<PathBuf>,
    /// Threads (default: all cores; at most 1024).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Most runs a sweep may have (grid points or --samples), checked before any runs.
    #[arg(long, value_name = "N", default_value_t = crate::limits::MAX_RUNS)]
    pub max_runs: u64,
}

#[derive(Args)]
pub struct PlotArgs {
    /// CSV results files written by `bgc run -o` (or any CSV with a header,
    /// time first).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Plot file: .png or .svg.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Columns to plot, comma-separated: one panel each (default: the
    /// columns every file has).
    #[arg(long, value_delimiter = ',')]
    pub vars: Vec<String>,
    /// Legend labels of the files, comma-separated (default: the file stems).
    #[arg(long, value_delimiter = ',')]
    pub labels: Vec<String>,
    /// Plot against this column instead of time.
    #[arg(long, value_name = "COLUMN")]
    pub x: Option<String>,
    /// A model whose units label the axes.
    #[arg(long, value_name = "FILE.bg")]
    pub model: Option<PathBuf>,
    /// Title above the first panel.
    #[arg(long)]
    pub title: Option<String>,
    /// All columns in one panel instead of one panel per column.
    #[arg(long)]
    pub overlay: bool,
}
