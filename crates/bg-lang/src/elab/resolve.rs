//! Name resolution: AST expressions to IR expressions with their dimension,
//! names looked up through scopes and instances, sensors.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn literal_value(e: &Expr) -> Option<f64> {
        if literal_only(e) {
            eval(e, &[], &[])
        } else {
            None
        }
    }

    pub(super) fn resolve(&mut self, e: &'a ast::Expr, cx: &mut ResolveCtx) -> (Expr, MaybeDim) {
        match &e.kind {
            ExprKind::Error => (Expr::Num(0.0), None),
            ExprKind::Num(v) => (Expr::Num(*v), if *v == 0.0 { None } else { Some(Dim::ONE) }),
            ExprKind::Name(p) => self.resolve_name(p, cx),
            ExprKind::Unary(op, a) => {
                let (x, d) = self.resolve(a, cx);
                match op {
                    UnOp::Neg => (Expr::Neg(Box::new(x)), d),
                    UnOp::Not => (Expr::Not(Box::new(x)), Some(Dim::ONE)),
                }
            }
            ExprKind::Bin(op, a, b) => {
                let (x, da) = self.resolve(a, cx);
                let (y, db) = self.resolve(b, cx);
                let d = match op {
                    BinOp::Add | BinOp::Sub => {
                        let w = if *op == BinOp::Add {
                            "an addition"
                        } else {
                            "a subtraction"
                        };
                        self.agree(w, e.span, da, db)
                    }
                    BinOp::Mul => match (da, db) {
                        (Some(p), Some(q)) => Some(units::mul(p, q)),
                        _ => None,
                    },
                    BinOp::Div => match (da, db) {
                        (Some(p), Some(q)) => Some(units::div(p, q)),
                        (None, Some(q)) if matches!(x, Expr::Num(v) if v == 0.0) => {
                            Some(units::inv(q))
                        }
                        _ => None,
                    },
                    BinOp::Pow => self.pow_dim(da, &y, b.span),
                    BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                        self.agree("a comparison", e.span, da, db);
                        Some(Dim::ONE)
                    }
                    BinOp::And | BinOp::Or => Some(Dim::ONE),
                };
                (Expr::bin(*op, x, y), d)
            }
            ExprKind::If(c, a, b) => {
                let (c, _) = self.resolve(c, cx);
                let (x, da) = self.resolve(a, cx);
                let (y, db) = self.resolve(b, cx);
                let d = self.agree("the branches of `if`", e.span, da, db);
                (Expr::If(Box::new(c), Box::new(x), Box::new(y)), d)
            }
            ExprKind::Call(f, args) => self.resolve_call(e, f, args, cx),
        }
    }

    pub(super) fn own_var(&self, name: &str, cx: &ResolveCtx) -> Option<(NodeId, PortVar)> {
        let (n, k) = cx.law?;
        let v = match name {
            "e" => PortVar::E,
            "f" => PortVar::F,
            "q" if k == NodeKind::C => PortVar::Q,
            "p" if k == NodeKind::I => PortVar::P,
            _ => return None,
        };
        Some((n, v))
    }

    pub(super) fn resolve_name(
        &mut self,
        p: &'a ast::Path,
        cx: &mut ResolveCtx,
    ) -> (Expr, MaybeDim) {
        let zero = (Expr::Num(0.0), None);
        let Some(first) = p.parts.first() else {
            return zero;
        };
        if p.parts.len() == 1 {
            if let Some(args) = cx.args {
                if let Some((x, d)) = args.get(first.name.as_str()) {
                    return (x.clone(), *d);
                }
            }
            if let Some((n, v)) = self.own_var(&first.name, cx) {
                cx.mark(first.span);
                let d = var_dim(self.node_domains.get(n.idx()).copied().flatten(), v);
                return (Expr::NodeVar(n, v), d);
            }
        }
        let mut cur = cx.scope;
        for (i, part) in p.parts.iter().enumerate() {
            let last = i + 1 == p.parts.len();
            let ent = self.ent(cur, part.name.as_str());
            let Some(ent) = ent else {
                if i == 0 && part.name == "t" && p.parts.len() == 1 {
                    cx.mark(part.span);
                    return (Expr::Time, Some(dim(0, 0, 1, 0)));
                }
                if i == 0 && part.name == "pi" && p.parts.len() == 1 {
                    return (Expr::Num(std::f64::consts::PI), Some(Dim::ONE));
                }
                self.unknown_name(cur, i > 0, part, cx);
                return zero;
            };
            if cx.in_fn.is_some() && i == 0 {
                if let Some(fname) = cx.in_fn {
                    if !matches!(ent, Entity::Param(_)) {
                        let d = Diagnostic::error(
                            codes::FUNCTION_READS_OUTSIDE,
                            format!("function `{fname}` cannot read `{}`", part.name),
                            part.span,
                        )
                        .with_label("functions see only their arguments and parameters")
                        .with_help(format!(
                            "pass it as an argument: `fn {fname}(..., {})`",
                            part.name
                        ));
                        self.err(d);
                        return zero;
                    }
                }
            }
            match ent {
                Entity::Instance(c) if !last => cur = c,
                Entity::Param(id) if last => {
                    let d = self.param_dim(id);
                    return (Expr::Param(id), d);
                }
                Entity::Signal(id) if last => {
                    cx.mark(part.span);
                    let d = self.signal_dim(id);
                    return (Expr::Signal(id), d);
                }
                _ => {
                    let (what, help) = match ent {
                        Entity::Node(_) | Entity::Port(_) => (
                            "a node",
                            format!("read a node with a sensor: `e({0})`, `f({0})`, `q({0})` or `p({0})`", p.text()),
                        ),
                        Entity::Instance(c) => (
                            "a component instance",
                            format!(
                                "use one of its names, e.g. `{}.{}`",
                                p.text(),
                                self.scopes.get(c).and_then(|s| s.names.order().first().copied()).unwrap_or("x")
                            ),
                        ),
                        Entity::Table(_) => ("a table", format!("read a table with `table({}, x)`", p.text())),
                        _ => (
                            "not an instance",
                            "only instances have names inside them".to_string(),
                        ),
                    };
                    let sp = if last { p.span } else { part.span };
                    let d = Diagnostic::error(
                        codes::NOT_A_VALUE,
                        format!(
                            "`{}` is {what}, not a value",
                            if last {
                                p.text()
                            } else {
                                part.name.as_str().to_owned()
                            }
                        ),
                        sp,
                    )
                    .with_label(what.to_string())
                    .with_help(help);
                    self.err(d);
                    return zero;
                }
            }
        }
        zero
    }

    /// The scope to report an unknown `part` in, or `None` when there is
    /// nothing to report: the scope is gone, or (looked up from outside)
    /// the name is poisoned by an earlier error.
    pub(super) fn scope_to_report(
        &self,
        scope: usize,
        inside: bool,
        part: &ast::Ident,
    ) -> Option<&Scope<'a>> {
        if !inside
            && self
                .poisoned
                .contains(&(scope, part.name.as_str().to_owned()))
        {
            return None;
        }
        self.scopes.get(scope)
    }

    pub(super) fn unknown_name(
        &mut self,
        scope: usize,
        inside: bool,
        part: &ast::Ident,
        cx: &ResolveCtx,
    ) {
        let Some(sc) = self.scope_to_report(scope, inside, part) else {
            return;
        };
        let mut cands: Vec<String> = sc
            .names
            .order()
            .iter()
            .filter(|n| {
                let e = sc.names.get(n).map(|x| x.0);
                if cx.in_fn.is_some() && !inside {
                    matches!(e, Some(Entity::Param(_)))
                } else {
                    matches!(
                        e,
                        Some(Entity::Param(_) | Entity::Signal(_) | Entity::Instance(_))
                    )
                }
            })
            .map(|n| n.to_string())
            .collect();
        if !inside {
            if let Some(a) = cx.args {
                cands.extend(a.keys().cloned());
            }
            if let Some((_, k)) = cx.law {
                cands.push("e".into());
                cands.push("f".into());
                if k == NodeKind::C {
                    cands.push("q".into());
                }
                if k == NodeKind::I {
                    cands.push("p".into());
                }
            }
            cands.push("t".into());
            cands.push("pi".into());
        }
        let msg = if inside {
            format!("`{}` has no `{}`", sc.comp_name, part.name)
        } else {
            format!("unknown name `{}`", part.name)
        };
        let mut d =
            Diagnostic::error(codes::UNKNOWN_NAME, msg, part.span).with_label("not declared");
        if let Some(s) = did_you_mean(&part.name, cands.iter().map(|s| s.as_str())) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if !inside && cx.law.is_some() && matches!(part.name.as_str(), "q" | "p") {
            d = d.with_help("`q` is the own variable of a C law only, `p` of an I law only");
        }
        self.err(d);
    }

    pub(super) fn sensor(
        &mut self,
        e: &'a ast::Expr,
        v: PortVar,
        args: &'a [ast::Expr],
        cx: &mut ResolveCtx,
    ) -> (Expr, MaybeDim) {
        let zero = (Expr::Num(0.0), None);
        let letter = v.letter();
        let path = match args {
            [a] => match &a.kind {
                ExprKind::Name(p) => p,
                _ => {
                    let d = Diagnostic::error(
                        codes::SENSOR_NOT_NODE,
                        format!("`{letter}()` reads a node: its argument must be a node name"),
                        a.span,
                    )
                    .with_label("not a node name");
                    self.err(d);
                    return zero;
                }
            },
            _ => {
                let d = Diagnostic::error(
                    codes::BUILTIN_ARITY,
                    format!("sensor `{letter}` expects 1 argument, got {}", args.len()),
                    e.span,
                )
                .with_label("wrong number of arguments");
                self.err(d);
                return zero;
            }
        };
        if let Some(f) = cx.in_fn {
            let d = Diagnostic::error(
                codes::FUNCTION_READS_OUTSIDE,
                format!("function `{f}` cannot read a sensor"),
                e.span,
            )
            .with_label("functions see only their arguments and parameters")
            .with_help("pass the sensor reading as an argument");
            self.err(d);
            return zero;
        }
        let Some(n) = self.node_path(cx.scope, path, false, 0) else {
            return zero;
        };
        cx.mark(e.span);
        let Some(node) = self.model.nodes.get(n.idx()) else {
            return zero;
        };
        let kind = node.kind;
        let nname = path.text();
        if kind.is_two_port() {
            let d = Diagnostic::error(
                codes::SENSOR_ON_TWO_PORT,
                format!("`{letter}({nname})` cannot read a {kind}: a two-port element has a different {} on each side", if matches!(v, PortVar::E | PortVar::P) { "effort" } else { "flow" }),
                e.span,
            )
            .with_label(format!("`{nname}` is a {kind}"))
            .with_help("read the junction on the side you mean instead");
            self.err(d);
            return zero;
        }
        let bad = (kind == NodeKind::Zero && matches!(v, PortVar::F | PortVar::Q))
            || (kind == NodeKind::One && matches!(v, PortVar::E | PortVar::P));
        if bad {
            let (jk, common, other) = if kind == NodeKind::Zero {
                ("0-junction", "effort", "flow")
            } else {
                ("1-junction", "flow", "effort")
            };
            let d = Diagnostic::error(
                codes::AMBIGUOUS_SENSOR,
                format!("`{letter}({nname})` is ambiguous: `{nname}` is a {jk}, which has one {common} but a different {other} on each bond"),
                e.span,
            )
            .with_label(format!("{other} of a {jk}"))
            .with_help(format!(
                "read the {other} of an element on one of its bonds, or `{}({nname})` for its {common}",
                if kind == NodeKind::Zero { "e" } else { "f" }
            ));
            self.err(d);
            return zero;
        }
        let d = var_dim(self.node_domains.get(n.idx()).copied().flatten(), v);
        (Expr::NodeVar(n, v), d)
    }
}
