//! Causal assignment on graphs built by hand (`bg_causality::builder`): the
//! textbook systems and the paper's circuits, algebraic loops, conflicts and
//! structural errors, the optimal assignment against SCAP, and the reports;
//! every assignment checked against the invariants of `bg_testkit::causality`.

use bg_causality::builder::Builder;
use bg_causality::{
    assign, explain, scap, table, to_json, CausalModel, LawDirection, StorageCausality,
};
use bg_lang::diag::Severity;
use bg_lang::ir::{FlatModel, NodeId, NodeKind::*, PortVar, Stroke};
use bg_testkit::causality::*;

/// The node a bond's causal stroke is at.
fn stroke_at(m: &FlatModel, c: &CausalModel, from: &str, to: &str) -> String {
    let f = m.find_node(from).unwrap();
    let t = m.find_node(to).unwrap();
    let j = m
        .bonds
        .iter()
        .position(|b| b.from == f && b.to == t)
        .unwrap();
    match c.strokes[j] {
        Stroke::AtTo => to.to_string(),
        Stroke::AtFrom => from.to_string(),
    }
}

/// The names of nodes.
fn names(m: &FlatModel, ids: impl IntoIterator<Item = NodeId>) -> Vec<String> {
    ids.into_iter()
        .map(|n| m.node_name(n).to_string())
        .collect()
}

/// What a storage element in derivative causality depends on.
fn deps_of(m: &FlatModel, c: &CausalModel, name: &str) -> Option<Vec<String>> {
    let n = m.find_node(name)?;
    match &c.storage[n.idx()] {
        Some(StorageCausality::Derivative { depends_on, path }) => {
            assert!(!path.is_empty());
            Some(names(m, depends_on.iter().copied()))
        }
        _ => None,
    }
}

fn states(m: &FlatModel, c: &bg_causality::CausalModel) -> Vec<String> {
    names(m, c.integral_states())
}
fn derivs(m: &FlatModel, c: &bg_causality::CausalModel) -> Vec<String> {
    names(m, c.derivative_storage())
}
fn dir(m: &FlatModel, c: &bg_causality::CausalModel, n: &str) -> LawDirection {
    c.direction[m.find_node(n).unwrap().idx()].unwrap()
}

fn msd() -> FlatModel {
    let mut b = Builder::new("msd");
    b.linear("F", Se, 1.0);
    b.junction("v", One);
    b.linear("mass", I, 2.0);
    b.linear("spring", C, 1e-3);
    b.linear("damper", R, 4.0);
    b.chain(&["F", "v", "mass"]);
    b.bond("v", "spring");
    b.bond("v", "damper");
    b.finish()
}

#[test]
fn mass_spring_damper() {
    let m = msd();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(stroke_at(&m, &c, "F", "v"), "v");
        assert_eq!(stroke_at(&m, &c, "v", "mass"), "mass");
        assert_eq!(stroke_at(&m, &c, "v", "spring"), "v");
        assert_eq!(stroke_at(&m, &c, "v", "damper"), "v");
        assert_eq!(states(&m, &c), ["mass", "spring"]);
        assert!(derivs(&m, &c).is_empty());
        assert!(c.loops.is_empty());
        assert_eq!(dir(&m, &c, "damper"), LawDirection::EffortOut);
        assert_eq!(dir(&m, &c, "mass"), LawDirection::FlowOut);
        assert_eq!(dir(&m, &c, "spring"), LawDirection::EffortOut);
    }
}

