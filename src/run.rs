//! `bgc run`: simulate a model at once by direct evaluation of its equations.

use std::path::{Path, PathBuf};

use bg_codegen::EquationSystem;
use bg_runtime::{Method, Model, OutputTimes, SimResult, SolverOptions, Trajectory};

use crate::pipeline::{self, Failed};
use crate::{EXIT_INTERRUPTED, EXIT_IO, EXIT_OK, EXIT_SIM, EXIT_USAGE};

/// The options of a simulation, shared by `bgc run` and `bgc sweep`.
#[derive(clap::Args, Clone, Debug)]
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
}

/// `bgc run`: a simulation, and what only a single run does with it (a
/// plot, the energy balance, the generated Rust compiled natively).
#[derive(clap::Args, Clone, Debug)]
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

/// The method a solver name stands for (one of [`bg_lang::ir::SOLVER_NAMES`],
/// which elaboration checks `sim { solver = … }` against); `rk4_h` is RK4's
/// fixed step.
fn method_of(name: &str, rk4_h: f64) -> Option<Method> {
    Some(match name {
        "rk4" => Method::Rk4 { h: rk4_h },
        "dopri5" => Method::Dopri5,
        "tsit5" => Method::Tsit5,
        "rodas" | "rodas4" => Method::Rodas,
        "bdf" => Method::Bdf,
        "auto" => Method::Auto,
        _ => return None,
    })
}

/// Solver options from the command line and the model's defaults.
pub fn solver_options(args: &SimArgs, sys: &EquationSystem) -> Result<SolverOptions, String> {
    let sim = &sys.sim;
    let t_start = sim.t_start.unwrap_or(0.0);
    let t_end = args.t_end.or(sim.t_end).unwrap_or(1.0);
    if !t_end.is_finite() || t_end <= t_start {
        return Err(format!(
            "the end time {t_end} must be a finite number after the start time {t_start}"
        ));
    }
    let dt_out = args
        .dt_out
        .or(sim.dt_out)
        .unwrap_or((t_end - t_start) / 500.0);
    if !dt_out.is_finite() || dt_out <= 0.0 {
        return Err(format!("the output interval {dt_out} must be positive"));
    }
    let solver = args
        .solver
        .clone()
        .or_else(|| sim.solver.clone())
        .unwrap_or_else(|| "rodas".into());
    let max_step = args.max_step.or(sim.max_step);
    if let Some(h) = max_step.filter(|h| !h.is_finite() || *h <= 0.0) {
        return Err(format!("the largest step {h} must be positive"));
    }
    let Some(method) = method_of(&solver, max_step.unwrap_or(dt_out / 10.0)) else {
        return Err(format!(
            "unknown solver `{solver}`: choose rodas, bdf, auto, tsit5, dopri5 or rk4"
        ));
    };
    let rtol = args.rtol.or(sim.rtol).unwrap_or(1e-6);
    let atol = args.atol.or(sim.atol).unwrap_or(1e-9);
    if !rtol.is_finite() || rtol <= 0.0 || !atol.is_finite() || atol <= 0.0 {
        return Err("tolerances must be positive".into());
    }
    let mut opts = SolverOptions::new(method, t_start, t_end)
        .tol(rtol, atol)
        .output(OutputTimes::Every(dt_out));
    opts.max_step = max_step;
    Ok(opts)
}

/// The columns to write: `--vars`, else declared outputs, else states.
pub fn columns(args_vars: &[String], traj: &Trajectory) -> Result<Vec<String>, String> {
    let all = traj.column_names();
    if args_vars.is_empty() {
        if traj.output_names.is_empty() {
            return Ok(traj.state_names.clone());
        }
        return Ok(traj.output_names.clone());
    }
    for v in args_vars {
        if !all.iter().any(|c| c == v) {
            let hint = bg_lang::names::did_you_mean(v, all.iter().map(String::as_str))
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            return Err(format!(
                "`--vars {v}`: no such column{hint}; columns are: {}",
                all.join(", ")
            ));
        }
    }
    Ok(args_vars.to_vec())
}

