//! The equation system: what derivation hands to emission and evaluation.
//!
//! All expressions live in one [`Arena`]; symbols are states
//! (`Sym::State(i)` ↔ `states[i]`), base parameters (`Sym::Param(i)` ↔
//! `params[i]`, derived parameters are inlined), time, and the unknowns of
//! the [`NewtonBlock`]s and [`CoupledBlock`]s (solved in the order of
//! [`EquationSystem::blocks`] at each evaluation, each depending only on
//! earlier ones). Everything else is explicit: derivative causality and
//! linear algebraic loops have been eliminated symbolically.

use crate::expr::{Arena, ExprId};
use bg_lang::ir::{NodeId, SignalId, Span};

/// What a state is the integral of.
#[derive(Clone, Debug, PartialEq)]
pub enum StateKind {
    /// Displacement q of a C in integral causality.
    Displacement(NodeId),
    /// Momentum p of an I in integral causality.
    Momentum(NodeId),
    /// A signal state (`state x` / `der(x) = ...`).
    Signal(SignalId),
    /// ∫ f dt (`q(n)`) or ∫ e dt (`p(n)`) of a node, added for a sensor.
    SensorIntegral(NodeId, bg_lang::ir::PortVar),
}

/// One state of the system, in state order.
#[derive(Clone, Debug)]
pub struct StateInfo {
    /// Name used in results and generated code docs, e.g. `rig.act.c1.q`.
    pub name: String,
    /// What the state integrates.
    pub kind: StateKind,
    /// Initial value, an expression over parameters only.
    pub init: ExprId,
    /// Where the state's element or signal is declared.
    pub span: Span,
}

/// One parameter (base or derived), indexed like `Sym::Param`.
#[derive(Clone, Debug)]
pub struct ParamInfo {
    /// Dotted name, e.g. `rig.act.m`.
    pub name: String,
    /// Default value (SI): the model's parameter table at derivation (the
    /// file's value after any `--set`).
    pub value: f64,
    /// Unit as written in the model (empty when none).
    pub unit: String,
    /// Doc comment from the model file.
    pub doc: Option<String>,
    /// Derived parameters are inlined into expressions as functions of base
    /// parameters; they are kept here for display only.
    pub derived: bool,
    /// Where the parameter is declared.
    pub span: Span,
}

/// One scalar unknown solved by Newton's method at each evaluation.
#[derive(Clone, Debug)]
pub struct NewtonBlock {
    /// The unknown's symbol index: `Sym::Unknown(unknown)`.
    pub unknown: u32,
    /// Residual R(z) = 0 (depends on states, params, time, earlier unknowns and z).
    pub residual: ExprId,
    /// ∂R/∂z.
    pub dresidual: ExprId,
    /// Starting guess (an expression not depending on z).
    pub guess: ExprId,
    /// What is solved for, e.g. `effort of bond rig.n1 -> rig.j1`.
    pub name: String,
    /// Where the loop's unknown arises.
    pub span: Span,
}

/// Unknowns that depend on each other (a strongly connected component of
/// the graph "residual k reads unknown j"), solved together at each
/// evaluation by Newton's method with a dense LU of ∂R/∂z.
#[derive(Clone, Debug)]
pub struct CoupledBlock {
    /// The unknowns' symbol indices (`Sym::Unknown`), m ≥ 2 of them.
    pub unknowns: Vec<u32>,
    /// Residuals R_i(z) = 0, one per unknown (depending on states, params,
    /// time, unknowns of earlier blocks and these unknowns).
    pub residuals: Vec<ExprId>,
    /// ∂R_i/∂z_j, row-major m × m.
    pub jacobian: Vec<ExprId>,
    /// Starting guesses (expressions not depending on these unknowns).
    pub guesses: Vec<ExprId>,
    /// What each unknown is, e.g. `effort of bond rig.n1 -> rig.j1`.
    pub names: Vec<String>,
    /// Where each unknown arises.
    pub spans: Vec<Span>,
    /// Solved after the scalar blocks `newton[..before]` and before
    /// `newton[before..]` (and after the coupled blocks listed before it).
    pub before: usize,
}

/// One entry of the solution order of the algebraic loops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockRef {
    /// `newton[i]`.
    Scalar(usize),
    /// `coupled[i]`.
    Coupled(usize),
}

