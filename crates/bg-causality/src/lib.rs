//! `bg-causality`: causal analysis of a flat bond graph.
//!
//! Takes a [`bg_lang::ir::FlatModel`], builds the bond graph on petgraph
//! ([`build`]: node i ↔ `NodeId(i)`, edge j ↔ `BondId(j)`), validates its
//! structure, and assigns a causal stroke to every bond. Hands on a
//! [`CausalModel`]: a stroke per bond, the causality of every storage
//! element (integral, or derivative with the states it depends on and the
//! causal path), the direction in which each one-port's law is evaluated,
//! the algebraic loops, and a trace of why each stroke was placed.
//!
//! Public API: [`build`], [`scap`], [`assign`] (the default), [`explain`],
//! [`table`], [`to_json`], [`to_dot`], the [`builder`] and [`synthetic`]
//! modules, and the types in [`types`].
//!
//! # Conventions
//! A stroke marks the end that receives effort. Se: stroke away from it;
//! Sf: stroke at it. 0-junction: it receives effort on exactly one bond;
//! 1-junction: it receives flow on exactly one bond (stroke at the junction
//! on all others). TF/MTF: stroke at the TF on exactly one of its bonds.
//! GY/MGY: both strokes at it or both away. C integral: stroke away from C
//! (`EffortOut`); I integral: stroke at I (`FlowOut`). R: either; a
//! nonlinear law written `{ f = ... }` prefers effort in, `{ e = ... }` flow
//! in, a linear R (`Param`) is evaluated as e = R f. The written direction
//! is a preference only (the code generator inverts laws), never an error.
//! The TF law itself is documented in `bg_lang::ir::Law`.
//!
//! # SCAP ([`scap`])
//! 20-sim's order: (a) sources and user-forced strokes, each propagated
//! through junctions and two-ports by a worklist (each bond stroked once; a
//! node whose special bond is decided forces all others, a node with all but
//! one bond decided and none special forces the last; see `engine`);
//! (b) integral causality for C and I, one at a time in declaration order,
//! each propagated — a storage element whose bond got stroked by propagation
//! the wrong way is in derivative causality, and a choice that leads to a
//! conflict is undone and replaced by derivative causality; (c) R elements
//! (written law direction first), propagated; (d) any bond still open
//! (zero-order loops between R's): an arbitrary stroke, propagated. Loops
//! are then the strongly connected components of the variable dependency
//! graph (see below). SCAP has no look-ahead: its result depends on the
//! order, and it can reach a dead end (`E0314`) where [`assign`] cannot.
//!
//! # Optimal assignment ([`assign`])
//! Causality is a matching problem. Give each bond end a type τ so that the
//! bond is *special* at a node iff (the node receives effort) XOR τ: a
//! 0-junction's special bond is the one it receives effort on, a
//! 1-junction's the one it receives flow on, a TF's the one it receives
//! effort on, a GY's first bond if it receives effort there or its second if
//! it receives flow there; for one-ports τ is chosen so that special means
//! integral for C and I, and the required causality for sources. Every
//! junction and two-port then needs exactly one special bond. Build the
//! graph H: a vertex per node; a bond whose two ends have different τ is an
//! edge (special at both ends or neither), a bond with equal τ is a path
//! through a new "virtual" vertex (special at exactly one end). A complete
//! causal assignment is exactly a matching of H that covers every *required*
//! vertex (junctions, two-ports, sources, virtual vertices; forced strokes
//! fix or forbid edges); storage leaves that are covered are integral.
//!
//! The sets of vertices coverable by one matching are the independent sets
//! of a matroid (the matching matroid, Edmonds–Fulkerson); contracting it by
//! the required set gives a matroid whose independent sets are exactly the
//! sets of storage elements that can be *simultaneously* integral. So the
//! greedy algorithm is optimal: offer integral causality to the storage
//! elements one at a time and accept each for which a matching covering the
//! required set, the accepted ones and it exists. The test is an
//! alternating-path search from the element's leaf in the current matching
//! ending at an unmatched vertex or at an unprotected matched one (a leaf
//! not yet accepted, which loses its partner): by the symmetric-difference
//! argument such a path exists iff the larger set is coverable. Every basis
//! of a matroid has the same size, so the result has the fewest derivative
//! elements the graph allows, whatever the order; the order (storage on
//! junctions with the most two-port bonds first, then declaration order)
//! only picks *which* maximal set: e.g. for the nozzle pendulum the rotation
//! J becomes the state and the masses tied to it by MTFs follow it. The
//! starting matching is SCAP's result when SCAP completes (so the search is
//! usually O(1) per element; a 100 000-cell chain, 500 000 bonds, takes
//! about 0.3 s in release, all stages included), else
//! it is built by the same searches from the required vertices — a required
//! vertex that cannot be covered is a real conflict (`E0313`).
//!
//! Exactness of the path search holds when H is bipartite, which is the case
//! unless a cycle of the bond graph passes through an odd number of
//! gyrators (H's 2-colouring flips at each GY); there the search (which does
//! not shrink blossoms) may miss a path (in the property tests: 4 of 1 800
//! brute-forced random graphs with gyrators). The result is still a valid
//! assignment, and as a safeguard [`assign`] returns SCAP's if that has
//! fewer derivative elements.
//!
//! Then R elements with a written law direction get it when some matching
//! keeping every state allows it (same search). Algebraic loops are the
//! nontrivial strongly connected components of the dependency graph of the
//! power variables (each computed by one end of its bond; integral storage
//! and sources depend on nothing, derivative storage is left to the
//! equation generator). Loops are reduced by re-orienting the R's on them
//! (an alternating-path re-orientation keeping every state) whenever that
//! lowers the count (fewer loops take precedence over law direction). This
//! step is a local improvement: it never adds a loop and removes every
//! loop that a single R re-orientation can remove. The final assignment is
//! replayed through the SCAP stages so its trace reads the same way.
//!
//! # Diagnostics
//! `E0300`–`E0304`, `W0301`, `W0302`: structure (see [`build`]).
//! `E0310`: conflicting sources (e.g. two Se on one 0-junction, two Sf on
//! one 1-junction, Se bonded to Se), naming the elements; `E0311`: a forced
//! stroke that cannot hold; `E0313`: no causal assignment exists;
//! `E0314`: SCAP dead end ([`scap`] only).
//!
//! Invariants of a returned `CausalModel` (checked by property tests):
//! every 0-junction has exactly one bond imposing effort on it, every
//! 1-junction exactly one bond imposing flow; every TF/MTF passes effort
//! one way and flow the other, every GY/MGY imposes the same variable on
//! both bonds; sources have their required causality. Nothing here panics
//! on any `FlatModel`: invalid indices are diagnostics.

