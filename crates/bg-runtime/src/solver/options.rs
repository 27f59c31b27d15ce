//! What a caller asks of a simulation: the method, tolerances, span and output times, and the
//! cancel flag and progress value shared with other threads; [`validate`] and [`output_grid`] read them.

use crate::model::Model;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// A flag that stops a running simulation at its next step (set it from
/// another thread, e.g. a Ctrl-C handler). Clones share the flag.
#[derive(Clone, Debug, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

impl CancelFlag {
    /// A new, unset flag.
    pub fn new() -> Self {
        CancelFlag::default()
    }
    /// Ask the simulations watching this flag to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Has [`CancelFlag::cancel`] been called?
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

impl PartialEq for CancelFlag {
    /// Two flags are equal when they are the same flag.
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// The time a running simulation has reached, readable from another thread
/// (for a progress display). Clones share the value.
#[derive(Clone, Debug, Default)]
pub struct Progress(Arc<AtomicU64>);

impl Progress {
    /// A new value, at time 0.
    pub fn new() -> Self {
        Progress::default()
    }
    /// Record the time reached (called by the integrator once per step).
    pub fn set(&self, t: f64) {
        self.0.store(t.to_bits(), Ordering::Relaxed);
    }
    /// The time reached so far.
    pub fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
}

impl PartialEq for Progress {
    /// Two progress values are equal when they are the same shared value.
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// Integration method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Method {
    /// Classical Runge–Kutta 4 with fixed step `h` (last step of each segment
    /// shortened to land on the segment end).
    Rk4 {
        /// Step size.
        h: f64,
    },
    /// Dormand–Prince 5(4), adaptive, with dense output.
    Dopri5,
    /// Tsitouras 5(4), adaptive, with dense output: usually fewer steps
    /// than DOPRI5 for the same error.
    Tsit5,
    /// RODAS4 (Hairer–Wanner) Rosenbrock method for stiff problems.
    Rodas,
    /// Variable-order (1–5) BDF in the NDF form of Shampine and Reichelt
    /// (MATLAB's `ode15s`, SciPy's `BDF`), for stiff problems: one or two
    /// rhs and no Jacobian per step on most steps, the iteration matrix
    /// factorised again only when the step or order changes it by more
    /// than 30 %.
    Bdf,
    /// Tsit5 while the problem is not stiff, BDF where it is (LSODA's idea):
    /// Tsit5's stiffness test (Hairer's, on every fourth step), positive
    /// three times in a row, hands over to BDF (with a dense Jacobian only
    /// if `h·ρ ≥ 1` there, and BDF's first step uses that Jacobian),
    /// started from Tsit5's last five points at order 4; BDF hands back
    /// when its step stays below
    /// 0.7 × the step Tsit5 could take stably (3/ρ, ρ the dense Jacobian's
    /// spectral radius; with a banded or sparse Jacobian BDF keeps the
    /// segment). Each segment starts with Tsit5; on a model that is never
    /// stiff this is Tsit5, step for step.
    Auto,
}

impl Method {
    /// Short solver name used in results files.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Tsit5 => "tsit5",
            Method::Rodas => "rodas4",
            Method::Bdf => "bdf",
            Method::Auto => "auto",
        }
    }
}

/// When to record the solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum OutputTimes {
    /// Exactly these times (sorted by the driver; values outside
    /// `[t_start, t_end]` dropped; `t_start` and `t_end` always added).
    Times(Vec<f64>),
    /// `t_start, t_start + dt, …` and `t_end`.
    Every(f64),
    /// Every accepted step end (plus `t_start`).
    Steps,
}

/// Options common to all methods.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Integration method.
    pub method: Method,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance: one value for all states, or one per state.
    pub atol: Vec<f64>,
    /// Initial step size (default: Hairer's automatic choice).
    pub h0: Option<f64>,
    /// Largest step size allowed (default: the segment length).
    pub max_step: Option<f64>,
    /// Limit on the number of accepted + rejected steps.
    pub max_steps: usize,
    /// Start time.
    pub t_start: f64,
    /// End time.
    pub t_end: f64,
    /// Output times.
    pub output: OutputTimes,
    /// Most rows of output the grid may have ([`DEFAULT_MAX_ROWS`]):
    /// checked before anything is allocated ([`SolverOptions::output_rows`]).
    #[serde(default = "default_max_rows")]
    pub max_rows: u64,
    /// Testing aid: if set, `Dopri5`, `Tsit5`, `Rodas` and `Bdf` take
    /// constant steps of this size (last step of a segment shortened) and
    /// never reject on the error estimate (`Bdf` then stays at order 1).
    /// Used to measure orders of convergence.
    pub fixed_step: Option<f64>,
    /// Checked once per step: when set, the simulation stops with
    /// [`SimErrorKind::Cancelled`](super::SimErrorKind::Cancelled), keeping the trajectory computed so far.
    #[serde(skip)]
    pub cancel: Option<CancelFlag>,
    /// Updated once per step with the time reached (a progress display reads it).
    #[serde(skip)]
    pub progress: Option<Progress>,
}

