//! `bgc sweep`: run a model over a grid or a random sample of parameter values,
//! in parallel, and write one table with a row per run.

use std::fmt::Write as _;
use std::path::PathBuf;

use rayon::prelude::*;

use bg_causality::CausalModel;
use bg_codegen::EquationSystem;
use bg_lang::ir::FlatModel;
use bg_runtime::SolverOptions;

use crate::args::SweepArgs;
use crate::columns::columns;
use crate::limits::{over, MAX_JOBS};
use crate::output::{inputs_of, refuse_overwriting, write_out};
use crate::pipeline::{Compilation, Stage};
use crate::signals;
use crate::simulation::solver_options;
use crate::{Failed, EXIT_INTERRUPTED, EXIT_IO, EXIT_OK, EXIT_SIM, EXIT_USAGE};

/// A sweep prints no energy balance: its points are compiled without it.
const NO_ENERGY: bg_codegen::eval::Options = bg_codegen::eval::Options { energy: false };

/// A run's metrics (name, value), or why it failed.
type RunOutcome = Result<Vec<(String, f64)>, String>;

/// One swept parameter: its name and the values (grid) or range (sampling).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub values: Vec<f64>,
    pub range: Option<(f64, f64)>,
}

/// Parse `NAME=a..b:n` (n points from a to b), `NAME=v1,v2,...` or `NAME=v`;
/// a grid of more than `max_runs` points is refused before it is made.
pub fn parse_axis(spec: &str, max_runs: u64) -> Result<Axis, String> {
    let (name, rhs) = spec.split_once('=').ok_or_else(|| {
        format!("`--set {spec}` should be NAME=VALUES, e.g. k=1e5..2e5:11 or c=500,2000")
    })?;
    let name = name.trim().to_string();
    let num = |s: &str| -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("`--set {spec}`: `{}` is not a number", s.trim()))
    };
    if let Some((range, n)) = rhs.split_once(':') {
        let (a, b) = range
            .split_once("..")
            .ok_or_else(|| format!("`--set {spec}`: a grid is written a..b:n"))?;
        let (a, b) = (num(a)?, num(b)?);
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`--set {spec}`: `{}` is not a count of points", n.trim()))?;
        if n == 0 {
            return Err(format!("`--set {spec}`: a grid needs at least one point"));
        }
        if n as u64 > max_runs {
            return Err(over(
                &format!("`--set {spec}`: runs"),
                n as f64,
                max_runs,
                "--max-runs",
            ));
        }
        let values = (0..n)
            .map(|i| {
                if n == 1 {
                    a
                } else {
                    a + (b - a) * i as f64 / (n - 1) as f64
                }
            })
            .collect();
        return Ok(Axis {
            name,
            values,
            range: Some((a, b)),
        });
    }
    if let Some((a, b)) = rhs.split_once("..") {
        let (a, b) = (num(a)?, num(b)?);
        return Ok(Axis {
            name,
            values: vec![a, b],
            range: Some((a, b)),
        });
    }
    let values = rhs.split(',').map(num).collect::<Result<Vec<_>, _>>()?;
    Ok(Axis {
        name,
        values,
        range: None,
    })
}

/// A parameter swept twice would have its second values silently override
/// the first: refused, naming both.
fn refuse_repeated_axes(axes: &[Axis]) -> Result<(), String> {
    for (i, a) in axes.iter().enumerate() {
        if let Some(j) = axes[..i].iter().position(|b| b.name == a.name) {
            return Err(format!(
                "`--set {}` is given twice (as set {} and set {}): give each parameter once, with all its values",
                a.name,
                j + 1,
                i + 1
            ));
        }
    }
    Ok(())
}

