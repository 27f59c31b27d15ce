//! Whole simulations of P1 and H1, work against precision (issue 7,
//! item 3): bgc's RODAS4, DOPRI5 and Tsit5 on the generated Rust (and RODAS4 on the
//! direct evaluator, as `bgc run` does) against diffsol's BDF, ESDIRK34 and
//! TSIT45 on the very same generated right-hand side and analytic Jacobian.
//! Error: the largest deviation over the run (samples every 1 ms) from the
//! hand-written reference of `tests/reference` (RK4, h = 1e-6), relative to
//! each state's range; tolerances rtol, atol_i = rtol × (range of state i).
//! Both tools restart at the input step (P1: t = 20 ms, H1: 10 ms).
//!
//! ```text
//! cargo bench --bench sim --features bench-diffsol   # tables, and RESULT lines
//! cargo bench --bench sim                     # bgc's solvers only
//! cargo bench --bench sim -- --write-ref      # bench/data/ref_{p1,h1}.csv
//! ```
//! The RESULT lines (`RESULT model tool method rtol seconds error steps
//! rhs_evals`) are also written to `target/bench-results/rust.txt`, which
//! `bench/report.py` merges with SciPy's and CVODE's. Built for the CPU
//! (`RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/native`),
//! the tools are `bgc+avx2` or `bgc+avx512` and the file `rust+avx….txt`.

// Index loops over small fixed-size state vectors read best as they are.
#![allow(clippy::needless_range_loop)]

mod common;
mod paper;

use paper::{gen_h1, gen_p1, reference};

use bg_runtime::{simulate, simulate_with, Method, Model, OutputTimes, SolverOptions};
use common::{fmt_time, table, Budget};
use reference::{Case, Scenario};
use std::fmt::Write as _;
use std::hint::black_box;

const DT_OUT: f64 = 1e-3;

/// The tight reference in the reference's variables at t_i = i · DT_OUT.
struct Ref {
    times: Vec<f64>,
    states: Vec<Vec<f64>>,
}

/// One run's outcome.
struct Run {
    secs: f64,
    err: f64,
    steps: usize,
    rhs: usize,
}

/// The reference's variables (outputs of the models named like the
/// reference's states) of `m` at each sampled state.
fn outputs_of<M: Model>(m: &M, times: &[f64], states: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let onames = m.output_names();
    let names: &[&str] = if m.n_states() == 5 {
        &reference::pendulum::STATE_NAMES
    } else {
        &reference::hydraulic::STATE_NAMES
    };
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            onames
                .iter()
                .position(|o| o == n)
                .expect("output named like a reference state")
        })
        .collect();
    times
        .iter()
        .zip(states)
        .map(|(t, y)| {
            let mut o = vec![0.0; onames.len()];
            m.outputs(*t, y, &mut o).unwrap();
            idx.iter().map(|&k| o[k]).collect()
        })
        .collect()
}

/// A contender: its accuracy and work (from one run), and the run to time.
type Contender<'a> = (&'static str, &'static str, Run, Box<dyn FnMut() + 'a>);

/// bgc with `method`. `states_only`: through [`simulate_with`], the states
/// at the output times stored into one preallocated array (what SciPy's
/// `solve_ivp` and diffsol's `solve_dense` hand back); else [`simulate`],
/// which also evaluates the model's outputs at every sample and builds a
/// [`bg_runtime::Trajectory`] (one vector per sample).
fn bgc_run<'a, M: Model>(
    m: &'a M,
    method: Method,
    rtol: f64,
    scale: &[f64],
    r: &Ref,
    states_only: bool,
) -> (Run, Box<dyn FnMut() + 'a>) {
    let t_end = *r.times.last().unwrap();
    let mut opts =
        SolverOptions::new(method, 0.0, t_end).output(OutputTimes::Times(r.times.clone()));
    opts.rtol = rtol;
    opts.atol = common::atol_from_scale(rtol, scale);
    let res = simulate(m, &opts);
    if let Some(e) = &res.error {
        eprintln!("bgc failed: {}", e.message);
        let run = Run {
            secs: f64::NAN,
            err: f64::INFINITY,
            steps: 0,
            rhs: 0,
        };
        return (run, Box::new(|| {}));
    }
    let out = outputs_of(m, &res.traj.times, &res.traj.states.to_vecs());
    let run = Run {
        secs: f64::NAN,
        err: common::max_rel_error(&r.states, &out),
        steps: res.stats.steps,
        rhs: res.stats.rhs_evals,
    };
    let n = m.n_states();
    let mut y0 = vec![0.0; n];
    m.initial_state(&mut y0);
    let samples = r.times.len();
    let f: Box<dyn FnMut() + 'a> = if states_only {
        // the same samples as `simulate`'s (tested in bg-runtime)
        Box::new(move || {
            let mut ys = Vec::with_capacity(n * samples);
            let (stats, _) = simulate_with(m, &y0, &opts, |_, y| ys.extend_from_slice(y));
            black_box((ys, stats));
        })
    } else {
        Box::new(move || {
            black_box(simulate(m, &opts));
        })
    };
    (run, f)
}

