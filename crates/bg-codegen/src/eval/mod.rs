//! Direct evaluation of an [`EquationSystem`] (used by `bgc run`, no Rust
//! toolchain needed).
//!
//! The expression DAG is compiled once into flat register programs: a
//! `Vec<Instr>` of small `Copy` instructions over one `f64` register file,
//! with every operand a `u32` register index. The layout of the register
//! file is
//!
//! | registers            | contents                                        |
//! |----------------------|-------------------------------------------------|
//! | `0 .. n`             | the states `y` (copied in at each call)         |
//! | `n`                  | time `t`                                        |
//! | next                 | the Newton unknowns                             |
//! | next                 | the parameters                                  |
//! | next                 | the constants                                   |
//! | next                 | hoisted parameter-only subexpressions           |
//! | rest                 | one register per time/state dependent node      |
//!
//! Constants and parameter-only subexpressions are evaluated once, at
//! construction and whenever a parameter changes (the *hoist* program), never
//! per call. Everything that depends on states, time or Newton unknowns is
//! split into segments, each holding exactly the nodes its roots need:
//!
//! - per Newton block, a *pre* segment (the nodes of residual, derivative and
//!   guess that do not depend on the block's own unknown, run once) and an
//!   *iter* segment (the nodes that do, run at every Newton step); a coupled
//!   block likewise, over its residuals, ∂R/∂z and all of its unknowns,
//!   iterated by [`bg_runtime::newton::coupled`] (which the code the Rust
//!   emitter writes calls too);
//! - the right-hand side, the outputs, the Jacobian and the energy each get a
//!   segment that reuses the Newton registers and computes everything else it
//!   needs itself (so no work is spent on nodes it does not use); the energy
//!   one only when [`Options::energy`] asks for it (`bgc run --energy`).
//!
//! The scalar semantics are exactly those of [`f1_eval`], [`f2_eval`],
//! [`pow_eval`] and [`TableData`] (fused instructions round each operation
//! separately, as the unfused expression does), so results agree bit for bit
//! with [`Arena::eval`](crate::expr::Arena::eval). `Select` is eager: both
//! branches are computed and the selected value is picked, so a NaN in the
//! branch not taken does not leak.

use std::cell::RefCell;

use rustc_hash::FxHashMap;

use bg_runtime::{newton, Energy, Model, RhsError};

use crate::expr::{f1_eval, f2_eval, pow_eval, ExprId, Node, Sym, TableData, F1, F2};
use crate::system::{BlockRef, EquationSystem};

mod builder;
mod emit;
mod instr;
mod layout;
mod model;
mod solve;

use instr::*;

/// A Newton block, compiled.
#[derive(Clone, Debug)]
struct NewtonProg {
    name: String,
    /// Register of the unknown.
    z: u32,
    guess: u32,
    res: u32,
    dres: u32,
    /// Nodes not depending on the unknown (run once per evaluation).
    pre: Vec<Instr>,
    /// Nodes depending on the unknown (run at every step).
    iter: Vec<Instr>,
}

/// A coupled block, compiled.
#[derive(Clone, Debug)]
struct CoupledProg {
    /// The unknowns' names, for failure messages.
    names: String,
    /// Registers of the unknowns, their guesses, the residuals and ∂R/∂z
    /// (row-major).
    z: Vec<u32>,
    guess: Vec<u32>,
    res: Vec<u32>,
    jac: Vec<u32>,
    /// Nodes not depending on the block's unknowns (run once per evaluation).
    pre: Vec<Instr>,
    /// Nodes depending on them (run at every step).
    iter: Vec<Instr>,
}

/// A segment: a program and the registers holding its results.
#[derive(Clone, Debug, Default)]
struct Segment {
    prog: Vec<Instr>,
    out: Vec<u32>,
}

/// A program and the `(index, register)` entries it writes: for the
/// Jacobian, index `row * n + col` (each `(row, col)` once, in the order of
/// `EquationSystem::jacobian`); for ∂f/∂t, the state.
type EntryProg = (Vec<Instr>, Vec<(usize, u32)>);

