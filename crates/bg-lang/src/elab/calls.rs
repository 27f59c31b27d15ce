//! Calls: builtin functions (arity, dimension rule) and user functions,
//! inlined with their arguments.

use super::*;
use crate::builtins::DimRule;

pub(super) fn is_reserved_fn(n: &str) -> bool {
    matches!(n, "e" | "f" | "q" | "p" | "der" | "table") || Builtin::from_name(n).is_some()
}

pub(super) fn reserved_fn(name: &ast::Ident) -> Diagnostic {
    Diagnostic::error(codes::RESERVED_FUNCTION_NAME, format!("`{}` cannot be a function name", name.name), name.span)
        .with_label("reserved")
        .with_help("`e`, `f`, `q`, `p` are sensors, `der` and `table` are built in, and so are the built-in functions; choose another name")
}

pub(super) fn has_literal_factor(e: &Expr) -> bool {
    let mut r = false;
    e.walk(&mut |x| {
        if let Expr::Bin(BinOp::Mul | BinOp::Div, a, b) = x {
            let lit = |y: &Expr| matches!(y, Expr::Num(v) if *v != 1.0 && *v != -1.0);
            r |= lit(a) || lit(b);
        }
    });
    r
}

pub(super) fn builtin_signature(b: Builtin) -> String {
    format!("it is called as `{}`", b.signature())
}