/// The diffsol contenders: only with `--features bench-diffsol` (diffsol
/// brings faer and its kernels, a third of the workspace's compile time, so
/// the default build and CI leave it out).
#[cfg(feature = "bench-diffsol")]
mod ds {
    use super::{common, outputs_of, Ref, Run};
    use bg_runtime::Model;
    use diffsol::matrix::MatrixCommon;
    use diffsol::vector::VectorView;
    use diffsol::{DenseMatrix, NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, Vector};
    use std::cell::RefCell;

    fn next_below(x: f64) -> f64 {
        f64::from_bits(x.to_bits() - 1)
    }

    #[derive(Clone, Copy, Debug)]
    pub enum Ds {
        Bdf,
        Esdirk34,
        Tsit45,
    }

    /// Solve with diffsol on `m`'s right-hand side and analytic Jacobian (J·v
    /// from the full Jacobian, recomputed only when (t, y) changes), restarting
    /// at `t_disc`. Returns the states at `times`, steps and rhs evaluations.
    fn diffsol_solve<M: Model>(
        m: &M,
        which: Ds,
        rtol: f64,
        atol: &[f64],
        times: &[f64],
        t_disc: f64,
    ) -> Result<(Vec<Vec<f64>>, usize, usize), String> {
        let n = m.n_states();
        let mut y0 = vec![0.0; n];
        m.initial_state(&mut y0);
        let t_end = *times.last().unwrap();
        let mut rows = vec![y0.clone()];
        let (mut steps, mut nrhs) = (0usize, 0usize);
        let counter = RefCell::new(0usize);
        let segments = [(0.0, t_disc, true), (t_disc, t_end, false)];
        for (a, b, first) in segments {
            let mut teval: Vec<f64> = times
                .iter()
                .copied()
                .filter(|&t| t > a + 1e-12 && t < b - 1e-12)
                .collect();
            teval.push(b);
            let clamp = move |t: f64| {
                if first {
                    t.min(next_below(b))
                } else {
                    t.max(a)
                }
            };
            let cache = RefCell::new((f64::NAN, vec![f64::NAN; n], vec![0.0; n * n]));
            let y_start = rows.last().unwrap().clone();
            let problem = OdeBuilder::<NalgebraMat<f64>>::new()
                .t0(a)
                .rtol(rtol)
                .atol(atol.to_vec())
                .rhs_implicit(
                    |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| {
                        *counter.borrow_mut() += 1;
                        let _ = m.rhs(clamp(t), x, y);
                    },
                    |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
                        let mut c = cache.borrow_mut();
                        let (tc, xc, jac) = &mut *c;
                        if *tc != t || xc.as_slice() != x {
                            let _ = m.jacobian(clamp(t), x, jac);
                            *tc = t;
                            xc.copy_from_slice(x);
                        }
                        for i in 0..n {
                            let mut s = 0.0;
                            for j in 0..n {
                                s += jac[i * n + j] * v[j];
                            }
                            y[i] = s;
                        }
                    },
                )
                .init(
                    move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&y_start),
                    n,
                )
                .build()
                .map_err(|e| e.to_string())?;
            let (soln, st) = match which {
                Ds::Bdf => {
                    let mut s = problem
                        .bdf::<NalgebraLU<f64>>()
                        .map_err(|e| e.to_string())?;
                    let (soln, _) = s.solve_dense(&teval).map_err(|e| e.to_string())?;
                    (soln, s.get_statistics().number_of_steps)
                }
                Ds::Esdirk34 => {
                    let mut s = problem
                        .esdirk34::<NalgebraLU<f64>>()
                        .map_err(|e| e.to_string())?;
                    let (soln, _) = s.solve_dense(&teval).map_err(|e| e.to_string())?;
                    (soln, s.get_statistics().number_of_steps)
                }
                Ds::Tsit45 => {
                    let mut s = problem.tsit45().map_err(|e| e.to_string())?;
                    let (soln, _) = s.solve_dense(&teval).map_err(|e| e.to_string())?;
                    (soln, s.get_statistics().number_of_steps)
                }
            };
            steps += st;
            for i in 0..soln.ncols() {
                rows.push(soln.column(i).into_owned().clone_as_vec());
            }
        }
        nrhs += *counter.borrow();
        // The first segment's last column (t_disc) is a sample time too.
        if rows.len() != times.len() {
            return Err(format!("{} samples, expected {}", rows.len(), times.len()));
        }
        Ok((rows, steps, nrhs))
    }

    pub fn diffsol_run<'a, M: Model>(
        m: &'a M,
        which: Ds,
        rtol: f64,
        scale: &[f64],
        t_disc: f64,
        r: &Ref,
    ) -> (Run, Box<dyn FnMut() + 'a>) {
        let atol = common::atol_from_scale(rtol, scale);
        match diffsol_solve(m, which, rtol, &atol, &r.times, t_disc) {
            Ok((rows, steps, rhs)) => {
                let out = outputs_of(m, &r.times, &rows);
                let run = Run {
                    secs: f64::NAN,
                    err: common::max_rel_error(&r.states, &out),
                    steps,
                    rhs,
                };
                let times = r.times.clone();
                let f = move || {
                    let _ = std::hint::black_box(
                        diffsol_solve(m, which, rtol, &atol, &times, t_disc).map(|x| x.1),
                    );
                };
                (run, Box::new(f))
            }
            Err(e) => {
                eprintln!("diffsol {which:?} rtol {rtol:e} failed: {e}");
                let run = Run {
                    secs: f64::NAN,
                    err: f64::INFINITY,
                    steps: 0,
                    rhs: 0,
                };
                (run, Box::new(|| {}))
            }
        }
    }
}

