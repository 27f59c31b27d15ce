//! Printing expressions: precedence, leaves, operators, calls, powers and `let`s, straight into the output.

use super::*;

impl Func<'_, '_> {
    // Every node is written straight into the output buffer of its
    // statement: the precedence of an operand is known from its node
    // (`prec`) before it is printed, so nothing is printed into a `String`
    // of its own and copied into its parent's (which, along the chains of
    // up to `MAX_INLINE_DEPTH` inline nodes, copied each operand once per
    // level).

    /// The precedence of `id` as written by `expr_to` in `scope`.
    pub(super) fn prec(&self, id: ExprId, scope: Scope) -> Prec {
        if self.em.is_leaf(id, self.use_cache) {
            return self.leaf_prec(id);
        }
        if self.is_bound(id, scope) {
            return Prec::Atom;
        }
        self.inline_prec(id)
    }

    /// The precedence of a leaf as written by `leaf_to`: a negative literal
    /// is a unary minus.
    pub(super) fn leaf_prec(&self, id: ExprId) -> Prec {
        if self.em.cached(id, self.use_cache).is_some() {
            return Prec::Atom;
        }
        match self.em.node(id) {
            Node::Const(b) if lit_is_negative(f64::from_bits(b)) => Prec::Unary,
            _ => Prec::Atom,
        }
    }

    /// The precedence of a node's expression as written by `inline_to`.
    pub(super) fn inline_prec(&self, id: ExprId) -> Prec {
        match self.em.node(id) {
            Node::Const(_) | Node::Sym(_) => self.leaf_prec(id),
            Node::F1(F1::Neg, _) => Prec::Unary,
            Node::F2(F2::Add | F2::Sub, _, _) => Prec::Add,
            Node::F2(F2::Mul | F2::Div, _, _) => Prec::Mul,
            Node::F2(F2::Pow, _, b) => match self.em.sys.arena.as_const(b) {
                Some(c) if c == 2.0 || c == 3.0 || c == -1.0 => Prec::Mul,
                _ => Prec::Atom,
            },
            Node::Select(..) => Prec::If,
            Node::F1(..) | Node::F2(..) | Node::Table(..) | Node::TableSlope(..) => Prec::Atom,
        }
    }

    pub(super) fn leaf_to(&mut self, out: &mut String, id: ExprId) {
        if let Some(k) = self.em.cached(id, self.use_cache) {
            self.cached.insert(k as u32);
            push_tagged(out, 'c', k as u64);
            return;
        }
        match self.em.node(id) {
            Node::Const(_) => out.push_str(&self.em.lits[&id]),
            Node::Sym(s) if self.params_only && !matches!(s, Sym::Param(_)) => {
                out.push_str("0.0");
            }
            Node::Sym(Sym::State(i)) => {
                self.states.insert(i);
                push_tagged(out, 's', u64::from(i));
            }
            Node::Sym(Sym::Param(i)) => {
                self.params.insert(i);
                push_tagged(out, 'p', u64::from(i));
            }
            Node::Sym(Sym::Time) => {
                self.time = true;
                out.push('t');
            }
            Node::Sym(Sym::Unknown(k)) => {
                if self.em.block_pos.contains_key(&k) {
                    push_tagged(out, 'z', u64::from(k));
                } else {
                    out.push_str("f64::NAN");
                }
            }
            _ => unreachable!("not a leaf"),
        }
    }

    pub(super) fn is_bound(&self, id: ExprId, scope: Scope) -> bool {
        match scope {
            Scope::Loop(j) if self.em.level[id.idx()] == j as u32 + 1 => {
                self.loop_bound[j].1.contains(&id)
            }
            _ => self.main_bound[id.idx()],
        }
    }

