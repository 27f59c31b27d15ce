//! Building nodes with local simplification: constant folding, neutral elements, canonical order, parameter factors.

use super::*;

impl Arena {
    /// `1 / b` for a parameter-only `b`, written the simplest way:
    /// `1 / (1/k)` is `k` and `1 / (V/β)` is `β / V`.
    pub(super) fn recip(&mut self, b: ExprId) -> ExprId {
        match self.node(b) {
            Node::F2(F2::Div, n, d) if self.is(n, 1.0) => d,
            Node::F2(F2::Div, n, d) => self.f2(F2::Div, d, n),
            _ => {
                let one = self.num(1.0);
                self.f2(F2::Div, one, b)
            }
        }
    }

    /// The product of two parameter-only factors, as one fraction when
    /// either is one: `(n1/d1) (n2/d2) = (n1 n2) / (d1 d2)`.
    pub(super) fn static_mul(&mut self, x: ExprId, y: ExprId) -> ExprId {
        let frac = |a: &mut Arena, e: ExprId| match a.node(e) {
            Node::F2(F2::Div, n, d) => (n, d),
            _ => (e, a.num(1.0)),
        };
        let (nx, dx) = frac(self, x);
        let (ny, dy) = frac(self, y);
        if self.is(dx, 1.0) && self.is(dy, 1.0) {
            return self.f2(F2::Mul, x, y);
        }
        let n = self.f2(F2::Mul, nx, ny);
        let d = self.f2(F2::Mul, dx, dy);
        self.f2(F2::Div, n, d)
    }
}

