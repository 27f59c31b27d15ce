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

use bg_lang::fxhash::FxHashMap as HashMap;

/// Handle of a node in an [`Arena`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

impl ExprId {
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

/// Functions of one argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum F1 {
    Neg,
    Abs,
    Sign,
    Tanh,
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Atan,
    /// Logical not: 1 if the argument is 0, else 0.
    Not,
}

/// Functions of two arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum F2 {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Min,
    Max,
    Atan2,
    /// Comparisons give 1.0 or 0.0.
    Lt,
    Le,
    Eq,
    Ne,
    And,
    Or,
}

impl F2 {
    fn commutative(self) -> bool {
        matches!(
            self,
            F2::Add | F2::Mul | F2::Min | F2::Max | F2::Eq | F2::Ne | F2::And | F2::Or
        )
    }
}

/// A DAG node. Constants are stored by bit pattern so nodes can be hashed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    Const(u64),
    Sym(Sym),
    F1(F1, ExprId),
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
    pub name: String,
    pub xs: Vec<f64>,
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
    pub fn slope(&self, x: f64) -> f64 {
        match self.segment(x) {
            Some(i) => (self.ys[i + 1] - self.ys[i]) / (self.xs[i + 1] - self.xs[i]),
            None => 0.0,
        }
    }
}

/// The overflow interning table of an [`Arena`]: open addressing over node
/// ids, an id (4 bytes) per slot, compared through the arena's nodes. It
/// holds only the parents of the nodes with more than [`FAN_LIST`] parents
/// (see [`Arena::intern`]); the others are found by their youngest child.
#[derive(Clone, Debug, Default)]
struct InternTable {
    /// [`EMPTY`] or a node id; a power of two long, at most half full.
    slots: Vec<u32>,
    len: usize,
}

/// An empty slot of an [`InternTable`], and the end of a parent list.
const EMPTY: u32 = u32::MAX;

