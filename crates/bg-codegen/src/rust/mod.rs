//! Rust code emission: an [`EquationSystem`] as one self-contained Rust
//! module implementing [`bg_runtime::Model`].
//!
//! The emitted items (no inner attributes, so the text can be `include!`d
//! inside a `mod`) are:
//!
//! - `pub struct Params` with one `f64` field per base parameter (dotted
//!   names sanitised: `rig.act.m` → `rig__act__m`), `Default` with the
//!   file's values, `Params::set` / `Params::get` by dotted name and
//!   `Params::NAMES`;
//! - `pub struct Model` holding the (private) `Params` and a cache `c` of the
//!   parameter-only subexpressions of the per-call functions, with
//!   `Model::new`, `params`, `set_params`, `set` (each recomputes the cache),
//!   `Default`, the constants `NAME`, `N_STATES`, `STATE_NAMES`,
//!   `OUTPUT_NAMES`, `HAS_JACOBIAN`, `ENERGY_COMPLETE` and, with an analytic
//!   Jacobian, `JACOBIAN_PATTERN`; a `pub type <CamelName> = Model;` alias,
//!   and `impl <runtime>::Model for Model` (with an analytic Jacobian:
//!   `jacobian_pattern`, `jacobian_values`, `jacobian` as a dense wrapper
//!   over them, and `time_derivative`, ∂f/∂t, computing only the entries
//!   that are not identically 0);
//! - private `#[inline(always)]` table helpers and `static` table data, only
//!   those used; comparisons, `sign` and non-constant powers call
//!   `<runtime>::math` ([`bg_runtime::math`], the crate `bg-math`). Algebraic
//!   loops call the runtime's Newton iteration, [`bg_runtime::newton`]
//!   (`scalar` and `coupled`), which the direct evaluator calls too.
//!
//! Scalar semantics are exactly those of [`f1_eval`](crate::expr::f1_eval),
//! [`f2_eval`](crate::expr::f2_eval), [`pow_eval`](crate::expr::pow_eval) (`bg_math::pow`)
//! and [`TableData`]: every DAG node becomes the same IEEE operation, so the
//! emitted code agrees with [`Arena::eval`](crate::expr::Arena::eval) and the
//! direct evaluator bit for bit (Newton blocks iterate exactly as
//! `eval::Compiled` does). Divisions by parameter-only divisors arrive as
//! products with their reciprocals (see [`crate::expr`]),
//! so they are hoisted like any other parameter-only term.
//!
//! Code shape: states and used parameters are read into locals; a DAG node
//! gets a `let` when it is used more than once (or is a `Select`, or an
//! inline expression would grow too deep), otherwise it is inlined into its
//! single use. Single-use branches of a `Select` stay inside the `if`. Each
//! trait method computes only what its roots need, with the Newton blocks
//! they depend on; nodes that do not depend on a block's unknown are
//! computed once before its iteration. The maximal parameter-only non-leaf
//! nodes reachable from `rhs`, `jacobian_values`, `outputs`, `energy` and the
//! Newton blocks are computed once per parameter set (`Model::hoist`, into
//! `c`) and read there as leaves `c<k>`, as the direct evaluator hoists
//! them; `initial_state` and `discontinuities` (once per run) compute
//! everything themselves.

use bg_lang::names::counted;
use rustc_hash::{FxHashMap, FxHashSet};
use std::collections::{BTreeSet, HashSet};
use std::fmt::Write as _;

use crate::expr::{ExprId, Node, Sym, TableData, F1, F2};
use crate::system::{BlockRef, EquationSystem};

mod body;
mod exprs;
mod functions;
mod helpers;
mod literals;
mod module;
mod names;
mod newton;
mod plan;

use literals::*;
pub use names::{camel_name, field_name};

/// Options of [`emit`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EmitOptions {
    /// Path of the runtime crate as written in the generated code.
    pub runtime: String,
    /// Source file named in the `@generated` header (display form; keep it
    /// relative for reproducible output). `None` names the model instead.
    pub source: Option<String>,
}

impl Default for EmitOptions {
    fn default() -> Self {
        EmitOptions {
            runtime: "::bg_runtime".to_string(),
            source: None,
        }
    }
}