impl Arena {
    /// The constant `v`.
    pub fn num(&mut self, v: f64) -> ExprId {
        // normalise -0.0 to 0.0 so they share a node
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }
    /// The symbol `s`.
    pub fn sym(&mut self, s: Sym) -> ExprId {
        self.intern(Node::Sym(s))
    }
    /// The value of `id` if it is a constant.
    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }
    pub(super) fn is(&self, id: ExprId, v: f64) -> bool {
        self.as_const(id) == Some(v)
    }

    /// `f(a)`, simplified.
    pub fn f1(&mut self, f: F1, a: ExprId) -> ExprId {
        if let Some(x) = self.as_const(a) {
            let r = f1_eval(f, x);
            if r.is_finite() {
                return self.num(r);
            }
        }
        match (f, self.node(a)) {
            (F1::Neg, Node::F1(F1::Neg, inner)) => return inner,
            (F1::Neg, Node::F2(F2::Sub, x, y)) => return self.f2(F2::Sub, y, x),
            (F1::Abs, Node::F1(F1::Abs, _)) => return a,
            (F1::Abs, Node::F1(F1::Neg, inner)) => return self.f1(F1::Abs, inner),
            // odd functions: f(-x) = -f(x), so that f(x) and f(-x) share a node
            (F1::Tanh | F1::Sin | F1::Tan | F1::Atan, Node::F1(F1::Neg, inner)) => {
                let fx = self.f1(f, inner);
                return self.f1(F1::Neg, fx);
            }
            _ => {}
        }
        self.intern(Node::F1(f, a))
    }

    /// `f(a, b)`, simplified (see the module docs for the rules).
    pub fn f2(&mut self, f: F2, a: ExprId, b: ExprId) -> ExprId {
        let (ca, cb) = (self.as_const(a), self.as_const(b));
        if let (Some(x), Some(y)) = (ca, cb) {
            let r = f2_eval(f, x, y);
            if r.is_finite() {
                return self.num(r);
            }
        }
        match f {
            F2::Add => {
                if self.is(a, 0.0) {
                    return b;
                }
                if self.is(b, 0.0) {
                    return a;
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    return self.f2(F2::Sub, a, nb);
                }
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    return self.f2(F2::Sub, b, na);
                }
            }
            F2::Sub => {
                if self.is(b, 0.0) {
                    return a;
                }
                if self.is(a, 0.0) {
                    return self.f1(F1::Neg, b);
                }
                if a == b {
                    return self.num(0.0);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    return self.f2(F2::Add, a, nb);
                }
            }
            F2::Mul => {
                if self.is(a, 0.0) || self.is(b, 0.0) {
                    return self.num(0.0);
                }
                if self.is(a, 1.0) {
                    return b;
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(a, -1.0) {
                    return self.f1(F1::Neg, b);
                }
                if self.is(b, -1.0) {
                    return self.f1(F1::Neg, a);
                }
                // pull negations out: (-x)*y = -(x*y)
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    let m = self.f2(F2::Mul, na, b);
                    return self.f1(F1::Neg, m);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    let m = self.f2(F2::Mul, a, nb);
                    return self.f1(F1::Neg, m);
                }
                // fold constant factors: c1 * (c2 * x) = (c1 c2) * x
                if let (Some(c1), Node::F2(F2::Mul, x, y)) = (ca, self.node(b)) {
                    if let Some(c2) = self.as_const(x) {
                        let c = self.num(c1 * c2);
                        return self.f2(F2::Mul, c, y);
                    }
                }
                // gather parameter-only factors: s1 * (s2 * x) = (s1 s2) * x,
                // one multiplication per evaluation with s1 s2 hoisted
                let (sa, sb) = (self.is_static(a), self.is_static(b));
                if sa != sb {
                    let (s1, d) = if sa { (a, b) } else { (b, a) };
                    if let Node::F2(F2::Mul, p, q) = self.node(d) {
                        let pair = match (self.is_static(p), self.is_static(q)) {
                            (true, false) => Some((p, q)),
                            (false, true) => Some((q, p)),
                            _ => None,
                        };
                        if let Some((s2, d2)) = pair {
                            let ss = self.static_mul(s1, s2);
                            return self.f2(F2::Mul, ss, d2);
                        }
                    }
                }
            }
            F2::Div => {
                if self.is(a, 0.0) {
                    return self.num(0.0);
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(b, -1.0) {
                    return self.f1(F1::Neg, a);
                }
                if a == b {
                    return self.num(1.0);
                }
                if let Node::F1(F1::Neg, na) = self.node(a) {
                    let d = self.f2(F2::Div, na, b);
                    return self.f1(F1::Neg, d);
                }
                if let Node::F1(F1::Neg, nb) = self.node(b) {
                    let d = self.f2(F2::Div, a, nb);
                    return self.f1(F1::Neg, d);
                }
                // by a parameter-only divisor: times its reciprocal, which
                // the back ends compute once per parameter set
                if self.is_static(b) && !self.is_static(a) {
                    let r = self.recip(b);
                    return self.f2(F2::Mul, a, r);
                }
            }
            F2::Pow => {
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(b, 0.0) {
                    return self.num(1.0);
                }
                // x^0.5 and x^0.25 as square roots: several times cheaper than
                // powf, and what a careful hand-written orifice law does
                if self.is(b, 0.5) {
                    return self.f1(F1::Sqrt, a);
                }
                if self.is(b, 0.25) {
                    let r = self.f1(F1::Sqrt, a);
                    return self.f1(F1::Sqrt, r);
                }
            }
            _ => {}
        }
        let (a, b) = if f.commutative() && b < a {
            (b, a)
        } else {
            (a, b)
        };
        self.intern(Node::F2(f, a, b))
    }

    /// `if c != 0 { a } else { b }`, simplified.
    pub fn select(&mut self, c: ExprId, a: ExprId, b: ExprId) -> ExprId {
        if let Some(cv) = self.as_const(c) {
            return if cv != 0.0 { a } else { b };
        }
        if a == b {
            return a;
        }
        self.intern(Node::Select(c, a, b))
    }

    /// Table `t` at `a`.
    pub fn table(&mut self, t: u32, a: ExprId) -> ExprId {
        if let Some(x) = self.as_const(a) {
            if let Some(tab) = self.tables.get(t as usize) {
                let v = tab.eval(x);
                return self.num(v);
            }
        }
        self.intern(Node::Table(t, a))
    }

    /// Slope of table `t` at `a` (the derivative of [`Arena::table`]).
    pub fn table_slope(&mut self, t: u32, a: ExprId) -> ExprId {
        self.intern(Node::TableSlope(t, a))
    }

    // Convenience builders.
    /// a + b
    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Add, a, b)
    }
    /// a - b
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Sub, a, b)
    }
    /// a · b
    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Mul, a, b)
    }
    /// a / b
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.f2(F2::Div, a, b)
    }
    /// -a
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        self.f1(F1::Neg, a)
    }
    /// The sum of `terms`, left to right (0 when empty).
    pub fn sum(&mut self, terms: &[ExprId]) -> ExprId {
        let mut acc = self.num(0.0);
        for &t in terms {
            acc = self.add(acc, t);
        }
        acc
    }
}