mod analysis;
pub mod builder;
mod dot;
mod engine;
pub mod graph;
mod optimal;
mod report;
mod scap;
pub mod synthetic;
pub mod types;

pub use dot::to_dot;
pub use graph::{build, BondGraph};
pub use report::{explain, table, to_json};
pub use types::*;

use bg_lang::diag::{codes, Diagnostic};
use bg_lang::ir::{BondId, FlatModel, NodeId, Stroke};

use optimal::Matching;
use scap::{Plan, StagedErr};

fn with_warnings(mut d: Vec<Diagnostic>, g: &BondGraph) -> Vec<Diagnostic> {
    d.extend(g.warnings.iter().cloned());
    d
}

/// Causality by SCAP, in 20-sim's priority order, choices in declaration
/// order (for comparison and `--explain`; [`assign`] is the default).
pub fn scap(model: &FlatModel) -> Result<CausalModel, Vec<Diagnostic>> {
    let g = build(model)?;
    match scap::run(model, &g, Plan::Scap) {
        Ok((strokes, trace)) => Ok(analysis::finalize(model, g, strokes, trace, None)),
        Err(StagedErr::Fixed(d)) => Err(with_warnings(d, &g)),
        Err(StagedErr::DeadEnd(d)) => Err(with_warnings(vec![*d], &g)),
    }
}

fn derivative_count(model: &FlatModel, g: &BondGraph, strokes: &[Stroke]) -> usize {
    g.adj
        .kinds()
        .iter()
        .enumerate()
        .filter(|(i, k)| {
            k.is_storage()
                && g.adj[*i].first().is_some_and(|&b| {
                    strokes[b.idx()] != scap::integral_stroke(model, &g.adj, b, NodeId::from(*i))
                })
        })
        .count()
}

type Analysed = (analysis::VarGraph, Vec<AlgebraicLoop>);

fn analyse(model: &FlatModel, g: &BondGraph, strokes: &[Stroke]) -> Analysed {
    let vg = analysis::var_graph(model, &g.adj, strokes);
    let ls = analysis::loops(model, &g.adj, strokes, &vg);
    (vg, ls)
}

