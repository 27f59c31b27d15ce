//! From a complete stroke assignment to a [`CausalModel`]: law directions,
//! storage causality with the dependencies of derivative elements, and the
//! algebraic loops (strongly connected components of the variable graph).

use bg_lang::diag::{codes, Diagnostic};
use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind, Stroke};

use crate::engine::recv_effort;
use crate::graph::Adjacency;
use crate::graph::BondGraph;
use crate::scap::integral_stroke;
use crate::types::{AlgebraicLoop, CausalModel, LawDirection, StorageCausality, TraceStep};

/// Variable index: `2 b` is the effort of bond b, `2 b + 1` its flow.
fn var(b: BondId, effort: bool) -> u32 {
    2 * b.0 + u32::from(!effort)
}

/// The dependency graph of the power variables: an edge d → v when the node
/// computing v needs d. Integral storage and sources compute from states and
/// inputs (no edges); derivative storage is left out as well (it is a
/// differentiation, handled by the equation generator, not an algebraic loop).
pub struct VarGraph {
    /// CSR: the dependencies of variable v are `deps[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    deps: Vec<u32>,
}

pub(crate) fn var_graph(m: &FlatModel, adj: &Adjacency, strokes: &[Stroke]) -> VarGraph {
    let recv = |b: BondId, n: NodeId| recv_effort(m, b, n, strokes[b.idx()]);
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(2 * strokes.len());
    for (i, &kind) in adj.kinds().iter().enumerate() {
        let p = NodeId::from(i);
        let bs = &adj[i];
        match kind {
            NodeKind::Zero => {
                if let Some(&s) = bs.iter().find(|&&b| recv(b, p)) {
                    for &b in bs.iter().filter(|&&b| b != s) {
                        edges.push((var(s, true), var(b, true)));
                        edges.push((var(b, false), var(s, false)));
                    }
                }
            }
            NodeKind::One => {
                if let Some(&s) = bs.iter().find(|&&b| !recv(b, p)) {
                    for &b in bs.iter().filter(|&&b| b != s) {
                        edges.push((var(s, false), var(b, false)));
                        edges.push((var(b, true), var(s, true)));
                    }
                }
            }
            NodeKind::TF | NodeKind::MTF => {
                if let [b1, b2] = bs[..] {
                    let (bi, bo) = if recv(b1, p) { (b1, b2) } else { (b2, b1) };
                    edges.push((var(bi, true), var(bo, true)));
                    edges.push((var(bo, false), var(bi, false)));
                }
            }
            NodeKind::GY | NodeKind::MGY => {
                if let [b1, b2] = bs[..] {
                    if recv(b1, p) {
                        edges.push((var(b1, true), var(b2, false)));
                        edges.push((var(b2, true), var(b1, false)));
                    } else {
                        edges.push((var(b1, false), var(b2, true)));
                        edges.push((var(b2, false), var(b1, true)));
                    }
                }
            }
            NodeKind::R | NodeKind::MR => {
                if let Some(&b) = bs.first() {
                    if recv(b, p) {
                        edges.push((var(b, true), var(b, false)));
                    } else {
                        edges.push((var(b, false), var(b, true)));
                    }
                }
            }
            _ => {}
        }
    }
    let nv = 2 * strokes.len();
    let mut start = vec![0u32; nv + 1];
    for &(_, v) in &edges {
        start[v as usize + 1] += 1;
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut deps = vec![0u32; edges.len()];
    for &(d, v) in &edges {
        deps[fill[v as usize] as usize] = d;
        fill[v as usize] += 1;
    }
    VarGraph { start, deps }
}

impl VarGraph {
    fn deps_of(&self, v: u32) -> &[u32] {
        let a = self.start[v as usize] as usize;
        let b = self.start[v as usize + 1] as usize;
        &self.deps[a..b]
    }
}

/// Strongly connected components with more than one variable, by an
/// iterative Tarjan over the dependency CSR (edges v → its dependencies;
/// reversing every edge leaves the components unchanged).
fn nontrivial_sccs(vg: &VarGraph, nv: usize) -> Vec<Vec<u32>> {
    const UNSEEN: u32 = u32::MAX;
    let mut index = vec![UNSEEN; nv];
    let mut low = vec![0u32; nv];
    let mut on_stack = vec![false; nv];
    let mut stack: Vec<u32> = Vec::new();
    let mut call: Vec<(u32, u32)> = Vec::new(); // (vertex, next dependency offset)
    let mut next = 0u32;
    let mut out = Vec::new();
    for root in 0..nv as u32 {
        if index[root as usize] != UNSEEN || vg.deps_of(root).is_empty() {
            continue;
        }
        call.push((root, 0));
        index[root as usize] = next;
        low[root as usize] = next;
        next += 1;
        stack.push(root);
        on_stack[root as usize] = true;
        while let Some(&mut (v, ref mut k)) = call.last_mut() {
            let deps = vg.deps_of(v);
            if (*k as usize) < deps.len() {
                let w = deps[*k as usize];
                *k += 1;
                if index[w as usize] == UNSEEN {
                    index[w as usize] = next;
                    low[w as usize] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w as usize] = true;
                    call.push((w, 0));
                } else if on_stack[w as usize] {
                    low[v as usize] = low[v as usize].min(index[w as usize]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u as usize] = low[u as usize].min(low[v as usize]);
                }
                if low[v as usize] == index[v as usize] {
                    if stack.last() == Some(&v) {
                        // a component of one vertex (nearly all of them):
                        // not a loop, and nothing to allocate
                        stack.pop();
                        on_stack[v as usize] = false;
                        continue;
                    }
                    let mut comp = Vec::new();
                    while let Some(w) = stack.pop() {
                        on_stack[w as usize] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    out.push(comp);
                }
            }
        }
    }
    out
}

/// The algebraic loops of an assignment, sorted by their first bond.
pub(crate) fn loops(
    m: &FlatModel,
    adj: &Adjacency,
    strokes: &[Stroke],
    vg: &VarGraph,
) -> Vec<AlgebraicLoop> {
    let nv = 2 * strokes.len();
    let mut out = Vec::new();
    for comp in nontrivial_sccs(vg, nv) {
        let mut bonds: Vec<BondId> = comp.iter().map(|v| BondId(v / 2)).collect();
        bonds.sort_unstable();
        bonds.dedup();
        let mut resistors: Vec<NodeId> = Vec::new();
        for &b in &bonds {
            let bond = m.bond(b);
            for n in [bond.from, bond.to] {
                if m.node(n).kind.is_resistor() && !resistors.contains(&n) {
                    resistors.push(n);
                }
            }
        }
        resistors.sort_unstable();
        let tear = resistors
            .first()
            .and_then(|r| adj[r.idx()].first().copied())
            .unwrap_or(bonds[0]);
        out.push(AlgebraicLoop {
            resistors,
            bonds,
            tear,
        });
    }
    out.sort_by_key(|l| l.bonds.first().copied());
    out
}

/// Follow the causal path backwards from the input of a derivative storage
/// element, through junctions and two-ports, to the integral-causality
/// storage elements whose states determine it.
fn depends(
    m: &FlatModel,
    strokes: &[Stroke],
    vg: &VarGraph,
    s: NodeId,
    b: BondId,
    is_int: &[bool],
) -> StorageCausality {
    // C in derivative causality receives effort, I receives flow.
    let input = var(b, m.node(s).kind == NodeKind::C);
    let mut seen = std::collections::HashSet::new();
    let mut queue = std::collections::VecDeque::from([input]);
    seen.insert(input);
    let mut depends_on = Vec::new();
    let mut path = Vec::new();
    while let Some(v) = queue.pop_front() {
        let bond_id = BondId(v / 2);
        if !path.contains(&bond_id) {
            path.push(bond_id);
        }
        let effort = v % 2 == 0;
        let bond = m.bond(bond_id);
        let receiver = match strokes[bond_id.idx()] {
            Stroke::AtTo => bond.to,
            Stroke::AtFrom => bond.from,
        };
        let producer = if effort {
            BondGraph::other(m, bond_id, receiver)
        } else {
            receiver
        };
        let k = m.node(producer).kind;
        if k.is_junction() || k.is_two_port() {
            for &d in vg.deps_of(v) {
                if seen.insert(d) {
                    queue.push_back(d);
                }
            }
        } else if k.is_storage() && is_int[producer.idx()] && !depends_on.contains(&producer) {
            depends_on.push(producer);
        }
    }
    depends_on.sort_unstable();
    StorageCausality::Derivative { depends_on, path }
}

/// The causal model of `strokes`; the bond graph `g` moves into it (its
/// petgraph and warnings, not copied).
pub(crate) fn finalize(
    m: &FlatModel,
    g: BondGraph,
    strokes: Vec<Stroke>,
    trace: Vec<TraceStep>,
    pre: Option<(VarGraph, Vec<AlgebraicLoop>)>,
) -> CausalModel {
    let adj = &g.adj;
    let n = m.nodes.len();
    let (vg, pre_loops) = match pre {
        Some((vg, l)) => (vg, Some(l)),
        None => (var_graph(m, adj, &strokes), None),
    };
    let mut direction = vec![None; n];
    let mut is_int = vec![false; n];
    for (i, &k) in adj.kinds().iter().enumerate() {
        if k.is_junction() || k.is_two_port() {
            continue;
        }
        let Some(&b) = adj[i].first() else { continue };
        let id = NodeId::from(i);
        direction[i] = Some(if recv_effort(m, b, id, strokes[b.idx()]) {
            LawDirection::FlowOut
        } else {
            LawDirection::EffortOut
        });
        if k.is_storage() {
            is_int[i] = strokes[b.idx()] == integral_stroke(m, adj, b, id);
        }
    }
    let mut storage = vec![None; n];
    for (i, &k) in adj.kinds().iter().enumerate() {
        if !k.is_storage() {
            continue;
        }
        let Some(&b) = adj[i].first() else { continue };
        storage[i] = Some(if is_int[i] {
            StorageCausality::Integral
        } else {
            depends(m, &strokes, &vg, NodeId::from(i), b, &is_int)
        });
    }
    let loops = match pre_loops {
        Some(l) => l,
        None => loops(m, adj, &strokes, &vg),
    };
    let mut warnings = g.warnings;
    warnings.extend(ignored_initial_values(m, &storage));
    CausalModel {
        graph: g.graph,
        strokes,
        storage,
        direction,
        loops,
        trace,
        warnings,
    }
}

/// A warning for each `init` on a storage element in derivative causality:
/// its energy variable follows from the states it depends on, so the value
/// given is not used.
fn ignored_initial_values(m: &FlatModel, storage: &[Option<StorageCausality>]) -> Vec<Diagnostic> {
    let mut warnings = Vec::new();
    for (i, s) in storage.iter().enumerate() {
        let Some(StorageCausality::Derivative { depends_on, .. }) = s else {
            continue;
        };
        let node = &m.nodes[i];
        let Some(init) = &node.init else { continue };
        let name = m.name(node.name);
        let variable = init.0.letter();
        let states: Vec<String> = depends_on
            .iter()
            .map(|&d| format!("`{}`", m.name(m.node(d).name)))
            .collect();
        let quantity = if node.kind == NodeKind::C {
            "displacement q"
        } else {
            "momentum p"
        };
        let (note, help) = if states.is_empty() {
            (
                format!("its {quantity} follows from the sources around it"),
                "remove this `init`".to_string(),
            )
        } else {
            let states = states.join(", ");
            (
                format!("its {quantity} follows from the state of {states}"),
                format!("set the initial value on {states} instead, or remove this `init`"),
            )
        };
        warnings.push(
            Diagnostic::warning(
                codes::INIT_IN_DERIVATIVE_CAUSALITY,
                format!(
                    "`init {variable}` of `{name}` is not used: `{name}` has derivative causality"
                ),
                node.span,
            )
            .with_label("derivative causality")
            .with_note(note)
            .with_help(help),
        );
    }
    warnings
}
