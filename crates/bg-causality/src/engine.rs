//! The causal propagation engine shared by SCAP and the optimal assignment.
//!
//! Every junction and two-port is an "exactly one special bond" constraint:
//! for a 0-junction the special bond is the one on which it receives effort,
//! for a 1-junction the one on which it receives flow, for a TF/MTF the one
//! on which it receives effort, and for a GY/MGY its first bond if it
//! receives effort there or its second bond if it receives flow there (both
//! strokes at the gyrator or both away). Counters per node make each check
//! O(1); a node with its special bond decided forces all its other bonds, a
//! node with all but one bond decided and none special forces the last one.
//! Each bond is stroked once, each node scans its bonds at most twice, so a
//! full propagation is O(bonds × junction degree) at worst, O(bonds) typically.
//! An undo log lets a tentative choice be rolled back.

use bg_lang::diag::{Code, Diagnostic};
use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind, Stroke};

use crate::graph::Adjacency;
use crate::types::{Rule, TraceStep};

/// Is the node a constraint (junction or two-port)?
pub(crate) fn is_constraint(k: NodeKind) -> bool {
    k.is_junction() || k.is_two_port()
}

/// The port "type" τ of node `n` on bond `b`: the bond is special at `n`
/// iff (`n` receives effort on `b`) XOR τ. For one-ports τ is chosen so that
/// "special" means the preferred or required causality (integral storage,
/// source causality); for R it means "receives effort".
pub(crate) fn tau(adj: &Adjacency, n: NodeId, b: BondId) -> bool {
    match adj.kind(n.idx()) {
        NodeKind::Zero | NodeKind::TF | NodeKind::MTF => false,
        NodeKind::One => true,
        NodeKind::GY | NodeKind::MGY => adj[n.idx()].first() != Some(&b),
        NodeKind::C | NodeKind::Se | NodeKind::MSe => true,
        NodeKind::I | NodeKind::Sf | NodeKind::MSf | NodeKind::R | NodeKind::MR => false,
    }
}

/// Does `n` receive effort on `b` under stroke `s`?
pub(crate) fn recv_effort(model: &FlatModel, b: BondId, n: NodeId, s: Stroke) -> bool {
    let bond = model.bond(b);
    match s {
        Stroke::AtTo => bond.to == n,
        Stroke::AtFrom => bond.from == n,
    }
}

/// The stroke that makes `n` receive effort on `b` (`recv`) or not.
pub(crate) fn stroke_for(model: &FlatModel, b: BondId, n: NodeId, recv: bool) -> Stroke {
    let at_n = if model.bond(b).to == n {
        Stroke::AtTo
    } else {
        Stroke::AtFrom
    };
    if recv {
        at_n
    } else {
        flip(at_n)
    }
}

pub(crate) fn flip(s: Stroke) -> Stroke {
    match s {
        Stroke::AtTo => Stroke::AtFrom,
        Stroke::AtFrom => Stroke::AtTo,
    }
}

#[derive(Clone, Debug)]
pub(crate) enum Conflict {
    /// A bond was asked to take a stroke opposite to the one it has.
    Bond { bond: BondId, by: NodeId },
    /// A junction or two-port cannot satisfy its constraint.
    Node { node: NodeId },
}

pub(crate) type Mark = (usize, usize);

pub(crate) struct Engine<'a> {
    pub m: &'a FlatModel,
    pub adj: &'a Adjacency,
    pub stroke: Vec<Option<Stroke>>,
    /// The node whose decision started the wave that placed each bond's stroke.
    pub origin: Vec<NodeId>,
    pub trace: Vec<TraceStep>,
    decided: Vec<u32>,
    special: Vec<u32>,
    log: Vec<BondId>,
    queue: Vec<NodeId>,
    cur_origin: NodeId,
}

impl<'a> Engine<'a> {
    pub fn new(m: &'a FlatModel, adj: &'a Adjacency) -> Self {
        let nb = m.bonds.len();
        let nn = m.nodes.len();
        Engine {
            m,
            adj,
            stroke: vec![None; nb],
            origin: vec![NodeId(0); nb],
            trace: Vec::with_capacity(nb),
            decided: vec![0; nn],
            special: vec![0; nn],
            log: Vec::with_capacity(nb),
            queue: Vec::new(),
            cur_origin: NodeId(0),
        }
    }

    pub fn mark(&self) -> Mark {
        (self.log.len(), self.trace.len())
    }

    fn is_special(&self, n: NodeId, b: BondId, s: Stroke) -> bool {
        recv_effort(self.m, b, n, s) ^ tau(self.adj, n, b)
    }

