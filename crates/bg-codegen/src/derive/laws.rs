//! The effort and flow a bond's causal end computes, element by element (loops tear here).

use super::*;

/// How a linear law's coefficient `k` gives the wanted variable from the given one.
#[derive(Clone, Copy)]
enum Linear {
    /// wanted = k · given (`q = C e`, `p = I f`, `e = R f`)
    Times,
    /// wanted = given / k (`e = q / C`, `f = p / I`, `f = e / R`)
    Over,
}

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
                            codes::STORAGE_WITHOUT_STATE,
                            format!("`{}` gives effort but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                self.law_value(giver, (PortVar::Q, q), PortVar::E, Linear::Over)
                    .unwrap_or_else(|error| error)
            }
            NodeKind::I => {
                // derivative causality: effort = d/dt p(f)
                let f = self.flow(b);
                let s = self.orient(giver, b);
                let f_own = self.signed(s, f);
                let p = match self.law_value(giver, (PortVar::F, f_own), PortVar::P, Linear::Times)
                {
                    Ok(p) => p,
                    Err(error) => return error,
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
                // e_bond = e_own when the bond points in; for an outward bond the
                // element's flow is -f_bond while efforts agree.
                self.law_value(giver, (PortVar::F, f_own), PortVar::E, Linear::Times)
                    .unwrap_or_else(|error| error)
            }
            NodeKind::Zero => match self.strong_bond(giver) {
                Some(sb) if sb != b => self.effort(sb),
                _ => self.err(
                    codes::JUNCTION_UNDETERMINED,
                    format!(
                        "0-junction `{}` has no bond bringing its effort",
                        self.m.name(node.name)
                    ),
                    node.span,
                ),
            },
            NodeKind::One => self.junction_balance(giver, b, Self::effort),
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
                codes::SOURCE_ASKED_OTHER_VARIABLE,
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
                            codes::STORAGE_WITHOUT_STATE,
                            format!("`{}` gives flow but has no state", self.m.name(node.name)),
                            node.span,
                        )
                    }
                };
                let f_own = match self.law_value(taker, (PortVar::P, p), PortVar::F, Linear::Over) {
                    Ok(f) => f,
                    Err(error) => return error,
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::C => {
                // derivative causality: flow = d/dt q(e)
                let e = self.effort(b);
                let q = match self.law_value(taker, (PortVar::E, e), PortVar::Q, Linear::Times) {
                    Ok(q) => q,
                    Err(error) => return error,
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
                let f_own = match self.law_value(taker, (PortVar::E, e), PortVar::F, Linear::Over) {
                    Ok(f) => f,
                    Err(error) => return error,
                };
                let s = self.orient(taker, b);
                self.signed(s, f_own)
            }
            NodeKind::Zero => self.junction_balance(taker, b, Self::flow),
            NodeKind::One => match self.strong_bond(taker) {
                Some(sb) if sb != b => self.flow(sb),
                _ => self.err(
                    codes::JUNCTION_UNDETERMINED,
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
                codes::SOURCE_ASKED_OTHER_VARIABLE,
                format!(
                    "effort source `{}` cannot impose flow",
                    self.m.name(node.name)
                ),
                node.span,
            ),
        }
    }

    /// The wanted variable of a C, I or R from its law, given the other
    /// variable of the law. A law of the given variable is inverted: by a
    /// residual when the wanted variable is a state's (derivative causality),
    /// by [`Deriver::invert`] otherwise. `Err` holds the placeholder of the
    /// reported error for a law of neither variable.
    fn law_value(
        &mut self,
        n: NodeId,
        (given_var, given): (PortVar, ExprId),
        wanted: PortVar,
        linear: Linear,
    ) -> Result<ExprId, ExprId> {
        let m = self.m;
        let node = m.node(n);
        match &node.law {
            Law::Param(k) => {
                let k = self.lower(k, None, node.span);
                Ok(match linear {
                    Linear::Times => self.a.mul(k, given),
                    Linear::Over => self.a.div(given, k),
                })
            }
            Law::Explicit { var, expr } if *var == wanted => {
                let own = [(given_var, given)];
                Ok(self.lower(expr, Some((n, &own)), node.span))
            }
            Law::Explicit { var, expr } if *var == given_var => match wanted {
                PortVar::Q | PortVar::P => {
                    // the state's variable from given = φ(state): solved as a
                    // residual (affine to stay explicit)
                    let (k, y) = self.unknown();
                    let own = [(wanted, y)];
                    let g = self.lower(expr, Some((n, &own)), node.span);
                    let r = self.a.sub(given, g);
                    let quantity = if wanted == PortVar::P {
                        "momentum"
                    } else {
                        "displacement"
                    };
                    self.residuals.push(Residual {
                        unknown: k,
                        residual: r,
                        name: format!(
                            "{quantity} of `{}` (derivative causality)",
                            m.name(node.name)
                        ),
                        span: node.span,
                    });
                    Ok(y)
                }
                PortVar::E | PortVar::F => {
                    let what = if wanted == PortVar::E {
                        "effort"
                    } else {
                        "flow"
                    };
                    Ok(self.invert(n, given, given_var, expr, what))
                }
            },
            _ => Err(self.err(
                codes::UNSUPPORTED_LAW,
                format!("unsupported law of `{}`", m.name(node.name)),
                node.span,
            )),
        }
    }

    /// The strong bond `b`'s effort at a 1-junction, or flow at a 0-junction
    /// (`variable`): the balance Σ_in = Σ_out over the junction's other bonds.
    fn junction_balance(
        &mut self,
        junction: NodeId,
        b: BondId,
        variable: fn(&mut Self, BondId) -> ExprId,
    ) -> ExprId {
        let b_in = self.points_in(b, junction);
        let mut acc = self.a.num(0.0);
        for k in 0..self.adj[junction.idx()].len() {
            let other = self.adj[junction.idx()][k];
            if other == b {
                continue;
            }
            let x = variable(self, other);
            acc = if self.points_in(other, junction) == b_in {
                self.a.sub(acc, x)
            } else {
                self.a.add(acc, x)
            };
        }
        acc
    }
}