fn reference_of(case: Case) -> Ref {
    let (times, states) = reference::reference_trajectory(case, DT_OUT);
    Ref { times, states }
}

fn write_ref(name: &str, case: Case, r: &Ref) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("bench/data");
    std::fs::create_dir_all(&dir).unwrap();
    let mut s = String::new();
    let _ = writeln!(s, "t,{}", case.state_names().join(","));
    for (t, y) in r.times.iter().zip(&r.states) {
        let cols: Vec<String> = y.iter().map(|v| format!("{v:.17e}")).collect();
        let _ = writeln!(s, "{t:.17e},{}", cols.join(","));
    }
    let p = dir.join(format!("ref_{name}.csv"));
    std::fs::write(&p, s).unwrap();
    eprintln!("wrote {}", p.display());
}

/// The vector extensions this bench was compiled for, as a suffix of the
/// RESULT lines' tool names and of their file (`rust{CPU}.txt`): empty
/// for the default x86-64 target (SSE2), `+avx2` or `+avx512` with
/// `RUSTFLAGS="-C target-cpu=…"` (what `bgc run --native` compiles with).
const CPU: &str = if cfg!(target_feature = "avx512f") {
    "+avx512"
} else if cfg!(target_feature = "avx2") {
    "+avx2"
} else {
    ""
};

