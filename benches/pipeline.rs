//! Compile pipeline on synthetic models (issue 7, item 4).
//!
//! [`chain_text`] writes the `.bg` text of a chain (or binary tree, or a
//! chain with a nonlinear loop per cell: `--newton`) of N
//! mass–spring–damper cells driven by an effort source; each stage of the
//! pipeline is timed for N = 100, 1 000, 10 000, 100 000: parse and
//! elaborate (`bg_lang::load_str`), causality (`bg_causality::assign`),
//! equations (`bg_codegen::derive`), Rust emission (`rust::emit`) and
//! direct-evaluation set-up (`eval::compile_with`, as `bgc run` calls it:
//! the energy bookkeeping only with `--energy`). Peak memory (VmHWM) is
//! measured per N in a fresh child process (this binary re-run with
//! `--one N`).
//!
//! ```text
//! cargo bench --bench pipeline                       # the table
//! cargo bench --bench pipeline -- --write-chain 1000 /tmp/chain1000.bg
//! cargo bench --bench pipeline -- --n 100,1000      # chosen sizes
//! cargo bench --bench pipeline -- --synthetic --skip-emit   # back end only
//! cargo bench --bench pipeline -- --fresh 9         # each run a process of its own
//! cargo bench --bench pipeline -- --newton --n 1000,10000  # a Newton block per cell
//! cargo bench --bench pipeline -- --n 100000 --faults # page faults per stage and run
//! cargo bench --bench pipeline -- --fresh 9 --energy  # eval set-up as `bgc run --energy`
//! ```

// Index loops over small fixed-size state vectors read best as they are.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{fmt_time, table};
use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

/// Shape of the synthetic model.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Shape {
    /// Cell i hangs from cell i − 1.
    Chain,
    /// Cell i hangs from cell (i − 1) / 2.
    Tree,
    /// A chain whose dampers follow a law written for the flow,
    /// `f = e/b·(1 + e²/F0²)`, where causality asks for the effort: an
    /// algebraic loop per cell, solved by Newton's method (N scalar blocks).
    Newton,
}

/// `.bg` text of `n` mass–spring–damper cells: a 1-junction with a mass and
/// a damper, bonded to a 0-junction with a spring; each cell's 1-junction
/// hangs from the previous cell's 0-junction (chain) or its parent's (tree);
/// the first is driven by a force `F`. 2 n states, no derivative causality,
/// no algebraic loop.
fn chain_text(n: usize, shape: Shape) -> String {
    let mut s = String::with_capacity(n * 120);
    let _ = writeln!(
        s,
        "// {shape:?} of {n} mass-spring-damper cells (benches/pipeline.rs)"
    );
    s.push_str("param F0 = 1 [N]\nparam b = 0.5 [N*s/m]\nparam k = 1000 [N/m]\n");
    s.push_str("Se F = F0\n");
    for i in 0..n {
        let _ = writeln!(
            s,
            "1 v{i}\n0 n{i}\nI m{i} = {}\nR b{i} {}\nC k{i} = 1 / k",
            1 + i % 7,
            if shape == Shape::Newton {
                "{ f = e / b * (1 + e * e / (F0 * F0)) }"
            } else {
                "= b"
            }
        );
        let parent = match (i, shape) {
            (0, _) => "F".to_string(),
            (_, Shape::Chain | Shape::Newton) => format!("n{}", i - 1),
            (_, Shape::Tree) => format!("n{}", (i - 1) / 2),
        };
        let _ = writeln!(
            s,
            "{parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i} -> k{i}"
        );
    }
    let _ = writeln!(s, "output f_end = e(n{})", n.saturating_sub(1));
    s.push_str("sim { t_end = 1 }\n");
    s
}

const STAGES: [&str; 5] = [
    "parse+elaborate",
    "causality",
    "equations",
    "Rust emission",
    "eval set-up",
];

