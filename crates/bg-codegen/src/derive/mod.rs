//! Derivation of explicit state equations from a causal bond graph.
//!
//! Every bond carries an effort and a flow; causality says which end
//! computes which. Starting from each state derivative, the efforts and flows
//! are built recursively along the causal paths into the expression DAG
//! (memoised: each bond variable is built once). Three things make the
//! system implicit, and each is resolved here:
//!
//! - **Algebraic loops**: when the recursion re-enters a bond variable that
//!   is being built, that variable becomes an unknown `z` with the residual
//!   `z − expr(z) = 0`. A law written in the direction causality does not
//!   provide (`R { f = g(e) }` asked for `e`) gives an unknown the same way.
//!   Residuals affine in their unknown, and odd power laws of it (an
//!   orifice's `Q = c·sign(Δp)·√|Δp|` asked for `Δp`), are solved
//!   symbolically; the others
//!   are solved at each evaluation, in dependency order: an unknown whose
//!   residual reads only earlier unknowns is a scalar [`NewtonBlock`];
//!   unknowns that read each other (a strongly connected component of
//!   "residual k reads unknown j") form one [`CoupledBlock`] with its
//!   symbolic m × m ∂R/∂z.
//! - **Derivative causality**: a storage element whose input is imposed
//!   outputs the time derivative of its energy variable, `λ = d/dt g(x, t)`,
//!   with g built from the states. With the state derivatives affine in λ,
//!   `λ = Σ_j ∂g/∂x_j ẋ_j(λ) + ∂g/∂t` is a linear system; it is reduced to
//!   the states U whose derivatives both feed and depend on λ (the
//!   configuration-dependent "mass matrix" M(x) · ẋ_U = b(x)), solved in
//!   closed form (Cramer for |U| ≤ 3), and substituted back. Rigidly coupled
//!   linear storage thus merges exactly (two masses on one rod: M = m1 + m2);
//!   modulated coupling (the pendulum's MTFs) yields M(φ) and the
//!   velocity-dependent terms from ∂g/∂φ · φ̇.
//! - **Sensors** `q(n)`, `p(n)` of nodes without a state add integrator states.

//!
//! The work is split by concern: `states` declares the states and their
//! initial values, `lower` lowers the model's expressions, `bonds` and
//! `laws` build efforts and flows along causal paths, `energy` the
//! energy bookkeeping; `finish` runs the resolution phases
//! (`residuals`, `derivative`, `jacobian`, `discontinuities`,
//! with the coupled blocks in `coupled`).

mod bonds;
mod coupled;
mod derivative;
mod discontinuities;
mod energy;
mod finish;
mod jacobian;
mod laws;
mod lower;
mod power_law;
mod residuals;
mod states;

use coupled::MAX_CRAMER;
use derivative::solve_small;
use energy::unreachable_state;
use jacobian::{chain_rule, entry, sensitivity_columns, split_syms};

use rustc_hash::FxHashMap;

use bg_causality::{CausalModel, StorageCausality};
use bg_lang::diag::{codes, Code, Diagnostic};
use bg_lang::ir::{
    BinOp, BondId, Builtin, Expr, FlatModel, Law, NodeId, NodeKind, PortVar, SignalId, SignalKind,
    Span, Stroke,
};

use crate::expr::{Arena, ExprId, Node, Sym, TableData, F1, F2};
use crate::system::*;

/// Derive the explicit equation system of a causal model.
///
/// The derivation recurses along causal paths, so it runs on a thread of its
/// own with a 256 MiB stack (reserved, not committed): callers on small
/// stacks (build scripts, proc macros, rayon workers) handle long chains too.
/// A panic inside is reported as an internal-error diagnostic.
pub fn derive(model: &FlatModel, causal: &CausalModel) -> Result<EquationSystem, Vec<Diagnostic>> {
    std::thread::scope(|s| {
        match std::thread::Builder::new()
            .name("bg-derive".into())
            .stack_size(256 << 20)
            .spawn_scoped(s, || derive_here(model, causal))
        {
            Ok(h) => h.join().unwrap_or_else(|_| {
                Err(vec![Diagnostic::global(
                    codes::INTERNAL_ERROR,
                    "internal error while deriving the equations (please report this with the model)",
                )])
            }),
            Err(_) => derive_here(model, causal),
        }
    })
}