/// All contenders on one model; returns table rows and RESULT lines.
fn bench_model<G: Model>(
    name: &str,
    gen: &G,
    sys: &bg_codegen::EquationSystem,
    r: &Ref,
    t_disc: f64,
    rtols: &[f64],
    budget: Budget,
) -> (Vec<Vec<String>>, Vec<String>) {
    let eval = bg_codegen::eval::compile(sys);
    // Scales of the generated states: their ranges on a tight run.
    let t_end = *r.times.last().unwrap();
    let tight = simulate(
        gen,
        &SolverOptions::new(Method::Rodas, 0.0, t_end)
            .tol(1e-10, 1e-16)
            .output(OutputTimes::Times(r.times.clone())),
    );
    let scale = common::ranges(&tight.traj.states);
    let out = outputs_of(gen, &tight.traj.times, &tight.traj.states.to_vecs());
    eprintln!(
        "{name}: bgc RODAS4 at rtol 1e-10 against the RK4 reference: {:.1e}",
        common::max_rel_error(&r.states, &out)
    );
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    for &rtol in rtols {
        let mut runs: Vec<Contender> = Vec::new();
        let mut bgc = |tool, name, model: &'static str, method: Method, states_only| {
            let (run, f) = if model == "eval" {
                bgc_run(&eval, method, rtol, &scale, r, states_only)
            } else {
                bgc_run(gen, method, rtol, &scale, r, states_only)
            };
            runs.push((tool, name, run, f));
        };
        bgc("bgc", "rodas4", "gen", Method::Rodas, false);
        bgc("bgc", "dopri5", "gen", Method::Dopri5, false);
        bgc("bgc", "tsit5", "gen", Method::Tsit5, false);
        bgc("bgc-states", "rodas4", "gen", Method::Rodas, true);
        bgc("bgc", "bdf", "gen", Method::Bdf, false);
        bgc("bgc-states", "tsit5", "gen", Method::Tsit5, true);
        bgc("bgc-states", "bdf", "gen", Method::Bdf, true);
        bgc("bgc", "auto", "gen", Method::Auto, false);
        bgc("bgc-states", "auto", "gen", Method::Auto, true);
        bgc("bgc-eval", "rodas4", "eval", Method::Rodas, false);
        #[cfg(feature = "bench-diffsol")]
        {
            use ds::{diffsol_run, Ds};
            for (m, which) in [
                ("bdf", Ds::Bdf),
                ("esdirk34", Ds::Esdirk34),
                ("tsit45", Ds::Tsit45),
            ] {
                let (run, f) = diffsol_run(gen, which, rtol, &scale, t_disc, r);
                runs.push(("diffsol", m, run, f));
            }
        }
        #[cfg(not(feature = "bench-diffsol"))]
        let _ = t_disc;
        // all contenders of this tolerance timed in turn (A B C A B C ...)
        let mut fs: Vec<&mut dyn FnMut()> = runs.iter_mut().map(|c| &mut *c.3 as _).collect();
        let secs = common::compare(budget, &mut fs);
        for (c, s) in runs.iter_mut().zip(secs) {
            c.2.secs = s;
        }
        let base = runs[0].2.secs;
        for (tool, method, run, _) in &runs {
            rows.push(vec![
                name.to_string(),
                format!("{rtol:.0e}"),
                format!("{tool} {method}"),
                fmt_time(run.secs),
                format!("{:.2}", run.secs / base),
                format!("{:.1e}", run.err),
                format!("{}", run.steps),
                format!("{}", run.rhs),
            ]);
            lines.push(format!(
                "RESULT {name} {tool}{CPU} {method} {rtol:e} {:e} {:e} {} {}",
                run.secs, run.err, run.steps, run.rhs
            ));
        }
        eprintln!("{name} rtol {rtol:e}: done");
    }
    (rows, lines)
}