#[test]
fn rlc_series_and_parallel() {
    let mut b = Builder::new("series");
    b.linear("u", Se, 1.0);
    b.junction("i", One);
    b.linear("L", I, 1e-3);
    b.linear("Cap", C, 1e-6);
    b.linear("Res", R, 10.0);
    b.chain(&["u", "i", "L"]);
    b.bond("i", "Cap");
    b.bond("i", "Res");
    let m = b.finish();
    let c = assign(&m).unwrap();
    check(&m, &c);
    assert_eq!(states(&m, &c), ["L", "Cap"]);
    assert!(c.loops.is_empty());

    // Parallel, current-driven: the capacitor sets the voltage.
    let mut b = Builder::new("parallel");
    b.linear("is", Sf, 1.0);
    b.junction("u", Zero);
    b.linear("L", I, 1e-3);
    b.linear("Cap", C, 1e-6);
    b.linear("Res", R, 10.0);
    b.chain(&["is", "u", "L"]);
    b.bond("u", "Cap");
    b.bond("u", "Res");
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(stroke_at(&m, &c, "is", "u"), "is");
        assert_eq!(stroke_at(&m, &c, "u", "Cap"), "u");
        assert_eq!(stroke_at(&m, &c, "u", "L"), "L");
        assert_eq!(stroke_at(&m, &c, "u", "Res"), "Res");
        assert_eq!(dir(&m, &c, "Res"), LawDirection::FlowOut);
        assert_eq!(states(&m, &c), ["L", "Cap"]);
        assert!(c.loops.is_empty());
    }

    // Parallel, voltage-driven: the capacitor is in derivative causality.
    let mut b = Builder::new("parallel_v");
    b.linear("us", Se, 1.0);
    b.junction("u", Zero);
    b.linear("L", I, 1e-3);
    b.linear("Cap", C, 1e-6);
    b.chain(&["us", "u", "L"]);
    b.bond("u", "Cap");
    let m = b.finish();
    let c = assign(&m).unwrap();
    check(&m, &c);
    assert_eq!(states(&m, &c), ["L"]);
    assert_eq!(
        deps_of(&m, &c, "Cap"),
        Some(vec![]),
        "depends on the source only"
    );
}

#[test]
fn dc_motor() {
    let mut b = Builder::new("motor");
    b.linear("u", Se, 24.0);
    b.junction("i", One);
    b.linear("Ra", R, 1.0);
    b.linear("La", I, 1e-3);
    b.linear("K", GY, 0.1);
    b.junction("w", One);
    b.linear("J", I, 1e-4);
    b.linear("bf", R, 1e-5);
    b.chain(&["u", "i", "K", "w", "J"]);
    b.bond("i", "Ra");
    b.bond("i", "La");
    b.bond("w", "bf");
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(states(&m, &c), ["La", "J"]);
        // The armature current (flow) goes into the gyrator on both sides.
        assert_eq!(stroke_at(&m, &c, "i", "K"), "i");
        assert_eq!(stroke_at(&m, &c, "K", "w"), "w");
        assert_eq!(dir(&m, &c, "Ra"), LawDirection::EffortOut);
        assert!(c.loops.is_empty());
    }
}

fn cylinder(b: &mut Builder, with_sources: bool) {
    b.junction("n1", Zero);
    b.junction("n2", Zero);
    b.junction("v", One);
    b.linear("c1", C, 1e-13);
    b.linear("c2", C, 1e-13);
    b.linear("A1", TF, 2e-3);
    b.linear("A2", TF, 2e-3);
    b.linear("m_T", I, 5.0);
    b.explicit("friction", R, PortVar::E);
    let p = |s: &str, b: &Builder| -> String {
        let _ = b;
        s.to_string()
    };
    let _ = p;
    let last = bg_lang::ir::NodeId::from(b.model().nodes.len() - 1);
    let inst = if b.model().node_instance(last).is_empty() {
        String::new()
    } else {
        format!("{}.", b.model().node_instance(last))
    };
    let q = |s: &str| format!("{inst}{s}");
    b.bond(&q("n1"), &q("c1"));
    b.bond(&q("n2"), &q("c2"));
    b.chain(&[&q("n1"), &q("A1"), &q("v")]);
    b.chain(&[&q("v"), &q("A2"), &q("n2")]);
    b.bond(&q("v"), &q("m_T"));
    b.bond(&q("v"), &q("friction"));
    if with_sources {
        b.linear("qa", Sf, 1e-4);
        b.linear("qb", Sf, 1e-4);
        b.bond(&q("qa"), &q("n1"));
        b.bond(&q("n2"), &q("qb"));
    }
}

#[test]
fn two_chamber_cylinder() {
    let mut b = Builder::new("cyl");
    cylinder(&mut b, true);
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(states(&m, &c), ["c1", "c2", "m_T"]);
        assert_eq!(stroke_at(&m, &c, "qa", "n1"), "qa");
        assert_eq!(stroke_at(&m, &c, "n1", "A1"), "A1");
        assert_eq!(stroke_at(&m, &c, "A1", "v"), "v");
        assert_eq!(stroke_at(&m, &c, "v", "A2"), "v");
        assert_eq!(stroke_at(&m, &c, "A2", "n2"), "A2");
        // friction { e = ... } gets flow in, as written.
        assert_eq!(dir(&m, &c, "friction"), LawDirection::EffortOut);
        assert!(c.loops.is_empty());
    }
}

