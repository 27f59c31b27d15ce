//! Elaboration: components, instances, flattening, name resolution, units
//! and checks, from the ASTs of the loaded files to a [`FlatModel`].

mod calls;
mod declarations;
mod dimensions;
mod domains;
mod elements;
mod finish;
mod instances;
mod params;
mod ports;
mod resolve;
mod scope;
mod statements;

use crate::ast::{self, ExprKind, LawItem, StmtKind, UnOp};
use crate::diag::{codes, Code, Diagnostic};
use crate::ir::*;
use crate::load::{normalize, LoadedFile};
use crate::names::did_you_mean;
use crate::units::{self, dim, parse_unit};
use rustc_hash::{FxHashMap, FxHashSet};

use crate::params::{eval, recompute};
use calls::{is_reserved_fn, reserved_fn};
use domains::{domain_dims, kind_dim, parse_domain, var_dim};
use params::{literal_only, numbers_and_time_only};
use scope::{join, Names};

/// Maximum depth of component instances inside each other.
pub const MAX_INSTANCE_DEPTH: usize = 32;
/// Maximum depth of user function calls inside each other.
pub const MAX_CALL_DEPTH: usize = 64;

/// A dimension, or `None` where it is not known (yet): an unknown
/// dimension agrees with any other.
type MaybeDim = Option<Dim>;

/// What a name in a scope stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Entity {
    Param(ParamId),
    Signal(SignalId),
    Node(NodeId),
    Instance(usize),
    Table(TableId),
    Port(usize),
}

/// A `port` statement of a component, resolved to its node on first use.
struct PortDecl<'a> {
    name: String,
    domain: Option<Domain>,
    target: &'a ast::Path,
    span: Span,
    resolved: Option<Option<NodeId>>,
}

/// A user function, inlined at each call.
#[derive(Clone, Copy)]
struct FnDef<'a> {
    name: &'a ast::Ident,
    params: &'a [ast::Ident],
    body: &'a ast::Expr,
    /// Scope whose parameters the body sees (None: no parameters).
    scope: Option<usize>,
}

/// The top level or one component instance: its names, ports and functions.
struct Scope<'a> {
    path: String,
    comp_name: String,
    /// Names borrow the AST's identifiers (no allocation per declaration).
    names: Names<'a>,
    ports: Vec<PortDecl<'a>>,
    fns: FxHashMap<String, FnDef<'a>>,
    stmts: &'a [ast::Stmt],
    is_top: bool,
    /// The ends of this scope's bond statements, in order, that were already
    /// declared nodes of this scope when the bond statement was reached
    /// (`NO_NODE` for the others): looked up while the scope's table entry is
    /// still in cache, and not again by [`Elab::resolve_bonds`].
    early: Vec<u32>,
}

impl<'a> Scope<'a> {
    /// A scope with nothing declared yet: the model's top level
    /// (`is_top`) or a component's body (an instance's or a library check's).
    fn new(path: String, comp_name: String, stmts: &'a [ast::Stmt], is_top: bool) -> Self {
        Scope {
            path,
            comp_name,
            names: Names::default(),
            ports: Vec::new(),
            fns: FxHashMap::default(),
            stmts,
            is_top,
            early: Vec::new(),
        }
    }
}

/// An end of a bond left to [`Elab::resolve_bonds`] (see `Scope::early`).
const NO_NODE: u32 = u32::MAX;

/// Where a parameter's value comes from: its declaration, or an instance's
/// override (with the declared unit it is checked against).
#[derive(Clone, Copy)]
enum ParamSource<'a> {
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

/// Where a signal's definition comes from: an expression, a state's initial
/// value, or an input (bound by the instance, or free in a library check).
#[derive(Clone, Copy)]
enum SignalSource<'a> {
    Algebraic {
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

impl<'a> SignalSource<'a> {
    /// A signal (or a component's output) defined by an expression in `scope`.
    fn algebraic(scope: usize, expr: &'a ast::Expr, unit: &'a Option<Box<ast::Unit>>) -> Self {
        SignalSource::Algebraic {
            scope,
            expr,
            unit: unit.as_deref(),
        }
    }
}

/// Progress of the lazy resolution of one parameter or signal (`Busy`
/// while resolving: meeting it again is a cycle).
#[derive(Clone, Copy, PartialEq)]
enum EvalState {
    Todo,
    Busy,
    Done,
}

/// An element statement, kept for [`Elab::elements`] once every name is declared.
struct ElementSource<'a> {
    node: NodeId,
    scope: usize,
    kind: NodeKind,
    name: &'a ast::Ident,
    value: Option<&'a ast::Expr>,
    unit: Option<&'a ast::Unit>,
    law: &'a [LawItem],
}

