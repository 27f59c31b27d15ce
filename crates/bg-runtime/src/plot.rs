//! Plots of chosen variables against time, as PNG or SVG.
//!
//! Uses `plotters` with its pure-Rust bitmap and SVG backends and the
//! embedded DejaVu Sans font (`assets/DejaVuSans.ttf`, registered through
//! `ab_glyph`), so no system font or graphics library is needed.

use crate::solver::Trajectory;
use crate::write::Staged;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::fmt;
use std::path::Path;
use std::sync::OnceLock;

static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError("embedded font could not be loaded".into()))
    }
}

/// One plotted variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Column name in the trajectory (state or output).
    pub name: String,
    /// Unit shown on the axis, e.g. `"Pa"` (may be empty).
    pub unit: String,
}

impl Series {
    /// A series from a column name and its unit.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Series {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// How several series share the picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlotLayout {
    /// All series in one chart with a common y axis.
    Overlay,
    /// One chart per series, stacked vertically, sharing the time axis.
    Stacked,
    /// `Stacked` when the series have more than one unit, else `Overlay`.
    Auto,
}

/// Image format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlotFormat {
    /// Raster PNG.
    Png,
    /// Vector SVG.
    Svg,
}

impl PlotFormat {
    /// From a file extension (`png` / `svg`, case-insensitive).
    pub fn from_path(path: &Path) -> Option<PlotFormat> {
        let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(PlotFormat::Png),
            "svg" => Some(PlotFormat::Svg),
            _ => None,
        }
    }
}

/// What to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSpec {
    /// Title above the (first) chart.
    pub title: String,
    /// Unit of time for the x axis label, e.g. `"s"`.
    pub time_unit: String,
    /// Name of the horizontal axis (default `t`); set it when the
    /// trajectory's times hold another variable (characteristics, phase plots).
    pub x_name: String,
    /// Variables to draw.
    pub series: Vec<Series>,
    /// Layout.
    pub layout: PlotLayout,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels (for `Stacked`: of the whole image).
    pub height: u32,
}

impl PlotSpec {
    /// 1024×640 (stacked: at least 220 px per panel), `Auto` layout, time in s.
    pub fn new(title: impl Into<String>, series: Vec<Series>) -> Self {
        PlotSpec {
            title: title.into(),
            time_unit: "s".into(),
            x_name: "t".into(),
            series,
            layout: PlotLayout::Auto,
            width: 1024,
            height: 640,
        }
    }
}

/// A plot could not be produced.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotError(pub String);

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

/// Any error of plotters, the PNG encoder or the file system, as a [`PlotError`].
fn plot_error<E: fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// Draw the series of `spec` from `traj` into `path`; the format follows
/// the extension (`.png` or `.svg`). The file is written to a temporary
/// name in the same folder and renamed into place.
pub fn plot(path: &Path, traj: &Trajectory, spec: &PlotSpec) -> Result<(), PlotError> {
    plot_runs(path, &[("", traj)], spec)
}

/// Draw the series of `spec` for several runs on shared axes (the paper's
/// figures compare scenarios so): every run must have every series; a run's
/// curves keep one colour across panels, and the legend names the run
/// (`label`, or the series name when the label is empty and there is one
/// run). Otherwise as [`plot`].
pub fn plot_runs(
    path: &Path,
    runs: &[(&str, &Trajectory)],
    spec: &PlotSpec,
) -> Result<(), PlotError> {
    let format = PlotFormat::from_path(path).ok_or_else(|| {
        PlotError(format!(
            "`{}`: extension must be .png or .svg",
            path.display()
        ))
    })?;
    ensure_font()?;
    if spec.series.is_empty() {
        return Err(PlotError("no series to plot".into()));
    }
    if runs.is_empty() || runs.iter().all(|(_, t)| t.is_empty()) {
        return Err(PlotError("empty trajectory".into()));
    }
    // data[run][series]
    let mut data = Vec::with_capacity(runs.len());
    for (label, traj) in runs {
        let mut cols = Vec::with_capacity(spec.series.len());
        for s in &spec.series {
            let v = traj.column(&s.name).ok_or_else(|| {
                let which = if label.is_empty() {
                    String::new()
                } else {
                    format!(" in `{label}`")
                };
                PlotError(format!(
                    "unknown column `{}`{which} (known: {})",
                    s.name,
                    traj.column_names().join(", ")
                ))
            })?;
            cols.push(v);
        }
        data.push(cols);
    }
    let mut units: Vec<&str> = spec.series.iter().map(|s| s.unit.as_str()).collect();
    units.sort_unstable();
    units.dedup();
    let stacked = match spec.layout {
        PlotLayout::Stacked => spec.series.len() > 1,
        PlotLayout::Overlay => false,
        PlotLayout::Auto => units.len() > 1 || (runs.len() > 1 && spec.series.len() > 1),
    };
    let (w, h) = (spec.width.max(200), spec.height.max(150));
    let h = if stacked {
        h.max(220 * spec.series.len() as u32)
    } else {
        h
    };
    let ext = match format {
        PlotFormat::Png => "png",
        PlotFormat::Svg => "svg",
    };
    let staged = Staged::new(path, ext).map_err(plot_error)?;
    let tmp = staged.path().to_path_buf();
    let res = match format {
        PlotFormat::Png => {
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            let drawn = {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                draw(root, runs, spec, &data, stacked)
            };
            drawn.and_then(|()| write_png(&tmp, w, h, &rgb))
        }
        PlotFormat::Svg => {
            let root = SVGBackend::new(&tmp, (w, h)).into_drawing_area();
            draw(root, runs, spec, &data, stacked)
        }
    };
    // dropped on an error, the staged file removes the temporary file
    res?;
    staged.commit().map_err(plot_error)
}