/// Seconds of each stage for one run of the pipeline on `text`, and the
/// sizes (states, bytes of Rust).
fn run_once(text: &str) -> ([f64; 5], usize, usize) {
    let mut t = [0.0; 5];
    let mut f = [0u64; 6];
    f[0] = minflt();
    let t0 = Instant::now();
    let model = if let Some(n) = text.strip_prefix("synthetic ") {
        // `--synthetic`: the same chain built directly as a FlatModel by
        // bg_causality::synthetic (no front end), to time the back end alone.
        let m = bg_causality::synthetic::synthetic_chain(n.parse().unwrap());
        t[0] = f64::NAN;
        m
    } else {
        let (model, _) = match bg_lang::load_str("chain.bg", text, None) {
            Ok(m) => m,
            Err((src, d)) => panic!("{}", bg_lang::diag::render(&src, &d)),
        };
        t[0] = t0.elapsed().as_secs_f64();
        model
    };
    f[1] = minflt();
    let t0 = Instant::now();
    let causal = bg_causality::assign(&model)
        .unwrap_or_else(|d| panic!("{}", bg_lang::diag::render(&model.sources, &d)));
    t[1] = t0.elapsed().as_secs_f64();
    f[2] = minflt();
    let t0 = Instant::now();
    let sys = bg_codegen::derive(&model, &causal)
        .unwrap_or_else(|d| panic!("{}", bg_lang::diag::render(&model.sources, &d)));
    t[2] = t0.elapsed().as_secs_f64();
    f[3] = minflt();
    let t0 = Instant::now();
    let code = if common::flag("--skip-emit") {
        t[3] = f64::NAN;
        String::new()
    } else {
        let c = bg_codegen::rust::emit(&sys, &bg_codegen::rust::EmitOptions::default());
        t[3] = t0.elapsed().as_secs_f64();
        c
    };
    f[4] = minflt();
    let t0 = Instant::now();
    // as `bgc run` compiles it: the energy program with `--energy` only
    let opts = bg_codegen::eval::Options {
        energy: common::flag("--energy"),
    };
    let ev = bg_codegen::eval::compile_with(&sys, &sys.param_values(), opts);
    t[4] = t0.elapsed().as_secs_f64();
    f[5] = minflt();
    if common::flag("--faults") {
        eprintln!(
            "faults per stage: {}",
            (0..5)
                .map(|k| (f[k + 1] - f[k]).to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    black_box(&ev);
    let n_states = sys.states.len();
    let bytes = code.len();
    // Drops are not part of any stage.
    drop((ev, code, sys, causal, model));
    (t, n_states, bytes)
}

/// Minor page faults of this process so far (field 10 of /proc/self/stat;
/// 0 where it cannot be read).
fn minflt() -> u64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = &s[s.rfind(')')? + 2..];
            rest.split_whitespace().nth(7)?.parse().ok()
        })
        .unwrap_or(0)
}

/// Median over `reps` runs, per stage.
fn run_median(text: &str, reps: usize) -> ([f64; 5], usize, usize) {
    let mut all: Vec<[f64; 5]> = Vec::new();
    let (mut ns, mut nb) = (0, 0);
    for _ in 0..reps.max(1) {
        let (t, a, b) = run_once(text);
        all.push(t);
        ns = a;
        nb = b;
    }
    let mut med = [0.0; 5];
    for (k, m) in med.iter_mut().enumerate() {
        let mut v: Vec<f64> = all.iter().map(|t| t[k]).collect();
        v.sort_by(f64::total_cmp);
        *m = v[v.len() / 2];
    }
    (med, ns, nb)
}