/// What an expression is resolved in: its scope, the element whose law it
/// is, a user function's arguments, and the first dynamic part seen.
struct ResolveCtx<'c> {
    scope: usize,
    law: Option<(NodeId, NodeKind)>,
    args: Option<&'c FxHashMap<String, (Expr, MaybeDim)>>,
    in_fn: Option<&'c str>,
    fn_stack: Vec<String>,
    dynamic: Option<Span>,
    depth: usize,
}

impl ResolveCtx<'_> {
    fn new(scope: usize) -> Self {
        ResolveCtx {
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

/// The elaboration context: the loaded files, every scope, the model being
/// built and the sources of its parameters, signals and elements.
pub(crate) struct Elab<'a> {
    files: &'a [LoadedFile],
    components: FxHashMap<String, (usize, &'a ast::Component)>,
    global_fns: FxHashMap<String, FnDef<'a>>,
    pub model: FlatModel,
    pub diags: Vec<Diagnostic>,
    scopes: Vec<Scope<'a>>,
    param_sources: Vec<ParamSource<'a>>,
    param_state: Vec<EvalState>,
    param_dims: Vec<MaybeDim>,
    signal_sources: Vec<SignalSource<'a>>,
    signal_state: Vec<EvalState>,
    signal_dims: Vec<MaybeDim>,
    elems: Vec<ElementSource<'a>>,
    node_domains: Vec<Option<Domain>>,
    /// Where each node's domain comes from: an index into `domain_origins`
    /// (`u32::MAX`: no domain), for the diagnostics that check against it.
    domain_from: Vec<u32>,
    /// The ports and element values that set domains: span and words.
    domain_origins: Vec<(Span, String)>,
    port_nodes: FxHashSet<NodeId>,
    ders: FxHashMap<SignalId, (Expr, Span)>,
    table_points: Vec<Vec<(Expr, Expr, Span)>>,
    lazy_depth: usize,
    standalone: bool,
    inst_count: usize,
    sim_seen: Option<Span>,
    sim_exprs: Vec<(String, Expr, Span)>,
    /// Names whose declaration failed (e.g. an instance of an unknown
    /// component): references to them are not reported again.
    poisoned: FxHashSet<(usize, String)>,
    /// Nodes whose bond count is not checked because one of their bonds
    /// failed to resolve.
    excused: FxHashSet<NodeId>,
}

/// The result of elaboration: the flat model, the diagnostics, and the
/// number of component instances.
pub(crate) struct Outcome {
    pub model: FlatModel,
    pub diags: Vec<Diagnostic>,
    pub instances: usize,
}

impl<'a> Elab<'a> {
    pub(crate) fn new(files: &'a [LoadedFile], standalone: bool) -> Self {
        let mut e = Elab {
            files,
            components: FxHashMap::default(),
            global_fns: FxHashMap::default(),
            model: FlatModel::default(),
            diags: Vec::new(),
            scopes: Vec::new(),
            param_sources: Vec::new(),
            param_state: Vec::new(),
            param_dims: Vec::new(),
            signal_sources: Vec::new(),
            signal_state: Vec::new(),
            signal_dims: Vec::new(),
            elems: Vec::new(),
            node_domains: Vec::new(),
            domain_from: Vec::new(),
            domain_origins: Vec::new(),
            port_nodes: FxHashSet::default(),
            ders: FxHashMap::default(),
            table_points: Vec::new(),
            lazy_depth: 0,
            standalone,
            inst_count: 0,
            sim_seen: None,
            sim_exprs: Vec::new(),
            poisoned: FxHashSet::default(),
            excused: FxHashSet::default(),
        };
        e.collect_globals();
        e
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// Elaborate the top level of the root file.
    pub(crate) fn run_model(mut self) -> Outcome {
        let files = self.files;
        let stmts: &'a [ast::Stmt] = files.first().map(|f| f.ast.stmts.as_slice()).unwrap_or(&[]);
        self.scopes
            .push(Scope::new(String::new(), String::new(), stmts, true));
        let mut stack = Vec::new();
        self.declare_body(0, stmts, &mut stack);
        self.finish()
    }

    /// Elaborate one component on its own (library check): its inputs are free.
    pub(crate) fn run_component(mut self, c: &'a ast::Component) -> Outcome {
        let comp_name = c.name.name.as_str().to_owned();
        self.scopes
            .push(Scope::new(String::new(), comp_name, &c.body, false));
        let mut stack = vec![c.name.name.as_str().to_owned()];
        self.declare_body(0, &c.body, &mut stack);
        self.finish()
    }
}
