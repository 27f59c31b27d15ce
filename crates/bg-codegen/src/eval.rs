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
//!   iterated by `bg_newton_vec` (`newton_vec.rs`, the source the Rust
//!   emitter writes into generated code);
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

use bg_lang::fxhash::FxHashMap as HashMap;

use bg_runtime::{Energy, Model, RhsError};

use crate::expr::{f1_eval, f2_eval, pow_eval, ExprId, Node, Sym, TableData, F1, F2};
use crate::system::{BlockRef, EquationSystem};

include!("newton_vec.rs");

/// Maximum number of Newton steps per block and evaluation.
const NEWTON_MAX_ITER: usize = 60;
/// Step halvings tried when the residual grows.
const NEWTON_MAX_HALVINGS: usize = 4;
/// Relative step tolerance of the Newton iteration.
const NEWTON_TOL: f64 = 1e-12;

/// One register-machine instruction: `d` is the destination register, the
/// other `u32`s are operand registers (or a table index where noted).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Instr {
    Add(u32, u32, u32),
    Sub(u32, u32, u32),
    Mul(u32, u32, u32),
    Div(u32, u32, u32),
    /// `d = a * b + c`
    MulAdd(u32, u32, u32, u32),
    /// `d = a * b - c`
    MulSub(u32, u32, u32, u32),
    /// `d = c - a * b`
    SubMul(u32, u32, u32, u32),
    /// `d = -(a * b)`
    NegMul(u32, u32, u32),
    /// `d = a * b / c`
    MulDiv(u32, u32, u32, u32),
    /// `d = -a`
    Neg(u32, u32),
    /// `d = sqrt(a)`
    Sqrt(u32, u32),
    /// `d = sqrt(sqrt(a))` (the orifice law's fourth root)
    Sqrt2(u32, u32),
    /// `d = a * a`
    Sq(u32, u32),
    /// `d = a * a * a`
    Cube(u32, u32),
    /// `d = 1 / a`
    Recip(u32, u32),
    /// `d = a.powi(k)`
    Powi(u32, u32, i32),
    /// `d = a.powf(b)` (exponent a constant that is not a small integer)
    Powf(u32, u32, u32),
    /// `d = pow_eval(a, b)` (exponent not constant)
    Pow(u32, u32, u32),
    F1(F1, u32, u32),
    /// `d = a.max(b)`, `d = a.min(b)` (valve openings and saturations: a
    /// dispatch of their own, not through `f2_eval`'s)
    Max(u32, u32, u32),
    Min(u32, u32, u32),
    /// Remaining two-argument functions, through `f2_eval`.
    F2(F2, u32, u32, u32),
    /// `d = if c != 0 { a } else { b }`
    Select(u32, u32, u32, u32),
    /// `d = tables[t].eval(a)`
    Table(u32, u32, u32),
    /// `d = tables[t].slope(a)`
    TableSlope(u32, u32, u32),
}