/// Child mode: one pipeline run at `n`, print the peak memory.
fn one(n: usize, shape: Shape) {
    let base = common::peak_rss().unwrap_or(0);
    let text = text_for(n, shape);
    let (t, ns, nb) = run_once(&text);
    let peak = common::peak_rss().unwrap_or(0);
    println!(
        "PEAK {n} {peak} {base} {ns} {nb} {}",
        t.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
}

/// The model text for size `n`, or the marker of `--synthetic`.
fn text_for(n: usize, shape: Shape) -> String {
    if common::flag("--synthetic") {
        format!("synthetic {n}")
    } else {
        chain_text(n, shape)
    }
}

/// This binary re-run with `--one n` (and this run's shape and stage
/// flags): the fields of its `PEAK` line.
fn one_in_child(n: usize, shape: Shape) -> Option<Vec<String>> {
    let exe = std::env::current_exe().ok()?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["--one", &n.to_string()]);
    for f in ["--synthetic", "--skip-emit", "--energy"] {
        if common::flag(f) {
            cmd.arg(f);
        }
    }
    match shape {
        Shape::Tree => cmd.arg("--tree"),
        Shape::Newton => cmd.arg("--newton"),
        Shape::Chain => &mut cmd,
    };
    let out = cmd.output().ok()?;
    let s = String::from_utf8_lossy(&out.stdout);
    let line = s.lines().find(|l| l.starts_with("PEAK "))?;
    Some(line.split_whitespace().map(str::to_string).collect())
}

fn peak_in_child(n: usize, shape: Shape) -> Option<(u64, u64)> {
    let f = one_in_child(n, shape)?;
    Some((f[2].parse().ok()?, f[3].parse().ok()?))
}

/// `--fresh REPS`: every run in a process of its own, as `bgc` runs
/// (`--one N`, the sizes of `--n`, default 10 000 and 100 000, taken in
/// turn so a change of load hits all alike); medians per stage and the
/// ratios of consecutive sizes. In one process the runs after the first
/// reuse the heap glibc keeps below its 32 MB mmap threshold, which at
/// 10 000 cells holds everything and at 100 000 does not.
fn fresh(reps: usize, shape: Shape) {
    let sizes: Vec<usize> = common::arg("--n")
        .map(|n| {
            n.split(',')
                .map(|x| x.parse().expect("--n N[,N...]"))
                .collect()
        })
        .unwrap_or_else(|| vec![10_000, 100_000]);
    let mut all: Vec<Vec<[f64; 5]>> = vec![Vec::new(); sizes.len()];
    for _ in 0..reps.max(1) {
        for (k, &n) in sizes.iter().enumerate() {
            let line = one_in_child(n, shape).expect("a PEAK line from the child run");
            let f: Vec<f64> = line[6..].iter().map(|x| x.parse().expect("time")).collect();
            all[k].push([f[0], f[1], f[2], f[3], f[4]]);
        }
    }
    let med: Vec<[f64; 5]> = all
        .iter()
        .map(|runs| {
            let mut m = [0.0; 5];
            for (j, mj) in m.iter_mut().enumerate() {
                let mut v: Vec<f64> = runs.iter().map(|t| t[j]).collect();
                v.sort_by(f64::total_cmp);
                *mj = v[v.len() / 2];
            }
            m
        })
        .collect();
    let sum = |t: &[f64; 5]| -> f64 { t.iter().filter(|x| !x.is_nan()).sum() };
    println!("## Compile pipeline in fresh processes, {shape:?}, median of {reps} runs each\n");
    let mut header = vec!["N"];
    header.extend(STAGES);
    header.push("total");
    let rows: Vec<Vec<String>> = sizes
        .iter()
        .zip(&med)
        .map(|(n, t)| {
            let mut row = vec![n.to_string()];
            row.extend(
                t.iter()
                    .map(|&x| if x.is_nan() { "-".into() } else { fmt_time(x) }),
            );
            row.push(fmt_time(sum(t)));
            row
        })
        .collect();
    table(&header, &rows);
    // ratio rows of consecutive sizes, for one estimate per size and stage
    let ratio_rows = |est: &[[f64; 5]]| -> Vec<Vec<String>> {
        (1..sizes.len())
            .map(|w| {
                let (a, b) = (&est[w - 1], &est[w]);
                let mut row = vec![format!("{} / {}", sizes[w], sizes[w - 1])];
                row.extend((0..5).map(|k| format!("{:.1}", b[k] / a[k])));
                row.push(format!("{:.1}", sum(b) / sum(a)));
                row
            })
            .collect()
    };
    if sizes.len() > 1 {
        let mut header = vec!["sizes"];
        header.extend(STAGES);
        header.push("total");
        println!("Ratios of the medians (goal for 100000 / 10000: ≤ 12 per stage)\n");
        table(&header, &ratio_rows(&med));
        // the other cores' load only ever adds time: the fastest run of
        // each is the estimate least moved by it
        let min: Vec<[f64; 5]> = all
            .iter()
            .map(|runs| {
                let mut m = [f64::INFINITY; 5];
                for t in runs {
                    for (mj, &tj) in m.iter_mut().zip(t) {
                        *mj = mj.min(tj);
                    }
                }
                m
            })
            .collect();
        println!("Ratios of the fastest runs\n");
        table(&header, &ratio_rows(&min));
    }
}

