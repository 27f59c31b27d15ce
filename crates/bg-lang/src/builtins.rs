//! The language's builtin functions, in one table: name, argument names,
//! dimension rule, whether it reads time, and its lowering onto the
//! primitives ([`F1`], [`F2`]) that every back end implements.
//!
//! The lowering is one generic function over [`Lowering`]: the code
//! generator's DAG builder implements it, and so does [`ConstEval`], the
//! plain `f64` evaluator the front end folds constant calls with; constant
//! folding and generated code therefore compute the same operations. The
//! primitives' values are [`f1_eval`]/[`f2_eval`], which call `bg_math` for
//! everything that is not a single `f64` method (generated code calls the
//! same functions as `bg_runtime::math::*`).
//!
//! Adding a builtin that lowers onto existing primitives touches only this
//! file: a variant in [`Builtin`] and [`Builtin::ALL`], a row in
//! [`Builtin::info`], an arm in [`Builtin::lower`], and a row in the tests.

/// Built-in functions. Semantics (all total on the reals except where noted):
/// - `sat(x, m)` = clamp(x, -m, m); `clamp(x, lo, hi)`;
/// - `deadzone(x, d)` = x - d for x > d, x + d for x < -d, 0 between;
/// - `sign(x)` ∈ {-1, 0, 1};
/// - `step(t0, h)` = h for t ≥ t0 else 0; `ramp(t0, s)` = s · max(t - t0, 0);
///   `pulse(t0, w, h)` = h for t0 ≤ t < t0 + w else 0 (these read time);
/// - `sqrt`, `ln`, `pow` are the IEEE functions (NaN outside their domain;
///   the runtime reports a NaN as a failure).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Builtin {
    Abs,
    Sign,
    Min,
    Max,
    Clamp,
    Sat,
    Deadzone,
    Tanh,
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Atan,
    Atan2,
    Pow,
    Step,
    Ramp,
    Pulse,
}

/// How a builtin call's dimension follows from its arguments' (one variant
/// per rule the language has).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DimRule {
    /// The first argument's dimension (`abs`).
    SameAsFirst,
    /// All arguments agree; the result has their dimension (`min`, `clamp`, …).
    AllSame,
    /// Dimensionless, whatever the argument (`sign`).
    Dimensionless,
    /// The argument must be dimensionless, and so is the result (`sin`, `exp`, …).
    DimensionlessArgument,
    /// The arguments agree; the result is dimensionless (`atan2`).
    AgreeingArgumentsDimensionless,
    /// The square root of the argument's dimension.
    Sqrt,
    /// The first argument's dimension to the (literal) power of the second.
    Power,
    /// A function of time with the dimension of its last argument (`step`, `pulse`).
    TimeFunction {
        /// The last argument is a rate: the result is it times time (`ramp`).
        times_time: bool,
    },
}

/// One row of the table.
#[derive(Clone, Copy, Debug)]
pub struct BuiltinInfo {
    /// The name it is called by.
    pub name: &'static str,
    /// Its arguments' names, for messages (`clamp(x, lo, hi)`).
    pub params: &'static [&'static str],
    /// Its dimension rule.
    pub dim: DimRule,
    /// Whether it reads time (then it is not a constant, and its jumps are
    /// at times given by its constant arguments).
    pub reads_time: bool,
}

