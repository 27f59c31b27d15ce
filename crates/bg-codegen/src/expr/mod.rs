//! A hash-consed expression DAG: the IR of the equation system.
//!
//! Every expression lives once in an [`Arena`] and is addressed by an
//! [`ExprId`]. Building a node simplifies it locally (constant folding,
//! neutral elements, canonical operand order for commutative operators), and
//! structurally equal nodes are shared, so common subexpressions are
//! eliminated by construction.
//!
//! Two rules prepare the DAG for numeric evaluation, as a careful engineer
//! writes equations whose parameters are fixed per run: a division by a
//! parameter-only divisor `x / b` is built as `x * (1 / b)` (the reciprocal
//! written simply: `1/(1/k) = k`, `1/(V/β) = β/V`), and parameter-only
//! factors of a product are gathered (`s1 * (s2 * x) = (s1 s2) * x`, one
//! fraction). Both back ends hoist parameter-only nodes, so the per-call code
//! multiplies where it would divide; and as the rules are the DAG's own, the
//! generated Rust and the direct evaluator compute the same operations and
//! agree bit for bit. The printer reads `x * (1 / b)` as `x / b`. Differentiation and substitution are memoised
//! over the DAG, so their cost is linear in its size.

use rustc_hash::FxHashMap;

mod build;
mod diff;
mod intern;
mod scalar;
mod subst;
#[cfg(test)]
mod tests;
mod walk;

use intern::*;
pub use scalar::{f1_eval, f2_eval, pow_eval};
use walk::*;

/// Handle of a node in an [`Arena`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

impl ExprId {
    /// The handle as an index into the arena's nodes.
    pub fn idx(self) -> usize {
        self.0 as usize
    }
}

/// A leaf symbol.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Sym {
    /// State `i` of the equation system.
    State(u32),
    /// Parameter `i` of the equation system (runtime value, overridable).
    Param(u32),
    /// Time.
    Time,
    /// An unknown solved for at each evaluation (tear variable, inverted
    /// law, or a derivative-causality auxiliary while the system is built).
    Unknown(u32),
}

/// The primitives (functions of one and two arguments) are the language's:
/// builtins lower onto them ([`bg_lang::builtins`]).
pub use bg_lang::builtins::{F1, F2};

/// A DAG node. Constants are stored by bit pattern so nodes can be hashed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, by the bits of its `f64`.
    Const(u64),
    /// A symbol.
    Sym(Sym),
    /// A function of one argument.
    F1(F1, ExprId),
    /// A function of two arguments.
    F2(F2, ExprId, ExprId),
    /// `if c != 0 { a } else { b }`.
    Select(ExprId, ExprId, ExprId),
    /// Piecewise-linear table `i` at the argument.
    Table(u32, ExprId),
    /// Slope of table `i` at the argument (its derivative).
    TableSlope(u32, ExprId),
}

/// A piecewise-linear table, constant beyond its ends.
#[derive(Clone, Debug, PartialEq)]
pub struct TableData {
    /// Name from the model file.
    pub name: String,
    /// Breakpoints, increasing.
    pub xs: Vec<f64>,
    /// Values at the breakpoints.
    pub ys: Vec<f64>,
}

impl TableData {
    fn segment(&self, x: f64) -> Option<usize> {
        let n = self.xs.len();
        if n < 2 || x <= self.xs[0] || x >= self.xs[n - 1] {
            return None;
        }
        let i = self.xs.partition_point(|&v| v <= x);
        Some(i.saturating_sub(1).min(n - 2))
    }
    /// Linear interpolation at `x` (the end values beyond the ends; 0 when empty).
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.xs.len();
        if n == 0 {
            return 0.0;
        }
        match self.segment(x) {
            Some(i) => {
                let (x0, x1, y0, y1) = (self.xs[i], self.xs[i + 1], self.ys[i], self.ys[i + 1]);
                y0 + (y1 - y0) * (x - x0) / (x1 - x0)
            }
            None if x <= self.xs[0] => self.ys[0],
            None => self.ys[n - 1],
        }
    }
    /// The slope at `x` (0 beyond the ends and at breakpoints outside a segment).
    pub fn slope(&self, x: f64) -> f64 {
        match self.segment(x) {
            Some(i) => (self.ys[i + 1] - self.ys[i]) / (self.xs[i + 1] - self.xs[i]),
            None => 0.0,
        }
    }
}

