//! The flat model IR: what elaboration hands on to the rest of the compiler.
//!
//! A [`FlatModel`] is one bond graph with every component instance expanded
//! (dotted names such as `valve_T.PA`), every user function inlined, every
//! parameter resolved to an SI value, and every name resolved to an index.
//! Items live in arenas (`Vec`s) addressed by typed indices; each item keeps
//! the [`Span`] of the source text it came from, so later stages can point
//! their diagnostics at the DSL.
//!
//! Invariants (checked by elaboration, relied on downstream):
//! - every index in the model is valid for its arena;
//! - a [`Law`] is consistent with its node's kind (the shapes are listed on [`Law`]);
//! - expressions contain no user function calls and no unresolved names;
//! - `Expr::NodeVar(n, _)` inside the law of node `n` is that element's own
//!   port variable; elsewhere it is a sensor reading of node `n`
//!   (effort of a 0-junction, flow of a 1-junction, any variable of a
//!   one-port element); sensors of two-port elements are rejected up front.
//! - parameter values are in SI units.

use std::fmt;

/// Index of a source file in a [`SourceMap`].
pub type FileId = u32;

/// A byte range in one source file. Byte offsets throughout (pest gives bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct Span {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

impl Span {
    pub fn new(file: FileId, start: usize, end: usize) -> Self {
        Span {
            file,
            start: start as u32,
            end: end as u32,
        }
    }
    /// The smallest span covering both (same file assumed).
    pub fn to(self, other: Span) -> Span {
        Span {
            file: self.file,
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

macro_rules! index_type {
    ($($(#[$m:meta])* $name:ident),*) => {$(
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub u32);
        impl $name {
            pub fn idx(self) -> usize { self.0 as usize }
        }
        impl From<usize> for $name {
            fn from(i: usize) -> Self { $name(i as u32) }
        }
    )*};
}

index_type!(
    /// Index into [`FlatModel::nodes`].
    NodeId,
    /// Index into [`FlatModel::bonds`].
    BondId,
    /// Index into [`FlatModel::params`].
    ParamId,
    /// Index into [`FlatModel::signals`].
    SignalId,
    /// Index into [`FlatModel::tables`].
    TableId
);

/// The kind of a bond-graph node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodeKind {
    Se,
    Sf,
    MSe,
    MSf,
    C,
    I,
    R,
    MR,
    TF,
    MTF,
    GY,
    MGY,
    /// 0-junction: common effort, flows sum to zero.
    Zero,
    /// 1-junction: common flow, efforts sum to zero.
    One,
}

impl NodeKind {
    pub fn keyword(self) -> &'static str {
        match self {
            NodeKind::Se => "Se",
            NodeKind::Sf => "Sf",
            NodeKind::MSe => "MSe",
            NodeKind::MSf => "MSf",
            NodeKind::C => "C",
            NodeKind::I => "I",
            NodeKind::R => "R",
            NodeKind::MR => "MR",
            NodeKind::TF => "TF",
            NodeKind::MTF => "MTF",
            NodeKind::GY => "GY",
            NodeKind::MGY => "MGY",
            NodeKind::Zero => "0",
            NodeKind::One => "1",
        }
    }
    pub fn is_junction(self) -> bool {
        matches!(self, NodeKind::Zero | NodeKind::One)
    }
    pub fn is_two_port(self) -> bool {
        matches!(
            self,
            NodeKind::TF | NodeKind::MTF | NodeKind::GY | NodeKind::MGY
        )
    }
    pub fn is_storage(self) -> bool {
        matches!(self, NodeKind::C | NodeKind::I)
    }
    pub fn is_source(self) -> bool {
        matches!(
            self,
            NodeKind::Se | NodeKind::Sf | NodeKind::MSe | NodeKind::MSf
        )
    }
    pub fn is_effort_source(self) -> bool {
        matches!(self, NodeKind::Se | NodeKind::MSe)
    }
    pub fn is_flow_source(self) -> bool {
        matches!(self, NodeKind::Sf | NodeKind::MSf)
    }
    pub fn is_resistor(self) -> bool {
        matches!(self, NodeKind::R | NodeKind::MR)
    }
    pub fn is_transformer(self) -> bool {
        matches!(self, NodeKind::TF | NodeKind::MTF)
    }
    pub fn is_gyrator(self) -> bool {
        matches!(self, NodeKind::GY | NodeKind::MGY)
    }
    /// Number of bonds the node must have: `Some(n)` exactly, `None` any (junctions).
    pub fn bond_count(self) -> Option<usize> {
        if self.is_junction() {
            None
        } else if self.is_two_port() {
            Some(2)
        } else {
            Some(1)
        }
    }
}

impl fmt::Display for NodeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.keyword())
    }
}

