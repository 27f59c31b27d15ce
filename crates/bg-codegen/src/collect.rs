//! Collecting like terms of a sum, the simplification a hand derivation
//! does on a mass matrix: `a·x − a·x = 0` and `c sin²φ + c cos²φ = c`.
//!
//! [`collect_terms`] flattens a sum into its terms (through `+`, `−` and
//! negation), each term into a coefficient, its parameter-only factors and
//! its other factors (through products, negation and integer powers; a
//! division by a parameter-only divisor is already a product with its
//! reciprocal in the DAG), distributing one level over a sum
//! factor; terms with the same factors are added, terms that cancel are
//! dropped, and `sin²(x)` and `cos²(x)` terms with otherwise equal factors
//! merge. Terms whose other factors are the same but whose parameter
//! factors differ share one coefficient: `x b₁/m + x b₂/m = x (b₁ + b₂)/m`,
//! the factors common to all of them outside, the rest one parameter-only
//! sum (computed once per parameter set, as every parameter-only node is).
//! A sum in which nothing combines is returned unchanged (the same
//! node, so sharing is kept); otherwise the terms that did not take part keep
//! their nodes and the others are rebuilt. Bounded: sums of more than
//! [`MAX_TERMS`] terms are left alone.
//!
//! The derivation applies it to the derivative-causality system M(x) ẋ_U =
//! b(x), where the modulated transformers of a pendulum produce such terms:
//! the nozzle mass's centripetal terms cancel, and its two inertia terms
//! merge into m_N l_C²; and where H1's load rod moves with the actuator,
//! their viscous and Coulomb frictions add, as a hand derivation writes
//! them.

use rustc_hash::FxHashMap;

use crate::expr::{Arena, ExprId, Node, F1, F2};

/// Larger sums are left as they are.
pub const MAX_TERMS: usize = 256;

#[derive(Clone, Debug)]
struct Term {
    coef: f64,
    /// Parameter-only factors, sorted.
    stat: Vec<ExprId>,
    /// Other factors, sorted, with multiplicity.
    dynf: Vec<ExprId>,
    /// Index of the top-level term it comes from.
    origin: usize,
}

/// `e` with like terms collected (see the module documentation).
pub fn collect_terms(a: &mut Arena, e: ExprId) -> ExprId {
    Collector.run(a, e).unwrap_or(e)
}

struct Collector;

impl Collector {
    /// The terms of a sum with their signs; `false` if there are too many.
    fn sum_terms(a: &Arena, e: ExprId, sign: f64, out: &mut Vec<(f64, ExprId)>) -> bool {
        if out.len() > MAX_TERMS {
            return false;
        }
        match a.node(e) {
            Node::F2(F2::Add, x, y) => {
                Self::sum_terms(a, x, sign, out) && Self::sum_terms(a, y, sign, out)
            }
            Node::F2(F2::Sub, x, y) => {
                Self::sum_terms(a, x, sign, out) && Self::sum_terms(a, y, -sign, out)
            }
            Node::F1(F1::Neg, x) => Self::sum_terms(a, x, -sign, out),
            _ => {
                out.push((sign, e));
                true
            }
        }
    }

    fn is_sum(a: &Arena, e: ExprId) -> bool {
        matches!(a.node(e), Node::F2(F2::Add | F2::Sub, _, _))
    }

    /// Flatten the product `e` into `t`; sum factors go to `sums` (for
    /// distribution) when it is given, else they are factors.
    fn product(
        &mut self,
        a: &mut Arena,
        e: ExprId,
        t: &mut Term,
        mut sums: Option<&mut Vec<ExprId>>,
    ) {
        if a.is_static(e) {
            match a.as_const(e) {
                Some(c) => t.coef *= c,
                None => t.stat.push(e),
            }
            return;
        }
        match a.node(e) {
            Node::F1(F1::Neg, x) => {
                t.coef = -t.coef;
                self.product(a, x, t, sums);
            }
            Node::F2(F2::Mul, x, y) => {
                self.product(a, x, t, sums.as_deref_mut());
                self.product(a, y, t, sums);
            }
            Node::F2(F2::Pow, x, k) if matches!(a.as_const(k), Some(2.0 | 3.0 | 4.0)) => {
                let k = a.as_const(k).unwrap_or(1.0) as usize;
                for _ in 0..k {
                    self.product(a, x, t, sums.as_deref_mut());
                }
            }
            _ => match sums {
                Some(s) if Self::is_sum(a, e) => s.push(e),
                _ => t.dynf.push(e),
            },
        }
    }

