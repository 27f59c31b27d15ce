//! Dimensions: agreement of two dimensions, those of parameters, signals,
//! powers and element laws.

use super::*;
use crate::builtins::DimRule;

impl<'a> Elab<'a> {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn dim_mismatch(
        &mut self,
        code: Code,
        what: &str,
        span: Span,
        a: Dim,
        b: Dim,
        la: &str,
        lb: &str,
    ) {
        let d = Diagnostic::error(code, format!("unit mismatch in {what}"), span).with_label(
            format!("{la} is {}, {lb} is {}", units::show(a), units::show(b)),
        );
        self.err(d);
    }

    pub(super) fn agree(&mut self, what: &str, span: Span, a: MaybeDim, b: MaybeDim) -> MaybeDim {
        match (a, b) {
            (Some(x), Some(y)) if x != y => {
                self.dim_mismatch(
                    codes::UNIT_MISMATCH,
                    what,
                    span,
                    x,
                    y,
                    "left side",
                    "right side",
                );
                Some(x)
            }
            (Some(x), _) => Some(x),
            (_, y) => y,
        }
    }

    pub(super) fn param_dim(&mut self, p: ParamId) -> MaybeDim {
        self.ensure_param(p);
        self.param_dims.get(p.idx()).copied().flatten()
    }

    pub(super) fn signal_dim(&mut self, s: SignalId) -> MaybeDim {
        if self.signal_state.get(s.idx()) == Some(&EvalState::Todo) && self.lazy_depth < 200 {
            self.ensure_signal(s);
        }
        self.signal_dims.get(s.idx()).copied().flatten()
    }

    pub(super) fn pow_dim(&mut self, base: MaybeDim, exp: &Expr, exp_span: Span) -> MaybeDim {
        let b = base?;
        if b == Dim::ONE {
            return Some(Dim::ONE);
        }
        let _ = exp_span;
        let v = Self::literal_value(exp)?;
        units::powf(b, v)
    }

    /// Dimension of a resolved parameter-only expression (for TF ratios).
    pub(super) fn law_dim(&self, e: &Expr) -> MaybeDim {
        match e {
            Expr::Num(v) => {
                if *v == 0.0 {
                    None
                } else {
                    Some(Dim::ONE)
                }
            }
            Expr::Param(p) => self.param_dims.get(p.idx()).copied().flatten(),
            Expr::Signal(s) => self.signal_dims.get(s.idx()).copied().flatten(),
            Expr::Time => Some(dim(0, 0, 1, 0)),
            Expr::NodeVar(n, v) => var_dim(self.node_domains.get(n.idx()).copied().flatten(), *v),
            Expr::Neg(a) => self.law_dim(a),
            Expr::Not(_) => Some(Dim::ONE),
            Expr::Bin(op, a, b) => {
                let (x, y) = (self.law_dim(a), self.law_dim(b));
                match op {
                    BinOp::Add | BinOp::Sub => x.or(y),
                    BinOp::Mul => Some(units::mul(x?, y?)),
                    BinOp::Div => Some(units::div(x?, y?)),
                    BinOp::Pow => {
                        let x = x?;
                        if x == Dim::ONE {
                            Some(x)
                        } else {
                            units::powf(x, Self::literal_value(b)?)
                        }
                    }
                    _ => Some(Dim::ONE),
                }
            }
            Expr::Call(b, args) => {
                let d0 = args.first().and_then(|a| self.law_dim(a));
                match b.dim_rule() {
                    DimRule::SameAsFirst | DimRule::AllSame => d0,
                    DimRule::Sqrt => units::powf(d0?, 0.5),
                    DimRule::Power => {
                        let d = d0?;
                        if d == Dim::ONE {
                            Some(d)
                        } else {
                            units::powf(d, Self::literal_value(args.get(1)?)?)
                        }
                    }
                    DimRule::TimeFunction { times_time: false } => {
                        args.last().and_then(|a| self.law_dim(a))
                    }
                    // not inferred here (the checked rule in calls.rs has it)
                    DimRule::TimeFunction { times_time: true } => None,
                    DimRule::Dimensionless
                    | DimRule::DimensionlessArgument
                    | DimRule::AgreeingArgumentsDimensionless => Some(Dim::ONE),
                }
            }
            Expr::If(_, a, b) => self.law_dim(a).or_else(|| self.law_dim(b)),
            Expr::Table(..) => None,
        }
    }
}
