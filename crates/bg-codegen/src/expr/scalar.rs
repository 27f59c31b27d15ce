//! Scalar semantics of the DAG's operators (`f1_eval`, `f2_eval`, `pow_eval`), shared by every back end.

use super::*;

/// `f(a)`: the one definition both back ends follow.
pub fn f1_eval(f: F1, a: f64) -> f64 {
    match f {
        F1::Neg => -a,
        F1::Abs => a.abs(),
        F1::Sign => {
            if a > 0.0 {
                1.0
            } else if a < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        F1::Tanh => a.tanh(),
        F1::Sqrt => a.sqrt(),
        F1::Exp => a.exp(),
        F1::Ln => a.ln(),
        F1::Sin => a.sin(),
        F1::Cos => a.cos(),
        F1::Tan => a.tan(),
        F1::Atan => a.atan(),
        F1::Not => b2f(a == 0.0),
    }
}

pub(super) fn b2f(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// `f(a, b)`: the one definition both back ends follow.
pub fn f2_eval(f: F2, a: f64, b: f64) -> f64 {
    match f {
        F2::Add => a + b,
        F2::Sub => a - b,
        F2::Mul => a * b,
        F2::Div => a / b,
        F2::Pow => pow_eval(a, b),
        F2::Min => a.min(b),
        F2::Max => a.max(b),
        F2::Atan2 => a.atan2(b),
        F2::Lt => b2f(a < b),
        F2::Le => b2f(a <= b),
        F2::Eq => b2f(a == b),
        F2::Ne => b2f(a != b),
        F2::And => b2f(a != 0.0 && b != 0.0),
        F2::Or => b2f(a != 0.0 || b != 0.0),
    }
}

/// `a^b`, with small integer exponents done by multiplication (as emitted code does).
pub fn pow_eval(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b == 3.0 {
        a * a * a
    } else if b == 0.5 {
        a.sqrt()
    } else if b == 0.25 {
        a.sqrt().sqrt()
    } else if b == -1.0 {
        1.0 / a
    } else if b.fract() == 0.0 && b.abs() <= 64.0 {
        a.powi(b as i32)
    } else {
        a.powf(b)
    }
}