/// A power variable of a port: effort `e`, flow `f`, displacement `q` (∫f dt)
/// or momentum `p` (∫e dt).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PortVar {
    E,
    F,
    Q,
    P,
}

impl PortVar {
    pub fn letter(self) -> &'static str {
        match self {
            PortVar::E => "e",
            PortVar::F => "f",
            PortVar::Q => "q",
            PortVar::P => "p",
        }
    }
}

/// A constitutive law.
///
/// Shapes allowed per kind (elaboration guarantees these):
/// - junctions: `None`;
/// - `Se`, `MSe`: `Param(effort)`; `Sf`, `MSf`: `Param(flow)`;
/// - `C`: `Param(compliance)` (e = q / C) or `Explicit { E, expr(q) }` or `Explicit { Q, expr(e) }`;
/// - `I`: `Param(inertance)` (f = p / I) or `Explicit { F, expr(p) }` or `Explicit { P, expr(f) }`;
/// - `R`, `MR`: `Param(resistance)` (e = R f) or `Explicit { E, expr(f) }` or `Explicit { F, expr(e) }`;
/// - `TF`, `MTF`: `Param(r)` with e_out = r · e_in and f_in = r · f_out, where
///   "in" is the bond whose power goes *into* the TF (`b.to == tf`) and "out"
///   the bond leaving it (`b.from == tf`); elaboration guarantees exactly one of each;
/// - `GY`, `MGY`: `Param(r)` with e_in = r · f_out and e_out = r · f_in (same bonds).
///
/// "Modulated" kinds may reference signals, states and time in their
/// expressions; plain kinds only parameters and numbers (elaboration checks).
#[derive(Clone, Debug, PartialEq)]
pub enum Law {
    None,
    Param(Expr),
    Explicit { var: PortVar, expr: Expr },
}

/// Physical domain of a port or bond, for unit checks and port typing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Domain {
    Hydraulic,
    Translational,
    Rotational,
    Electrical,
    Signal,
}

impl Domain {
    pub fn name(self) -> &'static str {
        match self {
            Domain::Hydraulic => "hydraulic",
            Domain::Translational => "translational",
            Domain::Rotational => "rotational",
            Domain::Electrical => "electrical",
            Domain::Signal => "signal",
        }
    }
}

/// A physical dimension: exponents of the SI base units
/// (m, kg, s, A, K, mol, cd), each stored as a multiple of 1/12 so that
/// square and fourth roots stay exact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Dim(pub [i32; 7]);

impl Dim {
    pub const ONE: Dim = Dim([0; 7]);
    pub const DENOM: i32 = 12;
}

/// Where a node's name lies in [`FlatModel::node_names`]: the full dotted
/// name is `node_names[start..end]`, its instance path the first `inst`
/// bytes of it (the names of all nodes share one buffer: no allocation per
/// node).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct NameRef {
    pub start: u32,
    pub end: u32,
    /// Length of the instance path (0 at the top level).
    pub inst: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Full dotted name, e.g. `valve_T.PA`, and the instance path of the
    /// component it came from (`""` for the top level), e.g. `valve_T` or
    /// `sim.valve_T`: read them with [`FlatModel::node_name`] and
    /// [`FlatModel::node_instance`].
    pub name: NameRef,
    pub kind: NodeKind,
    pub domain: Option<Domain>,
    pub law: Law,
    /// Initial value of a storage element, given either for its energy
    /// variable (`init q = ..` / `init p = ..`) or its co-energy variable
    /// (`init e = ..` for a C, `init f = ..` for an I); `None` means q = 0 / p = 0.
    /// Boxed: rare, and the node array is read by every pass.
    pub init: Option<Box<(PortVar, Expr)>>,
    /// Doc comment (`///`) on the declaration.
    pub doc: Option<Box<str>>,
    pub span: Span,
}

