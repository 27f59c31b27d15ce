//! Shared helpers of the benchmark binaries: a small timing harness that
//! interleaves the things it compares (so every figure is a ratio of two
//! timings taken in the same run), bench/test mode, tables.
#![allow(dead_code)]

use std::hint::black_box;
use std::time::{Duration, Instant};

/// True under `cargo bench` (which passes `--bench`); false in test mode
/// (`cargo test --benches`), where every bench runs once on tiny inputs.
pub fn bench_mode() -> bool {
    std::env::args().any(|a| a == "--bench")
}

/// Value of `--name VALUE` on the command line, if given.
pub fn arg(name: &str) -> Option<String> {
    let mut it = std::env::args();
    while let Some(a) = it.next() {
        if a == name {
            return it.next();
        }
        if let Some(v) = a.strip_prefix(&format!("{name}=")) {
            return Some(v.to_string());
        }
    }
    None
}

/// True when the flag `name` is on the command line.
pub fn flag(name: &str) -> bool {
    std::env::args().any(|a| a == name)
}

/// How long one sample lasts and how many samples are taken.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Target duration of one sample.
    pub sample: Duration,
    /// Samples per contender (interleaved).
    pub samples: usize,
}

impl Budget {
    /// 20 ms × 31 samples under `cargo bench`, one tiny sample in test mode.
    pub fn default_for_mode() -> Self {
        if bench_mode() {
            Budget {
                sample: Duration::from_millis(20),
                samples: 31,
            }
        } else {
            Budget {
                sample: Duration::from_micros(50),
                samples: 1,
            }
        }
    }
}

/// Time of one call of `f`, in seconds, from `iters` calls.
fn sample(f: &mut dyn FnMut(), iters: u64) -> f64 {
    let t0 = Instant::now();
    for _ in 0..iters {
        f();
    }
    t0.elapsed().as_secs_f64() / iters as f64
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median time per call (seconds) of each contender. The contenders are
/// calibrated to the same sample duration and then sampled in turn
/// (A B C A B C ...), so drifts of the machine hit all of them alike.
pub fn compare(budget: Budget, fs: &mut [&mut dyn FnMut()]) -> Vec<f64> {
    let target = budget.sample.as_secs_f64();
    // Calibrate: iterations per sample.
    let iters: Vec<u64> = fs
        .iter_mut()
        .map(|f| {
            f(); // warm up
            let mut n = 1u64;
            loop {
                let t = sample(*f, n) * n as f64;
                if t >= target / 4.0 || n >= 1 << 40 {
                    break ((n as f64 * target / t.max(1e-9)).ceil() as u64).max(1);
                }
                n *= 4;
            }
        })
        .collect();
    let mut times = vec![Vec::with_capacity(budget.samples); fs.len()];
    for _ in 0..budget.samples {
        for (k, f) in fs.iter_mut().enumerate() {
            times[k].push(sample(*f, iters[k]));
        }
    }
    times.iter_mut().map(|v| median(v)).collect()
}

/// Median wall time (seconds) of `reps` runs of `f` (one warm-up first);
/// `f` returns something to keep it from being optimised away.
pub fn time_runs<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    black_box(f());
    let mut v: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t0 = Instant::now();
            black_box(f());
            t0.elapsed().as_secs_f64()
        })
        .collect();
    median(&mut v)
}

/// Seconds as a short human string (ns, µs, ms, s).
pub fn fmt_time(s: f64) -> String {
    if s < 1e-6 {
        format!("{:.1} ns", s * 1e9)
    } else if s < 1e-3 {
        format!("{:.2} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.3} s")
    }
}

/// Print a Markdown table.
pub fn table(header: &[&str], rows: &[Vec<String>]) {
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate() {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let line = |cells: Vec<String>| {
        let parts: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{c:<width$}", width = w[i]))
            .collect();
        println!("| {} |", parts.join(" | "));
    };
    line(header.iter().map(|s| s.to_string()).collect());
    println!(
        "|{}|",
        w.iter()
            .map(|n| "-".repeat(n + 2))
            .collect::<Vec<_>>()
            .join("|")
    );
    for r in rows {
        line(r.clone());
    }
    println!();
}

/// Peak resident memory of this process so far (VmHWM), in bytes.
pub fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Current resident memory (VmRSS), in bytes.
pub fn rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Absolute tolerances for a compiled model's states: `rtol` times the
/// state's typical magnitude `scale[i]` (so that every tool, in its own
/// state variables, controls the same relative error).
pub fn atol_from_scale(rtol: f64, scale: &[f64]) -> Vec<f64> {
    scale.iter().map(|s| rtol * s).collect()
}

/// Per column: max − min over the rows (1 where that is 0); the rows of a
/// `Vec<Vec<f64>>` or a trajectory's [`bg_runtime::Rows`].
pub fn ranges<'a, R: AsRef<[f64]> + ?Sized + 'a>(
    rows: impl IntoIterator<Item = &'a R> + Clone,
) -> Vec<f64> {
    let n = rows
        .clone()
        .into_iter()
        .next()
        .map_or(0, |r| r.as_ref().len());
    (0..n)
        .map(|j| {
            let col = || rows.clone().into_iter().map(move |r| r.as_ref()[j]);
            let lo = col().fold(f64::INFINITY, f64::min);
            let hi = col().fold(f64::NEG_INFINITY, f64::max);
            let r = hi - lo;
            if r > 0.0 {
                r
            } else {
                1.0
            }
        })
        .collect()
}

/// Largest deviation of `b` from the reference `a` over all samples and
/// columns, each relative to the column's range in `a` (the measure of
/// `tests/reference::compare`).
pub fn max_rel_error(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    let r = ranges(a);
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.iter().zip(b) {
        for j in 0..r.len() {
            let d = (ra[j] - rb[j]).abs() / r[j];
            worst = if d.is_nan() {
                f64::INFINITY
            } else {
                worst.max(d)
            };
        }
    }
    worst
}