/// Sizes of the compiled programs (for reports and tuning).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ProgramStats {
    /// Size of the register file.
    pub registers: usize,
    /// Instructions run once per parameter change.
    pub hoisted: usize,
    /// Instructions run once per evaluation before the Newton steps.
    pub newton_pre: usize,
    /// Instructions run at every Newton step.
    pub newton_iter: usize,
    /// Instructions of the right-hand side.
    pub rhs: usize,
    /// Instructions of the outputs.
    pub outputs: usize,
    /// Instructions of the analytic Jacobian.
    pub jacobian: usize,
    /// Instructions of the energy terms.
    pub energy: usize,
}

/// An [`EquationSystem`] compiled for direct evaluation; implements
/// [`bg_runtime::Model`].
#[derive(Clone, Debug)]
pub struct Compiled {
    name: String,
    state_names: Names,
    output_names: Names,
    param_names: Vec<String>,
    param_derived: Vec<bool>,
    n: usize,
    time_reg: u32,
    param_base: u32,
    params: Vec<f64>,
    tables: Vec<TableData>,
    hoist: Vec<Instr>,
    init: Segment,
    newton: Vec<NewtonProg>,
    coupled: Vec<CoupledProg>,
    /// Solution order of `newton` and `coupled`.
    order: Vec<BlockRef>,
    rhs: Segment,
    outputs: Segment,
    jac: Option<EntryProg>,
    /// ∂f/∂t: the program and its `(state, register)` entries that are not
    /// identically 0 (with the Jacobian only).
    dfdt: Option<EntryProg>,
    /// The structural pattern where there is no analytic Jacobian.
    pattern: Option<Vec<(usize, usize)>>,
    energy: Option<Segment>,
    disc: Vec<u32>,
    regs: RefCell<Vec<f64>>,
}

/// What [`compile_with`] compiles besides the state equations, the
/// outputs, the initial values and the Jacobian.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// The energy bookkeeping, for [`Model::energy`] (which returns `None`
    /// without it). On by default; `bgc run` asks for it with `--energy`
    /// only, as the program of the three sums is as long as the right-hand
    /// side's (a third of the set-up of a 100,000-cell chain).
    pub energy: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { energy: true }
    }
}

/// Names in one buffer: a `Vec<String>` is an allocation per name (200,000
/// of them, 6.7 ms of the set-up of a 100,000-cell chain), and
/// [`Model::state_names`] hands out a copy anyway.
#[derive(Clone, Debug, Default)]
struct Names {
    text: String,
    ends: Vec<u32>,
}

impl Names {
    fn new<'s>(names: impl ExactSizeIterator<Item = &'s str>) -> Names {
        // one pass over the names (a first one to size the buffer exactly
        // streamed the states' records twice); 16 bytes a name to start with
        let mut text = String::with_capacity(16 * names.len());
        let ends = names
            .map(|x| {
                text.push_str(x);
                text.len() as u32
            })
            .collect();
        Names { text, ends }
    }

    fn to_vec(&self) -> Vec<String> {
        let mut start = 0;
        self.ends
            .iter()
            .map(|&end| {
                let x = self.text[start..end as usize].to_string();
                start = end as usize;
                x
            })
            .collect()
    }
}

/// Compile an equation system with its default parameter values.
pub fn compile(sys: &EquationSystem) -> Compiled {
    with_params(sys, &sys.param_values())
}

/// Compile an equation system with the given parameter values, indexed like
/// `sys.params` (missing trailing values take their defaults; values of
/// derived parameters are ignored, as those are inlined).
pub fn with_params(sys: &EquationSystem, params: &[f64]) -> Compiled {
    compile_with(sys, params, Options::default())
}

/// [`with_params`] with the choice of what else to compile.
pub fn compile_with(sys: &EquationSystem, params: &[f64], opts: Options) -> Compiled {
    Builder::new(sys, opts).build(params)
}

