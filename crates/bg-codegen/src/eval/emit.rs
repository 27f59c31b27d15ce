//! Lowering collected nodes to instructions over the register layout.

use super::*;

impl Builder<'_> {
    /// Instructions for the nodes of `list` (topologically sorted), fusing
    /// single-use products into their consumer within the list.
    pub(super) fn emit(&mut self, list: &[usize]) -> Vec<Instr> {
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

    pub(super) fn instr(&self, i: usize) -> Instr {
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
