//! Results files: CSV and JSON, written atomically.
//!
//! Both writers take a [`Trajectory`] and a column selection (names of
//! states or outputs; an empty selection means every state and output). The
//! time column `t` always comes first. Files are written to a temporary file
//! in the destination folder, flushed and fsync'ed, then renamed over the
//! destination, so a reader never sees a half-written file ([`write_atomic`];
//! symlinks, hard links and special files: [`crate::write`]).

use crate::solver::{SimError, SimResult, SolverOptions, Stats, Trajectory};
use serde::Serialize;
use std::fs;
use std::io;
use std::path::Path;

/// Run metadata recorded in the JSON file besides the data.
#[derive(Clone, Copy, Debug)]
pub struct RunInfo<'a> {
    /// Model name.
    pub model: &'a str,
    /// Parameter values used for the run, as given by the caller.
    pub parameters: &'a [(String, f64)],
    /// Solver options used for the run.
    pub options: &'a SolverOptions,
}

/// Resolve a column selection into `(name, values)` pairs, `t` excluded.
fn select(traj: &Trajectory, columns: &[String]) -> io::Result<Vec<(String, Vec<f64>)>> {
    let names: Vec<String> = if columns.is_empty() {
        traj.state_names
            .iter()
            .chain(traj.output_names.iter())
            .cloned()
            .collect()
    } else {
        columns
            .iter()
            .filter(|c| c.as_str() != "t")
            .cloned()
            .collect()
    };
    names
        .into_iter()
        .map(|name| match traj.column(&name) {
            Some(v) => Ok((name, v)),
            None => Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "unknown column `{name}` (known: {})",
                    traj.column_names().join(", ")
                ),
            )),
        })
        .collect()
}

pub use crate::write::write_atomic;

/// `v` in the shortest text that reads back to the same `f64`, with an
/// exponent where that is shorter: `2.27e-270`, `1e22`, `0.026`, `-1.5`.
/// (`f64`'s `Display` never uses one, and wrote 2.27e-270 with some 270
/// zeros.)
pub fn number(v: f64) -> String {
    let plain = v.to_string();
    let exponent = format!("{v:e}");
    if exponent.len() < plain.len() {
        exponent
    } else {
        plain
    }
}

/// CSV text: header `t,<name>,...`, one row per output time, numbers in
/// shortest round-trip form ([`number`]).
pub fn csv_string(traj: &Trajectory, columns: &[String]) -> io::Result<String> {
    let cols = select(traj, columns)?;
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["t".to_string()];
    header.extend(cols.iter().map(|(n, _)| n.clone()));
    w.write_record(&header)?;
    let mut row = Vec::with_capacity(cols.len() + 1);
    for (k, t) in traj.times.iter().enumerate() {
        row.clear();
        row.push(number(*t));
        row.extend(cols.iter().map(|(_, v)| number(v[k])));
        w.write_record(&row)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| io::Error::other(e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| io::Error::other(e.to_string()))
}

/// Read a CSV results file as written by [`write_csv`] (header `t,...`;
/// any first column name is taken as the time axis): every other column
/// becomes a state column of the returned [`Trajectory`]. Errors name the
/// file, the line and the column.
pub fn read_csv(path: &Path) -> Result<Trajectory, String> {
    let text = read_bounded(path, MAX_CSV_BYTES).map_err(|e| format!("{}: {e}", path.display()))?;
    csv_from_str(&text).map_err(|m| format!("{}:{m}", path.display()))
}

/// The largest results file [`read_csv`] reads: 1 GiB.
pub const MAX_CSV_BYTES: u64 = 1 << 30;

/// A text file of at most `limit` bytes: a regular file or a FIFO (read
/// once), not a folder or a device such as `/dev/zero`.
fn read_bounded(path: &Path, limit: u64) -> io::Result<String> {
    use std::io::Read;
    let meta = fs::metadata(path)?;
    let other = |m: String| io::Error::new(io::ErrorKind::InvalidInput, m);
    if meta.is_dir() {
        return Err(other("it is a folder, not a file".into()));
    }
    #[cfg(unix)]
    let fifo = std::os::unix::fs::FileTypeExt::is_fifo(&meta.file_type());
    #[cfg(not(unix))]
    let fifo = false;
    if !meta.is_file() && !fifo {
        return Err(other("not a regular file (a device?)".into()));
    }
    let too_big = || other(format!("more than the limit of {} MiB", limit >> 20));
    if meta.len() > limit {
        return Err(too_big());
    }
    let mut text = String::new();
    fs::File::open(path)?
        .take(limit + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(text)
}

/// [`read_csv`] of text in memory; errors start with `LINE: `.
pub fn csv_from_str(text: &str) -> Result<Trajectory, String> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(text.as_bytes());
    let header = r.headers().map_err(|e| format!("1: {e}"))?.clone();
    if header.is_empty() || header.iter().all(str::is_empty) {
        return Err("1: no header line".into());
    }
    let names: Vec<String> = header.iter().map(|h| h.trim().to_string()).collect();
    let mut traj = Trajectory {
        state_names: names[1..].to_vec(),
        ..Default::default()
    };
    for (k, rec) in r.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| format!("{line}: {e}"))?;
        if rec.len() != names.len() {
            return Err(format!(
                "{line}: {} fields, the header has {}",
                rec.len(),
                names.len()
            ));
        }
        let mut row = Vec::with_capacity(names.len());
        for (j, f) in rec.iter().enumerate() {
            let v: f64 = f
                .trim()
                .parse()
                .map_err(|_| format!("{line}: column `{}`: `{f}` is not a number", names[j]))?;
            row.push(v);
        }
        traj.times.push(row[0]);
        traj.states.push(&row[1..]);
        traj.outputs.push(&[]);
    }
    Ok(traj)
}