fn valve(b: &mut Builder) {
    b.linear("supply", Se, 21e6);
    b.linear("tank", Se, 0.0);
    for n in ["nP", "nT", "nA", "nB"] {
        b.junction(n, Zero);
    }
    for n in ["jPA", "jAT", "jPB", "jBT"] {
        b.junction(n, One);
    }
    for n in ["PA", "AT", "PB", "BT"] {
        b.explicit(n, MR, PortVar::F);
    }
    b.bond("supply", "nP");
    b.bond("nT", "tank");
    b.chain(&["nP", "jPA", "nA"]);
    b.chain(&["nA", "jAT", "nT"]);
    b.chain(&["nP", "jPB", "nB"]);
    b.chain(&["nB", "jBT", "nT"]);
    for (j, r) in [("jPA", "PA"), ("jAT", "AT"), ("jPB", "PB"), ("jBT", "BT")] {
        b.bond(j, r);
    }
}

#[test]
fn servo_valve_bridge() {
    let mut b = Builder::new("valve");
    valve(&mut b);
    b.linear("cA", C, 1e-13);
    b.linear("cB", C, 1e-13);
    b.bond("nA", "cA");
    b.bond("nB", "cB");
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(states(&m, &c), ["cA", "cB"]);
        for r in ["PA", "AT", "PB", "BT"] {
            assert_eq!(
                dir(&m, &c, r),
                LawDirection::FlowOut,
                "{r}: f = Q(e) as written"
            );
        }
        assert!(c.loops.is_empty(), "{:?}", c.loops);
        // Every R causality determined by propagation, none chosen.
        assert!(c
            .trace
            .iter()
            .all(|t| t.rule != bg_causality::Rule::Resistor
                && t.rule != bg_causality::Rule::Arbitrary));
    }
}

#[test]
fn rigidly_coupled_inertias() {
    let mut b = Builder::new("coupled");
    b.linear("F", Se, 1.0);
    b.junction("a", One);
    b.linear("m1", I, 5.0);
    b.linear("facing", TF, -1.0);
    b.junction("b", One);
    b.linear("m2", I, 3.0);
    b.chain(&["F", "a", "facing", "b", "m2"]);
    b.bond("a", "m1");
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(derivs(&m, &c).len(), 1);
        assert_eq!(states(&m, &c), ["m1"]);
        assert_eq!(deps_of(&m, &c, "m2"), Some(vec!["m1".to_string()]));
    }
}

/// The nozzle pendulum of Fig. 10 with the cylinder rod; `cylinder_first`
/// changes the declaration order (as in the flattened load simulator).
fn pendulum(cylinder_first: bool) -> FlatModel {
    let mut b = Builder::new("pendulum");
    if cylinder_first {
        cylinder(&mut b, false);
    }
    b.junction("rot", One);
    b.linear("J", I, 40.0);
    b.linear("spring", C, 1.0 / 1.15e5);
    b.linear("damper", R, 2000.0);
    b.junction("mx", One);
    b.junction("my", One);
    b.junction("arm", One);
    b.linear("mass_x", I, 120.0);
    b.linear("mass_y", I, 120.0);
    b.linear("gravity", Se, 1177.2);
    b.linear("Tx", MTF, 0.3);
    b.linear("Ty", MTF, 0.3);
    b.linear("Tarm", MTF, 0.5);
    b.bond("rot", "J");
    b.bond("rot", "spring");
    b.bond("rot", "damper");
    b.bond("mx", "mass_x");
    b.bond("my", "mass_y");
    b.bond("gravity", "my");
    b.chain(&["mx", "Tx", "rot"]);
    b.chain(&["my", "Ty", "rot"]);
    b.chain(&["arm", "Tarm", "rot"]);
    if !cylinder_first {
        cylinder(&mut b, false);
    }
    b.bond("v", "arm");
    b.finish()
}

#[test]
fn pendulum_fig10() {
    for first in [false, true] {
        let m = pendulum(first);
        let c = assign(&m).unwrap();
        check(&m, &c);
        let mut st = states(&m, &c);
        st.sort();
        assert_eq!(st, ["J", "c1", "c2", "spring"], "cylinder_first={first}");
        let mut d = derivs(&m, &c);
        d.sort();
        assert_eq!(d, ["m_T", "mass_x", "mass_y"]);
        for e in ["m_T", "mass_x", "mass_y"] {
            assert_eq!(deps_of(&m, &c, e), Some(vec!["J".to_string()]), "{e}");
        }
        let s = scap(&m).unwrap();
        check(&m, &s);
        assert_eq!(s.derivative_storage().count(), 3);
        if first {
            // SCAP in declaration order makes the rod mass the state instead.
            assert!(states(&m, &s).contains(&"m_T".to_string()));
        }
    }
}