/// The parameter sets of the sweep: the full grid, or `samples` random draws.
pub fn points(axes: &[Axis], samples: Option<usize>, seed: u64) -> Vec<Vec<f64>> {
    match samples {
        Some(n) => {
            // SplitMix64: small, seeded, reproducible
            let mut s = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut next = move || {
                s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = s;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
            };
            (0..n)
                .map(|_| {
                    axes.iter()
                        .map(|a| match a.range {
                            Some((lo, hi)) => lo + (hi - lo) * next(),
                            None => {
                                a.values[((next() * a.values.len() as f64) as usize)
                                    .min(a.values.len() - 1)]
                            }
                        })
                        .collect()
                })
                .collect()
        }
        None => {
            let mut out = vec![Vec::new()];
            for a in axes {
                let mut next = Vec::with_capacity(out.len() * a.values.len());
                for p in &out {
                    for &v in &a.values {
                        let mut q = p.clone();
                        q.push(v);
                        next.push(q);
                    }
                }
                out = next;
            }
            out
        }
    }
}

/// The files a sweep of `runs` runs writes that exist already: `-o` and
/// the trajectories `--traj-dir/run_NNNN.csv`.
fn sweep_outputs(args: &SweepArgs, runs: usize) -> Vec<(&'static str, PathBuf)> {
    let mut out: Vec<(&str, PathBuf)> = args.run.output.iter().map(|o| ("-o", o.clone())).collect();
    let Some(entries) = args
        .traj_dir
        .as_ref()
        .and_then(|d| std::fs::read_dir(d).ok())
    else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let k = name.to_str().and_then(|n| {
            n.strip_prefix("run_")?
                .strip_suffix(".csv")?
                .parse::<usize>()
                .ok()
        });
        if k.is_some_and(|k| (1..=runs).contains(&k)) {
            out.push(("--traj-dir", e.path()));
        }
    }
    out
}

/// The number of runs (the grid's product, or `--samples`) and of threads
/// against their limits, before anything is allocated.
fn check_sizes(args: &SweepArgs, axes: &[Axis]) -> Result<(), String> {
    if let Some(j) = args.jobs.filter(|&j| j > MAX_JOBS) {
        return Err(format!(
            "`--jobs {j}`: at most {MAX_JOBS} threads (leave it out for one per core)"
        ));
    }
    let runs = match args.samples {
        Some(n) => n as f64,
        None => axes.iter().map(|a| a.values.len() as f64).product(),
    };
    if runs > args.max_runs as f64 {
        let what = match args.samples {
            Some(_) => "runs (--samples)".to_string(),
            None => format!(
                "runs of the grid ({})",
                axes.iter()
                    .map(|a| a.values.len().to_string())
                    .collect::<Vec<_>>()
                    .join(" × ")
            ),
        };
        return Err(over(&what, runs, args.max_runs, "--max-runs"));
    }
    Ok(())
}

