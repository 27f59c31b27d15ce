//! Human- and machine-readable views of a causal model:
//! `bgc causality` (table), `bgc causality --explain` (trace), `--json`.

use std::fmt::Write;

use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind, Stroke};
use serde_json::{json, Value};

use crate::types::{CausalModel, LawDirection, Rule, StorageCausality};

fn name(m: &FlatModel, n: NodeId) -> &str {
    m.nodes.get(n.idx()).map_or("?", |x| m.name(x.name))
}

fn desc(m: &FlatModel, n: NodeId) -> String {
    match m.nodes.get(n.idx()) {
        Some(x) => match x.kind {
            NodeKind::Zero => format!("0-junction `{}`", m.name(x.name)),
            NodeKind::One => format!("1-junction `{}`", m.name(x.name)),
            k => format!("{} `{}`", k.keyword(), m.name(x.name)),
        },
        None => "?".into(),
    }
}

fn stroke_node(m: &FlatModel, b: BondId, s: Stroke) -> NodeId {
    match (m.bonds.get(b.idx()), s) {
        (Some(bond), Stroke::AtTo) => bond.to,
        (Some(bond), Stroke::AtFrom) => bond.from,
        (None, _) => NodeId(u32::MAX),
    }
}

fn bond_text(m: &FlatModel, b: BondId) -> String {
    match m.bonds.get(b.idx()) {
        Some(bond) => format!("#{} `{} -> {}`", b.0, name(m, bond.from), name(m, bond.to)),
        None => format!("#{}", b.0),
    }
}

fn rule_text(m: &FlatModel, rule: &Rule, n: NodeId, c: &CausalModel) -> String {
    let k = m.nodes.get(n.idx()).map(|x| x.kind);
    match rule {
        Rule::Source => {
            let what = if k.is_some_and(|k| k.is_flow_source()) { "flow" } else { "effort" };
            format!("source: {} imposes {what}", desc(m, n))
        }
        Rule::UserForced => "stroke forced in the model".into(),
        Rule::FixedLaw => format!("the law of {} can only be evaluated this way", desc(m, n)),
        Rule::Propagated => format!("propagated through {}", desc(m, n)),
        Rule::PreferredIntegral => format!("integral causality chosen for {}", desc(m, n)),
        Rule::ForcedDerivative => format!(
            "{} put in derivative causality (integral causality would leave no consistent assignment)",
            desc(m, n)
        ),
        Rule::Resistor => {
            let d = match c.direction.get(n.idx()).copied().flatten() {
                Some(LawDirection::EffortOut) => " (computes its effort)",
                Some(LawDirection::FlowOut) => " (computes its flow)",
                None => "",
            };
            format!("causality chosen for {}{d}", desc(m, n))
        }
        Rule::Arbitrary => "arbitrary choice, to break a zero-order (algebraic) loop".into(),
    }
}

/// The order in which strokes were placed and why (`bgc causality --explain`),
/// followed by the summary of [`table`].
pub fn explain(model: &FlatModel, causal: &CausalModel) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "causality of `{}`: {} bonds, strokes placed in this order:",
        model.name,
        model.bonds.len()
    );
    let width = causal.trace.len().to_string().len();
    for (i, step) in causal.trace.iter().enumerate() {
        let at = stroke_node(model, step.bond, step.stroke);
        let _ = writeln!(
            out,
            "{:>width$}. bond {}: stroke at `{}` — {}",
            i + 1,
            bond_text(model, step.bond),
            name(model, at),
            rule_text(model, &step.rule, step.node, causal)
        );
    }
    out.push('\n');
    out.push_str(&summary(model, causal));
    out
}

fn summary(model: &FlatModel, causal: &CausalModel) -> String {
    let mut out = String::new();
    let states: Vec<NodeId> = causal.integral_states().collect();
    let _ = writeln!(out, "states (integral causality): {}", states.len());
    for s in &states {
        let var = if model
            .nodes
            .get(s.idx())
            .is_some_and(|x| x.kind == NodeKind::C)
        {
            "q"
        } else {
            "p"
        };
        let _ = writeln!(out, "  {var}({})", name(model, *s));
    }
    let der: Vec<NodeId> = causal.derivative_storage().collect();
    let _ = writeln!(out, "derivative causality: {}", der.len());
    for d in &der {
        if let Some(Some(StorageCausality::Derivative { depends_on, path })) =
            causal.storage.get(d.idx())
        {
            let deps: Vec<String> = depends_on
                .iter()
                .map(|n| format!("`{}`", name(model, *n)))
                .collect();
            let p: Vec<String> = path.iter().map(|b| format!("#{}", b.0)).collect();
            let on = if deps.is_empty() {
                "no state (sources only)".to_string()
            } else {
                deps.join(", ")
            };
            let _ = writeln!(
                out,
                "  `{}` depends on {on} (via bonds {})",
                name(model, *d),
                p.join(" ")
            );
        }
    }
    let _ = writeln!(out, "algebraic loops: {}", causal.loops.len());
    for (i, l) in causal.loops.iter().enumerate() {
        let rs: Vec<String> = l
            .resistors
            .iter()
            .map(|n| format!("`{}`", name(model, *n)))
            .collect();
        let bs: Vec<String> = l.bonds.iter().map(|b| format!("#{}", b.0)).collect();
        let _ = writeln!(
            out,
            "  loop {}: resistors {}; bonds {}; tear bond {}",
            i + 1,
            if rs.is_empty() {
                "(none)".to_string()
            } else {
                rs.join(", ")
            },
            bs.join(" "),
            bond_text(model, l.tear)
        );
    }
    out
}