const fn row(name: &'static str, params: &'static [&'static str], dim: DimRule) -> BuiltinInfo {
    BuiltinInfo {
        name,
        params,
        dim,
        reads_time: matches!(dim, DimRule::TimeFunction { .. }),
    }
}

impl Builtin {
    /// Every builtin, in the order of the language reference.
    pub const ALL: [Builtin; 20] = [
        Builtin::Abs,
        Builtin::Sign,
        Builtin::Min,
        Builtin::Max,
        Builtin::Clamp,
        Builtin::Sat,
        Builtin::Deadzone,
        Builtin::Tanh,
        Builtin::Sqrt,
        Builtin::Exp,
        Builtin::Ln,
        Builtin::Sin,
        Builtin::Cos,
        Builtin::Tan,
        Builtin::Atan,
        Builtin::Atan2,
        Builtin::Pow,
        Builtin::Step,
        Builtin::Ramp,
        Builtin::Pulse,
    ];

    /// The table: name, argument names, dimension rule.
    pub const fn info(self) -> BuiltinInfo {
        use DimRule::*;
        match self {
            Builtin::Abs => row("abs", &["x"], SameAsFirst),
            Builtin::Sign => row("sign", &["x"], Dimensionless),
            Builtin::Min => row("min", &["a", "b"], AllSame),
            Builtin::Max => row("max", &["a", "b"], AllSame),
            Builtin::Clamp => row("clamp", &["x", "lo", "hi"], AllSame),
            Builtin::Sat => row("sat", &["x", "limit"], AllSame),
            Builtin::Deadzone => row("deadzone", &["x", "width"], AllSame),
            Builtin::Tanh => row("tanh", &["x"], DimensionlessArgument),
            Builtin::Sqrt => row("sqrt", &["x"], Sqrt),
            Builtin::Exp => row("exp", &["x"], DimensionlessArgument),
            Builtin::Ln => row("ln", &["x"], DimensionlessArgument),
            Builtin::Sin => row("sin", &["x"], DimensionlessArgument),
            Builtin::Cos => row("cos", &["x"], DimensionlessArgument),
            Builtin::Tan => row("tan", &["x"], DimensionlessArgument),
            Builtin::Atan => row("atan", &["x"], DimensionlessArgument),
            Builtin::Atan2 => row("atan2", &["y", "x"], AgreeingArgumentsDimensionless),
            Builtin::Pow => row("pow", &["x", "y"], Power),
            Builtin::Step => row(
                "step",
                &["t0", "height"],
                TimeFunction { times_time: false },
            ),
            Builtin::Ramp => row("ramp", &["t0", "slope"], TimeFunction { times_time: true }),
            Builtin::Pulse => row(
                "pulse",
                &["t0", "width", "height"],
                TimeFunction { times_time: false },
            ),
        }
    }

    /// The name it is called by.
    pub fn name(self) -> &'static str {
        self.info().name
    }
    /// The builtin called `s`, if any.
    pub fn from_name(s: &str) -> Option<Builtin> {
        Builtin::ALL.iter().copied().find(|b| b.name() == s)
    }
    /// The number of arguments.
    pub fn arity(self) -> usize {
        self.info().params.len()
    }
    /// How it is called, for messages: `clamp(x, lo, hi)`.
    pub fn signature(self) -> String {
        let i = self.info();
        format!("{}({})", i.name, i.params.join(", "))
    }
    /// Functions of time with jumps (or kinks) at times given by constant arguments.
    pub fn reads_time(self) -> bool {
        self.info().reads_time
    }
    /// Its dimension rule.
    pub fn dim_rule(self) -> DimRule {
        self.info().dim
    }

    /// The call on `args` (exactly [`arity`](Self::arity) of them) built
    /// from primitives: the one definition of each builtin's value.
    pub fn lower<B: Lowering>(self, b: &mut B, args: &[B::Value]) -> B::Value {
        let x = args[0];
        match self {
            Builtin::Abs => b.f1(F1::Abs, x),
            Builtin::Sign => b.f1(F1::Sign, x),
            Builtin::Tanh => b.f1(F1::Tanh, x),
            Builtin::Sqrt => b.f1(F1::Sqrt, x),
            Builtin::Exp => b.f1(F1::Exp, x),
            Builtin::Ln => b.f1(F1::Ln, x),
            Builtin::Sin => b.f1(F1::Sin, x),
            Builtin::Cos => b.f1(F1::Cos, x),
            Builtin::Tan => b.f1(F1::Tan, x),
            Builtin::Atan => b.f1(F1::Atan, x),
            Builtin::Min => b.f2(F2::Min, x, args[1]),
            Builtin::Max => b.f2(F2::Max, x, args[1]),
            Builtin::Atan2 => b.f2(F2::Atan2, x, args[1]),
            Builtin::Pow => b.f2(F2::Pow, x, args[1]),
            Builtin::Clamp => {
                let lo = b.f2(F2::Max, x, args[1]);
                b.f2(F2::Min, lo, args[2])
            }
            Builtin::Sat => {
                let m = args[1];
                let nm = b.f1(F1::Neg, m);
                let lo = b.f2(F2::Max, x, nm);
                b.f2(F2::Min, lo, m)
            }
            Builtin::Deadzone => {
                let d = args[1];
                let zero = b.num(0.0);
                let nd = b.f1(F1::Neg, d);
                let above = b.f2(F2::Lt, d, x);
                let below = b.f2(F2::Lt, x, nd);
                let xm = b.f2(F2::Sub, x, d);
                let xp = b.f2(F2::Add, x, d);
                let inner = b.select(below, xp, zero);
                b.select(above, xm, inner)
            }
            Builtin::Step => {
                let (t, zero) = (b.time(), b.num(0.0));
                let c = b.f2(F2::Le, x, t);
                b.select(c, args[1], zero)
            }
            Builtin::Ramp => {
                let (t, zero) = (b.time(), b.num(0.0));
                let dt = b.f2(F2::Sub, t, x);
                let pos = b.f2(F2::Max, dt, zero);
                b.f2(F2::Mul, args[1], pos)
            }
            Builtin::Pulse => {
                let (t, zero) = (b.time(), b.num(0.0));
                let on = b.f2(F2::Le, x, t);
                let end = b.f2(F2::Add, x, args[1]);
                let before_end = b.f2(F2::Lt, t, end);
                let c = b.f2(F2::And, on, before_end);
                b.select(c, args[2], zero)
            }
        }
    }
}

/// What a builtin lowers onto: numbers, time, the primitives and a select.
pub trait Lowering {
    /// A value under construction (a DAG node, or a number).
    type Value: Copy;
    /// The constant `v`.
    fn num(&mut self, v: f64) -> Self::Value;
    /// The current time.
    fn time(&mut self) -> Self::Value;
    /// A primitive of one argument.
    fn f1(&mut self, f: F1, a: Self::Value) -> Self::Value;
    /// A primitive of two arguments.
    fn f2(&mut self, f: F2, a: Self::Value, b: Self::Value) -> Self::Value;
    /// `if c != 0 { a } else { b }`.
    fn select(&mut self, c: Self::Value, a: Self::Value, b: Self::Value) -> Self::Value;
}

