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
//! merge. A sum in which nothing combines is returned unchanged (the same
//! node, so sharing is kept); otherwise the terms that did not take part keep
//! their nodes and the others are rebuilt. Bounded: sums of more than
//! [`MAX_TERMS`] terms are left alone.
//!
//! The derivation applies it to the derivative-causality system M(x) ẋ_U =
//! b(x), where the modulated transformers of a pendulum produce such terms:
//! the nozzle mass's centripetal terms cancel, and its two inertia terms
//! merge into m_N l_C².

use bg_lang::fxhash::FxHashMap as HashMap;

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
        let mut index: HashMap<(Vec<ExprId>, Vec<ExprId>), usize> = HashMap::default();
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
