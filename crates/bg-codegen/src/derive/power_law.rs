//! Symbolic inverses of odd power laws: a residual `x − K·sign(z)·|z|^p`
//! (an orifice's `Q = c·sign(Δp)·√(|Δp|/p_ref)` is `p = ½`) is solved as
//! `z = sign(x/K)·|x/K|^(1/p)`, so such a loop needs no Newton iteration and
//! no slope at the zero flow, where an orifice's is infinite.

use super::*;

/// `K·sign(z)^odd·|z|^power`, `K` free of the unknown `z`.
#[derive(Clone, Copy)]
struct Monomial {
    k: ExprId,
    odd: bool,
    power: f64,
}

impl Deriver<'_> {
    /// The unknown `z` of the residual `rr` when `rr` is `x ± K·sign(z)·|z|^p`
    /// (or `±K·sign(z)·|z|^p − x`) with `p > 0` and `x`, `K` free of `z`;
    /// `None` for any other shape.
    pub(super) fn invert_power_law(&mut self, rr: ExprId, z: Sym) -> Option<ExprId> {
        let depends = |a: &Arena, e: ExprId| a.depends_on(e, &|s| s == z);
        // rr = free ± term or term ± free: x = ∓term/±1 below
        let (free, term, term_sign) = match self.a.node(rr) {
            Node::F2(op @ (F2::Add | F2::Sub), a, b) => {
                match (depends(&self.a, a), depends(&self.a, b)) {
                    (false, true) => (a, b, if op == F2::Add { 1.0 } else { -1.0 }),
                    (true, false) => {
                        // term + free = 0 or term − free = 0: x = ∓free
                        (b, a, if op == F2::Add { 1.0 } else { -1.0 })
                    }
                    _ => return None,
                }
            }
            _ => return None,
        };
        let m = self.monomial(term, z)?;
        if !m.odd || m.power <= 0.0 || !m.power.is_finite() {
            return None;
        }
        // free + s·g = 0 (s = term_sign) when the term is second: g = −free/s;
        // when the term is first, g + s·free = 0: g = −s·free. Both: −s·free.
        let neg_free = self.a.neg(free);
        let x = if term_sign > 0.0 { neg_free } else { free };
        let u = self.a.div(x, m.k);
        let sign = self.a.f1(F1::Sign, u);
        let magnitude = self.a.f1(F1::Abs, u);
        let root = if m.power == 0.5 {
            self.a.mul(magnitude, magnitude)
        } else {
            let exponent = self.a.num(1.0 / m.power);
            self.a.f2(F2::Pow, magnitude, exponent)
        };
        Some(self.a.mul(sign, root))
    }

    /// `e` as `K·sign(z)^odd·|z|^power`, or `None` when it is not one.
    fn monomial(&mut self, e: ExprId, z: Sym) -> Option<Monomial> {
        if !self.a.depends_on(e, &|s| s == z) {
            return Some(Monomial {
                k: e,
                odd: false,
                power: 0.0,
            });
        }
        let one = self.a.num(1.0);
        Some(match self.a.node(e) {
            Node::Sym(s) if s == z => Monomial {
                k: one,
                odd: true,
                power: 1.0,
            },
            Node::F1(F1::Neg, a) => {
                let m = self.monomial(a, z)?;
                Monomial {
                    k: self.a.neg(m.k),
                    ..m
                }
            }
            Node::F1(F1::Abs, a) => {
                let m = self.monomial(a, z)?;
                Monomial {
                    k: self.a.f1(F1::Abs, m.k),
                    odd: false,
                    power: m.power,
                }
            }
            Node::F1(F1::Sign, a) => {
                let m = self.monomial(a, z)?;
                Monomial {
                    k: self.a.f1(F1::Sign, m.k),
                    odd: m.odd,
                    power: 0.0,
                }
            }
            Node::F1(F1::Sqrt, a) => {
                let m = self.monomial(a, z)?;
                if m.odd {
                    return None;
                }
                Monomial {
                    k: self.a.f1(F1::Sqrt, m.k),
                    odd: false,
                    power: 0.5 * m.power,
                }
            }
            Node::F2(op @ (F2::Mul | F2::Div), a, b) => {
                let (ma, mb) = (self.monomial(a, z)?, self.monomial(b, z)?);
                let (k, power) = if op == F2::Mul {
                    (self.a.mul(ma.k, mb.k), ma.power + mb.power)
                } else {
                    (self.a.div(ma.k, mb.k), ma.power - mb.power)
                };
                Monomial {
                    k,
                    odd: ma.odd != mb.odd,
                    power,
                }
            }
            Node::F2(F2::Pow, a, b) => {
                let c = self.a.as_const(b)?;
                let m = self.monomial(a, z)?;
                if m.odd {
                    return None;
                }
                Monomial {
                    k: self.a.f2(F2::Pow, m.k, b),
                    odd: false,
                    power: m.power * c,
                }
            }
            _ => return None,
        })
    }
}
