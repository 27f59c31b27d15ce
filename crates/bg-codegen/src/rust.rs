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
//! - private `#[inline(always)]` helpers (comparisons, `sign`, non-constant
//!   powers, tables, `bg_newton`) and `static` table data, only those used;
//!   with a coupled algebraic loop, `bg_newton_vec` (not inlined: the source
//!   of `newton_vec.rs`, which the direct evaluator compiles too).
//!
//! Scalar semantics are exactly those of [`f1_eval`](crate::expr::f1_eval),
//! [`f2_eval`](crate::expr::f2_eval), [`pow_eval`](crate::expr::pow_eval)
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

use bg_lang::fxhash::{FxHashMap, FxHashSet};
use bg_lang::names::counted;
use std::collections::{BTreeSet, HashSet};
use std::fmt::Write as _;

use crate::expr::{ExprId, Node, Sym, TableData, F1, F2};
use crate::system::{BlockRef, EquationSystem};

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

/// Newton's method exactly as `eval::Compiled` iterates: `Err([z, |R|, dR/dz])`
/// at the last iterate when it does not converge.
const NEWTON_HELPER: &str =
    "fn bg_newton(guess: f64, eval: impl Fn(f64) -> (f64, f64)) -> Result<f64, [f64; 3]> {
    let mut z = guess;
    let (mut res, mut dres) = eval(z);
    for _ in 0..60 {
        if !res.is_finite() || !z.is_finite() { break; }
        if res == 0.0 { return Ok(z); }
        let step = res / dres;
        if !step.is_finite() { break; }
        let mut lambda = 1.0;
        let mut halvings = 0;
        let (zn, rn, dn) = loop {
            let zn = z - lambda * step;
            let (rn, dn) = eval(zn);
            if (rn.is_finite() && rn.abs() <= res.abs()) || halvings == 4 { break (zn, rn, dn); }
            lambda *= 0.5;
            halvings += 1;
        };
        let dz = (zn - z).abs();
        z = zn;
        res = rn;
        dres = dn;
        if dz <= 1e-12 * (1.0 + z.abs()) && res.is_finite() && z.is_finite() { return Ok(z); }
    }
    Err([z, res.abs(), dres])
}";

/// Newton's method on a coupled block, the same source as the direct
/// evaluator's (`bg_newton_vec`).
const NEWTON_VEC_HELPER: &str = include_str!("newton_vec.rs");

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

/// Sanitise a dotted name into a Rust identifier: dots become `__`, other
/// non-identifier characters `_`; keywords get a trailing `_`.
pub fn field_name(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c == '.' {
            s.push_str("__");
        } else if c.is_ascii_alphanumeric() || c == '_' {
            s.push(c);
        } else {
            s.push('_');
        }
    }
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    if s == "_" || is_keyword(&s) {
        s.push('_');
    }
    s
}

/// `CamelCase` form of a model name (`pendulum_load` → `PendulumLoad`).
pub fn camel_name(name: &str) -> String {
    let mut s = String::new();
    let mut up = true;
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            if up {
                s.push(c.to_ascii_uppercase());
            } else {
                s.push(c);
            }
            up = false;
        } else {
            up = true;
        }
    }
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, 'M');
    }
    s
}

fn is_keyword(s: &str) -> bool {
    matches!(
        s,
        "as" | "break"
            | "const"
            | "continue"
            | "crate"
            | "else"
            | "enum"
            | "extern"
            | "false"
            | "fn"
            | "for"
            | "if"
            | "impl"
            | "in"
            | "let"
            | "loop"
            | "match"
            | "mod"
            | "move"
            | "mut"
            | "pub"
            | "ref"
            | "return"
            | "self"
            | "Self"
            | "static"
            | "struct"
            | "super"
            | "trait"
            | "true"
            | "type"
            | "unsafe"
            | "use"
            | "where"
            | "while"
            | "async"
            | "await"
            | "dyn"
            | "abstract"
            | "become"
            | "box"
            | "do"
            | "final"
            | "macro"
            | "override"
            | "priv"
            | "typeof"
            | "unsized"
            | "virtual"
            | "yield"
            | "try"
            | "gen"
            | "union"
    )
}

