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
//!   Residuals affine in their unknown are solved symbolically; the others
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

use bg_lang::fxhash::FxHashMap as HashMap;

use bg_causality::{CausalModel, StorageCausality};
use bg_lang::diag::Diagnostic;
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
                    "E0999",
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
    adj: Adj,
    /// per-node state index (integral storage; `u32::MAX`: none), dense
    node_state: Vec<u32>,
    /// the (node, state) pairs of `node_state`, in state order
    node_states: Vec<(NodeId, u32)>,
    /// per (node, var) sensor integrator state
    sensor_state: HashMap<(NodeId, PortVar), u32>,
    signal_state: HashMap<SignalId, u32>,
    states: Vec<StateInfo>,
    /// derivative expression per state (filled in `run`)
    derivs: Vec<Option<ExprId>>,
    /// value per bond variable, indexed by [`Var::idx`]
    memo: Vec<Option<ExprId>>,
    /// bond variables being built, indexed by [`Var::idx`]
    in_progress: Vec<bool>,
    torn: HashMap<Var, u32>,
    signal_memo: HashMap<SignalId, ExprId>,
    signal_busy: HashMap<SignalId, ()>,
    param_memo: HashMap<u32, ExprId>,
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
struct Adj {
    /// Bonds of node `i`: `bonds[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    bonds: Vec<BondId>,
}

impl Adj {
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
        Adj { start, bonds }
    }
}

impl std::ops::Index<usize> for Adj {
    type Output = [BondId];
    fn index(&self, n: usize) -> &[BondId] {
        &self.bonds[self.start[n] as usize..self.start[n + 1] as usize]
    }
}

impl<'a> Deriver<'a> {
    fn new(m: &'a FlatModel, c: &'a CausalModel) -> Self {
        let adj = Adj::new(m);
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
            sensor_state: HashMap::default(),
            signal_state: HashMap::default(),
            states: Vec::new(),
            derivs: Vec::new(),
            memo: vec![None; 2 * m.bonds.len()],
            in_progress: vec![false; 2 * m.bonds.len()],
            torn: HashMap::default(),
            signal_memo: HashMap::default(),
            signal_busy: HashMap::default(),
            param_memo: HashMap::default(),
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

    fn err(&mut self, code: &'static str, msg: impl Into<String>, span: Span) -> ExprId {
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

    // ---------------------------------------------------------------- states

    fn declare_states(&mut self) {
        for (i, node) in self.m.nodes.iter().enumerate() {
            let id = NodeId::from(i);
            if !node.kind.is_storage() {
                continue;
            }
            if let Some(StorageCausality::Integral) = self.c.storage.get(i).and_then(|s| s.as_ref())
            {
                let (kind, letter) = if node.kind == NodeKind::C {
                    (StateKind::Displacement(id), "q")
                } else {
                    (StateKind::Momentum(id), "p")
                };
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    [self.m.name(node.name), ".", letter].concat(),
                    kind,
                    zero,
                    node.span,
                );
                self.node_state[i] = st;
                self.node_states.push((id, st));
            }
        }
        for (i, s) in self.m.signals.iter().enumerate() {
            if let SignalKind::State { .. } = s.kind {
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    s.name.clone(),
                    StateKind::Signal(SignalId::from(i)),
                    zero,
                    s.span,
                );
                self.signal_state.insert(SignalId::from(i), st);
            }
        }
    }

    /// Initial values need the laws (e.g. `init e = p0` of a C), so they are
    /// computed after the states exist.
    fn initial_values(&mut self) {
        let entries = self.node_states.clone();
        for (n, s) in entries {
            let node = self.m.node(n);
            let init = match &node.init {
                None => self.a.num(0.0),
                Some(b) => {
                    let (var, e) = &**b;
                    let v = self.lower_param_expr(e, node.span);
                    match (node.kind, var) {
                        (NodeKind::C, PortVar::Q) | (NodeKind::I, PortVar::P) => v,
                        (NodeKind::C, PortVar::E) | (NodeKind::I, PortVar::F) => {
                            match &node.law {
                                Law::Param(coef) => {
                                    let c = self.lower_param_expr(coef, node.span);
                                    self.a.mul(c, v)
                                }
                                Law::Explicit { var: lv, expr } if lv.letter() != var.letter() => {
                                    // q = g(e) written explicitly: evaluate it at e0
                                    let own = [(*var, v)];
                                    self.lower(expr, Some((n, &own)), node.span)
                                }
                                _ => self.err(
                                    "E0501",
                                    format!(
                                        "cannot compute the initial {} of `{}` from its {}: its law gives {} from the state",
                                        if node.kind == NodeKind::C { "displacement" } else { "momentum" },
                                        self.m.name(node.name),
                                        var.letter(),
                                        var.letter()
                                    ),
                                    node.span,
                                ),
                            }
                        }
                        _ => self.err(
                            "E0502",
                            format!(
                                "`init {}` does not apply to `{}`",
                                var.letter(),
                                self.m.name(node.name)
                            ),
                            node.span,
                        ),
                    }
                }
            };
            self.states[s as usize].init = init;
        }
        let mut sigs: Vec<(SignalId, u32)> =
            self.signal_state.iter().map(|(&g, &s)| (g, s)).collect();
        sigs.sort_by_key(|e| e.1);
        for (g, s) in sigs {
            if let SignalKind::State { init, .. } = &self.m.signal(g).kind {
                let span = self.m.signal(g).span;
                let v = self.lower_param_expr(init, span);
                self.states[s as usize].init = v;
            }
        }
    }

    // ------------------------------------------------------------ expressions

    fn param(&mut self, i: u32, span: Span) -> ExprId {
        if let Some(&e) = self.param_memo.get(&i) {
            return e;
        }
        let p = &self.m.params[i as usize];
        let e = match &p.expr {
            Some(expr) => {
                let expr = expr.clone();
                // guard against cyclic derived params (front end rejects them)
                let placeholder = self.a.sym(Sym::Param(i));
                self.param_memo.insert(i, placeholder);
                self.lower(&expr, None, span)
            }
            None => self.a.sym(Sym::Param(i)),
        };
        self.param_memo.insert(i, e);
        e
    }

    fn lower_param_expr(&mut self, e: &Expr, span: Span) -> ExprId {
        self.lower(e, None, span)
    }

    fn signal(&mut self, s: SignalId, span: Span) -> ExprId {
        if let Some(&st) = self.signal_state.get(&s) {
            return self.state_sym(st);
        }
        if let Some(&e) = self.signal_memo.get(&s) {
            return e;
        }
        if self.signal_busy.contains_key(&s) {
            let name = self.m.signal(s).name.clone();
            return self.err(
                "E0503",
                format!("signal `{name}` depends on itself (an algebraic loop through signals)"),
                span,
            );
        }
        self.signal_busy.insert(s, ());
        let m = self.m;
        let sig = m.signal(s);
        let e = match &sig.kind {
            SignalKind::Algebraic(expr) => self.lower(expr, None, sig.span),
            SignalKind::State { .. } => unreachable_state(&mut self.a),
        };
        self.signal_busy.remove(&s);
        self.signal_memo.insert(s, e);
        self.named.push(&sig.name, e, sig.span);
        e
    }