impl<'a> Elab<'a> {
    pub(super) fn resolve_call(
        &mut self,
        e: &'a ast::Expr,
        f: &'a ast::Ident,
        args: &'a [ast::Expr],
        cx: &mut ResolveCtx,
    ) -> (Expr, MaybeDim) {
        let zero = (Expr::Num(0.0), None);
        let sensor = match f.name.as_str() {
            "e" => Some(PortVar::E),
            "f" => Some(PortVar::F),
            "q" => Some(PortVar::Q),
            "p" => Some(PortVar::P),
            _ => None,
        };
        if let Some(v) = sensor {
            return self.sensor(e, v, args, cx);
        }
        if f.name == "der" {
            let d = Diagnostic::error(codes::DER_OF_NON_STATE, "`der()` can only start a state equation", e.span)
                .with_label("not allowed in an expression")
                .with_help("write `der(x) = ...` as its own statement, with `state x = ...`; read the derivative through a signal");
            self.err(d);
            return zero;
        }
        if f.name == "table" {
            let (Some(first), Some(x), 2) = (args.first(), args.get(1), args.len()) else {
                let d = Diagnostic::error(
                    codes::BUILTIN_ARITY,
                    format!("`table` expects 2 arguments, got {}", args.len()),
                    e.span,
                )
                .with_label("wrong number of arguments")
                .with_help("read a table with `table(NAME, x)`");
                self.err(d);
                return zero;
            };
            let tid = match &first.kind {
                ExprKind::Name(p) if p.parts.len() == 1 => {
                    match self.ent(cx.scope, p.text().as_str()) {
                        Some(Entity::Table(t)) => Some(t),
                        _ => None,
                    }
                }
                _ => None,
            };
            let Some(tid) = tid else {
                let tables: Vec<String> = self
                    .scopes
                    .get(cx.scope)
                    .map(|s| {
                        s.names
                            .order()
                            .iter()
                            .filter(|n| {
                                matches!(s.names.get(n).map(|x| x.0), Some(Entity::Table(_)))
                            })
                            .map(|n| n.to_string())
                            .collect()
                    })
                    .unwrap_or_default();
                let mut d = Diagnostic::error(codes::UNKNOWN_NAME, "unknown table", first.span)
                    .with_label("not a table of this component");
                if let ExprKind::Name(p) = &first.kind {
                    if let Some(s) = did_you_mean(&p.text(), tables.iter().map(|s| s.as_str())) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    }
                }
                self.err(d);
                return zero;
            };
            let (x, _) = self.resolve(x, cx);
            return (Expr::Table(tid, Box::new(x)), None);
        }
        if let Some(b) = Builtin::from_name(&f.name) {
            if args.len() != b.arity() {
                let d = Diagnostic::error(
                    codes::BUILTIN_ARITY,
                    format!(
                        "`{}` expects {} argument{}, got {}",
                        b.name(),
                        b.arity(),
                        if b.arity() == 1 { "" } else { "s" },
                        args.len()
                    ),
                    e.span,
                )
                .with_label("wrong number of arguments")
                .with_help(builtin_signature(b));
                self.err(d);
                return zero;
            }
            let mut xs = Vec::new();
            let mut ds = Vec::new();
            for a in args {
                let (x, d) = self.resolve(a, cx);
                xs.push(x);
                ds.push(d);
            }
            if b.reads_time() {
                cx.mark(e.span);
            }
            let d0 = ds.first().copied().flatten();
            let dv = |i: usize| ds.get(i).copied().flatten();
            let what = format!("the arguments of `{}`", b.name());
            let d = match b.dim_rule() {
                DimRule::SameAsFirst => d0,
                DimRule::AllSame => {
                    let mut d = d0;
                    for i in 1..ds.len() {
                        d = self.agree(&what, e.span, d, dv(i));
                    }
                    d
                }
                DimRule::Dimensionless => Some(Dim::ONE),
                DimRule::DimensionlessArgument => {
                    // A plain number in a product may carry an implicit unit
                    // (`sin(2 * pi * 2 * t)`: the second 2 is 2 Hz), so such
                    // arguments are not checked.
                    let literal_factor = xs.first().is_some_and(has_literal_factor);
                    if let (Some(d), false) = (d0, literal_factor) {
                        if d != Dim::ONE {
                            let sp = args.first().map_or(e.span, |a| a.span);
                            let dg = Diagnostic::error(
                                codes::TRANSCENDENTAL_NOT_DIMENSIONLESS,
                                format!("the argument of `{}` must be dimensionless", b.name()),
                                sp,
                            )
                            .with_label(format!("this is {}", units::show(d)));
                            self.err(dg);
                        }
                    }
                    Some(Dim::ONE)
                }
                DimRule::AgreeingArgumentsDimensionless => {
                    self.agree(&what, e.span, dv(0), dv(1));
                    Some(Dim::ONE)
                }
                DimRule::Sqrt => d0.and_then(|d| units::powf(d, 0.5)),
                DimRule::Power => {
                    let ex = xs.get(1).cloned().unwrap_or(Expr::Num(1.0));
                    self.pow_dim(d0, &ex, e.span)
                }
                DimRule::TimeFunction { times_time: false } => ds.last().copied().flatten(),
                DimRule::TimeFunction { times_time: true } => ds
                    .last()
                    .copied()
                    .flatten()
                    .map(|d| units::mul(d, dim(0, 0, 1, 0))),
            };
            return (Expr::Call(b, xs), d);
        }
        // User functions.
        let def = self
            .scopes
            .get(cx.scope)
            .and_then(|s| s.fns.get(f.name.as_str()).copied())
            .or_else(|| self.global_fns.get(f.name.as_str()).copied());
        let Some(def) = def else {
            let is_table = matches!(self.ent(cx.scope, f.name.as_str()), Some(Entity::Table(_)));
            let mut cands: Vec<String> =
                Builtin::ALL.iter().map(|b| b.name().to_string()).collect();
            if let Some(s) = self.scopes.get(cx.scope) {
                cands.extend(s.fns.keys().cloned());
            }
            cands.extend(self.global_fns.keys().cloned());
            cands.sort();
            let mut d = Diagnostic::error(
                codes::UNKNOWN_FUNCTION,
                format!("unknown function `{}`", f.name),
                f.span,
            )
            .with_label("not a built-in or user function");
            if is_table {
                d = d.with_help(format!(
                    "`{0}` is a table: read it with `table({0}, x)`",
                    f.name
                ));
            } else if let Some(s) = did_you_mean(&f.name, cands.iter().map(|s| s.as_str())) {
                d = d.with_help(format!("did you mean `{s}`?"));
            } else {
                d = d.with_help("define it with `fn NAME(args) = expr`");
            }
            self.err(d);
            return zero;
        };
        if args.len() != def.params.len() {
            let d = Diagnostic::error(
                codes::FUNCTION_ARITY,
                format!(
                    "function `{}` expects {} argument{}, got {}",
                    f.name,
                    def.params.len(),
                    if def.params.len() == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
            )
            .with_label("wrong number of arguments")
            .with_secondary(
                def.name.span,
                format!(
                    "defined here as `{}({})`",
                    f.name,
                    def.params
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
            self.err(d);
            return zero;
        }
        if cx.fn_stack.iter().any(|s| *s == f.name) {
            let mut chain = cx.fn_stack.clone();
            chain.push(f.name.as_str().to_owned());
            let d = Diagnostic::error(
                codes::RECURSIVE_FUNCTION,
                format!("recursive function: {}", chain.join(" → ")),
                f.span,
            )
            .with_label("calls itself")
            .with_secondary(def.name.span, format!("`{}` defined here", f.name))
            .with_help("functions are inlined and cannot call themselves, directly or through another function");
            self.err(d);
            return zero;
        }
        if cx.fn_stack.len() >= MAX_CALL_DEPTH {
            let d = Diagnostic::error(
                codes::NESTING_LIMIT,
                format!("function calls nested too deeply (the limit is {MAX_CALL_DEPTH})"),
                f.span,
            );
            self.err(d);
            return zero;
        }
        let mut amap = FxHashMap::default();
        for (p, a) in def.params.iter().zip(args) {
            let r = self.resolve(a, cx);
            amap.insert(p.name.as_str().to_owned(), r);
        }
        let mut stack = cx.fn_stack.clone();
        stack.push(f.name.as_str().to_owned());
        let mut sub = ResolveCtx {
            scope: def.scope.unwrap_or(usize::MAX),
            law: None,
            args: Some(&amap),
            in_fn: Some(&def.name.name),
            fn_stack: stack,
            dynamic: None,
            depth: cx.depth + 1,
        };
        let r = self.resolve(def.body, &mut sub);
        if let Some(s) = sub.dynamic {
            cx.mark(s);
        }
        r
    }
}
