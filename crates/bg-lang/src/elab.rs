//! Elaboration: components, instances, flattening, name resolution, units
//! and checks, from the ASTs of the loaded files to a [`FlatModel`].

use crate::ast::{self, ExprKind, LawItem, StmtKind, UnOp};
use crate::diag::Diagnostic;
use crate::fxhash::{FxHashMap as HashMap, FxHashSet as HashSet};
use crate::ir::*;
use crate::load::{normalize, LoadedFile};
use crate::names::did_you_mean;
use crate::units::{self, dim, parse_unit};

/// Maximum depth of component instances inside each other.
pub const MAX_INSTANCE_DEPTH: usize = 32;
/// Maximum depth of user function calls inside each other.
pub const MAX_CALL_DEPTH: usize = 64;

type Dv = Option<Dim>;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ent {
    Param(ParamId),
    Signal(SignalId),
    Node(NodeId),
    Inst(usize),
    Table(TableId),
    Port(usize),
}

struct PortDecl<'a> {
    name: String,
    domain: Option<Domain>,
    target: &'a ast::Path,
    span: Span,
    resolved: Option<Option<NodeId>>,
}

#[derive(Clone, Copy)]
struct FnDef<'a> {
    name: &'a ast::Ident,
    params: &'a [ast::Ident],
    body: &'a ast::Expr,
    /// Scope whose parameters the body sees (None: no parameters).
    scope: Option<usize>,
}

struct Scope<'a> {
    path: String,
    comp_name: String,
    /// Names borrow the AST's identifiers (no allocation per declaration).
    names: Names<'a>,
    ports: Vec<PortDecl<'a>>,
    fns: HashMap<String, FnDef<'a>>,
    stmts: &'a [ast::Stmt],
    is_top: bool,
    /// The ends of this scope's bond statements, in order, that were already
    /// declared nodes of this scope when the bond statement was reached
    /// (`NO_NODE` for the others): looked up while the scope's table entry is
    /// still in cache, and not again by [`Elab::resolve_bonds`].
    early: Vec<u32>,
}

/// A scope's names in declaration order, with their entities, found through
/// an open-addressing table of `u64` slots (the name's 32-bit hash, then its
/// index + 1; linear probing, at most half full). At 100,000 cells the top
/// scope holds 500,000 names: the slots take 8 MB, probed at random, the
/// names and entities are written in order and read mostly near the last
/// declarations (a `HashMap` of the same put 49 MB of 48-byte buckets under
/// random access).
#[derive(Default)]
struct Names<'a> {
    keys: Vec<&'a str>,
    vals: Vec<(Ent, Span)>,
    slots: Vec<u64>,
}

impl<'a> Names<'a> {
    fn hash(key: &str) -> u32 {
        use std::hash::Hasher;
        let mut h = crate::fxhash::FxHasher::default();
        h.write(key.as_bytes());
        h.finish() as u32
    }
    /// The slot holding `key`, or the empty one where it would go.
    fn find(&self, key: &str, h: u32) -> usize {
        let mask = self.slots.len() - 1;
        let mut i = h as usize & mask;
        loop {
            let s = self.slots[i];
            if s == 0 {
                return i;
            }
            if (s >> 32) as u32 == h && self.keys[(s as u32 - 1) as usize] == key {
                return i;
            }
            i = (i + 1) & mask;
        }
    }
    fn get(&self, key: &str) -> Option<&(Ent, Span)> {
        if self.slots.is_empty() {
            return None;
        }
        let s = self.slots[self.find(key, Self::hash(key))];
        match s {
            0 => None,
            _ => self.vals.get((s as u32 - 1) as usize),
        }
    }
    /// Room for `n` more names.
    fn reserve(&mut self, n: usize) {
        self.keys.reserve(n);
        self.vals.reserve(n);
        self.grow_to(self.keys.len() + n);
    }
    fn grow_to(&mut self, len: usize) {
        let want = (2 * len).next_power_of_two().max(16);
        if want <= self.slots.len() {
            return;
        }
        let old = std::mem::replace(&mut self.slots, vec![0; want]);
        let mask = want - 1;
        for s in old.into_iter().filter(|&s| s != 0) {
            let mut i = (s >> 32) as usize & mask;
            while self.slots[i] != 0 {
                i = (i + 1) & mask;
            }
            self.slots[i] = s;
        }
    }
    /// Declare `key`; if it is already declared, the span of that declaration.
    fn insert_new(&mut self, key: &'a str, ent: Ent, span: Span) -> Option<Span> {
        self.grow_to(self.keys.len() + 1);
        let h = Self::hash(key);
        let i = self.find(key, h);
        if let Some(s) = self.slots.get(i).copied().filter(|&s| s != 0) {
            return self.vals.get((s as u32 - 1) as usize).map(|v| v.1);
        }
        self.keys.push(key);
        self.vals.push((ent, span));
        self.slots[i] = (u64::from(h) << 32) | self.keys.len() as u64;
        None
    }
    /// The names in declaration order.
    fn order(&self) -> &[&'a str] {
        &self.keys
    }
}

/// An end of a bond left to [`Elab::resolve_bonds`] (see `Scope::early`).
const NO_NODE: u32 = u32::MAX;

#[derive(Clone, Copy)]
enum PSrc<'a> {
    Default {
        scope: usize,
        expr: &'a ast::Expr,
        unit: Option<&'a ast::Unit>,
    },
    Override {
        scope: usize,
        expr: &'a ast::Expr,
        unit: Option<&'a ast::Unit>,
        declared: Option<&'a ast::Unit>,
    },
}

#[derive(Clone, Copy)]
enum SSrc<'a> {
    Alg {
        scope: usize,
        expr: &'a ast::Expr,
        unit: Option<&'a ast::Unit>,
    },
    State {
        scope: usize,
        init: &'a ast::Expr,
        unit: Option<&'a ast::Unit>,
    },
    Input {
        unit: Option<&'a ast::Unit>,
        binding: Option<(usize, &'a ast::Expr, Option<&'a ast::Unit>)>,
    },
}

#[derive(Clone, Copy, PartialEq)]
enum St {
    Todo,
    Busy,
    Done,
}

struct ElemSrc<'a> {
    node: NodeId,
    scope: usize,
    kind: NodeKind,
    name: &'a ast::Ident,
    value: Option<&'a ast::Expr>,
    unit: Option<&'a ast::Unit>,
    law: &'a [LawItem],
}

struct Ctx<'c> {
    scope: usize,
    law: Option<(NodeId, NodeKind)>,
    args: Option<&'c HashMap<String, (Expr, Dv)>>,
    in_fn: Option<&'c str>,
    fn_stack: Vec<String>,
    dynamic: Option<Span>,
    depth: usize,
}

impl Ctx<'_> {
    fn new(scope: usize) -> Self {
        Ctx {
            scope,
            law: None,
            args: None,
            in_fn: None,
            fn_stack: Vec::new(),
            dynamic: None,
            depth: 0,
        }
    }
    fn mark(&mut self, s: Span) {
        if self.dynamic.is_none() {
            self.dynamic = Some(s);
        }
    }
}

pub(crate) struct Elab<'a> {
    files: &'a [LoadedFile],
    comps: HashMap<String, (usize, &'a ast::Component)>,
    gfns: HashMap<String, FnDef<'a>>,
    pub m: FlatModel,
    pub diags: Vec<Diagnostic>,
    scopes: Vec<Scope<'a>>,
    psrc: Vec<PSrc<'a>>,
    pst: Vec<St>,
    pdim: Vec<Dv>,
    ssrc: Vec<SSrc<'a>>,
    sst: Vec<St>,
    sdim: Vec<Dv>,
    elems: Vec<ElemSrc<'a>>,
    ndom: Vec<Option<Domain>>,
    /// Where each node's domain comes from: an index into `dom_origins`
    /// (`u32::MAX`: no domain), for the diagnostics that check against it.
    dom_from: Vec<u32>,
    /// The ports and element values that set domains: span and words.
    dom_origins: Vec<(Span, String)>,
    port_nodes: HashSet<NodeId>,
    ders: HashMap<SignalId, (Expr, Span)>,
    table_pts: Vec<Vec<(Expr, Expr, Span)>>,
    lazy_depth: usize,
    standalone: bool,
    inst_count: usize,
    sim_seen: Option<Span>,
    sim_exprs: Vec<(String, Expr, Span)>,
    /// Names whose declaration failed (e.g. an instance of an unknown
    /// component): references to them are not reported again.
    poisoned: HashSet<(usize, String)>,
    /// Nodes whose bond count is not checked because one of their bonds
    /// failed to resolve.
    excused: HashSet<NodeId>,
}

pub(crate) struct Outcome {
    pub model: FlatModel,
    pub diags: Vec<Diagnostic>,
    pub instances: usize,
}

/// The physical domains, in the order element values are matched against.
const DOMAINS: [Domain; 4] = [
    Domain::Hydraulic,
    Domain::Translational,
    Domain::Rotational,
    Domain::Electrical,
];

fn domain_dims(d: Domain) -> Option<(Dim, Dim)> {
    Some(match d {
        Domain::Hydraulic => (dim(-1, 1, -2, 0), dim(3, 0, -1, 0)),
        Domain::Translational => (dim(1, 1, -2, 0), dim(1, 0, -1, 0)),
        Domain::Rotational => (dim(2, 1, -2, 0), dim(0, 0, -1, 0)),
        Domain::Electrical => (dim(2, 1, -3, -1), dim(0, 0, 0, 1)),
        Domain::Signal => return None,
    })
}

/// The dimension of the value of an element of `kind` in domain `dom`:
/// distinct for every domain (a translational I is in kg, a rotational one
/// in kg m^2, a hydraulic one in kg/m^4, an electrical one in H), so a
/// value of known dimension names its domain.
fn kind_dim(kind: NodeKind, dom: Domain) -> Dv {
    let (e, f) = domain_dims(dom)?;
    let s = dim(0, 0, 1, 0);
    Some(match kind {
        NodeKind::Se | NodeKind::MSe => e,
        NodeKind::Sf | NodeKind::MSf => f,
        NodeKind::C => units::div(units::mul(f, s), e),
        NodeKind::I => units::div(units::mul(e, s), f),
        NodeKind::R | NodeKind::MR => units::div(e, f),
        _ => return None,
    })
}

fn var_dim(d: Option<Domain>, v: PortVar) -> Dv {
    let (e, f) = domain_dims(d?)?;
    let s = dim(0, 0, 1, 0);
    Some(match v {
        PortVar::E => e,
        PortVar::F => f,
        PortVar::Q => units::mul(f, s),
        PortVar::P => units::mul(e, s),
    })
}

fn parse_domain(s: &str) -> Option<Domain> {
    Some(match s {
        "hydraulic" => Domain::Hydraulic,
        "translational" => Domain::Translational,
        "rotational" => Domain::Rotational,
        "electrical" => Domain::Electrical,
        _ => return None,
    })
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// Made of numbers and the time only (no parameter, signal, node or
/// table): an element value such as `step(0.1, 10)` or `5 * sin(2 * pi * t)`
/// is then in the SI unit of the element's law, as a plain number is.
fn numbers_and_time_only(e: &Expr) -> bool {
    let mut ok = true;
    e.walk(&mut |x| {
        if matches!(
            x,
            Expr::Param(_) | Expr::Signal(_) | Expr::NodeVar(..) | Expr::Table(..)
        ) {
            ok = false
        }
    });
    ok
}

/// Is the expression built from literals only?
fn literal_only(e: &Expr) -> bool {
    let mut ok = true;
    e.walk(&mut |x| {
        if matches!(
            x,
            Expr::Param(_) | Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) | Expr::Table(..)
        ) {
            ok = false
        }
        if let Expr::Call(b, _) = x {
            if b.reads_time() {
                ok = false
            }
        }
    });
    ok
}

/// Evaluate with parameter values from `params` (None for dynamic parts).
pub(crate) fn eval(e: &Expr, params: &[Param], tables: &[Table]) -> Option<f64> {
    Some(match e {
        Expr::Num(v) => *v,
        Expr::Param(p) => params.get(p.idx())?.value,
        Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) => return None,
        Expr::Neg(a) => -eval(a, params, tables)?,
        Expr::Not(a) => {
            if eval(a, params, tables)? != 0.0 {
                0.0
            } else {
                1.0
            }
        }
        Expr::Bin(op, a, b) => {
            let x = eval(a, params, tables)?;
            let y = eval(b, params, tables)?;
            let t = |c: bool| if c { 1.0 } else { 0.0 };
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
                BinOp::Lt => t(x < y),
                BinOp::Le => t(x <= y),
                BinOp::Gt => t(x > y),
                BinOp::Ge => t(x >= y),
                BinOp::Eq => t(x == y),
                BinOp::Ne => t(x != y),
                BinOp::And => t(x != 0.0 && y != 0.0),
                BinOp::Or => t(x != 0.0 || y != 0.0),
            }
        }
        Expr::Call(b, args) => {
            if b.reads_time() {
                return None;
            }
            let mut v = Vec::with_capacity(args.len());
            for a in args {
                v.push(eval(a, params, tables)?);
            }
            let a = |i: usize| v.get(i).copied().unwrap_or(f64::NAN);
            match b {
                Builtin::Abs => a(0).abs(),
                Builtin::Sign => {
                    if a(0) > 0.0 {
                        1.0
                    } else if a(0) < 0.0 {
                        -1.0
                    } else {
                        0.0
                    }
                }
                Builtin::Min => a(0).min(a(1)),
                Builtin::Max => a(0).max(a(1)),
                Builtin::Clamp => a(0).max(a(1)).min(a(2)),
                Builtin::Sat => a(0).max(-a(1)).min(a(1)),
                Builtin::Deadzone => {
                    let (x, d) = (a(0), a(1));
                    if x > d {
                        x - d
                    } else if x < -d {
                        x + d
                    } else {
                        0.0
                    }
                }
                Builtin::Tanh => a(0).tanh(),
                Builtin::Sqrt => a(0).sqrt(),
                Builtin::Exp => a(0).exp(),
                Builtin::Ln => a(0).ln(),
                Builtin::Sin => a(0).sin(),
                Builtin::Cos => a(0).cos(),
                Builtin::Tan => a(0).tan(),
                Builtin::Atan => a(0).atan(),
                Builtin::Atan2 => a(0).atan2(a(1)),
                Builtin::Pow => a(0).powf(a(1)),
                Builtin::Step | Builtin::Ramp | Builtin::Pulse => return None,
            }
        }
        Expr::If(c, a, b) => {
            if eval(c, params, tables)? != 0.0 {
                eval(a, params, tables)?
            } else {
                eval(b, params, tables)?
            }
        }
        Expr::Table(t, x) => {
            let x = eval(x, params, tables)?;
            let t = tables.get(t.idx())?;
            interp(&t.xs, &t.ys, x)
        }
    })
}

pub(crate) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len().min(ys.len());
    if n == 0 {
        return 0.0;
    }
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    for i in 1..n {
        if x <= xs[i] {
            let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
    }
    ys[n - 1]
}

fn param_deps(e: &Expr, out: &mut Vec<ParamId>) {
    e.walk(&mut |x| {
        if let Expr::Param(p) = x {
            out.push(*p)
        }
    });
}