/// Write the selected columns of `traj` as CSV to `path` (atomically).
pub fn write_csv(path: &Path, traj: &Trajectory, columns: &[String]) -> io::Result<()> {
    write_atomic(path, csv_string(traj, columns)?.as_bytes())
}

#[derive(Serialize)]
struct JsonDoc<'a> {
    model: &'a str,
    parameters: Vec<JsonParam<'a>>,
    solver: &'a str,
    options: &'a SolverOptions,
    stats: &'a Stats,
    error: Option<&'a SimError>,
    columns: Vec<JsonColumn>,
}

#[derive(Serialize)]
struct JsonParam<'a> {
    name: &'a str,
    value: f64,
}

#[derive(Serialize)]
struct JsonColumn {
    name: String,
    values: Vec<f64>,
}

/// JSON text: `{model, parameters: [{name, value}], solver, options, stats,
/// error (null or {time, step, kind, message}), columns: [{name, values}]}`
/// with `t` as the first column. Non-finite numbers become `null`.
pub fn json_string(
    result: &SimResult,
    info: &RunInfo<'_>,
    columns: &[String],
) -> io::Result<String> {
    let cols = select(&result.traj, columns)?;
    let mut columns = vec![JsonColumn {
        name: "t".into(),
        values: result.traj.times.clone(),
    }];
    columns.extend(
        cols.into_iter()
            .map(|(name, values)| JsonColumn { name, values }),
    );
    let doc = JsonDoc {
        model: info.model,
        parameters: info
            .parameters
            .iter()
            .map(|(n, v)| JsonParam { name: n, value: *v })
            .collect(),
        solver: info.options.method.name(),
        options: info.options,
        stats: &result.stats,
        error: result.error.as_ref(),
        columns,
    };
    serde_json::to_string_pretty(&doc).map_err(|e| io::Error::other(e.to_string()))
}

/// Write run metadata, statistics, error and the selected columns as JSON
/// to `path` (atomically).
pub fn write_json(
    path: &Path,
    result: &SimResult,
    info: &RunInfo<'_>,
    columns: &[String],
) -> io::Result<()> {
    write_atomic(path, json_string(result, info, columns)?.as_bytes())
}

#[cfg(test)]
mod read_tests {
    use super::*;

    #[test]
    fn csv_round_trips_and_errors_name_the_line() {
        let traj = Trajectory {
            times: vec![0.0, 0.5],
            states: vec![vec![1.0, -2.5e-7], vec![f64::NAN, 3.0]].into(),
            outputs: vec![vec![], vec![]].into(),
            state_names: vec!["x".into(), "v".into()],
            output_names: vec![],
        };
        let text = csv_string(&traj, &[]).unwrap();
        let back = csv_from_str(&text).unwrap();
        assert_eq!(back.state_names, traj.state_names);
        assert_eq!(back.times, traj.times);
        assert_eq!(back.states[0], traj.states[0]);
        assert!(back.states[1][0].is_nan());
        let e = csv_from_str("t,x\n0,1\n0.1,oops\n").unwrap_err();
        assert_eq!(e, "3: column `x`: `oops` is not a number");
        assert!(csv_from_str("t,x\n0,1,2\n").unwrap_err().starts_with("2: "));
    }
}

#[cfg(test)]
mod number_tests {
    use super::number;

    #[test]
    fn numbers_are_shortest_and_read_back() {
        for (v, text) in [
            (2.27e-270, "2.27e-270"),
            (1e22, "1e22"),
            (0.026, "0.026"),
            (-1.5, "-1.5"),
            (0.0, "0"),
            (123456.0, "123456"),
            (1e-7, "1e-7"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(number(v), text);
            let back: f64 = text.parse().unwrap();
            assert!(back == v || (v.is_nan() && back.is_nan()), "{text}");
        }
    }
}