impl Compiled {
    /// Current parameter values, indexed like `EquationSystem::params`.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// Set one base parameter by name and recompute the hoisted constants.
    /// A derived parameter is refused: derivation inlined its definition, so
    /// the program has no slot for it (set it on the model's parameter
    /// table, [`bg_lang::params::set_param`], and derive again).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), String> {
        let i = self
            .param_names
            .iter()
            .position(|p| p == name)
            .ok_or_else(|| format!("unknown parameter `{name}`"))?;
        if self.param_derived[i] {
            return Err(format!(
                "parameter `{name}` is derived from other parameters; set those instead"
            ));
        }
        self.params[i] = value;
        self.rehoist();
        Ok(())
    }

    /// Set all parameter values (indexed like `EquationSystem::params`) and
    /// recompute the hoisted constants.
    pub fn set_params(&mut self, values: &[f64]) {
        for (p, &v) in self.params.iter_mut().zip(values) {
            *p = v;
        }
        self.rehoist();
    }

    /// Sizes of the compiled programs.
    pub fn stats(&self) -> ProgramStats {
        ProgramStats {
            registers: self.regs.borrow().len(),
            hoisted: self.hoist.len(),
            newton_pre: self.newton.iter().map(|b| b.pre.len()).sum::<usize>()
                + self.coupled.iter().map(|b| b.pre.len()).sum::<usize>(),
            newton_iter: self.newton.iter().map(|b| b.iter.len()).sum::<usize>()
                + self.coupled.iter().map(|b| b.iter.len()).sum::<usize>(),
            rhs: self.rhs.prog.len(),
            outputs: self.outputs.prog.len(),
            jacobian: self.jac.as_ref().map_or(0, |j| j.0.len()),
            energy: self.energy.as_ref().map_or(0, |e| e.prog.len()),
        }
    }

    fn rehoist(&mut self) {
        let r = self.regs.get_mut();
        let base = self.param_base as usize;
        r[base..base + self.params.len()].copy_from_slice(&self.params);
        run(&self.hoist, r, &self.tables);
    }
}

/// Compiles the DAG of one system.
struct Builder<'a> {
    sys: &'a EquationSystem,
    opts: Options,
    nodes: &'a [Node],
    /// Register of each reachable node (`u32::MAX` when unreachable).
    reg: Vec<u32>,
    /// Marks per node, one byte for all (the walks read one array where
    /// they read five): what the node is ([`HELD`], and [`USED`] and
    /// [`MULTI`] for its number of uses: over all roots, then within each
    /// segment, see [`Builder::collect_apart`]), and the scratch marks
    /// [`MARK`] and [`SKIP`] (fusion, within one [`Builder::emit`]),
    /// [`PICKED`] ([`Builder::collect_apart`]'s nodes of the list being
    /// gathered) and [`DEP`], all clear between calls, and [`DONE`].
    flags: Vec<u8>,
    /// Scratch of [`Builder::collect_apart`] (its walk's stack and the
    /// nodes it visited), kept between calls.
    stack: Vec<u32>,
    seen: Vec<u32>,
}

/// [`Builder::collect`] orders a list by scanning the id range it spans
/// when that range is at most this many times the list's length (a
/// sequential pass over bytes), by sorting otherwise.
const SCAN_SPAN: usize = 16;

/// [`Builder::flags`]: in the list being emitted.
const MARK: u8 = 1;
/// [`Builder::flags`]: fused into its consumer (no instruction of its own).
const SKIP: u8 = 2;
/// [`Builder::flags`]: gathered by the current [`Builder::collect_apart`].
const PICKED: u8 = 4;
/// [`Builder::flags`]: in a Newton block's program already (the later
/// programs do not compute it again).
const DONE: u8 = 8;
/// [`Builder::flags`]: depends on the unknowns of the Newton block being
/// split (cleared after each block: one array for all blocks, where an
/// array per block made the set-up quadratic in the number of blocks).
const DEP: u8 = 16;
/// [`Builder::flags`]: reached and not computed by the programs: a leaf (a
/// register of its own) or a parameter-only operation (hoisted).
const HELD: u8 = 32;
/// [`Builder::flags`]: used once at least (a parent edge or a root).
const USED: u8 = 64;
/// [`Builder::flags`]: used twice at least.
const MULTI: u8 = 128;

/// One more use of a node, in its [`Builder::flags`].
fn count_use(f: &mut u8) {
    *f |= if *f & USED != 0 { MULTI } else { USED };
}

/// Used exactly once (fusable into its consumer).
fn used_once(f: u8) -> bool {
    f & (USED | MULTI) == USED
}

fn children(n: Node, mut f: impl FnMut(ExprId)) {
    match n {
        Node::Const(_) | Node::Sym(_) => {}
        Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => f(a),
        Node::F2(_, a, b) => {
            f(a);
            f(b)
        }
        Node::Select(c, a, b) => {
            f(c);
            f(a);
            f(b)
        }
    }
}