/// A Rust string literal (for names and messages).
fn str_lit(s: &str) -> String {
    if !s.chars().any(|c| matches!(c, '"' | '\\') || c.is_control()) {
        // nothing to escape (every state name of a large model): one copy
        let mut o = String::with_capacity(s.len() + 2);
        o.push('"');
        o.push_str(s);
        o.push('"');
        return o;
    }
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\t' => o.push_str("\\t"),
            '\r' => o.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(o, "\\u{{{:x}}}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// A string usable inside a `format!` literal (quotes and backslashes
/// escaped, control characters as spaces, braces doubled).
fn fmt_lit_body(s: &str) -> String {
    let mut o = String::new();
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '{' => o.push_str("{{"),
            '}' => o.push_str("}}"),
            c if c.is_control() => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// An `f64` literal (shortest round-trip form, always with `.` or exponent).
fn f64_lit(v: f64) -> String {
    if v.is_nan() {
        "f64::NAN".into()
    } else if v == f64::INFINITY {
        "f64::INFINITY".into()
    } else if v == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else {
        // `{:?}` prints an integral value below 1e16 as its digits and
        // `.0`; written here without the float formatting (hot on large models)
        if v.fract() == 0.0 && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
            let mut s = String::with_capacity(20);
            if v < 0.0 {
                s.push('-');
            }
            push_digits(&mut s, v.abs() as u64);
            s.push_str(".0");
            return s;
        }
        let s = format!("{v:?}");
        if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        }
    }
}

/// The decimal digits of `n`, appended to `s`.
fn push_digits(s: &mut String, mut n: u64) {
    let mut buf = [0u8; 20];
    let mut k = buf.len();
    loop {
        k -= 1;
        buf[k] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    // ASCII digits, pushed as chars: no UTF-8 validation of the buffer
    // (`from_utf8` cost more than the digits themselves)
    s.reserve(buf.len() - k);
    for &d in &buf[k..] {
        s.push(d as char);
    }
}

/// `lhs[i] = r;` and a newline, appended to `s` (one per output value).
fn push_indexed_assign(s: &mut String, lhs: &str, i: usize, r: &str) {
    s.push_str(lhs);
    s.push('[');
    push_digits(s, i as u64);
    s.push_str("] = ");
    s.push_str(r);
    s.push_str(";\n");
}

/// `tag` followed by the decimal digits of `i` (`s12`, `c3`), appended
/// without the formatting machinery (one per leaf printed).
fn push_tagged(s: &mut String, tag: char, i: u64) {
    s.push(tag);
    push_digits(s, i);
}

/// [`f64_lit`] appended to `s` (integral values without allocating).
fn push_f64_lit(s: &mut String, v: f64) {
    if v.fract() == 0.0 && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
        if v < 0.0 {
            s.push('-');
        }
        push_digits(s, v.abs() as u64);
        s.push_str(".0");
    } else {
        s.push_str(&f64_lit(v));
    }
}

/// Whether [`f64_lit`] of `v` starts with a minus sign.
fn lit_is_negative(v: f64) -> bool {
    !v.is_nan() && v != f64::NEG_INFINITY && v.is_sign_negative()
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

impl<'a> Emitter<'a> {
    fn new(sys: &'a EquationSystem, opts: &'a EmitOptions) -> Self {
        let mut block_pos = FxHashMap::default();
        let slots = sys.blocks();
        for (j, &slot) in slots.iter().enumerate() {
            match slot {
                BlockRef::Scalar(i) => {
                    block_pos.insert(sys.newton[i].unknown, j);
                }
                BlockRef::Coupled(c) => {
                    for &u in &sys.coupled[c].unknowns {
                        block_pos.insert(u, j);
                    }
                }
            }
        }
        let nodes = sys.arena.nodes();
        let mut level = vec![0u32; nodes.len()];
        let mut no_sym = vec![false; nodes.len()];
        // children always precede their parents in the arena
        for (i, &n) in nodes.iter().enumerate() {
            let (k, m) = kids(n);
            level[i] = match n {
                Node::Sym(Sym::Unknown(k)) => block_pos.get(&k).map_or(0, |&j| j as u32 + 1),
                _ => k[..m].iter().map(|c| level[c.idx()]).max().unwrap_or(0),
            };
            no_sym[i] = match n {
                Node::Sym(_) => false,
                _ => k[..m].iter().all(|c| no_sym[c.idx()]),
            };
        }
        let lits = nodes
            .iter()
            .enumerate()
            .filter_map(|(i, &n)| match n {
                Node::Const(b) => Some((ExprId(i as u32), f64_lit(f64::from_bits(b)))),
                _ => None,
            })
            .collect();
        let mut used = HashSet::new();
        let fields = sys
            .params
            .iter()
            .map(|p| {
                if p.derived {
                    return None;
                }
                let base = field_name(&p.name);
                let mut f = base.clone();
                let mut k = 2;
                while !used.insert(f.clone()) {
                    f = format!("{base}_{k}");
                    k += 1;
                }
                Some(f)
            })
            .collect();
        Emitter {
            sys,
            rt: opts.runtime.clone(),
            level,
            block_pos,
            slots,
            fields,
            no_sym,
            lits,
            cache: vec![NONE; nodes.len()],
            cache_nodes: Vec::new(),
        }
    }

    /// Find the maximal parameter-only (no state, time or unknown) non-leaf
    /// nodes reachable from the per-evaluation roots (derivatives, Jacobian
    /// entries, outputs, energy, Newton blocks): they are computed once per
    /// parameter set into the model's cache and read as leaves per call.
    fn plan_cache(&mut self) {
        let sys = self.sys;
        let n = sys.states.len();
        let nodes = sys.arena.nodes();
        let mut roots: Vec<ExprId> = sys.derivs.clone();
        if let Some(j) = &sys.jacobian {
            roots.extend(j.iter().filter(|e| e.0 < n && e.1 < n).map(|e| e.2));
        }
        roots.extend(sys.outputs.iter().map(|o| o.expr));
        if let Some(en) = &sys.energy {
            roots.extend([en.stored, en.supplied, en.dissipated]);
        }
        for b in &sys.newton {
            roots.extend([b.guess, b.residual, b.dresidual]);
        }
        for b in &sys.coupled {
            roots.extend(b.guesses.iter().chain(&b.residuals).chain(&b.jacobian));
        }
        let mut seen = vec![false; nodes.len()];
        let mut hoisted: Vec<ExprId> = Vec::new();
        let mut stack = roots;
        while let Some(id) = stack.pop() {
            if self.is_leaf(id, false) || seen[id.idx()] {
                continue;
            }
            seen[id.idx()] = true;
            if sys.arena.is_static(id) {
                hoisted.push(id);
            } else {
                let nd = self.node(id);
                let (k, m) = kids(nd);
                stack.extend_from_slice(&k[..m]);
            }
        }
        hoisted.sort();
        self.cache = vec![NONE; nodes.len()];
        for (k, &id) in hoisted.iter().enumerate() {
            self.cache[id.idx()] = k as u32;
        }
        self.cache_nodes = hoisted;
    }

    fn node(&self, id: ExprId) -> Node {
        self.sys.arena.node(id)
    }

    /// A leaf: a constant, a symbol, or (in the per-evaluation functions,
    /// `use_cache`) a hoisted node.
    fn is_leaf(&self, id: ExprId, use_cache: bool) -> bool {
        matches!(self.node(id), Node::Const(_) | Node::Sym(_))
            || (use_cache && self.cache[id.idx()] != NONE)
    }

    /// The cache slot of a hoisted node, in the per-evaluation functions.
    fn cached(&self, id: ExprId, use_cache: bool) -> Option<usize> {
        if use_cache && self.cache[id.idx()] != NONE {
            Some(self.cache[id.idx()] as usize)
        } else {
            None
        }
    }

    /// References from a parent to its children, with multiplicity (an
    /// operand of `x^2` is read twice).
    fn child_refs(&self, id: ExprId) -> ([(ExprId, u32); 3], usize) {
        match self.node(id) {
            Node::F2(F2::Pow, a, b) => match self.sys.arena.as_const(b) {
                Some(c) => {
                    let m = if c == 2.0 {
                        2
                    } else if c == 3.0 {
                        3
                    } else {
                        1
                    };
                    ([(a, m); 3], 1)
                }
                None => ([(a, 1), (b, 1), (b, 1)], 2),
            },
            n => {
                let (k, m) = kids(n);
                (k.map(|c| (c, 1)), m)
            }
        }
    }

    fn is_comparison(&self, id: ExprId) -> bool {
        matches!(
            self.node(id),
            Node::F2(F2::Lt | F2::Le | F2::Eq | F2::Ne, _, _)
        )
    }

    // ------------------------------------------------------------ module

    /// `head` followed by the module's text.
    fn module(&mut self, head: String) -> String {
        let sys = self.sys;
        let rt = self.rt.clone();
        let n = sys.states.len();
        let mut o = head;
        // about 31 bytes of code per arena node on chains of cells: room
        // for the whole module, so that it is not copied while it grows
        o.reserve(MODULE_BYTES_PER_NODE * sys.arena.len() + 4096);

        // ---- Params
        let _ = writeln!(
            o,
            "/// Base parameters of model `{}` (SI units), with the model file's defaults.",
            sys.name
        );
        let _ = writeln!(
            o,
            "{ALLOW}\n#[derive(Clone, Debug, PartialEq)]\npub struct Params {{"
        );
        for (i, p) in sys.params.iter().enumerate() {
            let Some(f) = &self.fields[i] else { continue };
            let mut doc = format!("`{}`", p.name);
            if !p.unit.is_empty() {
                let _ = write!(doc, " (unit: {})", p.unit);
            }
            let _ = write!(doc, ", default {}", f64_lit(p.value));
            if let Some(d) = &p.doc {
                let _ = write!(doc, ": {}", d.trim());
            }
            let _ = writeln!(o, "#[doc = {}]\npub {f}: f64,", str_lit(&format!(" {doc}")));
        }
        o.push_str("}\n");
        let _ = writeln!(
            o,
            "{ALLOW}\nimpl Default for Params {{ fn default() -> Self {{ Params {{"
        );
        for (i, p) in sys.params.iter().enumerate() {
            if let Some(f) = &self.fields[i] {
                let _ = writeln!(o, "{f}: {},", f64_lit(p.value));
            }
        }
        o.push_str("} } }\n");
        let base: Vec<(usize, &str)> = self
            .fields
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.as_deref().map(|f| (i, f)))
            .collect();
        let _ = writeln!(o, "{ALLOW}\nimpl Params {{");
        let names: Vec<String> = base
            .iter()
            .map(|&(i, _)| str_lit(&sys.params[i].name))
            .collect();
        let _ = writeln!(
            o,
            "/// Dotted names of the base parameters, in declaration order.\n\
             pub const NAMES: &[&str] = &[{}];",
            names.join(", ")
        );
        o.push_str(
            "/// Set a base parameter by its dotted name.\n\
             ///\n/// # Errors\n/// When the model has no base parameter of that name.\n",
        );
        if base.is_empty() {
            o.push_str(
                "pub fn set(&mut self, name: &str, _value: f64) -> Result<(), String> { \
                 Err(format!(\"unknown parameter `{name}`\")) }\n",
            );
            o.push_str(
                "/// A base parameter by its dotted name.\n\
                 #[must_use] pub fn get(&self, _name: &str) -> Option<f64> { None }\n",
            );
        } else {
            o.push_str(
                "pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> { match name {",
            );
            for &(i, f) in &base {
                let _ = write!(o, "{} => self.{f} = value,", str_lit(&sys.params[i].name));
            }
            o.push_str("_ => return Err(format!(\"unknown parameter `{name}`\")), } Ok(()) }\n");
            o.push_str(
                "/// A base parameter by its dotted name.\n\
                 #[must_use] pub fn get(&self, name: &str) -> Option<f64> { match name {",
            );
            for &(i, f) in &base {
                let _ = write!(o, "{} => Some(self.{f}),", str_lit(&sys.params[i].name));
            }
            o.push_str("_ => None, } }\n");
        }
        o.push_str("}\n");

        // ---- Model
        self.plan_cache();
        let k = self.cache_nodes.len();
        // The cache lives in the model; beyond a couple of kilobytes on the
        // heap (a model is often built on a small thread stack).
        let boxed = k > MAX_INLINE_CACHE;
        let cache_ty = if boxed {
            format!("Box<[f64; {k}]>")
        } else {
            format!("[f64; {k}]")
        };
        let _ = writeln!(
            o,
            "/// Model `{}`, generated by bgc: an explicit ODE `dy/dt = f(t, y)`.\n\
             ///\n/// The parameters are private: `set_params` and `set` change them and\n\
             /// recompute the parameter-only terms the model caches.",
            sys.name
        );
        let cache_field = if k > 0 {
            format!(
                "/// Parameter-only subexpressions of the per-call functions, computed from `params`.\n\
                 c: {cache_ty},"
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            o,
            "{ALLOW}\n#[derive(Clone, Debug)]\npub struct Model {{ \
             /// Parameter values used by every evaluation.\nparams: Params,\n{cache_field} }}"
        );
        let _ = writeln!(
            o,
            "{ALLOW}\nimpl PartialEq for Model {{ fn eq(&self, other: &Self) -> bool {{ self.params == other.params }} }}"
        );
        let _ = writeln!(
            o,
            "{ALLOW}\nimpl Default for Model {{ fn default() -> Self {{ Self::new(Params::default()) }} }}"
        );
        let camel = camel_name(&sys.name);
        if !camel.is_empty() && camel != "Model" && camel != "Params" {
            let _ = writeln!(
                o,
                "/// Model `{}`.\n{ALLOW}\npub type {camel} = Model;",
                sys.name
            );
        }
        let state_names: Vec<String> = sys.states.iter().map(|s| str_lit(&s.name)).collect();
        let output_names: Vec<String> = sys.outputs.iter().map(|s| str_lit(&s.name)).collect();
        let (new_fn, rehoist) = if k == 0 {
            ("Model { params }".to_string(), String::new())
        } else {
            let alloc = if boxed {
                format!(
                    "let mut c: {cache_ty} = match vec![0.0_f64; {k}].into_boxed_slice().try_into() \
                     {{ Ok(c) => c, Err(_) => unreachable!() }};"
                )
            } else {
                format!("let mut c = [0.0_f64; {k}];")
            };
            (
                format!("{alloc} Self::hoist(&params, &mut c); Model {{ params, c }}"),
                "Self::hoist(&self.params, &mut self.c);".to_string(),
            )
        };
        let _ = writeln!(
            o,
            "{ALLOW}\nimpl Model {{\n\
             /// Model name.\npub const NAME: &str = {};\n\
             /// Number of states.\npub const N_STATES: usize = {n};\n\
             /// State names, in state order.\npub const STATE_NAMES: &[&str] = &[{}];\n\
             /// Output names, in output order.\npub const OUTPUT_NAMES: &[&str] = &[{}];\n\
             /// Whether `jacobian` is analytic.\npub const HAS_JACOBIAN: bool = {};\n\
             /// Whether `energy` counts every storage element.\npub const ENERGY_COMPLETE: bool = {};\n\
             {}\
             /// A model with the given parameters.\n#[must_use] pub fn new(params: Params) -> Self {{ {new_fn} }}\n\
             /// The parameter values.\n#[must_use] pub fn params(&self) -> &Params {{ &self.params }}\n\
             /// Replace the parameter values.\npub fn set_params(&mut self, params: Params) {{ self.params = params; {rehoist} }}\n\
             /// Set a base parameter by its dotted name (see `Params::set`).\n///\n\
             /// # Errors\n/// When the model has no base parameter of that name (nothing changes then).\n\
             pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> {{ self.params.set(name, value)?; {rehoist} Ok(()) }}\n",
            str_lit(&sys.name),
            state_names.join(", "),
            output_names.join(", "),
            sys.jacobian.is_some(),
            sys.energy.as_ref().is_some_and(|e| e.complete),
            self.jacobian_pattern_const(),
        );
        let (fns, used) = self.functions();
        // the functions are written into `o` (and each freed) in turn: no
        // second copy of the module's bulk
        o.reserve(fns.len() + 1024);
        if k > 0 {
            o.push_str(&fns.hoist);
        }
        o.push_str("}\n");

        let _ = writeln!(o, "{ALLOW}\nimpl {rt}::Model for Model {{");
        o.push_str("fn name(&self) -> &str { Self::NAME }\n");
        let _ = writeln!(o, "fn n_states(&self) -> usize {{ {n} }}");
        o.push_str(
            "fn state_names(&self) -> Vec<String> { \
             Self::STATE_NAMES.iter().map(|&s| String::from(s)).collect() }\n",
        );
        o.push_str(
            "fn output_names(&self) -> Vec<String> { \
             Self::OUTPUT_NAMES.iter().map(|&s| String::from(s)).collect() }\n",
        );
        for f in [
            fns.initial_state,
            fns.rhs,
            fns.jacobian,
            fns.time_derivative,
            fns.outputs,
            fns.discontinuities,
            fns.energy,
        ] {
            o.push_str(&f);
        }
        o.push_str("}\n");

        // ---- helpers and tables (only those used)
        o.push_str(&self.helpers_code(&used));
        o
    }

    /// The code of the generated functions, and the helpers and tables they
    /// use. Each function is printed on its own (the emitter is only read),
    /// so on large models the Jacobian and the energy (which sums over
    /// every storage element) are printed on a second thread while this one
    /// prints the others; the text is the same either way.
    fn functions(&self) -> (Functions, Used) {
        // Per call, the hoisted nodes come from the cache; `hoist`,
        // `initial_state` and `discontinuities` (once per parameter set or
        // run) compute them.
        let second = || {
            let mut u = Used::default();
            let jacobian = self.fn_jacobian(&mut u);
            let time_derivative = self.fn_time_derivative(&mut u);
            let energy = self.fn_energy(&mut u);
            ((jacobian, time_derivative, energy), u)
        };
        let rest = || {
            let mut u = Used::default();
            let hoist = if self.cache_nodes.is_empty() {
                String::new()
            } else {
                self.fn_hoist(&mut u)
            };
            let initial_state = self.fn_initial_state(&mut u);
            let rhs = self.fn_rhs(&mut u);
            let outputs = self.fn_outputs(&mut u);
            let discontinuities = self.fn_discontinuities(&mut u);
            ([hoist, initial_state, rhs, outputs, discontinuities], u)
        };
        let (((jacobian, time_derivative, energy), mut used), (rest, u)) =
            if self.sys.arena.len() >= PARALLEL_NODES {
                std::thread::scope(|s| {
                    match std::thread::Builder::new()
                        .name("bg-emit".into())
                        .spawn_scoped(s, second)
                    {
                        Ok(h) => {
                            let r = rest();
                            match h.join() {
                                Ok(j) => (j, r),
                                Err(p) => std::panic::resume_unwind(p),
                            }
                        }
                        Err(_) => (second(), rest()),
                    }
                })
            } else {
                (second(), rest())
            };
        used.merge(u);
        let [hoist, initial_state, rhs, outputs, discontinuities] = rest;
        (
            Functions {
                hoist,
                initial_state,
                rhs,
                jacobian,
                time_derivative,
                outputs,
                discontinuities,
                energy,
            },
            used,
        )
    }

    /// `let`s of the parameters `body` reads, from `src` (a `&Params`), and
    /// of the cache slots it reads.
    fn param_reads(&self, body: &Body, src: &str) -> String {
        let mut s = String::with_capacity(24 * (body.cached.len() + body.params.len()));
        for &k in &body.cached {
            s.push_str("let ");
            push_tagged(&mut s, 'c', k as u64);
            s.push_str(" = self.c[");
            push_digits(&mut s, k as u64);
            s.push_str("];\n");
        }
        for &i in &body.params {
            match &self.fields[i as usize] {
                Some(f) => {
                    let _ = writeln!(s, "let p{i} = {src}.{f};");
                }
                // a derived parameter left in an expression: its file value
                None => {
                    let _ = writeln!(
                        s,
                        "let p{i} = {};",
                        f64_lit(self.sys.params[i as usize].value)
                    );
                }
            }
        }
        s
    }

    fn state_reads(body: &Body) -> String {
        let mut s = String::with_capacity(24 * body.states.len());
        for &i in &body.states {
            s.push_str("let ");
            push_tagged(&mut s, 's', u64::from(i));
            s.push_str(" = y[");
            push_digits(&mut s, u64::from(i));
            s.push_str("];\n");
        }
        s
    }

    fn fn_initial_state(&self, used: &mut Used) -> String {
        let n = self.sys.states.len();
        let roots: Vec<ExprId> = self.sys.states.iter().map(|s| s.init).collect();
        let body = self.body(&roots, Fail::None, true, false, used);
        if n == 0 {
            return "fn initial_state(&self, _y: &mut [f64]) {}\n".into();
        }
        let mut s = String::from("fn initial_state(&self, y: &mut [f64]) {\n");
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "let y: &mut [f64; {n}] = y.try_into().expect(\"initial_state: y must have n_states() entries\");"
        );
        for (i, r) in body.roots.iter().enumerate() {
            push_indexed_assign(&mut s, "y", i, r);
        }
        s.push_str("}\n");
        s
    }

    /// Shared shape of `rhs`, `outputs`, `jacobian_values` and
    /// `time_derivative`: root `i` into `out[i]`, or with `at` (ascending)
    /// into `out[at[i]]` and every other entry 0.
    #[allow(clippy::too_many_arguments)]
    fn fn_eval(
        &self,
        used: &mut Used,
        head: &str,
        out: &str,
        out_len: usize,
        roots: &[ExprId],
        at: Option<&[usize]>,
        ok: &str,
    ) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let (entries_n, entries_out) = (
            counted(n, "entry", "entries"),
            counted(out_len, "entry", "entries"),
        );
        let body = self.body(roots, Fail::Err, false, true, used);
        let tn = if body.time { "t" } else { "_t" };
        let yn = if body.states.is_empty() { "_y" } else { "y" };
        let on = if out_len == 0 {
            format!("_{out}")
        } else {
            out.to_string()
        };
        let (state_reads, param_reads) = (
            Self::state_reads(&body),
            self.param_reads(&body, "self.params"),
        );
        // the whole function's room at once (no copies while it grows)
        let mut s = String::with_capacity(
            512 + state_reads.len()
                + param_reads.len()
                + body.stmts.len()
                + body.roots.iter().map(|r| r.len() + 24).sum::<usize>(),
        );
        let _ = writeln!(
            s,
            "fn {head}(&self, {tn}: f64, {yn}: &[f64], {on}: &mut [f64]) -> Result<{ok}, {rt}::RhsError> {{"
        );
        if !body.states.is_empty() {
            let _ = writeln!(
                s,
                "let Ok(y) = <&[f64; {n}]>::try_from(y) else {{ return Err({rt}::RhsError::Fatal(String::from(\"{head}: y must have {entries_n}\"))); }};"
            );
        }
        if out_len > 0 {
            let _ = writeln!(
                s,
                "let Ok({out}) = <&mut [f64; {out_len}]>::try_from({out}) else {{ return Err({rt}::RhsError::Fatal(String::from(\"{head}: `{out}` must have {entries_out}\"))); }};"
            );
        }
        s.push_str(&state_reads);
        s.push_str(&param_reads);
        s.push_str(&body.stmts);
        if let Some(at) = at {
            if at.len() < out_len {
                let _ = writeln!(s, "{out}.fill(0.0);");
            }
            for (&i, r) in at.iter().zip(&body.roots) {
                push_indexed_assign(&mut s, out, i, r);
            }
        } else {
            for (i, r) in body.roots.iter().enumerate() {
                push_indexed_assign(&mut s, out, i, r);
            }
        }
        s
    }

    fn fn_rhs(&self, used: &mut Used) -> String {
        let n = self.sys.states.len();
        let roots = &self.sys.derivs;
        let mut s = self.fn_eval(used, "rhs", "dy", n, roots, None, "()");
        s.push_str("Ok(())\n}\n");
        s
    }

    fn fn_outputs(&self, used: &mut Used) -> String {
        let m = self.sys.outputs.len();
        let roots: Vec<ExprId> = self.sys.outputs.iter().map(|o| o.expr).collect();
        let mut s = self.fn_eval(used, "outputs", "out", m, &roots, None, "()");
        s.push_str("Ok(())\n}\n");
        s
    }

    /// The Jacobian entries emitted: those inside the state block.
    fn jacobian_entries(&self) -> Option<Vec<(usize, usize, ExprId)>> {
        let n = self.sys.states.len();
        let entries = self.sys.jacobian.as_ref()?;
        Some(
            entries
                .iter()
                .copied()
                .filter(|e| e.0 < n && e.1 < n)
                .collect(),
        )
    }

    /// `JACOBIAN_PATTERN`: the analytic Jacobian's entries, or without one
    /// the structural nonzeros (`EquationSystem::jacobian_pattern`).
    fn jacobian_pattern_const(&self) -> String {
        let pairs: Vec<(usize, usize)> = match (self.jacobian_entries(), &self.sys.jacobian_pattern)
        {
            (Some(entries), _) => entries.iter().map(|e| (e.0, e.1)).collect(),
            (None, Some(p)) => p.clone(),
            (None, None) => return String::new(),
        };
        let mut s = String::from(if self.sys.jacobian.is_some() {
            "/// Structural nonzeros `(row, column)` of the Jacobian, each once, in the order of\n\
             /// `jacobian_values`.\npub const JACOBIAN_PATTERN: &[(u32, u32)] = &["
        } else {
            "/// Structural nonzeros `(row, column)` of the Jacobian, each once (its values are\n\
             /// not derived: the runtime differences it, grouping columns by this pattern).\n\
             pub const JACOBIAN_PATTERN: &[(u32, u32)] = &["
        });
        for (k, e) in pairs.iter().enumerate() {
            if k > 0 {
                s.push_str(", ");
            }
            let _ = write!(s, "({}, {})", e.0, e.1);
        }
        s.push_str("];\n");
        s
    }

    /// `hoist`: the cache of parameter-only subexpressions from `params`.
    fn fn_hoist(&self, used: &mut Used) -> String {
        let k = self.cache_nodes.len();
        let body = self.body(&self.cache_nodes, Fail::None, true, false, used);
        let pn = if body.params.is_empty() {
            "_params"
        } else {
            "params"
        };
        let mut s = format!(
            "/// Compute the parameter-only subexpressions of the per-call functions.\n\
             fn hoist({pn}: &Params, c: &mut [f64; {k}]) {{\n"
        );
        s.push_str(&self.param_reads(&body, "params"));
        s.push_str(&body.stmts);
        for (i, r) in body.roots.iter().enumerate() {
            push_indexed_assign(&mut s, "c", i, r);
        }
        s.push_str("}\n");
        s
    }

    /// `jacobian_pattern`, `jacobian_values` and the dense `jacobian` over
    /// them.
    fn fn_jacobian(&self, used: &mut Used) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let Some(entries) = self.jacobian_entries() else {
            let mut s = format!(
                "fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut [f64]) -> Result<bool, {rt}::RhsError> {{ Ok(false) }}\n"
            );
            if self.sys.jacobian_pattern.is_some() {
                s.push_str(
                    "fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> { \
                     Some(Self::JACOBIAN_PATTERN.iter().map(|&(i, j)| (i as usize, j as usize)).collect()) }\n",
                );
            }
            return s;
        };
        let nnz = entries.len();
        let roots: Vec<ExprId> = entries.iter().map(|e| e.2).collect();
        let mut s = String::from(
            "fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> { \
             Some(Self::JACOBIAN_PATTERN.iter().map(|&(i, j)| (i as usize, j as usize)).collect()) }\n",
        );
        s.push_str(&self.fn_eval(used, "jacobian_values", "vals", nnz, &roots, None, "bool"));
        s.push_str("Ok(true)\n}\n");
        let nn = n * n;
        let nn_entries = counted(nn, "entry", "entries");
        let vals = if nnz > MAX_STACK_JACOBIAN {
            format!("vec![0.0_f64; {nnz}]")
        } else {
            format!("[0.0_f64; {nnz}]")
        };
        let (pat, at) = if n == 1 {
            ("(_, j)", "j as usize".to_string())
        } else {
            ("(i, j)", format!("i as usize * {n} + j as usize"))
        };
        let _ = writeln!(
            s,
            "fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, {rt}::RhsError> {{\n\
             if jac.len() != {nn} {{ return Err({rt}::RhsError::Fatal(String::from(\"jacobian: `jac` must have {nn_entries}\"))); }}\n\
             let mut vals = {vals};\n\
             if !{rt}::Model::jacobian_values(self, t, y, &mut vals)? {{ return Ok(false); }}\n\
             jac.fill(0.0);\n\
             for (&{pat}, &v) in Self::JACOBIAN_PATTERN.iter().zip(&vals) {{ jac[{at}] = v; }}\n\
             Ok(true)\n}}"
        );
        s
    }

    /// `time_derivative` (∂f/∂t), for models with an analytic Jacobian;
    /// only the entries that are not identically 0 are computed (a step
    /// input's derivative is 0 between its discontinuities).
    fn fn_time_derivative(&self, used: &mut Used) -> String {
        let sys = self.sys;
        let n = sys.states.len();
        if sys.jacobian.is_none() || sys.dfdt.len() != n {
            return String::new();
        }
        let (at, roots) = sys.dfdt_nonzero();
        if roots.is_empty() {
            // autonomous between discontinuities (no walk over the DAG)
            let rt = &self.rt;
            return format!(
                "fn time_derivative(&self, _t: f64, _y: &[f64], dfdt: &mut [f64]) -> Result<bool, {rt}::RhsError> {{\n\
                 if dfdt.len() != {n} {{ return Err({rt}::RhsError::Fatal(String::from(\"time_derivative: `dfdt` must have {}\"))); }}\n\
                 dfdt.fill(0.0);\nOk(true)\n}}\n",
                counted(n, "entry", "entries")
            );
        }
        let mut s = self.fn_eval(
            used,
            "time_derivative",
            "dfdt",
            n,
            &roots,
            Some(&at),
            "bool",
        );
        s.push_str("Ok(true)\n}\n");
        s
    }

    fn fn_discontinuities(&self, used: &mut Used) -> String {
        let sys = self.sys;
        let roots: Vec<ExprId> = sys
            .discontinuities
            .iter()
            .copied()
            .filter(|&e| !sys.arena.depends_on(e, &|s| !matches!(s, Sym::Param(_))))
            .collect();
        if roots.is_empty() {
            return "fn discontinuities(&self) -> Vec<f64> { Vec::new() }\n".into();
        }
        let body = self.body(&roots, Fail::None, true, false, used);
        let mut s = String::from("fn discontinuities(&self) -> Vec<f64> {\n");
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "let mut v: Vec<f64> = vec![{}];\nv.retain(|x: &f64| x.is_finite());\nv.sort_by(f64::total_cmp);\nv.dedup();\nv\n}}",
            body.roots.join(", ")
        );
        s
    }

    fn fn_energy(&self, used: &mut Used) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let Some(en) = self.sys.energy.clone() else {
            return format!(
                "fn energy(&self, _t: f64, _y: &[f64]) -> Option<{rt}::Energy> {{ None }}\n"
            );
        };
        let body = self.body(
            &[en.stored, en.supplied, en.dissipated],
            Fail::None,
            false,
            true,
            used,
        );
        let tn = if body.time { "t" } else { "_t" };
        let yn = if body.states.is_empty() { "_y" } else { "y" };
        let mut s =
            format!("fn energy(&self, {tn}: f64, {yn}: &[f64]) -> Option<{rt}::Energy> {{\n");
        if !body.states.is_empty() {
            let _ = writeln!(s, "let y = <&[f64; {n}]>::try_from(y).ok()?;");
        }
        s.push_str(&Self::state_reads(&body));
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "Some({rt}::Energy {{ stored: {}, supplied: {}, dissipated: {} }})\n}}",
            body.roots[0], body.roots[1], body.roots[2]
        );
        s
    }

    fn helpers_code(&self, used: &Used) -> String {
        let mut o = String::new();
        let inl = format!("{ALLOW}\n#[inline(always)]\n");
        for &h in &used.helpers {
            let code = match h {
                "bg_sign" => "fn bg_sign(a: f64) -> f64 { if a > 0.0 { 1.0 } else if a < 0.0 { -1.0 } else { 0.0 } }",
                "bg_not" => "fn bg_not(a: f64) -> f64 { if a == 0.0 { 1.0 } else { 0.0 } }",
                "bg_lt" => "fn bg_lt(a: f64, b: f64) -> f64 { if a < b { 1.0 } else { 0.0 } }",
                "bg_le" => "fn bg_le(a: f64, b: f64) -> f64 { if a <= b { 1.0 } else { 0.0 } }",
                "bg_eq" => "fn bg_eq(a: f64, b: f64) -> f64 { if a == b { 1.0 } else { 0.0 } }",
                "bg_ne" => "fn bg_ne(a: f64, b: f64) -> f64 { if a != b { 1.0 } else { 0.0 } }",
                "bg_and" => "fn bg_and(a: f64, b: f64) -> f64 { if a != 0.0 && b != 0.0 { 1.0 } else { 0.0 } }",
                "bg_or" => "fn bg_or(a: f64, b: f64) -> f64 { if a != 0.0 || b != 0.0 { 1.0 } else { 0.0 } }",
                "bg_pow" => "fn bg_pow(a: f64, b: f64) -> f64 { \
                    if b == 2.0 { a * a } else if b == 3.0 { a * a * a } else if b == 0.5 { a.sqrt() } else if b == 0.25 { a.sqrt().sqrt() } \
                    else if b == -1.0 { 1.0 / a } else if b.fract() == 0.0 && b.abs() <= 64.0 { \
                    #[allow(clippy::cast_possible_truncation)] let k = b as i32; a.powi(k) } else { a.powf(b) } }",
                "bg_newton" => NEWTON_HELPER,
                "bg_newton_vec" => {
                    // long: not inlined
                    o.push_str(ALLOW);
                    o.push('\n');
                    o.push_str(NEWTON_VEC_HELPER);
                    continue;
                }
                "bg_table_segment" => "fn bg_table_segment(xs: &[f64], x: f64) -> Option<usize> { \
                    let n = xs.len(); \
                    if n < 2 || x <= xs[0] || x >= xs[n - 1] { return None; } \
                    let i = xs.partition_point(|&v| v <= x); \
                    Some(i.saturating_sub(1).min(n - 2)) }",
                "bg_table" => "fn bg_table(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    let n = xs.len(); \
                    if n == 0 { return 0.0; } \
                    match bg_table_segment(xs, x) { \
                    Some(i) => { let (x0, x1, y0, y1) = (xs[i], xs[i + 1], ys[i], ys[i + 1]); \
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0) } \
                    None if x <= xs[0] => ys[0], \
                    None => ys[n - 1], } }",
                "bg_table_slope" => "fn bg_table_slope(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    match bg_table_segment(xs, x) { \
                    Some(i) => (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]), \
                    None => 0.0, } }",
                _ => continue,
            };
            o.push_str(&inl);
            o.push_str(code);
            o.push('\n');
        }
        for &t in &used.tables {
            let Some(tab) = self.sys.arena.tables.get(t as usize) else {
                continue;
            };
            let TableData { name, xs, ys } = tab;
            let xs: Vec<String> = xs.iter().map(|&v| f64_lit(v)).collect();
            let ys: Vec<String> = ys.iter().map(|&v| f64_lit(v)).collect();
            let _ = writeln!(
                o,
                "/// Table `{}`: breakpoints.\n{ALLOW}\nstatic T{t}_XS: [f64; {}] = [{}];\n\
                 /// Table `{}`: values.\n{ALLOW}\nstatic T{t}_YS: [f64; {}] = [{}];",
                name.replace('`', "'"),
                xs.len(),
                xs.join(", "),
                name.replace('`', "'"),
                ys.len(),
                ys.join(", ")
            );
        }
        o
    }

    // ------------------------------------------------------------ bodies

    /// Statements computing `roots` (with the Newton blocks they need); the
    /// helpers and tables they call are added to `used`.
    fn body(
        &self,
        roots: &[ExprId],
        fail: Fail,
        params_only: bool,
        use_cache: bool,
        used: &mut Used,
    ) -> Body {
        let sys = self.sys;
        let nb = self.slots.len();
        // Newton blocks needed, closed under their own dependencies.
        let mut needed = vec![false; nb];
        if !params_only {
            for s in sys.arena.symbols(roots) {
                if let Sym::Unknown(k) = s {
                    if let Some(&j) = self.block_pos.get(&k) {
                        needed[j] = true;
                    }
                }
            }
            for j in (0..nb).rev() {
                if !needed[j] {
                    continue;
                }
                let (guesses, iter_roots) = self.slot_roots(j);
                let mut all = guesses;
                all.extend(iter_roots);
                for s in sys.arena.symbols(&all) {
                    if let Sym::Unknown(k) = s {
                        if let Some(&i) = self.block_pos.get(&k) {
                            if i < j {
                                needed[i] = true;
                            }
                        }
                    }
                }
            }
        }

        // Residual closures: local nodes (depending on the block's unknown)
        // and references out of the closure (those must be bound outside).
        let na = sys.arena.nodes().len();
        // Dense scratch over the arena, this thread's, reset after each use
        // (only the entries touched), so each function is O(its nodes).
        let mut sc = std::mem::take(&mut used.scratch);
        sc.fit(na);
        let Scratch {
            mut uses,
            mut seen,
            mut height,
            mut is_external,
        } = sc;
        let mut external: FxHashSet<ExprId> = FxHashSet::default();
        let mut loop_bound: Vec<(Vec<ExprId>, FxHashSet<ExprId>)> =
            vec![(Vec::new(), FxHashSet::default()); nb];
        let no_force = vec![false; 0];
        for j in 0..nb {
            if !needed[j] {
                continue;
            }
            let lvl = j as u32 + 1;
            let (_, iter_roots) = self.slot_roots(j);
            let mut local: Vec<ExprId> = Vec::new();
            let mut stack = Vec::new();
            for r in iter_roots {
                if self.is_leaf(r, use_cache) {
                    continue;
                }
                if self.level[r.idx()] == lvl {
                    uses[r.idx()] += 1;
                    stack.push(r);
                } else if !is_external[r.idx()] {
                    is_external[r.idx()] = true;
                    external.insert(r);
                }
            }
            while let Some(n) = stack.pop() {
                if seen[n.idx()] {
                    continue;
                }
                seen[n.idx()] = true;
                local.push(n);
                let (cr, m) = self.child_refs(n);
                for &(c, m) in &cr[..m] {
                    if self.is_leaf(c, use_cache) {
                        continue;
                    }
                    if self.level[c.idx()] == lvl {
                        uses[c.idx()] += m;
                        stack.push(c);
                    } else if !is_external[c.idx()] {
                        is_external[c.idx()] = true;
                        external.insert(c);
                    }
                }
            }
            order_marked(&mut local, &seen);
            let bound = self.bind_set(&local, &uses, &no_force, &mut height);
            for &n in &local {
                uses[n.idx()] = 0;
                seen[n.idx()] = false;
            }
            let set: FxHashSet<ExprId> = bound.iter().copied().collect();
            loop_bound[j] = (bound, set);
        }

        // Main flow.
        let mut main_roots: Vec<ExprId> = roots.to_vec();
        for j in (0..nb).filter(|&j| needed[j]) {
            main_roots.extend(self.slot_roots(j).0);
        }
        let mut ext_sorted: Vec<ExprId> = external.iter().copied().collect();
        ext_sorted.sort();
        main_roots.extend(ext_sorted.iter().copied());
        let mut main_nodes: Vec<ExprId> = Vec::new();
        let mut stack = Vec::new();
        for &r in &main_roots {
            if self.is_leaf(r, use_cache) {
                continue;
            }
            uses[r.idx()] += 1;
            stack.push(r);
        }
        while let Some(n) = stack.pop() {
            if seen[n.idx()] {
                continue;
            }
            seen[n.idx()] = true;
            main_nodes.push(n);
            let (cr, m) = self.child_refs(n);
            for &(c, m) in &cr[..m] {
                if !self.is_leaf(c, use_cache) {
                    uses[c.idx()] += m;
                    stack.push(c);
                }
            }
        }
        order_marked(&mut main_nodes, &seen);
        let bound = self.bind_set(&main_nodes, &uses, &is_external, &mut height);
        let coupled_read = self.coupled_read(&needed, &main_roots);
        // back to zero but for `seen`, which becomes the main flow's bound
        // marks (reset when the function is printed)
        for &n in &main_nodes {
            uses[n.idx()] = 0;
            seen[n.idx()] = false;
        }
        for &n in &external {
            is_external[n.idx()] = false;
        }
        let mut main_bound = seen;
        for &n in &bound {
            main_bound[n.idx()] = true;
        }

        let mut f = Func {
            em: self,
            use_cache,
            used: Used::default(),
            params_only,
            fail,
            main_bound,
            loop_bound,
            coupled_read,
            states: IndexSet::with_len(sys.states.len()),
            params: IndexSet::with_len(sys.params.len()),
            cached: IndexSet::with_len(self.cache_nodes.len()),
            time: false,
        };
        // about 29 bytes per `let` on chains of cells
        let mut stmts = String::with_capacity(32 * bound.len());
        let mut order: Vec<ExprId> = bound;
        order.sort_by_key(|&n| (f.em.level[n.idx()], n));
        let mut k = 0;
        for lvl in 0..=nb as u32 {
            while k < order.len() && f.em.level[order[k].idx()] == lvl {
                f.let_to(&mut stmts, order[k], Scope::Main);
                k += 1;
            }
            let j = lvl as usize;
            if j < nb && needed[j] {
                let code = match f.em.slots[j] {
                    BlockRef::Scalar(i) => f.newton(j, i),
                    BlockRef::Coupled(c) => f.coupled(j, c),
                };
                stmts.push_str(&code);
            }
        }
        let roots: Vec<String> = roots.iter().map(|&r| f.expr(r, Scope::Main)).collect();
        let mut seen = std::mem::take(&mut f.main_bound);
        for &n in &order {
            seen[n.idx()] = false;
        }
        used.merge(std::mem::take(&mut f.used));
        used.scratch = Scratch {
            uses,
            seen,
            height,
            is_external,
        };
        Body {
            stmts,
            roots,
            states: f.states.ascending(),
            params: f.params.ascending(),
            cached: f.cached.ascending(),
            time: f.time,
        }
    }

    /// The guesses of Newton block `j` (in `slots`), and the roots of its
    /// iteration (residual and derivative; residuals and ∂R/∂z).
    /// The unknowns of the needed coupled blocks that `main_roots` (the
    /// main flow's) or another needed block's iteration read; empty without
    /// a needed coupled block.
    fn coupled_read(&self, needed: &[bool], main_roots: &[ExprId]) -> FxHashSet<u32> {
        let mut read = FxHashSet::default();
        let coupled = |j: usize| matches!(self.slots[j], BlockRef::Coupled(_));
        if !(0..needed.len()).any(|j| needed[j] && coupled(j)) {
            return read;
        }
        let mut note = |roots: &[ExprId], own: Option<usize>| {
            for s in self.sys.arena.symbols(roots) {
                if let Sym::Unknown(k) = s {
                    if let Some(&j) = self.block_pos.get(&k) {
                        if coupled(j) && Some(j) != own {
                            read.insert(k);
                        }
                    }
                }
            }
        };
        note(main_roots, None);
        for j in (0..needed.len()).filter(|&j| needed[j]) {
            note(&self.slot_roots(j).1, Some(j));
        }
        read
    }

    fn slot_roots(&self, j: usize) -> (Vec<ExprId>, Vec<ExprId>) {
        match self.slots[j] {
            BlockRef::Scalar(i) => {
                let b = &self.sys.newton[i];
                (vec![b.guess], vec![b.residual, b.dresidual])
            }
            BlockRef::Coupled(c) => {
                let b = &self.sys.coupled[c];
                let iter = b.residuals.iter().chain(&b.jacobian).copied().collect();
                (b.guesses.clone(), iter)
            }
        }
    }

    /// Which of `nodes` (sorted, children first) get a `let`, in the order
    /// of `nodes`. `uses` and `forced` are dense over the arena (`forced`
    /// may be shorter: missing entries are false); `height` is dense zeroed
    /// scratch, left zeroed.
    fn bind_set(
        &self,
        nodes: &[ExprId],
        uses: &[u32],
        forced: &[bool],
        height: &mut [u32],
    ) -> Vec<ExprId> {
        let mut bound = Vec::new();
        for &n in nodes {
            let u = uses[n.idx()];
            let (cr, m) = self.child_refs(n);
            let h = 1 + cr[..m]
                .iter()
                .map(|&(c, _)| height[c.idx()])
                .max()
                .unwrap_or(0);
            let b = u > 1
                || forced.get(n.idx()).copied().unwrap_or(false)
                || matches!(self.node(n), Node::Select(..))
                || h > MAX_INLINE_DEPTH;
            if b {
                bound.push(n);
                height[n.idx()] = 0;
            } else {
                height[n.idx()] = h;
            }
        }
        for &n in nodes {
            height[n.idx()] = 0;
        }
        bound
    }
}