    /// Lower a flat expression. `own` maps the element's own port variables
    /// when lowering its law.
    fn lower(
        &mut self,
        e: &Expr,
        own: Option<(NodeId, &[(PortVar, ExprId)])>,
        span: Span,
    ) -> ExprId {
        match e {
            Expr::Num(v) => self.a.num(*v),
            Expr::Param(p) => self.param(p.0, span),
            Expr::Signal(s) => self.signal(*s, span),
            Expr::Time => self.a.sym(Sym::Time),
            Expr::NodeVar(n, v) => {
                if let Some((self_node, vars)) = own {
                    if *n == self_node {
                        if let Some((_, x)) = vars.iter().find(|(pv, _)| pv == v) {
                            return *x;
                        }
                        let name = self.m.node_name(*n).to_string();
                        return self.err(
                            "E0504",
                            format!(
                                "the law of `{name}` uses `{}`, which is not an input of this law",
                                v.letter()
                            ),
                            span,
                        );
                    }
                }
                self.sensor(*n, *v, span)
            }
            Expr::Neg(x) => {
                let x = self.lower(x, own, span);
                self.a.neg(x)
            }
            Expr::Not(x) => {
                let x = self.lower(x, own, span);
                self.a.f1(F1::Not, x)
            }
            Expr::Bin(op, x, y) => {
                let x = self.lower(x, own, span);
                let y = self.lower(y, own, span);
                match op {
                    BinOp::Add => self.a.add(x, y),
                    BinOp::Sub => self.a.sub(x, y),
                    BinOp::Mul => self.a.mul(x, y),
                    BinOp::Div => self.a.div(x, y),
                    BinOp::Pow => self.a.f2(F2::Pow, x, y),
                    BinOp::Lt => self.a.f2(F2::Lt, x, y),
                    BinOp::Le => self.a.f2(F2::Le, x, y),
                    BinOp::Gt => self.a.f2(F2::Lt, y, x),
                    BinOp::Ge => self.a.f2(F2::Le, y, x),
                    BinOp::Eq => self.a.f2(F2::Eq, x, y),
                    BinOp::Ne => self.a.f2(F2::Ne, x, y),
                    BinOp::And => self.a.f2(F2::And, x, y),
                    BinOp::Or => self.a.f2(F2::Or, x, y),
                }
            }
            Expr::If(c, x, y) => {
                let c = self.lower(c, own, span);
                let x = self.lower(x, own, span);
                let y = self.lower(y, own, span);
                self.a.select(c, x, y)
            }
            Expr::Table(t, x) => {
                let x = self.lower(x, own, span);
                self.a.table(t.0, x)
            }
            Expr::Call(f, args) => {
                let args: Vec<ExprId> = args.iter().map(|x| self.lower(x, own, span)).collect();
                self.builtin(*f, &args, span)
            }
        }
    }

    fn builtin(&mut self, f: Builtin, args: &[ExprId], span: Span) -> ExprId {
        if args.len() != f.arity() {
            return self.err(
                "E0505",
                format!("`{}` expects {} arguments", f.name(), f.arity()),
                span,
            );
        }
        let a = &mut self.a;
        let t = a.sym(Sym::Time);
        let zero = a.num(0.0);
        match f {
            Builtin::Abs => a.f1(F1::Abs, args[0]),
            Builtin::Sign => a.f1(F1::Sign, args[0]),
            Builtin::Tanh => a.f1(F1::Tanh, args[0]),
            Builtin::Sqrt => a.f1(F1::Sqrt, args[0]),
            Builtin::Exp => a.f1(F1::Exp, args[0]),
            Builtin::Ln => a.f1(F1::Ln, args[0]),
            Builtin::Sin => a.f1(F1::Sin, args[0]),
            Builtin::Cos => a.f1(F1::Cos, args[0]),
            Builtin::Tan => a.f1(F1::Tan, args[0]),
            Builtin::Atan => a.f1(F1::Atan, args[0]),
            Builtin::Min => a.f2(F2::Min, args[0], args[1]),
            Builtin::Max => a.f2(F2::Max, args[0], args[1]),
            Builtin::Atan2 => a.f2(F2::Atan2, args[0], args[1]),
            Builtin::Pow => a.f2(F2::Pow, args[0], args[1]),
            Builtin::Clamp => {
                let lo = a.f2(F2::Max, args[0], args[1]);
                a.f2(F2::Min, lo, args[2])
            }
            Builtin::Sat => {
                let m = args[1];
                let nm = a.neg(m);
                let lo = a.f2(F2::Max, args[0], nm);
                a.f2(F2::Min, lo, m)
            }
            Builtin::Deadzone => {
                let (x, d) = (args[0], args[1]);
                let nd = a.neg(d);
                let above = a.f2(F2::Lt, d, x);
                let below = a.f2(F2::Lt, x, nd);
                let xm = a.sub(x, d);
                let xp = a.add(x, d);
                let inner = a.select(below, xp, zero);
                a.select(above, xm, inner)
            }
            Builtin::Step => {
                let c = a.f2(F2::Le, args[0], t);
                a.select(c, args[1], zero)
            }
            Builtin::Ramp => {
                let dt = a.sub(t, args[0]);
                let pos = a.f2(F2::Max, dt, zero);
                a.mul(args[1], pos)
            }
            Builtin::Pulse => {
                let on = a.f2(F2::Le, args[0], t);
                let end = a.add(args[0], args[1]);
                let before_end = a.f2(F2::Lt, t, end);
                let c = a.f2(F2::And, on, before_end);
                a.select(c, args[2], zero)
            }
        }
    }

    // ---------------------------------------------------------------- sensors

    fn one_bond(&self, n: NodeId) -> Option<BondId> {
        self.adj[n.idx()].first().copied()
    }

    /// Sign of an element's own flow relative to its bond's flow: +1 when the
    /// bond points into the element.
    fn orient(&self, n: NodeId, b: BondId) -> f64 {
        if self.m.bond(b).to == n {
            1.0
        } else {
            -1.0
        }
    }

    fn signed(&mut self, s: f64, e: ExprId) -> ExprId {
        if s > 0.0 {
            e
        } else {
            self.a.neg(e)
        }
    }