impl SolverOptions {
    /// Defaults: `rtol = 1e-6`, `atol = 1e-9`, 1e6 steps, output every
    /// `(t_end - t_start) / 500`.
    pub fn new(method: Method, t_start: f64, t_end: f64) -> Self {
        SolverOptions {
            method,
            rtol: 1e-6,
            atol: vec![1e-9],
            h0: None,
            max_step: None,
            max_steps: 1_000_000,
            t_start,
            t_end,
            output: OutputTimes::Every((t_end - t_start) / 500.0),
            max_rows: DEFAULT_MAX_ROWS,
            fixed_step: None,
            cancel: None,
            progress: None,
        }
    }

    /// Builder: set tolerances (scalar atol).
    pub fn tol(mut self, rtol: f64, atol: f64) -> Self {
        self.rtol = rtol;
        self.atol = vec![atol];
        self
    }

    /// Builder: set the output times.
    pub fn output(mut self, output: OutputTimes) -> Self {
        self.output = output;
        self
    }

    /// The number of rows the output grid has (start and end included), as
    /// a float since it may exceed any integer type: `None` for
    /// [`OutputTimes::Steps`] (bounded by `max_steps`).
    pub fn output_rows(&self) -> Option<f64> {
        let span = self.t_end - self.t_start;
        match &self.output {
            OutputTimes::Steps => None,
            OutputTimes::Times(ts) => Some(ts.len() as f64 + 2.0),
            OutputTimes::Every(dt) if *dt > 0.0 && dt.is_finite() && span > 0.0 => {
                let r = span / dt;
                let n = r.floor();
                // the last multiple of dt on t_end is t_end's row
                Some(if r - n < 1e-9 { n + 1.0 } else { n + 2.0 })
            }
            OutputTimes::Every(_) => Some(2.0),
        }
    }
}

/// The default of [`SolverOptions::max_rows`]: ten million rows (80 MB
/// a column).
pub const DEFAULT_MAX_ROWS: u64 = 10_000_000;

fn default_max_rows() -> u64 {
    DEFAULT_MAX_ROWS
}

pub(super) fn output_grid(opts: &SolverOptions) -> Option<Vec<f64>> {
    let (a, b) = (opts.t_start, opts.t_end);
    let mut v = match &opts.output {
        OutputTimes::Steps => return None,
        OutputTimes::Times(ts) => ts
            .iter()
            .copied()
            .filter(|&t| t > a && t < b && t.is_finite())
            .collect::<Vec<f64>>(),
        OutputTimes::Every(dt) => {
            let mut v = Vec::new();
            if *dt > 0.0 && dt.is_finite() {
                let n = ((b - a) / dt).floor() as usize;
                for k in 1..=n {
                    let t = a + k as f64 * dt;
                    if t < b - 1e-9 * dt {
                        v.push(t);
                    }
                }
            }
            v
        }
    };
    // `v` holds times strictly inside (a, b): usually already sorted
    if !v.windows(2).all(|w| w[0] < w[1]) {
        v.sort_by(|x, y| x.total_cmp(y));
        v.dedup();
    }
    v.insert(0, a);
    v.push(b);
    Some(v)
}

pub(super) fn validate<M: Model + ?Sized>(
    model: &M,
    opts: &SolverOptions,
) -> Result<Vec<f64>, String> {
    let n = model.n_states();
    if !(opts.t_start.is_finite() && opts.t_end.is_finite() && opts.t_end > opts.t_start) {
        return Err(format!(
            "need finite t_start < t_end, got [{}, {}]",
            opts.t_start, opts.t_end
        ));
    }
    if !(opts.rtol > 0.0 && opts.rtol.is_finite()) {
        return Err(format!("rtol must be positive, got {}", opts.rtol));
    }
    let atol = match opts.atol.len() {
        1 => vec![opts.atol[0]; n],
        l if l == n => opts.atol.clone(),
        l => {
            return Err(format!(
                "atol has {l} entries; give 1 or one per state ({n})"
            ))
        }
    };
    if atol.iter().any(|a| !(*a >= 0.0 && a.is_finite())) {
        return Err("atol entries must be finite and >= 0".into());
    }
    let check_h = |name: &str, h: Option<f64>| -> Result<(), String> {
        match h {
            Some(h) if !(h > 0.0 && h.is_finite()) => {
                Err(format!("{name} must be positive, got {h}"))
            }
            _ => Ok(()),
        }
    };
    if let Some(rows) = opts.output_rows().filter(|&r| r > opts.max_rows as f64) {
        return Err(format!(
            "the output grid has {rows:.0} rows, more than the limit of {} (max_rows)",
            opts.max_rows
        ));
    }
    check_h("h0", opts.h0)?;
    check_h("max_step", opts.max_step)?;
    check_h("fixed_step", opts.fixed_step)?;
    if let Method::Rk4 { h } = opts.method {
        check_h("Rk4 h", Some(h))?;
    }
    Ok(atol)
}