impl Func<'_, '_> {
    // Every node is written straight into the output buffer of its
    // statement: the precedence of an operand is known from its node
    // (`prec`) before it is printed, so nothing is printed into a `String`
    // of its own and copied into its parent's (which, along the chains of
    // up to `MAX_INLINE_DEPTH` inline nodes, copied each operand once per
    // level).

    /// The precedence of `id` as written by `expr_to` in `scope`.
    fn prec(&self, id: ExprId, scope: Scope) -> Prec {
        if self.em.is_leaf(id, self.use_cache) {
            return self.leaf_prec(id);
        }
        if self.is_bound(id, scope) {
            return Prec::Atom;
        }
        self.inline_prec(id)
    }

    /// The precedence of a leaf as written by `leaf_to`: a negative literal
    /// is a unary minus.
    fn leaf_prec(&self, id: ExprId) -> Prec {
        if self.em.cached(id, self.use_cache).is_some() {
            return Prec::Atom;
        }
        match self.em.node(id) {
            Node::Const(b) if lit_is_negative(f64::from_bits(b)) => Prec::Unary,
            _ => Prec::Atom,
        }
    }

    /// The precedence of a node's expression as written by `inline_to`.
    fn inline_prec(&self, id: ExprId) -> Prec {
        match self.em.node(id) {
            Node::Const(_) | Node::Sym(_) => self.leaf_prec(id),
            Node::F1(F1::Neg, _) => Prec::Unary,
            Node::F2(F2::Add | F2::Sub, _, _) => Prec::Add,
            Node::F2(F2::Mul | F2::Div, _, _) => Prec::Mul,
            Node::F2(F2::Pow, _, b) => match self.em.sys.arena.as_const(b) {
                Some(c) if c == 2.0 || c == 3.0 || c == -1.0 => Prec::Mul,
                _ => Prec::Atom,
            },
            Node::Select(..) => Prec::If,
            Node::F1(..) | Node::F2(..) | Node::Table(..) | Node::TableSlope(..) => Prec::Atom,
        }
    }