#[test]
fn resistive_divider_has_one_loop() {
    let mut b = Builder::new("divider");
    b.linear("u", Se, 1.0);
    b.junction("j", One);
    b.linear("R1", R, 1.0);
    b.junction("n", Zero);
    b.linear("R2", R, 2.0);
    b.chain(&["u", "j", "n", "R2"]);
    b.bond("j", "R1");
    let m = b.finish();
    for c in [assign(&m).unwrap(), scap(&m).unwrap()] {
        check(&m, &c);
        assert_eq!(c.loops.len(), 1);
        let l = &c.loops[0];
        assert_eq!(names(&m, l.resistors.iter().copied()), ["R1", "R2"]);
        assert!(l.bonds.contains(&l.tear));
        assert_eq!(l.bonds.len(), 3, "j-n, j-R1, n-R2");
    }
}

#[test]
fn orifices_in_series_nonlinear_loop() {
    let mut b = Builder::new("orifices");
    b.linear("ps", Se, 21e6);
    b.junction("j1", One);
    b.explicit("o1", MR, PortVar::F);
    b.junction("nm", Zero);
    b.junction("j2", One);
    b.explicit("o2", MR, PortVar::F);
    b.linear("pt", Se, 0.0);
    b.chain(&["ps", "j1", "nm", "j2", "pt"]);
    b.bond("j1", "o1");
    b.bond("j2", "o2");
    let m = b.finish();
    let c = assign(&m).unwrap();
    check(&m, &c);
    assert_eq!(c.loops.len(), 1);
    assert_eq!(
        names(&m, c.loops[0].resistors.iter().copied()),
        ["o1", "o2"]
    );
    // Only one of the two can have effort in, as written.
    let flow_out = ["o1", "o2"]
        .iter()
        .filter(|r| dir(&m, &c, r) == LawDirection::FlowOut)
        .count();
    assert_eq!(flow_out, 1);
    let text = explain(&m, &c);
    assert!(text.contains("algebraic loops: 1"), "{text}");
}

#[test]
fn conflicting_effort_sources() {
    let mut b = Builder::new("conflict");
    b.linear("a", Se, 1.0);
    b.linear("b", Se, 2.0);
    b.junction("n", Zero);
    b.linear("r", R, 1.0);
    b.bond("a", "n");
    b.bond("b", "n");
    b.bond("n", "r");
    let m = b.finish();
    for res in [assign(&m), scap(&m)] {
        let d = res.unwrap_err();
        let e = d.iter().find(|d| d.is_error()).unwrap();
        assert_eq!(e.code, "E0610");
        assert!(
            e.message.contains("`a`") && e.message.contains("`b`"),
            "{}",
            e.message
        );
        assert!(e.message.contains("0-junction `n`"), "{}", e.message);
        assert_eq!(e.span, Some(Builder::node_span(2)));
        let spans: Vec<_> = e.labels.iter().map(|l| l.span).collect();
        assert!(spans.contains(&Builder::node_span(0)) && spans.contains(&Builder::node_span(1)));
        assert!(e.help.is_some());
    }
}

#[test]
fn conflicting_flow_sources_and_forced_stroke() {
    let mut b = Builder::new("conflict2");
    b.linear("q1", Sf, 1.0);
    b.linear("q2", Sf, 2.0);
    b.junction("v", One);
    b.linear("m", I, 1.0);
    b.chain(&["q1", "v", "m"]);
    b.bond("q2", "v");
    // A second, independent part with a forced stroke against its source.
    b.linear("u", Se, 1.0);
    b.junction("w", One);
    b.linear("k", C, 1.0);
    b.forced("u", "w", Stroke::AtFrom);
    b.bond("w", "k");
    let m = b.finish();
    let d = assign(&m).unwrap_err();
    let codes: Vec<_> = d.iter().map(|d| d.code).collect();
    assert!(
        codes.contains(&"E0610") && codes.contains(&"E0611"),
        "{codes:?}"
    );
    let e = d.iter().find(|d| d.code == "E0610").unwrap();
    assert!(
        e.message.contains("`q1`")
            && e.message.contains("`q2`")
            && e.message.contains("1-junction `v`"),
        "{}",
        e.message
    );
}

#[test]
fn forced_stroke_puts_storage_in_derivative() {
    let mut m = msd();
    let j = m
        .bonds
        .iter()
        .position(|b| m.node_name(b.to) == "spring")
        .unwrap();
    m.bonds[j].forced = Some(Stroke::AtTo);
    let c = assign(&m).unwrap();
    check(&m, &c);
    // The spring now sets the junction's flow: the mass follows it.
    assert_eq!(derivs(&m, &c), ["mass", "spring"]);
    assert_eq!(stroke_at(&m, &c, "v", "spring"), "spring");
    assert!(c
        .trace
        .iter()
        .any(|t| t.rule == bg_causality::Rule::UserForced));
}