pub fn run(args: &SweepArgs) -> Result<u8, Failed> {
    let usage = |m: String| {
        eprintln!("error: {m}");
        Failed(EXIT_USAGE)
    };
    let axes = args
        .run
        .set
        .iter()
        .map(|s| parse_axis(s, args.max_runs))
        .collect::<Result<Vec<_>, _>>()
        .map_err(usage)?;
    if axes.is_empty() {
        return Err(usage(
            "a sweep needs at least one `--set NAME=VALUES`, e.g. `--set k=1e5..2e5:11`".into(),
        ));
    }
    refuse_repeated_axes(&axes).map_err(usage)?;
    if let Some(o) = &args.run.output {
        if o.extension().is_none_or(|e| e != "csv") {
            return Err(usage(format!(
                "`-o {}`: a sweep writes its table as CSV; name a .csv file",
                o.display()
            )));
        }
    }
    check_sizes(args, &axes).map_err(usage)?;
    let pts = points(&axes, args.samples, args.seed);
    // compile once with the first point to validate names and options
    let mut first = Compilation::load(&args.run.file)?;
    for a in &axes {
        if let Err(m) = bg_lang::params::set_param(&mut first.model, &a.name, a.values[0]) {
            return Err(usage(format!("`--set {}`: {m}", a.name)));
        }
    }
    let c = first.until(Stage::Equations)?;
    refuse_overwriting(&inputs_of(&c.model), &sweep_outputs(args, pts.len()))?;
    let sys = c.system();
    let mut opts = solver_options(&args.run, sys).map_err(usage)?;
    // Ctrl-C stops the runs in progress at their next step, skips the rest,
    // and the table is still written (exit 130)
    let interrupted = signals::cancel_flag();
    opts.cancel = Some(interrupted.clone());
    // `--set` on a derived parameter drops its definition, so in the first
    // point's derivation every axis is a base parameter: each point sets its
    // values once on the parameter table and reuses the compiled program
    debug_assert!(axes
        .iter()
        .all(|a| sys.params.iter().any(|p| p.name == a.name && !p.derived)));
    if let Some(dir) = &args.traj_dir {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: cannot create {}: {e}", dir.display());
            return Err(Failed(EXIT_IO));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()
        .map_err(|e| usage(format!("cannot start threads: {e}")))?;
    let sweep = Sweep {
        args,
        axes: &axes,
        model: &c.model,
        causal: c.causal(),
        sys,
        opts: &opts,
    };
    let rows: Vec<(Vec<f64>, RunOutcome)> = pool.install(|| {
        pts.par_iter()
            .enumerate()
            .map(|(k, p)| {
                let r = if interrupted.is_cancelled() {
                    Err("not run: interrupted by Ctrl-C".into())
                } else {
                    sweep.point(k, p)
                };
                (p.clone(), r)
            })
            .collect()
    });
    let (table, failed) = table(&axes, &rows);
    let out = args.run.output.clone();
    write_out(out.as_deref(), &table)?;
    let wrote = out
        .map(|o| format!("; wrote {}", o.display()))
        .unwrap_or_default();
    if interrupted.is_cancelled() {
        eprintln!(
            "interrupted by {}: {} of {} runs finished, the others stopped or not run{wrote}",
            signals::received().map_or("Ctrl-C", |(_, name)| name),
            rows.len() - failed,
            rows.len(),
        );
    } else if !args.run.quiet {
        eprintln!("{} runs, {} failed{wrote}", rows.len(), failed);
    }
    Ok(if interrupted.is_cancelled() {
        signals::received().map_or(EXIT_INTERRUPTED, |(status, _)| status)
    } else if failed > 0 {
        EXIT_SIM
    } else {
        EXIT_OK
    })
}

/// What every point of a sweep shares: the model compiled at the first
/// point, and the options.
struct Sweep<'a> {
    args: &'a SweepArgs,
    axes: &'a [Axis],
    model: &'a FlatModel,
    causal: &'a CausalModel,
    sys: &'a EquationSystem,
    opts: &'a SolverOptions,
}

impl Sweep<'_> {
    /// Simulate point `k` (values `p`, one per axis): its metrics.
    fn point(&self, k: usize, p: &[f64]) -> RunOutcome {
        let compiled = self.program(p)?;
        let result = bg_runtime::simulate(&compiled, self.opts);
        let traj = &result.traj;
        let cols = columns(&self.args.run.vars, &traj.state_names, &traj.output_names)?;
        if let Some(dir) = &self.args.traj_dir {
            let path = dir.join(format!("run_{:04}.csv", k + 1));
            bg_runtime::write_csv(&path, &result.traj, &cols)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
        if let Some(err) = &result.error {
            return Err(err.message.clone());
        }
        let mut metrics = Vec::new();
        for c in &cols {
            if let Some(v) = result.traj.column(c) {
                let last = v.last().copied().unwrap_or(f64::NAN);
                let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let min = v.iter().copied().fold(f64::INFINITY, f64::min);
                metrics.push((format!("{c}_end"), last));
                metrics.push((format!("{c}_min"), min));
                metrics.push((format!("{c}_max"), max));
            }
        }
        Ok(metrics)
    }

    /// The program of a point: the first point's, with this point's values
    /// set once on the parameter table (which re-evaluates the parameters
    /// derived from them) and validated.
    fn program(&self, p: &[f64]) -> Result<bg_codegen::eval::Compiled, String> {
        let mut m = self.model.clone();
        for (a, ax) in self.axes.iter().enumerate() {
            bg_lang::params::set_param(&mut m, &ax.name, p[a])?;
        }
        // the values of this point must not make the model singular either
        // (zero volume, negative mass, ...)
        let bad = bg_codegen::validate::validate(&m, self.causal);
        if let Some(d) = bad.iter().find(|d| d.is_error()) {
            return Err(match &d.help {
                Some(h) => format!("{} ({h})", d.message),
                None => d.message.clone(),
            });
        }
        Ok(bg_codegen::eval::compile_with(
            self.sys,
            &bg_lang::params::values(&m),
            NO_ENERGY,
        ))
    }
}