pub fn write_results(
    path: &Path,
    result: &SimResult,
    model_name: &str,
    params: &[(String, f64)],
    opts: &SolverOptions,
    cols: &[String],
) -> Result<(), String> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let r = match ext {
        "json" => {
            let info = bg_runtime::RunInfo {
                model: model_name,
                parameters: params,
                options: opts,
            };
            bg_runtime::write_json(path, result, &info, cols)
        }
        _ => bg_runtime::write_csv(path, &result.traj, cols),
    };
    r.map_err(|e| format!("cannot write {}: {e}", path.display()))
}

pub fn cmd_run(args: &RunArgs) -> u8 {
    match run(args) {
        Ok(c) => c,
        Err(Failed(c)) => c,
    }
}

fn run(args: &RunArgs) -> Result<u8, Failed> {
    if let Some(o) = &args.sim.output {
        let ext = o.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext != "csv" && ext != "json" {
            eprintln!(
                "error: `-o {}`: results are written as .csv or .json",
                o.display()
            );
            return Err(Failed(EXIT_USAGE));
        }
    }
    if let Some(p) = &args.plot {
        if bg_runtime::PlotFormat::from_path(p).is_none() {
            eprintln!(
                "error: `--plot {}`: plots are written as .png or .svg",
                p.display()
            );
            return Err(Failed(EXIT_USAGE));
        }
    }
    // results go where asked: create the folders of -o and --plot
    for p in [&args.sim.output, &args.plot].into_iter().flatten() {
        pipeline::create_parent_dir(p)?;
    }
    let (model, sys) = pipeline::compile(&args.sim.file, &args.sim.set)?;
    let mut opts = solver_options(&args.sim, &sys).map_err(|m| {
        eprintln!("error: {m}");
        Failed(EXIT_USAGE)
    })?;
    // Ctrl-C stops the simulation at its next step; the results so far are written
    opts.cancel = Some(interrupt_flag());
    // the energy program only when the balance is asked for (it is as long
    // as the right-hand side's)
    let compiled = bg_codegen::eval::compile_with(
        &sys,
        &sys.param_values(),
        bg_codegen::eval::Options {
            energy: args.energy,
        },
    );
    let started = std::time::Instant::now();
    let result = if args.native {
        match crate::native::run(&sys, &args.sim.file, &opts, args.sim.quiet) {
            Ok(r) => r,
            Err(m) => {
                eprintln!("error: {m}");
                return Err(Failed(EXIT_SIM));
            }
        }
    } else {
        let bar = ProgressBar::start(&mut opts, args.sim.quiet);
        let r = bg_runtime::simulate(&compiled, &opts);
        bar.finish();
        r
    };
    let elapsed = started.elapsed();
    let cols = columns(&args.sim.vars, &result.traj).map_err(|m| {
        eprintln!("error: {m}");
        Failed(EXIT_USAGE)
    })?;
    let params: Vec<(String, f64)> = sys
        .params
        .iter()
        .filter(|p| !p.derived)
        .map(|p| (p.name.clone(), p.value))
        .collect();
    let mut status = EXIT_OK;
    if let Some(o) = &args.sim.output {
        if let Err(m) = write_results(o, &result, &sys.name, &params, &opts, &cols) {
            eprintln!("error: {m}");
            status = EXIT_IO;
        } else if !args.sim.quiet {
            eprintln!("wrote {} ({} rows)", o.display(), result.traj.len());
        }
    }
    if let Some(p) = &args.plot {
        let series = cols
            .iter()
            .map(|c| bg_runtime::Series::new(c.clone(), column_unit(&model, c)))
            .collect();
        let mut spec = bg_runtime::PlotSpec::new(
            format!("{} — {}", sys.name, args.sim.file.display()),
            series,
        );
        spec.layout = bg_runtime::PlotLayout::Auto;
        let mut against = None;
        if let Some(x) = &args.x {
            let Some(values) = result.traj.column(x) else {
                eprintln!("error: `--x {x}`: no such column");
                return Err(Failed(EXIT_USAGE));
            };
            let mut t = result.traj.clone();
            t.times = values;
            spec.x_name = x.clone();
            spec.time_unit = column_unit(&model, x);
            against = Some(t);
        }
        if let Err(e) = bg_runtime::plot(p, against.as_ref().unwrap_or(&result.traj), &spec) {
            eprintln!("error: cannot plot to {}: {}", p.display(), e.0);
            status = EXIT_IO;
        } else if !args.sim.quiet {
            eprintln!("wrote {}", p.display());
        }
    }
    if args.sim.output.is_none() && !args.sim.quiet {
        // no file asked for: print the final values
        if let Some(last) = result.traj.times.last() {
            println!("t = {last}");
            let names = result.traj.column_names();
            let row = result.traj.len() - 1;
            for c in &cols {
                if let (Some(v), true) = (result.traj.column(c), names.contains(c)) {
                    println!("{c} = {}", v[row]);
                }
            }
        }
    }
    if args.energy {
        print_energy(
            &compiled,
            &result.traj,
            sys.energy.as_ref().is_none_or(|e| e.complete),
        );
    }
    if !args.sim.quiet {
        let s = &result.stats;
        let lu = match s.linear_solver {
            bg_runtime::LinearSolver::None => String::new(),
            bg_runtime::LinearSolver::Dense => " (dense LU)".into(),
            bg_runtime::LinearSolver::Banded { lower, upper } => {
                format!(" (banded LU, {lower} below and {upper} above the diagonal)")
            }
            bg_runtime::LinearSolver::Sparse { fill } => {
                format!(" (sparse LU, {fill} entries in L and U)")
            }
        };
        let switches = if opts.method == bg_runtime::Method::Auto {
            format!(", {} switches between tsit5 and bdf", s.switches)
        } else {
            String::new()
        };
        eprintln!(
            "{}: {} steps ({} rejected), {} rhs and {} Jacobian evaluations, {} factorisations{lu}{switches}, {:.3} s",
            opts.method.name(),
            s.steps,
            s.rejected,
            s.rhs_evals,
            s.jac_evals,
            s.factorizations,
            elapsed.as_secs_f64()
        );
        if let Some(note) = stiffness_note(opts.method.name(), s) {
            eprintln!("{note}");
        }
    }
    if let Some(err) = &result.error {
        if err.kind == bg_runtime::SimErrorKind::Cancelled {
            eprintln!("{} by Ctrl-C", err.message);
            if args.sim.output.is_some() {
                eprintln!(
                    "note: the results up to t = {} are in the output file",
                    err.time
                );
            }
            return Ok(EXIT_INTERRUPTED);
        }
        eprintln!("error: simulation failed: {}", err.message);
        if args.sim.output.is_some() {
            eprintln!(
                "note: the results up to t = {} are in the output file",
                err.time
            );
        }
        return Ok(EXIT_SIM);
    }
    Ok(status)
}