/// The solution order of `scalar` scalar blocks and coupled blocks solved
/// before the scalar blocks `before[c]` (non-decreasing).
pub fn block_order(scalar: usize, before: &[usize]) -> Vec<BlockRef> {
    let mut out = Vec::with_capacity(scalar + before.len());
    let mut c = 0;
    for i in 0..=scalar {
        while c < before.len() && before[c] <= i {
            out.push(BlockRef::Coupled(c));
            c += 1;
        }
        if i < scalar {
            out.push(BlockRef::Scalar(i));
        }
    }
    out
}

/// A named intermediate quantity, for readable printing.
#[derive(Clone, Debug)]
pub struct Named {
    /// Display name, e.g. `e[a -> b]` or an output's name.
    pub name: String,
    /// The quantity's expression.
    pub expr: ExprId,
    /// Where it is declared or arises.
    pub span: Span,
}

/// The named intermediates of an [`EquationSystem`] (bond efforts and flows,
/// signals), in causal order. The names are kept in one buffer: a large
/// model has a million bond variables, and a `String` each was a heap
/// allocation (and a free) per bond variable.
#[derive(Clone, Debug, Default)]
pub struct NamedList {
    text: String,
    items: Vec<NamedItem>,
}

#[derive(Clone, Copy, Debug)]
struct NamedItem {
    /// The name is `text[start..end]`.
    start: usize,
    end: usize,
    expr: ExprId,
    span: Span,
}

/// One entry of a [`NamedList`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NamedRef<'a> {
    /// Display name.
    pub name: &'a str,
    /// The quantity's expression.
    pub expr: ExprId,
    /// Where it is declared or arises.
    pub span: Span,
}

impl NamedList {
    /// An empty list.
    pub fn new() -> NamedList {
        NamedList::default()
    }
    /// An empty list with room for `items` entries whose names take
    /// `text` bytes in all.
    pub fn with_capacity(items: usize, text: usize) -> NamedList {
        NamedList {
            text: String::with_capacity(text),
            items: Vec::with_capacity(items),
        }
    }
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.items.len()
    }
    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    /// Append an entry.
    pub fn push(&mut self, name: &str, expr: ExprId, span: Span) {
        self.push_with(expr, span, |s| s.push_str(name));
    }
    /// Append an entry whose name `write` appends to the buffer.
    pub fn push_with(&mut self, expr: ExprId, span: Span, write: impl FnOnce(&mut String)) {
        let start = self.text.len();
        write(&mut self.text);
        let end = self.text.len();
        self.items.push(NamedItem {
            start,
            end,
            expr,
            span,
        });
    }
    /// Entry `i`, if any.
    pub fn get(&self, i: usize) -> Option<NamedRef<'_>> {
        self.items.get(i).map(|it| self.entry(it))
    }
    fn entry(&self, it: &NamedItem) -> NamedRef<'_> {
        NamedRef {
            name: self.text.get(it.start..it.end).unwrap_or_default(),
            expr: it.expr,
            span: it.span,
        }
    }
    /// The entries in order.
    pub fn iter(&self) -> impl Iterator<Item = NamedRef<'_>> + '_ {
        self.items.iter().map(|it| self.entry(it))
    }
    /// The expressions, to rewrite them in place.
    pub fn exprs_mut(&mut self) -> impl Iterator<Item = &mut ExprId> + '_ {
        self.items.iter_mut().map(|it| &mut it.expr)
    }
}

impl From<Vec<Named>> for NamedList {
    fn from(v: Vec<Named>) -> NamedList {
        let mut l = NamedList::new();
        for n in v {
            l.push(&n.name, n.expr, n.span);
        }
        l
    }
}

/// Energy bookkeeping of a model, as expressions over states and parameters.
#[derive(Clone, Debug)]
pub struct EnergyExprs {
    /// Energy stored in C and I elements with linear laws (J).
    pub stored: ExprId,
    /// Power delivered by the sources (W).
    pub supplied: ExprId,
    /// Power dissipated in R elements (W).
    pub dissipated: ExprId,
    /// False when some storage law is nonlinear (its energy is then not counted).
    pub complete: bool,
}