    fn leaf_to(&mut self, out: &mut String, id: ExprId) {
        if let Some(k) = self.em.cached(id, self.use_cache) {
            self.cached.insert(k as u32);
            push_tagged(out, 'c', k as u64);
            return;
        }
        match self.em.node(id) {
            Node::Const(_) => out.push_str(&self.em.lits[&id]),
            Node::Sym(s) if self.params_only && !matches!(s, Sym::Param(_)) => {
                out.push_str("0.0");
            }
            Node::Sym(Sym::State(i)) => {
                self.states.insert(i);
                push_tagged(out, 's', u64::from(i));
            }
            Node::Sym(Sym::Param(i)) => {
                self.params.insert(i);
                push_tagged(out, 'p', u64::from(i));
            }
            Node::Sym(Sym::Time) => {
                self.time = true;
                out.push('t');
            }
            Node::Sym(Sym::Unknown(k)) => {
                if self.em.block_pos.contains_key(&k) {
                    push_tagged(out, 'z', u64::from(k));
                } else {
                    out.push_str("f64::NAN");
                }
            }
            _ => unreachable!("not a leaf"),
        }
    }

    fn is_bound(&self, id: ExprId, scope: Scope) -> bool {
        match scope {
            Scope::Loop(j) if self.em.level[id.idx()] == j as u32 + 1 => {
                self.loop_bound[j].1.contains(&id)
            }
            _ => self.main_bound[id.idx()],
        }
    }