/// Lints allowed on every generated item (literals taken from the model,
/// exact float comparisons that mirror the reference semantics).
const ALLOW: &str = "#[allow(clippy::approx_constant, clippy::excessive_precision, \
clippy::unreadable_literal, clippy::float_cmp, clippy::eq_op, clippy::neg_multiply, \
clippy::too_many_lines, clippy::many_single_char_names, clippy::similar_names, \
clippy::manual_clamp, clippy::unnecessary_min_or_max, clippy::suboptimal_flops, \
clippy::derivable_impls, clippy::useless_conversion, non_snake_case, dead_code)]";

/// Caches of more hoisted values than this are boxed.
const MAX_INLINE_CACHE: usize = 256;

/// Dense-Jacobian wrappers with more entries than this take their values
/// vector from the heap.
const MAX_STACK_JACOBIAN: usize = 1024;

/// Inline expressions deeper than this get a `let` of their own.
const MAX_INLINE_DEPTH: u32 = 24;

/// Arenas of at least this many nodes have their functions printed on two
/// threads (below it a thread costs more than it saves).
const PARALLEL_NODES: usize = 50_000;

/// Generated code larger than this (bytes) is not run through prettyplease.
const FORMAT_LIMIT: usize = 4 << 20;

/// Bytes of the module reserved per arena node (31 on chains of cells; the
/// room is reserved, not touched).
const MODULE_BYTES_PER_NODE: usize = 36;

/// Emit the Rust module for `sys` (formatted with prettyplease up to 4 MiB
/// of code, `FORMAT_LIMIT`).
///
/// The module offers `Params` (a field per base parameter, `Default` with
/// the file's values, `set` / `get` by dotted name, `NAMES`), `Model`
/// (`new`, `params`, `set_params`, `set`, the constants `NAME`, `N_STATES`,
/// `STATE_NAMES`, `OUTPUT_NAMES`, `HAS_JACOBIAN`, `ENERGY_COMPLETE`) and
/// `impl bg_runtime::Model for Model`; see the module docs.
///
/// # Example
///
/// ```
/// use bg_codegen::rust::{emit, EmitOptions};
/// let model = "param m = 2 [kg]\nparam k = 800 [N/m]\n1 v\nI mass = m\n\
///              C spring = 1 / k\nv -> mass\nv -> spring\noutput x = q(spring)\n";
/// let Ok(p) = bg_codegen::build::pipeline_str("msd.bg", model, None) else {
///     panic!("the model has errors")
/// };
/// let code = emit(&p.system, &EmitOptions::default());
/// assert!(code.starts_with("// @generated by bgc"));
/// for item in [
///     "pub struct Params",
///     "pub struct Model",
///     "impl ::bg_runtime::Model for Model",
///     "pub const N_STATES: usize = 2;",
/// ] {
///     assert!(code.contains(item), "{item}");
/// }
/// ```
///
/// Compiled into a crate that depends on `bg-runtime` (by
/// [`build::compile`](crate::build::compile) or the `bond_graph!` macro), as
/// module `msd`:
///
/// ```ignore
/// use bg_runtime::Model as _;
/// let mut model = msd::Model::default();
/// model.set("k", 1000.0)?;
/// let mut y = vec![0.0; msd::Model::N_STATES];
/// model.initial_state(&mut y);
/// let mut dy = vec![0.0; msd::Model::N_STATES];
/// model.rhs(0.0, &y, &mut dy)?;
/// ```
pub fn emit(sys: &EquationSystem, opts: &EmitOptions) -> String {
    let head = emit_head(sys, opts);
    let mut e = Emitter::new(sys, opts);
    // the module is written after the head, in the same buffer (no copy of
    // the module to put the head in front)
    let head_len = head.len();
    let text = e.module(head);
    let (head, module) = text.split_at(head_len);
    // Formatting re-parses the whole module with syn; beyond a few megabytes
    // of code (tens of thousands of elements) that costs more than the
    // emission itself, and nobody reads such a file, so it stays unformatted.
    if module.len() > FORMAT_LIMIT {
        return text;
    }
    let body = match syn::parse_file(module) {
        Ok(file) => prettyplease::unparse(&file),
        // Should not happen; hand back the unformatted text so the Rust
        // compiler reports the problem instead of us panicking.
        Err(_) => module.to_string(),
    };
    let mut out = String::with_capacity(head.len() + body.len());
    out.push_str(head);
    out.push_str(&body);
    out
}

