//! Graphviz DOT output of the bond graph, with causal strokes if known.
//!
//! Elements are labelled `KIND:name` (`C:c1`, `MTF:Tx`), junctions `0`/`1`
//! with their name in small type. A bond is drawn from `from` to `to` with
//! a half-arrow (`lvee`) at the head. The causal stroke is a bar (`tee`) at
//! the end that receives effort: `arrowhead="teelvee"` (the bar closest to
//! the node) when the stroke is at the head, `dir=both, arrowtail=tee`
//! when it is at the tail. Component instances are nested clusters
//! (`subgraph cluster_<k>_<instance>`) following `Node::instance`. The
//! output is deterministic (declaration order throughout).

use std::collections::BTreeMap;
use std::fmt::Write;

use bg_lang::ir::{FlatModel, NodeKind, Stroke};

use crate::types::CausalModel;

fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

fn local_name<'a>(name: &'a str, instance: &str) -> &'a str {
    if instance.is_empty() {
        return name;
    }
    name.strip_prefix(instance)
        .and_then(|r| r.strip_prefix('.'))
        .filter(|r| !r.is_empty())
        .unwrap_or(name)
}

fn node_line(model: &FlatModel, i: usize, indent: &str, out: &mut String) {
    let node = &model.nodes[i];
    let local = local_name(model.name(node.name), model.instance(node.name));
    let label = match node.kind {
        NodeKind::Zero | NodeKind::One => format!(
            "<<B>{}</B><BR/><FONT POINT-SIZE=\"8\">{}</FONT>>",
            node.kind.keyword(),
            html(local)
        ),
        k => quote(&format!("{}:{}", k.keyword(), local)),
    };
    let _ = writeln!(
        out,
        "{indent}n{i} [label={label}, tooltip={}];",
        quote(model.name(node.name))
    );
}

/// The bond graph as Graphviz DOT, with causal strokes when `causal` is given.
pub fn to_dot(model: &FlatModel, causal: Option<&CausalModel>) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "digraph {} {{", quote(&model.name));
    out.push_str("  rankdir=LR;\n");
    out.push_str("  node [shape=plaintext, fontname=\"Helvetica\", fontsize=12];\n");
    out.push_str("  edge [arrowhead=lvee, fontname=\"Helvetica\", fontsize=8];\n");

    // Instance tree: every prefix of every instance path is a cluster.
    let mut members: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (i, node) in model.nodes.iter().enumerate() {
        let inst = model.instance(node.name);
        members.entry(inst.to_string()).or_default().push(i);
        let mut p = inst;
        while let Some((parent, _)) = p.rsplit_once('.') {
            members.entry(parent.to_string()).or_default();
            p = parent;
        }
    }
    let keys: Vec<String> = members.keys().cloned().collect();
    let ids: BTreeMap<&str, usize> = keys
        .iter()
        .enumerate()
        .map(|(k, s)| (s.as_str(), k))
        .collect();
    let parent_of = |s: &str| -> String {
        s.rsplit_once('.')
            .map_or(String::new(), |(p, _)| p.to_string())
    };
    let mut children: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for k in &keys {
        if !k.is_empty() {
            children.entry(parent_of(k)).or_default().push(k.clone());
        }
    }
    // Iterative depth-first emission (no recursion on user-controlled depth).
    enum Step {
        Open(String, usize),
        Close(usize),
    }
    let mut stack: Vec<Step> = Vec::new();
    // Top level nodes first.
    if let Some(top) = members.get("") {
        for &i in top {
            node_line(model, i, "  ", &mut out);
        }
    }
    if let Some(ch) = children.get("") {
        for c in ch.iter().rev() {
            stack.push(Step::Open(c.clone(), 1));
        }
    }
    while let Some(step) = stack.pop() {
        match step {
            Step::Open(inst, depth) => {
                let indent = "  ".repeat(depth);
                let k = ids.get(inst.as_str()).copied().unwrap_or(0);
                let tag: String = inst
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                    .collect();
                let label = inst.rsplit('.').next().unwrap_or(&inst);
                let _ = writeln!(out, "{indent}subgraph cluster_{k}_{tag} {{");
                let _ = writeln!(out, "{indent}  label={};", quote(label));
                out.push_str(&indent);
                out.push_str(
                    "  style=rounded; color=gray60; fontname=\"Helvetica\"; fontsize=10;\n",
                );
                let inner = "  ".repeat(depth + 1);
                if let Some(ms) = members.get(&inst) {
                    for &i in ms {
                        node_line(model, i, &inner, &mut out);
                    }
                }
                stack.push(Step::Close(depth));
                if let Some(ch) = children.get(&inst) {
                    for c in ch.iter().rev() {
                        stack.push(Step::Open(c.clone(), depth + 1));
                    }
                }
            }
            Step::Close(depth) => {
                let _ = writeln!(out, "{}}}", "  ".repeat(depth));
            }
        }
    }

    let n = model.nodes.len();
    for (j, bond) in model.bonds.iter().enumerate() {
        if bond.from.idx() >= n || bond.to.idx() >= n {
            continue;
        }
        let stroke = causal.and_then(|c| c.strokes.get(j).copied());
        let attrs = match stroke {
            Some(Stroke::AtTo) => "arrowhead=teelvee".to_string(),
            Some(Stroke::AtFrom) => "dir=both, arrowtail=tee, arrowhead=lvee".to_string(),
            None => "arrowhead=lvee".to_string(),
        };
        let forced = if bond.forced.is_some() {
            ", penwidth=1.6"
        } else {
            ""
        };
        let _ = writeln!(
            out,
            "  n{} -> n{} [{attrs}{forced}, tooltip=\"bond #{j}\"];",
            bond.from.0, bond.to.0
        );
    }
    out.push_str("}\n");
    out
}