    fn run(&mut self, a: &mut Arena, e: ExprId) -> Option<ExprId> {
        let mut top = Vec::new();
        if !Self::sum_terms(a, e, 1.0, &mut top) || top.len() > MAX_TERMS {
            return None;
        }
        // expand every top-level term (one level of distribution)
        let mut terms: Vec<Term> = Vec::new();
        for (i, &(sign, node)) in top.iter().enumerate() {
            let mut base = Term {
                coef: sign,
                stat: vec![],
                dynf: vec![],
                origin: i,
            };
            let mut sums = Vec::new();
            self.product(a, node, &mut base, Some(&mut sums));
            let mut parts = vec![(1.0, None)];
            if let Some((&first, rest)) = sums.split_first() {
                base.dynf.extend_from_slice(rest);
                let mut st = Vec::new();
                if Self::sum_terms(a, first, 1.0, &mut st) && terms.len() + st.len() <= MAX_TERMS {
                    parts = st.into_iter().map(|(s, n)| (s, Some(n))).collect();
                } else {
                    base.dynf.push(first);
                }
            }
            for (s, n) in parts {
                let mut t = base.clone();
                t.coef *= s;
                if let Some(n) = n {
                    self.product(a, n, &mut t, None);
                }
                terms.push(t);
            }
            if terms.len() > MAX_TERMS {
                return None;
            }
        }
        for t in &mut terms {
            t.stat.sort_unstable();
            t.dynf.sort_unstable();
        }

        let mut touched = vec![false; top.len()];
        // merged terms, each with the origins it draws on
        let mut merged: Vec<(Term, Vec<usize>)> = Vec::new();
        let mut index: FxHashMap<(Vec<ExprId>, Vec<ExprId>), usize> = FxHashMap::default();
        for t in terms {
            let key = (t.stat.clone(), t.dynf.clone());
            match index.get(&key) {
                Some(&k) => {
                    merged[k].0.coef += t.coef;
                    for &o in &merged[k].1 {
                        touched[o] = true;
                    }
                    touched[t.origin] = true;
                    merged[k].1.push(t.origin);
                }
                None => {
                    index.insert(key, merged.len());
                    let o = t.origin;
                    merged.push((t, vec![o]));
                }
            }
        }
        // sin²(x) c + cos²(x) c = c
        for k in 0..merged.len() {
            if merged[k].0.coef == 0.0 {
                continue;
            }
            let sins: Vec<ExprId> = merged[k]
                .0
                .dynf
                .iter()
                .copied()
                .filter(|&f| matches!(a.node(f), Node::F1(F1::Sin, _)))
                .collect();
            let mut done = false;
            for w in sins.windows(2) {
                if done || w[0] != w[1] {
                    continue;
                }
                let Node::F1(F1::Sin, x) = a.node(w[0]) else {
                    continue;
                };
                let cos = a.f1(F1::Cos, x);
                let mut rest = merged[k].0.dynf.clone();
                for _ in 0..2 {
                    if let Some(p) = rest.iter().position(|&f| f == w[0]) {
                        rest.remove(p);
                    }
                }
                let mut other = rest.clone();
                other.extend([cos, cos]);
                other.sort_unstable();
                let key = (merged[k].0.stat.clone(), other);
                if let Some(&j) = index.get(&key) {
                    if j != k && merged[j].0.coef == merged[k].0.coef {
                        merged[j].0.coef = 0.0;
                        merged[k].0.dynf = rest;
                        let origins: Vec<usize> =
                            merged[j].1.iter().chain(&merged[k].1).copied().collect();
                        for o in origins {
                            touched[o] = true;
                        }
                        done = true;
                    }
                }
            }
        }
        // c₁·x + c₂·x = (c₁ + c₂)·x for parameter-only c₁ and c₂ (the
        // damping and friction coefficients of two bodies that move as one):
        // the parameter factors common to the terms stay outside, the rest
        // become one parameter-only sum, computed once with the parameters
        let mut by_dyn: FxHashMap<Vec<ExprId>, Vec<usize>> = FxHashMap::default();
        for (k, (t, _)) in merged.iter().enumerate() {
            if t.coef != 0.0 && !t.dynf.is_empty() {
                by_dyn.entry(t.dynf.clone()).or_default().push(k);
            }
        }
        let mut groups: Vec<Vec<usize>> = by_dyn.into_values().filter(|g| g.len() > 1).collect();
        groups.sort_unstable();
        for g in groups {
            let first = g[0];
            // each term's parameter factors, products and quotients opened
            // (`b₁ / m` and `b₂ / m` share 1 / m), with their signs
            let flat: Vec<(f64, Vec<ExprId>)> = g
                .iter()
                .map(|&k| {
                    let (mut c, mut fs) = (merged[k].0.coef, Vec::new());
                    for &f in &merged[k].0.stat {
                        static_factors(a, f, &mut c, &mut fs);
                    }
                    fs.sort_unstable();
                    (c, fs)
                })
                .collect();
            // (a zero or non-finite constant among the factors: leave them)
            if flat.iter().any(|(c, _)| *c == 0.0 || !c.is_finite()) {
                continue;
            }
            let mut common = flat[0].1.clone();
            for (_, fs) in &flat[1..] {
                common = intersect(&common, fs);
            }
            let lead = flat[0].0;
            let mut sum: Option<ExprId> = None;
            for (coef, fs) in &flat {
                let p = product_of(a, &minus(fs, &common));
                let c = coef / lead;
                let term = if c == 1.0 {
                    p
                } else {
                    let c = a.num(c);
                    a.mul(c, p)
                };
                sum = Some(match sum {
                    None => term,
                    Some(s) => a.add(s, term),
                });
            }
            let mut origins = Vec::new();
            for &k in &g {
                origins.extend_from_slice(&merged[k].1);
            }
            for &o in &origins {
                touched[o] = true;
            }
            for &k in &g[1..] {
                merged[k].0.coef = 0.0;
            }
            common.extend(sum);
            common.sort_unstable();
            // the constants opened out of the first term's factors are in
            // `lead`, the others' in the sum
            merged[first].0.coef = lead;
            merged[first].0.stat = common;
            merged[first].1 = origins;
        }
        for (t, origins) in &merged {
            if t.coef == 0.0 {
                for &o in origins {
                    touched[o] = true;
                }
            }
        }
        if !touched.iter().any(|&x| x) {
            return None;
        }

        // rebuild: untouched top-level terms as they were, the others from
        // their merged terms (each once); parameter-only terms first
        let mut statics: Vec<ExprId> = Vec::new();
        let mut others: Vec<(f64, ExprId)> = Vec::new();
        let mut emitted = vec![false; merged.len()];
        let mut by_origin: Vec<Vec<usize>> = vec![Vec::new(); top.len()];
        for (k, (_, origins)) in merged.iter().enumerate() {
            for &o in origins {
                by_origin[o].push(k);
            }
        }
        for (i, &(sign, node)) in top.iter().enumerate() {
            if !touched[i] {
                others.push((sign, node));
                continue;
            }
            for &k in &by_origin[i] {
                if emitted[k] || merged[k].0.coef == 0.0 {
                    continue;
                }
                emitted[k] = true;
                let t = &merged[k].0;
                let (s, d) = (t.stat.clone(), t.dynf.clone());
                let coef = t.coef;
                let sp = product_of(a, &s);
                if d.is_empty() {
                    let c = a.num(coef);
                    statics.push(a.mul(c, sp));
                    continue;
                }
                let dp = product_of(a, &d);
                let m = a.mul(sp, dp);
                let (sign, mag) = if coef < 0.0 {
                    (-1.0, -coef)
                } else {
                    (1.0, coef)
                };
                let c = a.num(mag);
                others.push((sign, a.mul(c, m)));
            }
        }
        let mut acc = a.num(0.0);
        for s in statics {
            acc = a.add(acc, s);
        }
        // added terms before subtracted ones, so that the sum reads
        // `a + b − c` rather than `−c + a + b`
        others.sort_by_key(|&(sign, _)| sign < 0.0);
        for (sign, n) in others {
            acc = if sign < 0.0 {
                a.sub(acc, n)
            } else {
                a.add(acc, n)
            };
        }
        Some(acc)
    }
}