#[test]
fn structural_errors_all_at_once() {
    let mut b = Builder::new("bad");
    b.linear("t", TF, 1.0); // one bond only
    b.junction("j", Zero);
    b.linear("lonely", C, 1.0); // no bond
    b.linear("g", GY, 1.0); // both bonds in
    b.junction("k", One);
    b.bond("j", "t");
    b.bond("j", "g");
    b.bond("k", "g");
    b.bond("k", "k"); // self
    b.bond("j", "nowhere"); // unknown node
    let m = b.finish();
    let d = assign(&m).unwrap_err();
    let mut codes: Vec<_> = d.iter().filter(|d| d.is_error()).map(|d| d.code).collect();
    codes.sort();
    assert_eq!(codes, ["E0600", "E0601", "E0602", "E0603", "E0604"]);
    let dangling = d.iter().find(|d| d.code == "E0602").unwrap();
    assert_eq!(dangling.span, Some(Builder::node_span(2)));
}

#[test]
fn warnings_single_bond_junction_and_undriven_part() {
    let mut b = Builder::new("warn");
    b.linear("u", Se, 1.0);
    b.junction("j", One);
    b.linear("m", I, 1.0);
    b.junction("stub", Zero);
    b.chain(&["u", "j", "m"]);
    b.bond("j", "stub");
    // An undriven part: two resistors on a junction.
    b.junction("z", Zero);
    b.linear("r1", R, 1.0);
    b.linear("r2", R, 1.0);
    b.bond("z", "r1");
    b.bond("z", "r2");
    let m = b.finish();
    let c = assign(&m).unwrap();
    check(&m, &c);
    let codes: Vec<_> = c.warnings.iter().map(|d| d.code).collect();
    assert_eq!(codes, ["W0601", "W0602"]);
    assert!(c.warnings.iter().all(|d| d.severity == Severity::Warning));
}

/// K(4,3) between 0-junctions x1..x4 and 1-junctions p, q, r with an I on
/// p and a C on x4: SCAP takes p's inertia first and has no look-ahead.
#[test]
fn optimal_beats_scap_without_lookahead() {
    let mut b = Builder::new("k43");
    for x in ["x1", "x2", "x3", "x4"] {
        b.junction(x, Zero);
    }
    for p in ["p", "q", "r"] {
        b.junction(p, One);
    }
    b.linear("Ip", I, 1.0);
    b.linear("C4", C, 1.0);
    b.bond("p", "Ip");
    b.bond("x4", "C4");
    for x in ["x1", "x2", "x3", "x4"] {
        for p in ["p", "q", "r"] {
            b.bond(x, p);
        }
    }
    let m = b.finish();
    let c = assign(&m).unwrap();
    check(&m, &c);
    assert_eq!(states(&m, &c), ["C4"]);
    match scap(&m) {
        Ok(s) => {
            check(&m, &s);
            assert!(s.derivative_storage().count() >= c.derivative_storage().count());
        }
        Err(d) => assert_eq!(d[0].code, "E0614"),
    }
}

#[test]
fn reports() {
    let m = pendulum(false);
    let c = assign(&m).unwrap();
    let t = table(&m, &c);
    assert!(t.starts_with("bond"), "{t}");
    assert!(t.contains("states (integral causality): 4"), "{t}");
    assert!(t.contains("`mass_x` depends on `J`"), "{t}");
    let e = explain(&m, &c);
    assert!(e.contains("source: Se `gravity` imposes effort"), "{e}");
    assert!(e.contains("integral causality chosen for I `J`"), "{e}");
    let j = to_json(&m, &c);
    assert_eq!(j["states"].as_array().unwrap().len(), 4);
    assert_eq!(j["derivative"].as_array().unwrap().len(), 3);
    assert_eq!(j["bonds"].as_array().unwrap().len(), m.bonds.len());
}

#[test]
fn empty_and_garbage_models_do_not_panic() {
    let m = FlatModel::default();
    let c = assign(&m).unwrap();
    assert!(c.strokes.is_empty());
    let _ = bg_causality::to_dot(&m, Some(&c));
    let _ = table(&m, &c);
    // A causal model from another model.
    let other = msd();
    let _ = table(&m, &assign(&other).unwrap());
}