/// A readable table: per bond its ends, the stroke and the side imposing
/// effort; then the states, the derivative-causality elements with what
/// they depend on, and the algebraic loops.
pub fn table(model: &FlatModel, causal: &CausalModel) -> String {
    let header = ["bond", "from", "to", "stroke at", "effort from"];
    let mut rows: Vec<[String; 5]> = Vec::with_capacity(model.bonds.len());
    for (j, bond) in model.bonds.iter().enumerate() {
        let b = BondId::from(j);
        let (at, giver) = match causal.stroke(b) {
            Some(Stroke::AtTo) => (name(model, bond.to), name(model, bond.from)),
            Some(Stroke::AtFrom) => (name(model, bond.from), name(model, bond.to)),
            None => ("?", "?"),
        };
        rows.push([
            format!("#{j}"),
            name(model, bond.from).to_string(),
            name(model, bond.to).to_string(),
            at.to_string(),
            giver.to_string(),
        ]);
    }
    let mut w = header.map(|h| h.chars().count());
    for r in &rows {
        for (i, c) in r.iter().enumerate() {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let mut out = String::new();
    let line = |cells: [&str; 5], out: &mut String| {
        let mut s = String::new();
        for (i, c) in cells.iter().enumerate() {
            let pad = w[i].saturating_sub(c.chars().count());
            s.push_str(c);
            if i + 1 < cells.len() {
                s.push_str(&" ".repeat(pad + 2));
            }
        }
        out.push_str(s.trim_end());
        out.push('\n');
    };
    line(header, &mut out);
    let rule: Vec<String> = w.iter().map(|&n| "-".repeat(n)).collect();
    line([&rule[0], &rule[1], &rule[2], &rule[3], &rule[4]], &mut out);
    for r in &rows {
        line([&r[0], &r[1], &r[2], &r[3], &r[4]], &mut out);
    }
    out.push('\n');
    out.push_str(&summary(model, causal));
    out
}

fn rule_key(r: &Rule) -> &'static str {
    match r {
        Rule::Source => "source",
        Rule::UserForced => "user_forced",
        Rule::FixedLaw => "fixed_law",
        Rule::Propagated => "propagated",
        Rule::PreferredIntegral => "preferred_integral",
        Rule::ForcedDerivative => "forced_derivative",
        Rule::Resistor => "resistor",
        Rule::Arbitrary => "arbitrary",
    }
}

/// The causal model as JSON (`bgc causality --json`). Nodes by name.
pub fn to_json(model: &FlatModel, causal: &CausalModel) -> Value {
    let n = |id: NodeId| Value::String(name(model, id).to_string());
    let bonds: Vec<Value> = model
        .bonds
        .iter()
        .enumerate()
        .map(|(j, bond)| {
            let b = BondId::from(j);
            let s = causal.stroke(b);
            json!({
                "id": j,
                "from": n(bond.from),
                "to": n(bond.to),
                "stroke_at": s.map(|s| n(stroke_node(model, b, s))),
                "effort_from": causal.effort_giver(model, b).map(n),
                "forced": bond.forced.is_some(),
            })
        })
        .collect();
    let states: Vec<Value> = causal.integral_states().map(n).collect();
    let derivative: Vec<Value> = causal
        .storage
        .iter()
        .enumerate()
        .filter_map(|(i, s)| match s {
            Some(StorageCausality::Derivative { depends_on, path }) => Some(json!({
                "element": n(NodeId::from(i)),
                "depends_on": depends_on.iter().map(|&d| n(d)).collect::<Vec<_>>(),
                "path": path.iter().map(|b| b.0).collect::<Vec<_>>(),
            })),
            _ => None,
        })
        .collect();
    let directions: Vec<Value> = causal
        .direction
        .iter()
        .enumerate()
        .filter_map(|(i, d)| {
            d.map(|d| {
                json!({
                    "element": n(NodeId::from(i)),
                    "computes": match d { LawDirection::EffortOut => "effort", LawDirection::FlowOut => "flow" },
                })
            })
        })
        .collect();
    let loops: Vec<Value> = causal
        .loops
        .iter()
        .map(|l| {
            json!({
                "resistors": l.resistors.iter().map(|&r| n(r)).collect::<Vec<_>>(),
                "bonds": l.bonds.iter().map(|b| b.0).collect::<Vec<_>>(),
                "tear": l.tear.0,
            })
        })
        .collect();
    let trace: Vec<Value> = causal
        .trace
        .iter()
        .map(|t| {
            json!({
                "bond": t.bond.0,
                "stroke_at": n(stroke_node(model, t.bond, t.stroke)),
                "rule": rule_key(&t.rule),
                "node": n(t.node),
            })
        })
        .collect();
    json!({
        "model": model.name,
        "bonds": bonds,
        "states": states,
        "derivative": derivative,
        "directions": directions,
        "loops": loops,
        "trace": trace,
    })
}
