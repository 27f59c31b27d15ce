//! The driver: [`simulate`] and its variants split the span at the model's discontinuities and run the
//! chosen method step by step, accepting, rejecting, sampling and switching.

use super::auto::Switching;
use super::bdf::Bdf;
use super::options::{output_grid, validate};
use super::sink::{Callback, Recorder, Sink};
use super::step_size::{initial_step_order, StepControl};
use super::work::{Attempt, Step, Work};
use super::{
    CancelFlag, Method, Rows, SimError, SimErrorKind, SimResult, SolverOptions, Stats, Trajectory,
    STIFF_TEST_EVERY,
};
use crate::model::{Model, RhsError};

/// Relative step-size floor: `h < UNDERFLOW·|t|` is an underflow.
const UNDERFLOW: f64 = 1e-14;

/// Why the last attempt was rejected.
#[derive(Clone, Debug)]
enum Reject {
    Error,
    Recoverable(String),
    NonFinite(Vec<usize>),
    Singular,
    NotConverged,
}

/// The largest double below `x` (finite `x`).
fn next_below(x: f64) -> f64 {
    if x == 0.0 {
        -f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() - 1)
    } else {
        f64::from_bits(x.to_bits() + 1)
    }
}

/// Integrate `model` from its initial state over `[opts.t_start, opts.t_end]`.
///
/// Never panics on model failures: the returned [`SimResult`] carries the
/// trajectory computed so far and, on failure, a [`SimError`].
pub fn simulate<M: Model + ?Sized>(model: &M, opts: &SolverOptions) -> SimResult {
    let n = model.n_states();
    let mut y = vec![0.0; n];
    model.initial_state(&mut y);
    simulate_from(model, &y, opts)
}

/// Like [`simulate`] but starting from the state `y0` instead of
/// [`Model::initial_state`](crate::Model::initial_state).
pub fn simulate_from<M: Model + ?Sized>(model: &M, y0: &[f64], opts: &SolverOptions) -> SimResult {
    let output_names = model.output_names();
    let n_out = output_names.len();
    let mut rec = Recorder {
        model,
        traj: Trajectory {
            state_names: model.state_names(),
            output_names,
            states: Rows::new(model.n_states()),
            outputs: Rows::new(n_out),
            ..Default::default()
        },
        n_out,
        out_buf: vec![0.0; n_out],
    };
    let (stats, error) = drive(model, y0, opts, &mut rec);
    SimResult {
        traj: rec.traj,
        stats,
        error,
    }
}

/// Like [`simulate_from`], but hands each sample `(t, y)` to `on_sample`
/// instead of building a [`Trajectory`], and does not evaluate the model's
/// outputs. The samples are those [`simulate_from`] would record, in the
/// same order and with the same values (on failure, the last accepted
/// state too). For streaming results, or storing them in one's own layout.
pub fn simulate_with<M, F>(
    model: &M,
    y0: &[f64],
    opts: &SolverOptions,
    on_sample: F,
) -> (Stats, Option<SimError>)
where
    M: Model + ?Sized,
    F: FnMut(f64, &[f64]),
{
    let mut sink = Callback {
        f: on_sample,
        last: None,
    };
    drive(model, y0, opts, &mut sink)
}

/// A failed simulation: its kind and message (time and step come from the driver).
type Failure = (SimErrorKind, String);

/// What the driver makes of one attempt.
enum Outcome {
    /// Finished, with its scaled error norm: the error test decides.
    Done(f64),
    /// Failed before the error test: half the step and try again.
    Rejected(Reject),
    /// The model reported a fatal error: stop.
    Fatal(String),
}

impl Outcome {
    /// Classify an attempt; a non-finite result names the states whose
    /// derivative went bad, when known (`bad_f`, emptied).
    #[inline]
    fn of(res: Result<Attempt, RhsError>, bad_f: &mut Vec<usize>) -> Outcome {
        match res {
            Err(RhsError::Fatal(m)) => Outcome::Fatal(m),
            Err(RhsError::Recoverable(m)) => Outcome::Rejected(Reject::Recoverable(m)),
            Ok(Attempt::NonFinite(idx)) => {
                let idx = if bad_f.is_empty() {
                    idx
                } else {
                    std::mem::take(bad_f)
                };
                Outcome::Rejected(Reject::NonFinite(idx))
            }
            Ok(Attempt::Singular) => Outcome::Rejected(Reject::Singular),
            Ok(Attempt::NotConverged) => Outcome::Rejected(Reject::NotConverged),
            Ok(Attempt::Done(e)) => Outcome::Done(e),
        }
    }
}

