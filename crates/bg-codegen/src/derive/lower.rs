//! Lowering of the model's parameter, signal and law expressions into the DAG.

use super::*;
use bg_lang::builtins::Lowering;

impl Deriver<'_> {
    pub(super) fn param(&mut self, i: u32, span: Span) -> ExprId {
        if let Some(&e) = self.param_memo.get(&i) {
            return e;
        }
        let p = &self.m.params[i as usize];
        let e = match &p.expr {
            Some(expr) => {
                let expr = expr.clone();
                // guard against cyclic derived params (front end rejects them)
                let placeholder = self.a.sym(Sym::Param(i));
                self.param_memo.insert(i, placeholder);
                self.lower(&expr, None, span)
            }
            None => self.a.sym(Sym::Param(i)),
        };
        self.param_memo.insert(i, e);
        e
    }

    pub(super) fn lower_param_expr(&mut self, e: &Expr, span: Span) -> ExprId {
        self.lower(e, None, span)
    }

    pub(super) fn signal(&mut self, s: SignalId, span: Span) -> ExprId {
        if let Some(&st) = self.signal_state.get(&s) {
            return self.state_sym(st);
        }
        if let Some(&e) = self.signal_memo.get(&s) {
            return e;
        }
        if self.signal_busy.contains_key(&s) {
            let name = self.m.signal(s).name.clone();
            // a cycle through laws and sensors, which elaboration cannot see
            self.errors.push(
                Diagnostic::error(
                    codes::SELF_DEPENDENT_SIGNAL,
                    format!("signal `{name}` depends on itself through the bond graph"),
                    span,
                )
                .with_label("this reads the signal, and the signal reads this")
                .with_help("break the loop with a `state` (e.g. a first-order lag on the signal)"),
            );
            return self.a.num(0.0);
        }
        self.signal_busy.insert(s, ());
        let m = self.m;
        let sig = m.signal(s);
        let e = match &sig.kind {
            SignalKind::Algebraic(expr) => self.lower(expr, None, sig.span),
            SignalKind::State { .. } => unreachable_state(&mut self.a),
        };
        self.signal_busy.remove(&s);
        self.signal_memo.insert(s, e);
        self.named.push(&sig.name, e, sig.span);
        e
    }

    /// Lower a flat expression. `own` maps the element's own port variables
    /// when lowering its law.
    pub(super) fn lower(
        &mut self,
        e: &Expr,
        own: Option<(NodeId, &[(PortVar, ExprId)])>,
        span: Span,
    ) -> ExprId {
        match e {
            Expr::Num(v) => self.a.num(*v),
            Expr::Param(p) => self.param(p.0, span),
            Expr::Signal(s) => self.signal(*s, span),
            Expr::Time => self.a.sym(Sym::Time),
            Expr::NodeVar(n, v) => {
                if let Some((self_node, vars)) = own {
                    if *n == self_node {
                        if let Some((_, x)) = vars.iter().find(|(pv, _)| pv == v) {
                            return *x;
                        }
                        let name = self.m.node_name(*n).to_string();
                        return self.err(
                            codes::LAW_INPUT_NOT_AVAILABLE,
                            format!(
                                "the law of `{name}` uses `{}`, which is not an input of this law",
                                v.letter()
                            ),
                            span,
                        );
                    }
                }
                self.sensor(*n, *v, span)
            }
            Expr::Neg(x) => {
                let x = self.lower(x, own, span);
                self.a.neg(x)
            }
            Expr::Not(x) => {
                let x = self.lower(x, own, span);
                self.a.f1(F1::Not, x)
            }
            Expr::Bin(op, x, y) => {
                let x = self.lower(x, own, span);
                let y = self.lower(y, own, span);
                match op {
                    BinOp::Add => self.a.add(x, y),
                    BinOp::Sub => self.a.sub(x, y),
                    BinOp::Mul => self.a.mul(x, y),
                    BinOp::Div => self.a.div(x, y),
                    BinOp::Pow => self.a.f2(F2::Pow, x, y),
                    BinOp::Lt => self.a.f2(F2::Lt, x, y),
                    BinOp::Le => self.a.f2(F2::Le, x, y),
                    BinOp::Gt => self.a.f2(F2::Lt, y, x),
                    BinOp::Ge => self.a.f2(F2::Le, y, x),
                    BinOp::Eq => self.a.f2(F2::Eq, x, y),
                    BinOp::Ne => self.a.f2(F2::Ne, x, y),
                    BinOp::And => self.a.f2(F2::And, x, y),
                    BinOp::Or => self.a.f2(F2::Or, x, y),
                }
            }
            Expr::If(c, x, y) => {
                let c = self.lower(c, own, span);
                let x = self.lower(x, own, span);
                let y = self.lower(y, own, span);
                self.a.select(c, x, y)
            }
            Expr::Table(t, x) => {
                let x = self.lower(x, own, span);
                self.a.table(t.0, x)
            }
            Expr::Call(f, args) => {
                let args: Vec<ExprId> = args.iter().map(|x| self.lower(x, own, span)).collect();
                self.builtin(*f, &args, span)
            }
        }
    }

    pub(super) fn builtin(&mut self, f: Builtin, args: &[ExprId], span: Span) -> ExprId {
        // elaboration refuses a wrong number of arguments (E0305)
        if args.len() != f.arity() {
            return self.err(
                codes::INTERNAL_ERROR,
                format!(
                    "internal error: `{}` reached the derivation with {} arguments, not {}",
                    f.name(),
                    args.len(),
                    f.arity()
                ),
                span,
            );
        }
        f.lower(&mut DagLowering::new(&mut self.a), args)
    }
}

