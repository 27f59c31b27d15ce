//! The effort and flow a bond's causal end computes, element by element (loops tear here).

use super::*;

impl Deriver<'_> {
    pub(super) fn compute_effort(&mut self, b: BondId) -> ExprId {
        let taker = self.effort_taker(b);
        let giver = self.other_end(b, taker);
        let m = self.m;
        let node = m.node(giver);
        match node.kind {
            NodeKind::Se | NodeKind::MSe => self.modulus(giver),
            NodeKind::C => {
                let q = match self.state_of(giver) {
                    Some(s) => self.state_sym(s),
                    None => {
                        return self.err(
                            "E0509",
                            format!("`{}` gives effort but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                match &node.law {
                    Law::Param(c) => {
                        let c = self.lower(c, None, node.span);
                        self.a.div(q, c)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let own = [(PortVar::Q, q)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::Q,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(giver, q, PortVar::Q, &expr, "effort")
                    }
                    _ => self.err(
                        "E0510",
                        format!("unsupported law of `{}`", self.m.name(node.name)),
                        node.span,
                    ),
                }
            }
            NodeKind::I => {
                // derivative causality: effort = d/dt p(f)
                let f = self.flow(b);
                let s = self.orient(giver, b);
                let f_own = self.signed(s, f);
                let p = match &node.law {
                    Law::Param(m) => {
                        let m = self.lower(m, None, node.span);
                        self.a.mul(m, f_own)
                    }
                    Law::Explicit {
                        var: PortVar::P,
                        expr,
                    } => {
                        let own = [(PortVar::F, f_own)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let expr = expr.clone();
                        // p from f = φ(p): solve; must be affine to stay explicit
                        let (k, y) = self.unknown();
                        let own = [(PortVar::P, y)];
                        let g = self.lower(&expr, Some((giver, &own)), node.span);
                        let r = self.a.sub(f_own, g);
                        self.residuals.push(Residual {
                            unknown: k,
                            residual: r,
                            name: format!(
                                "momentum of `{}` (derivative causality)",
                                self.m.name(node.name)
                            ),
                            span: node.span,
                        });
                        y
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let (k, lam) = self.unknown();
                self.lambdas.push(Lambda {
                    unknown: k,
                    g: p,
                    node: giver,
                });
                lam
            }
            NodeKind::R | NodeKind::MR => {
                let f = self.flow(b);
                let s = self.orient(giver, b);
                let f_own = self.signed(s, f);
                let e_own = match &node.law {
                    Law::Param(r) => {
                        let r = self.lower(r, None, node.span);
                        self.a.mul(r, f_own)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let own = [(PortVar::F, f_own)];
                        self.lower(expr, Some((giver, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(giver, f_own, PortVar::F, &expr, "effort")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                // e_bond = e_own when the bond points in; for an outward bond the
                // element's flow is -f_bond while efforts agree.
                e_own
            }
            NodeKind::Zero => match self.strong_bond(giver) {
                Some(sb) if sb != b => self.effort(sb),
                _ => self.err(
                    "E0511",
                    format!(
                        "0-junction `{}` has no bond bringing its effort",
                        self.m.name(node.name)
                    ),
                    node.span,
                ),
            },
            NodeKind::One => {
                // b is the strong bond: Σ_in e = Σ_out e
                let b_in = self.points_in(b, giver);
                let mut acc = self.a.num(0.0);
                for k in 0..self.adj[giver.idx()].len() {
                    let ob = self.adj[giver.idx()][k];
                    if ob == b {
                        continue;
                    }
                    let e = self.effort(ob);
                    let same_side = self.points_in(ob, giver) == b_in;
                    acc = if same_side {
                        self.a.sub(acc, e)
                    } else {
                        self.a.add(acc, e)
                    };
                }
                acc
            }
            NodeKind::TF | NodeKind::MTF => {
                let other = self.two_port_other(giver, b);
                let r = self.modulus(giver);
                let e_other = self.effort(other);
                if self.points_in(b, giver) {
                    // e_in = e_out / r
                    self.a.div(e_other, r)
                } else {
                    self.a.mul(r, e_other)
                }
            }
            NodeKind::GY | NodeKind::MGY => {
                let other = self.two_port_other(giver, b);
                let r = self.modulus(giver);
                let f_other = self.flow(other);
                self.a.mul(r, f_other)
            }
            NodeKind::Sf | NodeKind::MSf => self.err(
                "E0512",
                format!(
                    "flow source `{}` cannot impose effort",
                    self.m.name(node.name)
                ),
                node.span,
            ),
        }
    }

    pub(super) fn two_port_other(&self, n: NodeId, b: BondId) -> BondId {
        self.adj[n.idx()]
            .iter()
            .copied()
            .find(|&x| x != b)
            .unwrap_or(b)
    }

    pub(super) fn compute_flow(&mut self, b: BondId) -> ExprId {
        let taker = self.effort_taker(b);
        let m = self.m;
        let node = m.node(taker);
        match node.kind {
            NodeKind::Sf | NodeKind::MSf => self.modulus(taker),
            NodeKind::I => {
                let p = match self.state_of(taker) {
                    Some(s) => self.state_sym(s),
                    None => {
                        return self.err(
                            "E0509",
                            format!("`{}` gives flow but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let f_own = match &node.law {
                    Law::Param(m) => {
                        let m = self.lower(m, None, node.span);
                        self.a.div(p, m)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let own = [(PortVar::P, p)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::P,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(taker, p, PortVar::P, &expr, "flow")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::C => {
                // derivative causality: flow = d/dt q(e)
                let e = self.effort(b);
                let q = match &node.law {
                    Law::Param(c) => {
                        let c = self.lower(c, None, node.span);
                        self.a.mul(c, e)
                    }
                    Law::Explicit {
                        var: PortVar::Q,
                        expr,
                    } => {
                        let own = [(PortVar::E, e)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let expr = expr.clone();
                        let (k, y) = self.unknown();
                        let own = [(PortVar::Q, y)];
                        let g = self.lower(&expr, Some((taker, &own)), node.span);
                        let r = self.a.sub(e, g);
                        self.residuals.push(Residual {
                            unknown: k,
                            residual: r,
                            name: format!(
                                "displacement of `{}` (derivative causality)",
                                self.m.name(node.name)
                            ),
                            span: node.span,
                        });
                        y
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let (k, lam) = self.unknown();
                self.lambdas.push(Lambda {
                    unknown: k,
                    g: q,
                    node: taker,
                });
                let s = self.orient(taker, b);
                self.signed(s, lam)
            }
            NodeKind::R | NodeKind::MR => {
                let e = self.effort(b);
                let f_own = match &node.law {
                    Law::Param(r) => {
                        let r = self.lower(r, None, node.span);
                        self.a.div(e, r)
                    }
                    Law::Explicit {
                        var: PortVar::F,
                        expr,
                    } => {
                        let own = [(PortVar::E, e)];
                        self.lower(expr, Some((taker, &own)), node.span)
                    }
                    Law::Explicit {
                        var: PortVar::E,
                        expr,
                    } => {
                        let expr = expr.clone();
                        self.invert(taker, e, PortVar::E, &expr, "flow")
                    }
                    _ => {
                        return self.err(
                            "E0510",
                            format!("unsupported law of `{}`", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::Zero => {
                // b is the strong bond: Σ_in f = Σ_out f
                let b_in = self.points_in(b, taker);
                let mut acc = self.a.num(0.0);
                for k in 0..self.adj[taker.idx()].len() {
                    let ob = self.adj[taker.idx()][k];
                    if ob == b {
                        continue;
                    }
                    let f = self.flow(ob);
                    let same_side = self.points_in(ob, taker) == b_in;
                    acc = if same_side {
                        self.a.sub(acc, f)
                    } else {
                        self.a.add(acc, f)
                    };
                }
                acc
            }
            NodeKind::One => match self.strong_bond(taker) {
                Some(sb) if sb != b => self.flow(sb),
                _ => self.err(
                    "E0511",
                    format!(
                        "1-junction `{}` has no bond bringing its flow",
                        self.m.name(node.name)
                    ),
                    node.span,
                ),
            },
            NodeKind::TF | NodeKind::MTF => {
                let other = self.two_port_other(taker, b);
                let r = self.modulus(taker);
                let f_other = self.flow(other);
                if self.points_in(b, taker) {
                    // f_in = r f_out
                    self.a.mul(r, f_other)
                } else {
                    self.a.div(f_other, r)
                }
            }
            NodeKind::GY | NodeKind::MGY => {
                let other = self.two_port_other(taker, b);
                let r = self.modulus(taker);
                let e_other = self.effort(other);
                self.a.div(e_other, r)
            }
            NodeKind::Se | NodeKind::MSe => self.err(
                "E0512",
                format!(
                    "effort source `{}` cannot impose flow",
                    self.m.name(node.name)
                ),
                node.span,
            ),
        }
    }
}