fn main() {
    let shape = if common::flag("--tree") {
        Shape::Tree
    } else if common::flag("--newton") {
        Shape::Newton
    } else {
        Shape::Chain
    };
    if let Some(n) = common::arg("--write-chain") {
        let n: usize = n.parse().expect("--write-chain N FILE");
        let args: Vec<String> = std::env::args().collect();
        let i = args.iter().position(|a| a == "--write-chain").unwrap();
        let path = args.get(i + 2).expect("--write-chain N FILE");
        std::fs::write(path, chain_text(n, shape)).expect("write");
        eprintln!("wrote {path}");
        return;
    }
    if let Some(n) = common::arg("--one") {
        one(n.parse().expect("--one N"), shape);
        return;
    }
    if let Some(r) = common::arg("--fresh") {
        fresh(r.parse().expect("--fresh REPS"), shape);
        return;
    }
    let sizes: Vec<usize> = if let Some(n) = common::arg("--n") {
        n.split(',')
            .map(|x| x.parse().expect("--n N[,N...]"))
            .collect()
    } else if common::bench_mode() {
        vec![100, 1_000, 10_000, 100_000]
    } else {
        vec![100]
    };
    let mut rows = Vec::new();
    let mut times: Vec<[f64; 5]> = Vec::new();
    for &n in &sizes {
        let text = text_for(n, shape);
        let reps = if !common::bench_mode() {
            1
        } else if n <= 1_000 {
            15
        } else if n <= 10_000 {
            7
        } else {
            3
        };
        let (t, ns, nb) = run_median(&text, reps);
        let peak = if common::bench_mode() {
            peak_in_child(n, shape)
        } else {
            None
        };
        let total: f64 = t.iter().filter(|x| !x.is_nan()).sum();
        let mut row = vec![format!("{n}"), format!("{ns}")];
        row.extend(
            t.iter()
                .map(|&x| if x.is_nan() { "-".into() } else { fmt_time(x) }),
        );
        row.push(fmt_time(total));
        row.push(match peak {
            Some((p, base)) => {
                format!("{:.0} MB (+{:.0})", p as f64 / 1e6, (p - base) as f64 / 1e6)
            }
            None => "-".into(),
        });
        row.push(format!("{:.1} MB", nb as f64 / 1e6));
        rows.push(row);
        times.push(t);
        eprintln!("N = {n}: done");
    }
    println!("## Compile pipeline, {shape:?} of N mass–spring–damper cells (median of runs)\n");
    let mut header = vec!["N", "states"];
    header.extend(STAGES);
    header.extend(["total", "peak RSS (above start)", "Rust emitted"]);
    table(&header, &rows);
    if times.len() >= 2 {
        let mut ratio_rows = Vec::new();
        for w in 1..times.len() {
            let (a, b) = (&times[w - 1], &times[w]);
            let mut row = vec![format!("{} / {}", sizes[w], sizes[w - 1])];
            row.extend((0..5).map(|k| format!("{:.1}", b[k] / a[k])));
            let sum = |t: &[f64; 5]| -> f64 { t.iter().filter(|x| !x.is_nan()).sum() };
            let (ta, tb) = (sum(a), sum(b));
            row.push(format!("{:.1}", tb / ta));
            ratio_rows.push(row);
        }
        println!("Ratios of times (goal for 100000 / 10000: ≤ 12 per stage)\n");
        let mut header = vec!["sizes"];
        header.extend(STAGES);
        header.push("total");
        table(&header, &ratio_rows);
    }
}