#[inline(always)]
fn run(prog: &[Instr], r: &mut [f64], tables: &[TableData]) {
    for &ins in prog {
        match ins {
            Instr::Add(d, a, b) => r[d as usize] = r[a as usize] + r[b as usize],
            Instr::Sub(d, a, b) => r[d as usize] = r[a as usize] - r[b as usize],
            Instr::Mul(d, a, b) => r[d as usize] = r[a as usize] * r[b as usize],
            Instr::Div(d, a, b) => r[d as usize] = r[a as usize] / r[b as usize],
            Instr::MulAdd(d, a, b, c) => {
                r[d as usize] = r[a as usize] * r[b as usize] + r[c as usize]
            }
            Instr::MulSub(d, a, b, c) => {
                r[d as usize] = r[a as usize] * r[b as usize] - r[c as usize]
            }
            Instr::SubMul(d, a, b, c) => {
                r[d as usize] = r[c as usize] - r[a as usize] * r[b as usize]
            }
            Instr::NegMul(d, a, b) => r[d as usize] = -(r[a as usize] * r[b as usize]),
            Instr::MulDiv(d, a, b, c) => {
                r[d as usize] = r[a as usize] * r[b as usize] / r[c as usize]
            }
            Instr::Neg(d, a) => r[d as usize] = -r[a as usize],
            Instr::Sqrt(d, a) => r[d as usize] = r[a as usize].sqrt(),
            Instr::Sqrt2(d, a) => r[d as usize] = r[a as usize].sqrt().sqrt(),
            Instr::Sq(d, a) => {
                let x = r[a as usize];
                r[d as usize] = x * x
            }
            Instr::Cube(d, a) => {
                let x = r[a as usize];
                r[d as usize] = x * x * x
            }
            Instr::Recip(d, a) => r[d as usize] = 1.0 / r[a as usize],
            Instr::Powi(d, a, k) => r[d as usize] = r[a as usize].powi(k),
            Instr::Powf(d, a, b) => r[d as usize] = r[a as usize].powf(r[b as usize]),
            Instr::Pow(d, a, b) => r[d as usize] = pow_eval(r[a as usize], r[b as usize]),
            Instr::F1(f, d, a) => r[d as usize] = f1_eval(f, r[a as usize]),
            Instr::Max(d, a, b) => r[d as usize] = r[a as usize].max(r[b as usize]),
            Instr::Min(d, a, b) => r[d as usize] = r[a as usize].min(r[b as usize]),
            Instr::F2(f, d, a, b) => r[d as usize] = f2_eval(f, r[a as usize], r[b as usize]),
            Instr::Select(d, c, a, b) => {
                r[d as usize] = if r[c as usize] != 0.0 {
                    r[a as usize]
                } else {
                    r[b as usize]
                }
            }
            Instr::Table(d, t, a) => r[d as usize] = tables[t as usize].eval(r[a as usize]),
            Instr::TableSlope(d, t, a) => r[d as usize] = tables[t as usize].slope(r[a as usize]),
        }
    }
}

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
    pub rhs: usize,
    pub outputs: usize,
    pub jacobian: usize,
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

    #[inline]
    fn load(&self, r: &mut [f64], t: f64, y: &[f64]) {
        r[..self.n].copy_from_slice(&y[..self.n]);
        r[self.time_reg as usize] = t;
    }

    fn solve_newton(&self, r: &mut [f64], t: f64) -> Result<(), RhsError> {
        if !self.coupled.is_empty() {
            for &b in &self.order {
                match b {
                    BlockRef::Scalar(i) => self.solve_scalar(&self.newton[i], r, t)?,
                    BlockRef::Coupled(i) => self.solve_coupled(&self.coupled[i], r, t)?,
                }
            }
            return Ok(());
        }
        for b in &self.newton {
            self.solve_scalar(b, r, t)?;
        }
        Ok(())
    }

    /// One coupled block by `bg_newton_vec`, as the generated code solves it.
    fn solve_coupled(&self, b: &CoupledProg, r: &mut [f64], t: f64) -> Result<(), RhsError> {
        run(&b.pre, r, &self.tables);
        let m = b.z.len();
        // the iterate and the scratch on the stack for small blocks (this
        // runs at every evaluation), on the heap beyond
        const SMALL: usize = 8;
        let (mut z_small, mut w_small) = ([0.0; SMALL], [0.0; 2 * SMALL * SMALL + 4 * SMALL]);
        let (mut z_heap, mut w_heap) = (Vec::new(), Vec::new());
        let (z, work): (&mut [f64], &mut [f64]) = if m <= SMALL {
            (&mut z_small[..m], &mut w_small[..2 * m * m + 4 * m])
        } else {
            z_heap.resize(m, 0.0);
            w_heap.resize(2 * m * m + 4 * m, 0.0);
            (&mut z_heap, &mut w_heap)
        };
        for (zi, &g) in z.iter_mut().zip(&b.guess) {
            *zi = r[g as usize];
        }
        let result = bg_newton_vec(z, work, |z, res, jac| {
            for (&zr, &v) in b.z.iter().zip(z) {
                r[zr as usize] = v;
            }
            run(&b.iter, r, &self.tables);
            for (x, &k) in res.iter_mut().zip(&b.res) {
                *x = r[k as usize];
            }
            for (x, &k) in jac.iter_mut().zip(&b.jac) {
                *x = r[k as usize];
            }
        });
        result.map_err(|norm| {
            let z: Vec<String> = z.iter().map(|v| format!("{v:e}")).collect();
            RhsError::Recoverable(format!(
                "Newton iteration for the coupled loop ({}) did not converge at t = {t}: ‖R‖ = {norm:e} at z = [{}]",
                b.names,
                z.join(", ")
            ))
        })
    }

    fn solve_scalar(&self, b: &NewtonProg, r: &mut [f64], t: f64) -> Result<(), RhsError> {
        {
            run(&b.pre, r, &self.tables);
            let (zr, rr, dr) = (b.z as usize, b.res as usize, b.dres as usize);
            let eval = |r: &mut [f64], z: f64| {
                r[zr] = z;
                run(&b.iter, r, &self.tables);
                (r[rr], r[dr])
            };
            let mut z = r[b.guess as usize];
            let (mut res, mut dres) = eval(r, z);
            let mut converged = false;
            for _ in 0..NEWTON_MAX_ITER {
                if !res.is_finite() || !z.is_finite() {
                    break;
                }
                if res == 0.0 {
                    converged = true;
                    break;
                }
                let step = res / dres;
                if !step.is_finite() {
                    break;
                }
                let mut lambda = 1.0;
                let mut halvings = 0;
                let (zn, rn, dn) = loop {
                    let zn = z - lambda * step;
                    let (rn, dn) = eval(r, zn);
                    if (rn.is_finite() && rn.abs() <= res.abs()) || halvings == NEWTON_MAX_HALVINGS
                    {
                        break (zn, rn, dn);
                    }
                    lambda *= 0.5;
                    halvings += 1;
                };
                let dz = (zn - z).abs();
                z = zn;
                res = rn;
                dres = dn;
                if dz <= NEWTON_TOL * (1.0 + z.abs()) && res.is_finite() && z.is_finite() {
                    converged = true;
                    break;
                }
            }
            if !converged {
                return Err(RhsError::Recoverable(format!(
                    "Newton iteration for {} did not converge at t = {t}: |R| = {:e} at z = {z:e}, dR/dz = {dres:e}",
                    b.name,
                    res.abs()
                )));
            }
        }
        Ok(())
    }
}

