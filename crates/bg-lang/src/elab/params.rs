//! Parameter and signal definitions: units applied to values, each
//! parameter and signal resolved once, on first use.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn unit_of(&mut self, u: Option<&ast::Unit>) -> Option<(f64, Dim)> {
        let u = u?;
        match parse_unit(&u.text) {
            Ok(x) => Some(x),
            Err(ue) => {
                let s = Span::new(
                    u.span.file,
                    u.span.start as usize + ue.start,
                    u.span.start as usize + ue.end.max(ue.start + 1),
                );
                let s = Span {
                    end: s.end.min(u.span.end.max(u.span.start + 1)),
                    ..s
                };
                let mut d = Diagnostic::error(codes::UNKNOWN_UNIT, ue.message, s)
                    .with_label("in this unit");
                if let Some(h) = ue.help {
                    d = d.with_help(h);
                }
                self.err(d);
                None
            }
        }
    }

    /// Apply a written unit to a resolved value: literal values are
    /// converted from the unit; other expressions are checked against it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn apply_unit(
        &mut self,
        what: &str,
        name: &str,
        x: Expr,
        d: MaybeDim,
        unit: Option<(f64, Dim)>,
        uspan: Option<Span>,
        espan: Span,
    ) -> (Expr, MaybeDim) {
        let Some((factor, ud)) = unit else {
            return (x, d);
        };
        if let Some(v) = Self::literal_value(&x) {
            return (Expr::Num(v * factor), Some(ud));
        }
        if numbers_and_time_only(&x) {
            // a function of time written in numbers (`step(0.1, 10) [kN]`)
            // converts, as a plain number does
            let x = if factor == 1.0 {
                x
            } else {
                Expr::bin(BinOp::Mul, Expr::Num(factor), x)
            };
            return (x, Some(ud));
        }
        if let Some(d) = d {
            if d != ud {
                let mut dg = Diagnostic::error(
                    codes::DECLARED_UNIT_MISMATCH,
                    format!("unit mismatch in {what} `{name}`"),
                    espan,
                )
                .with_label(format!("the value is {}", units::show(d)));
                if let Some(us) = uspan {
                    dg = dg.with_secondary(us, format!("declared as {}", units::show(ud)));
                }
                self.err(dg);
            }
        }
        (x, Some(ud))
    }

    pub(super) fn ensure_param(&mut self, p: ParamId) {
        let i = p.idx();
        if self.param_state.get(i) != Some(&EvalState::Todo) {
            return;
        }
        self.param_state[i] = EvalState::Busy;
        self.lazy_depth += 1;
        let name = self
            .model
            .params
            .get(i)
            .map(|x| x.name.clone())
            .unwrap_or_default();
        let (x, d) = match self.param_sources.get(i).copied() {
            Some(ParamSource::Default { scope, expr, unit }) => {
                let mut cx = ResolveCtx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                self.const_only(&cx, "parameter", &name, "declare it as a `signal` instead");
                let u = self.unit_of(unit);
                self.apply_unit("parameter", &name, x, d, u, unit.map(|u| u.span), expr.span)
            }
            Some(ParamSource::Override {
                scope,
                expr,
                unit,
                declared,
            }) => {
                let mut cx = ResolveCtx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                self.const_only(&cx, "parameter", &name, "an instance argument for a parameter must be a parameter expression; to drive it with a signal, make it an `input`");
                let du = self.unit_of_quiet(declared);
                let mut au = self.unit_of(unit);
                match (au, du) {
                    (Some(a), Some(dd)) if a.1 != dd.1 => {
                        if let Some(us) = unit {
                            let dg = Diagnostic::error(
                                codes::DECLARED_UNIT_MISMATCH,
                                format!("unit mismatch in parameter `{name}`"),
                                us.span,
                            )
                            .with_label(format!(
                                "this is {}, the parameter is declared as {}",
                                units::show(a.1),
                                units::show(dd.1)
                            ));
                            let dg = match declared {
                                Some(d) => dg.with_secondary(
                                    d.span,
                                    format!("declared in {}", d.text.trim()),
                                ),
                                None => dg,
                            };
                            self.err(dg);
                        }
                        // the parameter keeps its declared unit: the law
                        // that uses it is not reported again
                        au = Some((a.0, dd.1));
                    }
                    _ => {}
                }
                let u = au.or(du);
                self.apply_unit(
                    "parameter",
                    &name,
                    x,
                    d,
                    u,
                    declared.map(|u| u.span),
                    expr.span,
                )
            }
            None => (Expr::Num(0.0), None),
        };
        self.lazy_depth -= 1;
        let lit = Self::literal_value(&x);
        if let Some(pp) = self.model.params.get_mut(i) {
            pp.dim = d.unwrap_or(Dim::ONE);
            match lit {
                Some(v) => {
                    pp.value = v;
                    pp.expr = None;
                }
                None => {
                    pp.expr = Some(x);
                }
            }
        }
        self.param_dims[i] = d;
        self.param_state[i] = EvalState::Done;
    }

    pub(super) fn unit_of_quiet(&self, u: Option<&ast::Unit>) -> Option<(f64, Dim)> {
        parse_unit(&u?.text).ok()
    }

    pub(super) fn const_only(&mut self, cx: &ResolveCtx, what: &str, name: &str, help: &str) {
        if let Some(s) = cx.dynamic {
            let d = Diagnostic::error(
                codes::CONSTANT_READS_DYNAMIC,
                format!(
                    "{what} `{name}` must be constant, but it reads a signal, a node or the time"
                ),
                s,
            )
            .with_label("not a parameter")
            .with_help(help.to_string());
            self.err(d);
        }
    }

    pub(super) fn ensure_signal(&mut self, s: SignalId) {
        let i = s.idx();
        if self.signal_state.get(i) != Some(&EvalState::Todo) {
            return;
        }
        self.signal_state[i] = EvalState::Busy;
        self.lazy_depth += 1;
        let name = self
            .model
            .signals
            .get(i)
            .map(|x| x.name.clone())
            .unwrap_or_default();
        let (kind, d) = match self.signal_sources.get(i).copied() {
            Some(SignalSource::Algebraic { scope, expr, unit }) => {
                let mut cx = ResolveCtx::new(scope);
                let (x, d) = self.resolve(expr, &mut cx);
                // without a unit, a signal of numbers and the time
                // (`step(0.1, 10)`) is in the SI unit of where it is used, as
                // a plain number is
                let d = d.filter(|_| unit.is_some() || !numbers_and_time_only(&x));
                let u = self.unit_of(unit);
                let (x, d) =
                    self.apply_unit("signal", &name, x, d, u, unit.map(|u| u.span), expr.span);
                (SignalKind::Algebraic(x), d)
            }
            Some(SignalSource::State { scope, init, unit }) => {
                let mut cx = ResolveCtx::new(scope);
                let (x, d) = self.resolve(init, &mut cx);
                self.const_only(
                    &cx,
                    "the initial value of state",
                    &name,
                    "a state starts from a parameter expression",
                );
                let u = self.unit_of(unit);
                let (x, d) =
                    self.apply_unit("state", &name, x, d, u, unit.map(|u| u.span), init.span);
                (
                    SignalKind::State {
                        der: Expr::Num(0.0),
                        init: x,
                    },
                    d,
                )
            }
            Some(SignalSource::Input { unit, binding }) => {
                let u = self.unit_of(unit);
                match binding {
                    Some((scope, expr, aunit)) => {
                        let mut cx = ResolveCtx::new(scope);
                        let (x, d) = self.resolve(expr, &mut cx);
                        let au = self.unit_of(aunit);
                        let (x, d) = if au.is_some() {
                            self.apply_unit(
                                "input",
                                &name,
                                x,
                                d,
                                au,
                                aunit.map(|u| u.span),
                                expr.span,
                            )
                        } else {
                            (x, d)
                        };
                        let (x, d) = match (u, Self::literal_value(&x)) {
                            (Some(uu), Some(_)) if au.is_none() => self.apply_unit(
                                "input",
                                &name,
                                x,
                                d,
                                Some(uu),
                                unit.map(|u| u.span),
                                expr.span,
                            ),
                            _ => {
                                if let (Some(uu), Some(dd)) = (u, d) {
                                    if uu.1 != dd {
                                        let mut dg = Diagnostic::error(
                                            codes::DECLARED_UNIT_MISMATCH,
                                            format!("unit mismatch in input `{name}`"),
                                            expr.span,
                                        )
                                        .with_label(format!("the value is {}", units::show(dd)));
                                        if let Some(us) = unit {
                                            dg = dg.with_secondary(
                                                us.span,
                                                format!("declared as {}", units::show(uu.1)),
                                            );
                                        }
                                        self.err(dg);
                                    }
                                }
                                (x, u.map(|x| x.1).or(d))
                            }
                        };
                        (SignalKind::Algebraic(x), d)
                    }
                    None => (SignalKind::Algebraic(Expr::Num(0.0)), u.map(|x| x.1)),
                }
            }
            None => (SignalKind::Algebraic(Expr::Num(0.0)), None),
        };
        self.lazy_depth -= 1;
        if let Some(sg) = self.model.signals.get_mut(i) {
            sg.kind = kind;
            sg.dim = d;
        }
        self.signal_dims[i] = d;
        self.signal_state[i] = EvalState::Done;
    }
}

/// Made of numbers and the time only (no parameter, signal, node or
/// table): an element value such as `step(0.1, 10)` or `5 * sin(2 * pi * t)`
/// is then in the SI unit of the element's law, as a plain number is.
pub(super) fn numbers_and_time_only(e: &Expr) -> bool {
    let mut ok = true;
    e.walk(&mut |x| {
        if matches!(
            x,
            Expr::Param(_) | Expr::Signal(_) | Expr::NodeVar(..) | Expr::Table(..)
        ) {
            ok = false
        }
    });
    ok
}

/// Is the expression built from literals only?
pub(super) fn literal_only(e: &Expr) -> bool {
    let mut ok = true;
    e.walk(&mut |x| {
        if matches!(
            x,
            Expr::Param(_) | Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) | Expr::Table(..)
        ) {
            ok = false
        }
        if let Expr::Call(b, _) = x {
            if b.reads_time() {
                ok = false
            }
        }
    });
    ok
}