/// Encode an RGB buffer as PNG into `path`.
fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<(), PlotError> {
    let file = std::fs::File::create(path).map_err(plot_error)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    enc.set_compression(png::Compression::Best);
    let mut writer = enc.write_header().map_err(plot_error)?;
    writer.write_image_data(rgb).map_err(plot_error)?;
    writer.finish().map_err(plot_error)
}

fn range(values: &[&[f64]]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values.iter().flat_map(|s| s.iter()) {
        if v.is_finite() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else if lo != 0.0 {
        0.1 * lo.abs()
    } else {
        1.0
    };
    (lo - pad, hi + pad)
}

fn axis_label(name: Option<&str>, unit: &str) -> String {
    match (name, unit.is_empty()) {
        (Some(n), false) => format!("{n} [{unit}]"),
        (Some(n), true) => n.to_string(),
        (None, false) => format!("[{unit}]"),
        (None, true) => String::new(),
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    runs: &[(&str, &Trajectory)],
    spec: &PlotSpec,
    data: &[Vec<Vec<f64>>],
    stacked: bool,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_error)?;
    // the horizontal range from the data (times, or another column with --x)
    let (t0, t1) = runs
        .iter()
        .flat_map(|(_, tr)| tr.times.iter())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let (t0, t1) = if t0.is_finite() { (t0, t1) } else { (0.0, 1.0) };
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let x_label = axis_label(Some(&spec.x_name), &spec.time_unit);
    let panels: Vec<Vec<usize>> = if stacked {
        (0..spec.series.len()).map(|i| vec![i]).collect()
    } else {
        vec![(0..spec.series.len()).collect()]
    };
    let many = runs.len() > 1;
    let areas = root.split_evenly((panels.len(), 1));
    for (p, (area, members)) in areas.iter().zip(panels.iter()).enumerate() {
        let cols: Vec<&[f64]> = data
            .iter()
            .flat_map(|run| members.iter().map(move |&i| run[i].as_slice()))
            .collect();
        let (y0, y1) = range(&cols);
        let mut builder = ChartBuilder::on(area);
        builder
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(90);
        if p == 0 && !spec.title.is_empty() {
            builder.caption(&spec.title, (FONT, 24));
        }
        let mut chart = builder
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(plot_error)?;
        let y_label = if members.len() == 1 {
            let s = &spec.series[members[0]];
            axis_label(Some(&s.name), &s.unit)
        } else {
            let mut units: Vec<&str> = members
                .iter()
                .map(|&i| spec.series[i].unit.as_str())
                .collect();
            units.dedup();
            axis_label(None, &units.join(", "))
        };
        chart
            .configure_mesh()
            .x_desc(x_label.as_str())
            .y_desc(y_label.as_str())
            .y_label_formatter(&|v: &f64| tick_label(snap(*v, y1 - y0)))
            .x_label_formatter(&|v: &f64| tick_label(snap(*v, t1 - t0)))
            .y_labels(6)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_error)?;
        for (r, (label, traj)) in runs.iter().enumerate() {
            for &i in members {
                let color = pick_color(if many { r } else { i });
                let pts: Vec<(f64, f64)> = traj
                    .times
                    .iter()
                    .zip(data[r][i].iter())
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (*a, *b))
                    .collect();
                let name = &spec.series[i].name;
                let legend = match (label.is_empty(), members.len() > 1) {
                    (true, _) => name.clone(),
                    (false, true) => format!("{name} ({label})"),
                    (false, false) => (*label).to_string(),
                };
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(plot_error)?
                    .label(legend)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 16))
            .draw()
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)?;
    Ok(())
}

/// Ten colours that stay apart on white (the Tableau 10 palette), cycled.
fn pick_color(i: usize) -> RGBAColor {
    const C: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = C[i % C.len()];
    RGBColor(r, g, b).to_rgba()
}

/// Round tick values that are zero up to rounding (1.4e-17 on a ±0.1 axis).
fn snap(v: f64, span: f64) -> f64 {
    if v.abs() <= 1e-9 * span.abs() {
        0.0
    } else {
        v
    }
}

/// A compact tick label: plain for moderate magnitudes, scientific otherwise
/// (1.75e7 rather than 17500000.0).
fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        let s = format!("{v:.3e}");
        // 1.750e7 -> 1.75e7
        match s.split_once('e') {
            Some((m, e)) => {
                let m = m.trim_end_matches('0').trim_end_matches('.');
                format!("{m}e{e}")
            }
            None => s,
        }
    }
}

#[cfg(test)]
mod tick_tests {
    #[test]
    fn tick_labels_are_compact() {
        assert_eq!(super::tick_label(17500000.0), "1.75e7");
        assert_eq!(super::tick_label(0.05), "0.05");
        assert_eq!(super::tick_label(0.0005), "5e-4");
        assert_eq!(super::tick_label(0.0), "0");
        assert_eq!(super::tick_label(250.0), "250");
    }
}