/// A flag set by Ctrl-C (SIGINT): the first stops the simulation at its next
/// step, so the results so far are written; a second one exits at once
/// with status 130.
pub(crate) fn interrupt_flag() -> bg_runtime::CancelFlag {
    let flag = bg_runtime::CancelFlag::new();
    let f = flag.clone();
    // fails only if a handler is already installed: then run without one
    let _ = ctrlc::set_handler(move || {
        if f.is_cancelled() {
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
        f.cancel();
    });
    flag
}

/// Energy balance: E(t) − E(0) = ∫ supplied − ∫ dissipated (trapezoidal over the samples).
fn print_energy(model: &dyn Model, traj: &Trajectory, complete: bool) {
    let mut supplied = 0.0;
    let mut dissipated = 0.0;
    let mut prev: Option<(f64, bg_runtime::Energy)> = None;
    let mut first = None;
    let mut last = None;
    for (i, &t) in traj.times.iter().enumerate() {
        let Some(e) = model.energy(t, &traj.states[i]) else {
            println!("energy: the model has no energy bookkeeping");
            return;
        };
        if let Some((t0, e0)) = prev {
            let h = t - t0;
            supplied += 0.5 * h * (e0.supplied + e.supplied);
            dissipated += 0.5 * h * (e0.dissipated + e.dissipated);
        }
        if first.is_none() {
            first = Some(e);
        }
        last = Some(e);
        prev = Some((t, e));
    }
    if let (Some(a), Some(b)) = (first, last) {
        let stored = b.stored - a.stored;
        let residual = stored - (supplied - dissipated);
        println!("energy balance over the run [J]:");
        println!("  stored (change)   {stored:>14.6e}");
        println!("  supplied          {supplied:>14.6e}");
        println!("  dissipated        {dissipated:>14.6e}");
        println!(
            "  residual          {residual:>14.6e}  (trapezoidal rule over the output samples)"
        );
        if !complete {
            println!(
                "  incomplete: storage elements with nonlinear laws are not counted in `stored`, \
                 so the residual includes their energy"
            );
        }
    }
}

/// The unit of a results column, for plot axes: from the output's expression
/// (sensor domains, signal and parameter units); empty when unknown.
pub fn column_unit(model: &bg_lang::ir::FlatModel, column: &str) -> String {
    use bg_lang::ir::{Domain, Expr, PortVar, SignalKind};
    fn of(model: &bg_lang::ir::FlatModel, e: &Expr, depth: usize) -> String {
        if depth > 16 {
            return String::new();
        }
        match e {
            Expr::NodeVar(n, v) => {
                let node = model.node(*n);
                let Some(d) = node.domain else {
                    return String::new();
                };
                let u = match (d, v) {
                    (Domain::Hydraulic, PortVar::E) => "Pa",
                    (Domain::Hydraulic, PortVar::F) => "m^3/s",
                    (Domain::Hydraulic, PortVar::Q) => "m^3",
                    (Domain::Hydraulic, PortVar::P) => "Pa*s",
                    (Domain::Translational, PortVar::E) => "N",
                    (Domain::Translational, PortVar::F) => "m/s",
                    (Domain::Translational, PortVar::Q) => "m",
                    (Domain::Translational, PortVar::P) => "N*s",
                    (Domain::Rotational, PortVar::E) => "N*m",
                    (Domain::Rotational, PortVar::F) => "rad/s",
                    (Domain::Rotational, PortVar::Q) => "rad",
                    (Domain::Rotational, PortVar::P) => "N*m*s",
                    (Domain::Electrical, PortVar::E) => "V",
                    (Domain::Electrical, PortVar::F) => "A",
                    (Domain::Electrical, PortVar::Q) => "C",
                    (Domain::Electrical, PortVar::P) => "V*s",
                    (Domain::Signal, _) => "",
                };
                u.to_string()
            }
            Expr::Signal(s) => {
                let sig = model.signal(*s);
                match (&sig.kind, sig.dim) {
                    (_, Some(d)) if d != bg_lang::ir::Dim::ONE => bg_lang::units::show(d),
                    (SignalKind::Algebraic(inner), _) => of(model, inner, depth + 1),
                    _ => String::new(),
                }
            }
            // values are SI: a parameter written in degrees holds radians
            Expr::Param(p) => match model.param(*p).unit.as_str() {
                "deg" => "rad".to_string(),
                u => u.to_string(),
            },
            Expr::Neg(a) => of(model, a, depth + 1),
            Expr::Bin(bg_lang::ir::BinOp::Add | bg_lang::ir::BinOp::Sub, a, b) => {
                let u = of(model, a, depth + 1);
                if u.is_empty() {
                    of(model, b, depth + 1)
                } else {
                    u
                }
            }
            Expr::Bin(bg_lang::ir::BinOp::Mul, a, b) => {
                // a dimensionless factor times a quantity: the quantity's unit
                let (ua, ub) = (of(model, a, depth + 1), of(model, b, depth + 1));
                match (ua.is_empty(), ub.is_empty()) {
                    (true, false) if is_number(a) || matches!(**a, Expr::Call(..)) => ub,
                    (false, true) if is_number(b) || matches!(**b, Expr::Call(..)) => ua,
                    _ => String::new(),
                }
            }
            Expr::Call(bg_lang::ir::Builtin::Step | bg_lang::ir::Builtin::Pulse, args) => args
                .last()
                .map(|a| of(model, a, depth + 1))
                .unwrap_or_default(),
            _ => String::new(),
        }
    }
    fn is_number(e: &Expr) -> bool {
        matches!(e, Expr::Num(_))
    }
    model
        .outputs
        .iter()
        .find(|o| o.name == column)
        .map(|o| of(model, &o.expr, 0))
        .unwrap_or_default()
}

/// A progress bar on stderr for runs that take more than a moment, shown
/// only when stderr is a terminal (and not with `--quiet`).
struct ProgressBar {
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ProgressBar {
    fn start(opts: &mut SolverOptions, quiet: bool) -> ProgressBar {
        use std::io::IsTerminal;
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        if quiet || !std::io::stderr().is_terminal() {
            return ProgressBar { done, thread: None };
        }
        let progress = bg_runtime::Progress::new();
        progress.set(opts.t_start);
        opts.progress = Some(progress.clone());
        let (t0, t1) = (opts.t_start, opts.t_end);
        let flag = done.clone();
        let thread = std::thread::spawn(move || {
            use std::sync::atomic::Ordering;
            // nothing for runs that finish within half a second
            for _ in 0..10 {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if flag.load(Ordering::Relaxed) {
                    return;
                }
            }
            let started = std::time::Instant::now();
            while !flag.load(Ordering::Relaxed) {
                let t = progress.get();
                let frac = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                let width = 30;
                let filled = (frac * width as f64) as usize;
                eprint!(
                    "\r[{}{}] {:5.1}%  t = {t:.4e} s  ({:.1} s)",
                    "=".repeat(filled),
                    " ".repeat(width - filled),
                    100.0 * frac,
                    started.elapsed().as_secs_f64() + 0.5
                );
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            eprint!("\r{}\r", " ".repeat(72));
        });
        ProgressBar {
            done,
            thread: Some(thread),
        }
    }

    fn finish(self) {
        self.done.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread {
            let _ = t.join();
        }
    }
}

/// A note when most of an explicit method's tested steps sat at its
/// stability limit: the step size was set by stiffness, not by the tolerance.
fn stiffness_note(method: &str, s: &bg_runtime::Stats) -> Option<String> {
    // auto hands its stiff stretches to BDF itself
    if method == "auto" || s.stiff_tests < 12 || 2 * s.stiff_steps <= s.stiff_tests {
        return None;
    }
    Some(format!(
        "note: {} % of {method}'s steps were at its stability limit (h·ρ ≥ {}): the model is stiff \
         here and the step size was set by stability, not by the tolerance; `--solver rodas` and \
         `--solver bdf` are not limited so",
        (100 * s.stiff_steps) / s.stiff_tests,
        bg_runtime::STIFF_H_RHO
    ))
}

#[cfg(test)]
mod tests {
    use super::method_of;
    use bg_runtime::Method;

    /// Every name a `sim` block may give is a method `bgc run` knows, and
    /// they are the methods' own names (`rodas` short for `rodas4`).
    #[test]
    fn every_sim_solver_name_is_a_method() {
        for name in bg_lang::ir::SOLVER_NAMES {
            let m = method_of(name, 1e-3).unwrap_or_else(|| panic!("`{name}` has no method"));
            let full = if name == "rodas" { "rodas4" } else { name };
            assert_eq!(m.name(), full);
        }
        assert_eq!(method_of("rodas5", 1e-3), None::<Method>);
    }
}
