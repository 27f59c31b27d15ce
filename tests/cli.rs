//! End-to-end tests of the `bgc` command line: exit statuses, files written,
//! and results checked against closed-form solutions.

use std::process::Command;

mod common;

use common::{bgc, read_csv, run_within, tmp, write};

/// A damped oscillator with a closed-form solution:
/// m x'' + b x' + k x = 0, x(0) = x0: with m = 1, k = 4, b = 0.4,
/// x(t) = x0 e^{-0.2 t} (cos(wd t) + 0.2/wd sin(wd t)), wd = sqrt(4 - 0.04).
const OSC: &str = "\
param m = 1 [kg]
param k = 4 [N/m]
param b = 0.4 [N*s/m]
param x0 = 0.1 [m]
1 v
I mass = m
C spring = 1 / k { init q = x0 }
R damper = b
v -> mass
v -> spring
v -> damper
output x = q(spring)
sim { t_end = 5, dt_out = 0.01, solver = rodas, rtol = 1e-10, atol = 1e-12 }
";

fn osc_exact(t: f64) -> f64 {
    let wd = (4.0f64 - 0.04).sqrt();
    0.1 * (-0.2 * t).exp() * ((wd * t).cos() + 0.2 / wd * (wd * t).sin())
}

#[test]
fn run_writes_csv_matching_the_closed_form() {
    let model = write("osc.bg", OSC);
    let out = tmp("osc.csv");
    let st = bgc()
        .args([
            "run",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let (header, rows) = read_csv(&out);
    assert_eq!(header, vec!["t", "x"]);
    assert_eq!(rows.len(), 501);
    for r in &rows {
        assert!(
            (r[1] - osc_exact(r[0])).abs() < 1e-8,
            "t = {}: {} vs {}",
            r[0],
            r[1],
            osc_exact(r[0])
        );
    }
}

#[test]
fn every_solver_matches_the_closed_form() {
    let model = write("osc2.bg", OSC);
    for (solver, tol) in [
        ("rodas", 1e-7),
        ("dopri5", 1e-7),
        ("rk4", 1e-7),
        ("bdf", 1e-7),
        ("auto", 1e-7),
    ] {
        let out = tmp(&format!("osc_{solver}.csv"));
        let st = bgc()
            .args([
                "run",
                model.to_str().unwrap(),
                "--solver",
                solver,
                "--max-step",
                "0.001",
                "-o",
                out.to_str().unwrap(),
                "-q",
            ])
            .status()
            .unwrap();
        assert_eq!(st.code(), Some(0), "{solver}");
        let (_, rows) = read_csv(&out);
        let worst = rows
            .iter()
            .map(|r| (r[1] - osc_exact(r[0])).abs())
            .fold(0.0, f64::max);
        assert!(worst < tol, "{solver}: worst error {worst}");
    }
}

#[test]
fn set_overrides_a_parameter() {
    // with k = 16 the damped frequency changes: x(t) = x0 e^{-0.2t}(cos(wd t) + 0.2/wd sin(wd t)), wd = sqrt(16 - 0.04)
    let model = write("osc3.bg", OSC);
    let out = tmp("osc3.csv");
    let st = bgc()
        .args([
            "run",
            model.to_str().unwrap(),
            "--set",
            "k=16",
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let (_, rows) = read_csv(&out);
    let wd = (16.0f64 - 0.04).sqrt();
    for r in &rows {
        let exact = 0.1 * (-0.2 * r[0]).exp() * ((wd * r[0]).cos() + 0.2 / wd * (wd * r[0]).sin());
        assert!((r[1] - exact).abs() < 1e-8);
    }
}

#[test]
fn check_accepts_every_model() {
    for f in std::fs::read_dir("models")
        .unwrap()
        .chain(std::fs::read_dir("models/scenarios").unwrap())
    {
        let p = f.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("bg") {
            continue;
        }
        let o = bgc().args(["check", p.to_str().unwrap()]).output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}: {}",
            p.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stdout).contains(": ok ("));
    }
}

#[test]
fn model_errors_exit_1_with_a_located_diagnostic() {
    let model = write("bad.bg", "param m = 2 [kg]\nI mass = mm\n1 v\nv -> mass\n");
    let o = bgc()
        .args(["check", model.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.bg:2:"), "{err}");
    assert!(err.contains('^'), "{err}");
}

#[test]
fn usage_errors_exit_2() {
    let model = write("osc4.bg", OSC);
    let m = model.to_str().unwrap();
    for args in [
        vec!["run", m, "--solver", "euler"],
        vec!["run", m, "--set", "k"],
        vec!["run", m, "--set", "nope=3"],
        vec!["run", m, "-o", "x.txt"],
        vec!["run", m, "--vars", "y"],
        vec!["run", m, "--max-step=-1"],
        vec!["run", m, "--t-end=-1"],
        vec!["run", m, "--rtol=0"],
        vec!["frobnicate"],
    ] {
        let o = bgc().args(&args).output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!o.stderr.is_empty());
    }
}

#[test]
fn failed_simulation_exits_3_and_keeps_results() {
    // x' = 1, y' = sqrt(1 - x): y becomes NaN once x > 1 (t > 1).
    let model = write(
        "nan.bg",
        "state x = 0\nder(x) = 1\nstate y = 0\nder(y) = sqrt(1 - x)\noutput xo = x\n\
         sim { t_end = 3, dt_out = 0.1, solver = dopri5 }\n",
    );
    let out = tmp("nan.csv");
    let o = bgc()
        .args(["run", model.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("simulation failed"), "{err}");
    let (_, rows) = read_csv(&out);
    let last_t = rows.last().unwrap()[0];
    assert!(
        rows.len() >= 10 && last_t > 0.9 && last_t < 1.1,
        "{} rows, last t {last_t}",
        rows.len()
    );
}

#[test]
fn json_output_carries_the_run() {
    let model = write("osc5.bg", OSC);
    let out = tmp("osc.json");
    let st = bgc()
        .args([
            "run",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let text = v.to_string();
    assert!(text.contains("\"x\""), "{text}");
    assert!(text.contains("rodas"), "{text}");
}

#[test]
fn sweep_runs_a_grid() {
    let model = write("osc6.bg", OSC);
    let out = tmp("sweep.csv");
    let st = bgc()
        .args([
            "sweep",
            model.to_str().unwrap(),
            "--set",
            "k=4..16:3",
            "--set",
            "b=0.4,0.8",
            "--t-end",
            "1",
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 7, "{text}");
    assert!(lines[0].starts_with("run,k,b,x_end"), "{}", lines[0]);
    // run 1: k = 4, b = 0.4: x(1) from the closed form
    let cells: Vec<&str> = lines[1].split(',').collect();
    let x_end: f64 = cells[3].parse().unwrap();
    assert!(
        (x_end - osc_exact(1.0)).abs() < 1e-6,
        "{x_end} vs {}",
        osc_exact(1.0)
    );
}

#[test]
fn equations_and_compile_print_something_readable() {
    let o = bgc()
        .args(["equations", "models/scenarios/p1.bg"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("rig.nozzle.J.p"), "{s}");
    let o = bgc()
        .args(["causality", "models/scenarios/p1.bg"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("derivative causality: 3"), "{s}");
}

/// The README's main job: results and plot into a folder that does not exist yet.
#[test]
fn run_creates_the_output_folder() {
    let dir = tmp("fresh").join("out");
    let _ = std::fs::remove_dir_all(&dir);
    let (csv, png) = (dir.join("p1.csv"), dir.join("p1.png"));
    let st = bgc()
        .args(["run", "models/scenarios/p1.bg", "-q", "-o"])
        .arg(&csv)
        .arg("--plot")
        .arg(&png)
        .status()
        .unwrap();
    assert_eq!(st.code(), Some(0));
    let (header, rows) = read_csv(&csv);
    assert_eq!(
        header,
        vec!["t", "phi", "omega", "p1", "p2", "xv", "phi_ref", "dp"]
    );
    assert_eq!(rows.len(), 501);
    // the steady state of P1: phi reaches the 3 degree reference
    assert!((rows[500][1] - 3f64.to_radians()).abs() < 1e-6);
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
}

/// `--energy` on the damped oscillator: the stored change equals the closed
/// form's ½ k x² + ½ m v² at 5 s minus ½ k x0², no power is supplied, and the
/// balance closes; a nonlinear spring makes the sum say it is incomplete.
#[test]
fn energy_balance_of_the_oscillator() {
    let f = write("osc_energy.bg", OSC);
    let out = bgc().args(["run", "--energy"]).arg(&f).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let value = |label: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(label))
            .unwrap();
        line.split_whitespace()
            .find_map(|w| w.parse().ok())
            .unwrap()
    };
    let (x, h) = (osc_exact(5.0), 1e-6);
    let v = (osc_exact(5.0 + h) - osc_exact(5.0 - h)) / (2.0 * h);
    let expected = 0.5 * 4.0 * x * x + 0.5 * v * v - 0.5 * 4.0 * 0.1 * 0.1;
    let stored = value("stored (change)");
    assert!(
        (stored - expected).abs() < 1e-6 * 0.02,
        "{stored} vs {expected}"
    );
    assert_eq!(value("supplied"), 0.0);
    // dissipated = −stored up to the trapezoidal rule over 0.01 s samples
    assert!((value("dissipated") + expected).abs() < 1e-4 * 0.02);
    assert!(!text.contains("incomplete"), "{text}");

    let nonlinear = OSC.replace(
        "C spring = 1 / k { init q = x0 }",
        "C spring { e = k * q + k * q^3 / (x0 * x0); init q = x0 }",
    );
    let f = write("osc_energy_nl.bg", &nonlinear);
    let out = bgc().args(["run", "--energy"]).arg(&f).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("incomplete"));
}

/// `bgc plot` overlays the CSV results of two runs; bad input is a clear
/// error with the file and line, or the column and the columns there are.
#[test]
fn plot_overlays_runs_and_reports_bad_input() {
    let f = write("osc_plot.bg", OSC);
    let (a, b) = (tmp("plot_a.csv"), tmp("plot_b.csv"));
    for (out, k) in [(&a, "4"), (&b, "9")] {
        let st = bgc()
            .args(["run", "-q", "--set", &format!("k={k}"), "-o"])
            .arg(out)
            .arg(&f)
            .status()
            .unwrap();
        assert!(st.success());
    }
    let png = tmp("plots/overlay.png");
    let out = bgc()
        .arg("plot")
        .args([&a, &b])
        .args(["--labels", "k=4,k=9", "--vars", "x", "--model"])
        .arg(&f)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");

    let out = bgc()
        .arg("plot")
        .arg(&a)
        .args(["--vars", "nope", "-o"])
        .arg(tmp("never.png"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`nope` is not a column") && err.contains("t, x"),
        "{err}"
    );

    let bad = write("bad.csv", "t,x\n0,1\n0.1,oops\n");
    let out = bgc()
        .arg("plot")
        .arg(&bad)
        .arg("-o")
        .arg(tmp("never.png"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.csv:3: column `x`: `oops` is not a number"),
        "{err}"
    );
}

/// The options only a single run has (a plot, the energy balance, the native
/// build) are refused by `bgc sweep` as usage errors, not silently ignored.
#[test]
fn sweep_refuses_the_options_of_a_single_run() {
    let f = write("osc_sweep_opts.bg", OSC);
    for opt in [
        &["--plot", "x.png"][..],
        &["--x", "v"],
        &["--energy"],
        &["--native"],
    ] {
        let out = bgc()
            .args(["sweep", "--set", "m=1,2"])
            .args(opt)
            .arg(&f)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{opt:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(opt[0]), "{opt:?}: {err}");
        assert!(out.stdout.is_empty(), "{opt:?}: no run made");
    }
    // its table is CSV: a .json name is refused, not filled with CSV
    let json = tmp("sweep_table.json");
    let out = bgc()
        .args(["sweep", "--set", "m=1,2", "-o"])
        .arg(&json)
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("CSV"));
    assert!(!json.exists());
}

/// A sweep point whose values make the model singular fails in its row with
/// the validation message, as a single run would; the others still run.
#[test]
fn sweep_validates_every_point() {
    let f = write("osc_sweep_zero.bg", OSC);
    let out = bgc()
        .args(["sweep", "--set", "m=1,0"])
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows[1].ends_with(",ok"), "{text}");
    assert!(rows[2].contains("an inertance must be positive"), "{text}");
    // the good run's end value is the closed form's
    let x_end: f64 = rows[1].split(',').nth(2).unwrap().parse().unwrap();
    assert!((x_end - osc_exact(5.0)).abs() < 1e-7, "{x_end}");
}

/// Ctrl-C (a real SIGINT) during a sweep: the runs in progress stop, the
/// rest are skipped, the table is written with a row for every run, exit 130.
#[cfg(unix)]
#[test]
fn sweep_is_interrupted_by_sigint() {
    let out = tmp("sweep_interrupted.csv");
    let child = bgc()
        .args([
            "sweep",
            "models/scenarios/p1.bg",
            "-q",
            "--t-end",
            "500",
            "--set",
            "joint.k=1e5..2e5:4000",
            "-o",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // 4,000 runs of P1 over 500 s take about 150 s on two cores (400 runs
    // over 50 s took 1.4 s once the solvers got faster, and a sweep that ends
    // before the signal exits 0); interrupt once the handler is in
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let res = child.wait_with_output().unwrap();
    assert_eq!(
        res.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 4000);
    assert!(rows
        .iter()
        .any(|r| r.contains("interrupted") || r.contains("cancel")));
}

#[test]
fn run_says_which_lu_a_tree_of_cells_gets() {
    // 40 mass–spring–damper cells, cell i hanging from cell (i − 1) / 2: 80
    // states coupled as a tree (p_i–q_i, q_parent–p_i), so RODAS takes the
    // sparse LU with no fill: 2·79 entries in L and U
    let mut text = String::from("param k = 1e7 [N/m]\nSe F = 1\n");
    for i in 0..40 {
        let parent = if i == 0 {
            "F".to_string()
        } else {
            format!("n{}", (i - 1) / 2)
        };
        text.push_str(&format!(
            "1 v{i}\n0 n{i}\nI m{i} = 1\nR b{i} = 50\nC k{i} = 1 / k\n\
             {parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i} -> k{i}\n"
        ));
    }
    let model = write("tree40.bg", &text);
    let out = bgc()
        .args([
            "run",
            model.to_str().unwrap(),
            "--solver",
            "rodas",
            "--t-end",
            "1e-3",
        ])
        .args(["-o", tmp("tree40.csv").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("(sparse LU, 158 entries in L and U)"), "{err}");
}

#[test]
fn run_notes_when_an_explicit_method_is_stability_bound() {
    // p' = −(b/m) p with b/m = 1e4: after a millisecond the mode has died
    // out and Tsit5's steps sit at its stability limit h = 3.5/1e4 (about
    // 300 steps over 0.1 s, whatever the tolerance)
    let stiff = write(
        "stiff_decay.bg",
        "1 v\nI mass = 1e-4 { init p = 1 }\nR damper = 1\nv -> mass\nv -> damper\n\
         sim { t_end = 0.1, solver = tsit5 }\n",
    );
    let out = bgc()
        .args(["run", stiff.to_str().unwrap()])
        .args(["-o", tmp("stiff_decay.csv").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("at its stability limit"), "{err}");
    assert!(err.contains("--solver rodas"), "{err}");
    // the oscillator (|λ| = 2 s⁻¹) is not stiff: no note
    let osc = write("osc_tsit5.bg", OSC);
    let out = bgc()
        .args(["run", osc.to_str().unwrap(), "--solver", "tsit5"])
        .args(["-o", tmp("osc_tsit5.csv").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("stability limit"), "{err}");
}

#[test]
fn a_closed_stdout_ends_quietly() {
    // `bgc compile big.bg | head -c 10`: about 1 MB of Rust into a pipe
    // whose reader leaves after 10 bytes
    let mut text = String::from("Se F = 1\n");
    for i in 0..3000 {
        let parent = if i == 0 {
            "F".to_string()
        } else {
            format!("n{}", i - 1)
        };
        text.push_str(&format!(
            "1 v{i}\n0 n{i}\nI m{i} = 1\nR b{i} = 50\nC k{i} = 1e-7\n\
             {parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i} -> k{i}\n"
        ));
    }
    let model = write("chain3000.bg", &text);
    let mut child = bgc()
        .args(["compile", model.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut head = [0u8; 10];
    std::io::Read::read_exact(child.stdout.as_mut().unwrap(), &mut head).unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

/// The user guide's first model, checked as the guide shows it: `bgc check
/// msd.bg` prints the summary line the guide prints.
#[test]
fn the_guides_check_output_is_true() {
    let guide = std::fs::read_to_string("docs/guide.md").unwrap();
    let start = guide.find("```bg\n").unwrap() + 6;
    let model = &guide[start..start + guide[start..].find("```").unwrap()];
    let shown = guide
        .lines()
        .skip_while(|l| *l != "$ bgc check msd.bg")
        .nth(1)
        .expect("the guide's `bgc check msd.bg` example");
    let dir = tmp("guide");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("msd.bg"), model).unwrap();
    let out = bgc()
        .current_dir(&dir)
        .args(["check", "msd.bg"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim_end(), shown);
}

/// The oscillator with its compliance derived from the stiffness.
const OSC_DERIVED: &str = "\
param m = 1 [kg]
param k = 4 [N/m]
param c = 1 / k
param b = 0.4 [N*s/m]
param x0 = 0.1 [m]
1 v
I mass = m
C spring = c { init q = x0 }
R damper = b
v -> mass
v -> spring
v -> damper
output x = q(spring)
sim { t_end = 2, dt_out = 0.01, solver = rodas, rtol = 1e-10, atol = 1e-12 }
";

/// A sweep sets each point once on the parameter table and reuses the
/// compiled program: its rows are the runs `bgc run --set` makes one by one,
/// bit for bit, whether it sweeps a derived parameter (`c`, whose definition
/// the value replaces), a base one (`b`) or an input of a derived one (`k`).
#[test]
fn sweep_rows_are_the_runs_of_run_set() {
    let f = write("osc_derived.bg", OSC_DERIVED);
    for (sweep_axes, runs) in [
        (
            vec!["c=0.25,0.125", "b=0.4,0.8"],
            vec![
                ["c=0.25", "b=0.4"],
                ["c=0.25", "b=0.8"],
                ["c=0.125", "b=0.4"],
                ["c=0.125", "b=0.8"],
            ],
        ),
        (
            vec!["k=4,8", "b=0.4,0.8"],
            vec![
                ["k=4", "b=0.4"],
                ["k=4", "b=0.8"],
                ["k=8", "b=0.4"],
                ["k=8", "b=0.8"],
            ],
        ),
    ] {
        let mut cmd = bgc();
        cmd.arg("sweep").arg(&f).arg("-q");
        for a in &sweep_axes {
            cmd.args(["--set", a]);
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        let table = String::from_utf8(out.stdout).unwrap();
        let rows: Vec<&str> = table.lines().skip(1).collect();
        assert_eq!(rows.len(), runs.len(), "{table}");
        for (k, (row, sets)) in rows.iter().zip(&runs).enumerate() {
            let csv = tmp(&format!("osc_derived_run_{}_{k}.csv", sweep_axes[0]));
            let mut cmd = bgc();
            cmd.arg("run").arg(&f).arg("-q").arg("-o").arg(&csv);
            for s in sets {
                cmd.args(["--set", s]);
            }
            assert_eq!(cmd.status().unwrap().code(), Some(0));
            let (_, traj) = read_csv(&csv);
            let x: Vec<f64> = traj.iter().map(|r| r[1]).collect();
            let end = *x.last().unwrap();
            let min = x.iter().copied().fold(f64::INFINITY, f64::min);
            let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let values: Vec<&str> = sets.iter().map(|s| &s[2..]).collect();
            let expected = format!("{},{},{end},{min},{max},ok", k + 1, values.join(","));
            assert_eq!(*row, expected, "{table}");
        }
    }
}

#[test]
fn column_flags_are_checked_before_the_run() {
    // a run of 1e9 RK4 steps: a check made after it would never come
    let model = write("long.bg", &OSC.replace("t_end = 5", "t_end = 1e4"));
    let out = tmp("long.csv");
    let png = tmp("long.png");
    let (m, o, p) = (
        model.to_str().unwrap(),
        out.to_str().unwrap(),
        png.to_str().unwrap(),
    );
    let slow = ["--solver", "rk4", "--max-step", "1e-5"];
    let cases: [(&[&str], &str); 3] = [
        (
            &["run", m, "-o", o, "--vars", "xx"],
            "`--vars xx`: no such column (did you mean `x`?)",
        ),
        (
            &["run", m, "--plot", p, "--x", "nope"],
            "`--x nope`: no such column",
        ),
        (
            &["run", m, "-o", o, "--x", "x"],
            "`--x` chooses the horizontal axis of `--plot`",
        ),
    ];
    for (args, message) in cases {
        let args: Vec<&str> = args.iter().chain(&slow).copied().collect();
        let mut cmd = bgc();
        cmd.args(&args);
        let o = run_within(cmd, 20.0).expect("a check made after the run");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
    assert!(!out.exists() && !png.exists());
}