/// The expression arena.
#[derive(Clone, Debug, Default)]
pub struct Arena {
    nodes: Vec<Node>,
    /// Per node: parameter-only (no state, time or unknown below it).
    stat: Vec<bool>,
    /// Interning by youngest child: per node `c`, the list of the nodes
    /// whose largest child id is `c` (its first in `parents`, the next of
    /// each in `sibling`, [`EMPTY`] ending it) and their number, saturating
    /// past [`FAN_LIST`] (`fan`). A node is created after its children, and
    /// an expression is built near its children, so the list of a node
    /// lies near it in memory; a hash table of all nodes would miss the
    /// cache on every lookup of a large model.
    parents: Vec<u32>,
    sibling: Vec<u32>,
    fan: Vec<u8>,
    /// The parents of the nodes whose lists are longer than [`FAN_LIST`]
    /// (shared constants, parameters, time), looked up by hash.
    overflow: InternTable,
    /// Sym nodes by symbol (direct-indexed, [`EMPTY`] when not built yet):
    /// states, parameters, unknowns, and time.
    sym_state: Vec<u32>,
    sym_param: Vec<u32>,
    sym_unknown: Vec<u32>,
    sym_time: Option<ExprId>,
    /// Const nodes by bit pattern: few distinct values, looked up millions
    /// of times on large models (each time in both interning tables).
    consts: FxHashMap<u64, ExprId>,
    /// The tables that `Node::Table` and `Node::TableSlope` index.
    pub tables: Vec<TableData>,
    /// ∂n/∂s per symbol s, for the nodes of [`Arena::memoised`]: one small
    /// map per symbol keeps the lookups of one differentiation in cache (a
    /// single map keyed by (n, s) grew to millions of entries on large
    /// models and missed on every probe). A symbol gets its map with its
    /// first entry.
    diff_memo: Vec<FxHashMap<ExprId, ExprId>>,
    /// Index in `diff_memo` per symbol.
    diff_slot: FxHashMap<Sym, u32>,
    /// The map of `diff_memo` for the symbol being differentiated.
    cur: FxHashMap<ExprId, ExprId>,
    /// Dense mirror of `cur` for one [`Arena::diff`] call, indexed by node:
    /// `local[n]` is valid when `stamp[n] == generation` ([`PENDING`] when
    /// its derivative is not known yet), so that each node costs at most
    /// one probe of `cur` per call instead of one per visit.
    stamp: Vec<u32>,
    local: Vec<ExprId>,
    /// Per node: is it in the memo of some symbol? Only nodes whose
    /// derivative took [`MEMO_WORK`] nodes or more to build in one call are
    /// kept in the memos (the others are cheaper to redo than to store and
    /// probe), so most nodes are never looked up.
    memoised: Vec<bool>,
    generation: u32,
    /// [`Arena::diff_focus`]'s stack, kept between calls (no allocation
    /// per call).
    diff_stack: Vec<(ExprId, bool)>,
    /// [`Arena::diff`]'s stack, kept between calls: a node, and
    /// [`NOT_EXPANDED`] or the number of nodes differentiated in the call
    /// when its children were pushed.
    diff_walk: Vec<(ExprId, u32)>,
    /// The sub-DAG set by [`Arena::diff_focus`]: for each of its nodes
    /// (`focus_stamp[n] == focus_gen`), which of `focus_syms` it depends on,
    /// one bit each.
    focus_syms: Vec<Sym>,
    focus_mask: Vec<u64>,
    focus_stamp: Vec<u32>,
    focus_gen: u32,
    focus_on: bool,
}

/// Fewest nodes differentiated under a node, in one [`Arena::diff`] call,
/// for its derivative to be kept in the symbol's memo.
const MEMO_WORK: u32 = 16;
/// A node of [`Arena::diff_walk`] whose children are not pushed yet.
const NOT_EXPANDED: u32 = u32::MAX;

/// A node whose derivative is being computed in the current `diff` call.
const PENDING: ExprId = ExprId(u32::MAX);

/// The longest parent list searched by walking it; the parents of a node
/// with more go to the arena's overflow hash table.
const FAN_LIST: u8 = 6;

impl Arena {
    /// An empty arena.
    pub fn new() -> Self {
        Self::default()
    }

    /// An arena with room for about `n` nodes in its per-node vectors (see
    /// [`Arena::reserve_nodes`]), each allocated once at that size.
    pub fn with_capacity(n: usize) -> Self {
        let mut a = Self::default();
        a.reserve_nodes(n);
        a
    }

    /// Room for `n` nodes in the per-node vectors (the nodes, and the
    /// tables of [`Arena::diff`] and [`Arena::diff_focus`]), without
    /// growing the interning table: reserved, not touched, so the vectors
    /// are not copied while they grow to that size.
    pub fn reserve_nodes(&mut self, n: usize) {
        let more = n.saturating_sub(self.nodes.len());
        self.nodes.reserve(more);
        self.stat.reserve(more);
        self.parents.reserve(more);
        self.sibling.reserve(more);
        self.fan.reserve(more);
        for v in [&mut self.stamp, &mut self.focus_stamp] {
            v.reserve(n.saturating_sub(v.len()));
        }
        self.local.reserve(n.saturating_sub(self.local.len()));
        self.memoised.reserve(n.saturating_sub(self.memoised.len()));
        self.focus_mask
            .reserve(n.saturating_sub(self.focus_mask.len()));
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    /// The node `id`.
    pub fn node(&self, id: ExprId) -> Node {
        self.nodes[id.idx()]
    }
    /// Every node, by id (children before parents).
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// Whether `id` is parameter-only: no state, time or unknown below it
    /// (its value is fixed per parameter set).
    pub fn is_static(&self, id: ExprId) -> bool {
        self.stat[id.idx()]
    }
}
