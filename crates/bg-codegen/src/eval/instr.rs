//! The instruction set of the register machine and the loop that runs a program.

use super::*;

/// One register-machine instruction: `d` is the destination register, the
/// other `u32`s are operand registers (or a table index where noted).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Instr {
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
pub(super) fn run(prog: &[Instr], r: &mut [f64], tables: &[TableData]) {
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