    pub fn rollback(&mut self, mark: Mark) {
        while self.log.len() > mark.0 {
            let Some(b) = self.log.pop() else { break };
            let Some(s) = self.stroke[b.idx()].take() else {
                continue;
            };
            let bond = self.m.bond(b);
            for n in [bond.from, bond.to] {
                if is_constraint(self.adj.kind(n.idx())) {
                    self.decided[n.idx()] -= 1;
                    if self.is_special(n, b, s) {
                        self.special[n.idx()] -= 1;
                    }
                }
            }
        }
        self.trace.truncate(mark.1);
        self.queue.clear();
    }

    fn set(&mut self, b: BondId, s: Stroke, rule: Rule, node: NodeId) -> Result<(), Conflict> {
        if let Some(old) = self.stroke[b.idx()] {
            return if old == s {
                Ok(())
            } else {
                Err(Conflict::Bond { bond: b, by: node })
            };
        }
        self.stroke[b.idx()] = Some(s);
        self.origin[b.idx()] = self.cur_origin;
        self.log.push(b);
        self.trace.push(TraceStep {
            bond: b,
            stroke: s,
            rule,
            node,
        });
        let bond = self.m.bond(b);
        for n in [bond.from, bond.to] {
            if is_constraint(self.adj.kind(n.idx())) {
                self.decided[n.idx()] += 1;
                if self.is_special(n, b, s) {
                    self.special[n.idx()] += 1;
                }
                self.queue.push(n);
            }
        }
        Ok(())
    }

    fn propagate(&mut self) -> Result<(), Conflict> {
        while let Some(n) = self.queue.pop() {
            let deg = self.adj[n.idx()].len() as u32;
            let sp = self.special[n.idx()];
            let dec = self.decided[n.idx()];
            if sp > 1 || (sp == 0 && dec == deg) {
                return Err(Conflict::Node { node: n });
            }
            if dec == deg {
                continue;
            }
            let adj = self.adj;
            if sp == 1 {
                for &b in &adj[n.idx()] {
                    if self.stroke[b.idx()].is_none() {
                        let recv = tau(adj, n, b); // special=false
                        let s = stroke_for(self.m, b, n, recv);
                        self.set(b, s, Rule::Propagated, n)?;
                    }
                }
            } else if dec + 1 == deg {
                if let Some(&b) = adj[n.idx()].iter().find(|b| self.stroke[b.idx()].is_none()) {
                    let recv = !tau(adj, n, b); // special=true
                    let s = stroke_for(self.m, b, n, recv);
                    self.set(b, s, Rule::Propagated, n)?;
                }
            }
        }
        Ok(())
    }

    /// Place a stroke and propagate it. On error the caller should
    /// [`Engine::rollback`] to a mark taken before (after diagnosing).
    pub fn decide(
        &mut self,
        b: BondId,
        s: Stroke,
        rule: Rule,
        node: NodeId,
    ) -> Result<(), Conflict> {
        self.cur_origin = node;
        self.set(b, s, rule, node)?;
        self.propagate()
    }

    /// Decide, rolling back on conflict. Returns the conflict if any.
    pub fn try_decide(
        &mut self,
        b: BondId,
        s: Stroke,
        rule: Rule,
        node: NodeId,
    ) -> Option<Conflict> {
        let mark = self.mark();
        match self.decide(b, s, rule, node) {
            Ok(()) => None,
            Err(c) => {
                self.rollback(mark);
                Some(c)
            }
        }
    }

    fn name(&self, n: NodeId) -> &str {
        self.m.node_name(n)
    }