fn main() {
    let bench = common::bench_mode();
    let r_p1 = reference_of(Case::Pendulum(Scenario::P1));
    let r_h1 = reference_of(Case::H1);
    if common::flag("--study") {
        study::run(&gen_p1::Model::default(), &gen_h1::Model::default());
        return;
    }
    if common::flag("--write-ref") {
        write_ref("p1", Case::Pendulum(Scenario::P1), &r_p1);
        write_ref("h1", Case::H1, &r_h1);
        return;
    }
    // half decades: the error of an explicit method is not monotone in
    // rtol near a stiff transient, so "at equal error" needs the finer grid
    // (bench/scipy/bench.py sweeps the same)
    let rtols: Vec<f64> = if bench {
        vec![1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8]
    } else {
        vec![1e-4]
    };
    // Samples of at least 10 ms (one run or several), 21 per contender.
    let budget = if bench {
        Budget {
            sample: std::time::Duration::from_millis(10),
            samples: 21,
        }
    } else {
        Budget::default_for_mode()
    };
    let sys_p1 = bg_testkit::system_file("models/scenarios/p1.bg");
    let sys_h1 = bg_testkit::system_file("models/scenarios/h1.bg");
    let (mut rows, mut lines) = bench_model(
        "P1",
        &gen_p1::Model::default(),
        &sys_p1,
        &r_p1,
        0.02,
        &rtols,
        budget,
    );
    let (rows2, lines2) = bench_model(
        "H1",
        &gen_h1::Model::default(),
        &sys_h1,
        &r_h1,
        0.01,
        &rtols,
        budget,
    );
    rows.extend(rows2);
    lines.extend(lines2);
    println!("## Whole simulations: time, error against the reference, work\n");
    table(
        &[
            "model",
            "rtol",
            "solver",
            "time",
            "time / bgc rodas4",
            "max error (of range)",
            "steps",
            "rhs evals",
        ],
        &rows,
    );
    for l in &lines {
        println!("{l}");
    }
    if bench {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-results");
        let _ = std::fs::create_dir_all(&dir);
        let _ = std::fs::write(dir.join(format!("rust{CPU}.txt")), lines.join("\n") + "\n");
    }
}

/// `--study`: why the explicit methods need the tolerances they do on P1
/// and H1 (docs/performance.md §3, "Where Tsit5's error comes from").
mod study {
    use super::common;
    use bg_runtime::{simulate, Method, Model, OutputTimes, SolverOptions};