impl InternTable {
    fn hash(n: &Node) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = bg_lang::fxhash::FxHasher::default();
        n.hash(&mut h);
        h.finish()
    }

    /// The slot for a hash: its top bits (FxHash's low bits mix worst).
    fn home(&self, h: u64) -> usize {
        let bits = self.slots.len().trailing_zeros();
        (h.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize
    }

    /// Room for one more id: the table doubles (its ids re-inserted) before
    /// it would be more than half full.
    fn make_room(&mut self, nodes: &[Node]) {
        if 2 * (self.len + 1) <= self.slots.len() {
            return;
        }
        let want = (2 * self.slots.len()).max(64);
        let old = std::mem::replace(&mut self.slots, vec![EMPTY; want]);
        self.len = 0;
        for id in old.into_iter().filter(|&id| id != EMPTY) {
            self.insert(nodes, id);
        }
    }

    /// Insert an id that is not in the table (the caller made room).
    fn insert(&mut self, nodes: &[Node], id: u32) {
        let mask = self.slots.len() - 1;
        let mut i = self.home(Self::hash(&nodes[id as usize]));
        while self.slots[i] != EMPTY {
            i = (i + 1) & mask;
        }
        self.slots[i] = id;
        self.len += 1;
    }

    /// The id of `n`, if the table has it.
    fn find(&self, n: &Node, nodes: &[Node]) -> Option<ExprId> {
        if self.slots.is_empty() {
            return None;
        }
        let mask = self.slots.len() - 1;
        let mut i = self.home(Self::hash(n));
        loop {
            match self.slots[i] {
                EMPTY => return None,
                id if nodes[id as usize] == *n => return Some(ExprId(id)),
                _ => i = (i + 1) & mask,
            }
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
    consts: HashMap<u64, ExprId>,
    pub tables: Vec<TableData>,
    /// ∂n/∂s per symbol s, for the nodes of [`Arena::memoised`]: one small
    /// map per symbol keeps the lookups of one differentiation in cache (a
    /// single map keyed by (n, s) grew to millions of entries on large
    /// models and missed on every probe). A symbol gets its map with its
    /// first entry.
    diff_memo: Vec<HashMap<ExprId, ExprId>>,
    /// Index in `diff_memo` per symbol.
    diff_slot: HashMap<Sym, u32>,
    /// The map of `diff_memo` for the symbol being differentiated.
    cur: HashMap<ExprId, ExprId>,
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

/// The largest child of a node (None for a leaf).
#[inline]
fn max_child(n: &Node) -> Option<u32> {
    match *n {
        Node::Const(_) | Node::Sym(_) => None,
        Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => Some(a.0),
        Node::F2(_, a, b) => Some(a.0.max(b.0)),
        Node::Select(c, a, b) => Some(c.0.max(a.0).max(b.0)),
    }
}

pub fn f1_eval(f: F1, a: f64) -> f64 {
    match f {
        F1::Neg => -a,
        F1::Abs => a.abs(),
        F1::Sign => {
            if a > 0.0 {
                1.0
            } else if a < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        F1::Tanh => a.tanh(),
        F1::Sqrt => a.sqrt(),
        F1::Exp => a.exp(),
        F1::Ln => a.ln(),
        F1::Sin => a.sin(),
        F1::Cos => a.cos(),
        F1::Tan => a.tan(),
        F1::Atan => a.atan(),
        F1::Not => b2f(a == 0.0),
    }
}

fn b2f(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

pub fn f2_eval(f: F2, a: f64, b: f64) -> f64 {
    match f {
        F2::Add => a + b,
        F2::Sub => a - b,
        F2::Mul => a * b,
        F2::Div => a / b,
        F2::Pow => pow_eval(a, b),
        F2::Min => a.min(b),
        F2::Max => a.max(b),
        F2::Atan2 => a.atan2(b),
        F2::Lt => b2f(a < b),
        F2::Le => b2f(a <= b),
        F2::Eq => b2f(a == b),
        F2::Ne => b2f(a != b),
        F2::And => b2f(a != 0.0 && b != 0.0),
        F2::Or => b2f(a != 0.0 || b != 0.0),
    }
}

/// `a^b`, with small integer exponents done by multiplication (as emitted code does).
pub fn pow_eval(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b == 3.0 {
        a * a * a
    } else if b == 0.5 {
        a.sqrt()
    } else if b == 0.25 {
        a.sqrt().sqrt()
    } else if b == -1.0 {
        1.0 / a
    } else if b.fract() == 0.0 && b.abs() <= 64.0 {
        a.powi(b as i32)
    } else {
        a.powf(b)
    }
}

/// The visited nodes of one walk over an arena of `len` nodes: a hash set
/// while the walk is small, a mark per node once it has visited more than
/// one in 64 of them. A walk costs its own size either way: called once
/// per Newton block (on its residual) or per emitted block, a mark per
/// node of the arena made the callers quadratic in the model's size.
struct Visited {
    set: bg_lang::fxhash::FxHashSet<u32>,
    marks: Vec<bool>,
    len: usize,
}

impl Visited {
    fn new(len: usize) -> Self {
        Visited {
            set: Default::default(),
            marks: Vec::new(),
            len,
        }
    }

    /// Mark `n`; true the first time.
    fn insert(&mut self, n: ExprId) -> bool {
        if !self.marks.is_empty() {
            return !std::mem::replace(&mut self.marks[n.idx()], true);
        }
        let new = self.set.insert(n.0);
        if new && self.set.len() * 64 > self.len {
            self.marks = vec![false; self.len];
            for &k in &self.set {
                self.marks[k as usize] = true;
            }
            self.set = Default::default();
        }
        new
    }
}

/// Start a new generation of a generation-stamped table (an entry is valid
/// when its stamp equals the generation): bump the counter, clearing the
/// stamps when it wraps, and grow the table to `len` entries. Returns
/// whether it grew, so the caller grows its tables of values with it.
fn next_generation(generation: &mut u32, stamp: &mut Vec<u32>, len: usize) -> bool {
    *generation = generation.wrapping_add(1);
    if *generation == 0 {
        stamp.fill(0);
        *generation = 1;
    }
    if stamp.len() < len {
        stamp.resize(len, 0);
        true
    } else {
        false
    }
}

impl Arena {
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

    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    pub fn node(&self, id: ExprId) -> Node {
        self.nodes[id.idx()]
    }
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// Whether `id` is parameter-only: no state, time or unknown below it
    /// (its value is fixed per parameter set).
    pub fn is_static(&self, id: ExprId) -> bool {
        self.stat[id.idx()]
    }

    /// `1 / b` for a parameter-only `b`, written the simplest way:
    /// `1 / (1/k)` is `k` and `1 / (V/β)` is `β / V`.
    fn recip(&mut self, b: ExprId) -> ExprId {
        match self.node(b) {
            Node::F2(F2::Div, n, d) if self.is(n, 1.0) => d,
            Node::F2(F2::Div, n, d) => self.f2(F2::Div, d, n),
            _ => {
                let one = self.num(1.0);
                self.f2(F2::Div, one, b)
            }
        }
    }

    /// The product of two parameter-only factors, as one fraction when
    /// either is one: `(n1/d1) (n2/d2) = (n1 n2) / (d1 d2)`.
    fn static_mul(&mut self, x: ExprId, y: ExprId) -> ExprId {
        let frac = |a: &mut Arena, e: ExprId| match a.node(e) {
            Node::F2(F2::Div, n, d) => (n, d),
            _ => (e, a.num(1.0)),
        };
        let (nx, dx) = frac(self, x);
        let (ny, dy) = frac(self, y);
        if self.is(dx, 1.0) && self.is(dy, 1.0) {
            return self.f2(F2::Mul, x, y);
        }
        let n = self.f2(F2::Mul, nx, ny);
        let d = self.f2(F2::Mul, dx, dy);
        self.f2(F2::Div, n, d)
    }

    /// The slot of a symbol's node in the direct-indexed tables (grown to
    /// hold it).
    fn sym_slot(&mut self, s: Sym) -> &mut u32 {
        let (v, i) = match s {
            Sym::State(i) => (&mut self.sym_state, i),
            Sym::Param(i) => (&mut self.sym_param, i),
            Sym::Unknown(i) => (&mut self.sym_unknown, i),
            Sym::Time => unreachable!("time has its own slot"),
        };
        let i = i as usize;
        if v.len() <= i {
            v.resize(i + 1, EMPTY);
        }
        &mut v[i]
    }

    fn intern(&mut self, n: Node) -> ExprId {
        // symbols: direct-indexed, not hashed
        if let Node::Sym(s) = n {
            let known = match s {
                Sym::Time => self.sym_time,
                _ => {
                    let slot = *self.sym_slot(s);
                    (slot != EMPTY).then_some(ExprId(slot))
                }
            };
            if let Some(id) = known {
                return id;
            }
            let id = self.push_node(n);
            match s {
                Sym::Time => self.sym_time = Some(id),
                _ => *self.sym_slot(s) = id.0,
            }
            return id;
        }
        if let Node::Const(b) = n {
            if let Some(&id) = self.consts.get(&b) {
                return id;
            }
            let id = self.push_node(n);
            self.consts.insert(b, id);
            return id;
        }
        let c = max_child(&n).expect("a node with children") as usize;
        if self.fan[c] <= FAN_LIST {
            // the list holds every node whose youngest child is c
            let mut p = self.parents[c];
            while p != EMPTY {
                if self.nodes[p as usize] == n {
                    return ExprId(p);
                }
                p = self.sibling[p as usize];
            }
            let id = self.push_node(n);
            self.sibling[id.idx()] = self.parents[c];
            self.parents[c] = id.0;
            self.fan[c] += 1;
            if self.fan[c] > FAN_LIST {
                // from now on c's parents are looked up by hash
                let mut p = self.parents[c];
                while p != EMPTY {
                    self.overflow.make_room(&self.nodes);
                    self.overflow.insert(&self.nodes, p);
                    p = self.sibling[p as usize];
                }
            }
            return id;
        }
        if let Some(id) = self.overflow.find(&n, &self.nodes) {
            return id;
        }
        let id = self.push_node(n);
        self.overflow.make_room(&self.nodes);
        self.overflow.insert(&self.nodes, id.0);
        id
    }

    /// Append a node that is not in the arena; its id.
    fn push_node(&mut self, n: Node) -> ExprId {
        let id = ExprId(self.nodes.len() as u32);
        let st = match n {
            Node::Const(_) | Node::Sym(Sym::Param(_)) => true,
            Node::Sym(_) => false,
            Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => self.stat[a.idx()],
            Node::F2(_, a, b) => self.stat[a.idx()] && self.stat[b.idx()],
            Node::Select(c, a, b) => self.stat[c.idx()] && self.stat[a.idx()] && self.stat[b.idx()],
        };
        self.stat.push(st);
        self.nodes.push(n);
        self.parents.push(EMPTY);
        self.sibling.push(EMPTY);
        self.fan.push(0);
        id
    }

    pub fn num(&mut self, v: f64) -> ExprId {
        // normalise -0.0 to 0.0 so they share a node
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }
    pub fn sym(&mut self, s: Sym) -> ExprId {
        self.intern(Node::Sym(s))
    }
    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }
    fn is(&self, id: ExprId, v: f64) -> bool {
        self.as_const(id) == Some(v)
    }

    pub fn f1(&mut self, f: F1, a: ExprId) -> ExprId {
        if let Some(x) = self.as_const(a) {
            let r = f1_eval(f, x);
            if r.is_finite() {
                return self.num(r);
            }
        }
        match (f, self.node(a)) {
            (F1::Neg, Node::F1(F1::Neg, inner)) => return inner,
            (F1::Neg, Node::F2(F2::Sub, x, y)) => return self.f2(F2::Sub, y, x),
            (F1::Abs, Node::F1(F1::Abs, _)) => return a,
            (F1::Abs, Node::F1(F1::Neg, inner)) => return self.f1(F1::Abs, inner),
            // odd functions: f(-x) = -f(x), so that f(x) and f(-x) share a node
            (F1::Tanh | F1::Sin | F1::Tan | F1::Atan, Node::F1(F1::Neg, inner)) => {
                let fx = self.f1(f, inner);
                return self.f1(F1::Neg, fx);
            }
            _ => {}
        }
        self.intern(Node::F1(f, a))
    }

    pub fn f2(&mut self, f: F2, a: ExprId, b: ExprId) -> ExprId {
        let (ca, cb) = (self.as_const(a), self.as_const(b));
        if let (Some(x), Some(y)) = (ca, cb) {
            let r = f2_eval(f, x, y);
            if r.is_finite() {
                return self.num(r);
            }
        }
        match f {
            F2::Add => {
                if self.is(a, 0.0) {
                    return b;
                }
                if self.is(b, 0.0) {
                    return a;
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    return self.f2(F2::Sub, a, nb);
                }
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    return self.f2(F2::Sub, b, na);
                }
            }
            F2::Sub => {
                if self.is(b, 0.0) {
                    return a;
                }
                if self.is(a, 0.0) {
                    return self.f1(F1::Neg, b);
                }
                if a == b {
                    return self.num(0.0);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    return self.f2(F2::Add, a, nb);
                }
            }
            F2::Mul => {
                if self.is(a, 0.0) || self.is(b, 0.0) {
                    return self.num(0.0);
                }
                if self.is(a, 1.0) {
                    return b;
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(a, -1.0) {
                    return self.f1(F1::Neg, b);
                }
                if self.is(b, -1.0) {
                    return self.f1(F1::Neg, a);
                }
                // pull negations out: (-x)*y = -(x*y)
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    let m = self.f2(F2::Mul, na, b);
                    return self.f1(F1::Neg, m);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    let m = self.f2(F2::Mul, a, nb);
                    return self.f1(F1::Neg, m);
                }
                // fold constant factors: c1 * (c2 * x) = (c1 c2) * x
                if let (Some(c1), Node::F2(F2::Mul, x, y)) = (ca, self.node(b)) {
                    if let Some(c2) = self.as_const(x) {
                        let c = self.num(c1 * c2);
                        return self.f2(F2::Mul, c, y);
                    }
                }
                // gather parameter-only factors: s1 * (s2 * x) = (s1 s2) * x,
                // one multiplication per evaluation with s1 s2 hoisted
                let (sa, sb) = (self.is_static(a), self.is_static(b));
                if sa != sb {
                    let (s1, d) = if sa { (a, b) } else { (b, a) };
                    if let Node::F2(F2::Mul, p, q) = self.node(d) {
                        let pair = match (self.is_static(p), self.is_static(q)) {
                            (true, false) => Some((p, q)),
                            (false, true) => Some((q, p)),
                            _ => None,
                        };
                        if let Some((s2, d2)) = pair {
                            let ss = self.static_mul(s1, s2);
                            return self.f2(F2::Mul, ss, d2);
                        }
                    }
                }
            }
            F2::Div => {
                if self.is(a, 0.0) {
                    return self.num(0.0);
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(b, -1.0) {
                    return self.f1(F1::Neg, a);
                }
                if a == b {
                    return self.num(1.0);
                }
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    let d = self.f2(F2::Div, na, b);
                    return self.f1(F1::Neg, d);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    let d = self.f2(F2::Div, a, nb);
                    return self.f1(F1::Neg, d);
                }
                // by a parameter-only divisor: times its reciprocal, which
                // the back ends compute once per parameter set
                if self.is_static(b) && !self.is_static(a) {
                    let r = self.recip(b);
                    return self.f2(F2::Mul, a, r);
                }
            }
            F2::Pow => {
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(b, 0.0) {
                    return self.num(1.0);
                }
                // x^0.5 and x^0.25 as square roots: several times cheaper than
                // powf, and what a careful hand-written orifice law does
                if self.is(b, 0.5) {
                    return self.f1(F1::Sqrt, a);
                }
                if self.is(b, 0.25) {
                    let r = self.f1(F1::Sqrt, a);
                    return self.f1(F1::Sqrt, r);
                }
            }
            _ => {}
        }
        let (a, b) = if f.commutative() && b < a {
            (b, a)
        } else {
            (a, b)
        };
        self.intern(Node::F2(f, a, b))
    }

    pub fn select(&mut self, c: ExprId, a: ExprId, b: ExprId) -> ExprId {
        if let Some(cv) = self.as_const(c) {
            return if cv != 0.0 { a } else { b };
        }
        if a == b {
            return a;
        }
        self.intern(Node::Select(c, a, b))
    }

    pub fn table(&mut self, t: u32, a: ExprId) -> ExprId {
        if let Some(x) = self.as_const(a) {
            if let Some(tab) = self.tables.get(t as usize) {
                let v = tab.eval(x);
                return self.num(v);
            }
        }
        self.intern(Node::Table(t, a))
    }

    /// Slope of table `t` at `a` (the derivative of [`Arena::table`]).
    pub fn table_slope(&mut self, t: u32, a: ExprId) -> ExprId {
        self.intern(Node::TableSlope(t, a))
    }

    // Convenience builders.
    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Add, a, b)
    }
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Sub, a, b)
    }
    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Mul, a, b)
    }
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Div, a, b)
    }
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        self.f1(F1::Neg, a)
    }
    pub fn sum(&mut self, terms: &[ExprId]) -> ExprId {
        let mut acc = self.num(0.0);
        for &t in terms {
            acc = self.add(acc, t);
        }
        acc
    }

    /// Children of a node, in order.
    pub fn children(&self, id: ExprId) -> Vec<ExprId> {
        let (k, m) = self.kids(id);
        k[..m].to_vec()
    }

    /// Children of a node, in order, without allocating: `k[..m]`.
    #[inline]
    fn kids(&self, id: ExprId) -> ([ExprId; 3], usize) {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => ([id; 3], 0),
            Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => ([a; 3], 1),
            Node::F2(_, a, b) => ([a, b, b], 2),
            Node::Select(c, a, b) => ([c, a, b], 3),
        }
    }

    /// Does `e` depend on symbol `s`? (memo-free DFS with a visited set)
    pub fn depends_on(&self, e: ExprId, pred: &dyn Fn(Sym) -> bool) -> bool {
        let mut seen = Visited::new(self.nodes.len());
        let mut stack = vec![e];
        while let Some(n) = stack.pop() {
            if !seen.insert(n) {
                continue;
            }
            match self.node(n) {
                Node::Sym(s) if pred(s) => return true,
                _ => {
                    let (k, m) = self.kids(n);
                    stack.extend_from_slice(&k[..m]);
                }
            }
        }
        false
    }

    /// All symbols reachable from the roots.
    pub fn symbols(&self, roots: &[ExprId]) -> Vec<Sym> {
        let mut seen = Visited::new(self.nodes.len());
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(n) = stack.pop() {
            if !seen.insert(n) {
                continue;
            }
            match self.node(n) {
                Node::Sym(s) => out.push(s),
                _ => {
                    let (k, m) = self.kids(n);
                    stack.extend_from_slice(&k[..m]);
                }
            }
        }
        out.sort();
        out
    }

    /// The symbols of each root separately, in one pass over a shared visit
    /// stamp (linear in the sum of the roots' DAG sizes, not roots × arena).
    pub fn symbols_each(&self, roots: &[ExprId]) -> Vec<Vec<Sym>> {
        let mut stamp = vec![0u32; self.nodes.len()];
        let mut out = Vec::with_capacity(roots.len());
        let mut stack = Vec::new();
        // collected in one scratch buffer, then copied at their exact size
        // (no Vec grown per root)
        let mut syms = Vec::new();
        for (i, &r) in roots.iter().enumerate() {
            let mark = i as u32 + 1;
            syms.clear();
            stack.push(r);
            while let Some(n) = stack.pop() {
                if stamp[n.idx()] == mark {
                    continue;
                }
                stamp[n.idx()] = mark;
                match self.node(n) {
                    Node::Sym(s) => syms.push(s),
                    Node::Const(_) => {}
                    Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => stack.push(a),
                    Node::F2(_, a, b) => {
                        stack.push(a);
                        stack.push(b);
                    }
                    Node::Select(c, a, b) => {
                        stack.push(c);
                        stack.push(a);
                        stack.push(b);
                    }
                }
            }
            syms.sort();
            out.push(syms.to_vec());
        }
        out
    }

    /// Restrict the following [`Arena::diff`] calls on `root`'s sub-DAG to
    /// the nodes that depend on the symbol differentiated by: `syms` must be
    /// every symbol reachable from `root` (as [`Arena::symbols_each`] gives
    /// them). A node that does not depend on `s` has ∂/∂s = 0, which
    /// `diff_node` would return without interning anything, so the results
    /// and the arena are the same as without the focus; only the walk is
    /// shorter. Ends with [`Arena::diff_unfocus`].
    pub fn diff_focus(&mut self, root: ExprId, syms: &[Sym]) {
        self.focus_syms.clear();
        self.focus_syms
            .extend(syms.iter().copied().filter(|s| !matches!(s, Sym::Param(_))));
        if self.focus_syms.len() > 64 {
            self.focus_on = false;
            return;
        }
        self.focus_on = true;
        if next_generation(&mut self.focus_gen, &mut self.focus_stamp, self.nodes.len()) {
            self.focus_mask.resize(self.nodes.len(), 0);
        }
        // post-order: children (smaller ids) before their parents
        let mut stack = std::mem::take(&mut self.diff_stack);
        stack.clear();
        stack.push((root, false));
        while let Some((n, expanded)) = stack.pop() {
            let i = n.idx();
            if !expanded {
                if self.focus_stamp[i] == self.focus_gen {
                    continue;
                }
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if self.focus_stamp[c.idx()] != self.focus_gen {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            if self.focus_stamp[i] == self.focus_gen {
                continue;
            }
            let mask = match self.node(n) {
                Node::Sym(t) => self
                    .focus_syms
                    .iter()
                    .position(|&x| x == t)
                    .map_or(0, |b| 1u64 << b),
                _ => {
                    let (k, m) = self.kids(n);
                    k[..m]
                        .iter()
                        .fold(0, |acc, c| acc | self.focus_mask[c.idx()])
                }
            };
            self.focus_mask[i] = mask;
            self.focus_stamp[i] = self.focus_gen;
        }
        self.diff_stack = stack;
    }

    /// End of [`Arena::diff_focus`].
    pub fn diff_unfocus(&mut self) {
        self.focus_on = false;
    }

    /// The bit of `s` in the focus, when `e` lies in it; `Some(0)`: `e` does
    /// not depend on `s`.
    fn focus_bit(&self, e: ExprId, s: Sym) -> Option<u64> {
        if !self.focus_on || matches!(s, Sym::Param(_)) {
            return None;
        }
        if self.focus_stamp.get(e.idx()) != Some(&self.focus_gen) {
            return None;
        }
        Some(
            self.focus_syms
                .iter()
                .position(|&x| x == s)
                .map_or(0, |b| 1u64 << b),
        )
    }

    /// ∂e/∂s, simplified, memoised.
    pub fn diff(&mut self, e: ExprId, s: Sym) -> ExprId {
        let bit = self.focus_bit(e, s);
        if let Some(b) = bit {
            if self.focus_mask[e.idx()] & b == 0 {
                return self.num(0.0);
            }
        }
        let slot = self.diff_slot.get(&s).map(|&k| k as usize);
        if self.memoised.get(e.idx()) == Some(&true) {
            if let Some(&d) = slot.and_then(|k| self.diff_memo[k].get(&e)) {
                return d;
            }
        }
        if let Some(k) = slot {
            self.cur = std::mem::take(&mut self.diff_memo[k]);
        }
        if next_generation(&mut self.generation, &mut self.stamp, self.nodes.len()) {
            self.local.resize(self.nodes.len(), PENDING);
            self.memoised.resize(self.nodes.len(), false);
        }
        // iterative post-order to avoid deep recursion on long chains
        let mut stack = std::mem::take(&mut self.diff_walk);
        stack.clear();
        stack.push((e, NOT_EXPANDED));
        // interned here rather than per node: nothing else is interned
        // before the first `diff_node`, so the ids are the same
        let zero = self.num(0.0);
        let bit = bit.unwrap_or(0);
        // nodes differentiated so far in this call
        let mut done = 0u32;
        while let Some((n, at)) = stack.pop() {
            if self.known(n, zero, bit) {
                continue;
            }
            if at == NOT_EXPANDED {
                stack.push((n, done));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !self.known(c, zero, bit) {
                        stack.push((c, NOT_EXPANDED));
                    }
                }
                continue;
            }
            let d = self.diff_node(n, s, zero);
            let i = n.idx();
            self.local[i] = d;
            if done - at >= MEMO_WORK {
                self.cur.insert(n, d);
                self.memoised[i] = true;
            }
            done += 1;
        }
        let r = self.local[e.idx()];
        self.diff_walk = stack;
        match slot {
            Some(k) => self.diff_memo[k] = std::mem::take(&mut self.cur),
            None if !self.cur.is_empty() => {
                self.diff_slot.insert(s, self.diff_memo.len() as u32);
                self.diff_memo.push(std::mem::take(&mut self.cur));
            }
            None => {}
        }
        r
    }

    /// Is ∂n/∂s known in the current [`Arena::diff`] call (from this call or
    /// an earlier one for the same symbol)? Only nodes that existed when the
    /// call started are asked.
    /// With a focus bit (`bit != 0`, see [`Arena::diff_focus`]), a node of
    /// the focus that does not depend on the symbol is known to be 0 (and
    /// not stored in the symbol's memo).
    #[inline]
    fn known(&mut self, n: ExprId, zero: ExprId, bit: u64) -> bool {
        let i = n.idx();
        if self.stamp[i] == self.generation {
            return self.local[i] != PENDING;
        }
        self.stamp[i] = self.generation;
        if bit != 0
            && self.focus_stamp.get(i) == Some(&self.focus_gen)
            && self.focus_mask[i] & bit == 0
        {
            self.local[i] = zero;
            return true;
        }
        if self.memoised[i] {
            return self.recall(n);
        }
        self.local[i] = PENDING;
        false
    }

    /// [`Arena::known`] for a node in some symbol's memo: is it in this one?
    #[cold]
    #[inline(never)]
    fn recall(&mut self, n: ExprId) -> bool {
        let d = self.cur.get(&n).copied().unwrap_or(PENDING);
        self.local[n.idx()] = d;
        d != PENDING
    }

    /// ∂n/∂s of a child, computed earlier in the same [`Arena::diff`].
    fn d(&self, n: ExprId, _s: Sym) -> ExprId {
        let d = self.local[n.idx()];
        debug_assert!(d != PENDING && self.stamp[n.idx()] == self.generation);
        d
    }

    fn diff_node(&mut self, n: ExprId, s: Sym, zero: ExprId) -> ExprId {
        match self.node(n) {
            Node::Const(_) => zero,
            Node::Sym(t) => {
                if t == s {
                    self.num(1.0)
                } else {
                    zero
                }
            }
            Node::F1(f, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                let g = match f {
                    F1::Neg => return self.neg(da),
                    F1::Abs => self.f1(F1::Sign, a),
                    F1::Sign | F1::Not => return zero,
                    F1::Tanh => {
                        let th = self.f1(F1::Tanh, a);
                        let th2 = self.mul(th, th);
                        let one = self.num(1.0);
                        self.sub(one, th2)
                    }
                    F1::Sqrt => {
                        let sq = self.f1(F1::Sqrt, a);
                        let two = self.num(2.0);
                        let den = self.mul(two, sq);
                        let one = self.num(1.0);
                        self.div(one, den)
                    }
                    F1::Exp => self.f1(F1::Exp, a),
                    F1::Ln => {
                        let one = self.num(1.0);
                        self.div(one, a)
                    }
                    F1::Sin => self.f1(F1::Cos, a),
                    F1::Cos => {
                        let s = self.f1(F1::Sin, a);
                        self.neg(s)
                    }
                    F1::Tan => {
                        let t = self.f1(F1::Tan, a);
                        let t2 = self.mul(t, t);
                        let one = self.num(1.0);
                        self.add(one, t2)
                    }
                    F1::Atan => {
                        let a2 = self.mul(a, a);
                        let one = self.num(1.0);
                        let den = self.add(one, a2);
                        self.div(one, den)
                    }
                };
                self.mul(g, da)
            }
            Node::F2(f, a, b) => {
                let (da, db) = (self.d(a, s), self.d(b, s));
                if da == zero && db == zero {
                    return zero;
                }
                match f {
                    F2::Add => self.add(da, db),
                    F2::Sub => self.sub(da, db),
                    F2::Mul => {
                        let x = self.mul(da, b);
                        let y = self.mul(a, db);
                        self.add(x, y)
                    }
                    F2::Div => {
                        // (da*b - a*db)/b^2 = da/b - (a/b)*db/b
                        let q = self.div(da, b);
                        if db == zero {
                            return q;
                        }
                        let ab = self.div(n, b);
                        let r = self.mul(ab, db);
                        self.sub(q, r)
                    }
                    F2::Pow => {
                        if let Some(c) = self.as_const(b) {
                            let cm1 = self.num(c - 1.0);
                            let cc = self.num(c);
                            let p = self.f2(F2::Pow, a, cm1);
                            let g = self.mul(cc, p);
                            self.mul(g, da)
                        } else {
                            // d(a^b) = a^b (db ln a + b da / a)
                            let ln = self.f1(F1::Ln, a);
                            let t1 = self.mul(db, ln);
                            let ba = self.div(b, a);
                            let t2 = self.mul(ba, da);
                            let sum = self.add(t1, t2);
                            self.mul(n, sum)
                        }
                    }
                    F2::Min => {
                        let c = self.f2(F2::Le, a, b);
                        self.select(c, da, db)
                    }
                    F2::Max => {
                        let c = self.f2(F2::Le, b, a);
                        self.select(c, da, db)
                    }
                    F2::Atan2 => {
                        // atan2(y, x): (x dy - y dx) / (x^2 + y^2)
                        let x_dy = self.mul(b, da);
                        let y_dx = self.mul(a, db);
                        let num = self.sub(x_dy, y_dx);
                        let x2 = self.mul(b, b);
                        let y2 = self.mul(a, a);
                        let den = self.add(x2, y2);
                        self.div(num, den)
                    }
                    F2::Lt | F2::Le | F2::Eq | F2::Ne | F2::And | F2::Or => zero,
                }
            }
            Node::Select(c, a, b) => {
                let (da, db) = (self.d(a, s), self.d(b, s));
                self.select(c, da, db)
            }
            Node::Table(t, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                let sl = self.intern(Node::TableSlope(t, a));
                self.mul(sl, da)
            }
            Node::TableSlope(..) => zero,
        }
    }

    /// Replace symbols by expressions (memoised per call).
    pub fn subst(&mut self, e: ExprId, map: &HashMap<Sym, ExprId>) -> ExprId {
        let mut memo: HashMap<ExprId, ExprId> = HashMap::default();
        self.subst_memo(e, map, &mut memo)
    }

    /// Substitution sharing a memo across several roots.
    pub fn subst_memo(
        &mut self,
        e: ExprId,
        map: &HashMap<Sym, ExprId>,
        memo: &mut HashMap<ExprId, ExprId>,
    ) -> ExprId {
        if map.is_empty() {
            return e;
        }
        let mut stack = vec![(e, false)];
        while let Some((n, expanded)) = stack.pop() {
            if memo.contains_key(&n) {
                continue;
            }
            if !expanded {
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !memo.contains_key(&c) {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            let r = match self.node(n) {
                Node::Const(_) => n,
                Node::Sym(s) => map.get(&s).copied().unwrap_or(n),
                Node::F1(f, a) => {
                    let a = memo[&a];
                    self.f1(f, a)
                }
                Node::F2(f, a, b) => {
                    let (a, b) = (memo[&a], memo[&b]);
                    self.f2(f, a, b)
                }
                Node::Select(c, a, b) => {
                    let (c, a, b) = (memo[&c], memo[&a], memo[&b]);
                    self.select(c, a, b)
                }
                Node::Table(t, a) => {
                    let a = memo[&a];
                    self.table(t, a)
                }
                Node::TableSlope(t, a) => {
                    let a = memo[&a];
                    self.intern(Node::TableSlope(t, a))
                }
            };
            memo.insert(n, r);
        }
        memo[&e]
    }

    /// Evaluate with a symbol lookup (reference semantics for tests and folding).
    pub fn eval(&self, e: ExprId, env: &dyn Fn(Sym) -> f64) -> f64 {
        let mut memo: HashMap<ExprId, f64> = HashMap::default();
        let mut stack = vec![(e, false)];
        while let Some((n, expanded)) = stack.pop() {
            if memo.contains_key(&n) {
                continue;
            }
            if !expanded {
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !memo.contains_key(&c) {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            let v = match self.node(n) {
                Node::Const(b) => f64::from_bits(b),
                Node::Sym(s) => env(s),
                Node::F1(f, a) => f1_eval(f, memo[&a]),
                Node::F2(f, a, b) => f2_eval(f, memo[&a], memo[&b]),
                Node::Select(c, a, b) => {
                    if memo[&c] != 0.0 {
                        memo[&a]
                    } else {
                        memo[&b]
                    }
                }
                Node::Table(t, a) => self.tables[t as usize].eval(memo[&a]),
                Node::TableSlope(t, a) => self.tables[t as usize].slope(memo[&a]),
            };
            memo.insert(n, v);
        }
        memo[&e]
    }

    /// Nodes reachable from `roots`, children before parents (a topological order).
    pub fn topo(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        // one stack for all the roots (not a Vec allocated per root)
        let mut stack = Vec::new();
        for &r in roots {
            stack.clear();
            stack.push((r, false));
            while let Some((n, expanded)) = stack.pop() {
                if expanded {
                    out.push(n);
                    continue;
                }
                if seen[n.idx()] {
                    continue;
                }
                seen[n.idx()] = true;
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in k[..m].iter().rev() {
                    if !seen[c.idx()] {
                        stack.push((c, false));
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Interning finds a node again whether its youngest child keeps its
    /// parents in a list (up to [`FAN_LIST`]) or has overflowed into the
    /// hash table, and before and after the overflow.
    #[test]
    fn interning_finds_nodes_by_list_and_after_overflow() {
        // 40 products p_k · sin(y), the parameters made first: sin(y) is
        // the youngest child of all of them, and its list overflows
        let mut b = Arena::new();
        let params: Vec<ExprId> = (0..40).map(|k| b.sym(Sym::Param(k))).collect();
        let y = b.sym(Sym::State(0));
        let sy = b.f1(F1::Sin, y);
        let prods: Vec<ExprId> = params.iter().map(|&p| b.f2(F2::Mul, p, sy)).collect();
        assert!(b.fan[sy.idx()] > FAN_LIST);
        let len = b.len();
        // each found again (the first FAN_LIST went to the list, then all
        // to the hash table), none built twice
        for (k, &p) in params.iter().enumerate() {
            assert_eq!(b.f2(F2::Mul, p, sy), prods[k]);
            assert_eq!(b.f2(F2::Mul, sy, p), prods[k]);
        }
        assert_eq!(b.len(), len);
        let mut distinct = prods.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(distinct.len(), params.len());
        // a node with few parents: found through its list
        let two = b.num(2.0);
        let cy = b.f1(F1::Cos, y);
        let c2 = b.f2(F2::Add, cy, two);
        assert_eq!(b.f2(F2::Add, two, cy), c2);
        assert_eq!((b.fan[cy.idx()], b.parents[cy.idx()]), (1, c2.0));
    }

    #[test]
    fn divisions_by_parameters_become_products_and_factors_gather() {
        let mut a = Arena::new();
        let (x, k, m) = (
            a.sym(Sym::State(0)),
            a.sym(Sym::Param(0)),
            a.sym(Sym::Param(1)),
        );
        let one = a.num(1.0);
        // x / (k m) = x * (1 / (k m))
        let km = a.mul(k, m);
        let e = a.div(x, km);
        let rkm = a.div(one, km);
        assert_eq!(a.node(e), Node::F2(F2::Mul, x.min(rkm), x.max(rkm)));
        // k * (m * x) / m = ((k m) / m) * x: one product per evaluation
        let mx = a.mul(m, x);
        let kmx = a.mul(k, mx);
        assert_eq!(a.node(kmx), Node::F2(F2::Mul, km.min(x), km.max(x)));
        let e1 = a.div(kmx, m);
        let f = a.div(km, m);
        assert_eq!(a.node(e1), Node::F2(F2::Mul, f.min(x), f.max(x)));
        // x / (1 / k) = k x, x / (m / k) = x * (k / m)
        let rk = a.div(one, k);
        let e2 = a.div(x, rk);
        assert_eq!(e2, a.mul(k, x));
        let mk = a.div(m, k);
        let e3 = a.div(x, mk);
        let km_ = a.div(k, m);
        assert_eq!(e3, a.mul(x, km_));
        // a dynamic divisor stays a division, a static quotient is static
        let q = a.div(m, x);
        assert!(matches!(a.node(q), Node::F2(F2::Div, _, _)));
        assert!(a.is_static(mk) && !a.is_static(e3));
        // the values are those of the written forms to rounding
        let env = |s: Sym| match s {
            Sym::State(_) => 0.37,
            Sym::Param(0) => 3.0,
            _ => 7.0e-3,
        };
        let (xv, kv, mv) = (0.37, 3.0, 7.0e-3);
        for (e, v) in [
            (e, xv / (kv * mv)),
            (e1, kv * (mv * xv) / mv),
            (e2, xv / (1.0 / kv)),
            (e3, xv / (mv / kv)),
        ] {
            let u = a.eval(e, &env);
            assert!((u - v).abs() <= 4.0 * f64::EPSILON * v.abs(), "{u} {v}");
        }
    }

    #[test]
    fn hash_consing_shares_nodes() {
        let mut a = Arena::new();
        let x = a.sym(Sym::State(0));
        let y = a.sym(Sym::State(1));
        let s1 = a.add(x, y);
        let s2 = a.add(y, x);
        assert_eq!(s1, s2);
        let two = a.num(2.0);
        let three = a.num(3.0);
        let six = a.mul(two, three);
        assert_eq!(a.as_const(six), Some(6.0));
        let z = a.mul(x, two);
        let zero = a.num(0.0);
        assert_eq!(a.mul(z, zero), zero);
    }

    /// The same expressions, built in the same order, differentiated with
    /// and without `diff_focus`: the same derivatives and the same arena.
    #[test]
    fn focused_diff_is_the_same() {
        fn build(a: &mut Arena) -> Vec<ExprId> {
            let x = a.sym(Sym::State(0));
            let y = a.sym(Sym::State(1));
            let z = a.sym(Sym::Unknown(0));
            let p = a.sym(Sym::Param(0));
            let t = a.sym(Sym::Time);
            let sx = a.f1(F1::Sin, x);
            let py = a.mul(p, y);
            let q = a.div(sx, py);
            let th = a.f1(F1::Tanh, z);
            let c = a.f2(F2::Lt, t, p);
            let sel = a.select(c, q, th);
            let pp = a.mul(p, p);
            let e1 = a.add(sel, pp);
            let e2 = a.sub(q, x);
            let e3 = a.mul(pp, y);
            vec![e1, e2, e3]
        }
        let syms = [
            Sym::State(0),
            Sym::State(1),
            Sym::State(2),
            Sym::Unknown(0),
            Sym::Param(0),
            Sym::Time,
        ];
        let run = |focus: bool| {
            let mut a = Arena::new();
            let roots = build(&mut a);
            let each = a.symbols_each(&roots);
            let mut out = Vec::new();
            for (r, rs) in roots.iter().zip(&each) {
                if focus {
                    a.diff_focus(*r, rs);
                }
                for &s in &syms {
                    out.push(a.diff(*r, s));
                }
            }
            a.diff_unfocus();
            (out, a.nodes().to_vec())
        };
        let (d0, n0) = run(false);
        let (d1, n1) = run(true);
        assert_eq!(d0, d1);
        assert_eq!(n0, n1);
    }

    #[test]
    fn derivatives_match_hand_rules() {
        let mut a = Arena::new();
        let x = a.sym(Sym::State(0));
        // f = x * sin(x) / (1 + x^2)
        let s = a.f1(F1::Sin, x);
        let num = a.mul(x, s);
        let two = a.num(2.0);
        let x2 = a.f2(F2::Pow, x, two);
        let one = a.num(1.0);
        let den = a.add(one, x2);
        let f = a.div(num, den);
        let df = a.diff(f, Sym::State(0));
        for &xv in &[-1.3f64, 0.2, 0.7, 2.5] {
            let env = |_s: Sym| xv;
            let exact = ((xv.sin() + xv * xv.cos()) * (1.0 + xv * xv) - xv * xv.sin() * 2.0 * xv)
                / (1.0 + xv * xv).powi(2);
            let got = a.eval(df, &env);
            assert!((got - exact).abs() < 1e-12, "{got} vs {exact}");
        }
    }

    #[test]
    fn substitution_and_eval() {
        let mut a = Arena::new();
        let x = a.sym(Sym::State(0));
        let u = a.sym(Sym::Unknown(0));
        let e = a.mul(x, u);
        let three = a.num(3.0);
        let mut m = HashMap::default();
        m.insert(Sym::Unknown(0), three);
        let r = a.subst(e, &m);
        assert_eq!(a.eval(r, &|_| 2.0), 6.0);
    }
}