/// The DAG builder as the target of a builtin's lowering. Time and 0 are
/// made first, whether used or not, so node numbering (and so the emitted
/// code) does not depend on which builtin is lowered.
pub(crate) struct DagLowering<'a> {
    a: &'a mut Arena,
    time: ExprId,
    zero: ExprId,
}

impl<'a> DagLowering<'a> {
    pub(crate) fn new(a: &'a mut Arena) -> Self {
        let time = a.sym(Sym::Time);
        let zero = a.num(0.0);
        DagLowering { a, time, zero }
    }
}

impl Lowering for DagLowering<'_> {
    type Value = ExprId;
    fn num(&mut self, v: f64) -> ExprId {
        if v == 0.0 {
            self.zero
        } else {
            self.a.num(v)
        }
    }
    fn time(&mut self) -> ExprId {
        self.time
    }
    fn f1(&mut self, f: F1, a: ExprId) -> ExprId {
        self.a.f1(f, a)
    }
    fn f2(&mut self, f: F2, a: ExprId, b: ExprId) -> ExprId {
        self.a.f2(f, a, b)
    }
    fn select(&mut self, c: ExprId, a: ExprId, b: ExprId) -> ExprId {
        self.a.select(c, a, b)
    }
}

#[cfg(test)]
mod tests {
    //! Every builtin of the table: its constant evaluation (the lowering onto
    //! numbers) and its DAG (the lowering onto the arena, evaluated as both
    //! back ends do) agree bit for bit, and each derivative matches central
    //! differences.
    use super::*;

    /// Lowering onto numbers at time `t` (the front end's [`ConstEval`]
    /// with a time, so the time functions are checked too).
    ///
    /// [`ConstEval`]: bg_lang::builtins::ConstEval
    struct At(f64);

    impl Lowering for At {
        type Value = f64;
        fn num(&mut self, v: f64) -> f64 {
            v
        }
        fn time(&mut self) -> f64 {
            self.0
        }
        fn f1(&mut self, f: F1, a: f64) -> f64 {
            bg_lang::builtins::ConstEval.f1(f, a)
        }
        fn f2(&mut self, f: F2, a: f64, b: f64) -> f64 {
            bg_lang::builtins::ConstEval.f2(f, a, b)
        }
        fn select(&mut self, c: f64, a: f64, b: f64) -> f64 {
            bg_lang::builtins::ConstEval.select(c, a, b)
        }
    }

