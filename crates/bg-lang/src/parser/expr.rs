//! Expressions: precedence climbing over pest pairs, with the nesting limit.

use super::*;

impl Builder<'_> {
    pub(super) fn too_deep(&mut self, span: Span) -> Expr {
        self.diags.push(
            Diagnostic::error(
                codes::NESTING_LIMIT,
                format!("expression nested too deeply (the limit is {MAX_NESTING} levels)"),
                span,
            )
            .with_label("nesting limit exceeded here")
            .with_help("split the expression with intermediate `param`s, `signal`s or functions"),
        );
        Expr {
            kind: ExprKind::Error,
            span,
        }
    }

    /// `expr = unary ~ (op ~ unary)*` with precedence climbing (iterative).
    pub(super) fn expr(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let mut operands: Vec<(Expr, usize)> = Vec::new();
        let mut ops: Vec<BinOp> = Vec::new();
        for x in p.into_inner() {
            if x.as_rule() == Rule::unary {
                let e = self.unary(x, depth + 1);
                operands.push((e, 1));
                continue;
            }
            let op = match x.as_rule() {
                Rule::op_or => BinOp::Or,
                Rule::op_and => BinOp::And,
                Rule::op_eq => BinOp::Eq,
                Rule::op_ne => BinOp::Ne,
                Rule::op_le => BinOp::Le,
                Rule::op_ge => BinOp::Ge,
                Rule::op_lt => BinOp::Lt,
                Rule::op_gt => BinOp::Gt,
                Rule::op_add => BinOp::Add,
                Rule::op_sub => BinOp::Sub,
                Rule::op_mul => BinOp::Mul,
                _ => BinOp::Div,
            };
            while let Some(top) = ops.last() {
                if prec(*top) >= prec(op) {
                    if !self.reduce(&mut operands, &mut ops, depth) {
                        return self.too_deep(span);
                    }
                } else {
                    break;
                }
            }
            ops.push(op);
        }
        while !ops.is_empty() {
            if !self.reduce(&mut operands, &mut ops, depth) {
                return self.too_deep(span);
            }
        }
        operands.pop().map(|(e, _)| e).unwrap_or(Expr {
            kind: ExprKind::Error,
            span,
        })
    }

    pub(super) fn reduce(
        &mut self,
        operands: &mut Vec<(Expr, usize)>,
        ops: &mut Vec<BinOp>,
        depth: usize,
    ) -> bool {
        let (Some(op), Some((b, db)), Some((a, da))) = (ops.pop(), operands.pop(), operands.pop())
        else {
            return true;
        };
        let d = da.max(db) + 1;
        if d + depth > MAX_NESTING {
            return false;
        }
        let span = a.span.to(b.span);
        operands.push((
            Expr {
                kind: ExprKind::Bin(op, Box::new(a), Box::new(b)),
                span,
            },
            d,
        ));
        true
    }

    pub(super) fn unary(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        let mut prefixes = Vec::new();
        let mut inner = None;
        for x in p.into_inner() {
            match x.as_rule() {
                Rule::op_neg => prefixes.push((UnOp::Neg, self.sp(&x))),
                Rule::op_not => prefixes.push((UnOp::Not, self.sp(&x))),
                _ => inner = Some(x),
            }
        }
        if depth + prefixes.len() > MAX_NESTING {
            return self.too_deep(span);
        }
        let Some(inner) = inner else {
            return Expr {
                kind: ExprKind::Error,
                span,
            };
        };
        let mut e = self.power(inner, depth + prefixes.len() + 1);
        for (op, s) in prefixes.into_iter().rev() {
            // Fold a negative literal.
            if let (UnOp::Neg, ExprKind::Num(v)) = (op, &e.kind) {
                e = Expr {
                    kind: ExprKind::Num(-v),
                    span: s.to(e.span),
                };
                continue;
            }
            e = Expr {
                span: s.to(e.span),
                kind: ExprKind::Unary(op, Box::new(e)),
            };
        }
        e
    }

    pub(super) fn power(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let mut it = p.into_inner();
        let Some(a) = it.next() else {
            return Expr {
                kind: ExprKind::Error,
                span,
            };
        };
        let base = self.atom(a, depth + 1);
        let _op = it.next();
        match it.next() {
            Some(exp) => {
                let e = self.unary(exp, depth + 1);
                Expr {
                    kind: ExprKind::Bin(BinOp::Pow, Box::new(base), Box::new(e)),
                    span,
                }
            }
            None => base,
        }
    }

    pub(super) fn atom(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let kind = match p.as_rule() {
            Rule::number => match p.as_str().parse::<f64>() {
                Ok(v) if v.is_finite() => ExprKind::Num(v),
                _ => {
                    self.diags.push(
                        Diagnostic::error(
                            codes::INVALID_NUMBER,
                            format!("invalid number `{}`", p.as_str()),
                            span,
                        )
                        .with_label("not a finite number"),
                    );
                    ExprKind::Error
                }
            },
            Rule::bad_number => {
                self.diags.push(
                    Diagnostic::error(codes::INVALID_NUMBER, format!("invalid number `{}`", p.as_str()), span)
                        .with_label("not a number")
                        .with_help("numbers are written like `12`, `0.5`, `1.4e9` or `5e-4`; names cannot start with a digit"),
                );
                ExprKind::Error
            }
            Rule::path => ExprKind::Name(self.path(p)),
            Rule::paren => {
                return match p.into_inner().find(|x| x.as_rule() == Rule::expr) {
                    Some(e) => {
                        let mut e = self.expr(e, depth + 1);
                        e.span = span;
                        e
                    }
                    None => Expr {
                        kind: ExprKind::Error,
                        span,
                    },
                }
            }
            Rule::call => {
                let mut it = p.into_inner();
                let Some(name) = it.next() else {
                    return Expr {
                        kind: ExprKind::Error,
                        span,
                    };
                };
                let name = self.ident(name);
                let args = it
                    .filter(|x| x.as_rule() == Rule::expr)
                    .map(|x| self.expr(x, depth + 1))
                    .collect();
                ExprKind::Call(name, args)
            }
            Rule::if_expr => {
                let mut ex: Vec<Expr> = p
                    .into_inner()
                    .filter(|x| x.as_rule() == Rule::expr)
                    .map(|x| self.expr(x, depth + 1))
                    .collect();
                if ex.len() != 3 {
                    ExprKind::Error
                } else {
                    let c = ex.remove(0);
                    let a = ex.remove(0);
                    let b = ex.remove(0);
                    ExprKind::If(Box::new(c), Box::new(a), Box::new(b))
                }
            }
            _ => ExprKind::Error,
        };
        Expr { kind, span }
    }
}

pub(super) fn prec(op: BinOp) -> u8 {
    match op {
        BinOp::Or => 1,
        BinOp::And => 2,
        BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 3,
        BinOp::Add | BinOp::Sub => 4,
        BinOp::Mul | BinOp::Div => 5,
        BinOp::Pow => 6,
    }
}
