//! `bgc plot`: results files of several runs on shared axes (the paper's
//! figures compare scenarios so).

use std::path::{Path, PathBuf};

use bg_runtime::{PlotLayout, PlotSpec, Series, Trajectory};
use clap::Args;

use crate::pipeline::{self, Failed};
use crate::run::column_unit;
use crate::{EXIT_IO, EXIT_OK, EXIT_USAGE};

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

pub fn cmd_plot(args: &PlotArgs) -> u8 {
    match plot(args) {
        Ok(()) => EXIT_OK,
        Err(Failed(c)) => c,
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map_or_else(|| p.display().to_string(), |s| s.to_string_lossy().into())
}

fn plot(args: &PlotArgs) -> Result<(), Failed> {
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
        Some(m) => Some(pipeline::load(m)?),
        None => None,
    };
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
    pipeline::create_parent_dir(&args.output)?;
    let refs: Vec<(&str, &Trajectory)> = runs.iter().map(|(l, t)| (l.as_str(), t)).collect();
    bg_runtime::plot_runs(&args.output, &refs, &spec).map_err(|e| {
        eprintln!("error: cannot plot to {}: {}", args.output.display(), e.0);
        Failed(EXIT_IO)
    })?;
    eprintln!("wrote {}", args.output.display());
    Ok(())
}