/// Evaluate every derived parameter in dependency order. Returns the cycle,
/// if any (as a list of parameter ids).
pub(crate) fn recompute(params: &mut [Param], tables: &[Table]) -> Result<(), Vec<ParamId>> {
    let n = params.len();
    let mut state = vec![0u8; n];
    let mut order = Vec::new();
    for start in 0..n {
        if state[start] != 0 {
            continue;
        }
        // iterative DFS
        let mut stack: Vec<(usize, Vec<ParamId>, usize)> = Vec::new();
        let mut deps = Vec::new();
        if let Some(e) = &params[start].expr {
            param_deps(e, &mut deps);
        }
        state[start] = 1;
        stack.push((start, deps, 0));
        while let Some(top) = stack.last_mut() {
            let (node, deps, i) = (top.0, &top.1, top.2);
            if i < deps.len() {
                top.2 += 1;
                let d = deps[i].idx();
                if d >= n {
                    continue;
                }
                match state[d] {
                    0 => {
                        let mut dd = Vec::new();
                        if let Some(e) = &params[d].expr {
                            param_deps(e, &mut dd);
                        }
                        state[d] = 1;
                        stack.push((d, dd, 0));
                    }
                    1 => {
                        let mut cyc: Vec<ParamId> = Vec::new();
                        let pos = stack.iter().position(|s| s.0 == d).unwrap_or(0);
                        for s in &stack[pos..] {
                            cyc.push(ParamId::from(s.0));
                        }
                        return Err(cyc);
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                order.push(node);
                stack.pop();
            }
        }
    }
    for i in order {
        if let Some(e) = params[i].expr.clone() {
            if let Some(v) = eval(&e, params, tables) {
                params[i].value = v;
            }
        }
    }
    Ok(())
}

impl<'a> Elab<'a> {
    pub(crate) fn new(files: &'a [LoadedFile], standalone: bool) -> Self {
        let mut e = Elab {
            files,
            comps: HashMap::default(),
            gfns: HashMap::default(),
            m: FlatModel::default(),
            diags: Vec::new(),
            scopes: Vec::new(),
            psrc: Vec::new(),
            pst: Vec::new(),
            pdim: Vec::new(),
            ssrc: Vec::new(),
            sst: Vec::new(),
            sdim: Vec::new(),
            elems: Vec::new(),
            ndom: Vec::new(),
            dom_from: Vec::new(),
            dom_origins: Vec::new(),
            port_nodes: HashSet::default(),
            ders: HashMap::default(),
            table_pts: Vec::new(),
            lazy_depth: 0,
            standalone,
            inst_count: 0,
            sim_seen: None,
            sim_exprs: Vec::new(),
            poisoned: HashSet::default(),
            excused: HashSet::default(),
        };
        e.collect_globals();
        e
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn collect_globals(&mut self) {
        let files = self.files;
        for (fi, f) in files.iter().enumerate() {
            for st in &f.ast.stmts {
                match &st.kind {
                    StmtKind::Component(c) => {
                        if let Some((_, prev)) = self.comps.get(c.name.name.as_str()) {
                            let d = Diagnostic::error(
                                "E0201",
                                format!("component `{}` is declared twice", c.name.name),
                                c.name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.name.span, "first declared here");
                            self.err(d);
                        } else {
                            self.comps.insert(c.name.name.as_str().to_owned(), (fi, c));
                        }
                    }
                    StmtKind::Fn { name, .. } if is_reserved_fn(&name.name) => {
                        self.diags.push(reserved_fn(name));
                    }
                    StmtKind::Fn { name, params, body } => {
                        if let Some(prev) = self.gfns.get(name.name.as_str()) {
                            let d = Diagnostic::error(
                                "E0201",
                                format!("function `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.name.span, "first declared here");
                            self.err(d);
                        } else {
                            // Root-file functions see the top-level parameters (scope 0).
                            let scope = if fi == 0 { Some(0) } else { None };
                            self.gfns.insert(
                                name.name.as_str().to_owned(),
                                FnDef {
                                    name,
                                    params,
                                    body,
                                    scope,
                                },
                            );
                        }
                    }
                    StmtKind::Import { .. } => {}
                    _ if fi != 0 => {
                        let d = Diagnostic::error(
                            "E0104",
                            "an imported file may only declare components and functions",
                            st.span,
                        )
                        .with_label("not allowed in an imported file")
                        .with_help(
                            "move this into a component, or into the model file that imports this one",
                        );
                        self.err(d);
                    }
                    _ => {}
                }
            }
        }
    }

    /// Does the root file declare anything besides components, functions and imports?
    pub(crate) fn root_is_model(files: &[LoadedFile]) -> bool {
        files.first().is_some_and(|f| {
            f.ast.stmts.iter().any(|s| {
                !matches!(
                    s.kind,
                    StmtKind::Component(_) | StmtKind::Fn { .. } | StmtKind::Import { .. }
                )
            })
        })
    }

    pub(crate) fn root_components(files: &'a [LoadedFile]) -> Vec<&'a ast::Component> {
        files
            .first()
            .map(|f| {
                f.ast
                    .stmts
                    .iter()
                    .filter_map(|s| match &s.kind {
                        StmtKind::Component(c) => Some(c),
                        _ => None,
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    // ------------------------------------------------------------------
    // Declaration
    // ------------------------------------------------------------------

    fn declare(&mut self, scope: usize, name: &'a ast::Ident, ent: Ent) {
        if name.name == "t" || name.name == "pi" {
            let d = Diagnostic::error("E0203", format!("`{}` is reserved", name.name), name.span)
                .with_label(if name.name == "t" {
                    "`t` is the simulation time"
                } else {
                    "`pi` is the constant 3.14159..."
                })
                .with_help("choose another name");
            self.err(d);
            return;
        }
        let Some(sc) = self.scopes.get_mut(scope) else {
            return;
        };
        // one probe of the scope's table for the check and the insertion
        let key: &'a str = &name.name;
        if let Some(prev) = sc.names.insert_new(key, ent, name.span) {
            let d = Diagnostic::error(
                "E0202",
                format!("`{}` is declared twice", name.name),
                name.span,
            )
            .with_label("second declaration")
            .with_secondary(prev, "first declared here")
            .with_help("names in one component (or at the top level) must be unique");
            self.err(d);
        }
    }

    fn new_param(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        doc: Option<&str>,
        src: PSrc<'a>,
        unit: &str,
    ) -> ParamId {
        let id = ParamId::from(self.m.params.len());
        let path = self
            .scopes
            .get(scope)
            .map(|s| s.path.clone())
            .unwrap_or_default();
        self.m.params.push(Param {
            name: join(&path, &name.name),
            value: 0.0,
            dim: Dim::ONE,
            unit: unit.to_string(),
            expr: None,
            doc: doc.map(str::to_owned),
            span: name.span,
        });
        self.psrc.push(src);
        self.pst.push(St::Todo);
        self.pdim.push(None);
        self.declare(scope, name, Ent::Param(id));
        id
    }

    fn new_signal(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        doc: Option<&str>,
        src: SSrc<'a>,
    ) -> SignalId {
        let id = SignalId::from(self.m.signals.len());
        let path = self
            .scopes
            .get(scope)
            .map(|s| s.path.clone())
            .unwrap_or_default();
        self.m.signals.push(Signal {
            name: join(&path, &name.name),
            kind: SignalKind::Algebraic(Expr::Num(0.0)),
            dim: None,
            doc: doc.map(str::to_owned),
            span: name.span,
        });
        self.ssrc.push(src);
        self.sst.push(St::Todo);
        self.sdim.push(None);
        self.declare(scope, name, Ent::Signal(id));
        id
    }

    /// The entity that `name` names in scope `scope`, if any.
    fn ent(&self, scope: usize, name: &str) -> Option<Ent> {
        self.scopes.get(scope)?.names.get(name).map(|x| x.0)
    }

    fn new_node(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        kind: NodeKind,
        doc: Option<&str>,
    ) -> NodeId {
        let id = NodeId::from(self.m.nodes.len());
        let path = self.scopes.get(scope).map_or("", |s| s.path.as_str());
        let name_ref = self.m.push_node_name(path, &name.name);
        self.m.nodes.push(Node {
            name: name_ref,
            kind,
            domain: None,
            law: Law::None,
            init: None,
            doc: doc.map(Box::from),
            span: name.span,
        });
        self.ndom.push(None);
        self.declare(scope, name, Ent::Node(id));
        id
    }

    /// Elaborate the top level of the root file.
    pub(crate) fn run_model(mut self) -> Outcome {
        let files = self.files;
        let stmts: &'a [ast::Stmt] = files.first().map(|f| f.ast.stmts.as_slice()).unwrap_or(&[]);
        self.scopes.push(Scope {
            path: String::new(),
            comp_name: String::new(),
            names: Names::default(),
            ports: Vec::new(),
            fns: HashMap::default(),
            stmts,
            is_top: true,
            early: Vec::new(),
        });
        let mut stack = Vec::new();
        self.declare_body(0, stmts, &mut stack);
        self.finish()
    }

    /// Elaborate one component on its own (library check): its inputs are free.
    pub(crate) fn run_component(mut self, c: &'a ast::Component) -> Outcome {
        self.scopes.push(Scope {
            path: String::new(),
            comp_name: c.name.name.as_str().to_owned(),
            names: Names::default(),
            ports: Vec::new(),
            fns: HashMap::default(),
            stmts: &c.body,
            is_top: false,
            early: Vec::new(),
        });
        let mut stack = vec![c.name.name.as_str().to_owned()];
        self.declare_body(0, &c.body, &mut stack);
        self.finish()
    }

    fn declare_body(&mut self, scope: usize, stmts: &'a [ast::Stmt], stack: &mut Vec<String>) {
        let is_top = self.scopes.get(scope).is_some_and(|s| s.is_top);
        self.reserve_for(scope, stmts);
        for st in stmts {
            let doc = st.doc.as_deref();
            match &st.kind {
                StmtKind::Param { name, value, unit } => {
                    let u = unit
                        .as_ref()
                        .map(|u| u.text.trim().to_string())
                        .unwrap_or_default();
                    self.new_param(
                        scope,
                        name,
                        doc,
                        PSrc::Default {
                            scope,
                            expr: value,
                            unit: unit.as_deref(),
                        },
                        &u,
                    );
                }
                StmtKind::Signal { name, value, unit } => {
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SSrc::Alg {
                            scope,
                            expr: value,
                            unit: unit.as_deref(),
                        },
                    );
                }
                StmtKind::Output { name, value, unit } if !is_top => {
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SSrc::Alg {
                            scope,
                            expr: value,
                            unit: unit.as_deref(),
                        },
                    );
                }
                StmtKind::State { name, init, unit } => {
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SSrc::State {
                            scope,
                            init,
                            unit: unit.as_deref(),
                        },
                    );
                }
                StmtKind::Input { name, unit } => {
                    if is_top {
                        let d = Diagnostic::error(
                            "E0352",
                            "`input` is only allowed inside a component",
                            st.span,
                        )
                        .with_label("at the top level")
                        .with_help("at the top level, declare a `signal` instead, e.g. `signal u = step(0.1, 1)`");
                        self.err(d);
                        continue;
                    }
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SSrc::Input {
                            unit: unit.as_deref(),
                            binding: None,
                        },
                    );
                }
                StmtKind::Port {
                    name,
                    domain,
                    target,
                } => {
                    if is_top {
                        let d = Diagnostic::error(
                            "E0352",
                            "`port` is only allowed inside a component",
                            st.span,
                        )
                        .with_label("at the top level");
                        self.err(d);
                        continue;
                    }
                    let dom = parse_domain(&domain.name);
                    if dom.is_none() {
                        let mut d = Diagnostic::error(
                            "E0350",
                            format!("unknown port domain `{}`", domain.name),
                            domain.span,
                        )
                        .with_label("not a domain");
                        let doms = ["hydraulic", "translational", "rotational", "electrical"];
                        d = match did_you_mean(&domain.name, doms) {
                            Some(s) => d.with_help(format!("did you mean `{s}`?")),
                            None => d.with_help(
                                "domains are hydraulic, translational, rotational and electrical",
                            ),
                        };
                        self.err(d);
                    }
                    let Some(sc) = self.scopes.get_mut(scope) else {
                        continue;
                    };
                    let idx = sc.ports.len();
                    sc.ports.push(PortDecl {
                        name: name.name.as_str().to_owned(),
                        domain: dom,
                        target,
                        span: name.span,
                        resolved: None,
                    });
                    let alias = target.parts.len() == 1
                        && target.parts.first().is_some_and(|p| p.name == name.name);
                    if !alias {
                        self.declare(scope, name, Ent::Port(idx));
                    }
                }
                StmtKind::Fn { name, params, body } => {
                    if is_top {
                        continue; // global
                    }
                    if is_reserved_fn(&name.name) {
                        self.diags.push(reserved_fn(name));
                        continue;
                    }
                    if let Some(sc) = self.scopes.get_mut(scope) {
                        if let Some(prev) = sc.fns.get(name.name.as_str()) {
                            let prev = prev.name.span;
                            let d = Diagnostic::error(
                                "E0201",
                                format!("function `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev, "first declared here");
                            self.err(d);
                        } else {
                            sc.fns.insert(
                                name.name.as_str().to_owned(),
                                FnDef {
                                    name,
                                    params,
                                    body,
                                    scope: Some(scope),
                                },
                            );
                        }
                    }
                }
                StmtKind::Table { name, .. } => {
                    let id = TableId::from(self.m.tables.len());
                    let path = self
                        .scopes
                        .get(scope)
                        .map(|s| s.path.clone())
                        .unwrap_or_default();
                    self.m.tables.push(Table {
                        name: join(&path, &name.name),
                        xs: Vec::new(),
                        ys: Vec::new(),
                        span: name.span,
                    });
                    self.table_pts.push(Vec::new());
                    self.declare(scope, name, Ent::Table(id));
                }
                StmtKind::Junction { kind, names } => {
                    for n in names {
                        self.new_node(scope, n, *kind, doc);
                    }
                }
                StmtKind::Element {
                    kind,
                    name,
                    value,
                    unit,
                    law,
                    ..
                } => {
                    let id = self.new_node(scope, name, *kind, doc);
                    self.elems.push(ElemSrc {
                        node: id,
                        scope,
                        kind: *kind,
                        name,
                        value: value.as_ref(),
                        unit: unit.as_deref(),
                        law,
                    });
                }
                StmtKind::Instance { comp, name, args } => {
                    self.instantiate(scope, comp, name, args, doc, stack);
                }
                StmtKind::Bond { nodes, .. } => {
                    // An end that names a node of this scope declared above
                    // resolves now, as `node_path` would later (no
                    // diagnostic is possible for it); the rest wait for
                    // `resolve_bonds`, which reports in its own order.
                    let Some(sc) = self.scopes.get_mut(scope) else {
                        continue;
                    };
                    for p in nodes {
                        let id = match &*p.parts {
                            [part] => match sc.names.get(part.name.as_str()) {
                                Some((Ent::Node(id), _)) => id.0,
                                _ => NO_NODE,
                            },
                            _ => NO_NODE,
                        };
                        sc.early.push(id);
                    }
                }
                StmtKind::Component(_) if !is_top => {}
                _ => {}
            }
        }
    }

    /// Room for the nodes, elements, bonds and names that `stmts` declare
    /// (large flat models: no regrowth of these tables while declaring).
    fn reserve_for(&mut self, scope: usize, stmts: &[ast::Stmt]) {
        let (mut nodes, mut elems, mut bonds, mut names, mut ends) = (0, 0, 0, 0, 0);
        for st in stmts {
            match &st.kind {
                StmtKind::Junction { names: n, .. } => {
                    nodes += n.len();
                    names += n.len();
                }
                StmtKind::Element { .. } => {
                    nodes += 1;
                    elems += 1;
                    names += 1;
                }
                StmtKind::Bond { arrows, nodes: n } => {
                    bonds += arrows.len();
                    ends += n.len();
                }
                StmtKind::Component(_) | StmtKind::Import { .. } | StmtKind::Sim { .. } => {}
                _ => names += 1,
            }
        }
        self.m.nodes.reserve(nodes);
        self.ndom.reserve(nodes);
        self.elems.reserve(elems);
        self.m.bonds.reserve(bonds);
        if let Some(sc) = self.scopes.get_mut(scope) {
            sc.names.reserve(names);
            sc.early.reserve(ends);
        }
    }

    fn instantiate(
        &mut self,
        parent: usize,
        comp: &'a ast::Ident,
        name: &'a ast::Ident,
        args: &'a [ast::Arg],
        _doc: Option<&str>,
        stack: &mut Vec<String>,
    ) {
        let Some(&(_, c)) = self.comps.get(comp.name.as_str()) else {
            self.poisoned
                .insert((parent, name.name.as_str().to_owned()));
            let names: Vec<&str> = self.comps.keys().map(|s| s.as_str()).collect();
            let mut d = Diagnostic::error(
                "E0302",
                format!("unknown component `{}`", comp.name),
                comp.span,
            )
            .with_label("no component with this name");
            d = match did_you_mean(&comp.name, names.iter().copied()) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help(
                    "declare it with `component NAME { ... }` or `import` the file that does",
                ),
            };
            self.err(d);
            return;
        };
        if stack.iter().any(|s| *s == comp.name) {
            let mut chain = stack.clone();
            chain.push(comp.name.as_str().to_owned());
            let d = Diagnostic::error(
                "E0306",
                format!(
                    "component `{}` contains itself: {}",
                    comp.name,
                    chain.join(" → ")
                ),
                comp.span,
            )
            .with_label("recursive instance");
            self.err(d);
            return;
        }
        if stack.len() >= MAX_INSTANCE_DEPTH {
            let d = Diagnostic::error(
                "E0307",
                format!("instances nested too deeply (the limit is {MAX_INSTANCE_DEPTH} levels)"),
                name.span,
            );
            self.err(d);
            return;
        }
        let path = {
            let pp = self
                .scopes
                .get(parent)
                .map(|s| s.path.clone())
                .unwrap_or_default();
            join(&pp, &name.name)
        };
        let child = self.scopes.len();
        self.scopes.push(Scope {
            path,
            comp_name: comp.name.as_str().to_owned(),
            names: Names::default(),
            ports: Vec::new(),
            fns: HashMap::default(),
            stmts: &c.body,
            is_top: false,
            early: Vec::new(),
        });
        self.inst_count += 1;
        self.declare(parent, name, Ent::Inst(child));
        stack.push(comp.name.as_str().to_owned());
        self.declare_body(child, &c.body, stack);
        stack.pop();
        // Bind arguments.
        let mut seen: HashMap<&str, Span> = HashMap::default();
        for a in args {
            if let Some(prev) = seen.get(a.name.name.as_str()) {
                let d = Diagnostic::error(
                    "E0202",
                    format!("argument `{}` is given twice", a.name.name),
                    a.name.span,
                )
                .with_label("second value")
                .with_secondary(*prev, "first value");
                self.err(d);
                continue;
            }
            seen.insert(&a.name.name, a.name.span);
            let ent = self.ent(child, a.name.name.as_str());
            match ent {
                Some(Ent::Param(p)) => {
                    let declared = match self.psrc.get(p.idx()) {
                        Some(PSrc::Default { unit, .. }) => *unit,
                        _ => None,
                    };
                    if let Some(s) = self.psrc.get_mut(p.idx()) {
                        *s = PSrc::Override {
                            scope: parent,
                            expr: &a.value,
                            unit: a.unit.as_deref(),
                            declared,
                        };
                    }
                }
                Some(Ent::Signal(s))
                    if matches!(self.ssrc.get(s.idx()), Some(SSrc::Input { .. })) =>
                {
                    if let Some(SSrc::Input { binding, .. }) = self.ssrc.get_mut(s.idx()) {
                        *binding = Some((parent, &a.value, a.unit.as_deref()));
                    }
                }
                _ => {
                    let cands = self.bindable(child);
                    let mut d = Diagnostic::error(
                        "E0303",
                        format!(
                            "component `{}` has no parameter or input `{}`",
                            comp.name, a.name.name
                        ),
                        a.name.span,
                    )
                    .with_label("unknown argument");
                    if let Some(s) = did_you_mean(&a.name.name, cands.iter().map(|s| s.as_str())) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    } else if !cands.is_empty() {
                        d = d.with_note(format!(
                            "`{}` takes: {}",
                            comp.name,
                            cands
                                .iter()
                                .map(|c| format!("`{c}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ));
                    }
                    self.err(d);
                }
            }
        }
        // Unbound inputs.
        let order = self
            .scopes
            .get(child)
            .map(|s| s.names.order().to_vec())
            .unwrap_or_default();
        for n in order {
            let Some((Ent::Signal(s), sp)) = self
                .scopes
                .get(child)
                .and_then(|sc| sc.names.get(n))
                .copied()
            else {
                continue;
            };
            if let Some(SSrc::Input { binding: None, .. }) = self.ssrc.get(s.idx()) {
                let d = Diagnostic::error(
                    "E0304",
                    format!(
                        "input `{n}` of `{}` is not bound in instance `{}`",
                        comp.name, name.name
                    ),
                    name.span,
                )
                .with_label(format!("`{n}` needs a value"))
                .with_secondary(sp, "input declared here")
                .with_help(format!(
                    "bind it when instantiating: `{} {}({n} = ...)`",
                    comp.name, name.name
                ));
                self.err(d);
            }
        }
    }

    fn bindable(&self, scope: usize) -> Vec<String> {
        let Some(sc) = self.scopes.get(scope) else {
            return Vec::new();
        };
        sc.names
            .order()
            .iter()
            .filter(|n| match sc.names.get(n).map(|x| x.0) {
                Some(Ent::Param(_)) => true,
                Some(Ent::Signal(s)) => matches!(self.ssrc.get(s.idx()), Some(SSrc::Input { .. })),
                _ => false,
            })
            .map(|n| n.to_string())
            .collect()
    }

    // ------------------------------------------------------------------
    // Ports, bonds, domains
    // ------------------------------------------------------------------

    fn port_node(&mut self, scope: usize, idx: usize, depth: usize) -> Option<NodeId> {
        let (target, resolved, span) = {
            let p = self.scopes.get(scope)?.ports.get(idx)?;
            (p.target, p.resolved, p.span)
        };
        if let Some(r) = resolved {
            return r;
        }
        if depth > MAX_INSTANCE_DEPTH + 2 {
            return None;
        }
        if let Some(p) = self
            .scopes
            .get_mut(scope)
            .and_then(|s| s.ports.get_mut(idx))
        {
            p.resolved = Some(None);
        }
        let r = self.node_path(scope, target, true, depth + 1);
        if let Some(n) = r {
            if let Some(node) = self.m.nodes.get(n.idx()) {
                if node.kind.is_two_port() {
                    let d = Diagnostic::error(
                        "E0351",
                        format!("port must name a junction or a one-port element, `{}` is a {}", target.text(), node.kind),
                        target.span,
                    )
                    .with_label("two-port element")
                    .with_secondary(span, "port declared here")
                    .with_help("put a junction between the port and the two-port element and name the junction");
                    self.err(d);
                }
            }
        }
        if let Some(p) = self
            .scopes
            .get_mut(scope)
            .and_then(|s| s.ports.get_mut(idx))
        {
            p.resolved = Some(r);
        }
        if let Some(n) = r {
            self.port_nodes.insert(n);
        }
        r
    }

    /// Resolve a node path (junction, element, or port) from `scope`.
    /// `bond`: from a bond (inner nodes of instances must be ports).
    fn node_path(
        &mut self,
        scope: usize,
        path: &ast::Path,
        bond: bool,
        depth: usize,
    ) -> Option<NodeId> {
        let mut cur = scope;
        let n = path.parts.len();
        for (i, part) in path.parts.iter().enumerate() {
            let last = i + 1 == n;
            let ent = self
                .scopes
                .get(cur)?
                .names
                .get(part.name.as_str())
                .map(|x| x.0);
            let ent = match ent {
                Some(e) => e,
                None => {
                    // alias ports (port n1: .. = n1) are not in names but are nodes anyway
                    self.unknown_node(cur, i > 0, part, bond);
                    return None;
                }
            };
            match ent {
                Ent::Inst(c) if !last => cur = c,
                Ent::Inst(c) => {
                    let comp = self
                        .scopes
                        .get(c)
                        .map(|s| s.comp_name.clone())
                        .unwrap_or_default();
                    let ports = self.port_list(c);
                    let d = Diagnostic::error(
                        "E0346",
                        format!("`{}` is an instance of `{comp}`, not a node", path.text()),
                        path.span,
                    )
                    .with_label("instance")
                    .with_help(if ports.is_empty() {
                        format!("`{comp}` has no ports")
                    } else {
                        format!(
                            "connect to one of its ports: {}",
                            ports
                                .iter()
                                .map(|p| format!("`{}.{p}`", path.text()))
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    });
                    self.err(d);
                    return None;
                }
                Ent::Node(id) if last => {
                    if bond && i > 0 && !self.is_port_node(cur, &part.name) {
                        let comp = self
                            .scopes
                            .get(cur)
                            .map(|s| s.comp_name.clone())
                            .unwrap_or_default();
                        let ports = self.port_list(cur);
                        let mut d = Diagnostic::error(
                            "E0344",
                            format!("`{}` is not a port of `{comp}`", part.name),
                            part.span,
                        )
                        .with_label("inner node, not a port");
                        d = d.with_help(if ports.is_empty() {
                            format!("`{comp}` has no ports")
                        } else {
                            format!(
                                "bonds reach into a component only through its ports: {}",
                                ports.join(", ")
                            )
                        });
                        self.err(d);
                        return None;
                    }
                    return Some(id);
                }
                Ent::Port(pi) if last => return self.port_node(cur, pi, depth + 1),
                _ => {
                    let what = match ent {
                        Ent::Param(_) => "a parameter",
                        Ent::Signal(_) => "a signal",
                        Ent::Table(_) => "a table",
                        Ent::Node(_) | Ent::Port(_) => "a node",
                        Ent::Inst(_) => "an instance",
                    };
                    let d = Diagnostic::error(
                        "E0345",
                        format!("`{}` is {what}, not a node", part.name),
                        part.span,
                    )
                    .with_label(format!(
                        "expected a junction, an element or a port, found {what}"
                    ));
                    self.err(d);
                    return None;
                }
            }
        }
        None
    }

    fn is_port_node(&self, scope: usize, name: &str) -> bool {
        self.scopes
            .get(scope)
            .is_some_and(|s| s.ports.iter().any(|p| p.name == name))
    }

    fn port_list(&self, scope: usize) -> Vec<String> {
        self.scopes
            .get(scope)
            .map(|s| s.ports.iter().map(|p| p.name.clone()).collect())
            .unwrap_or_default()
    }

    fn unknown_node(&mut self, scope: usize, inside: bool, part: &ast::Ident, bond: bool) {
        if !inside
            && self
                .poisoned
                .contains(&(scope, part.name.as_str().to_owned()))
        {
            return;
        }
        let Some(sc) = self.scopes.get(scope) else {
            return;
        };
        let comp = sc.comp_name.clone();
        let mut d;
        if inside && bond {
            let ports = self.port_list(scope);
            d = Diagnostic::error(
                "E0344",
                format!("`{comp}` has no port `{}`", part.name),
                part.span,
            )
            .with_label("no such port");
            d = match did_you_mean(&part.name, ports.iter().map(|s| s.as_str())) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None if ports.is_empty() => d.with_help(format!("`{comp}` has no ports")),
                None => d.with_help(format!("the ports of `{comp}` are: {}", ports.join(", "))),
            };
        } else {
            let cands: Vec<String> = sc
                .names
                .order()
                .iter()
                .filter(|n| {
                    matches!(
                        sc.names.get(n).map(|x| x.0),
                        Some(Ent::Node(_) | Ent::Port(_) | Ent::Inst(_))
                    )
                })
                .map(|n| n.to_string())
                .chain(sc.ports.iter().map(|p| p.name.clone()))
                .collect();
            let whose = if inside {
                format!(" in `{comp}`")
            } else {
                String::new()
            };
            d = Diagnostic::error(
                "E0300",
                format!("unknown node `{}`{whose}", part.name),
                part.span,
            )
            .with_label("not declared");
            d = match did_you_mean(&part.name, cands.iter().map(|s| s.as_str())) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help(
                    "declare it as a junction (`0 name`, `1 name`) or an element (`C name = ...`)",
                ),
            };
        }
        self.err(d);
    }

    /// The domain of a bond endpoint if it is written as a port, with a description.
    fn endpoint_port(&self, scope: usize, path: &ast::Path) -> Option<(Domain, String)> {
        let mut cur = scope;
        let n = path.parts.len();
        for (i, part) in path.parts.iter().enumerate() {
            let sc = self.scopes.get(cur)?;
            if i + 1 == n {
                let p = sc.ports.iter().find(|p| p.name == part.name)?;
                let d = p.domain?;
                return Some((d, format!("port `{}` of `{}`", p.name, sc.comp_name)));
            }
            match sc.names.get(part.name.as_str())?.0 {
                Ent::Inst(c) => cur = c,
                _ => return None,
            }
        }
        None
    }

    fn resolve_bonds(&mut self) {
        for s in 0..self.scopes.len() {
            let nports = self.scopes.get(s).map_or(0, |x| x.ports.len());
            for p in 0..nports {
                self.port_node(s, p, 0);
            }
        }
        // one buffer for the endpoints of every bond statement
        let mut ids: Vec<Option<NodeId>> = Vec::new();
        for s in 0..self.scopes.len() {
            let (stmts, early) = match self.scopes.get_mut(s) {
                Some(x) => (x.stmts, std::mem::take(&mut x.early)),
                None => (&[][..], Vec::new()),
            };
            let mut early = early.into_iter();
            for st in stmts {
                let StmtKind::Bond { nodes, arrows } = &st.kind else {
                    continue;
                };
                ids.clear();
                for p in nodes {
                    let id = match early.next() {
                        Some(e) if e != NO_NODE => Some(NodeId(e)),
                        _ => self.node_path(s, p, true, 0),
                    };
                    ids.push(id);
                }
                for (i, (stroke, _asp)) in arrows.iter().enumerate() {
                    let (Some(pa), Some(pb)) = (nodes.get(i), nodes.get(i + 1)) else {
                        continue;
                    };
                    let span = pa.span.to(pb.span);
                    let (Some(Some(a)), Some(Some(b))) = (ids.get(i), ids.get(i + 1)) else {
                        for x in [ids.get(i), ids.get(i + 1)].into_iter().flatten().flatten() {
                            self.excused.insert(*x);
                        }
                        continue;
                    };
                    if a == b {
                        let d = Diagnostic::error(
                            "E0347",
                            format!("bond from `{}` to itself", pa.text()),
                            span,
                        )
                        .with_label("both ends are the same node");
                        self.err(d);
                        continue;
                    }
                    let da = self.endpoint_port(s, pa);
                    let db = self.endpoint_port(s, pb);
                    let mut mismatch = false;
                    if let (Some((x, dx)), Some((y, dy))) = (&da, &db) {
                        if x != y {
                            mismatch = true;
                            let d = Diagnostic::error(
                                "E0343",
                                format!("{dy} expects {}, got {}", y.name(), x.name()),
                                pb.span,
                            )
                            .with_label(format!("{} port", y.name()))
                            .with_secondary(pa.span, format!("{dx} is {}", x.name()))
                            .with_help("a bond joins two ports of the same domain; put a TF or GY between domains");
                            self.err(d);
                        }
                    }
                    self.m.bonds.push(Bond {
                        from: *a,
                        to: *b,
                        forced: *stroke,
                        domain: if mismatch { Some(Domain::Signal) } else { None },
                        span,
                    });
                }
            }
        }
    }

    fn propagate_domains(&mut self) {
        let n = self.m.nodes.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let two =
            |m: &FlatModel, id: NodeId| m.nodes.get(id.idx()).is_none_or(|x| x.kind.is_two_port());
        for b in &self.m.bonds {
            if b.domain == Some(Domain::Signal) {
                continue; // reported mismatch
            }
            if !two(&self.m, b.from) && !two(&self.m, b.to) {
                let (x, y) = (
                    find(&mut parent, b.from.idx()),
                    find(&mut parent, b.to.idx()),
                );
                parent[x] = y;
            }
        }
        // per root, an index into `doms`: the domain and where it comes from
        // (an array, where a map was probed once per node)
        let mut set_dom: Vec<u32> = vec![u32::MAX; n];
        let mut doms: Vec<(Domain, Span, String)> = Vec::new();
        let mut conflicts = Vec::new();
        for s in 0..self.scopes.len() {
            let comp = self
                .scopes
                .get(s)
                .map(|x| x.comp_name.clone())
                .unwrap_or_default();
            #[allow(clippy::type_complexity)]
            let ports: Vec<(Option<Domain>, Option<Option<NodeId>>, Span, String)> = self
                .scopes
                .get(s)
                .map(|x| {
                    x.ports
                        .iter()
                        .map(|p| (p.domain, p.resolved, p.span, p.name.clone()))
                        .collect()
                })
                .unwrap_or_default();
            for (d, r, sp, pname) in ports {
                let (Some(d), Some(Some(nid))) = (d, r) else {
                    continue;
                };
                if nid.idx() >= n || two(&self.m, nid) {
                    continue;
                }
                let root = find(&mut parent, nid.idx());
                match doms.get(set_dom[root] as usize) {
                    Some((d0, sp0, what)) if *d0 != d => {
                        conflicts.push((
                            d,
                            sp,
                            format!("port `{pname}` of `{comp}`"),
                            *d0,
                            *sp0,
                            what.clone(),
                        ));
                    }
                    Some(_) => {}
                    None => {
                        set_dom[root] = doms.len() as u32;
                        doms.push((d, sp, format!("port `{pname}` of `{comp}`")));
                    }
                }
            }
        }
        // The parts of the graph that no port reaches take the domain their
        // elements' values name (`Se F = 1 [N]`, `I mass = m` with m in kg):
        // the first such element in source order sets it, and the values of
        // the others are checked against it (E0404), as they are against a
        // port's domain.
        for el in &self.elems {
            let i = el.node.idx();
            if i >= n || el.kind.is_two_port() {
                continue;
            }
            let root = find(&mut parent, i);
            if set_dom[root] != u32::MAX {
                continue;
            }
            let Some(d) = self.value_dim(el) else {
                continue;
            };
            let mut named = DOMAINS
                .iter()
                .filter(|&&dom| kind_dim(el.kind, dom) == Some(d));
            if let (Some(&dom), None) = (named.next(), named.next()) {
                set_dom[root] = doms.len() as u32;
                doms.push((
                    dom,
                    el.name.span,
                    format!(
                        "`{} {}`, whose value is {}",
                        el.kind,
                        el.name.name,
                        units::show(d)
                    ),
                ));
            }
        }
        let mut seen = HashSet::default();
        for (d, sp, what, d0, sp0, what0) in conflicts {
            if !seen.insert((sp.start, sp.file)) {
                continue;
            }
            let e = Diagnostic::error(
                "E0342",
                format!(
                    "{what} is {} but it is connected to {what0}, which is {}",
                    d.name(),
                    d0.name()
                ),
                sp,
            )
            .with_label(format!("{} port", d.name()))
            .with_secondary(sp0, format!("{} port", d0.name()))
            .with_help("only TF and GY elements connect different domains");
            self.err(e);
        }
        self.dom_from = vec![u32::MAX; n];
        for i in 0..n {
            if two(&self.m, NodeId::from(i)) {
                continue;
            }
            let k = set_dom[find(&mut parent, i)];
            let Some(&(d, _, _)) = doms.get(k as usize) else {
                continue;
            };
            self.ndom[i] = Some(d);
            if let Some(node) = self.m.nodes.get_mut(i) {
                node.domain = Some(d);
            }
            self.dom_from[i] = k;
        }
        self.dom_origins = doms.into_iter().map(|(_, sp, what)| (sp, what)).collect();
        for bi in 0..self.m.bonds.len() {
            let (f, t, dom) = {
                let b = &self.m.bonds[bi];
                (b.from, b.to, b.domain)
            };
            let d = if dom == Some(Domain::Signal) {
                None
            } else if !two(&self.m, f) {
                self.ndom.get(f.idx()).copied().flatten()
            } else if !two(&self.m, t) {
                self.ndom.get(t.idx()).copied().flatten()
            } else {
                None
            };
            self.m.bonds[bi].domain = d;
        }
    }

    // ------------------------------------------------------------------
    // Expressions
    // ------------------------------------------------------------------

    #[allow(clippy::too_many_arguments)]
    fn dim_mismatch(
        &mut self,
        code: &'static str,
        what: &str,
        span: Span,
        a: Dim,
        b: Dim,
        la: &str,
        lb: &str,
    ) {
        let d = Diagnostic::error(code, format!("unit mismatch in {what}"), span).with_label(
            format!("{la} is {}, {lb} is {}", units::show(a), units::show(b)),
        );
        self.err(d);
    }

    fn agree(&mut self, what: &str, span: Span, a: Dv, b: Dv) -> Dv {
        match (a, b) {
            (Some(x), Some(y)) if x != y => {
                self.dim_mismatch("E0401", what, span, x, y, "left side", "right side");
                Some(x)
            }
            (Some(x), _) => Some(x),
            (_, y) => y,
        }
    }

    fn param_dim(&mut self, p: ParamId) -> Dv {
        self.ensure_param(p);
        self.pdim.get(p.idx()).copied().flatten()
    }

    fn signal_dim(&mut self, s: SignalId) -> Dv {
        if self.sst.get(s.idx()) == Some(&St::Todo) && self.lazy_depth < 200 {
            self.ensure_signal(s);
        }
        self.sdim.get(s.idx()).copied().flatten()
    }

    fn literal_value(e: &Expr) -> Option<f64> {
        if literal_only(e) {
            eval(e, &[], &[])
        } else {
            None
        }
    }

    fn resolve(&mut self, e: &'a ast::Expr, cx: &mut Ctx) -> (Expr, Dv) {
        match &e.kind {
            ExprKind::Error => (Expr::Num(0.0), None),
            ExprKind::Num(v) => (Expr::Num(*v), if *v == 0.0 { None } else { Some(Dim::ONE) }),
            ExprKind::Name(p) => self.resolve_name(p, cx),
            ExprKind::Unary(op, a) => {
                let (x, d) = self.resolve(a, cx);
                match op {
                    UnOp::Neg => (Expr::Neg(Box::new(x)), d),
                    UnOp::Not => (Expr::Not(Box::new(x)), Some(Dim::ONE)),
                }
            }
            ExprKind::Bin(op, a, b) => {
                let (x, da) = self.resolve(a, cx);
                let (y, db) = self.resolve(b, cx);
                let d = match op {
                    BinOp::Add | BinOp::Sub => {
                        let w = if *op == BinOp::Add {
                            "an addition"
                        } else {
                            "a subtraction"
                        };
                        self.agree(w, e.span, da, db)
                    }
                    BinOp::Mul => match (da, db) {
                        (Some(p), Some(q)) => Some(units::mul(p, q)),
                        _ => None,
                    },
                    BinOp::Div => match (da, db) {
                        (Some(p), Some(q)) => Some(units::div(p, q)),
                        (None, Some(q)) if matches!(x, Expr::Num(v) if v == 0.0) => {
                            Some(units::inv(q))
                        }
                        _ => None,
                    },
                    BinOp::Pow => self.pow_dim(da, &y, b.span),
                    BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                        self.agree("a comparison", e.span, da, db);
                        Some(Dim::ONE)
                    }
                    BinOp::And | BinOp::Or => Some(Dim::ONE),
                };
                (Expr::bin(*op, x, y), d)
            }
            ExprKind::If(c, a, b) => {
                let (c, _) = self.resolve(c, cx);
                let (x, da) = self.resolve(a, cx);
                let (y, db) = self.resolve(b, cx);
                let d = self.agree("the branches of `if`", e.span, da, db);
                (Expr::If(Box::new(c), Box::new(x), Box::new(y)), d)
            }
            ExprKind::Call(f, args) => self.resolve_call(e, f, args, cx),
        }
    }

    fn pow_dim(&mut self, base: Dv, exp: &Expr, exp_span: Span) -> Dv {
        let b = base?;
        if b == Dim::ONE {
            return Some(Dim::ONE);
        }
        let _ = exp_span;
        let v = Self::literal_value(exp)?;
        units::powf(b, v)
    }

    fn own_var(&self, name: &str, cx: &Ctx) -> Option<(NodeId, PortVar)> {
        let (n, k) = cx.law?;
        let v = match name {
            "e" => PortVar::E,
            "f" => PortVar::F,
            "q" if k == NodeKind::C => PortVar::Q,
            "p" if k == NodeKind::I => PortVar::P,
            _ => return None,
        };
        Some((n, v))
    }

    fn resolve_name(&mut self, p: &'a ast::Path, cx: &mut Ctx) -> (Expr, Dv) {
        let zero = (Expr::Num(0.0), None);
        let Some(first) = p.parts.first() else {
            return zero;
        };
        if p.parts.len() == 1 {
            if let Some(args) = cx.args {
                if let Some((x, d)) = args.get(first.name.as_str()) {
                    return (x.clone(), *d);
                }
            }
            if let Some((n, v)) = self.own_var(&first.name, cx) {
                cx.mark(first.span);
                let d = var_dim(self.ndom.get(n.idx()).copied().flatten(), v);
                return (Expr::NodeVar(n, v), d);
            }
        }
        let mut cur = cx.scope;
        for (i, part) in p.parts.iter().enumerate() {
            let last = i + 1 == p.parts.len();
            let ent = self.ent(cur, part.name.as_str());
            let Some(ent) = ent else {
                if i == 0 && part.name == "t" && p.parts.len() == 1 {
                    cx.mark(part.span);
                    return (Expr::Time, Some(dim(0, 0, 1, 0)));
                }
                if i == 0 && part.name == "pi" && p.parts.len() == 1 {
                    return (Expr::Num(std::f64::consts::PI), Some(Dim::ONE));
                }
                self.unknown_name(cur, i > 0, part, cx);
                return zero;
            };
            if cx.in_fn.is_some() && i == 0 {
                if let Some(fname) = cx.in_fn {
                    if !matches!(ent, Ent::Param(_)) {
                        let d = Diagnostic::error(
                            "E0310",
                            format!("function `{fname}` cannot read `{}`", part.name),
                            part.span,
                        )
                        .with_label("functions see only their arguments and parameters")
                        .with_help(format!(
                            "pass it as an argument: `fn {fname}(..., {})`",
                            part.name
                        ));
                        self.err(d);
                        return zero;
                    }
                }
            }
            match ent {
                Ent::Inst(c) if !last => cur = c,
                Ent::Param(id) if last => {
                    let d = self.param_dim(id);
                    return (Expr::Param(id), d);
                }
                Ent::Signal(id) if last => {
                    cx.mark(part.span);
                    let d = self.signal_dim(id);
                    return (Expr::Signal(id), d);
                }
                _ => {
                    let (what, help) = match ent {
                        Ent::Node(_) | Ent::Port(_) => (
                            "a node",
                            format!("read a node with a sensor: `e({0})`, `f({0})`, `q({0})` or `p({0})`", p.text()),
                        ),
                        Ent::Inst(c) => (
                            "a component instance",
                            format!(
                                "use one of its names, e.g. `{}.{}`",
                                p.text(),
                                self.scopes.get(c).and_then(|s| s.names.order().first().copied()).unwrap_or("x")
                            ),
                        ),
                        Ent::Table(_) => ("a table", format!("read a table with `table({}, x)`", p.text())),
                        _ => (
                            "not an instance",
                            "only instances have names inside them".to_string(),
                        ),
                    };
                    let sp = if last { p.span } else { part.span };
                    let d = Diagnostic::error(
                        "E0311",
                        format!(
                            "`{}` is {what}, not a value",
                            if last {
                                p.text()
                            } else {
                                part.name.as_str().to_owned()
                            }
                        ),
                        sp,
                    )
                    .with_label(what.to_string())
                    .with_help(help);
                    self.err(d);
                    return zero;
                }
            }
        }
        zero
    }

    fn unknown_name(&mut self, scope: usize, inside: bool, part: &ast::Ident, cx: &Ctx) {
        if !inside
            && self
                .poisoned
                .contains(&(scope, part.name.as_str().to_owned()))
        {
            return;
        }
        let Some(sc) = self.scopes.get(scope) else {
            return;
        };
        let mut cands: Vec<String> = sc
            .names
            .order()
            .iter()
            .filter(|n| {
                let e = sc.names.get(n).map(|x| x.0);
                if cx.in_fn.is_some() && !inside {
                    matches!(e, Some(Ent::Param(_)))
                } else {
                    matches!(e, Some(Ent::Param(_) | Ent::Signal(_) | Ent::Inst(_)))
                }
            })
            .map(|n| n.to_string())
            .collect();
        if !inside {
            if let Some(a) = cx.args {
                cands.extend(a.keys().cloned());
            }
            if let Some((_, k)) = cx.law {
                cands.push("e".into());
                cands.push("f".into());
                if k == NodeKind::C {
                    cands.push("q".into());
                }
                if k == NodeKind::I {
                    cands.push("p".into());
                }
            }
            cands.push("t".into());
            cands.push("pi".into());
        }
        let msg = if inside {
            format!("`{}` has no `{}`", sc.comp_name, part.name)
        } else {
            format!("unknown name `{}`", part.name)
        };
        let mut d = Diagnostic::error("E0300", msg, part.span).with_label("not declared");
        if let Some(s) = did_you_mean(&part.name, cands.iter().map(|s| s.as_str())) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if !inside && cx.law.is_some() && matches!(part.name.as_str(), "q" | "p") {
            d = d.with_help("`q` is the own variable of a C law only, `p` of an I law only");
        }
        self.err(d);
    }

    fn sensor(
        &mut self,
        e: &'a ast::Expr,
        v: PortVar,
        args: &'a [ast::Expr],
        cx: &mut Ctx,
    ) -> (Expr, Dv) {
        let zero = (Expr::Num(0.0), None);
        let letter = v.letter();
        let path = match args {
            [a] => match &a.kind {
                ExprKind::Name(p) => p,
                _ => {
                    let d = Diagnostic::error(
                        "E0360",
                        format!("`{letter}()` reads a node: its argument must be a node name"),
                        a.span,
                    )
                    .with_label("not a node name");
                    self.err(d);
                    return zero;
                }
            },
            _ => {
                let d = Diagnostic::error(
                    "E0305",
                    format!("sensor `{letter}` expects 1 argument, got {}", args.len()),
                    e.span,
                )
                .with_label("wrong number of arguments");
                self.err(d);
                return zero;
            }
        };
        if let Some(f) = cx.in_fn {
            let d = Diagnostic::error(
                "E0310",
                format!("function `{f}` cannot read a sensor"),
                e.span,
            )
            .with_label("functions see only their arguments and parameters")
            .with_help("pass the sensor reading as an argument");
            self.err(d);
            return zero;
        }
        let Some(n) = self.node_path(cx.scope, path, false, 0) else {
            return zero;
        };
        cx.mark(e.span);
        let Some(node) = self.m.nodes.get(n.idx()) else {
            return zero;
        };
        let kind = node.kind;
        let nname = path.text();
        if kind.is_two_port() {
            let d = Diagnostic::error(
                "E0361",
                format!("`{letter}({nname})` cannot read a {kind}: a two-port element has a different {} on each side", if matches!(v, PortVar::E | PortVar::P) { "effort" } else { "flow" }),
                e.span,
            )
            .with_label(format!("`{nname}` is a {kind}"))
            .with_help("read the junction on the side you mean instead");
            self.err(d);
            return zero;
        }
        let bad = (kind == NodeKind::Zero && matches!(v, PortVar::F | PortVar::Q))
            || (kind == NodeKind::One && matches!(v, PortVar::E | PortVar::P));
        if bad {
            let (jk, common, other) = if kind == NodeKind::Zero {
                ("0-junction", "effort", "flow")
            } else {
                ("1-junction", "flow", "effort")
            };
            let d = Diagnostic::error(
                "E0362",
                format!("`{letter}({nname})` is ambiguous: `{nname}` is a {jk}, which has one {common} but a different {other} on each bond"),
                e.span,
            )
            .with_label(format!("{other} of a {jk}"))
            .with_help(format!(
                "read the {other} of an element on one of its bonds, or `{}({nname})` for its {common}",
                if kind == NodeKind::Zero { "e" } else { "f" }
            ));
            self.err(d);
            return zero;
        }
        let d = var_dim(self.ndom.get(n.idx()).copied().flatten(), v);
        (Expr::NodeVar(n, v), d)
    }

    fn resolve_call(
        &mut self,
        e: &'a ast::Expr,
        f: &'a ast::Ident,
        args: &'a [ast::Expr],
        cx: &mut Ctx,
    ) -> (Expr, Dv) {
        let zero = (Expr::Num(0.0), None);
        let sensor = match f.name.as_str() {
            "e" => Some(PortVar::E),
            "f" => Some(PortVar::F),
            "q" => Some(PortVar::Q),
            "p" => Some(PortVar::P),
            _ => None,
        };
        if let Some(v) = sensor {
            return self.sensor(e, v, args, cx);
        }
        if f.name == "der" {
            let d = Diagnostic::error("E0370", "`der()` can only start a state equation", e.span)
                .with_label("not allowed in an expression")
                .with_help("write `der(x) = ...` as its own statement, with `state x = ...`; read the derivative through a signal");
            self.err(d);
            return zero;
        }
        if f.name == "table" {
            let (Some(first), Some(x), 2) = (args.first(), args.get(1), args.len()) else {
                let d = Diagnostic::error(
                    "E0305",
                    format!("`table` expects 2 arguments, got {}", args.len()),
                    e.span,
                )
                .with_label("wrong number of arguments")
                .with_help("read a table with `table(NAME, x)`");
                self.err(d);
                return zero;
            };
            let tid = match &first.kind {
                ExprKind::Name(p) if p.parts.len() == 1 => {
                    match self.ent(cx.scope, p.text().as_str()) {
                        Some(Ent::Table(t)) => Some(t),
                        _ => None,
                    }
                }
                _ => None,
            };
            let Some(tid) = tid else {
                let tables: Vec<String> = self
                    .scopes
                    .get(cx.scope)
                    .map(|s| {
                        s.names
                            .order()
                            .iter()
                            .filter(|n| matches!(s.names.get(n).map(|x| x.0), Some(Ent::Table(_))))
                            .map(|n| n.to_string())
                            .collect()
                    })
                    .unwrap_or_default();
                let mut d = Diagnostic::error("E0300", "unknown table", first.span)
                    .with_label("not a table of this component");
                if let ExprKind::Name(p) = &first.kind {
                    if let Some(s) = did_you_mean(&p.text(), tables.iter().map(|s| s.as_str())) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    }
                }
                self.err(d);
                return zero;
            };
            let (x, _) = self.resolve(x, cx);
            return (Expr::Table(tid, Box::new(x)), None);
        }
        if let Some(b) = Builtin::from_name(&f.name) {
            if args.len() != b.arity() {
                let d = Diagnostic::error(
                    "E0305",
                    format!(
                        "`{}` expects {} argument{}, got {}",
                        b.name(),
                        b.arity(),
                        if b.arity() == 1 { "" } else { "s" },
                        args.len()
                    ),
                    e.span,
                )
                .with_label("wrong number of arguments")
                .with_help(builtin_signature(b));
                self.err(d);
                return zero;
            }
            let mut xs = Vec::new();
            let mut ds = Vec::new();
            for a in args {
                let (x, d) = self.resolve(a, cx);
                xs.push(x);
                ds.push(d);
            }
            if b.reads_time() {
                cx.mark(e.span);
            }
            let d0 = ds.first().copied().flatten();
            let dv = |i: usize| ds.get(i).copied().flatten();
            let what = format!("the arguments of `{}`", b.name());
            let d = match b {
                Builtin::Abs | Builtin::Deadzone => {
                    if b == Builtin::Deadzone {
                        self.agree(&what, e.span, dv(0), dv(1))
                    } else {
                        d0
                    }
                }
                Builtin::Sign => Some(Dim::ONE),
                Builtin::Min | Builtin::Max | Builtin::Sat => {
                    self.agree(&what, e.span, dv(0), dv(1))
                }
                Builtin::Clamp => {
                    let a = self.agree(&what, e.span, dv(0), dv(1));
                    self.agree(&what, e.span, a, dv(2))
                }
                Builtin::Tanh
                | Builtin::Exp
                | Builtin::Ln
                | Builtin::Sin
                | Builtin::Cos
                | Builtin::Tan
                | Builtin::Atan => {
                    // A plain number in a product may carry an implicit unit
                    // (`sin(2 * pi * 2 * t)`: the second 2 is 2 Hz), so such
                    // arguments are not checked.
                    let literal_factor = xs.first().is_some_and(has_literal_factor);
                    if let (Some(d), false) = (d0, literal_factor) {
                        if d != Dim::ONE {
                            let sp = args.first().map_or(e.span, |a| a.span);
                            let dg = Diagnostic::error(
                                "E0402",
                                format!("the argument of `{}` must be dimensionless", b.name()),
                                sp,
                            )
                            .with_label(format!("this is {}", units::show(d)));
                            self.err(dg);
                        }
                    }
                    Some(Dim::ONE)
                }
                Builtin::Atan2 => {
                    self.agree(&what, e.span, dv(0), dv(1));
                    Some(Dim::ONE)
                }
                Builtin::Sqrt => d0.and_then(|d| units::powf(d, 0.5)),
                Builtin::Pow => {
                    let ex = xs.get(1).cloned().unwrap_or(Expr::Num(1.0));
                    self.pow_dim(d0, &ex, e.span)
                }
                Builtin::Step | Builtin::Pulse => ds.last().copied().flatten(),
                Builtin::Ramp => dv(1).map(|d| units::mul(d, dim(0, 0, 1, 0))),
            };
            return (Expr::Call(b, xs), d);
        }
        // User functions.
        let def = self
            .scopes
            .get(cx.scope)
            .and_then(|s| s.fns.get(f.name.as_str()).copied())
            .or_else(|| self.gfns.get(f.name.as_str()).copied());
        let Some(def) = def else {
            let is_table = matches!(self.ent(cx.scope, f.name.as_str()), Some(Ent::Table(_)));
            let mut cands: Vec<String> =
                Builtin::ALL.iter().map(|b| b.name().to_string()).collect();
            if let Some(s) = self.scopes.get(cx.scope) {
                cands.extend(s.fns.keys().cloned());
            }
            cands.extend(self.gfns.keys().cloned());
            cands.sort();
            let mut d =
                Diagnostic::error("E0301", format!("unknown function `{}`", f.name), f.span)
                    .with_label("not a built-in or user function");
            if is_table {
                d = d.with_help(format!(
                    "`{0}` is a table: read it with `table({0}, x)`",
                    f.name
                ));
            } else if let Some(s) = did_you_mean(&f.name, cands.iter().map(|s| s.as_str())) {
                d = d.with_help(format!("did you mean `{s}`?"));
            } else {
                d = d.with_help("define it with `fn NAME(args) = expr`");
            }
            self.err(d);
            return zero;
        };
        if args.len() != def.params.len() {
            let d = Diagnostic::error(
                "E0308",
                format!(
                    "function `{}` expects {} argument{}, got {}",
                    f.name,
                    def.params.len(),
                    if def.params.len() == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
            )
            .with_label("wrong number of arguments")
            .with_secondary(
                def.name.span,
                format!(
                    "defined here as `{}({})`",
                    f.name,
                    def.params
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
            self.err(d);
            return zero;
        }
        if cx.fn_stack.iter().any(|s| *s == f.name) {
            let mut chain = cx.fn_stack.clone();
            chain.push(f.name.as_str().to_owned());
            let d = Diagnostic::error(
                "E0309",
                format!("recursive function: {}", chain.join(" → ")),
                f.span,
            )
            .with_label("calls itself")
            .with_secondary(def.name.span, format!("`{}` defined here", f.name))
            .with_help("functions are inlined and cannot call themselves, directly or through another function");
            self.err(d);
            return zero;
        }
        if cx.fn_stack.len() >= MAX_CALL_DEPTH {
            let d = Diagnostic::error(
                "E0005",
                format!("function calls nested too deeply (the limit is {MAX_CALL_DEPTH})"),
                f.span,
            );
            self.err(d);
            return zero;
        }
        let mut amap = HashMap::default();
        for (p, a) in def.params.iter().zip(args) {
            let r = self.resolve(a, cx);
            amap.insert(p.name.as_str().to_owned(), r);
        }
        let mut stack = cx.fn_stack.clone();
        stack.push(f.name.as_str().to_owned());
        let mut sub = Ctx {
            scope: def.scope.unwrap_or(usize::MAX),
            law: None,
            args: Some(&amap),
            in_fn: Some(&def.name.name),
            fn_stack: stack,
            dynamic: None,
            depth: cx.depth + 1,
        };
        let r = self.resolve(def.body, &mut sub);
        if let Some(s) = sub.dynamic {
            cx.mark(s);
        }
        r
    }

    // ------------------------------------------------------------------
    // Parameters and signals
    // ------------------------------------------------------------------

    fn unit_of(&mut self, u: Option<&ast::Unit>) -> Option<(f64, Dim)> {
        let u = u?;
        match parse_unit(&u.text) {
            Ok(x) => Some(x),
            Err(ue) => {
                let s = Span::new(
                    u.span.file,
                    u.span.start as usize + ue.start,
                    u.span.start as usize + ue.end.max(ue.start + 1),
                );
                let s = Span {
                    end: s.end.min(u.span.end.max(u.span.start + 1)),
                    ..s
                };
                let mut d = Diagnostic::error("E0410", ue.message, s).with_label("in this unit");
                if let Some(h) = ue.help {
                    d = d.with_help(h);
                }
                self.err(d);
                None
            }
        }
    }

    /// Apply a written unit to a resolved value: literal values are
    /// converted from the unit; other expressions are checked against it.
    #[allow(clippy::too_many_arguments)]
    fn apply_unit(
        &mut self,
        what: &str,
        name: &str,
        x: Expr,
        d: Dv,
        unit: Option<(f64, Dim)>,
        uspan: Option<Span>,
        espan: Span,
    ) -> (Expr, Dv) {
        let Some((factor, ud)) = unit else {
            return (x, d);
        };
        if let Some(v) = Self::literal_value(&x) {
            return (Expr::Num(v * factor), Some(ud));
        }
        if numbers_and_time_only(&x) {
            // a function of time written in numbers (`step(0.1, 10) [kN]`)
            // converts, as a plain number does
            let x = if factor == 1.0 {
                x
            } else {
                Expr::bin(BinOp::Mul, Expr::Num(factor), x)
            };
            return (x, Some(ud));
        }
        if let Some(d) = d {
            if d != ud {
                let mut dg =
                    Diagnostic::error("E0403", format!("unit mismatch in {what} `{name}`"), espan)
                        .with_label(format!("the value is {}", units::show(d)));
                if let Some(us) = uspan {
                    dg = dg.with_secondary(us, format!("declared as {}", units::show(ud)));
                }
                self.err(dg);
            }
        }
        (x, Some(ud))
    }

    fn ensure_param(&mut self, p: ParamId) {
        let i = p.idx();
        if self.pst.get(i) != Some(&St::Todo) {
            return;
        }
        self.pst[i] = St::Busy;
        self.lazy_depth += 1;
        let name = self
            .m
            .params
            .get(i)
            .map(|x| x.name.clone())
            .unwrap_or_default();
        let (x, d) = match self.psrc.get(i).copied() {
            Some(PSrc::Default { scope, expr, unit }) => {
                let mut cx = Ctx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                self.const_only(&cx, "parameter", &name, "declare it as a `signal` instead");
                let u = self.unit_of(unit);
                self.apply_unit("parameter", &name, x, d, u, unit.map(|u| u.span), expr.span)
            }
            Some(PSrc::Override {
                scope,
                expr,
                unit,
                declared,
            }) => {
                let mut cx = Ctx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                self.const_only(&cx, "parameter", &name, "an instance argument for a parameter must be a parameter expression; to drive it with a signal, make it an `input`");
                let du = self.unit_of_quiet(declared);
                let mut au = self.unit_of(unit);
                match (au, du) {
                    (Some(a), Some(dd)) if a.1 != dd.1 => {
                        if let Some(us) = unit {
                            let dg = Diagnostic::error(
                                "E0403",
                                format!("unit mismatch in parameter `{name}`"),
                                us.span,
                            )
                            .with_label(format!(
                                "this is {}, the parameter is declared as {}",
                                units::show(a.1),
                                units::show(dd.1)
                            ));
                            let dg = match declared {
                                Some(d) => dg.with_secondary(
                                    d.span,
                                    format!("declared in {}", d.text.trim()),
                                ),
                                None => dg,
                            };
                            self.err(dg);
                        }
                        // the parameter keeps its declared unit: the law
                        // that uses it is not reported again
                        au = Some((a.0, dd.1));
                    }
                    _ => {}
                }
                let u = au.or(du);
                self.apply_unit(
                    "parameter",
                    &name,
                    x,
                    d,
                    u,
                    declared.map(|u| u.span),
                    expr.span,
                )
            }
            None => (Expr::Num(0.0), None),
        };
        self.lazy_depth -= 1;
        let lit = Self::literal_value(&x);
        if let Some(pp) = self.m.params.get_mut(i) {
            pp.dim = d.unwrap_or(Dim::ONE);
            match lit {
                Some(v) => {
                    pp.value = v;
                    pp.expr = None;
                }
                None => {
                    pp.expr = Some(x);
                }
            }
        }
        self.pdim[i] = d;
        self.pst[i] = St::Done;
    }

    fn unit_of_quiet(&self, u: Option<&ast::Unit>) -> Option<(f64, Dim)> {
        parse_unit(&u?.text).ok()
    }

    fn const_only(&mut self, cx: &Ctx, what: &str, name: &str, help: &str) {
        if let Some(s) = cx.dynamic {
            let d = Diagnostic::error(
                "E0320",
                format!(
                    "{what} `{name}` must be constant, but it reads a signal, a node or the time"
                ),
                s,
            )
            .with_label("not a parameter")
            .with_help(help.to_string());
            self.err(d);
        }
    }

    fn ensure_signal(&mut self, s: SignalId) {
        let i = s.idx();
        if self.sst.get(i) != Some(&St::Todo) {
            return;
        }
        self.sst[i] = St::Busy;
        self.lazy_depth += 1;
        let name = self
            .m
            .signals
            .get(i)
            .map(|x| x.name.clone())
            .unwrap_or_default();
        let (kind, d) = match self.ssrc.get(i).copied() {
            Some(SSrc::Alg { scope, expr, unit }) => {
                let mut cx = Ctx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                // without a unit, a signal of numbers and the time
                // (`step(0.1, 10)`) is in the SI unit of where it is used, as
                // a plain number is
                let d = d.filter(|_| unit.is_some() || !numbers_and_time_only(&x));
                let u = self.unit_of(unit);
                let (x, d) =
                    self.apply_unit("signal", &name, x, d, u, unit.map(|u| u.span), expr.span);
                (SignalKind::Algebraic(x), d)
            }
            Some(SSrc::State { scope, init, unit }) => {
                let mut cx = Ctx::new(scope);
                let (x, d) = self.resolve(init, &mut cx);
                self.const_only(
                    &cx,
                    "the initial value of state",
                    &name,
                    "a state starts from a parameter expression",
                );
                let u = self.unit_of(unit);
                let (x, d) =
                    self.apply_unit("state", &name, x, d, u, unit.map(|u| u.span), init.span);
                (
                    SignalKind::State {
                        der: Expr::Num(0.0),
                        init: x,
                    },
                    d,
                )
            }
            Some(SSrc::Input { unit, binding }) => {
                let u = self.unit_of(unit);
                match binding {
                    Some((scope, expr, aunit)) => {
                        let mut cx = Ctx::new(scope);
                        let (x, d) = self.resolve(expr, &mut cx);
                        let au = self.unit_of(aunit);
                        let (x, d) = if au.is_some() {
                            self.apply_unit(
                                "input",
                                &name,
                                x,
                                d,
                                au,
                                aunit.map(|u| u.span),
                                expr.span,
                            )
                        } else {
                            (x, d)
                        };
                        let (x, d) = match (u, Self::literal_value(&x)) {
                            (Some(uu), Some(_)) if au.is_none() => self.apply_unit(
                                "input",
                                &name,
                                x,
                                d,
                                Some(uu),
                                unit.map(|u| u.span),
                                expr.span,
                            ),
                            _ => {
                                if let (Some(uu), Some(dd)) = (u, d) {
                                    if uu.1 != dd {
                                        let mut dg = Diagnostic::error(
                                            "E0403",
                                            format!("unit mismatch in input `{name}`"),
                                            expr.span,
                                        )
                                        .with_label(format!("the value is {}", units::show(dd)));
                                        if let Some(us) = unit {
                                            dg = dg.with_secondary(
                                                us.span,
                                                format!("declared as {}", units::show(uu.1)),
                                            );
                                        }
                                        self.err(dg);
                                    }
                                }
                                (x, u.map(|x| x.1).or(d))
                            }
                        };
                        (SignalKind::Algebraic(x), d)
                    }
                    None => (SignalKind::Algebraic(Expr::Num(0.0)), u.map(|x| x.1)),
                }
            }
            None => (SignalKind::Algebraic(Expr::Num(0.0)), None),
        };
        self.lazy_depth -= 1;
        if let Some(sg) = self.m.signals.get_mut(i) {
            sg.kind = kind;
            sg.dim = d;
        }
        self.sdim[i] = d;
        self.sst[i] = St::Done;
    }

    // ------------------------------------------------------------------
    // Elements
    // ------------------------------------------------------------------

    fn elements(&mut self) {
        let elems = std::mem::take(&mut self.elems);
        for el in &elems {
            self.element(el);
        }
        self.elems = elems;
    }

    fn expected_param_dim(&self, el: &ElemSrc) -> Dv {
        kind_dim(el.kind, self.ndom.get(el.node.idx()).copied().flatten()?)
    }

    /// The dimension of an element's `= value` where it can be known before
    /// the domains are: its written unit, or an expression of parameters
    /// and numbers. `None` for a plain number (it is in the SI unit of the
    /// domain, whatever that is) and for anything else.
    fn value_dim(&self, el: &ElemSrc) -> Option<Dim> {
        let v = el.value?;
        if let Some(u) = el.unit {
            return self.unit_of_quiet(Some(u)).map(|x| x.1);
        }
        if matches!(v.kind, ExprKind::Num(_)) {
            return None;
        }
        self.probe_dim(el.scope, v)
    }

    /// [`Elab::value_dim`] of an expression: numbers, parameters (also
    /// `inst.p`), `pi`, `+ - * /`, a power with a number for exponent and
    /// `sqrt`; reads the parameters' dimensions and reports nothing.
    fn probe_dim(&self, scope: usize, e: &ast::Expr) -> Option<Dim> {
        match &e.kind {
            ExprKind::Num(_) => Some(Dim::ONE),
            ExprKind::Name(p) => {
                let mut cur = scope;
                let n = p.parts.len();
                for (i, part) in p.parts.iter().enumerate() {
                    let last = i + 1 == n;
                    let ent = self.ent(cur, part.name.as_str());
                    match ent {
                        Some(Ent::Inst(c)) if !last => cur = c,
                        Some(Ent::Param(id)) if last => {
                            return self.pdim.get(id.idx()).copied().flatten()
                        }
                        None if n == 1 && part.name == "pi" => return Some(Dim::ONE),
                        _ => return None,
                    }
                }
                None
            }
            ExprKind::Unary(UnOp::Neg, a) => self.probe_dim(scope, a),
            ExprKind::Bin(op, a, b) => {
                let x = self.probe_dim(scope, a)?;
                match op {
                    BinOp::Pow => match b.kind {
                        ExprKind::Num(k) => units::powf(x, k),
                        _ => None,
                    },
                    BinOp::Add | BinOp::Sub => (self.probe_dim(scope, b)? == x).then_some(x),
                    BinOp::Mul => Some(units::mul(x, self.probe_dim(scope, b)?)),
                    BinOp::Div => Some(units::div(x, self.probe_dim(scope, b)?)),
                    _ => None,
                }
            }
            ExprKind::Call(f, args) if f.name == "sqrt" && args.len() == 1 => {
                units::powf(self.probe_dim(scope, &args[0])?, 0.5)
            }
            _ => None,
        }
    }

    fn modulated_help(kind: NodeKind) -> String {
        match kind {
            NodeKind::Se => "use `MSe` for an effort source driven by a signal".into(),
            NodeKind::Sf => "use `MSf` for a flow source driven by a signal".into(),
            NodeKind::R => "use `MR` for a resistance driven by a signal, or write the law in braces: `R x { e = ... }`".into(),
            NodeKind::TF => "use `MTF` for a modulated transformer".into(),
            NodeKind::GY => "use `MGY` for a modulated gyrator".into(),
            NodeKind::C => "write a law that depends on signals in braces: `C x { e = ... }`".into(),
            NodeKind::I => "write a law that depends on signals in braces: `I x { f = ... }`".into(),
            _ => "use a modulated element (MSe, MSf, MR, MTF, MGY)".into(),
        }
    }

    fn element(&mut self, el: &ElemSrc<'a>) {
        let kind = el.kind;
        let nname = el.name.name.clone();
        let mut law: Option<(Law, Span)> = None;
        let mut init = None;
        let modulated = matches!(
            kind,
            NodeKind::MSe | NodeKind::MSf | NodeKind::MR | NodeKind::MTF | NodeKind::MGY
        );
        let set_law = |this: &mut Self, l: Law, sp: Span, law: &mut Option<(Law, Span)>| {
            if let Some((_, prev)) = law {
                let d = Diagnostic::error("E0333", format!("element `{nname}` has two laws"), sp)
                    .with_label("second law")
                    .with_secondary(*prev, "first law")
                    .with_help(
                        "give an element one law: either `= value` or one equation in braces",
                    );
                this.err(d);
            } else {
                *law = Some((l, sp));
            }
        };
        if let Some(v) = el.value {
            let mut cx = Ctx::new(el.scope);
            let (x, d) = self.resolve(v, &mut cx);
            // A plain number is in the SI unit of the element's law; a written
            // unit converts it (or is checked against the expression).
            let u = self.unit_of(el.unit);
            let (x, d) = match u {
                Some(_) => self.apply_unit(
                    "the value of",
                    &nname,
                    x,
                    d,
                    u,
                    el.unit.map(|u| u.span),
                    v.span,
                ),
                None if numbers_and_time_only(&x) => (x, None),
                None => (x, d),
            };
            if !modulated {
                if let Some(s) = cx.dynamic {
                    let dg = Diagnostic::error(
                        "E0330",
                        format!("`{kind} {nname}` is not modulated, so its value must be constant"),
                        s,
                    )
                    .with_label("reads a signal, a node or the time")
                    .with_help(Self::modulated_help(kind));
                    self.err(dg);
                }
            }
            self.check_param_law(el, d, v.span);
            set_law(self, Law::Param(x), v.span, &mut law);
        }
        for item in el.law {
            match item {
                LawItem::Assign { var, value } => {
                    let v = var.name.as_str();
                    let allowed: &[&str] = match kind {
                        NodeKind::Se | NodeKind::MSe => &["e"],
                        NodeKind::Sf | NodeKind::MSf => &["f"],
                        NodeKind::C => &["e", "q"],
                        NodeKind::I => &["f", "p"],
                        NodeKind::R | NodeKind::MR => &["e", "f"],
                        _ => &["r"],
                    };
                    if !allowed.contains(&v) {
                        let d = Diagnostic::error(
                            "E0331",
                            format!("{} law cannot give `{v}`", article(kind)),
                            var.span,
                        )
                        .with_label("not allowed here")
                        .with_help(format!(
                            "{} law is written as {}",
                            article(kind),
                            allowed
                                .iter()
                                .map(|a| format!("`{a} = ...`"))
                                .collect::<Vec<_>>()
                                .join(" or ")
                        ));
                        self.err(d);
                        continue;
                    }
                    let source_like = matches!(
                        kind,
                        NodeKind::Se | NodeKind::MSe | NodeKind::Sf | NodeKind::MSf
                    ) || v == "r";
                    let mut cx = Ctx::new(el.scope);
                    if !source_like {
                        cx.law = Some((el.node, kind));
                    }
                    let (x, d) = self.resolve(value, &mut cx);
                    if source_like {
                        let d = d.filter(|_| !numbers_and_time_only(&x));
                        if !modulated {
                            if let Some(s) = cx.dynamic {
                                let dg = Diagnostic::error(
                                    "E0330",
                                    format!("`{kind} {nname}` is not modulated, so its value must be constant"),
                                    s,
                                )
                                .with_label("reads a signal, a node or the time")
                                .with_help(Self::modulated_help(kind));
                                self.err(dg);
                            }
                        }
                        self.check_param_law(el, d, value.span);
                        set_law(self, Law::Param(x), value.span, &mut law);
                        continue;
                    }
                    let pv = match v {
                        "e" => PortVar::E,
                        "f" => PortVar::F,
                        "q" => PortVar::Q,
                        _ => PortVar::P,
                    };
                    let input = match (kind, pv) {
                        (NodeKind::C, PortVar::E) => PortVar::Q,
                        (NodeKind::C, _) => PortVar::E,
                        (NodeKind::I, PortVar::F) => PortVar::P,
                        (NodeKind::I, _) => PortVar::F,
                        (_, PortVar::E) => PortVar::F,
                        _ => PortVar::E,
                    };
                    let mut bad = None;
                    x.walk(&mut |y| {
                        if let Expr::NodeVar(n, w) = y {
                            if *n == el.node && *w != input && bad.is_none() {
                                bad = Some(*w);
                            }
                        }
                    });
                    if let Some(w) = bad {
                        let d = Diagnostic::error(
                            "E0332",
                            format!("the law `{v} = ...` of `{nname}` may only use `{}` of the element, but it uses `{}`", input.letter(), w.letter()),
                            value.span,
                        )
                        .with_label(format!("must be a function of `{}`", input.letter()))
                        .with_help(format!(
                            "{} law is `{v} = expr({})`; parameters, signals and sensors of other nodes are fine",
                            article(kind),
                            input.letter()
                        ));
                        self.err(d);
                    }
                    let dom = self.ndom.get(el.node.idx()).copied().flatten();
                    if let (Some(l), Some(r)) = (var_dim(dom, pv), d) {
                        if l != r {
                            let dg = Diagnostic::error(
                                "E0404",
                                format!("unit mismatch in the law of `{nname}`"),
                                value.span,
                            )
                            .with_label(format!(
                                "left side is {}, right side is {}",
                                units::show(l),
                                units::show(r)
                            ))
                            .with_secondary(
                                var.span,
                                format!(
                                    "`{v}` of a {} element is {}",
                                    dom.map_or("", |d| d.name()),
                                    units::show(l)
                                ),
                            );
                            self.err(dg);
                        }
                    }
                    set_law(
                        self,
                        Law::Explicit { var: pv, expr: x },
                        value.span,
                        &mut law,
                    );
                }
                LawItem::Init { var, value } => {
                    let v = var.name.as_str();
                    let pv = match (kind, v) {
                        (NodeKind::C, "q") => Some(PortVar::Q),
                        (NodeKind::C, "e") => Some(PortVar::E),
                        (NodeKind::I, "p") => Some(PortVar::P),
                        (NodeKind::I, "f") => Some(PortVar::F),
                        _ => None,
                    };
                    let Some(pv) = pv else {
                        let help = match kind {
                            NodeKind::C => {
                                "a C starts from `init q = ...` or `init e = ...`".to_string()
                            }
                            NodeKind::I => {
                                "an I starts from `init p = ...` or `init f = ...`".to_string()
                            }
                            _ => format!(
                                "only C and I elements store energy; {} has no initial value",
                                article(kind)
                            ),
                        };
                        let d = Diagnostic::error(
                            "E0334",
                            format!("`init {v}` is not allowed for {}", article(kind)),
                            var.span,
                        )
                        .with_label("not an initial value of this element")
                        .with_help(help);
                        self.err(d);
                        continue;
                    };
                    let mut cx = Ctx::new(el.scope);
                    let (x, d) = self.resolve(value, &mut cx);
                    self.const_only(
                        &cx,
                        "the initial value of",
                        &nname,
                        "initial values are parameter expressions",
                    );
                    let dom = self.ndom.get(el.node.idx()).copied().flatten();
                    // a plain number is in the SI unit of the variable, as an
                    // element's plain-number value is in its law's
                    let d = d.filter(|_| Self::literal_value(&x).is_none());
                    if let (Some(l), Some(r)) = (var_dim(dom, pv), d) {
                        if l != r {
                            let dg = Diagnostic::error(
                                "E0404",
                                format!("unit mismatch in the initial value of `{nname}`"),
                                value.span,
                            )
                            .with_label(format!(
                                "`{v}` is {}, the value is {}",
                                units::show(l),
                                units::show(r)
                            ));
                            self.err(dg);
                        }
                    }
                    if init.is_some() {
                        let d = Diagnostic::error(
                            "E0333",
                            format!("element `{nname}` has two initial values"),
                            var.span,
                        )
                        .with_label("second `init`");
                        self.err(d);
                    }
                    init = Some((pv, x));
                }
            }
        }
        let law = match law {
            Some((l, _)) => l,
            None => {
                let example = match kind {
                    NodeKind::C => format!("`C {nname} = compliance` or `C {nname} {{ e = ... }}`"),
                    NodeKind::I => format!("`I {nname} = inertance` or `I {nname} {{ f = ... }}`"),
                    NodeKind::R | NodeKind::MR => {
                        format!("`{kind} {nname} = resistance` or `{kind} {nname} {{ e = ... }}`")
                    }
                    NodeKind::TF | NodeKind::GY | NodeKind::MTF | NodeKind::MGY => {
                        format!("`{kind} {nname} = ratio`")
                    }
                    _ => format!("`{kind} {nname} = value`"),
                };
                let d = Diagnostic::error(
                    "E0335",
                    format!("element `{nname}` has no law"),
                    el.name.span,
                )
                .with_label("needs a value or a law")
                .with_help(format!("write {example}"));
                self.err(d);
                Law::Param(Expr::Num(0.0))
            }
        };
        if let Some(n) = self.m.nodes.get_mut(el.node.idx()) {
            n.law = law;
            n.init = init.map(Box::new);
        }
    }

    /// Where the domain of `node` was set (a port, or an element's value).
    fn domain_origin(&self, node: NodeId) -> Option<(Span, String)> {
        let k = *self.dom_from.get(node.idx())?;
        self.dom_origins.get(k as usize).cloned()
    }

    fn check_param_law(&mut self, el: &ElemSrc, d: Dv, span: Span) {
        let Some(d) = d else {
            return;
        };
        if el.kind.is_two_port() {
            return; // checked with the bonds
        }
        if let Some(want) = self.expected_param_dim(el) {
            if want != d {
                let what = match el.kind {
                    NodeKind::Se | NodeKind::MSe => "effort",
                    NodeKind::Sf | NodeKind::MSf => "flow",
                    NodeKind::C => "compliance",
                    NodeKind::I => "inertance",
                    _ => "resistance",
                };
                let dom = self
                    .ndom
                    .get(el.node.idx())
                    .copied()
                    .flatten()
                    .map_or("", |x| x.name());
                let dg = Diagnostic::error(
                    "E0404",
                    format!("unit mismatch in the law of `{}`", el.name.name),
                    span,
                )
                .with_label(format!("the value is {}", units::show(d)))
                .with_note(format!("the {what} of a {dom} {} is {}", el.kind, units::show(want)))
                .with_help(if d == units::inv(want) {
                    let eg = match el.kind {
                        NodeKind::C => ", e.g. `= 1 / k` for a stiffness k",
                        NodeKind::R | NodeKind::MR => ", e.g. `= 1 / G` for a conductance G",
                        _ => "",
                    };
                    format!("the value is in the inverse unit: {} takes its {what}{eg}", article(el.kind))
                } else {
                    "a plain number is taken in SI units of the element; otherwise write the unit, e.g. `= 2 [N*s/m]`".to_string()
                });
                let dg = match self.domain_origin(el.node) {
                    Some((sp, from)) if sp != el.name.span => {
                        dg.with_secondary(sp, format!("{dom} from {from}"))
                    }
                    _ => dg,
                };
                self.err(dg);
            }
        }
    }

    fn check_two_ports(&mut self, lib: bool) {
        // bonds per node, built once (a scan per node would be quadratic), in
        // bond order, as one flat array: node i's are
        // `flat[start[i]..start[i + 1]]` (no `Vec` per node)
        let n = self.m.nodes.len();
        let mut start = vec![0u32; n + 1];
        let ends = |b: &Bond| {
            let to = (b.to != b.from).then_some(b.to.idx());
            [Some(b.from.idx()), to]
                .into_iter()
                .flatten()
                .filter(|&x| x < n)
        };
        for b in &self.m.bonds {
            for x in ends(b) {
                start[x + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..n].to_vec();
        let mut flat = vec![0u32; start[n] as usize];
        for (j, b) in self.m.bonds.iter().enumerate() {
            for x in ends(b) {
                flat[fill[x] as usize] = j as u32;
                fill[x] += 1;
            }
        }
        drop(fill);
        let mut bonds: Vec<&Bond> = Vec::new();
        for (i, node) in self.m.nodes.iter().enumerate() {
            let id = NodeId::from(i);
            let nname = self.m.name(node.name);
            bonds.clear();
            bonds.extend(
                flat[start[i] as usize..start[i + 1] as usize]
                    .iter()
                    .map(|&j| &self.m.bonds[j as usize]),
            );
            let mut ds = Vec::new();
            if node.kind.is_two_port() {
                let ins: Vec<&&Bond> = bonds.iter().filter(|b| b.to == id).collect();
                let outs: Vec<&&Bond> = bonds.iter().filter(|b| b.from == id).collect();
                if (ins.len() != 1 || outs.len() != 1) && !self.excused.contains(&id) {
                    let msg = if bonds.len() == 2 && ins.len() == 2 {
                        format!("{} `{}` has both bonds pointing into it", node.kind, nname)
                    } else if bonds.len() == 2 && outs.len() == 2 {
                        format!(
                            "{} `{}` has both bonds pointing out of it",
                            node.kind, nname
                        )
                    } else {
                        format!(
                            "{} `{}` needs exactly two bonds, one in and one out; it has {}",
                            node.kind,
                            nname,
                            bonds.len()
                        )
                    };
                    let mut d = Diagnostic::error("E0341", msg, node.span)
                        .with_label("two-port element")
                        .with_help("a two-port sits in a chain: `a -> TF -> b` (power in from `a`, out to `b`)");
                    for b in &bonds {
                        d = d.with_secondary(
                            b.span,
                            if b.to == id { "bond in" } else { "bond out" },
                        );
                    }
                    ds.push(d);
                } else if let (Some(bi), Some(bo)) = (ins.first(), outs.first()) {
                    // modulus dimension
                    if let (Some(di), Some(dout), Law::Param(r)) = (bi.domain, bo.domain, &node.law)
                    {
                        if let (Some((ei, fi)), Some((eo, fo))) =
                            (domain_dims(di), domain_dims(dout))
                        {
                            let want = if node.kind.is_transformer() {
                                units::div(eo, ei)
                            } else {
                                units::div(ei, fo)
                            };
                            let _ = (fi, fo);
                            let got = self.law_dim(r);
                            if let Some(got) = got {
                                if got != want {
                                    let inverted = got == units::inv(want);
                                    let (code, mut d) = if inverted {
                                        (
                                            "W0001",
                                            Diagnostic::warning(
                                                "W0001",
                                                format!(
                                                    "the ratio of {} `{}` looks inverted",
                                                    node.kind,
                                                    nname.rsplit('.').next().unwrap_or(nname)
                                                ),
                                                node.span,
                                            ),
                                        )
                                    } else {
                                        (
                                            "E0405",
                                            Diagnostic::error(
                                                "E0405",
                                                format!(
                                                    "unit mismatch in the ratio of {} `{}`",
                                                    node.kind, nname
                                                ),
                                                node.span,
                                            ),
                                        )
                                    };
                                    let _ = code;
                                    let rel = if node.kind.is_transformer() {
                                        "e_out = r * e_in"
                                    } else {
                                        "e_in = r * f_out"
                                    };
                                    d = d
                                        .with_label(format!(
                                            "the ratio is {}, but {rel} needs {}",
                                            units::show(got),
                                            units::show(want)
                                        ))
                                        .with_secondary(bi.span, format!("bond in: {}", di.name()))
                                        .with_secondary(
                                            bo.span,
                                            format!("bond out: {}", dout.name()),
                                        );
                                    if inverted {
                                        d = d.with_help("the bond into a TF is `in`, the bond out of it is `out`; write the reciprocal ratio (`1 / r`) or reverse the chain");
                                    }
                                    ds.push(d);
                                }
                            }
                        }
                    }
                }
            } else if !node.kind.is_junction() {
                if bonds.len() != 1
                    && !self.excused.contains(&id)
                    && !(lib && self.port_nodes.contains(&id) && bonds.is_empty())
                {
                    let msg = if bonds.is_empty() {
                        format!("element `{}` is not connected", nname)
                    } else {
                        format!(
                            "{} `{}` has {} bonds, a one-port element has exactly one",
                            node.kind,
                            nname,
                            bonds.len()
                        )
                    };
                    let mut d =
                        Diagnostic::error("E0340", msg, node.span).with_label("one-port element");
                    for b in &bonds {
                        d = d.with_secondary(b.span, "bond");
                    }
                    if bonds.len() > 1 {
                        d = d.with_help("join several bonds at a junction (`0 name` or `1 name`) and bond the element to it");
                    } else {
                        d = d.with_help(format!(
                            "bond it to a junction: `j -> {}`",
                            nname.rsplit('.').next().unwrap_or("")
                        ));
                    }
                    ds.push(d);
                }
            } else if bonds.is_empty()
                && !(lib && self.port_nodes.contains(&id))
                && !self.port_nodes.contains(&id)
            {
                ds.push(
                    Diagnostic::warning(
                        "W0002",
                        format!("junction `{}` has no bonds", nname),
                        node.span,
                    )
                    .with_label("unused junction"),
                );
            }
            self.diags.extend(ds);
        }
    }

    /// Dimension of a resolved parameter-only expression (for TF ratios).
    fn law_dim(&self, e: &Expr) -> Dv {
        match e {
            Expr::Num(v) => {
                if *v == 0.0 {
                    None
                } else {
                    Some(Dim::ONE)
                }
            }
            Expr::Param(p) => self.pdim.get(p.idx()).copied().flatten(),
            Expr::Signal(s) => self.sdim.get(s.idx()).copied().flatten(),
            Expr::Time => Some(dim(0, 0, 1, 0)),
            Expr::NodeVar(n, v) => var_dim(self.ndom.get(n.idx()).copied().flatten(), *v),
            Expr::Neg(a) => self.law_dim(a),
            Expr::Not(_) => Some(Dim::ONE),
            Expr::Bin(op, a, b) => {
                let (x, y) = (self.law_dim(a), self.law_dim(b));
                match op {
                    BinOp::Add | BinOp::Sub => x.or(y),
                    BinOp::Mul => Some(units::mul(x?, y?)),
                    BinOp::Div => Some(units::div(x?, y?)),
                    BinOp::Pow => {
                        let x = x?;
                        if x == Dim::ONE {
                            Some(x)
                        } else {
                            units::powf(x, Self::literal_value(b)?)
                        }
                    }
                    _ => Some(Dim::ONE),
                }
            }
            Expr::Call(b, args) => {
                let d0 = args.first().and_then(|a| self.law_dim(a));
                match b {
                    Builtin::Abs
                    | Builtin::Min
                    | Builtin::Max
                    | Builtin::Clamp
                    | Builtin::Sat
                    | Builtin::Deadzone => d0,
                    Builtin::Sqrt => units::powf(d0?, 0.5),
                    Builtin::Pow => {
                        let d = d0?;
                        if d == Dim::ONE {
                            Some(d)
                        } else {
                            units::powf(d, Self::literal_value(args.get(1)?)?)
                        }
                    }
                    Builtin::Step | Builtin::Pulse => args.last().and_then(|a| self.law_dim(a)),
                    Builtin::Ramp => None,
                    _ => Some(Dim::ONE),
                }
            }
            Expr::If(_, a, b) => self.law_dim(a).or_else(|| self.law_dim(b)),
            Expr::Table(..) => None,
        }
    }

    // ------------------------------------------------------------------
    // Statements resolved after declaration
    // ------------------------------------------------------------------

    fn late_statements(&mut self) {
        for s in 0..self.scopes.len() {
            let stmts = self.scopes.get(s).map(|x| x.stmts).unwrap_or(&[]);
            let is_top = self.scopes.get(s).is_some_and(|x| x.is_top);
            for st in stmts {
                match &st.kind {
                    StmtKind::Der { name, value } => self.der(s, name, value),
                    StmtKind::Table { name, src } => self.table(s, name, src),
                    StmtKind::Output { name, value, unit } if is_top => {
                        let mut cx = Ctx::new(s);
                        let (x, d) = self.resolve(value, &mut cx);
                        let u = self.unit_of(unit.as_deref());
                        let (x, _) = self.apply_unit(
                            "output",
                            &name.name,
                            x,
                            d,
                            u,
                            unit.as_deref().map(|u| u.span),
                            value.span,
                        );
                        if let Some(prev) = self.m.outputs.iter().find(|o| o.name == name.name) {
                            let d = Diagnostic::error(
                                "E0202",
                                format!("output `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.span, "first declared here");
                            self.err(d);
                            continue;
                        }
                        self.m.outputs.push(Output {
                            name: name.name.as_str().to_owned(),
                            expr: x,
                            span: name.span,
                        });
                    }
                    StmtKind::Sim { entries } => {
                        if !is_top {
                            let d = Diagnostic::error(
                                "E0352",
                                "`sim` is only allowed at the top level of a model",
                                st.span,
                            )
                            .with_label("inside a component");
                            self.err(d);
                            continue;
                        }
                        self.sim(s, entries, st.span);
                    }
                    _ => {}
                }
            }
        }
    }

    fn der(&mut self, s: usize, name: &ast::Ident, value: &'a ast::Expr) {
        let ent = self.ent(s, name.name.as_str());
        let id = match ent {
            Some(Ent::Signal(id))
                if matches!(self.ssrc.get(id.idx()), Some(SSrc::State { .. })) =>
            {
                id
            }
            Some(_) => {
                let d = Diagnostic::error(
                    "E0370",
                    format!("`der({})`: `{}` is not a state", name.name, name.name),
                    name.span,
                )
                .with_label("not declared with `state`")
                .with_help(format!("declare it as a state: `state {} = 0`", name.name));
                self.err(d);
                return;
            }
            None => {
                let states: Vec<String> = self
                    .scopes
                    .get(s)
                    .map(|sc| {
                        sc.names
                            .order()
                            .iter()
                            .filter(|n| match sc.names.get(n).map(|x| x.0) {
                                Some(Ent::Signal(id)) => {
                                    matches!(self.ssrc.get(id.idx()), Some(SSrc::State { .. }))
                                }
                                _ => false,
                            })
                            .map(|n| n.to_string())
                            .collect()
                    })
                    .unwrap_or_default();
                let mut d = Diagnostic::error(
                    "E0370",
                    format!("`der({})`: there is no state `{}`", name.name, name.name),
                    name.span,
                )
                .with_label("unknown state");
                d = match did_you_mean(&name.name, states.iter().map(|x| x.as_str())) {
                    Some(x) => d.with_help(format!("did you mean `{x}`?")),
                    None => d.with_help(format!(
                        "declare the state first: `state {} = 0`",
                        name.name
                    )),
                };
                self.err(d);
                return;
            }
        };
        if let Some((_, prev)) = self.ders.get(&id) {
            let d = Diagnostic::error(
                "E0371",
                format!("state `{}` has two equations", name.name),
                name.span,
            )
            .with_label("second `der`")
            .with_secondary(*prev, "first `der`");
            self.err(d);
            return;
        }
        let mut cx = Ctx::new(s);
        let (x, d) = self.resolve(value, &mut cx);
        let sd = self.signal_dim(id);
        if let (Some(sd), Some(d)) = (sd, d) {
            let want = units::div(sd, dim(0, 0, 1, 0));
            if want != d {
                let dg = Diagnostic::error(
                    "E0406",
                    format!("unit mismatch in `der({})`", name.name),
                    value.span,
                )
                .with_label(format!(
                    "left side is {}, right side is {}",
                    units::show(want),
                    units::show(d)
                ));
                self.err(dg);
            }
        }
        self.ders.insert(id, (x, name.span));
    }

    fn table(&mut self, s: usize, name: &ast::Ident, src: &'a ast::TableSrc) {
        let Some(Ent::Table(tid)) = self.ent(s, name.name.as_str()) else {
            return;
        };
        let mut pts = Vec::new();
        match src {
            ast::TableSrc::Points(ps) => {
                for p in ps {
                    let mut cx = Ctx::new(s);
                    let (x, _) = self.resolve(&p.x, &mut cx);
                    let (y, _) = self.resolve(&p.y, &mut cx);
                    self.const_only(
                        &cx,
                        "table",
                        &name.name,
                        "table points are numbers or parameter expressions",
                    );
                    pts.push((x, y, p.span));
                }
            }
            ast::TableSrc::File { path, span } => {
                let dir = self
                    .files
                    .iter()
                    .find(|f| f.id == span.file)
                    .map(|f| f.dir.clone())
                    .unwrap_or_default();
                let full = normalize(&dir.join(path));
                match std::fs::read_to_string(&full) {
                    Err(_) => {
                        let d = Diagnostic::error(
                            "E0396",
                            format!("cannot read table file `{path}`"),
                            *span,
                        )
                        .with_label("file not found")
                        .with_note(format!("looked for `{}`", full.display()))
                        .with_help("table paths are relative to the .bg file");
                        self.err(d);
                    }
                    Ok(text) => {
                        for (ln, line) in text.lines().enumerate() {
                            let line = line.trim();
                            if line.is_empty() || line.starts_with('#') {
                                continue;
                            }
                            let cols: Vec<&str> = line
                                .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
                                .filter(|c| !c.is_empty())
                                .collect();
                            let nums: Option<Vec<f64>> =
                                cols.iter().map(|c| c.parse::<f64>().ok()).collect();
                            match nums {
                                Some(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => {
                                    pts.push((Expr::Num(v[0]), Expr::Num(v[1]), *span));
                                }
                                _ if pts.is_empty() && ln == 0 => {} // header
                                _ => {
                                    let d = Diagnostic::error(
                                        "E0397",
                                        format!("table file `{path}`, line {}: expected two numbers, found `{line}`", ln + 1),
                                        *span,
                                    )
                                    .with_label("in this file")
                                    .with_help("a table file has two numeric columns x,y (an optional header line first)");
                                    self.err(d);
                                    break;
                                }
                            }
                        }
                        if pts.is_empty() {
                            let d = Diagnostic::error(
                                "E0398",
                                format!("table file `{path}` has no points"),
                                *span,
                            )
                            .with_label("empty table");
                            self.err(d);
                        }
                    }
                }
            }
        }
        if pts.is_empty() && matches!(src, ast::TableSrc::Points(_)) {
            {
                let d = Diagnostic::error(
                    "E0398",
                    format!("table `{}` has no points", name.name),
                    name.span,
                )
                .with_label("empty table")
                .with_help("write points as `[(x1, y1), (x2, y2), ...]`");
                self.err(d);
            }
        }
        if let Some(t) = self.table_pts.get_mut(tid.idx()) {
            *t = pts;
        }
    }

    fn sim(&mut self, s: usize, entries: &'a [(ast::Ident, ast::Expr)], span: Span) {
        if !self.m.sim.eq(&SimSettings::default()) || self.sim_seen.is_some() {
            let mut d =
                Diagnostic::error("E0391", "a second `sim` block", span).with_label("second `sim`");
            if let Some(p) = self.sim_seen {
                d = d.with_secondary(p, "first `sim`");
            }
            self.err(d);
            return;
        }
        self.sim_seen = Some(span);
        const KEYS: [&str; 7] = [
            "t_start", "t_end", "dt_out", "solver", "rtol", "atol", "max_step",
        ];
        let mut seen: HashMap<String, Span> = HashMap::default();
        for (k, v) in entries {
            if !KEYS.contains(&k.name.as_str()) {
                let mut d = Diagnostic::error(
                    "E0390",
                    format!("unknown `sim` setting `{}`", k.name),
                    k.span,
                )
                .with_label("unknown setting");
                d = match did_you_mean(&k.name, KEYS) {
                    Some(x) => d.with_help(format!("did you mean `{x}`?")),
                    None => d.with_help(format!("the settings are {}", KEYS.join(", "))),
                };
                self.err(d);
                continue;
            }
            if let Some(p) = seen.get(k.name.as_str()) {
                let d = Diagnostic::error("E0391", format!("`{}` is set twice", k.name), k.span)
                    .with_label("second value")
                    .with_secondary(*p, "first value");
                self.err(d);
                continue;
            }
            seen.insert(k.name.as_str().to_owned(), k.span);
            if k.name == "solver" {
                match &v.kind {
                    ExprKind::Name(p) if p.parts.len() == 1 => {
                        let name = p.text();
                        if SOLVER_NAMES.contains(&name.as_str()) {
                            self.m.sim.solver = Some(name);
                        } else {
                            let d = Diagnostic::error(
                                "E0392",
                                format!("unknown solver `{name}`"),
                                v.span,
                            )
                            .with_label("unknown solver");
                            let d = match did_you_mean(&name, SOLVER_NAMES) {
                                Some(x) => d.with_help(format!("did you mean `{x}`?")),
                                None => d.with_help(
                                    "the solvers are rodas (stiff, the default), bdf (stiff), \
                                     auto (tsit5 switching to bdf where stiff), \
                                     tsit5, dopri5 and rk4 (explicit)",
                                ),
                            };
                            self.err(d);
                        }
                    }
                    _ => {
                        let d =
                            Diagnostic::error("E0392", "`solver` must be a solver name", v.span)
                                .with_label("not a name")
                                .with_help("e.g. `solver = rodas`");
                        self.err(d);
                    }
                }
                continue;
            }
            let mut cx = Ctx::new(s);
            let (x, _) = self.resolve(v, &mut cx);
            self.const_only(
                &cx,
                "sim setting",
                &k.name,
                "simulation settings are numbers or parameter expressions",
            );
            self.sim_exprs.push((k.name.as_str().to_owned(), x, v.span));
        }
    }

    fn finish_sim(&mut self) {
        let exprs = std::mem::take(&mut self.sim_exprs);
        for (k, x, sp) in exprs {
            let Some(v) = eval(&x, &self.m.params, &self.m.tables) else {
                continue;
            };
            let positive = k != "t_start" && k != "t_end";
            if (positive && v <= 0.0) || !v.is_finite() {
                let d = Diagnostic::error("E0392", format!("`{k}` must be positive, got {v}"), sp)
                    .with_label("must be > 0");
                self.err(d);
                continue;
            }
            let slot = match k.as_str() {
                "t_start" => &mut self.m.sim.t_start,
                "t_end" => &mut self.m.sim.t_end,
                "dt_out" => &mut self.m.sim.dt_out,
                "rtol" => &mut self.m.sim.rtol,
                "atol" => &mut self.m.sim.atol,
                _ => &mut self.m.sim.max_step,
            };
            *slot = Some(v);
        }
        if let (Some(a), Some(b)) = (self.m.sim.t_start, self.m.sim.t_end) {
            if b <= a {
                if let Some(sp) = self.sim_seen {
                    let d = Diagnostic::error(
                        "E0392",
                        format!("`t_end` ({b}) must be after `t_start` ({a})"),
                        sp,
                    )
                    .with_label("in this `sim` block");
                    self.err(d);
                }
            }
        }
    }

    fn finish_tables(&mut self) {
        let pts = std::mem::take(&mut self.table_pts);
        for (ti, tp) in pts.iter().enumerate() {
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            let mut prev_span = None;
            for (x, y, sp) in tp {
                let (Some(xv), Some(yv)) =
                    (eval(x, &self.m.params, &[]), eval(y, &self.m.params, &[]))
                else {
                    continue;
                };
                if let (Some(&last), Some(ps)) = (xs.last(), prev_span) {
                    if xv <= last {
                        let name = self
                            .m
                            .tables
                            .get(ti)
                            .map(|t| t.name.clone())
                            .unwrap_or_default();
                        let d = Diagnostic::error(
                            "E0395",
                            format!("the x values of table `{name}` must increase strictly"),
                            *sp,
                        )
                        .with_label(format!("x = {xv} comes after x = {last}"))
                        .with_secondary(ps, "previous point")
                        .with_help("sort the points by x and remove duplicates");
                        self.err(d);
                        break;
                    }
                }
                xs.push(xv);
                ys.push(yv);
                prev_span = Some(*sp);
            }
            if let Some(t) = self.m.tables.get_mut(ti) {
                t.xs = xs;
                t.ys = ys;
            }
        }
        self.table_pts = pts;
    }

    fn check_states(&mut self) {
        for i in 0..self.m.signals.len() {
            if !matches!(self.ssrc.get(i), Some(SSrc::State { .. })) {
                continue;
            }
            let id = SignalId::from(i);
            match self.ders.remove(&id) {
                Some((x, _)) => {
                    if let Some(Signal {
                        kind: SignalKind::State { der, .. },
                        ..
                    }) = self.m.signals.get_mut(i)
                    {
                        *der = x;
                    }
                }
                None => {
                    let (name, span) = self
                        .m
                        .signals
                        .get(i)
                        .map(|s| (s.name.clone(), s.span))
                        .unwrap_or_default();
                    let short = name.rsplit('.').next().unwrap_or(&name).to_string();
                    let d =
                        Diagnostic::error("E0372", format!("state `{name}` has no equation"), span)
                            .with_label("declared as a state")
                            .with_help(format!("add `der({short}) = ...`, or make it a `signal`"));
                    self.err(d);
                }
            }
        }
    }

    fn check_signal_cycles(&mut self) {
        let n = self.m.signals.len();
        let deps: Vec<Vec<usize>> = self
            .m
            .signals
            .iter()
            .map(|s| {
                let mut v = Vec::new();
                if let SignalKind::Algebraic(e) = &s.kind {
                    e.walk(&mut |x| {
                        if let Expr::Signal(d) = x {
                            v.push(d.idx());
                        }
                    });
                }
                v
            })
            .collect();
        let alg = |i: usize, m: &FlatModel| {
            matches!(
                m.signals.get(i).map(|s| &s.kind),
                Some(SignalKind::Algebraic(_))
            )
        };
        let mut state = vec![0u8; n];
        for start in 0..n {
            if state[start] != 0 || !alg(start, &self.m) {
                continue;
            }
            let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
            state[start] = 1;
            while let Some(&mut (node, ref mut i)) = stack.last_mut() {
                let ds = deps.get(node).map(|v| v.as_slice()).unwrap_or(&[]);
                if *i < ds.len() {
                    let d = ds[*i];
                    *i += 1;
                    if d >= n || !alg(d, &self.m) {
                        continue;
                    }
                    if state[d] == 0 {
                        state[d] = 1;
                        stack.push((d, 0));
                    } else if state[d] == 1 {
                        let pos = stack.iter().position(|s| s.0 == d).unwrap_or(0);
                        let cyc: Vec<usize> = stack[pos..].iter().map(|s| s.0).collect();
                        let mut names: Vec<String> = cyc
                            .iter()
                            .filter_map(|c| self.m.signals.get(*c).map(|s| format!("`{}`", s.name)))
                            .collect();
                        if let Some(f) = names.first().cloned() {
                            names.push(f);
                        }
                        let first = self.m.signals.get(d).map(|s| s.span).unwrap_or_default();
                        let mut dg = Diagnostic::error(
                            "E0380",
                            format!("signals depend on each other in a cycle: {}", names.join(" → ")),
                            first,
                        )
                        .with_label("this signal depends on itself")
                        .with_help("break the loop with a `state` (e.g. a first-order lag) or compute one of them without the others");
                        for c in cyc.iter().skip(1) {
                            if let Some(s) = self.m.signals.get(*c) {
                                dg = dg.with_secondary(s.span, "part of the cycle");
                            }
                        }
                        self.err(dg);
                    }
                } else {
                    state[node] = 2;
                    stack.pop();
                }
            }
        }
    }

    fn finish(mut self) -> Outcome {
        self.resolve_bonds();
        // the parameters' dimensions first: element values made of
        // parameters name the domains of the graph that no port reaches
        for p in 0..self.m.params.len() {
            self.ensure_param(ParamId::from(p));
        }
        self.propagate_domains();
        for s in 0..self.m.signals.len() {
            self.ensure_signal(SignalId::from(s));
        }
        self.elements();
        self.late_statements();
        match recompute(&mut self.m.params, &[]) {
            Ok(()) => {}
            Err(cyc) => {
                let mut names: Vec<String> = cyc
                    .iter()
                    .filter_map(|p| self.m.params.get(p.idx()).map(|x| format!("`{}`", x.name)))
                    .collect();
                if let Some(f) = names.first().cloned() {
                    names.push(f);
                }
                let span = cyc
                    .first()
                    .and_then(|p| self.m.params.get(p.idx()))
                    .map(|p| p.span)
                    .unwrap_or_default();
                let d = Diagnostic::error(
                    "E0321",
                    format!("parameters defined in a cycle: {}", names.join(" → ")),
                    span,
                )
                .with_label("depends on itself");
                self.err(d);
            }
        }
        for p in &self.m.params {
            if !p.value.is_finite() {
                let d = Diagnostic::warning(
                    "W0003",
                    format!(
                        "parameter `{}` is not a finite number ({})",
                        p.name, p.value
                    ),
                    p.span,
                )
                .with_label("evaluates to a non-finite value");
                self.diags.push(d);
            }
        }
        self.finish_tables();
        self.finish_sim();
        self.check_states();
        self.check_signal_cycles();
        let lib = self.standalone;
        self.check_two_ports(lib);
        // Dedupe (inlined functions may repeat the same problem).
        let mut seen = HashSet::default();
        let diags: Vec<Diagnostic> = std::mem::take(&mut self.diags)
            .into_iter()
            .filter(|d| seen.insert((d.code, d.message.clone(), d.span, d.label.clone())))
            .collect();
        Outcome {
            model: self.m,
            diags,
            instances: self.inst_count,
        }
    }
}

fn is_reserved_fn(n: &str) -> bool {
    matches!(n, "e" | "f" | "q" | "p" | "der" | "table") || Builtin::from_name(n).is_some()
}

fn reserved_fn(name: &ast::Ident) -> Diagnostic {
    Diagnostic::error("E0204", format!("`{}` cannot be a function name", name.name), name.span)
        .with_label("reserved")
        .with_help("`e`, `f`, `q`, `p` are sensors, `der` and `table` are built in, and so are the built-in functions; choose another name")
}

/// "a C", "an R", ...
fn article(k: NodeKind) -> String {
    let an = matches!(
        k,
        NodeKind::R
            | NodeKind::I
            | NodeKind::MR
            | NodeKind::MSe
            | NodeKind::MSf
            | NodeKind::MTF
            | NodeKind::MGY
            | NodeKind::Se
            | NodeKind::Sf
    );
    format!("{} {k}", if an { "an" } else { "a" })
}

fn has_literal_factor(e: &Expr) -> bool {
    let mut r = false;
    e.walk(&mut |x| {
        if let Expr::Bin(BinOp::Mul | BinOp::Div, a, b) = x {
            let lit = |y: &Expr| matches!(y, Expr::Num(v) if *v != 1.0 && *v != -1.0);
            r |= lit(a) || lit(b);
        }
    });
    r
}

fn builtin_signature(b: Builtin) -> String {
    let sig = match b {
        Builtin::Abs => "abs(x)",
        Builtin::Sign => "sign(x)",
        Builtin::Min => "min(a, b)",
        Builtin::Max => "max(a, b)",
        Builtin::Clamp => "clamp(x, lo, hi)",
        Builtin::Sat => "sat(x, limit)",
        Builtin::Deadzone => "deadzone(x, width)",
        Builtin::Tanh => "tanh(x)",
        Builtin::Sqrt => "sqrt(x)",
        Builtin::Exp => "exp(x)",
        Builtin::Ln => "ln(x)",
        Builtin::Sin => "sin(x)",
        Builtin::Cos => "cos(x)",
        Builtin::Tan => "tan(x)",
        Builtin::Atan => "atan(x)",
        Builtin::Atan2 => "atan2(y, x)",
        Builtin::Pow => "pow(x, y)",
        Builtin::Step => "step(t0, height)",
        Builtin::Ramp => "ramp(t0, slope)",
        Builtin::Pulse => "pulse(t0, width, height)",
    };
    format!("it is called as `{sig}`")
}
