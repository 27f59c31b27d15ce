//! Energy bookkeeping: stored, supplied and dissipated power as expressions.

use super::*;

pub(super) fn unreachable_state(a: &mut Arena) -> ExprId {
    a.num(0.0)
}

impl Deriver<'_> {
    /// Energy bookkeeping expressions, built while the bond memo is live.
    pub(super) fn energy_exprs(&mut self) {
        let mut stored = self.a.num(0.0);
        let mut supplied = self.a.num(0.0);
        let mut dissipated = self.a.num(0.0);
        let half = self.a.num(0.5);
        for i in 0..self.m.nodes.len() {
            let n = NodeId::from(i);
            let m = self.m;
            let node = m.node(n);
            let Some(b) = self.one_bond(n) else { continue };
            if node.kind.bond_count() != Some(1) {
                continue;
            }
            match node.kind {
                NodeKind::C | NodeKind::I => {
                    if let Law::Param(coef) = &node.law {
                        let v = if let Some(s) = self.state_of(n) {
                            self.state_sym(s)
                        } else {
                            // derivative causality: q = C e, p = I f
                            let coef_e = self.lower(coef, None, node.span);
                            let x = if node.kind == NodeKind::C {
                                self.effort(b)
                            } else {
                                let f = self.flow(b);
                                let o = self.orient(n, b);
                                self.signed(o, f)
                            };
                            self.a.mul(coef_e, x)
                        };
                        let coef = self.lower(coef, None, node.span);
                        let v2 = self.a.mul(v, v);
                        let w = self.a.div(v2, coef);
                        let w = self.a.mul(half, w);
                        stored = self.a.add(stored, w);
                    } else {
                        self.energy_complete = false;
                    }
                }
                NodeKind::Se | NodeKind::MSe | NodeKind::Sf | NodeKind::MSf => {
                    let e = self.effort(b);
                    let f = self.flow(b);
                    let p = self.a.mul(e, f);
                    supplied = if self.m.bond(b).from == n {
                        self.a.add(supplied, p)
                    } else {
                        self.a.sub(supplied, p)
                    };
                }
                NodeKind::R | NodeKind::MR => {
                    let e = self.effort(b);
                    let f = self.flow(b);
                    let p = self.a.mul(e, f);
                    dissipated = if self.m.bond(b).to == n {
                        self.a.add(dissipated, p)
                    } else {
                        self.a.sub(dissipated, p)
                    };
                }
                _ => {}
            }
        }
        self.energy_tmp = Some((stored, supplied, dissipated));
    }
}
