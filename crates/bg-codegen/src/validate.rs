//! Parameter validation before derivation: quantities that depend on
//! parameters only are evaluated with the model's values (after `--set`),
//! and values that make the model singular or undefined are reported at
//! the element (or signal, output) that uses them, with the parameters
//! involved as secondary labels.
//!
//! Checked:
//! - E0701: the compliance of a linear C is zero (`V1 = 0`: an infinitely
//!   stiff chamber) or not finite;
//! - E0702: the inertance of a linear I is zero (zero mass) or not finite;
//! - E0703: a negative compliance or inertance (negative stored energy: the
//!   model is unstable);
//! - E0704: a division by a parameter-only expression that is zero, in any
//!   law, signal, output, initial value or `der` equation;
//! - E0705: a parameter-only part of a law (a value, a TF/GY ratio, a
//!   source, an argument of `sqrt`, `ln`, `pow`) that is not a finite
//!   number (e.g. `sqrt(p)` with `p < 0`, `ln(0)`);
//! - E0706: a TF/GY ratio that is zero (the two sides are disconnected, and
//!   the equations through it are singular);
//! - E0707: an R/MR law that cannot be evaluated in the causality required
//!   (causality asks for the effort, the law `f = ...` does not read `e`, or
//!   the other way round). Derivation builds only the variables the states
//!   need, so without this check such a law would be ignored silently.

use bg_causality::{CausalModel, LawDirection};
use bg_lang::diag::{codes, Diagnostic};
use bg_lang::ir::{
    BinOp, Builtin, Expr, FlatModel, Law, NodeId, NodeKind, ParamId, PortVar, SignalKind, Span,
};
use std::fmt;

/// Validate parameter-only quantities and the direction of R laws; returns
/// the errors found.
pub fn validate(model: &FlatModel, causal: &CausalModel) -> Vec<Diagnostic> {
    let mut v = Validator {
        m: model,
        diags: Vec::new(),
    };
    v.run();
    v.law_directions(causal);
    v.diags
}

struct Validator<'a> {
    m: &'a FlatModel,
    diags: Vec<Diagnostic>,
}

/// Format a value for messages: `0`, `1.4e9`, `-0.001`.
fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        let a = v.abs();
        if (1e-3..1e6).contains(&a) {
            let s = format!("{v:.6}");
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            format!("{v:e}")
        }
    }
}