/// The driver's result for a failure at `time` with step `step`.
fn failure(
    stats: Stats,
    time: f64,
    step: f64,
    (kind, message): Failure,
) -> (Stats, Option<SimError>) {
    (
        stats,
        Some(SimError {
            time,
            step,
            kind,
            message,
        }),
    )
}

/// Invalid options, before any step.
fn invalid_options(opts: &SolverOptions, m: String) -> (Stats, Option<SimError>) {
    let message = format!("invalid solver options: {m}");
    let kind = SimErrorKind::InvalidOptions(m);
    failure(Stats::default(), opts.t_start, 0.0, (kind, message))
}

/// The segment ends: the model's discontinuities inside `(t0, tend)`, sorted, then `tend`.
fn segment_ends<M: Model + ?Sized>(model: &M, t0: f64, tend: f64) -> Vec<f64> {
    let mut breaks: Vec<f64> = model
        .discontinuities()
        .into_iter()
        .filter(|&d| d > t0 && d < tend && d.is_finite())
        .collect();
    breaks.sort_by(|a, b| a.total_cmp(b));
    breaks.dedup();
    breaks.push(tend);
    breaks
}

/// Cancelled, or out of steps, before the next attempt.
#[inline]
fn check_limits(opts: &SolverOptions, attempts: usize, t: f64, h: f64) -> Option<Failure> {
    if let Some(p) = &opts.progress {
        p.set(t);
    }
    if opts.cancel.as_ref().is_some_and(CancelFlag::is_cancelled) {
        return Some((
            SimErrorKind::Cancelled,
            format!("interrupted at t = {t:e} (step h = {h:e})"),
        ));
    }
    if attempts >= opts.max_steps {
        return Some((
            SimErrorKind::TooManySteps,
            format!(
                "too many steps ({}) at t = {t:e}, step h = {h:e}",
                opts.max_steps
            ),
        ));
    }
    None
}