/// The `// @generated` lines at the top of the emitted file.
fn emit_head(sys: &EquationSystem, opts: &EmitOptions) -> String {
    let from = opts
        .source
        .clone()
        .unwrap_or_else(|| format!("model `{}`", sys.name));
    let mut head = format!("// @generated by bgc from {from} — do not edit\n");
    let _ = writeln!(
        head,
        "// model `{}`: {}, {}, {}, {}\n",
        sys.name,
        counted(sys.states.len(), "state", "states"),
        counted(
            sys.params.iter().filter(|p| !p.derived).count(),
            "parameter",
            "parameters"
        ),
        counted(sys.outputs.len(), "output", "outputs"),
        counted(
            sys.newton.len() + sys.coupled.len(),
            "Newton block",
            "Newton blocks"
        )
    );
    head
}

/// Operator precedence of a printed expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    /// `if` expressions.
    If = 0,
    Add = 1,
    Mul = 2,
    Unary = 3,
    Atom = 4,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Fail {
    /// `return Err(RhsError::Recoverable(..))`.
    Err,
    /// `return None`.
    None,
}

/// Where a node is printed: the main flow of a function, or the residual
/// closure of Newton block `pos`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Scope {
    Main,
    Loop(usize),
}

struct Emitter<'a> {
    sys: &'a EquationSystem,
    rt: String,
    /// Per node: 0 if it depends on no unknown, else 1 + the position of the
    /// last Newton block whose unknown it depends on.
    level: Vec<u32>,
    /// Unknown index → position of its Newton block in `slots`.
    block_pos: FxHashMap<u32, usize>,
    /// The Newton blocks (scalar and coupled) in the order solved.
    slots: Vec<BlockRef>,
    /// Field name per parameter index (base parameters only).
    fields: Vec<Option<String>>,
    /// Per node: whether no symbol is reachable from it.
    no_sym: Vec<bool>,
    /// The literal of each constant node (constants are few: hash-consed,
    /// one node per value; the shortest round-trip form costs about a
    /// thousand instructions to find, once each here instead of once per
    /// use).
    lits: FxHashMap<ExprId, String>,
    /// Hoisted parameter-only nodes: node → slot of the model's cache
    /// (`NONE` if not hoisted), dense over the arena.
    cache: Vec<u32>,
    /// The hoisted nodes, by slot.
    cache_nodes: Vec<ExprId>,
}

/// Helpers and tables a function's code calls (emitted once, after the
/// functions; each function collects its own, so that functions can be
/// printed on different threads).
#[derive(Default)]
struct Used {
    helpers: BTreeSet<&'static str>,
    tables: BTreeSet<u32>,
    /// The dense scratch of [`Emitter::body`] on this thread, kept from one
    /// function to the next (not merged).
    scratch: Scratch,
}

/// Dense per-node scratch of [`Emitter::body`], all zero (false) between
/// calls: allocated once per thread instead of once per function (seven
/// functions, four arrays over the whole arena each: at 100,000 cells
/// 126 MB of fresh memory, a page fault per page touched).
#[derive(Default)]
struct Scratch {
    uses: Vec<u32>,
    seen: Vec<bool>,
    height: Vec<u32>,
    is_external: Vec<bool>,
}

impl Scratch {
    /// Room for an arena of `n` nodes. New zeroed vectors (not `resize`):
    /// the allocator hands over zero pages, and only the pages of the
    /// entries used are ever touched.
    fn fit(&mut self, n: usize) {
        if self.uses.len() < n {
            *self = Scratch {
                uses: vec![0; n],
                seen: vec![false; n],
                height: vec![0; n],
                is_external: vec![false; n],
            };
        }
    }
}