    fn sensor(&mut self, n: NodeId, v: PortVar, span: Span) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        let kind = node.kind;
        match v {
            PortVar::E | PortVar::F => {
                if kind.is_junction() {
                    let strong = match self.strong_bond(n) {
                        Some(b) => b,
                        None => return self.a.num(0.0),
                    };
                    match (kind, v) {
                        (NodeKind::Zero, PortVar::E) => self.effort(strong),
                        (NodeKind::One, PortVar::F) => self.flow(strong),
                        _ => self.err(
                            "E0506",
                            format!(
                                "`{}({})` is ambiguous: a {}-junction has no single {}",
                                v.letter(),
                                self.m.name(node.name),
                                kind.keyword(),
                                if v == PortVar::E { "effort" } else { "flow" }
                            ),
                            span,
                        ),
                    }
                } else if kind.is_two_port() {
                    self.err(
                        "E0507",
                        format!(
                            "`{}({})`: a two-port has two efforts and two flows",
                            v.letter(),
                            self.m.name(node.name)
                        ),
                        span,
                    )
                } else {
                    let b = match self.one_bond(n) {
                        Some(b) => b,
                        None => return self.a.num(0.0),
                    };
                    if v == PortVar::E {
                        self.effort(b)
                    } else {
                        let f = self.flow(b);
                        if kind.is_source() {
                            f
                        } else {
                            let s = self.orient(n, b);
                            self.signed(s, f)
                        }
                    }
                }
            }
            PortVar::Q | PortVar::P => {
                if let Some(st) = self.state_of(n) {
                    let matches = (kind == NodeKind::C && v == PortVar::Q)
                        || (kind == NodeKind::I && v == PortVar::P);
                    if matches {
                        return self.state_sym(st);
                    }
                }
                // derivative-causality storage: its energy variable is g(x)
                if let Some(l) = self.lambdas.iter().find(|l| l.node == n) {
                    let matches = (kind == NodeKind::C && v == PortVar::Q)
                        || (kind == NodeKind::I && v == PortVar::P);
                    if matches {
                        return l.g;
                    }
                }
                if let Some(&st) = self.sensor_state.get(&(n, v)) {
                    return self.state_sym(st);
                }
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    format!("{}({})", v.letter(), self.m.name(node.name)),
                    StateKind::SensorIntegral(n, v),
                    zero,
                    span,
                );
                self.sensor_state.insert((n, v), st);
                self.state_sym(st)
            }
        }
    }

    // ----------------------------------------------------------- bond values

    /// The end of bond `b` that receives effort.
    fn effort_taker(&self, b: BondId) -> NodeId {
        let bond = self.m.bond(b);
        match self.c.strokes[b.idx()] {
            Stroke::AtTo => bond.to,
            Stroke::AtFrom => bond.from,
        }
    }
    fn other_end(&self, b: BondId, n: NodeId) -> NodeId {
        let bond = self.m.bond(b);
        if bond.from == n {
            bond.to
        } else {
            bond.from
        }
    }
    /// 0-junction: the bond on which it receives effort; 1-junction: the bond
    /// on which it gives effort (receives flow).
    fn strong_bond(&self, j: NodeId) -> Option<BondId> {
        let kind = self.m.node(j).kind;
        self.adj[j.idx()].iter().copied().find(|&b| {
            let takes_effort = self.effort_taker(b) == j;
            match kind {
                NodeKind::Zero => takes_effort,
                _ => !takes_effort,
            }
        })
    }
    fn points_in(&self, b: BondId, n: NodeId) -> bool {
        self.m.bond(b).to == n
    }

    fn effort(&mut self, b: BondId) -> ExprId {
        self.value(Var::E(b))
    }
    fn flow(&mut self, b: BondId) -> ExprId {
        self.value(Var::F(b))
    }

    fn value(&mut self, v: Var) -> ExprId {
        let vi = v.idx();
        if let Some(e) = self.memo[vi] {
            return e;
        }
        if self.in_progress[vi] {
            // re-entered: an algebraic loop. Tear here.
            let (k, z) = self.unknown();
            self.torn.insert(v, k);
            self.memo[vi] = Some(z);
            return z;
        }
        self.in_progress[vi] = true;
        let e = match v {
            Var::E(b) => self.compute_effort(b),
            Var::F(b) => self.compute_flow(b),
        };
        self.in_progress[vi] = false;
        if let Some(&k) = self.torn.get(&v) {
            let z = self.a.sym(Sym::Unknown(k));
            let r = self.a.sub(z, e);
            let (b, what) = match v {
                Var::E(b) => (b, "effort"),
                Var::F(b) => (b, "flow"),
            };
            self.residuals.push(Residual {
                unknown: k,
                residual: r,
                name: format!("{what} of bond {} (algebraic loop)", bond_name(self.m, b)),
                span: self.m.bond(b).span,
            });
            z
        } else {
            self.memo[vi] = Some(e);
            let (b, what) = match v {
                Var::E(b) => (b, "e"),
                Var::F(b) => (b, "f"),
            };
            let m = self.m;
            self.named
                .push_with(e, m.bond(b).span, |s| write_bond_var_name(s, m, what, b));
            e
        }
    }

    fn modulus(&mut self, n: NodeId) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        match &node.law {
            Law::Param(e) => self.lower(e, None, node.span),
            Law::Explicit { expr, .. } => self.lower(expr, None, node.span),
            Law::None => self.err(
                "E0508",
                format!("`{}` has no modulus", self.m.name(node.name)),
                node.span,
            ),
        }
    }

    /// Solve `given = law(y)` for y (an inverted law): symbolic when affine.
    fn invert(
        &mut self,
        n: NodeId,
        given: ExprId,
        law_var: PortVar,
        law: &Expr,
        what: &str,
    ) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        let (k, y) = self.unknown();
        let input = match law_var {
            PortVar::F => PortVar::E,
            PortVar::E => PortVar::F,
            PortVar::Q => PortVar::E,
            PortVar::P => PortVar::F,
        };
        let own = [(input, y)];
        let g = self.lower(law, Some((n, &own)), node.span);
        let r = self.a.sub(given, g);
        self.residuals.push(Residual {
            unknown: k,
            residual: r,
            name: format!("{what} of `{}` (law inverted)", self.m.name(node.name)),
            span: node.span,
        });
        y
    }

    fn compute_effort(&mut self, b: BondId) -> ExprId {
        let taker = self.effort_taker(b);
        let giver = self.other_end(b, taker);
        let m = self.m;
        let node = m.node(giver);
        match node.kind {
            NodeKind::Se | NodeKind::MSe => self.modulus(giver),
            NodeKind::C => {
                let q = match self.state_of(giver) {
                    Some(s) => self.state_sym(s),
                    None => {
                        return self.err(
                            "E0509",
                            format!("`{}` gives effort but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                match &node.law {
                    Law::Param(c) => {
                        let c = self.lower(c, None, node.span);
                        self.a.div(q, c)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let own = [(PortVar::Q, q)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::Q,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(giver, q, PortVar::Q, &expr, "effort")
                    }
                    _ => self.err(
                        "E0510",
                        format!("unsupported law of `{}`", self.m.name(node.name)),
                        node.span,
                    ),
                }
            }
            NodeKind::I => {
                // derivative causality: effort = d/dt p(f)
                let f = self.flow(b);
                let s = self.orient(giver, b);
                let f_own = self.signed(s, f);
                let p = match &node.law {
                    Law::Param(m) => {
                        let m = self.lower(m, None, node.span);
                        self.a.mul(m, f_own)
                    }
                    Law::Explicit {
                        var: PortVar::P,
                        expr,
                    } => {
                        let own = [(PortVar::F, f_own)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let expr = expr.clone();
                        // p from f = φ(p): solve; must be affine to stay explicit
                        let (k, y) = self.unknown();
                        let own = [(PortVar::P, y)];
                        let g = self.lower(&expr, Some((giver, &own)), node.span);
                        let r = self.a.sub(f_own, g);
                        self.residuals.push(Residual {
                            unknown: k,
                            residual: r,
                            name: format!(
                                "momentum of `{}` (derivative causality)",
                                self.m.name(node.name)
                            ),
                            span: node.span,
                        });
                        y
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let (k, lam) = self.unknown();
                self.lambdas.push(Lambda {
                    unknown: k,
                    g: p,
                    node: giver,
                });
                lam
            }
            NodeKind::R | NodeKind::MR => {
                let f = self.flow(b);
                let s = self.orient(giver, b);
                let f_own = self.signed(s, f);
                let e_own = match &node.law {
                    Law::Param(r) => {
                        let r = self.lower(r, None, node.span);
                        self.a.mul(r, f_own)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let own = [(PortVar::F, f_own)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(giver, f_own, PortVar::F, &expr, "effort")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                // e_bond = e_own when the bond points in; for an outward bond the
                // element's flow is -f_bond while efforts agree.
                e_own
            }
            NodeKind::Zero => match self.strong_bond(giver) {
                Some(sb) if sb != b => self.effort(sb),
                _ => self.err(
                    "E0511",
                    format!(
                        "0-junction `{}` has no bond bringing its effort",
                        self.m.name(node.name)
                    ),
                    node.span,
                ),
            },
            NodeKind::One => {
                // b is the strong bond: Σ_in e = Σ_out e
                let b_in = self.points_in(b, giver);
                let mut acc = self.a.num(0.0);
                for k in 0..self.adj[giver.idx()].len() {
                    let ob = self.adj[giver.idx()][k];
                    if ob == b {
                        continue;
                    }
                    let e = self.effort(ob);
                    let same_side = self.points_in(ob, giver) == b_in;
                    acc = if same_side {
                        self.a.sub(acc, e)
                    } else {
                        self.a.add(acc, e)
                    };
                }
                acc
            }
            NodeKind::TF | NodeKind::MTF => {
                let other = self.two_port_other(giver, b);
                let r = self.modulus(giver);
                let e_other = self.effort(other);
                if self.points_in(b, giver) {
                    // e_in = e_out / r
                    self.a.div(e_other, r)
                } else {
                    self.a.mul(r, e_other)
                }
            }
            NodeKind::GY | NodeKind::MGY => {
                let other = self.two_port_other(giver, b);
                let r = self.modulus(giver);
                let f_other = self.flow(other);
                self.a.mul(r, f_other)
            }
            NodeKind::Sf | NodeKind::MSf => self.err(
                "E0512",
                format!(
                    "flow source `{}` cannot impose effort",
                    self.m.name(node.name)
                ),
                node.span,
            ),
        }
    }

    fn two_port_other(&self, n: NodeId, b: BondId) -> BondId {
        self.adj[n.idx()]
            .iter()
            .copied()
            .find(|&x| x != b)
            .unwrap_or(b)
    }

    fn compute_flow(&mut self, b: BondId) -> ExprId {
        let taker = self.effort_taker(b);
        let m = self.m;
        let node = m.node(taker);
        match node.kind {
            NodeKind::Sf | NodeKind::MSf => self.modulus(taker),
            NodeKind::I => {
                let p = match self.state_of(taker) {
                    Some(s) => self.state_sym(s),
                    None => {
                        return self.err(
                            "E0509",
                            format!("`{}` gives flow but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let f_own = match &node.law {
                    Law::Param(m) => {
                        let m = self.lower(m, None, node.span);
                        self.a.div(p, m)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let own = [(PortVar::P, p)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::P,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(taker, p, PortVar::P, &expr, "flow")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::C => {
                // derivative causality: flow = d/dt q(e)
                let e = self.effort(b);
                let q = match &node.law {
                    Law::Param(c) => {
                        let c = self.lower(c, None, node.span);
                        self.a.mul(c, e)
                    }
                    Law::Explicit {
                        var: PortVar::Q,
                        expr,
                    } => {
                        let own = [(PortVar::E, e)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let expr = expr.clone();
                        let (k, y) = self.unknown();
                        let own = [(PortVar::Q, y)];
                        let g = self.lower(&expr, Some((taker, &own)), node.span);
                        let r = self.a.sub(e, g);
                        self.residuals.push(Residual {
                            unknown: k,
                            residual: r,
                            name: format!(
                                "displacement of `{}` (derivative causality)",
                                self.m.name(node.name)
                            ),
                            span: node.span,
                        });
                        y
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let (k, lam) = self.unknown();
                self.lambdas.push(Lambda {
                    unknown: k,
                    g: q,
                    node: taker,
                });
                let s = self.orient(taker, b);
                self.signed(s, lam)
            }
            NodeKind::R | NodeKind::MR => {
                let e = self.effort(b);
                let f_own = match &node.law {
                    Law::Param(r) => {
                        let r = self.lower(r, None, node.span);
                        self.a.div(e, r)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let own = [(PortVar::E, e)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(taker, e, PortVar::E, &expr, "flow")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::Zero => {
                // b is the strong bond: Σ_in f = Σ_out f
                let b_in = self.points_in(b, taker);
                let mut acc = self.a.num(0.0);
                for k in 0..self.adj[taker.idx()].len() {
                    let ob = self.adj[taker.idx()][k];
                    if ob == b {
                        continue;
                    }
                    let f = self.flow(ob);
                    let same_side = self.points_in(ob, taker) == b_in;
                    acc = if same_side {
                        self.a.sub(acc, f)
                    } else {
                        self.a.add(acc, f)
                    };
                }
                acc
            }
            NodeKind::One => match self.strong_bond(taker) {
                Some(sb) if sb != b => self.flow(sb),
                _ => self.err(
                    "E0511",
                    format!(
                        "1-junction `{}` has no bond bringing its flow",
                        self.m.name(node.name)
                    ),
                    node.span,
                ),
            },
            NodeKind::TF | NodeKind::MTF => {
                let other = self.two_port_other(taker, b);
                let r = self.modulus(taker);
                let f_other = self.flow(other);
                if self.points_in(b, taker) {
                    // f_in = r f_out
                    self.a.mul(r, f_other)
                } else {
                    self.a.div(f_other, r)
                }
            }
            NodeKind::GY | NodeKind::MGY => {
                let other = self.two_port_other(taker, b);
                let r = self.modulus(taker);
                let e_other = self.effort(other);
                self.a.div(e_other, r)
            }
            NodeKind::Se | NodeKind::MSe => self.err(
                "E0512",
                format!(
                    "effort source `{}` cannot impose flow",
                    self.m.name(node.name)
                ),
                node.span,
            ),
        }
    }

    // ------------------------------------------------------------------ run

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

fn unreachable_state(a: &mut Arena) -> ExprId {
    a.num(0.0)
}

impl Deriver<'_> {
    /// Energy bookkeeping expressions, built while the bond memo is live.
    fn energy_exprs(&mut self) {
        let mut stored = self.a.num(0.0);
        let mut supplied = self.a.num(0.0);
        let mut dissipated = self.a.num(0.0);
        let half = self.a.num(0.5);
        for i in 0..self.m.nodes.len() {
            let n = NodeId::from(i);
            let m = self.m;
            let node = m.node(n);
            let Some(b) = self.one_bond(n) else { continue };
            if node.kind.bond_count() != Some(1) {
                continue;
            }
            match node.kind {
                NodeKind::C | NodeKind::I => {
                    if let Law::Param(coef) = &node.law {
                        let v = if let Some(s) = self.state_of(n) {
                            self.state_sym(s)
                        } else {
                            // derivative causality: q = C e, p = I f
                            let coef_e = self.lower(coef, None, node.span);
                            let x = if node.kind == NodeKind::C {
                                self.effort(b)
                            } else {
                                let f = self.flow(b);
                                let o = self.orient(n, b);
                                self.signed(o, f)
                            };
                            self.a.mul(coef_e, x)
                        };
                        let coef = self.lower(coef, None, node.span);
                        let v2 = self.a.mul(v, v);
                        let w = self.a.div(v2, coef);
                        let w = self.a.mul(half, w);
                        stored = self.a.add(stored, w);
                    } else {
                        self.energy_complete = false;
                    }
                }
                NodeKind::Se | NodeKind::MSe | NodeKind::Sf | NodeKind::MSf => {
                    let e = self.effort(b);
                    let f = self.flow(b);
                    let p = self.a.mul(e, f);
                    supplied = if self.m.bond(b).from == n {
                        self.a.add(supplied, p)
                    } else {
                        self.a.sub(supplied, p)
                    };
                }
                NodeKind::R | NodeKind::MR => {
                    let e = self.effort(b);
                    let f = self.flow(b);
                    let p = self.a.mul(e, f);
                    dissipated = if self.m.bond(b).to == n {
                        self.a.add(dissipated, p)
                    } else {
                        self.a.sub(dissipated, p)
                    };
                }
                _ => {}
            }
        }
        self.energy_tmp = Some((stored, supplied, dissipated));
    }

    fn is_unknown_in(&self, e: ExprId, set: &[u32]) -> bool {
        self.a
            .depends_on(e, &|s| matches!(s, Sym::Unknown(k) if set.contains(&k)))
    }

    // indices run over states and Newton blocks together (dz[m][j]); ranges read best
    #[allow(clippy::needless_range_loop)]
    fn finish(mut self) -> (EquationSystem, Vec<Diagnostic>) {
        let lam_ids: Vec<u32> = self.lambdas.iter().map(|l| l.unknown).collect();
        let mut derivs: Vec<ExprId> = self.derivs.iter().map(|d| d.unwrap_or(ExprId(0))).collect();
        if self.derivs.iter().any(|d| d.is_none()) {
            // a storage element with no bond: structural checks should have caught it
            let zero = self.a.num(0.0);
            for (i, d) in self.derivs.iter().enumerate() {
                if d.is_none() {
                    derivs[i] = zero;
                }
            }
        }

        // 1. residuals: solve the affine ones symbolically, keep the rest for Newton.
        let mut solved: HashMap<Sym, ExprId> = HashMap::default();
        let mut newton_raw: Vec<(u32, ExprId, String, Span)> = Vec::new();
        let residuals = std::mem::take(&mut self.residuals);
        for r in residuals {
            let z = Sym::Unknown(r.unknown);
            let rr = self.a.subst(r.residual, &solved);
            if self.is_unknown_in(rr, &lam_ids) {
                self.errors.push(
                    Diagnostic::error(
                        "E0520",
                        format!("{}: the loop involves a storage element in derivative causality", r.name),
                        r.span,
                    )
                    .with_help("add a compliance or inertia to break the loop, or reorder the model so the storage elements get integral causality"),
                );
                continue;
            }
            let dr = self.a.diff(rr, z);
            let affine = !self.a.depends_on(dr, &|s| s == z);
            let zero_dr = self.a.as_const(dr) == Some(0.0);
            if zero_dr {
                self.errors.push(
                    Diagnostic::error(
                        "E0521",
                        format!("{}: the equation does not determine the unknown", r.name),
                        r.span,
                    )
                    .with_help(
                        "the loop is singular: check for redundant sources or a zero resistance",
                    ),
                );
                continue;
            }
            if affine {
                let zero = self.a.num(0.0);
                let mut m0 = HashMap::default();
                m0.insert(z, zero);
                let r0 = self.a.subst(rr, &m0);
                let nr0 = self.a.neg(r0);
                let sol = self.a.div(nr0, dr);
                let mut one = HashMap::default();
                one.insert(z, sol);
                let mut keys: Vec<Sym> = solved.keys().copied().collect();
                keys.sort();
                for k in keys {
                    let v = solved[&k];
                    let v2 = self.a.subst(v, &one);
                    solved.insert(k, v2);
                }
                for nr in newton_raw.iter_mut() {
                    nr.1 = self.a.subst(nr.1, &one);
                }
                solved.insert(z, sol);
            } else {
                newton_raw.push((r.unknown, rr, r.name, r.span));
            }
        }
        let apply = |a: &mut Arena, e: ExprId, m: &HashMap<Sym, ExprId>| a.subst(e, m);
        for d in derivs.iter_mut() {
            *d = apply(&mut self.a, *d, &solved);
        }
        let mut outputs = std::mem::take(&mut self.outputs_tmp);
        for o in outputs.iter_mut() {
            o.expr = apply(&mut self.a, o.expr, &solved);
        }
        let mut named = std::mem::take(&mut self.named);
        for x in named.exprs_mut() {
            *x = apply(&mut self.a, *x, &solved);
        }
        let mut energy = self.energy_tmp.take();
        if let Some((s, p, d)) = energy.as_mut() {
            *s = apply(&mut self.a, *s, &solved);
            *p = apply(&mut self.a, *p, &solved);
            *d = apply(&mut self.a, *d, &solved);
        }
        let gs: Vec<ExprId> = self
            .lambdas
            .iter()
            .map(|l| l.g)
            .collect::<Vec<_>>()
            .into_iter()
            .map(|g| apply(&mut self.a, g, &solved))
            .collect();

        // Newton unknowns, ordered so each depends only on earlier ones: the
        // first residual (in the order found) whose other unknowns are all
        // solved is next; when none is, the first group that reads only
        // itself and solved ones is a coupled block. Each residual's reads
        // are found once, and a count of its unsolved ones says when it is
        // ready (asking every remaining residual again at every pick made
        // this cubic in the number of loops).
        let newton_ids: Vec<u32> = newton_raw.iter().map(|n| n.0).collect();
        let mut newton: Vec<NewtonBlock> = Vec::new();
        let mut coupled: Vec<CoupledBlock> = Vec::new();
        {
            use std::collections::BTreeSet;
            let at: HashMap<u32, usize> = newton_ids
                .iter()
                .enumerate()
                .map(|(i, &k)| (k, i))
                .collect();
            let roots: Vec<ExprId> = newton_raw.iter().map(|n| n.1).collect();
            let mut pending = vec![0usize; newton_raw.len()];
            let mut readers: Vec<Vec<usize>> = vec![Vec::new(); newton_raw.len()];
            for (i, syms) in self.a.symbols_each(&roots).into_iter().enumerate() {
                for sym in syms {
                    if let Sym::Unknown(u) = sym {
                        if let Some(&j) = at.get(&u) {
                            if j != i {
                                pending[i] += 1;
                                readers[j].push(i);
                            }
                        }
                    }
                }
            }
            let mut remaining: BTreeSet<usize> = (0..newton_raw.len()).collect();
            let mut ready: BTreeSet<usize> = remaining
                .iter()
                .copied()
                .filter(|&i| pending[i] == 0)
                .collect();
            let mut raw: Vec<Option<(u32, ExprId, String, Span)>> =
                newton_raw.into_iter().map(Some).collect();
            let solved = |i: usize,
                          remaining: &BTreeSet<usize>,
                          pending: &mut Vec<usize>,
                          ready: &mut BTreeSet<usize>| {
                for &r in &readers[i] {
                    pending[r] -= 1;
                    if pending[r] == 0 && remaining.contains(&r) {
                        ready.insert(r);
                    }
                }
            };
            while !remaining.is_empty() {
                if let Some(i) = ready.pop_first() {
                    remaining.remove(&i);
                    let (k, r, name, span) = raw[i].take().expect("each residual once");
                    let z = Sym::Unknown(k);
                    let dr = self.a.diff(r, z);
                    let guess = self.a.num(0.0);
                    newton.push(NewtonBlock {
                        unknown: k,
                        residual: r,
                        dresidual: dr,
                        guess,
                        name,
                        span,
                    });
                    solved(i, &remaining, &mut pending, &mut ready);
                } else {
                    // every remaining residual reads another remaining
                    // unknown: solve the first group that reads only
                    // itself (and earlier blocks) together
                    let order: Vec<usize> = remaining.iter().copied().collect();
                    let rest: Vec<(u32, ExprId, String, Span)> = order
                        .iter()
                        .map(|&i| raw[i].clone().expect("a remaining residual"))
                        .collect();
                    let group = self.coupled_group(&rest);
                    let block = self.coupled_block(&rest, &group, newton.len());
                    for &g in &group {
                        let i = order[g];
                        remaining.remove(&i);
                        raw[i] = None;
                    }
                    for &g in &group {
                        solved(order[g], &remaining, &mut pending, &mut ready);
                    }
                    coupled.push(block);
                }
            }
        }

        // 2. derivative causality: eliminate λ.
        let mut derivative = None;
        if !self.lambdas.is_empty() {
            let n = self.states.len();
            for (k, &g) in gs.iter().enumerate() {
                if self.is_unknown_in(g, &lam_ids) || self.is_unknown_in(g, &newton_ids) {
                    let node = self.m.node(self.lambdas[k].node);
                    self.errors.push(
                        Diagnostic::error(
                            "E0523",
                            format!(
                                "`{}` is in derivative causality, but its input depends on an algebraic loop or another derivative element",
                                self.m.name(node.name)
                            ),
                            node.span,
                        )
                        .with_label("in derivative causality")
                        .with_help(
                            "write its law in the direction that gives the stored quantity (`q = ...` for a C, `p = ...` for an I), or add a compliance or inertia so that it gets integral causality",
                        ),
                    );
                }
            }
            let depends_lam: Vec<bool> = derivs
                .iter()
                .map(|&d| self.is_unknown_in(d, &lam_ids))
                .collect();
            let mut gmat: Vec<Vec<ExprId>> = Vec::new();
            let mut gt: Vec<ExprId> = Vec::new();
            for &g in &gs {
                let row: Vec<ExprId> = (0..n)
                    .map(|j| self.a.diff(g, Sym::State(j as u32)))
                    .collect();
                gmat.push(row);
                gt.push(self.a.diff(g, Sym::Time));
            }
            let zero = self.a.num(0.0);
            let u: Vec<usize> = (0..n)
                .filter(|&j| depends_lam[j] && gmat.iter().any(|row| row[j] != zero))
                .collect();
            {
                let mut wsym = Vec::new();
                for _ in &u {
                    let (k, w) = self.unknown();
                    wsym.push((k, w));
                }
                // λ_k = Σ_j G_kj ẋ_j + ∂g/∂t, with ẋ_j = W_j for j in U
                let mut lam_expr = Vec::new();
                for (k, row) in gmat.iter().enumerate() {
                    let mut acc = gt[k];
                    for j in 0..n {
                        if row[j] == zero {
                            continue;
                        }
                        let xd = match u.iter().position(|&x| x == j) {
                            Some(p) => wsym[p].1,
                            None => derivs[j],
                        };
                        let t = self.a.mul(row[j], xd);
                        acc = self.a.add(acc, t);
                    }
                    lam_expr.push(acc);
                }
                let mut lmap = HashMap::default();
                for (k, l) in self.lambdas.iter().enumerate() {
                    lmap.insert(Sym::Unknown(l.unknown), lam_expr[k]);
                }
                // residuals r_i = W_i − ẋ_i(λ(W))
                let mut amat = Vec::new();
                let mut bvec = Vec::new();
                let wids: Vec<u32> = wsym.iter().map(|w| w.0).collect();
                let mut zero_w = HashMap::default();
                for &(k, _) in &wsym {
                    zero_w.insert(Sym::Unknown(k), zero);
                }
                let mut ok = true;
                let mut residuals = Vec::with_capacity(u.len());
                for (i, &j) in u.iter().enumerate() {
                    let xd = self.a.subst(derivs[j], &lmap);
                    let r = self.a.sub(wsym[i].1, xd);
                    residuals.push(r);
                    for &(k, _) in &wsym {
                        let a_il = self.a.diff(r, Sym::Unknown(k));
                        if self.is_unknown_in(a_il, &wids) {
                            ok = false;
                        }
                        amat.push(a_il);
                    }
                    let r0 = self.a.subst(r, &zero_w);
                    bvec.push(self.a.neg(r0));
                }
                if !ok {
                    let node = self.m.node(self.lambdas[0].node);
                    self.errors.push(
                        Diagnostic::error(
                            "E0525",
                            "the accelerations enter nonlinearly through derivative causality; not supported",
                            node.span,
                        )
                        .with_label("in derivative causality")
                        .with_help(
                            "add a compliance or an inertia beside this element so that it gets integral causality, or make the law it feeds linear in its input",
                        ),
                    );
                } else {
                    let symbolic = u.len() <= MAX_CRAMER;
                    // λ as it is substituted from here on, and the coupled
                    // derivatives' values
                    let (lsub, wval) = if symbolic {
                        // like terms, as a hand derivation collects them (the
                        // pendulum's centripetal terms cancel, sin² + cos² = 1)
                        for x in amat.iter_mut().chain(bvec.iter_mut()) {
                            *x = crate::collect::collect_terms(&mut self.a, *x);
                        }
                        let sol = solve_small(&mut self.a, &amat, &bvec, u.len());
                        let mut wmap = HashMap::default();
                        for (i, &(k, _)) in wsym.iter().enumerate() {
                            wmap.insert(Sym::Unknown(k), sol[i]);
                        }
                        let mut lfinal = HashMap::default();
                        for (k, l) in self.lambdas.iter().enumerate() {
                            let e = self.a.subst(lam_expr[k], &wmap);
                            lfinal.insert(Sym::Unknown(l.unknown), e);
                        }
                        (lfinal, sol)
                    } else {
                        // Beyond the closed form: the residuals r(W) = 0
                        // (linear in the coupled derivatives W) become a
                        // coupled block, solved at each evaluation after
                        // every other block (they may read the other loops'
                        // unknowns); Newton's method on it is one LU solve
                        // and a check. Its sensitivities, and so the
                        // analytic Jacobian, follow the block's size limit.
                        let span = self.m.node(self.lambdas[0].node).span;
                        coupled.push(CoupledBlock {
                            unknowns: wids.clone(),
                            residuals,
                            jacobian: amat.clone(),
                            guesses: vec![zero; u.len()],
                            names: u
                                .iter()
                                .map(|&j| format!("d/dt {}", self.states[j].name))
                                .collect(),
                            spans: vec![span; u.len()],
                            before: newton.len(),
                        });
                        (lmap, wsym.iter().map(|w| w.1).collect())
                    };
                    for d in derivs.iter_mut() {
                        *d = self.a.subst(*d, &lsub);
                    }
                    // The coupled states' derivatives are the solution itself
                    // (r_i = W_i − ẋ_i = 0 there): the same value as ẋ_i with
                    // λ substituted, without computing the balance again.
                    for (i, &j) in u.iter().enumerate() {
                        derivs[j] = wval[i];
                    }
                    for o in outputs.iter_mut() {
                        o.expr = self.a.subst(o.expr, &lsub);
                    }
                    for x in named.exprs_mut() {
                        *x = self.a.subst(*x, &lsub);
                    }
                    if let Some((s, p, d)) = energy.as_mut() {
                        *s = self.a.subst(*s, &lsub);
                        *p = self.a.subst(*p, &lsub);
                        *d = self.a.subst(*d, &lsub);
                    }
                    derivative = Some(DerivativeInfo {
                        elements: self.lambdas.iter().map(|l| l.node).collect(),
                        element_names: self
                            .lambdas
                            .iter()
                            .map(|l| self.m.node_name(l.node).to_string())
                            .collect(),
                        coupled_states: u.iter().map(|&j| self.states[j].name.clone()).collect(),
                        matrix: amat,
                        rhs: bvec,
                        symbolic,
                    });
                }
            }
        }

        // 3. Jacobian (analytic; chain rule through the Newton unknowns).
        // The sensitivities dz_k/dx_j are sparse: a residual reads a few
        // states and a few earlier unknowns, so row k holds only the states
        // it reaches, in increasing j. (Dense rows, every block against
        // every state and every earlier unknown, made this cubic in the
        // size of a model with a nonlinear loop per cell.) The expressions
        // are built in the order the dense loops built them, skipping only
        // terms that are zero, which build no node: the arena, and so the
        // emitted code, is the same.
        let n = self.states.len();
        // every unknown in the order solved, with dz/dx_j and dz/dt
        let mut solved_u: Vec<u32> = Vec::new();
        let mut dz: Vec<Vec<(u32, ExprId)>> = Vec::new(); // (j, dz_k/dx_j), j increasing
        let mut dzdt: Vec<ExprId> = Vec::new();
        // position in solved_u of each unknown solved so far
        let mut solved_at: HashMap<u32, usize> = HashMap::default();
        let mut has_jacobian = true;
        let before: Vec<usize> = coupled.iter().map(|c| c.before).collect();
        let zero = self.a.num(0.0);
        let newton_syms = self
            .a
            .symbols_each(&newton.iter().map(|b| b.residual).collect::<Vec<_>>());
        for blk_ref in block_order(newton.len(), &before) {
            let k = match blk_ref {
                BlockRef::Scalar(k) => k,
                BlockRef::Coupled(c) => {
                    let from = solved_u.len();
                    has_jacobian &= self.coupled_sensitivities(
                        &coupled[c],
                        &mut solved_u,
                        &solved_at,
                        &mut dz,
                        &mut dzdt,
                    );
                    for (m, &u) in solved_u.iter().enumerate().skip(from) {
                        solved_at.insert(u, m);
                    }
                    continue;
                }
            };
            let blk = &newton[k];
            let (states, earlier) = split_syms(&newton_syms[k], &solved_at);
            let cols = sensitivity_columns(&states, earlier.iter().map(|&m| &dz[m]), n);
            let mut drm: Vec<ExprId> = Vec::with_capacity(earlier.len());
            let mut row = Vec::with_capacity(cols.len());
            for &j in &cols {
                let acc = chain_rule(
                    &mut self.a,
                    blk.residual,
                    Sym::State(j),
                    &earlier,
                    &solved_u,
                    &mut drm,
                    |m| entry(&dz[m], j),
                );
                let q = self.a.div(acc, blk.dresidual);
                let q = self.a.neg(q);
                if q != zero {
                    row.push((j, q));
                }
            }
            let acc = chain_rule(
                &mut self.a,
                blk.residual,
                Sym::Time,
                &earlier,
                &solved_u,
                &mut drm,
                |m| Some(dzdt[m]),
            );
            let q = self.a.div(acc, blk.dresidual);
            dzdt.push(self.a.neg(q));
            dz.push(row);
            solved_at.insert(blk.unknown, solved_u.len());
            solved_u.push(blk.unknown);
        }
        let mut jac = Vec::new();
        let mut dfdt = Vec::new();
        let all_syms = self.a.symbols_each(&derivs);
        for (i, &d) in derivs.iter().enumerate() {
            let syms = &all_syms[i];
            // the walks below visit only the nodes that depend on the symbol
            self.a.diff_focus(d, syms);
            let (states, dz_dep) = split_syms(syms, &solved_at);
            let cols = if dz_dep.is_empty() {
                states
            } else {
                sensitivity_columns(&states, dz_dep.iter().map(|&k| &dz[k]), n)
            };
            let mut dd: Vec<ExprId> = Vec::with_capacity(dz_dep.len());
            for &j in &cols {
                let e = chain_rule(
                    &mut self.a,
                    d,
                    Sym::State(j),
                    &dz_dep,
                    &solved_u,
                    &mut dd,
                    |k| entry(&dz[k], j),
                );
                if e != zero {
                    jac.push((i, j as usize, e));
                }
            }
            let et = chain_rule(
                &mut self.a,
                d,
                Sym::Time,
                &dz_dep,
                &solved_u,
                &mut dd,
                |k| Some(dzdt[k]),
            );
            dfdt.push(et);
        }
        self.a.diff_unfocus();
        let mut jacobian_pattern = None;
        if !has_jacobian {
            // the sensitivities of a large coupled block are not derived,
            // but where each derivative can depend on is known
            dfdt.clear();
            jacobian_pattern = Some(self.structural_pattern(&all_syms, &newton, &coupled));
        }

        // 4. discontinuity times: comparisons of t with parameter-only expressions.
        let mut disc = Vec::new();
        let roots: Vec<ExprId> = derivs
            .iter()
            .copied()
            .chain(outputs.iter().map(|o| o.expr))
            .collect();
        let time = self.a.sym(Sym::Time);
        for id in self.a.topo(&roots) {
            let cand = match self.a.node(id) {
                Node::F2(F2::Lt | F2::Le, x, y) if x == time => Some(y),
                Node::F2(F2::Lt | F2::Le, x, y) if y == time => Some(x),
                Node::F2(F2::Sub, x, y) if x == time => Some(y),
                _ => None,
            };
            if let Some(c) = cand {
                let only_params = !self.a.depends_on(c, &|s| !matches!(s, Sym::Param(_)));
                if only_params && !disc.contains(&c) {
                    disc.push(c);
                }
            }
        }

        let params = self
            .m
            .params
            .iter()
            .map(|p| ParamInfo {
                name: p.name.clone(),
                value: p.value,
                unit: p.unit.clone(),
                doc: p.doc.clone(),
                derived: p.expr.is_some(),
                span: p.span,
            })
            .collect();
        let energy = energy.map(|(stored, supplied, dissipated)| EnergyExprs {
            stored,
            supplied,
            dissipated,
            complete: self.energy_complete,
        });
        let errors = std::mem::take(&mut self.errors);
        let sys = EquationSystem {
            name: self.m.name.clone(),
            arena: self.a,
            states: self.states,
            params,
            newton,
            coupled,
            derivs,
            outputs,
            named,
            jacobian: has_jacobian.then_some(jac),
            jacobian_pattern,
            dfdt,
            energy,
            discontinuities: disc,
            derivative,
            sim: self.m.sim.clone(),
        };
        (sys, errors)
    }
}

/// Largest coupled block whose sensitivities dz/dx are derived in closed
/// form (Cramer's rule on ∂R/∂z); larger blocks leave the model without an
/// analytic Jacobian (the runtime then uses finite differences).
const MAX_CRAMER: usize = 3;

impl Deriver<'_> {
    /// The first group of mutually dependent unknowns among `remaining`
    /// (each `(unknown, residual, name, span)`) that reads no other remaining
    /// unknown: a sink strongly connected component of the graph "residual k
    /// reads unknown j". Indices into `remaining`, ascending.
    fn coupled_group(&self, remaining: &[(u32, ExprId, String, Span)]) -> Vec<usize> {
        let r = remaining.len();
        let pos: HashMap<u32, usize> = remaining
            .iter()
            .enumerate()
            .map(|(i, x)| (x.0, i))
            .collect();
        let roots: Vec<ExprId> = remaining.iter().map(|x| x.1).collect();
        let reads: Vec<Vec<usize>> = self
            .a
            .symbols_each(&roots)
            .into_iter()
            .map(|syms| {
                syms.into_iter()
                    .filter_map(|s| match s {
                        Sym::Unknown(u) => pos.get(&u).copied(),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        // reach[i]: the unknowns residual i reads, directly or through others
        let reach: Vec<Vec<bool>> = (0..r)
            .map(|i| {
                let mut seen = vec![false; r];
                let mut stack = vec![i];
                while let Some(k) = stack.pop() {
                    for &j in &reads[k] {
                        if !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
                seen
            })
            .collect();
        for (i, ri) in reach.iter().enumerate() {
            // i's component: the unknowns that reach i back
            let comp: Vec<usize> = (0..r)
                .filter(|&j| j == i || (ri[j] && reach[j][i]))
                .collect();
            if (0..r).all(|j| !ri[j] || comp.contains(&j)) {
                return comp;
            }
        }
        // unreachable (a finite graph has a sink component); solve all together
        (0..r).collect()
    }

    /// The coupled block of `remaining[group]`, solved before the scalar
    /// block `before`.
    fn coupled_block(
        &mut self,
        remaining: &[(u32, ExprId, String, Span)],
        group: &[usize],
        before: usize,
    ) -> CoupledBlock {
        let unknowns: Vec<u32> = group.iter().map(|&i| remaining[i].0).collect();
        let residuals: Vec<ExprId> = group.iter().map(|&i| remaining[i].1).collect();
        let mut jacobian = Vec::with_capacity(group.len() * group.len());
        for &r in &residuals {
            for &u in &unknowns {
                let d = self.a.diff(r, Sym::Unknown(u));
                jacobian.push(d);
            }
        }
        let zero = self.a.num(0.0);
        CoupledBlock {
            unknowns,
            residuals,
            jacobian,
            guesses: vec![zero; group.len()],
            names: group.iter().map(|&i| remaining[i].2.clone()).collect(),
            spans: group.iter().map(|&i| remaining[i].3).collect(),
            before,
        }
    }

    /// The structural nonzeros `(i, j)` of ∂f/∂x from the symbols each
    /// derivative reads (`deriv_syms`): its states, directly or through the
    /// unknowns of the blocks
    /// (an unknown reads what its block's residuals read, the unknowns of
    /// earlier blocks included). Rows ascending, columns ascending in each.
    fn structural_pattern(
        &self,
        deriv_syms: &[Vec<Sym>],
        newton: &[NewtonBlock],
        coupled: &[CoupledBlock],
    ) -> Vec<(usize, usize)> {
        // the states each unknown depends on, sorted
        let mut reads: HashMap<u32, Vec<u32>> = HashMap::default();
        let states_of = |syms: &[Sym], reads: &HashMap<u32, Vec<u32>>, out: &mut Vec<u32>| {
            for s in syms {
                match s {
                    Sym::State(j) => out.push(*j),
                    Sym::Unknown(k) => {
                        if let Some(r) = reads.get(k) {
                            out.extend_from_slice(r);
                        }
                    }
                    _ => {}
                }
            }
        };
        let before: Vec<usize> = coupled.iter().map(|c| c.before).collect();
        for b in block_order(newton.len(), &before) {
            let (unknowns, residuals): (Vec<u32>, Vec<ExprId>) = match b {
                BlockRef::Scalar(k) => (vec![newton[k].unknown], vec![newton[k].residual]),
                BlockRef::Coupled(c) => (coupled[c].unknowns.clone(), coupled[c].residuals.clone()),
            };
            let mut dep = Vec::new();
            for syms in self.a.symbols_each(&residuals) {
                states_of(&syms, &reads, &mut dep);
            }
            dep.sort_unstable();
            dep.dedup();
            for u in unknowns {
                reads.insert(u, dep.clone());
            }
        }
        let mut pattern = Vec::new();
        let mut cols = Vec::new();
        for (i, syms) in deriv_syms.iter().enumerate() {
            cols.clear();
            states_of(syms, &reads, &mut cols);
            cols.sort_unstable();
            cols.dedup();
            pattern.extend(cols.iter().map(|&j| (i, j as usize)));
        }
        pattern
    }

    /// dz/dx_j and dz/dt of a coupled block by implicit differentiation,
    /// ∂R/∂z · dz = −(∂R/∂x + Σ ∂R/∂z_e · dz_e) over the earlier unknowns
    /// z_e, solved by Cramer's rule; appended to `solved_u`, `dz` (sparse
    /// rows, as in [`Deriver::finish`]), `dzdt`. False (empty rows and NaN
    /// for dz/dt: the Jacobian is not used) for a block larger than
    /// [`MAX_CRAMER`].
    fn coupled_sensitivities(
        &mut self,
        blk: &CoupledBlock,
        solved_u: &mut Vec<u32>,
        solved_at: &HashMap<u32, usize>,
        dz: &mut Vec<Vec<(u32, ExprId)>>,
        dzdt: &mut Vec<ExprId>,
    ) -> bool {
        let n = self.states.len();
        let m = blk.unknowns.len();
        if m > MAX_CRAMER {
            let nan = self.a.num(f64::NAN);
            for &u in &blk.unknowns {
                solved_u.push(u);
                dz.push(Vec::new());
                dzdt.push(nan);
            }
            return false;
        }
        let zero = self.a.num(0.0);
        // each residual's symbols by a walk of its own size (one array of
        // the arena per block would be quadratic in the number of blocks)
        let per: Vec<(Vec<u32>, Vec<usize>)> = blk
            .residuals
            .iter()
            .map(|&r| split_syms(&self.a.symbols(&[r]), solved_at))
            .collect();
        let states: Vec<u32> = per.iter().flat_map(|p| p.0.iter().copied()).collect();
        let mut earlier: Vec<usize> = per.iter().flat_map(|p| p.1.iter().copied()).collect();
        earlier.sort_unstable();
        earlier.dedup();
        let cols = sensitivity_columns(&states, earlier.iter().map(|&e| &dz[e]), n);
        // ∂R_r/∂z_e of each residual, built at the first column
        let mut dre: Vec<Vec<ExprId>> = vec![Vec::new(); m];
        let mut column = |a: &mut Arena, s: Sym, prev: &dyn Fn(usize) -> Option<ExprId>| {
            let mut rhs = Vec::with_capacity(m);
            for (ri, &r) in blk.residuals.iter().enumerate() {
                let acc = chain_rule(a, r, s, &per[ri].1, solved_u, &mut dre[ri], prev);
                rhs.push(a.neg(acc));
            }
            solve_small(a, &blk.jacobian, &rhs, m)
        };
        let mut rows: Vec<Vec<(u32, ExprId)>> = vec![Vec::new(); m];
        for &j in &cols {
            let sol = column(&mut self.a, Sym::State(j), &|e| entry(&dz[e], j));
            for (row, x) in rows.iter_mut().zip(sol) {
                if x != zero {
                    row.push((j, x));
                }
            }
        }
        let t_sol = column(&mut self.a, Sym::Time, &|e| Some(dzdt[e]));
        for ((&u, row), t) in blk.unknowns.iter().zip(rows).zip(t_sol) {
            solved_u.push(u);
            dz.push(row);
            dzdt.push(t);
        }
        true
    }
}

/// `∂f/∂s + Σ_e ∂f/∂z_e · prev(e)` over the solved unknowns z_e that f
/// reads (`earlier`, positions in `solved_u`): one column of the chain rule,
/// with `prev(e)` the sensitivity dz_e/ds (None where it is zero). The
/// derivatives ∂f/∂z_e are built at the first column and kept in `df_dz`
/// for the others, in the order the dense loops built them, each before
/// its product (the arena's order, and so the output, is theirs).
fn chain_rule(
    a: &mut Arena,
    f: ExprId,
    s: Sym,
    earlier: &[usize],
    solved_u: &[u32],
    df_dz: &mut Vec<ExprId>,
    prev: impl Fn(usize) -> Option<ExprId>,
) -> ExprId {
    let mut acc = a.diff(f, s);
    for (x, &e) in earlier.iter().enumerate() {
        if df_dz.len() == x {
            df_dz.push(a.diff(f, Sym::Unknown(solved_u[e])));
        }
        if let Some(p) = prev(e) {
            let t = a.mul(df_dz[x], p);
            acc = a.add(acc, t);
        }
    }
    acc
}

/// The states of `syms` (in its order) and the positions, increasing, of
/// its unknowns solved so far (`solved_at`).
fn split_syms(syms: &[Sym], solved_at: &HashMap<u32, usize>) -> (Vec<u32>, Vec<usize>) {
    let mut states = Vec::new();
    let mut earlier = Vec::new();
    for s in syms {
        match *s {
            Sym::State(j) => states.push(j),
            Sym::Unknown(u) => {
                if let Some(&m) = solved_at.get(&u) {
                    earlier.push(m);
                }
            }
            _ => {}
        }
    }
    earlier.sort_unstable();
    (states, earlier)
}

/// The columns where a sensitivity can be nonzero, increasing: `states` and
/// those of the `rows` it reads, and column 0 (where the dense loops built
/// the derivatives by the earlier unknowns first; kept for the arena's
/// order) when there are states at all.
fn sensitivity_columns<'r>(
    states: &[u32],
    rows: impl Iterator<Item = &'r Vec<(u32, ExprId)>>,
    n: usize,
) -> Vec<u32> {
    let mut cols: Vec<u32> = states.to_vec();
    for r in rows {
        cols.extend(r.iter().map(|e| e.0));
    }
    if n > 0 {
        cols.push(0);
    }
    cols.sort_unstable();
    cols.dedup();
    cols
}

/// Entry `j` of a sparse row (increasing columns).
fn entry(row: &[(u32, ExprId)], j: u32) -> Option<ExprId> {
    row.binary_search_by_key(&j, |e| e.0).ok().map(|k| row[k].1)
}

/// Solve A x = b (n ≤ 3, row-major A) symbolically by Cramer's rule.
fn solve_small(a: &mut Arena, m: &[ExprId], b: &[ExprId], n: usize) -> Vec<ExprId> {
    let det = |a: &mut Arena, mm: &[ExprId]| -> ExprId { det_n(a, mm, n) };
    let d = det(a, m);
    (0..n)
        .map(|col| {
            let mut mc = m.to_vec();
            for row in 0..n {
                mc[row * n + col] = b[row];
            }
            let dc = det(a, &mc);
            a.div(dc, d)
        })
        .collect()
}

fn det_n(a: &mut Arena, m: &[ExprId], n: usize) -> ExprId {
    match n {
        0 => a.num(1.0),
        1 => m[0],
        2 => {
            let x = a.mul(m[0], m[3]);
            let y = a.mul(m[1], m[2]);
            a.sub(x, y)
        }
        _ => {
            // 3x3 by cofactor expansion on the first row
            let mut acc = a.num(0.0);
            for c in 0..3 {
                let mut minor = Vec::with_capacity(4);
                for r in 1..3 {
                    for cc in 0..3 {
                        if cc != c {
                            minor.push(m[r * 3 + cc]);
                        }
                    }
                }
                let dm = det_n(a, &minor, 2);
                let t = a.mul(m[c], dm);
                acc = if c == 1 { a.sub(acc, t) } else { a.add(acc, t) };
            }
            acc
        }
    }
}