/// Derivative causality resolved at compile time, for reports.
#[derive(Clone, Debug)]
pub struct DerivativeInfo {
    /// The storage elements in derivative causality.
    pub elements: Vec<NodeId>,
    /// Their names, e.g. `rig.nozzle.mass_x`.
    pub element_names: Vec<String>,
    /// Names of the states whose derivatives were coupled through them (the
    /// size of the solved "mass matrix").
    pub coupled_states: Vec<String>,
    /// The coupling matrix M (row-major, `coupled_states.len()`²) and right side b,
    /// with M · dx_U/dt = b.
    pub matrix: Vec<ExprId>,
    /// The right side b, one entry per coupled state.
    pub rhs: Vec<ExprId>,
    /// Solved in closed form (up to 3 coupled derivatives); else the last
    /// of `EquationSystem::coupled` solves M · W = b for them at each
    /// evaluation.
    pub symbolic: bool,
}

/// An explicit ODE system dx/dt = f(t, x) over one expression DAG, with its
/// algebraic loops, Jacobian, outputs and energy; see the module docs.
#[derive(Clone, Debug)]
pub struct EquationSystem {
    /// Model name.
    pub name: String,
    /// Every expression of the system.
    pub arena: Arena,
    /// The states, indexed like `Sym::State`.
    pub states: Vec<StateInfo>,
    /// The parameters, indexed like `Sym::Param`.
    pub params: Vec<ParamInfo>,
    /// Scalar algebraic loops, in solution order.
    pub newton: Vec<NewtonBlock>,
    /// Coupled algebraic loops (their place in the order: `before`).
    pub coupled: Vec<CoupledBlock>,
    /// dx_i/dt, one per state.
    pub derivs: Vec<ExprId>,
    /// Declared outputs (results columns).
    pub outputs: Vec<Named>,
    /// Named intermediates (bond efforts and flows, signals), in causal order.
    pub named: NamedList,
    /// Analytic Jacobian, sparse: (row, col, ∂f_row/∂x_col); `None` if not
    /// available (then the runtime uses finite differences).
    pub jacobian: Option<Vec<(usize, usize, ExprId)>>,
    /// Where `jacobian` is `None` (a coupled block larger than the
    /// closed-form sensitivities): its structural nonzeros `(row, col)`,
    /// by which the runtime groups the columns of finite differences and
    /// picks a banded or sparse LU.
    pub jacobian_pattern: Option<Vec<(usize, usize)>>,
    /// ∂f_i/∂t, one per state (empty when `jacobian` is `None`).
    pub dfdt: Vec<ExprId>,
    /// Stored, supplied and dissipated energy, when the model has storage.
    pub energy: Option<EnergyExprs>,
    /// Times (expressions over parameters) at which inputs jump or kink.
    pub discontinuities: Vec<ExprId>,
    /// Derivative causality resolved at compile time, if any.
    pub derivative: Option<DerivativeInfo>,
    /// Simulation defaults from the file.
    pub sim: bg_lang::ir::SimSettings,
}

impl EquationSystem {
    /// The entries of `dfdt` that are not identically 0: their states and
    /// expressions (empty without an analytic Jacobian).
    pub fn dfdt_nonzero(&self) -> (Vec<usize>, Vec<ExprId>) {
        self.dfdt
            .iter()
            .enumerate()
            .filter(|(_, &e)| self.arena.as_const(e) != Some(0.0))
            .map(|(i, &e)| (i, e))
            .unzip()
    }

    /// Default parameter values, indexed like `Sym::Param`: the model's
    /// parameter table ([`bg_lang::params::values`]) when it was derived, so
    /// `run --set`, a sweep and the generated `Params` defaults agree.
    pub fn param_values(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.value).collect()
    }
    /// State names, in state order.
    pub fn state_names(&self) -> Vec<String> {
        self.states.iter().map(|s| s.name.clone()).collect()
    }
    /// Output names, in output order.
    pub fn output_names(&self) -> Vec<String> {
        self.outputs.iter().map(|s| s.name.clone()).collect()
    }
    /// The blocks in the order they are solved: the scalar blocks in order,
    /// each coupled block before the scalar block `before`.
    pub fn blocks(&self) -> Vec<BlockRef> {
        let before: Vec<usize> = self.coupled.iter().map(|c| c.before).collect();
        block_order(self.newton.len(), &before)
    }
    /// Every Newton unknown (`Sym::Unknown` index) in the order solved.
    pub fn unknown_order(&self) -> Vec<u32> {
        let mut out = Vec::new();
        for b in self.blocks() {
            match b {
                BlockRef::Scalar(i) => out.push(self.newton[i].unknown),
                BlockRef::Coupled(i) => out.extend(&self.coupled[i].unknowns),
            }
        }
        out
    }
}