/// Where a causal stroke sits on a bond: the element at that end receives
/// effort as its input (and gives back flow).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stroke {
    AtFrom,
    AtTo,
}

/// A bond; power flows positively from `from` to `to` (the half-arrow points at `to`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bond {
    pub from: NodeId,
    pub to: NodeId,
    /// Causal stroke forced by the user (`|->` or `->|`), if any.
    pub forced: Option<Stroke>,
    pub domain: Option<Domain>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Full dotted name, e.g. `valve_T.C_d`; top-level params are bare.
    pub name: String,
    /// Value in SI units.
    pub value: f64,
    pub dim: Dim,
    /// The unit as written, for display (e.g. `Pa`, `m^3`); empty when dimensionless.
    pub unit: String,
    /// For a derived parameter, its definition over other parameters;
    /// `--set` of a base parameter re-evaluates derived ones.
    pub expr: Option<Expr>,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SignalKind {
    /// `signal u = expr`: a function of time, parameters, states and other signals.
    Algebraic(Expr),
    /// `der(x) = expr` with `x(0) = init`.
    State { der: Expr, init: Expr },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    pub name: String,
    pub kind: SignalKind,
    pub dim: Option<Dim>,
    pub doc: Option<String>,
    pub span: Span,
}

/// A piecewise-linear table, x strictly increasing (checked), held constant
/// beyond its ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// Column name in the results.
    pub name: String,
    pub expr: Expr,
    pub span: Span,
}

/// The solver names `solver = NAME` in a `sim` block accepts (`rodas4` is
/// `rodas` by its full name); `bgc run --solver` takes the same.
pub const SOLVER_NAMES: [&str; 7] = ["rodas", "rodas4", "bdf", "auto", "tsit5", "dopri5", "rk4"];

/// Simulation defaults written in the file; the CLI may override each.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SimSettings {
    pub t_start: Option<f64>,
    pub t_end: Option<f64>,
    pub dt_out: Option<f64>,
    pub solver: Option<String>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub max_step: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

pub use crate::builtins::Builtin;

/// A resolved expression (a tree; the code generator turns it into a DAG).
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Num(f64),
    Param(ParamId),
    Signal(SignalId),
    Time,
    /// A port variable of a node (see module invariants).
    NodeVar(NodeId, PortVar),
    Neg(Box<Expr>),
    Not(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    Call(Builtin, Vec<Expr>),
    /// `if c then a else b` (c is a comparison or boolean; true is non-zero).
    If(Box<Expr>, Box<Expr>, Box<Expr>),
    /// Piecewise-linear interpolation of a table at the argument.
    Table(TableId, Box<Expr>),
}

impl Expr {
    pub fn num(v: f64) -> Expr {
        Expr::Num(v)
    }
    pub fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
        Expr::Bin(op, Box::new(a), Box::new(b))
    }
    /// Visit every sub-expression, pre-order.
    pub fn walk(&self, f: &mut dyn FnMut(&Expr)) {
        f(self);
        match self {
            Expr::Num(_) | Expr::Param(_) | Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) => {}
            Expr::Neg(a) | Expr::Not(a) | Expr::Table(_, a) => a.walk(f),
            Expr::Bin(_, a, b) => {
                a.walk(f);
                b.walk(f);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| a.walk(f)),
            Expr::If(c, a, b) => {
                c.walk(f);
                a.walk(f);
                b.walk(f);
            }
        }
    }
}