/// [`order_marked`] scans the id range when it is at most this many times
/// the list's length, and sorts otherwise.
const SCAN_SPAN: usize = 16;

/// Sort `list` (distinct ids, `marked[i]` true exactly for the ids in it)
/// ascending. A large list spans a range not much longer than itself, and a
/// scan of the marks over that range is linear where a sort is k log k.
fn order_marked(list: &mut [ExprId], marked: &[bool]) {
    let (Some(lo), Some(hi)) = (
        list.iter().map(|n| n.idx()).min(),
        list.iter().map(|n| n.idx()).max(),
    ) else {
        return;
    };
    if hi - lo < SCAN_SPAN * list.len() {
        let mut k = 0;
        for (off, &m) in marked[lo..=hi].iter().enumerate() {
            if m {
                list[k] = ExprId((lo + off) as u32);
                k += 1;
            }
        }
    } else {
        list.sort_unstable();
    }
}

impl Used {
    fn merge(&mut self, other: Used) {
        self.helpers.extend(other.helpers);
        self.tables.extend(other.tables);
    }
}

/// The code of the generated functions (`hoist` empty when nothing is
/// hoisted).
struct Functions {
    hoist: String,
    initial_state: String,
    rhs: String,
    jacobian: String,
    time_derivative: String,
    outputs: String,
    discontinuities: String,
    energy: String,
}

impl Functions {
    /// Bytes of code.
    fn len(&self) -> usize {
        [
            &self.hoist,
            &self.initial_state,
            &self.rhs,
            &self.jacobian,
            &self.time_derivative,
            &self.outputs,
            &self.discontinuities,
            &self.energy,
        ]
        .iter()
        .map(|f| f.len())
        .sum()
    }
}

/// The code of one function body.
struct Body {
    stmts: String,
    roots: Vec<String>,
    /// States, parameters and cache slots read, ascending.
    states: Vec<u32>,
    params: Vec<u32>,
    cached: Vec<u32>,
    time: bool,
}

/// A set of small indices: a flag per index (a leaf is printed for every
/// use, and a tree set's insert cost more than the printing), read out in
/// ascending order.
#[derive(Default)]
struct IndexSet(Vec<bool>);

impl IndexSet {
    fn with_len(n: usize) -> Self {
        IndexSet(vec![false; n])
    }
    fn insert(&mut self, i: u32) {
        let i = i as usize;
        if i >= self.0.len() {
            self.0.resize(i + 1, false);
        }
        self.0[i] = true;
    }
    fn ascending(&self) -> Vec<u32> {
        (0..self.0.len() as u32)
            .filter(|&i| self.0[i as usize])
            .collect()
    }
}

/// Per-function state while printing.
struct Func<'e, 'a> {
    em: &'e Emitter<'a>,
    /// Whether hoisted nodes are read from the cache (the per-evaluation
    /// functions) or computed (everything run once per parameter set).
    use_cache: bool,
    /// Helpers and tables called.
    used: Used,
    /// Parameter-only context (initial values): states, time and unknowns are 0.
    params_only: bool,
    fail: Fail,
    /// Per node (dense over the arena): bound by a `let` in the main flow.
    main_bound: Vec<bool>,
    /// Per Newton block: its bound local nodes, sorted, and as a set.
    loop_bound: Vec<(Vec<ExprId>, FxHashSet<ExprId>)>,
    /// The unknowns of coupled blocks read outside their own block (by
    /// the main flow or another block's iteration): only these are bound
    /// after the block.
    coupled_read: FxHashSet<u32>,
    /// States, parameters and cache slots read.
    states: IndexSet,
    params: IndexSet,
    cached: IndexSet,
    time: bool,
}

/// No cache slot.
const NONE: u32 = u32::MAX;

/// Children of a node, in order, without allocating: `k[..m]`.
#[inline]
fn kids(n: Node) -> ([ExprId; 3], usize) {
    match n {
        Node::Const(_) | Node::Sym(_) => ([ExprId(0); 3], 0),
        Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => ([a; 3], 1),
        Node::F2(_, a, b) => ([a, b, b], 2),
        Node::Select(c, a, b) => ([c, a, b], 3),
    }
}
