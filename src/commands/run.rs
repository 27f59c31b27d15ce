//! `bgc run`: simulate a model at once by direct evaluation of its equations
//! (or, with `--native`, through its generated Rust), and write, plot and
//! summarise the results.

use std::path::Path;

use bg_codegen::EquationSystem;
use bg_lang::ir::FlatModel;
use bg_runtime::{Model, SimResult, SolverOptions, Trajectory};

use crate::args::RunArgs;
use crate::columns::{check_column, column_unit, columns};
use crate::output::{create_parent_dir, inputs_of, refuse_overwriting};
use crate::pipeline::{compile, Stage};
use crate::progress::ProgressBar;
use crate::signals;
use crate::simulation::solver_options;
use crate::{Failed, EXIT_INTERRUPTED, EXIT_IO, EXIT_OK, EXIT_SIM, EXIT_USAGE};

pub fn run(args: &RunArgs) -> Result<u8, Failed> {
    check_output_kinds(args)?;
    // results go where asked: create the folders of -o and --plot
    for p in [&args.sim.output, &args.plot].into_iter().flatten() {
        create_parent_dir(p)?;
    }
    let c = compile(&args.sim.file, &args.sim.set, Stage::Equations)?;
    let (model, sys) = (&c.model, c.system());
    let outputs: Vec<(&str, &Path)> = [("-o", &args.sim.output), ("--plot", &args.plot)]
        .into_iter()
        .filter_map(|(f, p)| Some((f, p.as_deref()?)))
        .collect();
    refuse_overwriting(&inputs_of(model), &outputs)?;
    let mut opts = solver_options(&args.sim, sys).map_err(|m| {
        eprintln!("error: {m}");
        Failed(EXIT_USAGE)
    })?;
    // Ctrl-C (SIGTERM, SIGHUP) stops the simulation at its next step; the
    // results so far are written
    opts.cancel = Some(signals::cancel_flag());
    // the energy program only when the balance is asked for (it is as long
    // as the right-hand side's)
    let compiled = bg_codegen::eval::compile_with(
        sys,
        &sys.param_values(),
        bg_codegen::eval::Options {
            energy: args.energy,
        },
    );
    // --vars and --x name columns there are, before the run
    let (states, outputs) = (compiled.state_names(), compiled.output_names());
    let cols = columns(&args.sim.vars, &states, &outputs).map_err(|m| {
        eprintln!("error: {m}");
        Failed(EXIT_USAGE)
    })?;
    if let Some(x) = &args.x {
        check_column("--x", x, &states, &outputs).map_err(|m| {
            eprintln!("error: {m}");
            Failed(EXIT_USAGE)
        })?;
    }
    let started = std::time::Instant::now();
    let result = if args.native {
        match crate::native::run(sys, &args.sim.file, &opts, args.sim.quiet) {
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
        if plot_results(args, p, model, sys, &result, &cols)? != EXIT_OK {
            status = EXIT_IO;
        }
    }
    if args.sim.output.is_none() && !args.sim.quiet {
        print_final_values(&result.traj, &cols);
    }
    if args.energy {
        print_energy(
            &compiled,
            &result.traj,
            sys.energy.as_ref().is_none_or(|e| e.complete),
        );
    }
    if !args.sim.quiet {
        print_stats(&opts, &result.stats, elapsed);
    }
    if let Some(err) = &result.error {
        return Ok(report_failure(args, err));
    }
    Ok(status)
}

/// `-o` and `--plot` name files of a kind `bgc run` writes.
fn check_output_kinds(args: &RunArgs) -> Result<(), Failed> {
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
    if args.x.is_some() && args.plot.is_none() {
        eprintln!("error: `--x` chooses the horizontal axis of `--plot`: give `--plot FILE` too");
        return Err(Failed(EXIT_USAGE));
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
    Ok(())
}

/// Write the results as JSON (with the run's model, parameters and
/// options) or CSV, by the file's extension.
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

/// `--plot`: the columns against time (or `--x`); `EXIT_IO` when the plot
/// cannot be written.
fn plot_results(
    args: &RunArgs,
    plot: &Path,
    model: &FlatModel,
    sys: &EquationSystem,
    result: &SimResult,
    cols: &[String],
) -> Result<u8, Failed> {
    let series = cols
        .iter()
        .map(|c| bg_runtime::Series::new(c.clone(), column_unit(model, c)))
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
        spec.time_unit = column_unit(model, x);
        against = Some(t);
    }
    if let Err(e) = bg_runtime::plot(plot, against.as_ref().unwrap_or(&result.traj), &spec) {
        eprintln!("error: cannot plot to {}: {}", plot.display(), e.0);
        return Ok(EXIT_IO);
    }
    if !args.sim.quiet {
        eprintln!("wrote {}", plot.display());
    }
    Ok(EXIT_OK)
}

/// No file asked for: the final values on stdout.
fn print_final_values(traj: &Trajectory, cols: &[String]) {
    if let Some(last) = traj.times.last() {
        println!("t = {last}");
        let names = traj.column_names();
        let row = traj.len() - 1;
        for c in cols {
            if let (Some(v), true) = (traj.column(c), names.contains(c)) {
                println!("{c} = {}", v[row]);
            }
        }
    }
}

/// The solver's work on stderr: steps, evaluations, the linear solver and,
/// for explicit methods held back by stiffness, a note.
fn print_stats(opts: &SolverOptions, s: &bg_runtime::Stats, elapsed: std::time::Duration) {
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

/// A failed or interrupted run: say so (the results so far are written);
/// its exit status.
fn report_failure(args: &RunArgs, err: &bg_runtime::SimError) -> u8 {
    let cancelled = err.kind == bg_runtime::SimErrorKind::Cancelled;
    if cancelled {
        let by = signals::received().map_or("Ctrl-C", |(_, name)| name);
        eprintln!("{} by {by}", err.message);
    } else {
        eprintln!("error: simulation failed: {}", err.message);
    }
    if args.sim.output.is_some() {
        eprintln!(
            "note: the results up to t = {} are in the output file",
            err.time
        );
    }
    if cancelled {
        signals::received().map_or(EXIT_INTERRUPTED, |(status, _)| status)
    } else {
        EXIT_SIM
    }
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
