//! Walking the causal graph: bond orientation, sensors, and the memoised effort and flow of each bond.

use super::*;

impl Deriver<'_> {
    pub(super) fn one_bond(&self, n: NodeId) -> Option<BondId> {
        self.adj[n.idx()].first().copied()
    }

    /// Sign of an element's own flow relative to its bond's flow: +1 when the
    /// bond points into the element.
    pub(super) fn orient(&self, n: NodeId, b: BondId) -> f64 {
        if self.m.bond(b).to == n {
            1.0
        } else {
            -1.0
        }
    }

    pub(super) fn signed(&mut self, s: f64, e: ExprId) -> ExprId {
        if s > 0.0 {
            e
        } else {
            self.a.neg(e)
        }
    }

    pub(super) fn sensor(&mut self, n: NodeId, v: PortVar, span: Span) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        let kind = node.kind;
        match v {
            PortVar::E | PortVar::F => {
                if kind.is_junction() {
                    let strong = match self.strong_bond(n) {
                        Some(b) => b,
                        None => return self.a.num(0.0),
                    };
                    match (kind, v) {
                        (NodeKind::Zero, PortVar::E) => self.effort(strong),
                        (NodeKind::One, PortVar::F) => self.flow(strong),
                        // elaboration refuses this sensor (E0362)
                        _ => self.err(
                            codes::INTERNAL_ERROR,
                            format!(
                                "internal error: `{}({})` reached the derivation, but a {}-junction has no single {}",
                                v.letter(),
                                self.m.name(node.name),
                                kind.keyword(),
                                if v == PortVar::E { "effort" } else { "flow" }
                            ),
                            span,
                        ),
                    }
                } else if kind.is_two_port() {
                    // elaboration refuses this sensor (E0361)
                    self.err(
                        codes::INTERNAL_ERROR,
                        format!(
                            "internal error: `{}({})` reached the derivation, but a two-port has two efforts and two flows",
                            v.letter(),
                            self.m.name(node.name)
                        ),
                        span,
                    )
                } else {
                    let b = match self.one_bond(n) {
                        Some(b) => b,
                        None => return self.a.num(0.0),
                    };
                    if v == PortVar::E {
                        self.effort(b)
                    } else {
                        let f = self.flow(b);
                        if kind.is_source() {
                            f
                        } else {
                            let s = self.orient(n, b);
                            self.signed(s, f)
                        }
                    }
                }
            }
            PortVar::Q | PortVar::P => {
                if let Some(st) = self.state_of(n) {
                    let matches = (kind == NodeKind::C && v == PortVar::Q)
                        || (kind == NodeKind::I && v == PortVar::P);
                    if matches {
                        return self.state_sym(st);
                    }
                }
                // derivative-causality storage: its energy variable is g(x)
                if let Some(l) = self.lambdas.iter().find(|l| l.node == n) {
                    let matches = (kind == NodeKind::C && v == PortVar::Q)
                        || (kind == NodeKind::I && v == PortVar::P);
                    if matches {
                        return l.g;
                    }
                }
                if let Some(&st) = self.sensor_state.get(&(n, v)) {
                    return self.state_sym(st);
                }
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    format!("{}({})", v.letter(), self.m.name(node.name)),
                    StateKind::SensorIntegral(n, v),
                    zero,
                    span,
                );
                self.sensor_state.insert((n, v), st);
                self.state_sym(st)
            }
        }
    }

    /// The end of bond `b` that receives effort.
    pub(super) fn effort_taker(&self, b: BondId) -> NodeId {
        let bond = self.m.bond(b);
        match self.c.strokes[b.idx()] {
            Stroke::AtTo => bond.to,
            Stroke::AtFrom => bond.from,
        }
    }
    pub(super) fn other_end(&self, b: BondId, n: NodeId) -> NodeId {
        let bond = self.m.bond(b);
        if bond.from == n {
            bond.to
        } else {
            bond.from
        }
    }
    /// 0-junction: the bond on which it receives effort; 1-junction: the bond
    /// on which it gives effort (receives flow).
    pub(super) fn strong_bond(&self, j: NodeId) -> Option<BondId> {
        let kind = self.m.node(j).kind;
        self.adj[j.idx()].iter().copied().find(|&b| {
            let takes_effort = self.effort_taker(b) == j;
            match kind {
                NodeKind::Zero => takes_effort,
                _ => !takes_effort,
            }
        })
    }
    pub(super) fn points_in(&self, b: BondId, n: NodeId) -> bool {
        self.m.bond(b).to == n
    }

    pub(super) fn effort(&mut self, b: BondId) -> ExprId {
        self.value(Var::E(b))
    }
    pub(super) fn flow(&mut self, b: BondId) -> ExprId {
        self.value(Var::F(b))
    }

    pub(super) fn value(&mut self, v: Var) -> ExprId {
        let vi = v.idx();
        if let Some(e) = self.memo[vi] {
            return e;
        }
        if self.in_progress[vi] {
            // re-entered: an algebraic loop. Tear here.
            let (k, z) = self.unknown();
            self.torn.insert(v, k);
            self.memo[vi] = Some(z);
            return z;
        }
        self.in_progress[vi] = true;
        let e = match v {
            Var::E(b) => self.compute_effort(b),
            Var::F(b) => self.compute_flow(b),
        };
        self.in_progress[vi] = false;
        if let Some(&k) = self.torn.get(&v) {
            let z = self.a.sym(Sym::Unknown(k));
            let r = self.a.sub(z, e);
            let (b, what) = match v {
                Var::E(b) => (b, "effort"),
                Var::F(b) => (b, "flow"),
            };
            self.residuals.push(Residual {
                unknown: k,
                residual: r,
                name: format!("{what} of bond {} (algebraic loop)", bond_name(self.m, b)),
                span: self.m.bond(b).span,
            });
            z
        } else {
            self.memo[vi] = Some(e);
            let (b, what) = match v {
                Var::E(b) => (b, "e"),
                Var::F(b) => (b, "f"),
            };
            let m = self.m;
            self.named
                .push_with(e, m.bond(b).span, |s| write_bond_var_name(s, m, what, b));
            e
        }
    }

    pub(super) fn modulus(&mut self, n: NodeId) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        match &node.law {
            Law::Param(e) => self.lower(e, None, node.span),
            Law::Explicit { expr, .. } => self.lower(expr, None, node.span),
            Law::None => self.err(
                codes::MISSING_MODULUS,
                format!("`{}` has no modulus", self.m.name(node.name)),
                node.span,
            ),
        }
    }

    /// Solve `given = law(y)` for y (an inverted law): symbolic when affine.
    pub(super) fn invert(
        &mut self,
        n: NodeId,
        given: ExprId,
        law_var: PortVar,
        law: &Expr,
        what: &str,
    ) -> ExprId {
        let m = self.m;
        let node = m.node(n);
        let (k, y) = self.unknown();
        let input = match law_var {
            PortVar::F => PortVar::E,
            PortVar::E => PortVar::F,
            PortVar::Q => PortVar::E,
            PortVar::P => PortVar::F,
        };
        let own = [(input, y)];
        let g = self.lower(law, Some((n, &own)), node.span);
        let r = self.a.sub(given, g);
        self.residuals.push(Residual {
            unknown: k,
            residual: r,
            name: format!("{what} of `{}` (law inverted)", self.m.name(node.name)),
            span: node.span,
        });
        y
    }
}