fn derive_here(model: &FlatModel, causal: &CausalModel) -> Result<EquationSystem, Vec<Diagnostic>> {
    let invalid = crate::validate::validate(model, causal);
    if !invalid.is_empty() {
        return Err(invalid);
    }
    let mut d = Deriver::new(model, causal);
    d.run();
    if !d.errors.is_empty() {
        return Err(d.errors);
    }
    // resolution (loops, derivative causality) reports problems of its own
    let (sys, errors) = d.finish();
    if errors.is_empty() {
        Ok(sys)
    } else {
        Err(errors)
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Var {
    E(BondId),
    F(BondId),
}

impl Var {
    /// Dense index: 2 b for the effort of bond b, 2 b + 1 for its flow.
    fn idx(self) -> usize {
        match self {
            Var::E(b) => 2 * b.idx(),
            Var::F(b) => 2 * b.idx() + 1,
        }
    }
}

struct Lambda {
    /// Unknown index of λ.
    unknown: u32,
    /// g: the energy variable (p of an I, q of a C) as a function of states.
    g: ExprId,
    node: NodeId,
}

struct Residual {
    unknown: u32,
    residual: ExprId,
    name: String,
    span: Span,
}

struct Deriver<'a> {
    m: &'a FlatModel,
    c: &'a CausalModel,
    a: Arena,
    errors: Vec<Diagnostic>,
    /// adjacency: bonds per node, built once
    adj: Adjacency,
    /// per-node state index (integral storage; `u32::MAX`: none), dense
    node_state: Vec<u32>,
    /// the (node, state) pairs of `node_state`, in state order
    node_states: Vec<(NodeId, u32)>,
    /// per (node, var) sensor integrator state
    sensor_state: FxHashMap<(NodeId, PortVar), u32>,
    signal_state: FxHashMap<SignalId, u32>,
    states: Vec<StateInfo>,
    /// derivative expression per state (filled in `run`)
    derivs: Vec<Option<ExprId>>,
    /// value per bond variable, indexed by [`Var::idx`]
    memo: Vec<Option<ExprId>>,
    /// bond variables being built, indexed by [`Var::idx`]
    in_progress: Vec<bool>,
    torn: FxHashMap<Var, u32>,
    signal_memo: FxHashMap<SignalId, ExprId>,
    signal_busy: FxHashMap<SignalId, ()>,
    param_memo: FxHashMap<u32, ExprId>,
    next_unknown: u32,
    residuals: Vec<Residual>,
    lambdas: Vec<Lambda>,
    named: NamedList,
    /// storage law nonlinear (for energy completeness)
    energy_complete: bool,
    outputs_tmp: Vec<Named>,
    energy_tmp: Option<(ExprId, ExprId, ExprId)>,
}

/// `e[a -> b]` / `f[a -> b]`, written without the formatting machinery
/// (one per bond variable: it showed in profiles of large models).
fn write_bond_var_name(s: &mut String, m: &FlatModel, what: &str, b: BondId) {
    let bond = m.bond(b);
    let (from, to) = (m.node_name(bond.from), m.node_name(bond.to));
    s.push_str(what);
    s.push('[');
    s.push_str(from);
    s.push_str(" -> ");
    s.push_str(to);
    s.push(']');
}

fn bond_name(m: &FlatModel, b: BondId) -> String {
    let bond = m.bond(b);
    format!("{} -> {}", m.node_name(bond.from), m.node_name(bond.to))
}

/// Bonds per node in one flat array (compressed rows), in bond order: one
/// allocation instead of a `Vec` per node.
struct Adjacency {
    /// Bonds of node `i`: `bonds[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    bonds: Vec<BondId>,
}

impl Adjacency {
    fn new(m: &FlatModel) -> Self {
        let mut start = vec![0u32; m.nodes.len() + 1];
        for b in &m.bonds {
            start[b.from.idx() + 1] += 1;
            if b.to != b.from {
                start[b.to.idx() + 1] += 1;
            }
        }
        for i in 0..m.nodes.len() {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..m.nodes.len()].to_vec();
        let mut bonds = vec![BondId::from(0); start[m.nodes.len()] as usize];
        for (i, b) in m.bonds.iter().enumerate() {
            let ends = if b.to == b.from { 1 } else { 2 };
            for n in [b.from, b.to].into_iter().take(ends) {
                bonds[fill[n.idx()] as usize] = BondId::from(i);
                fill[n.idx()] += 1;
            }
        }
        Adjacency { start, bonds }
    }
}

impl std::ops::Index<usize> for Adjacency {
    type Output = [BondId];
    fn index(&self, n: usize) -> &[BondId] {
        &self.bonds[self.start[n] as usize..self.start[n + 1] as usize]
    }
}

impl<'a> Deriver<'a> {
    fn new(m: &'a FlatModel, c: &'a CausalModel) -> Self {
        let adj = Adjacency::new(m);
        // about 3.5 expression nodes per bond on chains of mass-spring-damper
        // cells: the node vectors get room for 4 (reserved, not touched: no
        // copy when they grow)
        let mut a = Arena::with_capacity(4 * m.bonds.len() + 16);
        for t in &m.tables {
            a.tables.push(TableData {
                name: t.name.clone(),
                xs: t.xs.clone(),
                ys: t.ys.clone(),
            });
        }
        Deriver {
            m,
            c,
            a,
            errors: Vec::new(),
            adj,
            node_state: vec![u32::MAX; m.nodes.len()],
            node_states: Vec::new(),
            sensor_state: FxHashMap::default(),
            signal_state: FxHashMap::default(),
            states: Vec::new(),
            derivs: Vec::new(),
            memo: vec![None; 2 * m.bonds.len()],
            in_progress: vec![false; 2 * m.bonds.len()],
            torn: FxHashMap::default(),
            signal_memo: FxHashMap::default(),
            signal_busy: FxHashMap::default(),
            param_memo: FxHashMap::default(),
            next_unknown: 0,
            residuals: Vec::new(),
            lambdas: Vec::new(),
            named: {
                // two named variables per bond, `e[from -> to]` and
                // `f[from -> to]`: room for them from the mean name length
                // (no doubling of the buffers on large models)
                let vars = 2 * m.bonds.len();
                let mean = m.node_names.len() / m.nodes.len().max(1);
                NamedList::with_capacity(vars + 16, vars * (2 * mean + 7))
            },
            energy_complete: true,
            outputs_tmp: Vec::new(),
            energy_tmp: None,
        }
    }

    fn err(&mut self, code: Code, msg: impl Into<String>, span: Span) -> ExprId {
        self.errors.push(Diagnostic::error(code, msg, span));
        self.a.num(0.0)
    }

    fn unknown(&mut self) -> (u32, ExprId) {
        let k = self.next_unknown;
        self.next_unknown += 1;
        (k, self.a.sym(Sym::Unknown(k)))
    }

    fn add_state(&mut self, name: String, kind: StateKind, init: ExprId, span: Span) -> u32 {
        let i = self.states.len() as u32;
        self.states.push(StateInfo {
            name,
            kind,
            init,
            span,
        });
        self.derivs.push(None);
        i
    }

    /// The state of integral storage node `n`.
    fn state_of(&self, n: NodeId) -> Option<u32> {
        self.node_state
            .get(n.idx())
            .copied()
            .filter(|&s| s != u32::MAX)
    }

    fn state_sym(&mut self, i: u32) -> ExprId {
        self.a.sym(Sym::State(i))
    }
}

impl Deriver<'_> {
    fn run(&mut self) {
        self.declare_states();
        // state derivatives of storage elements
        let entries = self.node_states.clone();
        for (n, s) in entries {
            let Some(b) = self.one_bond(n) else { continue };
            let kind = self.m.node(n).kind;
            let d = if kind == NodeKind::C {
                let f = self.flow(b);
                let o = self.orient(n, b);
                self.signed(o, f)
            } else {
                self.effort(b)
            };
            self.derivs[s as usize] = Some(d);
        }
        let sigs: Vec<(SignalId, u32)> = {
            let mut v: Vec<_> = self.signal_state.iter().map(|(&g, &s)| (g, s)).collect();
            v.sort_by_key(|x| x.1);
            v
        };
        for (g, s) in sigs {
            if let SignalKind::State { der, .. } = &self.m.signal(g).kind {
                let der = der.clone();
                let span = self.m.signal(g).span;
                let d = self.lower(&der, None, span);
                self.derivs[s as usize] = Some(d);
            }
        }
        // outputs (may add sensor states)
        let outs: Vec<_> = self.m.outputs.clone();
        let mut out_exprs = Vec::new();
        for o in &outs {
            let e = self.lower(&o.expr, None, o.span);
            out_exprs.push(e);
        }
        self.outputs_tmp = outs
            .iter()
            .zip(out_exprs)
            .map(|(o, e)| Named {
                name: o.name.clone(),
                expr: e,
                span: o.span,
            })
            .collect();
        // sensor integrator derivatives (iterate: lowering may add more)
        loop {
            let pending: Vec<(usize, NodeId, PortVar)> = self
                .states
                .iter()
                .enumerate()
                .filter_map(|(i, s)| match s.kind {
                    StateKind::SensorIntegral(n, v) if self.derivs[i].is_none() => Some((i, n, v)),
                    _ => None,
                })
                .collect();
            if pending.is_empty() {
                break;
            }
            for (i, n, v) in pending {
                let span = self.states[i].span;
                let var = if v == PortVar::Q {
                    PortVar::F
                } else {
                    PortVar::E
                };
                let d = self.sensor(n, var, span);
                self.derivs[i] = Some(d);
            }
        }
        self.initial_values();
        self.energy_exprs();
        // all storage elements in derivative causality must have been reached
        for n in self.c.derivative_storage().collect::<Vec<_>>() {
            if !self.lambdas.iter().any(|l| l.node == n) {
                if let Some(b) = self.one_bond(n) {
                    // reach it so its λ exists (it affects others through the graph)
                    let node = self.m.node(n);
                    if node.kind == NodeKind::I {
                        self.effort(b);
                    } else {
                        self.flow(b);
                    }
                }
            }
        }
    }
}