fn optimal_strokes(
    model: &FlatModel,
    g: &BondGraph,
    start: Option<&[Stroke]>,
) -> Result<(Vec<Stroke>, Analysed), Vec<Diagnostic>> {
    let mut h = Matching::new(model, g);
    if let Some(s) = start {
        h.load(model, s);
    }
    // Cover every required vertex.
    for v in 0..h.vertices() {
        if h.required[v] && !h.is_matched(v) && !h.search(v as u32) {
            let span = if v < model.nodes.len() {
                model.nodes[v].span
            } else {
                h.bond_of_virtual(v)
                    .map_or_else(Default::default, |b: BondId| model.bond(b).span)
            };
            let what = if v < model.nodes.len() {
                format!("`{}`", model.name(model.nodes[v].name))
            } else {
                "this bond".to_string()
            };
            return Err(vec![Diagnostic::error(
                codes::NO_CAUSAL_ASSIGNMENT,
                format!("no causal assignment exists: the constraint at {what} cannot be met"),
                span,
            )
            .with_label("over-determined here")
            .with_note("every junction needs exactly one bond setting its common variable; here the sources, forced strokes and the junction structure leave none (or too many)")
            .with_help("add a storage (C or I) or a resistance (R) element to the junctions around here, or remove a source")]);
        }
    }
    // Integral causality for as many storage elements as possible.
    for s in optimal::storage_priority(model, g) {
        if h.is_matched(s.idx()) || h.search(s.0) {
            h.accepted[s.idx()] = true;
        }
    }
    // R elements: the written law direction where possible.
    for (i, k) in g.adj.kinds().iter().enumerate() {
        if !k.is_resistor() {
            continue;
        }
        match g.adj.r_pref(i) {
            Some(true) if h.is_matched(i) || h.search(i as u32) => {
                h.accepted[i] = true;
            }
            Some(false) => {
                h.uncover_leaf(i as u32);
            }
            _ => {}
        }
    }
    let mut best = h.strokes(model);
    // Fewer algebraic loops: re-orient R's on loops while it helps.
    let mut best_an = analyse(model, g, &best);
    let mut cands: Vec<NodeId> = best_an
        .1
        .iter()
        .flat_map(|l| l.resistors.iter().copied())
        .collect();
    cands.sort_unstable();
    cands.dedup();
    for r in cands.into_iter().take(64) {
        if best_an.1.is_empty() {
            break;
        }
        let snap = h.snapshot();
        h.accepted[r.idx()] = false;
        let ok = if h.is_matched(r.idx()) {
            h.uncover_leaf(r.0)
        } else {
            h.cover_leaf(r.0)
        };
        if ok {
            let s = h.strokes(model);
            let an = analyse(model, g, &s);
            if an.1.len() < best_an.1.len() {
                best_an = an;
                best = s;
                continue;
            }
        }
        h.restore(snap);
    }
    Ok((best, best_an))
}

/// The optimal causal assignment (the compiler's default): the fewest
/// storage elements in derivative causality the graph allows (see the
/// crate docs for the algorithm and its guarantee), then the written law
/// directions of R's, then the fewest algebraic loops found by
/// re-orienting R's. Fills `trace` by replaying the SCAP stages.
pub fn assign(model: &FlatModel) -> Result<CausalModel, Vec<Diagnostic>> {
    let g = build(model)?;
    let start = match scap::run(model, &g, Plan::Scap) {
        Ok(x) => Some(x),
        Err(StagedErr::Fixed(d)) => return Err(with_warnings(d, &g)),
        Err(StagedErr::DeadEnd(_)) => None,
    };
    let (mut strokes, mut an) = optimal_strokes(model, &g, start.as_ref().map(|s| s.0.as_slice()))
        .map_err(|d| with_warnings(d, &g))?;
    let mut trace = None;
    if let Some((s0, t0)) = start {
        if strokes == s0 || derivative_count(model, &g, &strokes) > derivative_count(model, &g, &s0)
        {
            // SCAP's own result (and trace) is optimal, or the safeguard applies.
            if strokes != s0 {
                an = analyse(model, &g, &s0);
            }
            strokes = s0;
            trace = Some(t0);
        }
    }
    let trace = match trace {
        Some(t) => t,
        None => match scap::run(model, &g, Plan::Replay(&strokes)) {
            Ok((_, t)) => t,
            Err(_) => strokes
                .iter()
                .enumerate()
                .map(|(j, &s)| TraceStep {
                    bond: BondId::from(j),
                    stroke: s,
                    rule: Rule::Arbitrary,
                    node: model.bonds[j].to,
                })
                .collect(),
        },
    };
    Ok(analysis::finalize(model, g, strokes, trace, Some(an)))
}