/// Lowering onto numbers: the front end's constant evaluation of a builtin
/// call. Time is NaN (a builtin that reads time is never constant).
pub struct ConstEval;

impl Lowering for ConstEval {
    type Value = f64;
    fn num(&mut self, v: f64) -> f64 {
        v
    }
    fn time(&mut self) -> f64 {
        f64::NAN
    }
    fn f1(&mut self, f: F1, a: f64) -> f64 {
        f1_eval(f, a)
    }
    fn f2(&mut self, f: F2, a: f64, b: f64) -> f64 {
        f2_eval(f, a, b)
    }
    fn select(&mut self, c: f64, a: f64, b: f64) -> f64 {
        if c != 0.0 {
            a
        } else {
            b
        }
    }
}

impl Builtin {
    /// The value of a call on constants (None for a builtin that reads time).
    pub fn eval(self, args: &[f64]) -> Option<f64> {
        (!self.reads_time() && args.len() == self.arity()).then(|| self.lower(&mut ConstEval, args))
    }
}

/// Primitive functions of one argument (the code generator's DAG nodes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum F1 {
    /// -a
    Neg,
    /// |a|
    Abs,
    /// -1, 0 or 1 by the sign of a.
    Sign,
    /// Hyperbolic tangent.
    Tanh,
    /// Square root.
    Sqrt,
    /// e^a
    Exp,
    /// Natural logarithm.
    Ln,
    /// Sine (radians).
    Sin,
    /// Cosine (radians).
    Cos,
    /// Tangent (radians).
    Tan,
    /// Arc tangent.
    Atan,
    /// Logical not: 1 if the argument is 0, else 0.
    Not,
}

/// Primitive functions of two arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum F2 {
    /// a + b
    Add,
    /// a - b
    Sub,
    /// a · b
    Mul,
    /// a / b
    Div,
    /// a^b (see `bg_math::pow`).
    Pow,
    /// The smaller of a and b.
    Min,
    /// The larger of a and b.
    Max,
    /// atan2(a, b), the angle of the point (b, a).
    Atan2,
    /// Comparisons give 1.0 or 0.0.
    Lt,
    /// a <= b
    Le,
    /// a == b
    Eq,
    /// a != b
    Ne,
    /// Both nonzero.
    And,
    /// Either nonzero.
    Or,
}

impl F2 {
    /// Whether `f(a, b) = f(b, a)` (operands are then put in a canonical order).
    pub fn commutative(self) -> bool {
        matches!(
            self,
            F2::Add | F2::Mul | F2::Min | F2::Max | F2::Eq | F2::Ne | F2::And | F2::Or
        )
    }
}

/// `f(a)`: the one definition every back end follows.
pub fn f1_eval(f: F1, a: f64) -> f64 {
    match f {
        F1::Neg => -a,
        F1::Abs => a.abs(),
        F1::Sign => bg_math::sign(a),
        F1::Tanh => a.tanh(),
        F1::Sqrt => a.sqrt(),
        F1::Exp => a.exp(),
        F1::Ln => a.ln(),
        F1::Sin => a.sin(),
        F1::Cos => a.cos(),
        F1::Tan => a.tan(),
        F1::Atan => a.atan(),
        F1::Not => bg_math::not(a),
    }
}

/// `f(a, b)`: the one definition every back end follows.
pub fn f2_eval(f: F2, a: f64, b: f64) -> f64 {
    match f {
        F2::Add => a + b,
        F2::Sub => a - b,
        F2::Mul => a * b,
        F2::Div => a / b,
        F2::Pow => bg_math::pow(a, b),
        F2::Min => a.min(b),
        F2::Max => a.max(b),
        F2::Atan2 => a.atan2(b),
        F2::Lt => bg_math::lt(a, b),
        F2::Le => bg_math::le(a, b),
        F2::Eq => bg_math::eq(a, b),
        F2::Ne => bg_math::ne(a, b),
        F2::And => bg_math::and(a, b),
        F2::Or => bg_math::or(a, b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_consistent() {
        for b in Builtin::ALL {
            assert_eq!(Builtin::from_name(b.name()), Some(b));
            assert!(b.signature().starts_with(b.name()));
            assert_eq!(b.signature().matches(", ").count() + 1, b.arity());
            // a builtin is constant-folded exactly when it does not read time
            let args = vec![0.5; b.arity()];
            assert_eq!(b.eval(&args).is_some(), !b.reads_time(), "{}", b.name());
        }
    }

    #[test]
    fn constant_folding_of_pow_is_the_runtime_pow() {
        for &(x, y) in &[(1.1, 3.0), (0.7, 2.0), (2.2, 0.5), (1.3, 5.0), (1.05, 1.7)] {
            assert_eq!(
                Builtin::Pow.eval(&[x, y]).map(f64::to_bits),
                Some(bg_math::pow(x, y).to_bits())
            );
        }
    }
}
