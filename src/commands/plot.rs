//! `bgc plot`: results files of several runs on shared axes (the paper's
//! figures compare scenarios so).

use std::path::Path;

use bg_runtime::{PlotLayout, PlotSpec, Series, Trajectory};

use crate::args::PlotArgs;
use crate::columns::column_unit;
use crate::output::{create_parent_dir, inputs_of, refuse_overwriting};
use crate::pipeline::{compile, Stage};
use crate::{Failed, EXIT_IO, EXIT_OK, EXIT_USAGE};

fn stem(p: &Path) -> String {
    p.file_stem()
        .map_or_else(|| p.display().to_string(), |s| s.to_string_lossy().into())
}

pub fn run(args: &PlotArgs) -> Result<u8, Failed> {
    if !args.labels.is_empty() && args.labels.len() != args.files.len() {
        eprintln!(
            "error: {} labels for {} files",
            args.labels.len(),
            args.files.len()
        );
        return Err(Failed(EXIT_USAGE));
    }
    let mut runs: Vec<(String, Trajectory)> = Vec::new();
    for (k, f) in args.files.iter().enumerate() {
        let traj = bg_runtime::read_csv(f).map_err(|m| {
            eprintln!("error: {m}");
            Failed(EXIT_IO)
        })?;
        let label = args.labels.get(k).cloned().unwrap_or_else(|| stem(f));
        runs.push((label, traj));
    }
    let vars: Vec<String> = if args.vars.is_empty() {
        let first = &runs[0].1.state_names;
        first
            .iter()
            .filter(|c| Some(c.as_str()) != args.x.as_deref())
            .filter(|c| runs.iter().all(|(_, t)| t.state_names.contains(c)))
            .cloned()
            .collect()
    } else {
        args.vars.clone()
    };
    if vars.is_empty() {
        eprintln!("error: the files have no column in common to plot");
        return Err(Failed(EXIT_USAGE));
    }
    for (label, t) in &runs {
        for v in vars.iter().chain(args.x.iter()) {
            if t.column(v).is_none() {
                eprintln!(
                    "error: `{v}` is not a column of `{label}` (its columns: {})",
                    t.column_names().join(", ")
                );
                return Err(Failed(EXIT_USAGE));
            }
        }
    }
    let model = match &args.model {
        Some(m) => Some(compile(m, &[], Stage::Elaborated)?.model),
        None => None,
    };
    let mut inputs = args.files.clone();
    inputs.extend(model.as_ref().map(inputs_of).unwrap_or_default());
    refuse_overwriting(&inputs, &[("-o", &args.output)])?;
    let unit = |c: &str| model.as_ref().map_or(String::new(), |m| column_unit(m, c));
    let series = vars
        .iter()
        .map(|c| Series::new(c.clone(), unit(c)))
        .collect();
    let title = args.title.clone().unwrap_or_else(|| {
        runs.iter()
            .map(|(l, _)| l.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    });
    let mut spec = PlotSpec::new(title, series);
    spec.layout = if args.overlay {
        PlotLayout::Overlay
    } else {
        PlotLayout::Stacked
    };
    if let Some(x) = &args.x {
        for (_, t) in &mut runs {
            t.times = t.column(x).unwrap_or_default();
        }
        spec.x_name = x.clone();
        spec.time_unit = unit(x);
    }
    create_parent_dir(&args.output)?;
    let refs: Vec<(&str, &Trajectory)> = runs.iter().map(|(l, t)| (l.as_str(), t)).collect();
    bg_runtime::plot_runs(&args.output, &refs, &spec).map_err(|e| {
        eprintln!("error: cannot plot to {}: {}", args.output.display(), e.0);
        Failed(EXIT_IO)
    })?;
    eprintln!("wrote {}", args.output.display());
    Ok(EXIT_OK)
}