    /// Turn a conflict into a diagnostic, while the engine still holds the
    /// strokes that led to it (call before rolling back).
    pub fn diagnose(&self, c: &Conflict, code: Code, context: &str) -> Diagnostic {
        let m = self.m;
        match *c {
            Conflict::Bond { bond, by } => {
                // Who placed the existing stroke? If a junction or two-port
                // did (propagating another decision), the conflict is there.
                let placer = self
                    .trace
                    .iter()
                    .rev()
                    .find(|t| t.bond == bond)
                    .map(|t| t.node);
                let s = self.stroke[bond.idx()];
                if let (Some(j), Some(s)) = (placer, s) {
                    if is_constraint(m.node(j).kind) && j != by {
                        let too_many = !self.is_special(j, bond, s);
                        let mut origins = vec![];
                        if too_many {
                            for &b in &self.adj[j.idx()] {
                                if self.stroke[b.idx()].is_some_and(|x| self.is_special(j, b, x)) {
                                    origins.push(self.origin[b.idx()]);
                                }
                            }
                        } else {
                            for &b in &self.adj[j.idx()] {
                                if b != bond && self.stroke[b.idx()].is_some() {
                                    origins.push(self.origin[b.idx()]);
                                }
                            }
                        }
                        origins.push(by);
                        return self.node_diag(j, too_many, origins, code, context);
                    }
                }
                let bd = m.bond(bond);
                let other = self.origin[bond.idx()];
                let mut d = Diagnostic::error(
                    code,
                    format!(
                        "causal conflict on the bond `{} -> {}`: `{}` and `{}` impose opposite causality{context}",
                        self.name(bd.from),
                        self.name(bd.to),
                        self.name(by),
                        self.name(other)
                    ),
                    bd.span,
                )
                .with_label("this bond cannot take both strokes");
                for (n, what) in [(by, "requires one stroke"), (other, "requires the other")] {
                    d = d.with_secondary(m.node(n).span, format!("`{}` {what}", self.name(n)));
                }
                d.with_help(help_for(m.node(by).kind, m.node(other).kind))
            }
            Conflict::Node { node } => {
                let adj = &self.adj[node.idx()];
                let sp: Vec<BondId> = adj
                    .iter()
                    .copied()
                    .filter(|&b| self.stroke[b.idx()].is_some_and(|s| self.is_special(node, b, s)))
                    .collect();
                let too_many = sp.len() > 1;
                let culprits: Vec<BondId> = if too_many {
                    sp
                } else {
                    adj.iter()
                        .copied()
                        .filter(|b| self.stroke[b.idx()].is_some())
                        .collect()
                };
                let origins = culprits.iter().map(|b| self.origin[b.idx()]).collect();
                self.node_diag(node, too_many, origins, code, context)
            }
        }
    }

    fn node_diag(
        &self,
        node: NodeId,
        too_many: bool,
        all: Vec<NodeId>,
        code: Code,
        context: &str,
    ) -> Diagnostic {
        let m = self.m;
        let k = m.node(node).kind;
        let mut origins: Vec<NodeId> = Vec::new();
        for o in all {
            if !origins.contains(&o) {
                origins.push(o);
            }
        }
        let list = origins
            .iter()
            .map(|&o| format!("`{}`", self.name(o)))
            .collect::<Vec<_>>()
            .join(" and ");
        let jname = self.name(node);
        let (msg, help) = match (k, too_many) {
            (NodeKind::Zero, true) => (
                format!("causal conflict: {list} impose effort on the 0-junction `{jname}`"),
                "a 0-junction has one common effort, set by exactly one bond: remove one of the effort sources, or separate them with an R or an I",
            ),
            (NodeKind::Zero, false) => (
                format!("causal conflict: nothing can set the effort of the 0-junction `{jname}` ({list} impose flow on all its bonds)"),
                "a 0-junction needs exactly one bond that sets its effort: add a compliance (C) or a resistance (R) at the junction, or remove a flow source",
            ),
            (NodeKind::One, true) => (
                format!("causal conflict: {list} impose flow on the 1-junction `{jname}`"),
                "a 1-junction has one common flow, set by exactly one bond: remove one of the flow sources, or separate them with an R or a C",
            ),
            (NodeKind::One, false) => (
                format!("causal conflict: nothing can set the flow of the 1-junction `{jname}` ({list} impose effort on all its bonds)"),
                "a 1-junction needs exactly one bond that sets its flow: add an inertia (I) or a resistance (R) at the junction, or remove an effort source",
            ),
            _ => (
                format!("causal conflict at {} `{jname}`: {list} impose incompatible causality on its two sides", k.keyword()),
                "a TF passes effort one way and flow the other, a GY takes the same variable on both sides: the sources on either side disagree",
            ),
        };
        let mut d = Diagnostic::error(code, format!("{msg}{context}"), m.node(node).span)
            .with_label("the conflict is here");
        for &o in &origins {
            if o != node {
                d = d.with_secondary(
                    m.node(o).span,
                    format!("`{}` imposes its causality here", self.name(o)),
                );
            }
        }
        d.with_help(help)
    }
}

fn help_for(a: NodeKind, b: NodeKind) -> &'static str {
    if a.is_effort_source() && b.is_effort_source() {
        "two effort sources cannot be bonded to each other: put a resistance or an inertia between them"
    } else if a.is_flow_source() && b.is_flow_source() {
        "two flow sources cannot be bonded to each other: put a resistance or a compliance between them"
    } else {
        "remove or move one of the forced strokes or sources"
    }
}