    /// A model with extra restart times: the driver restarts the method
    /// exactly there, as it does at the model's own input steps.
    struct WithBreaks<'a, M> {
        m: &'a M,
        extra: Vec<f64>,
    }

    impl<M: Model> Model for WithBreaks<'_, M> {
        bg_testkit::forward_model!(m => name, n_states, state_names, initial_state, rhs);
        bg_testkit::forward_model!(m => jacobian, time_derivative);
        fn discontinuities(&self) -> Vec<f64> {
            let mut d = self.m.discontinuities();
            d.extend(&self.extra);
            d
        }
    }

    fn grid(t_end: f64, dt: f64) -> Vec<f64> {
        (0..=(t_end / dt).round() as usize)
            .map(|i| i as f64 * dt)
            .collect()
    }

    fn tight<M: Model>(m: &M, t_end: f64, times: Vec<f64>) -> Vec<Vec<f64>> {
        let o = SolverOptions::new(Method::Rodas, 0.0, t_end)
            .tol(1e-11, 1e-17)
            .output(OutputTimes::Times(times));
        simulate(m, &o).traj.states.to_vecs()
    }

    /// Tsit5 at `rtol` (atol from the ranges, as in the bench): steps,
    /// rejections, rhs calls, the largest error of range at the 1 ms samples
    /// and where it is, and the share of steps whose h·ρ(J) at the step's
    /// start exceeds 2 (near Tsit5's stability limit of about 3.5).
    fn tsit5_run<M: Model>(
        name: &str,
        m: &M,
        t_end: f64,
        rtol: f64,
        scale: &[f64],
        r: &[Vec<f64>],
    ) {
        let n = m.n_states();
        let samples = grid(t_end, 1e-3);
        let mut o = SolverOptions::new(Method::Tsit5, 0.0, t_end).output(OutputTimes::Steps);
        o.rtol = rtol;
        o.atol = common::atol_from_scale(rtol, scale);
        let st = simulate(m, &o);
        let (ts, ys) = (&st.traj.times, &st.traj.states);
        let mut jac = vec![0.0; n * n];
        let mut bound = 0;
        for k in 1..ts.len() {
            m.jacobian(ts[k - 1], &ys[k - 1], &mut jac).unwrap();
            let j = nalgebra::DMatrix::from_row_slice(n, n, &jac);
            let rho = j
                .complex_eigenvalues()
                .iter()
                .map(|c| c.norm())
                .fold(0.0, f64::max);
            if (ts[k] - ts[k - 1]) * rho > 2.0 {
                bound += 1;
            }
        }
        o.output = OutputTimes::Times(samples.clone());
        let ss = simulate(m, &o);
        let (mut worst, mut at, mut which) = (0.0, 0.0, 0);
        for (i, (a, b)) in r.iter().zip(&ss.traj.states).enumerate() {
            for s in 0..n {
                let e = (a[s] - b[s]).abs() / scale[s];
                if e > worst {
                    (worst, at, which) = (e, samples[i], s);
                }
            }
        }
        println!(
            "| {name} | {rtol:.0e} | {} | {} | {} | {worst:.1e} | t = {at:.3} s, `{}` | {:.0} % | {:.0} % |",
            st.stats.steps,
            st.stats.rejected,
            st.stats.rhs_evals,
            m.state_names()[which],
            100.0 * bound as f64 / (ts.len() - 1) as f64,
            100.0 * st.stats.stiff_steps as f64 / st.stats.stiff_tests.max(1) as f64
        );
    }

    /// Times where P1's switching functions change sign on the tight run:
    /// the spool crossing zero (`max(±x_v, 0)` of the throttles) and the
    /// command entering or leaving saturation (`sat(u, x_v,max)`).
    fn p1_kinks(m: &super::gen_p1::Model) -> Vec<f64> {
        let p = m.params();
        let (k, xmax) = (p.rig__K_phi, p.rig__valve__xv_max);
        let times = grid(0.5, 1e-5);
        let ys = tight(m, 0.5, times.clone());
        let names = m.output_names();
        let col = |s: &str| names.iter().position(|o| o == s).unwrap();
        let (phi, phi_ref, xv) = (col("phi"), col("phi_ref"), col("xv"));
        let mut o = vec![0.0; names.len()];
        let mut prev: Option<([f64; 3], f64)> = None;
        let mut kinks = Vec::new();
        for (&t, y) in times.iter().zip(&ys) {
            m.outputs(t, y, &mut o).unwrap();
            let u = k * (o[phi_ref] - o[phi]);
            let g = [o[xv], u - xmax, u + xmax];
            if let Some((gp, tp)) = prev {
                for j in 0..3 {
                    if tp > 0.02 && (gp[j] > 0.0) != (g[j] > 0.0) {
                        // linear interpolation of the crossing
                        kinks.push(tp + (t - tp) * gp[j] / (gp[j] - g[j]));
                    }
                }
            }
            prev = Some((g, t));
        }
        kinks
    }

    fn sweep<M: Model>(name: &str, m: &M, t_end: f64) {
        let r = tight(m, t_end, grid(t_end, 1e-3));
        let scale = common::ranges(&r);
        for rtol in [1e-6, 3e-7, 1e-7, 3e-8] {
            tsit5_run(name, m, t_end, rtol, &scale, &r);
        }
    }

    pub fn run(p1: &super::gen_p1::Model, h1: &super::gen_h1::Model) {
        let head = "| model | rtol | steps | rejected | rhs | largest error | where | steps with h·ρ > 2 | `stiff_steps` |";
        println!("{head}\n|---|---|---|---|---|---|---|---|---|");
        sweep("P1", p1, 0.5);
        sweep("H1", h1, 0.3);
        let kinks = p1_kinks(p1);
        println!("\nP1 with restarts at its switching points {kinks:.5?}:\n");
        let head = "| model | rtol | steps | rejected | rhs | largest error | where | steps with h·ρ > 2 | `stiff_steps` |";
        println!("{head}\n|---|---|---|---|---|---|---|---|---|");
        let r = tight(p1, 0.5, grid(0.5, 1e-3));
        let scale = common::ranges(&r);
        let wb = WithBreaks {
            m: p1,
            extra: kinks,
        };
        for rtol in [1e-6, 3e-7, 1e-7, 3e-8] {
            tsit5_run("P1 + restarts", &wb, 0.5, rtol, &scale, &r);
        }
    }
}
