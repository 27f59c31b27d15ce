//! CSV / JSON writers and plots.

use bg_runtime::output::{csv_string, json_string};
use bg_runtime::{
    plot, simulate, write_csv, write_json, Method, OutputTimes, PlotLayout, PlotSpec, RunInfo,
    Series, SolverOptions,
};
use bg_testkit::models::{FnModel, Linear};
use std::path::PathBuf;

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bg-runtime-test-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run() -> (bg_runtime::SimResult, SolverOptions) {
    let o = SolverOptions::new(Method::Dopri5, 0.0, 3.0)
        .tol(1e-8, 1e-10)
        .output(OutputTimes::Every(0.5));
    (
        simulate(
            &Linear {
                analytic_jac: false,
            },
            &o,
        ),
        o,
    )
}

#[test]
fn csv_columns_and_atomic_write() {
    let (r, _) = run();
    let s = csv_string(&r.traj, &["b".into(), "s".into()]).unwrap();
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "t,b,s");
    assert_eq!(lines.len(), 1 + 7);
    assert!(lines[1].starts_with("0,0,1"));
    let all = csv_string(&r.traj, &[]).unwrap();
    assert!(all.starts_with("t,a,b,s\n"));
    assert!(csv_string(&r.traj, &["nope".into()]).is_err());

    let dir = tmpdir("csv");
    let path = dir.join("out.csv");
    write_csv(&path, &r.traj, &["a".into()]).unwrap();
    let back = std::fs::read_to_string(&path).unwrap();
    let mut rd = csv::Reader::from_reader(back.as_bytes());
    assert_eq!(rd.headers().unwrap(), vec!["t", "a"]);
    let rows: Vec<Vec<f64>> = rd
        .records()
        .map(|r| r.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 7);
    for row in &rows {
        assert_eq!(
            row[1],
            r.traj.column("a").unwrap()[rows.iter().position(|x| x == row).unwrap()]
        );
    }
    // no temporary files left behind
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["out.csv".to_string()]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn json_metadata_and_columns() {
    let (r, o) = run();
    let params = vec![("k".to_string(), 10.0), ("m".to_string(), 1.5)];
    let info = RunInfo {
        model: "linear",
        parameters: &params,
        options: &o,
    };
    let dir = tmpdir("json");
    let path = dir.join("out.json");
    write_json(&path, &r, &info, &["a".into()]).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["model"], "linear");
    assert_eq!(v["solver"], "dopri5");
    assert_eq!(v["parameters"][1]["name"], "m");
    assert_eq!(v["parameters"][1]["value"], 1.5);
    assert_eq!(v["options"]["rtol"], 1e-8);
    assert_eq!(v["stats"]["steps"], r.stats.steps);
    assert!(v["error"].is_null());
    assert_eq!(v["columns"][0]["name"], "t");
    assert_eq!(v["columns"][1]["name"], "a");
    assert_eq!(v["columns"][1]["values"].as_array().unwrap().len(), 7);
    std::fs::remove_dir_all(&dir).unwrap();

    // a failed run records its error
    let m = FnModel {
        name: "nan",
        names: vec!["x"],
        y0: vec![1.0],
        f: |t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = if t > 0.2 { f64::NAN } else { -y[0] };
            Ok(())
        },
        disc: vec![],
    };
    let o = SolverOptions::new(Method::Dopri5, 0.0, 1.0);
    let r = simulate(&m, &o);
    let info = RunInfo {
        model: "nan",
        parameters: &[],
        options: &o,
    };
    let s = json_string(&r, &info, &[]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    assert_eq!(v["error"]["kind"]["NonFinite"]["states"][0], "x");
    assert!(v["error"]["time"].as_f64().unwrap() > 0.19);
}

#[test]
fn png_and_svg_plots() {
    let (r, _) = run();
    let dir = tmpdir("plot");
    for (layout, series) in [
        (
            PlotLayout::Auto,
            vec![Series::new("a", "m"), Series::new("b", "m")],
        ),
        (
            PlotLayout::Auto,
            vec![Series::new("a", "m"), Series::new("s", "Pa")],
        ),
        (
            PlotLayout::Stacked,
            vec![Series::new("a", "m"), Series::new("b", "m")],
        ),
    ] {
        let mut spec = PlotSpec::new("linear test", series.clone());
        spec.layout = layout;
        let png = dir.join("p.png");
        plot(&png, &r.traj, &spec).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 10_000, "png only {} bytes", bytes.len());
        let svg = dir.join("p.svg");
        plot(&svg, &r.traj, &spec).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") || text.contains("<svg"));
        for s in &series {
            assert!(text.contains(&format!(">{}<", s.name)) || text.contains(&s.name));
        }
        assert!(text.contains("t [s]"));
        assert!(text.contains("polyline") || text.contains("path"));
    }
    assert!(plot(
        &dir.join("p.gif"),
        &r.traj,
        &PlotSpec::new("x", vec![Series::new("a", "")])
    )
    .is_err());
    assert!(plot(
        &dir.join("q.png"),
        &r.traj,
        &PlotSpec::new("x", vec![Series::new("zz", "")])
    )
    .is_err());
    // keep the last PNG around for inspection when asked
    if let Ok(keep) = std::env::var("BG_RUNTIME_KEEP_PLOT") {
        std::fs::copy(dir.join("p.png"), keep).unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