/// The sweep's table (CSV, a row per run: its values, metrics and status)
/// and the number of failed runs.
fn table(axes: &[Axis], rows: &[(Vec<f64>, RunOutcome)]) -> (String, usize) {
    let metric_names: Vec<String> = rows
        .iter()
        .find_map(|(_, r)| r.as_ref().ok())
        .map(|m| m.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_default();
    let mut table = String::new();
    let mut header: Vec<String> = vec!["run".into()];
    header.extend(axes.iter().map(|a| a.name.clone()));
    header.extend(metric_names.iter().cloned());
    header.push("status".into());
    let _ = writeln!(table, "{}", header.join(","));
    let mut failed = 0;
    for (k, (p, r)) in rows.iter().enumerate() {
        let mut cells: Vec<String> = vec![(k + 1).to_string()];
        cells.extend(p.iter().map(|&v| bg_runtime::output::number(v)));
        match r {
            Ok(m) => {
                cells.extend(m.iter().map(|&(_, v)| bg_runtime::output::number(v)));
                cells.push("ok".into());
            }
            Err(e) => {
                failed += 1;
                cells.extend(metric_names.iter().map(|_| String::new()));
                cells.push(format!("\"failed: {}\"", e.replace('"', "'")));
            }
        }
        let _ = writeln!(table, "{}", cells.join(","));
    }
    (table, failed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_swept_twice_is_refused() {
        let axes = [
            parse_axis("k=1,2", 10).unwrap(),
            parse_axis("c=3", 10).unwrap(),
            parse_axis("k=5", 10).unwrap(),
        ];
        let e = refuse_repeated_axes(&axes).unwrap_err();
        assert!(
            e.contains("`--set k` is given twice (as set 1 and set 3)"),
            "{e}"
        );
        assert!(refuse_repeated_axes(&axes[..2]).is_ok());
    }

    #[test]
    fn grid_axes() {
        let a = parse_axis("k=1e5..2e5:3", 10).unwrap();
        assert_eq!(a.values, vec![1e5, 1.5e5, 2e5]);
        let b = parse_axis("c=500,2000", 10).unwrap();
        assert_eq!(b.values, vec![500.0, 2000.0]);
        let pts = points(&[a, b], None, 1);
        assert_eq!(pts.len(), 6);
        assert_eq!(pts[1], vec![1e5, 2000.0]);
        assert!(parse_axis("k", 10).is_err());
        assert!(parse_axis("k=1..2:x", 10).is_err());
        let e = parse_axis("k=1..2:11", 10).unwrap_err();
        assert!(
            e.contains("11") && e.contains("10") && e.contains("--max-runs"),
            "{e}"
        );
    }

    #[test]
    fn samples_stay_in_range_and_repeat() {
        let a = parse_axis("k=1..2", 10).unwrap();
        let p1 = points(std::slice::from_ref(&a), Some(50), 7);
        let p2 = points(&[a], Some(50), 7);
        assert_eq!(p1, p2);
        assert!(p1.iter().all(|p| (1.0..=2.0).contains(&p[0])));
    }
}