    /// A node as an operand: its name, a leaf, or its inline expression.
    fn expr_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        if self.em.is_leaf(id, self.use_cache) {
            self.leaf_to(out, id);
        } else if self.is_bound(id, scope) {
            push_tagged(out, 'v', u64::from(id.0));
        } else {
            self.inline_to(out, id, scope);
        }
    }

    /// [`Func::expr_to`] into a new string.
    fn expr(&mut self, id: ExprId, scope: Scope) -> String {
        let mut s = String::new();
        self.expr_to(&mut s, id, scope);
        s
    }

    /// An operand, in parentheses when `paren(its precedence)`.
    fn operand_to(
        &mut self,
        out: &mut String,
        id: ExprId,
        scope: Scope,
        paren: impl Fn(Prec) -> bool,
    ) {
        if paren(self.prec(id, scope)) {
            out.push('(');
            self.expr_to(out, id, scope);
            out.push(')');
        } else {
            self.expr_to(out, id, scope);
        }
    }

    /// A method receiver.
    fn recv_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        if self.em.cached(id, self.use_cache).is_some() {
            self.leaf_to(out, id);
            return;
        }
        if let Node::Const(b) = self.em.node(id) {
            let v = f64::from_bits(b);
            if !v.is_finite() {
                push_f64_lit(out, v);
            } else if v < 0.0 || (v == 0.0 && v.is_sign_negative()) {
                out.push_str("(-");
                push_f64_lit(out, -v);
                out.push_str("_f64)");
            } else {
                push_f64_lit(out, v);
                out.push_str("_f64");
            }
            return;
        }
        if self.em.no_sym[id.idx()] && !self.is_bound(id, scope) {
            // unfolded constant arithmetic (`1.0 / 0.0`): give it a type
            out.push_str("f64::from(");
            self.expr_to(out, id, scope);
            out.push(')');
        } else {
            self.operand_to(out, id, scope, |p| p != Prec::Atom);
        }
    }

    /// `a op b`, operands parenthesised as needed.
    fn bin_to(
        &mut self,
        out: &mut String,
        op: &str,
        prec: Prec,
        a: ExprId,
        b: ExprId,
        scope: Scope,
    ) {
        self.operand_to(out, a, scope, |p| p < prec);
        out.push(' ');
        out.push_str(op);
        out.push(' ');
        self.operand_to(out, b, scope, |p| p <= prec);
    }

    /// Comma-separated operands.
    fn args_to(&mut self, out: &mut String, args: &[ExprId], scope: Scope) {
        for (i, &x) in args.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            self.expr_to(out, x, scope);
        }
    }

    fn call_to(&mut self, out: &mut String, name: &'static str, args: &[ExprId], scope: Scope) {
        self.used.helpers.insert(name);
        out.push_str(name);
        out.push('(');
        self.args_to(out, args, scope);
        out.push(')');
    }

    fn method_to(&mut self, out: &mut String, m: &str, a: ExprId, args: &[ExprId], scope: Scope) {
        self.recv_to(out, a, scope);
        out.push('.');
        out.push_str(m);
        out.push('(');
        self.args_to(out, args, scope);
        out.push(')');
    }

    /// A condition `c != 0`, as a `bool` expression.
    fn cond_to(&mut self, out: &mut String, c: ExprId, scope: Scope) {
        let if_paren = |p| p == Prec::If;
        if !self.em.is_leaf(c, self.use_cache)
            && !self.is_bound(c, scope)
            && self.em.is_comparison(c)
        {
            if let Node::F2(f, a, b) = self.em.node(c) {
                let op = match f {
                    F2::Lt => " < ",
                    F2::Le => " <= ",
                    F2::Eq => " == ",
                    _ => " != ",
                };
                self.operand_to(out, a, scope, if_paren);
                out.push_str(op);
                self.operand_to(out, b, scope, if_paren);
                return;
            }
        }
        self.operand_to(out, c, scope, if_paren);
        out.push_str(" != 0.0");
    }

    /// The expression of a node (not its name).
    fn inline_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        match self.em.node(id) {
            Node::Const(_) | Node::Sym(_) => self.leaf_to(out, id),
            Node::F1(f, a) => match f {
                F1::Neg => {
                    out.push('-');
                    self.operand_to(out, a, scope, |p| p != Prec::Atom);
                }
                F1::Abs => self.method_to(out, "abs", a, &[], scope),
                F1::Sign => self.call_to(out, "bg_sign", &[a], scope),
                F1::Tanh => self.method_to(out, "tanh", a, &[], scope),
                F1::Sqrt => self.method_to(out, "sqrt", a, &[], scope),
                F1::Exp => self.method_to(out, "exp", a, &[], scope),
                F1::Ln => self.method_to(out, "ln", a, &[], scope),
                F1::Sin => self.method_to(out, "sin", a, &[], scope),
                F1::Cos => self.method_to(out, "cos", a, &[], scope),
                F1::Tan => self.method_to(out, "tan", a, &[], scope),
                F1::Atan => self.method_to(out, "atan", a, &[], scope),
                F1::Not => self.call_to(out, "bg_not", &[a], scope),
            },
            Node::F2(f, a, b) => match f {
                F2::Add => self.bin_to(out, "+", Prec::Add, a, b, scope),
                F2::Sub => self.bin_to(out, "-", Prec::Add, a, b, scope),
                F2::Mul => self.bin_to(out, "*", Prec::Mul, a, b, scope),
                F2::Div => self.bin_to(out, "/", Prec::Mul, a, b, scope),
                F2::Pow => self.pow_to(out, a, b, scope),
                F2::Min => self.method_to(out, "min", a, &[b], scope),
                F2::Max => self.method_to(out, "max", a, &[b], scope),
                F2::Atan2 => self.method_to(out, "atan2", a, &[b], scope),
                F2::Lt => self.call_to(out, "bg_lt", &[a, b], scope),
                F2::Le => self.call_to(out, "bg_le", &[a, b], scope),
                F2::Eq => self.call_to(out, "bg_eq", &[a, b], scope),
                F2::Ne => self.call_to(out, "bg_ne", &[a, b], scope),
                F2::And => self.call_to(out, "bg_and", &[a, b], scope),
                F2::Or => self.call_to(out, "bg_or", &[a, b], scope),
            },
            Node::Select(c, a, b) => {
                out.push_str("if ");
                self.cond_to(out, c, scope);
                out.push_str(" { ");
                self.expr_to(out, a, scope);
                out.push_str(" } else { ");
                self.expr_to(out, b, scope);
                out.push_str(" }");
            }
            Node::Table(t, a) | Node::TableSlope(t, a) => {
                let slope = matches!(self.em.node(id), Node::TableSlope(..));
                let name = if slope { "bg_table_slope" } else { "bg_table" };
                self.used.tables.insert(t);
                self.used.helpers.insert("bg_table_segment");
                self.used.helpers.insert(name);
                let _ = write!(out, "{name}(&T{t}_XS, &T{t}_YS, ");
                self.expr_to(out, a, scope);
                out.push(')');
            }
        }
    }

    /// `a^b` exactly as `pow_eval`, the branch chosen at emit time for a
    /// constant exponent. (`a` of `a^2` and `a^3` is a leaf or bound: it is
    /// read more than once, so writing it twice is cheap.)
    fn pow_to(&mut self, out: &mut String, a: ExprId, b: ExprId, scope: Scope) {
        let Some(c) = self.em.sys.arena.as_const(b) else {
            return self.call_to(out, "bg_pow", &[a, b], scope);
        };
        if c == 2.0 || c == 3.0 {
            self.operand_to(out, a, scope, |p| p < Prec::Mul);
            out.push_str(" * ");
            self.operand_to(out, a, scope, |p| p <= Prec::Mul);
            if c == 3.0 {
                out.push_str(" * ");
                self.operand_to(out, a, scope, |p| p <= Prec::Mul);
            }
        } else if c == 0.5 {
            self.method_to(out, "sqrt", a, &[], scope);
        } else if c == -1.0 {
            out.push_str("1.0 / ");
            self.operand_to(out, a, scope, |p| p <= Prec::Mul);
        } else if c.fract() == 0.0 && c.abs() <= 64.0 {
            self.recv_to(out, a, scope);
            let _ = write!(out, ".powi({})", c as i32);
        } else {
            self.recv_to(out, a, scope);
            out.push_str(".powf(");
            push_f64_lit(out, c);
            out.push(')');
        }
    }

    /// `let v<id>: f64 = <expression>;` and a newline.
    fn let_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        out.push_str("let ");
        push_tagged(out, 'v', u64::from(id.0));
        out.push_str(": f64 = ");
        self.inline_to(out, id, scope);
        out.push_str(";\n");
    }

    /// The Newton iteration of block `j` (`sys.newton[i]`), as in `eval::Compiled`.
    fn newton(&mut self, j: usize, i: usize) -> String {
        let b = self.em.sys.newton[i].clone();
        let k = b.unknown;
        let lvl = j as u32 + 1;
        // the residual closure: local lets (children first), then (R, R')
        let local = self.loop_bound[j].0.clone();
        let mut body = String::new();
        for n in local {
            debug_assert_eq!(self.em.level[n.idx()], lvl);
            self.let_to(&mut body, n, Scope::Loop(j));
        }
        let r = self.expr(b.residual, Scope::Loop(j));
        let dr = self.expr(b.dresidual, Scope::Loop(j));
        let guess = self.expr(b.guess, Scope::Main);
        let name = fmt_lit_body(&b.name);
        self.used.helpers.insert("bg_newton");
        let fail = match self.fail {
            Fail::Err => {
                self.time = true;
                format!(
                    "return Err({}::RhsError::Recoverable(format!(\"Newton iteration for {name} did not converge at t = {{t}}: |R| = {{:e}} at z = {{:e}}, dR/dz = {{:e}}\", r[1], r[0], r[2])))",
                    self.em.rt
                )
            }
            Fail::None => "return None".to_string(),
        };
        let pat = if self.fail == Fail::Err {
            "Err(r)"
        } else {
            "Err(_)"
        };
        format!(
            "let z{k} = match bg_newton({guess}, |z{k}: f64| {{ {body} ({r}, {dr}) }}) {{ Ok(z) => z, {pat} => {fail}, }};\n"
        )
    }
}