impl<M: Model + ?Sized> Work<'_, M> {
    /// A segment starts at `(t, y)`: `f0 = f(t, y)` anew, and the cap on
    /// the rhs's time set just below `seg_end` when it is a discontinuity.
    fn start_segment(
        &mut self,
        t: f64,
        y: &[f64],
        f0: &mut [f64],
        seg_end: f64,
        tend: f64,
    ) -> Result<(), Failure> {
        self.t_cap = f64::INFINITY;
        self.bad_f.clear();
        match self.eval(t, y, f0) {
            Ok(()) => {}
            Err(RhsError::Fatal(m)) => {
                return Err((
                    SimErrorKind::RhsFatal(m.clone()),
                    format!("fatal model error at t = {t:e} (segment start): {m}"),
                ))
            }
            Err(RhsError::Recoverable(m)) => {
                return Err((
                    SimErrorKind::RhsFatal(m.clone()),
                    format!(
                        "model error at t = {t:e} (segment start), no smaller step possible: {m}"
                    ),
                ))
            }
        }
        let bad = self.non_finite(f0, f0);
        if !bad.is_empty() {
            let names = self.state_names(&bad);
            return Err((
                SimErrorKind::NonFinite {
                    states: names.clone(),
                },
                format!(
                    "non-finite derivative at t = {t:e} (segment start) of state(s) {}",
                    names.join(", ")
                ),
            ));
        }
        // stages of the segment's last step see the left limit of the inputs
        self.t_cap = if seg_end < tend {
            next_below(seg_end)
        } else {
            f64::INFINITY
        };
        Ok(())
    }

    /// The step size fell below its floor at `(t, y)` with the step `h`:
    /// the failure, named after why the last attempt was rejected (the
    /// error test: the states that change fastest in `ynew`).
    #[cold]
    fn underflow(
        &self,
        reason: Option<Reject>,
        t: f64,
        h: f64,
        y: &[f64],
        ynew: &[f64],
    ) -> Failure {
        let hs = format!("{h:e}");
        match reason {
            Some(Reject::NonFinite(idx)) => {
                let names = self.state_names(&idx);
                (
                    SimErrorKind::NonFinite {
                        states: names.clone(),
                    },
                    format!(
                        "non-finite values in state(s) {} at t = {t:e}: step reduced to h = {hs} without success",
                        names.join(", ")
                    ),
                )
            }
            Some(Reject::Recoverable(m)) => (
                SimErrorKind::StepUnderflow,
                format!("step size underflow at t = {t:e}, h = {hs}: model keeps failing: {m}"),
            ),
            Some(Reject::Singular) => (
                SimErrorKind::StepUnderflow,
                format!("step size underflow at t = {t:e}, h = {hs}: singular iteration matrix"),
            ),
            Some(Reject::NotConverged) => (
                SimErrorKind::StepUnderflow,
                format!(
                    "step size underflow at t = {t:e}, h = {hs}: Newton's iteration does not converge, even with a fresh Jacobian"
                ),
            ),
            _ => {
                // name the states that change fastest in the failing
                // attempt (where the error test fails)
                let mut idx: Vec<(f64, usize)> = (0..self.n)
                    .map(|i| {
                        let d = (ynew[i] - y[i]).abs() / self.sk(i, y[i], y[i]);
                        (if d.is_nan() { f64::INFINITY } else { d }, i)
                    })
                    .collect();
                idx.sort_by(|a, b| b.0.total_cmp(&a.0));
                let names = self.state_names(&idx.iter().take(3).map(|&(_, i)| i).collect::<Vec<_>>());
                let which = if names.is_empty() {
                    String::new()
                } else {
                    format!(" (fastest-changing state(s): {})", names.join(", "))
                };
                (
                    SimErrorKind::StepUnderflow,
                    format!(
                        "step size underflow at t = {t:e}, h = {hs}: error test keeps failing{which}; the solution may blow up, jump, or the equations become singular here"
                    ),
                )
            }
        }
    }
}

/// The output times inside the accepted step `(t, y) → (t_new, ynew)` of
/// size `h`, from `grid[*next_out]` on, recorded by the method's dense
/// output (or `ynew` itself at `t_new`); on an output error, it and the
/// time it was evaluated at.
#[allow(clippy::too_many_arguments)]
#[inline]
fn record_step<M: Model + ?Sized, S: Sink>(
    wk: &Work<'_, M>,
    bdf: &Bdf,
    rec: &mut S,
    method: &Method,
    grid: &[f64],
    next_out: &mut usize,
    (t, t_new, h): (f64, f64, f64),
    (y, f0, ynew, fnew): (&[f64], &[f64], &[f64], &[f64]),
    yout: &mut [f64],
) -> Result<(), (RhsError, f64)> {
    while *next_out < grid.len() && grid[*next_out] <= t_new {
        let to = grid[*next_out];
        let r = if to == t_new {
            rec.record(to, ynew)
        } else {
            let theta = (to - t) / h;
            if *method == Method::Tsit5 {
                wk.tsit5_dense(theta, h, y, f0, fnew, yout);
            } else if *method == Method::Bdf {
                bdf.dense(to, t_new, h, yout);
            } else {
                wk.dense(method, theta, yout);
            }
            rec.record(to, yout)
        };
        r.map_err(|e| (e, to))?;
        *next_out += 1;
    }
    Ok(())
}

