//! `to_dot`: the Graphviz text of a bond graph, with and without causal
//! strokes (names quoted, instances as clusters).

use bg_causality::builder::Builder;
use bg_causality::{assign, to_dot};
use bg_lang::ir::NodeKind::*;

fn model() -> bg_lang::ir::FlatModel {
    let mut b = Builder::new("dot \"test\"");
    b.linear("F", Se, 1.0);
    b.instance("act");
    b.junction("v", One);
    b.linear("m", I, 1.0);
    b.instance("act.inner");
    b.linear("k", C, 1.0);
    b.linear("Tx", MTF, 1.0);
    b.instance("");
    b.junction("n", Zero);
    b.bond("F", "act.v");
    b.bond("act.v", "act.m");
    b.bond("act.v", "act.inner.k");
    b.bond("act.v", "act.inner.Tx");
    b.bond("act.inner.Tx", "n");
    b.linear("r", R, 1.0);
    b.bond("n", "r");
    b.finish()
}

#[test]
fn dot_output() {
    let m = model();
    let c = assign(&m).unwrap();
    let d = to_dot(&m, Some(&c));
    assert_eq!(d, to_dot(&m, Some(&c)), "deterministic");
    assert!(d.contains("label=\"C:k\""), "{d}");
    assert!(d.contains("label=\"MTF:Tx\""), "{d}");
    assert!(d.contains("<B>1</B>"), "{d}");
    assert!(d.contains("subgraph cluster_1_act {"), "{d}");
    assert!(d.contains("subgraph cluster_2_act_inner {"), "{d}");
    // F -> act.v: stroke at v (head); act.v -> act.inner.k: stroke at v (tail).
    assert!(d.contains("n0 -> n1 [arrowhead=teelvee"), "{d}");
    assert!(
        d.contains("n1 -> n3 [dir=both, arrowtail=tee, arrowhead=lvee"),
        "{d}"
    );
    let plain = to_dot(&m, None);
    assert!(!plain.contains("tee"));
    if std::process::Command::new("dot").arg("-V").output().is_ok() {
        for text in [d, plain] {
            use std::io::Write;
            let mut child = std::process::Command::new("dot")
                .arg("-Tsvg")
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            child
                .stdin
                .take()
                .unwrap()
                .write_all(text.as_bytes())
                .unwrap();
            let out = child.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                out.status.success() && err.trim().is_empty(),
                "dot rejected it: {err}\n{text}"
            );
        }
    }
}
