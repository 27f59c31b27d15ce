//! The states (integral storage, signal states, sensor integrators) and their initial values.

use super::*;

impl Deriver<'_> {
    pub(super) fn declare_states(&mut self) {
        for (i, node) in self.m.nodes.iter().enumerate() {
            let id = NodeId::from(i);
            if !node.kind.is_storage() {
                continue;
            }
            if let Some(StorageCausality::Integral) = self.c.storage.get(i).and_then(|s| s.as_ref())
            {
                let (kind, letter) = if node.kind == NodeKind::C {
                    (StateKind::Displacement(id), "q")
                } else {
                    (StateKind::Momentum(id), "p")
                };
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    [self.m.name(node.name), ".", letter].concat(),
                    kind,
                    zero,
                    node.span,
                );
                self.node_state[i] = st;
                self.node_states.push((id, st));
            }
        }
        for (i, s) in self.m.signals.iter().enumerate() {
            if let SignalKind::State { .. } = s.kind {
                let zero = self.a.num(0.0);
                let st = self.add_state(
                    s.name.clone(),
                    StateKind::Signal(SignalId::from(i)),
                    zero,
                    s.span,
                );
                self.signal_state.insert(SignalId::from(i), st);
            }
        }
    }

    /// Initial values need the laws (e.g. `init e = p0` of a C), so they are
    /// computed after the states exist.
    pub(super) fn initial_values(&mut self) {
        let entries = self.node_states.clone();
        for (n, s) in entries {
            let node = self.m.node(n);
            let init = match &node.init {
                None => self.a.num(0.0),
                Some(b) => {
                    let (var, e) = &**b;
                    let v = self.lower_param_expr(e, node.span);
                    match (node.kind, var) {
                        (NodeKind::C, PortVar::Q) | (NodeKind::I, PortVar::P) => v,
                        (NodeKind::C, PortVar::E) | (NodeKind::I, PortVar::F) => {
                            match &node.law {
                                Law::Param(coef) => {
                                    let c = self.lower_param_expr(coef, node.span);
                                    self.a.mul(c, v)
                                }
                                Law::Explicit { var: lv, expr } if lv.letter() != var.letter() => {
                                    // q = g(e) written explicitly: evaluate it at e0
                                    let own = [(*var, v)];
                                    self.lower(expr, Some((n, &own)), node.span)
                                }
                                _ => self.err(
                                    codes::INIT_NOT_CONVERTIBLE,
                                    format!(
                                        "cannot compute the initial {} of `{}` from its {}: its law gives {} from the state",
                                        if node.kind == NodeKind::C { "displacement" } else { "momentum" },
                                        self.m.name(node.name),
                                        var.letter(),
                                        var.letter()
                                    ),
                                    node.span,
                                ),
                            }
                        }
                        _ => self.err(
                            codes::INIT_NOT_APPLICABLE,
                            format!(
                                "`init {}` does not apply to `{}`",
                                var.letter(),
                                self.m.name(node.name)
                            ),
                            node.span,
                        ),
                    }
                }
            };
            self.states[s as usize].init = init;
        }
        let mut sigs: Vec<(SignalId, u32)> =
            self.signal_state.iter().map(|(&g, &s)| (g, s)).collect();
        sigs.sort_by_key(|e| e.1);
        for (g, s) in sigs {
            if let SignalKind::State { init, .. } = &self.m.signal(g).kind {
                let span = self.m.signal(g).span;
                let v = self.lower_param_expr(init, span);
                self.states[s as usize].init = v;
            }
        }
    }
}