impl Validator<'_> {
    fn eval(&self, e: &Expr) -> Option<f64> {
        bg_lang::params::eval_const(self.m, e)
    }

    /// Source text of a parameter-only expression (names, not values).
    fn show(&self, e: &Expr, depth: usize) -> String {
        if depth > 24 {
            return "…".into();
        }
        let d = depth + 1;
        match e {
            Expr::Num(v) => num(*v),
            Expr::Param(p) => self.m.param(*p).name.clone(),
            Expr::Neg(a) => format!("-{}", self.show_atom(a, d)),
            Expr::Bin(op, a, b) => format!(
                "{} {} {}",
                self.show_atom(a, d),
                op.symbol(),
                self.show_atom(b, d)
            ),
            Expr::Call(f, args) => format!(
                "{}({})",
                f.name(),
                args.iter()
                    .map(|a| self.show(a, d))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            _ => "…".into(),
        }
    }

    fn show_atom(&self, e: &Expr, depth: usize) -> String {
        match e {
            Expr::Bin(..) => format!("({})", self.show(e, depth)),
            _ => self.show(e, depth),
        }
    }

    /// The parameters an expression reads, in order, each once.
    fn params_of(&self, e: &Expr) -> Vec<ParamId> {
        let mut out: Vec<ParamId> = Vec::new();
        e.walk(&mut |x| {
            if let Expr::Param(p) = x {
                if !out.contains(p) {
                    out.push(*p);
                }
            }
        });
        out
    }

    /// `V1 = 0 m^3, beta = 1.4e9 Pa`
    fn param_values(&self, e: &Expr) -> String {
        self.params_of(e)
            .iter()
            .map(|&p| {
                let p = self.m.param(p);
                if p.unit.is_empty() {
                    format!("{} = {}", p.name, num(p.value))
                } else {
                    format!("{} = {} {}", p.name, num(p.value), p.unit)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Secondary labels at the declarations of the parameters of `e`.
    fn with_params(&self, mut d: Diagnostic, e: &Expr) -> Diagnostic {
        for p in self.params_of(e).into_iter().take(4) {
            let p = self.m.param(p);
            if p.span != Span::default() {
                d = d.with_secondary(p.span, format!("`{}` = {}", p.name, num(p.value)));
            }
        }
        d
    }

    fn run(&mut self) {
        let m = self.m;
        for node in &m.nodes {
            let nname = m.name(node.name);
            let what = What::Quoted(nname);
            match (&node.law, node.kind) {
                (Law::Param(e), NodeKind::C | NodeKind::I) => {
                    self.storage(node.kind, nname, e, node.span)
                }
                (Law::Param(e), NodeKind::TF | NodeKind::GY | NodeKind::MTF | NodeKind::MGY) => {
                    if let Some(v) = self.eval(e) {
                        if v == 0.0 {
                            let d = Diagnostic::error(
                                codes::ZERO_RATIO,
                                format!(
                                    "the ratio of the {} `{}` is zero: {} = 0",
                                    node.kind,
                                    nname,
                                    self.show(e, 0)
                                ),
                                node.span,
                            )
                            .with_label("ratio zero")
                            .with_note(format!("with {}", self.param_values(e)))
                            .with_help(
                                "a ratio of 0 disconnects the two sides and makes the equations through the element singular: give it a non-zero ratio, or remove the element",
                            );
                            self.diags.push(self.with_params(d, e));
                            continue;
                        }
                    }
                    self.expr(e, what, node.span);
                }
                (Law::Param(e), _) | (Law::Explicit { expr: e, .. }, _) => {
                    self.expr(e, what, node.span)
                }
                (Law::None, _) => {}
            }
            if let Some(b) = &node.init {
                self.expr(&b.1, What::Init(nname), node.span);
            }
        }
        for s in &m.signals {
            let what = What::Signal(&s.name);
            match &s.kind {
                SignalKind::Algebraic(e) => self.expr(e, what, s.span),
                SignalKind::State { der, init } => {
                    self.expr(der, What::Der(&s.name), s.span);
                    self.expr(init, What::Init(&s.name), s.span);
                }
            }
        }
        for o in &m.outputs {
            self.expr(&o.expr, What::Output(&o.name), o.span);
        }
    }

    /// R/MR laws written in the direction causality does not provide must
    /// read the variable causality gives them.
    fn law_directions(&mut self, causal: &CausalModel) {
        for (i, node) in self.m.nodes.iter().enumerate() {
            if !node.kind.is_resistor() {
                continue;
            }
            let Law::Explicit { var, expr } = &node.law else {
                continue;
            };
            let (out, input, given) = match causal.direction.get(i).copied().flatten() {
                Some(LawDirection::EffortOut) => (PortVar::E, PortVar::F, "flow"),
                Some(LawDirection::FlowOut) => (PortVar::F, PortVar::E, "effort"),
                None => continue,
            };
            if *var == out {
                continue;
            }
            let id = NodeId::from(i);
            let mut reads = false;
            expr.walk(&mut |x| {
                if *x == Expr::NodeVar(id, out) {
                    reads = true;
                }
            });
            if reads {
                continue;
            }
            let wanted = if out == PortVar::E { "effort" } else { "flow" };
            self.diags.push(
                Diagnostic::error(
                    codes::R_LAW_NOT_INVERTIBLE,
                    format!(
                        "the law of `{}` cannot be evaluated in the causality required: the {given} is imposed on it, so it must give its {wanted} `{}`, but its law `{} = ...` does not depend on `{}`",
                        self.m.name(node.name),
                        out.letter(),
                        var.letter(),
                        out.letter()
                    ),
                    node.span,
                )
                .with_label(format!("must compute `{}` from `{}`", out.letter(), input.letter()))
                .with_note(format!(
                    "the rest of the graph fixes `{}` of `{}`; its law would fix it too (over-determined)",
                    input.letter(),
                    self.m.name(node.name)
                ))
                .with_help(format!(
                    "write a law that relates `{}` and `{}` (e.g. a leakage term), or connect `{}` where it receives {wanted} instead of {given} (e.g. on a 0-junction)",
                    out.letter(),
                    input.letter(),
                    self.m.name(node.name)
                )),
            );
        }
    }

    /// A linear C or I: the coefficient must be finite and positive.
    fn storage(&mut self, kind: NodeKind, name: &str, e: &Expr, span: Span) {
        let Some(v) = self.eval(e) else {
            self.expr(e, What::Quoted(name), span);
            return;
        };
        let (quantity, code_zero) = if kind == NodeKind::C {
            ("compliance", codes::ZERO_COMPLIANCE)
        } else {
            ("inertance", codes::ZERO_INERTANCE)
        };
        if v > 0.0 && v.is_finite() {
            return;
        }
        if !v.is_finite() {
            // a division by zero inside says more than "not finite"
            let before = self.diags.len();
            self.expr(e, What::Quoted(name), span);
            if self.diags.len() > before {
                return;
            }
        }
        let article = if kind == NodeKind::C { "a" } else { "an" };
        let value = match e {
            Expr::Param(_) => self.param_values(e),
            _ => {
                let values = self.param_values(e);
                if values.is_empty() {
                    format!("{} = {}", self.show(e, 0), num(v))
                } else {
                    format!("{} = {} ({values})", self.show(e, 0), num(v))
                }
            }
        };
        let zeros: Vec<String> = self
            .params_of(e)
            .into_iter()
            .map(|p| self.m.param(p))
            .filter(|p| p.value == 0.0)
            .map(|p| format!("`{}`", p.name))
            .collect();
        let d = if v == 0.0 || !v.is_finite() {
            let why = match (kind, v == 0.0) {
                (NodeKind::C, true) => {
                    "a compliance of 0 makes this element infinitely stiff (e = q / C divides by zero); for a chamber C = V / beta, the volume must be positive"
                }
                (NodeKind::C, false) => "the compliance must be a finite number",
                (_, true) => {
                    "an inertance of 0 (a zero mass or moment of inertia) makes the acceleration infinite (f = p / I divides by zero)"
                }
                _ => "the inertance must be a finite number",
            };
            let help = if zeros.is_empty() {
                format!("give `{name}` a positive {quantity}")
            } else {
                format!("give {} a positive value", zeros.join(", "))
            };
            Diagnostic::error(
                if v.is_finite() {
                    code_zero
                } else {
                    codes::NON_FINITE_CONSTANT
                },
                format!("{article} {quantity} must be positive: `{name}` = {value}"),
                span,
            )
            .with_label(format!("{quantity} {}", num(v)))
            .with_note(why)
            .with_help(format!(
                "{help} (or remove `{name}` if the element is not wanted)"
            ))
        } else {
            Diagnostic::error(
                codes::NEGATIVE_STORAGE,
                format!("{article} {quantity} must be positive: `{name}` = {value}"),
                span,
            )
            .with_label(format!("negative {quantity}"))
            .with_note("a negative compliance or inertance stores negative energy: the model is unstable and its solution grows without bound")
            .with_help("check the signs of the parameters (a spring C = 1 / k needs k > 0, a chamber C = V / beta needs V > 0 and beta > 0)")
        };
        self.diags.push(self.with_params(d, e));
    }

    /// Divisions by zero and non-finite parameter-only parts of `e`.
    fn expr(&mut self, e: &Expr, what: What, span: Span) {
        // stop at the first problem of an expression
        let mut found: Option<Diagnostic> = None;
        self.walk(e, what, span, &mut found, 0);
        if let Some(d) = found {
            self.diags.push(d);
        }
    }

    fn walk(&self, e: &Expr, what: What, span: Span, found: &mut Option<Diagnostic>, depth: usize) {
        if found.is_some() || depth > 10_000 {
            return;
        }
        let d = depth + 1;
        match e {
            Expr::Num(_) | Expr::Param(_) | Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) => {}
            Expr::Neg(a) | Expr::Not(a) | Expr::Table(_, a) => self.walk(a, what, span, found, d),
            Expr::If(c, a, b) => {
                self.walk(c, what, span, found, d);
                match self.eval(c) {
                    // a constant condition: only the branch taken matters
                    Some(v) if v != 0.0 => self.walk(a, what, span, found, d),
                    Some(_) => self.walk(b, what, span, found, d),
                    None => {
                        self.walk(a, what, span, found, d);
                        self.walk(b, what, span, found, d);
                    }
                }
            }
            Expr::Bin(op, a, b) => {
                self.walk(a, what, span, found, d);
                self.walk(b, what, span, found, d);
                if found.is_some() {
                    return;
                }
                if *op == BinOp::Div && self.eval(b) == Some(0.0) {
                    let shown = self.show(b, 0);
                    let diag = Diagnostic::error(
                        codes::DIVISION_BY_ZERO,
                        format!("division by zero in {what}: `{shown}` is 0"),
                        span,
                    )
                    .with_label(format!("divides by `{shown}` = 0"))
                    .with_note(format!("with {}", self.param_values(b)))
                    .with_help(match **b {
                        Expr::Param(_) => format!("give `{shown}` a non-zero value"),
                        _ => {
                            format!("give the parameters of `{shown}` values that make it non-zero")
                        }
                    });
                    *found = Some(self.with_params(diag, b));
                    return;
                }
                self.non_finite(e, what, span, found);
            }
            Expr::Call(f, args) => {
                for a in args {
                    self.walk(a, what, span, found, d);
                }
                if matches!(f, Builtin::Sqrt | Builtin::Ln | Builtin::Pow) {
                    self.non_finite(e, what, span, found);
                }
            }
        }
    }

    /// A parameter-only expression built from finite parts that is not finite.
    fn non_finite(&self, e: &Expr, what: What, span: Span, found: &mut Option<Diagnostic>) {
        if found.is_some() {
            return;
        }
        let Some(v) = self.eval(e) else { return };
        if v.is_finite() {
            return;
        }
        // report only where the problem arises: every operand is finite
        let operands_finite = match e {
            Expr::Bin(_, a, b) => [a, b]
                .iter()
                .all(|x| self.eval(x).is_some_and(f64::is_finite)),
            Expr::Call(_, args) => args
                .iter()
                .all(|x| self.eval(x).is_some_and(f64::is_finite)),
            _ => true,
        };
        if !operands_finite {
            return;
        }
        let shown = self.show(e, 0);
        let diag = Diagnostic::error(
            codes::NON_FINITE_CONSTANT,
            format!("{what}: `{shown}` is {} with the parameter values", num(v)),
            span,
        )
        .with_label(format!("`{shown}` = {}", num(v)))
        .with_note(format!("with {}", self.param_values(e)))
        .with_help(match e {
            Expr::Call(Builtin::Sqrt, _) => "the argument of `sqrt` must not be negative",
            Expr::Call(Builtin::Ln, _) => "the argument of `ln` must be positive",
            _ => "check the parameter values: this part of the law must be a finite number",
        });
        *found = Some(self.with_params(diag, e));
    }
}

/// What an expression belongs to, as diagnostics name it; formatted only
/// when a diagnostic is made (one `format!` per node showed in profiles of
/// large models).
#[derive(Clone, Copy)]
enum What<'s> {
    /// `` `name` ``
    Quoted(&'s str),
    /// ``signal `name` ``
    Signal(&'s str),
    /// `` `der(name)` ``
    Der(&'s str),
    /// ``the initial value of `name` ``
    Init(&'s str),
    /// ``output `name` ``
    Output(&'s str),
}

impl fmt::Display for What<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            What::Quoted(n) => write!(f, "`{n}`"),
            What::Signal(n) => write!(f, "signal `{n}`"),
            What::Der(n) => write!(f, "`der({n})`"),
            What::Init(n) => write!(f, "the initial value of `{n}`"),
            What::Output(n) => write!(f, "output `{n}`"),
        }
    }
}
