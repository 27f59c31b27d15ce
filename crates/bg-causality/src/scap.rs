//! The staged procedure of SCAP, in 20-sim's priority order, used both for
//! SCAP itself (choices by preference, no look-ahead) and to replay an
//! optimal assignment (choices read from it) so that its trace reads the same.

use bg_lang::diag::{codes, Diagnostic};
use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind, Stroke};

use crate::engine::{flip, stroke_for, Engine};
use crate::graph::{Adjacency, BondGraph};
use crate::types::{Rule, TraceStep};

#[derive(Clone, Copy)]
pub(crate) enum Plan<'a> {
    /// Choose by preference; on a conflict take the other stroke.
    Scap,
    /// Take every choice from a complete, consistent assignment.
    Replay(&'a [Stroke]),
}

#[allow(clippy::large_enum_variant)]
pub(crate) enum StagedErr {
    /// Sources and forced strokes conflict: the model has no causal assignment.
    Fixed(Vec<Diagnostic>),
    /// A choice led to a conflict both ways (SCAP has no look-ahead).
    DeadEnd(Box<Diagnostic>),
}

/// The stroke that puts storage element `n` (bond `b`) in integral causality.
/// Its kind is read from the dense kinds of `adj`: reading it from the model's
/// 96-byte node missed the cache for every storage element at 100,000 cells
/// (four fifths of SCAP's time there, perf).
pub(crate) fn integral_stroke(m: &FlatModel, adj: &Adjacency, b: BondId, n: NodeId) -> Stroke {
    // C integral receives flow; I integral receives effort.
    stroke_for(m, b, n, adj.kind(n.idx()) == NodeKind::I)
}

/// The stroke an R prefers: its written law direction; linear (`Param`)
/// laws are evaluated as e = R f (the element receives flow). Read from the
/// adjacency's dense copy of the preference ([`Adjacency::r_pref`]).
pub(crate) fn preferred_r_stroke(m: &FlatModel, adj: &Adjacency, b: BondId, n: NodeId) -> Stroke {
    // `{ f = ... }`: the element receives effort
    let recv_effort = adj.r_pref(n.idx()) == Some(true);
    stroke_for(m, b, n, recv_effort)
}

/// The stroke a source requires.
pub(crate) fn source_stroke(m: &FlatModel, adj: &Adjacency, b: BondId, n: NodeId) -> Stroke {
    stroke_for(m, b, n, adj.kind(n.idx()).is_flow_source())
}

/// The node at the stroked end of a forced bond.
fn forced_node(m: &FlatModel, b: BondId, s: Stroke) -> NodeId {
    let bond = m.bond(b);
    match s {
        Stroke::AtTo => bond.to,
        Stroke::AtFrom => bond.from,
    }
}

pub(crate) fn run(
    m: &FlatModel,
    g: &BondGraph,
    plan: Plan<'_>,
) -> Result<(Vec<Stroke>, Vec<TraceStep>), StagedErr> {
    let adj = &g.adj;
    let mut e = Engine::new(m, adj);
    let mut diags = Vec::new();

    // (a) fixed causality: sources, then strokes forced by the user.
    for i in 0..m.nodes.len() {
        if !adj.kind(i).is_source() {
            continue;
        }
        let n = NodeId::from(i);
        let Some(&b) = adj[i].first() else { continue };
        let s = source_stroke(m, adj, b, n);
        let mark = e.mark();
        if let Err(c) = e.decide(b, s, Rule::Source, n) {
            diags.push(e.diagnose(&c, codes::CAUSAL_CONFLICT, ""));
            e.rollback(mark);
        }
    }
    for (j, bond) in m.bonds.iter().enumerate() {
        let Some(s) = bond.forced else { continue };
        let b = BondId::from(j);
        let n = forced_node(m, b, s);
        let mark = e.mark();
        if let Err(c) = e.decide(b, s, Rule::UserForced, n) {
            let d = e
                .diagnose(
                    &c,
                    codes::FORCED_STROKE_CONFLICT,
                    " (with the stroke forced on this bond)",
                )
                .with_secondary(bond.span, "stroke forced here");
            diags.push(d);
            e.rollback(mark);
        }
    }
    if !diags.is_empty() {
        return Err(StagedErr::Fixed(diags));
    }

    let choose = |e: &mut Engine<'_>,
                  b: BondId,
                  preferred: Stroke,
                  rules: (Rule, Rule),
                  n: NodeId,
                  what: &dyn Fn() -> String|
     -> Result<(), StagedErr> {
        match plan {
            Plan::Scap => {
                if e.try_decide(b, preferred, rules.0, n).is_none() {
                    return Ok(());
                }
                let mark = e.mark();
                match e.decide(b, flip(preferred), rules.1, n) {
                    Ok(()) => Ok(()),
                    Err(c) => {
                        let d = e
                            .diagnose(&c, codes::CAUSALITY_DEAD_END, "")
                            .with_note(format!(
                                "SCAP reached a dead end choosing the causality of {}: both strokes lead to a conflict",
                                what()
                            ))
                            .with_help("SCAP has no look-ahead; the optimal assignment (`bgc causality`) does not have this limitation");
                        e.rollback(mark);
                        Err(StagedErr::DeadEnd(Box::new(d)))
                    }
                }
            }
            Plan::Replay(fin) => {
                let s = fin.get(b.idx()).copied().unwrap_or(preferred);
                let rule = if s == preferred { rules.0 } else { rules.1 };
                let mark = e.mark();
                match e.decide(b, s, rule, n) {
                    Ok(()) => Ok(()),
                    Err(c) => {
                        let d = e.diagnose(
                            &c,
                            codes::CAUSALITY_DEAD_END,
                            " (internal: inconsistent replay)",
                        );
                        e.rollback(mark);
                        Err(StagedErr::DeadEnd(Box::new(d)))
                    }
                }
            }
        }
    };

    // (b) preferred integral causality for storage, in declaration order.
    for (i, node) in m.nodes.iter().enumerate() {
        if !adj.kind(i).is_storage() {
            continue;
        }
        let Some(&b) = adj[i].first() else { continue };
        if e.stroke[b.idx()].is_some() {
            continue;
        }
        let n = NodeId::from(i);
        let pref = integral_stroke(m, adj, b, n);
        choose(
            &mut e,
            b,
            pref,
            (Rule::PreferredIntegral, Rule::ForcedDerivative),
            n,
            &|| format!("`{}`", m.name(node.name)),
        )?;
    }
    // (c) R elements, preferring the written law direction.
    for (i, node) in m.nodes.iter().enumerate() {
        if !adj.kind(i).is_resistor() {
            continue;
        }
        let Some(&b) = adj[i].first() else { continue };
        if e.stroke[b.idx()].is_some() {
            continue;
        }
        let n = NodeId::from(i);
        let pref = preferred_r_stroke(m, adj, b, n);
        choose(
            &mut e,
            b,
            pref,
            (Rule::Resistor, Rule::Resistor),
            n,
            &|| format!("`{}`", m.name(node.name)),
        )?;
    }
    // (d) whatever is left: arbitrary choices inside zero-order loops.
    for j in 0..m.bonds.len() {
        if e.stroke[j].is_some() {
            continue;
        }
        let b = BondId::from(j);
        let n = m.bonds[j].to;
        choose(
            &mut e,
            b,
            Stroke::AtTo,
            (Rule::Arbitrary, Rule::Arbitrary),
            n,
            &|| format!("bond #{j}"),
        )?;
    }
    let strokes = e.stroke.iter().map(|s| s.unwrap_or(Stroke::AtTo)).collect();
    Ok((strokes, e.trace))
}