/// The driver behind [`simulate_from`] and [`simulate_with`]: per segment
/// between discontinuities, a restart, then attempts until its end, each
/// rejected (error test or failure: a smaller step) or accepted (samples,
/// stiffness statistics, `auto`'s switch, the next step size).
fn drive<M: Model + ?Sized, S: Sink>(
    model: &M,
    y0: &[f64],
    opts: &SolverOptions,
    rec: &mut S,
) -> (Stats, Option<SimError>) {
    let n = model.n_states();
    let atol = match validate(model, opts) {
        Ok(a) => a,
        Err(m) => return invalid_options(opts, m),
    };
    if y0.len() != n {
        let m = format!(
            "initial state has {} entries, model has {n} states",
            y0.len()
        );
        let kind = SimErrorKind::InvalidOptions(m.clone());
        return failure(Stats::default(), opts.t_start, 0.0, (kind, m));
    }
    let auto = opts.method == Method::Auto;
    // `Auto` runs as Tsit5 or BDF, switching between them
    let mut method = if auto {
        Method::Tsit5
    } else {
        opts.method.clone()
    };
    let mut wk = match Work::new(model, opts, atol) {
        Ok(wk) => wk,
        Err(m) => return invalid_options(opts, m),
    };
    let mut bdf = if matches!(opts.method, Method::Bdf | Method::Auto) {
        Bdf::new(n)
    } else {
        Bdf::default()
    };

    let (t0, tend) = (opts.t_start, opts.t_end);
    let grid = output_grid(opts);
    let mut next_out = 0usize; // index into grid
    let mut t = t0;
    let mut y = y0.to_vec();
    let mut f0 = vec![0.0; n];
    let mut ynew = vec![0.0; n];
    let mut fnew = vec![0.0; n];
    let mut yout = vec![0.0; n];

    // Finishes with an error, appending the last accepted state.
    macro_rules! bail {
        ($h:expr, $failure:expr) => {{
            if rec.last_time() != Some(t) && rec.record(t, &y).is_err() {
                // outputs failed: record the state with NaN outputs
                rec.record_failed(t, &y);
            }
            return failure(wk.stats, t, $h, $failure);
        }};
    }
    macro_rules! output_err {
        ($e:expr, $tt:expr) => {{
            let m = format!("evaluating outputs at t = {:e}: {}", $tt, $e);
            return failure(wk.stats, t, 0.0, (SimErrorKind::RhsFatal(m.clone()), m));
        }};
    }

    // initial sample
    if let Some(g) = &grid {
        rec.reserve(g.len());
        if g[0] == t0 {
            next_out = 1;
        }
    }
    if let Err(e) = rec.record(t0, &y) {
        output_err!(e, t0);
    }
    if let Some(bad) = Some(wk.non_finite(&y, &y)).filter(|b| !b.is_empty()) {
        let names = wk.state_names(&bad);
        let m = format!(
            "non-finite initial value at t = {t0:e} in state(s) {}",
            names.join(", ")
        );
        let kind = SimErrorKind::NonFinite { states: names };
        return failure(wk.stats, t0, 0.0, (kind, m));
    }

    let fixed_h = match method {
        Method::Rk4 { h } => Some(h),
        _ => opts.fixed_step,
    };
    let order = initial_step_order(&method);
    let mut attempts = 0usize;
    let mut switching = Switching::new(if auto { n } else { 0 });

    for seg_end in segment_ends(model, t0, tend) {
        if let Err(f) = wk.start_segment(t, &y, &mut f0, seg_end, tend) {
            bail!(0.0, f);
        }
        let seg_len = seg_end - t;
        let hmax = opts.max_step.unwrap_or(seg_len).min(seg_len);
        let mut h = match fixed_h {
            Some(h) => h,
            None => match opts.h0 {
                Some(h) => h.min(hmax),
                None => wk.initial_step(t, &y, &f0, order, hmax),
            },
        };
        wk.jac_current = false;
        bdf.restart();
        if auto {
            // every segment starts explicit
            method = Method::Tsit5;
            switching.start_segment(t, &y);
        }
        let mut control = StepControl::new();
        let mut last_rejected = false;
        let mut last_reason: Option<Reject> = None;

        while t < seg_end {
            if let Some(f) = check_limits(opts, attempts, t, h) {
                bail!(h, f);
            }
            attempts += 1;
            // land exactly on the segment end
            let last = if fixed_h.is_some() {
                t + h * (1.0 + 1e-9) >= seg_end
            } else {
                t + 1.01 * h >= seg_end
            };
            if last {
                h = seg_end - t;
            }
            let hmin = UNDERFLOW * t.abs().max((tend - t0) * 1e-12);
            if h < hmin {
                bail!(h, wk.underflow(last_reason.clone(), t, h, &y, &ynew));
            }
            wk.bad_f.clear();
            let jacs = wk.stats.jac_evals;
            let step = Step {
                t,
                h,
                y: &y,
                f0: &f0,
                ynew: &mut ynew,
                fnew: &mut fnew,
            };
            let res = wk.attempt(&method, &mut bdf, step, seg_end);
            if auto && method == Method::Bdf && wk.stats.jac_evals > jacs && wk.dense_jac() {
                switching.jacobian_seen(&wk.jac, n);
            }
            // an attempt that failed before its error test: half the step
            let err = match Outcome::of(res, &mut wk.bad_f) {
                Outcome::Done(e) => e,
                Outcome::Fatal(m) => bail!(
                    h,
                    (
                        SimErrorKind::RhsFatal(m.clone()),
                        format!("fatal model error in step from t = {t:e} with h = {h:e}: {m}")
                    )
                ),
                Outcome::Rejected(reason) => {
                    last_reason = Some(reason);
                    wk.stats.rejected += 1;
                    last_rejected = true;
                    h *= 0.5;
                    continue;
                }
            };
            let accept = fixed_h.is_some() || err <= 1.0;
            if !accept {
                last_reason = Some(Reject::Error);
                wk.stats.rejected += 1;
                last_rejected = true;
                h = control.rejected(&method, &bdf, h, err);
                continue;
            }

            // accepted
            let t_new = if last { seg_end } else { t + h };
            if method == Method::Bdf {
                bdf.accept();
            }
            match &grid {
                Some(g) => {
                    // the dense output is needed only for output times inside the step
                    if next_out < g.len() && g[next_out] < t_new {
                        wk.prepare_dense(&method, h, &y, &f0, &ynew, &fnew);
                    }
                    let step = (t, t_new, h);
                    let ends = (&y[..], &f0[..], &ynew[..], &fnew[..]);
                    let r = record_step(
                        &wk,
                        &bdf,
                        rec,
                        &method,
                        g,
                        &mut next_out,
                        step,
                        ends,
                        &mut yout,
                    );
                    if let Err((e, to)) = r {
                        output_err!(e, to);
                    }
                }
                None => {
                    if let Err(e) = rec.record(t_new, &ynew) {
                        output_err!(e, t_new);
                    }
                }
            }
            std::mem::swap(&mut y, &mut ynew);
            std::mem::swap(&mut f0, &mut fnew);
            t = t_new;
            wk.stats.steps += 1;
            if wk.test_stiff && matches!(method, Method::Dopri5 | Method::Tsit5) {
                wk.stats.stiff_tests += 1;
                wk.stats.stiff_steps += usize::from(wk.stiff);
            }
            let switch = if auto && !last && fixed_h.is_none() {
                switching.after_step(&mut wk, &method, t, &y, &f0, h)
            } else {
                None
            };
            wk.test_stiff = wk.stats.steps.is_multiple_of(STIFF_TEST_EVERY);
            wk.jac_current = false;
            last_reason = None;
            if let Some(m) = switch {
                wk.stats.switches += 1;
                if m == Method::Bdf {
                    switching.hand_to_bdf(&mut bdf, h);
                } else {
                    // after BDF, f0 is Newton's last evaluation: f(t, y) anew
                    if let Err(e) = wk.eval(t, &y, &mut f0) {
                        let m = match e {
                            RhsError::Fatal(m) | RhsError::Recoverable(m) => m,
                        };
                        bail!(
                            h,
                            (
                                SimErrorKind::RhsFatal(m.clone()),
                                format!("model error at t = {t:e} (switching to tsit5): {m}")
                            )
                        );
                    }
                    control.reset_pi();
                    switching.hand_back_to_tsit5(t, &y);
                }
                method = m;
                h = h.min(hmax);
                last_rejected = false;
                continue;
            }
            // new step size
            if let Some(hf) = fixed_h {
                h = hf;
            } else {
                let mut hnew = control.accepted(&method, &mut bdf, h, err);
                if last_rejected {
                    hnew = hnew.min(h);
                }
                h = hnew.min(hmax);
            }
            last_rejected = false;
        }
        // make sure the segment end is exact
        t = seg_end;
    }
    // any grid points left (only t_end, if rounding) are recorded now
    if let Some(g) = &grid {
        while next_out < g.len() {
            if let Err(e) = rec.record(g[next_out], &y) {
                output_err!(e, g[next_out]);
            }
            next_out += 1;
        }
    }
    (wk.stats, None)
}