/// The factors of the parameter-only product `e` (through products,
/// negation, and quotients as products with the divisor's reciprocal) into
/// `out`, constants into `coef`.
fn static_factors(a: &mut Arena, e: ExprId, coef: &mut f64, out: &mut Vec<ExprId>) {
    if let Some(c) = a.as_const(e) {
        *coef *= c;
        return;
    }
    match a.node(e) {
        Node::F2(F2::Mul, x, y) => {
            static_factors(a, x, coef, out);
            static_factors(a, y, coef, out);
        }
        Node::F1(F1::Neg, x) => {
            *coef = -*coef;
            static_factors(a, x, coef, out);
        }
        Node::F2(F2::Div, x, y) if a.as_const(x) != Some(1.0) => {
            static_factors(a, x, coef, out);
            let one = a.num(1.0);
            out.push(a.div(one, y));
        }
        _ => out.push(e),
    }
}

/// The factors that the sorted lists `x` and `y` share (with multiplicity).
fn intersect(x: &[ExprId], y: &[ExprId]) -> Vec<ExprId> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < x.len() && j < y.len() {
        match x[i].cmp(&y[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(x[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// The factors of the sorted list `x` without those of `y` (a sub-multiset
/// of `x`, sorted).
fn minus(x: &[ExprId], y: &[ExprId]) -> Vec<ExprId> {
    let (mut j, mut out) = (0, Vec::new());
    for &f in x {
        if j < y.len() && y[j] == f {
            j += 1;
        } else {
            out.push(f);
        }
    }
    out
}

fn product_of(a: &mut Arena, fs: &[ExprId]) -> ExprId {
    let mut p = a.num(1.0);
    for &f in fs {
        p = a.mul(p, f);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Sym;

    fn env(s: Sym) -> f64 {
        match s {
            Sym::State(0) => 0.7,
            Sym::State(1) => -1.3,
            Sym::Param(0) => 2.5,
            Sym::Param(1) => 0.4,
            _ => 1.9,
        }
    }

    #[test]
    fn cancelling_terms_drop_and_sin2_cos2_merge() {
        let mut a = Arena::new();
        let (phi, w) = (a.sym(Sym::State(0)), a.sym(Sym::State(1)));
        let (m, l) = (a.sym(Sym::Param(0)), a.sym(Sym::Param(1)));
        let (s, c) = (a.f1(F1::Sin, phi), a.f1(F1::Cos, phi));
        // (l cos)(w (m (l sin w))) − (l sin)(g + w (m (l cos w))): the first
        // and the distributed second cancel, leaving −(l sin) g
        let g = a.sym(Sym::Param(2));
        let lsin = a.mul(l, s);
        let lcos = a.mul(l, c);
        let inner1 = {
            let x = a.mul(lsin, w);
            let y = a.mul(m, x);
            a.mul(w, y)
        };
        let inner2 = {
            let x = a.mul(lcos, w);
            let y = a.mul(m, x);
            a.mul(w, y)
        };
        let t1 = a.mul(lcos, inner1);
        let sum2 = a.add(g, inner2);
        let t2 = a.mul(lsin, sum2);
        let e = a.sub(t1, t2);
        let r = collect_terms(&mut a, e);
        assert_ne!(r, e);
        let expect = -(0.4 * 0.7f64.sin()) * 1.9;
        let got = a.eval(r, &env);
        assert!((got - expect).abs() <= 1e-15, "{got} vs {expect}");
        // no cos, no w left: the centripetal terms are gone
        let syms = a.symbols(&[r]);
        assert!(!syms.contains(&Sym::State(1)), "{syms:?}");

        // 1 + (l cos)(cos m) + (l sin)(sin m) = 1 + l m: parameter-only
        let one = a.num(1.0);
        let cm = a.mul(c, m);
        let sm = a.mul(s, m);
        let x1 = a.mul(lcos, cm);
        let x2 = a.mul(lsin, sm);
        let d = a.add(one, x1);
        let d = a.add(d, x2);
        let r = collect_terms(&mut a, d);
        assert!(a.symbols(&[r]).iter().all(|s| matches!(s, Sym::Param(_))));
        assert!((a.eval(r, &env) - (1.0 + 0.4 * 2.5)).abs() <= 1e-15);
    }

    /// H1's momentum balance: two bodies that move as one, each with its
    /// viscous and Coulomb friction, −x 2b₁/m − F₁ tanh(x) − (x b₂/m + F₂
    /// tanh(x)) = −x (2b₁ + b₂)/m − (F₁ + F₂) tanh(x): two terms, each with
    /// one parameter-only coefficient.
    #[test]
    fn terms_with_the_same_variables_share_one_coefficient() {
        let mut a = Arena::new();
        let x = a.sym(Sym::State(0));
        let (b1, b2) = (a.sym(Sym::Param(0)), a.sym(Sym::Param(1)));
        let (f1, f2, m) = (
            a.sym(Sym::Param(2)),
            a.sym(Sym::Param(3)),
            a.sym(Sym::Param(4)),
        );
        let th = a.f1(F1::Tanh, x);
        let term = |a: &mut Arena, b: ExprId, f: ExprId| {
            let bm = a.div(b, m);
            let v = a.mul(x, bm);
            let c = a.mul(f, th);
            (v, c)
        };
        // a constant among the first term's parameter factors: 2 b₁
        let two = a.num(2.0);
        let b1x2 = a.mul(two, b1);
        let (v1, c1) = term(&mut a, b1x2, f1);
        let (v2, c2) = term(&mut a, b2, f2);
        let nv1 = a.neg(v1);
        let s1 = a.sub(nv1, c1);
        let s2 = a.add(v2, c2);
        let e = a.sub(s1, s2);
        let r = collect_terms(&mut a, e);
        assert_ne!(r, e);
        let mut top = Vec::new();
        assert!(Collector::sum_terms(&a, r, 1.0, &mut top));
        assert_eq!(top.len(), 2, "{top:?}");
        let env = |s: Sym| match s {
            Sym::State(0) => 0.37,
            Sym::Param(i) => [1500.0, 500.0, 150.0, 100.0, 5.0][i as usize],
            _ => f64::NAN,
        };
        let want = -0.37 * (2.0 * 1500.0 + 500.0) / 5.0 - (150.0 + 100.0) * 0.37f64.tanh();
        let got = a.eval(r, &env);
        assert!((got - want).abs() <= 1e-13 * want.abs(), "{got} vs {want}");
        // the coefficients are parameter-only: each term has x in one factor
        for (_, t) in top {
            assert!(a.symbols(&[t]).contains(&Sym::State(0)));
        }
    }

    #[test]
    fn sums_with_nothing_to_collect_are_unchanged() {
        let mut a = Arena::new();
        let (x, y) = (a.sym(Sym::State(0)), a.sym(Sym::State(1)));
        let k = a.sym(Sym::Param(0));
        let kx = a.mul(k, x);
        let s = a.add(kx, y);
        let xy = a.mul(x, y);
        let e = a.sub(s, xy);
        assert_eq!(collect_terms(&mut a, e), e);
        // and 2 k x − k x = k x
        let two = a.num(2.0);
        let tkx = a.mul(two, kx);
        let e = a.sub(tkx, kx);
        let r = collect_terms(&mut a, e);
        assert!((a.eval(r, &env) - 2.5 * 0.7).abs() <= 1e-15);
        assert_eq!(a.eval(r, &env), a.eval(kx, &env));
    }
}