    /// A node as an operand: its name, a leaf, or its inline expression.
    pub(super) fn expr_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        if self.em.is_leaf(id, self.use_cache) {
            self.leaf_to(out, id);
        } else if self.is_bound(id, scope) {
            push_tagged(out, 'v', u64::from(id.0));
        } else {
            self.inline_to(out, id, scope);
        }
    }

    /// [`Func::expr_to`] into a new string.
    pub(super) fn expr(&mut self, id: ExprId, scope: Scope) -> String {
        let mut s = String::new();
        self.expr_to(&mut s, id, scope);
        s
    }

    /// An operand, in parentheses when `paren(its precedence)`.
    pub(super) fn operand_to(
        &mut self,
        out: &mut String,
        id: ExprId,
        scope: Scope,
        paren: impl Fn(Prec) -> bool,
    ) {
        if paren(self.prec(id, scope)) {
            out.push('(');
            self.expr_to(out, id, scope);
            out.push(')');
        } else {
            self.expr_to(out, id, scope);
        }
    }

    /// A method receiver.
    pub(super) fn recv_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        if self.em.cached(id, self.use_cache).is_some() {
            self.leaf_to(out, id);
            return;
        }
        if let Node::Const(b) = self.em.node(id) {
            let v = f64::from_bits(b);
            if !v.is_finite() {
                push_f64_lit(out, v);
            } else if v < 0.0 || (v == 0.0 && v.is_sign_negative()) {
                out.push_str("(-");
                push_f64_lit(out, -v);
                out.push_str("_f64)");
            } else {
                push_f64_lit(out, v);
                out.push_str("_f64");
            }
            return;
        }
        if self.em.no_sym[id.idx()] && !self.is_bound(id, scope) {
            // unfolded constant arithmetic (`1.0 / 0.0`): give it a type
            out.push_str("f64::from(");
            self.expr_to(out, id, scope);
            out.push(')');
        } else {
            self.operand_to(out, id, scope, |p| p != Prec::Atom);
        }
    }

    /// `a op b`, operands parenthesised as needed.
    pub(super) fn bin_to(
        &mut self,
        out: &mut String,
        op: &str,
        prec: Prec,
        a: ExprId,
        b: ExprId,
        scope: Scope,
    ) {
        self.operand_to(out, a, scope, |p| p < prec);
        out.push(' ');
        out.push_str(op);
        out.push(' ');
        self.operand_to(out, b, scope, |p| p <= prec);
    }

    /// Comma-separated operands.
    pub(super) fn args_to(&mut self, out: &mut String, args: &[ExprId], scope: Scope) {
        for (i, &x) in args.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            self.expr_to(out, x, scope);
        }
    }

    /// A call of a primitive's value function in the runtime's `math`
    /// (`bg_runtime::math::pow`: the definitions the compiler and the direct
    /// evaluator use too).
    pub(super) fn math_to(&mut self, out: &mut String, name: &str, args: &[ExprId], scope: Scope) {
        out.push_str(&self.em.rt);
        out.push_str("::math::");
        out.push_str(name);
        out.push('(');
        self.args_to(out, args, scope);
        out.push(')');
    }

    pub(super) fn method_to(
        &mut self,
        out: &mut String,
        m: &str,
        a: ExprId,
        args: &[ExprId],
        scope: Scope,
    ) {
        self.recv_to(out, a, scope);
        out.push('.');
        out.push_str(m);
        out.push('(');
        self.args_to(out, args, scope);
        out.push(')');
    }

    /// A condition `c != 0`, as a `bool` expression.
    pub(super) fn cond_to(&mut self, out: &mut String, c: ExprId, scope: Scope) {
        let if_paren = |p| p == Prec::If;
        if !self.em.is_leaf(c, self.use_cache)
            && !self.is_bound(c, scope)
            && self.em.is_comparison(c)
        {
            if let Node::F2(f, a, b) = self.em.node(c) {
                let op = match f {
                    F2::Lt => " < ",
                    F2::Le => " <= ",
                    F2::Eq => " == ",
                    _ => " != ",
                };
                self.operand_to(out, a, scope, if_paren);
                out.push_str(op);
                self.operand_to(out, b, scope, if_paren);
                return;
            }
        }
        self.operand_to(out, c, scope, if_paren);
        out.push_str(" != 0.0");
    }

    /// The expression of a node (not its name).
    pub(super) fn inline_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        match self.em.node(id) {
            Node::Const(_) | Node::Sym(_) => self.leaf_to(out, id),
            Node::F1(f, a) => match f {
                F1::Neg => {
                    out.push('-');
                    self.operand_to(out, a, scope, |p| p != Prec::Atom);
                }
                F1::Abs => self.method_to(out, "abs", a, &[], scope),
                F1::Sign => self.math_to(out, "sign", &[a], scope),
                F1::Tanh => self.method_to(out, "tanh", a, &[], scope),
                F1::Sqrt => self.method_to(out, "sqrt", a, &[], scope),
                F1::Exp => self.method_to(out, "exp", a, &[], scope),
                F1::Ln => self.method_to(out, "ln", a, &[], scope),
                F1::Sin => self.method_to(out, "sin", a, &[], scope),
                F1::Cos => self.method_to(out, "cos", a, &[], scope),
                F1::Tan => self.method_to(out, "tan", a, &[], scope),
                F1::Atan => self.method_to(out, "atan", a, &[], scope),
                F1::Not => self.math_to(out, "not", &[a], scope),
            },
            Node::F2(f, a, b) => match f {
                F2::Add => self.bin_to(out, "+", Prec::Add, a, b, scope),
                F2::Sub => self.bin_to(out, "-", Prec::Add, a, b, scope),
                F2::Mul => self.bin_to(out, "*", Prec::Mul, a, b, scope),
                F2::Div => self.bin_to(out, "/", Prec::Mul, a, b, scope),
                F2::Pow => self.pow_to(out, a, b, scope),
                F2::Min => self.method_to(out, "min", a, &[b], scope),
                F2::Max => self.method_to(out, "max", a, &[b], scope),
                F2::Atan2 => self.method_to(out, "atan2", a, &[b], scope),
                F2::Lt => self.math_to(out, "lt", &[a, b], scope),
                F2::Le => self.math_to(out, "le", &[a, b], scope),
                F2::Eq => self.math_to(out, "eq", &[a, b], scope),
                F2::Ne => self.math_to(out, "ne", &[a, b], scope),
                F2::And => self.math_to(out, "and", &[a, b], scope),
                F2::Or => self.math_to(out, "or", &[a, b], scope),
            },
            Node::Select(c, a, b) => {
                out.push_str("if ");
                self.cond_to(out, c, scope);
                out.push_str(" { ");
                self.expr_to(out, a, scope);
                out.push_str(" } else { ");
                self.expr_to(out, b, scope);
                out.push_str(" }");
            }
            Node::Table(t, a) | Node::TableSlope(t, a) => {
                let slope = matches!(self.em.node(id), Node::TableSlope(..));
                let name = if slope { "bg_table_slope" } else { "bg_table" };
                self.used.tables.insert(t);
                self.used.helpers.insert("bg_table_segment");
                self.used.helpers.insert(name);
                let _ = write!(out, "{name}(&T{t}_XS, &T{t}_YS, ");
                self.expr_to(out, a, scope);
                out.push(')');
            }
        }
    }

    /// `a^b` exactly as `pow_eval`, the branch chosen at emit time for a
    /// constant exponent. (`a` of `a^2` and `a^3` is a leaf or bound: it is
    /// read more than once, so writing it twice is cheap.)
    pub(super) fn pow_to(&mut self, out: &mut String, a: ExprId, b: ExprId, scope: Scope) {
        let Some(c) = self.em.sys.arena.as_const(b) else {
            return self.math_to(out, "pow", &[a, b], scope);
        };
        if c == 2.0 || c == 3.0 {
            self.operand_to(out, a, scope, |p| p < Prec::Mul);
            out.push_str(" * ");
            self.operand_to(out, a, scope, |p| p <= Prec::Mul);
            if c == 3.0 {
                out.push_str(" * ");
                self.operand_to(out, a, scope, |p| p <= Prec::Mul);
            }
        } else if c == 0.5 {
            self.method_to(out, "sqrt", a, &[], scope);
        } else if c == -1.0 {
            out.push_str("1.0 / ");
            self.operand_to(out, a, scope, |p| p <= Prec::Mul);
        } else if c.fract() == 0.0 && c.abs() <= 64.0 {
            self.recv_to(out, a, scope);
            let _ = write!(out, ".powi({})", c as i32);
        } else {
            self.recv_to(out, a, scope);
            out.push_str(".powf(");
            push_f64_lit(out, c);
            out.push(')');
        }
    }

    /// `let v<id>: f64 = <expression>;` and a newline.
    pub(super) fn let_to(&mut self, out: &mut String, id: ExprId, scope: Scope) {
        out.push_str("let ");
        push_tagged(out, 'v', u64::from(id.0));
        out.push_str(": f64 = ");
        self.inline_to(out, id, scope);
        out.push_str(";\n");
    }
}