impl Model for Compiled {
    fn name(&self) -> &str {
        &self.name
    }
    fn n_states(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        self.state_names.to_vec()
    }
    fn initial_state(&self, y: &mut [f64]) {
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        if !self.init.prog.is_empty() {
            // initial values should be parameter-only; anything else is
            // evaluated at t = 0 with zero states
            r[..self.n].fill(0.0);
            r[self.time_reg as usize] = 0.0;
            run(&self.init.prog, r, &self.tables);
        }
        for (yi, &reg) in y.iter_mut().zip(&self.init.out) {
            *yi = r[reg as usize];
        }
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t)?;
        run(&self.rhs.prog, r, &self.tables);
        for (d, &reg) in dy.iter_mut().zip(&self.rhs.out) {
            *d = r[reg as usize];
        }
        Ok(())
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.jac else {
            return Ok(false);
        };
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t)?;
        run(prog, r, &self.tables);
        let nn = self.n * self.n;
        jac[..nn].fill(0.0);
        for &(k, reg) in entries {
            jac[k] = r[reg as usize];
        }
        Ok(true)
    }
    fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> {
        let n = self.n;
        match &self.jac {
            Some((_, entries)) => Some(entries.iter().map(|&(k, _)| (k / n, k % n)).collect()),
            None => self.pattern.clone(),
        }
    }
    fn jacobian_values(&self, t: f64, y: &[f64], vals: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.jac else {
            return Ok(false);
        };
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t)?;
        run(prog, r, &self.tables);
        for (v, &(_, reg)) in vals.iter_mut().zip(entries) {
            *v = r[reg as usize];
        }
        Ok(true)
    }
    fn time_derivative(&self, t: f64, y: &[f64], dfdt: &mut [f64]) -> Result<bool, RhsError> {
        let Some((prog, entries)) = &self.dfdt else {
            return Ok(false);
        };
        dfdt.fill(0.0);
        if entries.is_empty() {
            return Ok(true);
        }
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t)?;
        run(prog, r, &self.tables);
        for &(i, reg) in entries {
            if let Some(d) = dfdt.get_mut(i) {
                *d = r[reg as usize];
            }
        }
        Ok(true)
    }
    fn output_names(&self) -> Vec<String> {
        self.output_names.to_vec()
    }
    fn outputs(&self, t: f64, y: &[f64], out: &mut [f64]) -> Result<(), RhsError> {
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t)?;
        run(&self.outputs.prog, r, &self.tables);
        for (o, &reg) in out.iter_mut().zip(&self.outputs.out) {
            *o = r[reg as usize];
        }
        Ok(())
    }
    fn discontinuities(&self) -> Vec<f64> {
        let r = self.regs.borrow();
        let mut v: Vec<f64> = self
            .disc
            .iter()
            .map(|&k| r[k as usize])
            .filter(|x| x.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
    fn energy(&self, t: f64, y: &[f64]) -> Option<Energy> {
        let seg = self.energy.as_ref()?;
        let mut regs = self.regs.borrow_mut();
        let r = &mut regs[..];
        self.load(r, t, y);
        self.solve_newton(r, t).ok()?;
        run(&seg.prog, r, &self.tables);
        Some(Energy {
            stored: r[seg.out[0] as usize],
            supplied: r[seg.out[1] as usize],
            dissipated: r[seg.out[2] as usize],
        })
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

impl<'a> Builder<'a> {
    fn new(sys: &'a EquationSystem, opts: Options) -> Self {
        let nodes = sys.arena.nodes();
        let len = nodes.len();
        Builder {
            sys,
            opts,
            nodes,
            reg: vec![u32::MAX; len],
            flags: vec![0; len],
            stack: Vec::new(),
            seen: Vec::new(),
        }
    }

    fn all_roots(&self) -> Vec<ExprId> {
        let s = self.sys;
        // sized at once: grown by doubling it copied megabytes at 100,000
        // cells (a million roots)
        let cap = s.states.len()
            + 3 * s.newton.len()
            + s.coupled
                .iter()
                .map(|b| b.guesses.len() + b.residuals.len() + b.jacobian.len())
                .sum::<usize>()
            + s.derivs.len()
            + s.outputs.len()
            + s.jacobian.as_ref().map_or(0, |j| j.len() + s.dfdt.len())
            + 3
            + s.discontinuities.len();
        let mut roots: Vec<ExprId> = Vec::with_capacity(cap);
        roots.extend(s.states.iter().map(|x| x.init));
        for b in &s.newton {
            roots.extend([b.guess, b.residual, b.dresidual]);
        }
        for b in &s.coupled {
            roots.extend(b.guesses.iter().chain(&b.residuals).chain(&b.jacobian));
        }
        roots.extend(&s.derivs);
        roots.extend(s.outputs.iter().map(|o| o.expr));
        if let Some(j) = &s.jacobian {
            roots.extend(j.iter().map(|e| e.2));
            roots.extend(&s.dfdt);
        }
        if let Some(e) = s.energy.as_ref().filter(|_| self.opts.energy) {
            roots.extend([e.stored, e.supplied, e.dissipated]);
        }
        roots.extend(&s.discontinuities);
        roots
    }

    fn build(mut self, params_in: &[f64]) -> Compiled {
        let sys = self.sys;
        let len = self.nodes.len();
        let n = sys.states.len();
        let roots = self.all_roots();

        // Register layout: the states, time, the unknowns, the parameters,
        // then the other leaves (constants, and NaN for a state or unknown
        // without a slot), then the hoisted (parameter-only) operations and
        // the others, each group in id order. Two passes over the nodes
        // (there were seven; at 100,000 cells each streams 40 MB): the
        // first, backward, marks what the roots reach and counts uses (ids
        // are topological, so a node's reach is final when the pass comes
        // to it) and places the leaves; the second, forward, the operations.
        let time_reg = n as u32;
        let mut next = n as u32 + 1;
        let unknown_regs: Vec<(u32, u32)> = sys
            .newton
            .iter()
            .map(|b| b.unknown)
            .chain(sys.coupled.iter().flat_map(|b| b.unknowns.iter().copied()))
            .map(|u| {
                let r = next;
                next += 1;
                (u, r)
            })
            .collect();
        // looked up per unknown node: a map (a search of the list per node
        // was quadratic in the number of Newton blocks)
        let mut unknown_reg: HashMap<u32, u32> = HashMap::default();
        for &(u, r) in &unknown_regs {
            unknown_reg.entry(u).or_insert(r);
        }
        let param_base = next;
        let mut n_params = sys.params.len();
        // the leaves that take a register after the parameters, newest first
        let mut fresh: Vec<u32> = Vec::new();
        let mut n_static = 0usize;
        // reached = used once at least (a root or a reached node's child):
        // the USED bit, where an array of its own streamed another byte per
        // node and faulted in its pages
        for &r in &roots {
            count_use(&mut self.flags[r.idx()]);
        }
        for i in (0..len).rev() {
            if self.flags[i] & USED == 0 {
                continue;
            }
            let node = self.nodes[i];
            let flags = &mut self.flags;
            children(node, |c| count_use(&mut flags[c.idx()]));
            if !matches!(node, Node::Const(_) | Node::Sym(_)) && !self.is_static(i) {
                // a dynamic operation: its register comes in the second pass
                continue;
            }
            self.flags[i] |= HELD;
            self.reg[i] = match node {
                Node::Sym(Sym::State(j)) if (j as usize) < n => j,
                Node::Sym(Sym::Time) => time_reg,
                Node::Sym(Sym::Param(p)) => {
                    n_params = n_params.max(p as usize + 1);
                    param_base + p
                }
                Node::Sym(Sym::Unknown(u)) => match unknown_reg.get(&u) {
                    Some(&r) => r,
                    None => {
                        fresh.push(i as u32);
                        continue;
                    }
                },
                Node::Const(_) | Node::Sym(_) => {
                    fresh.push(i as u32);
                    continue;
                }
                _ => {
                    n_static += 1;
                    continue;
                }
            };
        }
        next = param_base + n_params as u32;
        let mut consts: Vec<(u32, f64)> = Vec::new();
        // unknowns without a Newton block (should not occur) read a NaN register
        let mut nan_regs: Vec<u32> = Vec::new();
        for &i in fresh.iter().rev() {
            let i = i as usize;
            self.reg[i] = next;
            match self.nodes[i] {
                Node::Const(b) => consts.push((next, f64::from_bits(b))),
                _ => nan_regs.push(next),
            }
            next += 1;
        }
        // the operations: hoisted ones first, then the dynamic ones
        let mut hoist_nodes = Vec::with_capacity(n_static);
        let mut next_dyn = next + n_static as u32;
        for i in 0..len {
            let f = self.flags[i];
            if f & USED != 0 && self.reg[i] == u32::MAX {
                if f & HELD != 0 {
                    self.reg[i] = next;
                    next += 1;
                    hoist_nodes.push(i);
                } else {
                    self.reg[i] = next_dyn;
                    next_dyn += 1;
                }
            }
        }
        next = next_dyn;

        // hoist program
        let hoist = self.emit(&hoist_nodes);

        // Newton blocks
        let mut newton = Vec::new();
        let mut coupled = Vec::new();
        let order = sys.blocks();
        for &blk in &order {
            let k = match blk {
                BlockRef::Scalar(k) => k,
                BlockRef::Coupled(c) => {
                    let prog = self.coupled_prog(&sys.coupled[c], &unknown_reg);
                    coupled.push(prog);
                    continue;
                }
            };
            let b = &sys.newton[k];
            let list = self.collect(&[b.guess, b.residual, b.dresidual]);
            let z_sym = b.unknown;
            let (pre_nodes, iter_nodes) =
                self.split_dep(&list, |n| n == Node::Sym(Sym::Unknown(z_sym)));
            newton.push(NewtonProg {
                name: b.name.clone(),
                z: unknown_regs[k].1,
                guess: self.reg[b.guess.idx()],
                res: self.reg[b.residual.idx()],
                dres: self.reg[b.dresidual.idx()],
                pre: self.emit(&pre_nodes),
                iter: self.emit(&iter_nodes),
            });
        }

        let init_roots: Vec<ExprId> = sys.states.iter().map(|s| s.init).collect();
        let init = self.segment(&init_roots, false);
        let rhs = self.segment(&sys.derivs, true);
        let out_roots: Vec<ExprId> = sys.outputs.iter().map(|o| o.expr).collect();
        let outputs = self.segment(&out_roots, true);
        let jac = sys.jacobian.as_ref().map(|j| {
            let roots: Vec<ExprId> = j.iter().map(|e| e.2).collect();
            let seg = self.segment(&roots, true);
            // sized at once: a filtered collect grows by doubling, copying
            // megabytes at 100,000 cells
            let mut entries = Vec::with_capacity(j.len());
            entries.extend(
                j.iter()
                    .zip(&seg.out)
                    .filter(|(e, _)| e.0 < n && e.1 < n)
                    .map(|(e, &r)| (e.0 * n + e.1, r)),
            );
            (seg.prog, entries)
        });
        let dfdt = (sys.jacobian.is_some() && sys.dfdt.len() == n).then(|| {
            let (at, roots) = sys.dfdt_nonzero();
            if roots.is_empty() {
                // autonomous between discontinuities (no walk over the DAG)
                return (Vec::new(), Vec::new());
            }
            let seg = self.segment(&roots, true);
            (seg.prog, at.into_iter().zip(seg.out).collect())
        });
        let energy = sys
            .energy
            .as_ref()
            .filter(|_| self.opts.energy)
            .map(|e| self.segment(&[e.stored, e.supplied, e.dissipated], true));
        let disc = sys
            .discontinuities
            .iter()
            .map(|d| self.reg[d.idx()])
            .collect();

        let mut params: Vec<f64> = sys.param_values();
        params.resize(n_params, f64::NAN);
        for (p, &v) in params.iter_mut().zip(params_in) {
            *p = v;
        }
        let mut regs = vec![f64::NAN; next as usize];
        for &(r, v) in &consts {
            regs[r as usize] = v;
        }
        for &r in &nan_regs {
            regs[r as usize] = f64::NAN;
        }
        let mut c = Compiled {
            name: sys.name.clone(),
            state_names: Names::new(sys.states.iter().map(|x| x.name.as_str())),
            output_names: Names::new(sys.outputs.iter().map(|x| x.name.as_str())),
            param_names: sys.params.iter().map(|p| p.name.clone()).collect(),
            param_derived: sys.params.iter().map(|p| p.derived).collect(),
            n,
            time_reg,
            param_base,
            params,
            tables: sys.arena.tables.clone(),
            hoist,
            init,
            newton,
            coupled,
            order,
            rhs,
            outputs,
            jac,
            dfdt,
            pattern: sys.jacobian_pattern.clone(),
            energy,
            disc,
            regs: RefCell::new(regs),
        };
        c.rehoist();
        c
    }

    /// The programs of a coupled block: the nodes of its guesses, residuals
    /// and ∂R/∂z not yet [`DONE`], split by dependence on its unknowns.
    fn coupled_prog(
        &mut self,
        b: &crate::system::CoupledBlock,
        unknown_reg: &HashMap<u32, u32>,
    ) -> CoupledProg {
        let roots: Vec<ExprId> = b
            .guesses
            .iter()
            .chain(&b.residuals)
            .chain(&b.jacobian)
            .copied()
            .collect();
        let list = self.collect(&roots);
        let (pre_nodes, iter_nodes) = self.split_dep(
            &list,
            |n| matches!(n, Node::Sym(Sym::Unknown(u)) if b.unknowns.contains(&u)),
        );
        let reg_of = |u: u32| unknown_reg.get(&u).copied().unwrap_or(u32::MAX);
        CoupledProg {
            names: b.names.join(", "),
            z: b.unknowns.iter().map(|&u| reg_of(u)).collect(),
            guess: b.guesses.iter().map(|g| self.reg[g.idx()]).collect(),
            res: b.residuals.iter().map(|e| self.reg[e.idx()]).collect(),
            jac: b.jacobian.iter().map(|e| self.reg[e.idx()]).collect(),
            pre: self.emit(&pre_nodes),
            iter: self.emit(&iter_nodes),
        }
    }

    /// Parameter-only (hoisted), as the arena classifies it.
    fn is_static(&self, i: usize) -> bool {
        self.sys.arena.is_static(ExprId(i as u32))
    }

    /// Dynamic operation nodes needed by `roots` and not yet [`DONE`], in
    /// topological order; marks them done.
    fn collect(&mut self, roots: &[ExprId]) -> Vec<usize> {
        let list = self.collect_apart(roots, true, false);
        for &i in &list {
            self.flags[i] |= DONE;
        }
        list
    }

    /// A block's nodes (in id order) apart: those independent of its
    /// unknowns (`is_unknown` on a child) and those that depend on them.
    fn split_dep(
        &mut self,
        list: &[usize],
        is_unknown: impl Fn(Node) -> bool,
    ) -> (Vec<usize>, Vec<usize>) {
        let (mut pre, mut iter) = (Vec::new(), Vec::new());
        for &i in list {
            let mut d = false;
            children(self.nodes[i], |c| {
                d |= self.flags[c.idx()] & DEP != 0 || is_unknown(self.nodes[c.idx()])
            });
            if d {
                self.flags[i] |= DEP;
                iter.push(i);
            } else {
                pre.push(i);
            }
        }
        for &i in &iter {
            self.flags[i] &= !DEP;
        }
        (pre, iter)
    }

    /// [`Builder::collect`] without marking them done (and, with
    /// `skip_done` false, not skipping the done ones either: the initial
    /// values are computed apart from the blocks). The nodes visited are
    /// marked [`PICKED`], cleared again before returning.
    ///
    /// With `recount`, the [`USED`] and [`MULTI`] bits of the nodes gathered
    /// count their uses within this list (its edges and `roots`) instead of
    /// over all roots: for a segment, which computes everything it needs
    /// except the hoisted and the Newton blocks' nodes, so a node that
    /// another segment also uses is still used once here and fused (the
    /// inner root of the orifice law's `√√`, which the Jacobian uses too,
    /// was computed apart in the right-hand side). The hoist and Newton
    /// programs, whose registers the segments read, keep the counts over
    /// all roots (they are emitted before any segment).
    fn collect_apart(&mut self, roots: &[ExprId], skip_done: bool, recount: bool) -> Vec<usize> {
        // the walk's stack and the nodes it visits live in scratch vectors
        // kept between calls: at 100,000 cells their growth by doubling
        // copied tens of megabytes per segment
        let mut stack = std::mem::take(&mut self.stack);
        let mut seen = std::mem::take(&mut self.seen);
        stack.clear();
        seen.clear();
        stack.reserve(2 * roots.len());
        stack.extend(roots.iter().map(|r| r.idx() as u32));
        let (mut lo, mut hi) = (usize::MAX, 0);
        while let Some(i) = stack.pop() {
            let i = i as usize;
            let f = self.flags[i];
            if f & HELD != 0 || (skip_done && f & DONE != 0) {
                continue;
            }
            if f & PICKED != 0 {
                // a second use (one pop per edge and per root)
                if recount {
                    self.flags[i] |= MULTI;
                }
                continue;
            }
            self.flags[i] = if recount {
                (f & !MULTI) | PICKED | USED
            } else {
                f | PICKED
            };
            seen.push(i as u32);
            lo = lo.min(i);
            hi = hi.max(i);
            children(self.nodes[i], |c| stack.push(c.0));
        }
        // Ascending ids (each is in the list once), allocated once at its
        // size. A large list spans a range not much longer than itself:
        // scanning the marks over that range is linear, where the sort was
        // k log k (a fifth of this stage's instructions at 10,000 cells).
        let mut list = Vec::with_capacity(seen.len());
        if !seen.is_empty() && hi - lo < SCAN_SPAN * seen.len() {
            for (off, p) in self.flags[lo..=hi].iter_mut().enumerate() {
                if *p & PICKED != 0 {
                    *p &= !PICKED;
                    list.push(lo + off);
                }
            }
        } else {
            seen.sort_unstable();
            for &i in &seen {
                self.flags[i as usize] &= !PICKED;
                list.push(i as usize);
            }
        }
        self.stack = stack;
        self.seen = seen;
        list
    }

    fn segment(&mut self, roots: &[ExprId], skip_done: bool) -> Segment {
        let list = self.collect_apart(roots, skip_done, true);
        Segment {
            prog: self.emit(&list),
            out: roots.iter().map(|r| self.reg[r.idx()]).collect(),
        }
    }

    /// In the list being emitted and used only once: its consumer may
    /// absorb it.
    fn fusable(&self, i: usize) -> bool {
        self.flags[i] & MARK != 0 && used_once(self.flags[i])
    }

    /// A fusable product: a `Mul` node, or a square (`x^2`, which
    /// [`Builder::instr`] runs as `x * x`), in this list and used only once.
    fn fusable_mul(&self, c: ExprId) -> Option<(u32, u32)> {
        let i = c.idx();
        match self.nodes[i] {
            Node::F2(F2::Mul, a, b) if self.fusable(i) => {
                Some((self.reg[a.idx()], self.reg[b.idx()]))
            }
            Node::F2(F2::Pow, a, e)
                if self.nodes[e.idx()] == Node::Const(2.0f64.to_bits()) && self.fusable(i) =>
            {
                Some((self.reg[a.idx()], self.reg[a.idx()]))
            }
            _ => None,
        }
    }

    /// Instructions for the nodes of `list` (topologically sorted), fusing
    /// single-use products into their consumer within the list.
    fn emit(&mut self, list: &[usize]) -> Vec<Instr> {
        // one instruction per node, in one pass (each node read once: a
        // second pass read the nodes again at 100,000 cells, out of cache),
        // then the fused ones' children dropped
        let mut prog = Vec::with_capacity(list.len());
        for &i in list {
            // the list is in id order: a child in it is marked already
            self.flags[i] |= MARK;
            let d = self.reg[i];
            let ins = match self.nodes[i] {
                Node::F2(F2::Add, x, y) => {
                    if let Some((a, b)) = self.fusable_mul(x) {
                        self.flags[x.idx()] |= SKIP;
                        Some(Instr::MulAdd(d, a, b, self.reg[y.idx()]))
                    } else if let Some((a, b)) = self.fusable_mul(y) {
                        self.flags[y.idx()] |= SKIP;
                        Some(Instr::MulAdd(d, a, b, self.reg[x.idx()]))
                    } else {
                        None
                    }
                }
                Node::F2(F2::Sub, x, y) => {
                    if let Some((a, b)) = self.fusable_mul(x) {
                        self.flags[x.idx()] |= SKIP;
                        Some(Instr::MulSub(d, a, b, self.reg[y.idx()]))
                    } else if let Some((a, b)) = self.fusable_mul(y) {
                        self.flags[y.idx()] |= SKIP;
                        Some(Instr::SubMul(d, a, b, self.reg[x.idx()]))
                    } else {
                        None
                    }
                }
                Node::F1(F1::Neg, x) => self.fusable_mul(x).map(|(a, b)| {
                    self.flags[x.idx()] |= SKIP;
                    Instr::NegMul(d, a, b)
                }),
                Node::F2(F2::Div, x, y) => self.fusable_mul(x).map(|(a, b)| {
                    self.flags[x.idx()] |= SKIP;
                    Instr::MulDiv(d, a, b, self.reg[y.idx()])
                }),
                // √√y: not when the inner root is itself a fused √√ (its
                // own argument y is skipped, never computed)
                Node::F1(F1::Sqrt, x) => match self.nodes[x.idx()] {
                    Node::F1(F1::Sqrt, y)
                        if self.fusable(x.idx()) && self.flags[y.idx()] & SKIP == 0 =>
                    {
                        self.flags[x.idx()] |= SKIP;
                        Some(Instr::Sqrt2(d, self.reg[y.idx()]))
                    }
                    _ => None,
                },
                _ => None,
            };
            prog.push(ins.unwrap_or_else(|| self.instr(i)));
        }
        let mut kept = 0;
        for (k, &i) in list.iter().enumerate() {
            let f = self.flags[i];
            self.flags[i] = f & !(MARK | SKIP);
            if f & SKIP == 0 {
                prog[kept] = prog[k];
                kept += 1;
            }
        }
        prog.truncate(kept);
        prog
    }

    fn instr(&self, i: usize) -> Instr {
        let d = self.reg[i];
        let r = |e: ExprId| self.reg[e.idx()];
        match self.nodes[i] {
            Node::F1(F1::Neg, a) => Instr::Neg(d, r(a)),
            Node::F1(F1::Sqrt, a) => Instr::Sqrt(d, r(a)),
            Node::F1(f, a) => Instr::F1(f, d, r(a)),
            Node::F2(f, a, b) => match f {
                F2::Add => Instr::Add(d, r(a), r(b)),
                F2::Sub => Instr::Sub(d, r(a), r(b)),
                F2::Mul => Instr::Mul(d, r(a), r(b)),
                F2::Div => Instr::Div(d, r(a), r(b)),
                F2::Max => Instr::Max(d, r(a), r(b)),
                F2::Min => Instr::Min(d, r(a), r(b)),
                F2::Pow => match self.nodes[b.idx()] {
                    // mirror pow_eval's dispatch on the (constant) exponent
                    Node::Const(bits) => {
                        let e = f64::from_bits(bits);
                        if e == 2.0 {
                            Instr::Sq(d, r(a))
                        } else if e == 3.0 {
                            Instr::Cube(d, r(a))
                        } else if e == 0.5 {
                            Instr::F1(F1::Sqrt, d, r(a))
                        } else if e == -1.0 {
                            Instr::Recip(d, r(a))
                        } else if e.fract() == 0.0 && e.abs() <= 64.0 {
                            Instr::Powi(d, r(a), e as i32)
                        } else {
                            Instr::Powf(d, r(a), r(b))
                        }
                    }
                    _ => Instr::Pow(d, r(a), r(b)),
                },
                _ => Instr::F2(f, d, r(a), r(b)),
            },
            Node::Select(c, a, b) => Instr::Select(d, r(c), r(a), r(b)),
            Node::Table(t, a) => Instr::Table(d, t, r(a)),
            Node::TableSlope(t, a) => Instr::TableSlope(d, t, r(a)),
            Node::Const(_) | Node::Sym(_) => unreachable!("leaves have no instruction"),
        }
    }
}