    /// Argument sets away from each builtin's kinks and outside its
    /// domain's edges.
    fn samples(b: Builtin) -> Vec<Vec<f64>> {
        let xs = [-1.7, -0.3, 0.45, 2.5];
        let pos = [0.3, 1.1, 2.5, 7.25];
        match b {
            Builtin::Sqrt | Builtin::Ln => pos.iter().map(|&x| vec![x]).collect(),
            Builtin::Pow => {
                let mut v = Vec::new();
                for &x in &pos {
                    for &y in &[2.0, 3.0, 0.5, 0.25, -1.0, 4.0, -3.0, 1.7, -0.6] {
                        v.push(vec![x, y]);
                    }
                }
                v
            }
            Builtin::Tan => vec![vec![-1.2], vec![0.3], vec![1.4]],
            Builtin::Clamp => vec![
                vec![-1.7, -1.0, 1.0],
                vec![0.45, -1.0, 1.0],
                vec![2.5, -1.0, 1.0],
            ],
            Builtin::Sat | Builtin::Deadzone => {
                let mut v = Vec::new();
                for &x in &xs {
                    v.push(vec![x, 0.9]);
                }
                v
            }
            Builtin::Step | Builtin::Ramp => vec![vec![0.2, 1.5], vec![3.0, -2.0]],
            Builtin::Pulse => vec![
                vec![0.2, 1.5, 2.0],
                vec![0.2, 0.5, 2.0],
                vec![3.0, 1.0, -2.0],
            ],
            _ => {
                let mut v = Vec::new();
                for &x in &xs {
                    if b.arity() == 1 {
                        v.push(vec![x]);
                    } else {
                        for &y in &[-0.8, 1.3] {
                            v.push(vec![x, y]);
                        }
                    }
                }
                v
            }
        }
    }

    const T: f64 = 1.0;

    fn env(args: &[f64]) -> impl Fn(Sym) -> f64 + '_ {
        move |s| match s {
            Sym::Param(i) => args[i as usize],
            Sym::Time => T,
            _ => f64::NAN,
        }
    }

    #[test]
    fn every_builtin_agrees_between_constant_folding_and_the_dag() {
        for b in Builtin::ALL {
            for args in samples(b) {
                assert_eq!(args.len(), b.arity(), "{b:?}");
                let mut a = Arena::new();
                let ps: Vec<ExprId> = (0..args.len() as u32)
                    .map(|i| a.sym(Sym::Param(i)))
                    .collect();
                let e = b.lower(&mut DagLowering::new(&mut a), &ps);
                let dag = a.eval(e, &env(&args));
                let folded = b.lower(&mut At(T), &args);
                assert_eq!(
                    dag.to_bits(),
                    folded.to_bits(),
                    "{}{args:?}: {dag} vs {folded}",
                    b.name()
                );
                if !b.reads_time() {
                    assert_eq!(b.eval(&args).map(f64::to_bits), Some(folded.to_bits()));
                }
            }
        }
    }

    #[test]
    fn every_builtin_derivative_matches_central_differences() {
        for b in Builtin::ALL {
            for args in samples(b) {
                let mut a = Arena::new();
                let ps: Vec<ExprId> = (0..args.len() as u32)
                    .map(|i| a.sym(Sym::Param(i)))
                    .collect();
                let e = b.lower(&mut DagLowering::new(&mut a), &ps);
                for i in 0..args.len() {
                    let d = a.diff(e, Sym::Param(i as u32));
                    let exact = a.eval(d, &env(&args));
                    let h = 1e-6 * args[i].abs().max(1.0);
                    let at = |dx: f64| {
                        let mut v = args.clone();
                        v[i] += dx;
                        b.lower(&mut At(T), &v)
                    };
                    let approx = (at(h) - at(-h)) / (2.0 * h);
                    let tol = 1e-6 * exact.abs().max(1.0);
                    assert!(
                        (exact - approx).abs() <= tol,
                        "∂{}{args:?}/∂arg{i}: {exact} vs {approx}",
                        b.name()
                    );
                }
            }
        }
    }
}