impl Func<'_, '_> {
    /// The Newton iteration of the coupled block `j` (`sys.coupled[c]`), by
    /// `bg_newton_vec`, as in `eval::Compiled`.
    fn coupled(&mut self, j: usize, c: usize) -> String {
        let b = self.em.sys.coupled[c].clone();
        let m = b.unknowns.len();
        let lvl = j as u32 + 1;
        let local = self.loop_bound[j].0.clone();
        let mut body = String::new();
        for (i, &u) in b.unknowns.iter().enumerate() {
            let _ = writeln!(body, "let z{u}: f64 = zv[{i}];");
        }
        for n in local {
            debug_assert_eq!(self.em.level[n.idx()], lvl);
            self.let_to(&mut body, n, Scope::Loop(j));
        }
        for (i, &r) in b.residuals.iter().enumerate() {
            let e = self.expr(r, Scope::Loop(j));
            let _ = writeln!(body, "rv[{i}] = {e};");
        }
        for (i, &d) in b.jacobian.iter().enumerate() {
            let e = self.expr(d, Scope::Loop(j));
            let _ = writeln!(body, "jv[{i}] = {e};");
        }
        let guesses: Vec<String> = b
            .guesses
            .iter()
            .map(|&g| self.expr(g, Scope::Main))
            .collect();
        let names = fmt_lit_body(&b.names.join(", "));
        self.used.helpers.insert("bg_newton_vec");
        let zb = format!("zb{}", b.unknowns[0]);
        let fail = match self.fail {
            Fail::Err => {
                self.time = true;
                format!(
                    "return Err({}::RhsError::Recoverable(format!(\"Newton iteration for the coupled loop ({names}) did not converge at t = {{t}}: ‖R‖ = {{norm:e}} at z = [{{}}]\", {zb}.iter().map(|v| format!(\"{{v:e}}\")).collect::<Vec<_>>().join(\", \"))))",
                    self.em.rt
                )
            }
            Fail::None => "return None".to_string(),
        };
        let pat = if self.fail == Fail::Err {
            "Err(norm)"
        } else {
            "Err(_)"
        };
        let nw = 2 * m * m + 4 * m;
        let u0 = b.unknowns[0];
        // the scratch of a large block on the heap, as large dense Jacobians
        let work = if nw > MAX_STACK_JACOBIAN {
            format!("let mut wb{u0}: Vec<f64> = vec![0.0; {nw}];")
        } else {
            format!("let mut wb{u0}: [f64; {nw}] = [0.0; {nw}];")
        };
        let mut out = format!(
            "let mut {zb}: [f64; {m}] = [{}];\n{work}\n\
             match bg_newton_vec(&mut {zb}, &mut wb{u0}, |zv: &[f64], rv: &mut [f64], jv: &mut [f64]| {{ {body} }}) {{ Ok(()) => {{}} {pat} => {fail}, }}\n",
            guesses.join(", "),
        );
        // the solution, as far as the rest of the function reads it
        for (i, &u) in b.unknowns.iter().enumerate() {
            if self.coupled_read.contains(&u) {
                let _ = writeln!(out, "let z{u}: f64 = {zb}[{i}];");
            }
        }
        out
    }
}