/// One source file of the model (the root and every import).
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFile {
    pub path: std::path::PathBuf,
    pub text: String,
}

/// All files of a model, indexed by [`FileId`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SourceMap {
    pub files: Vec<SourceFile>,
}

impl SourceMap {
    pub fn add(&mut self, path: std::path::PathBuf, text: String) -> FileId {
        self.files.push(SourceFile { path, text });
        (self.files.len() - 1) as FileId
    }
    pub fn get(&self, id: FileId) -> &SourceFile {
        &self.files[id as usize]
    }
    /// 1-based (line, column) of a byte offset; column counts characters.
    pub fn line_col(&self, file: FileId, offset: u32) -> (usize, usize) {
        let text = &self.get(file).text;
        let offset = (offset as usize).min(text.len());
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before
            .rfind('\n')
            .map_or(before.chars().count(), |i| before[i + 1..].chars().count())
            + 1;
        (line, col)
    }
}

/// A whole elaborated model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FlatModel {
    /// Model name (from `model NAME { ... }`, else the file stem).
    pub name: String,
    pub params: Vec<Param>,
    pub nodes: Vec<Node>,
    /// The names of all nodes, one after the other (see [`NameRef`]).
    pub node_names: String,
    pub bonds: Vec<Bond>,
    pub signals: Vec<Signal>,
    pub tables: Vec<Table>,
    pub outputs: Vec<Output>,
    pub sim: SimSettings,
    pub sources: SourceMap,
    /// The files read besides the sources: table files (a command must not
    /// write over them).
    pub data_files: Vec<std::path::PathBuf>,
}

impl FlatModel {
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.idx()]
    }
    pub fn bond(&self, id: BondId) -> &Bond {
        &self.bonds[id.idx()]
    }
    pub fn param(&self, id: ParamId) -> &Param {
        &self.params[id.idx()]
    }
    pub fn signal(&self, id: SignalId) -> &Signal {
        &self.signals[id.idx()]
    }
    /// Full dotted name of a node.
    #[inline]
    pub fn node_name(&self, id: NodeId) -> &str {
        self.name(self.nodes[id.idx()].name)
    }
    /// Instance path of a node (`""` at the top level).
    #[inline]
    pub fn node_instance(&self, id: NodeId) -> &str {
        self.instance(self.nodes[id.idx()].name)
    }
    /// The full name a [`NameRef`] points at.
    #[inline]
    pub fn name(&self, r: NameRef) -> &str {
        &self.node_names[r.start as usize..r.end as usize]
    }
    /// The instance path of a [`NameRef`].
    #[inline]
    pub fn instance(&self, r: NameRef) -> &str {
        &self.node_names[r.start as usize..(r.start + r.inst) as usize]
    }
    /// Store a node name, `instance.local` (or `local` when the instance is
    /// empty), in [`FlatModel::node_names`].
    pub fn push_node_name(&mut self, instance: &str, local: &str) -> NameRef {
        let start = self.node_names.len() as u32;
        if !instance.is_empty() {
            self.node_names.push_str(instance);
            self.node_names.push('.');
        }
        self.node_names.push_str(local);
        NameRef {
            start,
            end: self.node_names.len() as u32,
            inst: instance.len() as u32,
        }
    }
    pub fn find_node(&self, name: &str) -> Option<NodeId> {
        self.nodes
            .iter()
            .position(|n| self.name(n.name) == name)
            .map(NodeId::from)
    }
    pub fn find_param(&self, name: &str) -> Option<ParamId> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .map(ParamId::from)
    }
    pub fn find_signal(&self, name: &str) -> Option<SignalId> {
        self.signals
            .iter()
            .position(|s| s.name == name)
            .map(SignalId::from)
    }
    /// Bonds attached to a node, in declaration order.
    pub fn bonds_of(&self, n: NodeId) -> impl Iterator<Item = BondId> + '_ {
        self.bonds
            .iter()
            .enumerate()
            .filter(move |(_, b)| b.from == n || b.to == n)
            .map(|(i, _)| BondId::from(i))
    }
}
