//! Unit tests of the DAG: interning, simplification rules, differentiation, substitution.

use super::*;

/// Interning finds a node again whether its youngest child keeps its
/// parents in a list (up to [`FAN_LIST`]) or has overflowed into the
/// hash table, and before and after the overflow.
#[test]
fn interning_finds_nodes_by_list_and_after_overflow() {
    // 40 products p_k · sin(y), the parameters made first: sin(y) is
    // the youngest child of all of them, and its list overflows
    let mut b = Arena::new();
    let params: Vec<ExprId> = (0..40).map(|k| b.sym(Sym::Param(k))).collect();
    let y = b.sym(Sym::State(0));
    let sy = b.f1(F1::Sin, y);
    let prods: Vec<ExprId> = params.iter().map(|&p| b.f2(F2::Mul, p, sy)).collect();
    assert!(b.fan[sy.idx()] > FAN_LIST);
    let len = b.len();
    // each found again (the first FAN_LIST went to the list, then all
    // to the hash table), none built twice
    for (k, &p) in params.iter().enumerate() {
        assert_eq!(b.f2(F2::Mul, p, sy), prods[k]);
        assert_eq!(b.f2(F2::Mul, sy, p), prods[k]);
    }
    assert_eq!(b.len(), len);
    let mut distinct = prods.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), params.len());
    // a node with few parents: found through its list
    let two = b.num(2.0);
    let cy = b.f1(F1::Cos, y);
    let c2 = b.f2(F2::Add, cy, two);
    assert_eq!(b.f2(F2::Add, two, cy), c2);
    assert_eq!((b.fan[cy.idx()], b.parents[cy.idx()]), (1, c2.0));
}

#[test]
fn divisions_by_parameters_become_products_and_factors_gather() {
    let mut a = Arena::new();
    let (x, k, m) = (
        a.sym(Sym::State(0)),
        a.sym(Sym::Param(0)),
        a.sym(Sym::Param(1)),
    );
    let one = a.num(1.0);
    // x / (k m) = x * (1 / (k m))
    let km = a.mul(k, m);
    let e = a.div(x, km);
    let rkm = a.div(one, km);
    assert_eq!(a.node(e), Node::F2(F2::Mul, x.min(rkm), x.max(rkm)));
    // k * (m * x) / m = ((k m) / m) * x: one product per evaluation
    let mx = a.mul(m, x);
    let kmx = a.mul(k, mx);
    assert_eq!(a.node(kmx), Node::F2(F2::Mul, km.min(x), km.max(x)));
    let e1 = a.div(kmx, m);
    let f = a.div(km, m);
    assert_eq!(a.node(e1), Node::F2(F2::Mul, f.min(x), f.max(x)));
    // x / (1 / k) = k x, x / (m / k) = x * (k / m)
    let rk = a.div(one, k);
    let e2 = a.div(x, rk);
    assert_eq!(e2, a.mul(k, x));
    let mk = a.div(m, k);
    let e3 = a.div(x, mk);
    let km_ = a.div(k, m);
    assert_eq!(e3, a.mul(x, km_));
    // a dynamic divisor stays a division, a static quotient is static
    let q = a.div(m, x);
    assert!(matches!(a.node(q), Node::F2(F2::Div, _, _)));
    assert!(a.is_static(mk) && !a.is_static(e3));
    // the values are those of the written forms to rounding
    let env = |s: Sym| match s {
        Sym::State(_) => 0.37,
        Sym::Param(0) => 3.0,
        _ => 7.0e-3,
    };
    let (xv, kv, mv) = (0.37, 3.0, 7.0e-3);
    for (e, v) in [
        (e, xv / (kv * mv)),
        (e1, kv * (mv * xv) / mv),
        (e2, xv / (1.0 / kv)),
        (e3, xv / (mv / kv)),
    ] {
        let u = a.eval(e, &env);
        assert!((u - v).abs() <= 4.0 * f64::EPSILON * v.abs(), "{u} {v}");
    }
}

#[test]
fn hash_consing_shares_nodes() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let y = a.sym(Sym::State(1));
    let s1 = a.add(x, y);
    let s2 = a.add(y, x);
    assert_eq!(s1, s2);
    let two = a.num(2.0);
    let three = a.num(3.0);
    let six = a.mul(two, three);
    assert_eq!(a.as_const(six), Some(6.0));
    let z = a.mul(x, two);
    let zero = a.num(0.0);
    assert_eq!(a.mul(z, zero), zero);
}

/// The same expressions, built in the same order, differentiated with
/// and without `diff_focus`: the same derivatives and the same arena.
#[test]
fn focused_diff_is_the_same() {
    fn build(a: &mut Arena) -> Vec<ExprId> {
        let x = a.sym(Sym::State(0));
        let y = a.sym(Sym::State(1));
        let z = a.sym(Sym::Unknown(0));
        let p = a.sym(Sym::Param(0));
        let t = a.sym(Sym::Time);
        let sx = a.f1(F1::Sin, x);
        let py = a.mul(p, y);
        let q = a.div(sx, py);
        let th = a.f1(F1::Tanh, z);
        let c = a.f2(F2::Lt, t, p);
        let sel = a.select(c, q, th);
        let pp = a.mul(p, p);
        let e1 = a.add(sel, pp);
        let e2 = a.sub(q, x);
        let e3 = a.mul(pp, y);
        vec![e1, e2, e3]
    }
    let syms = [
        Sym::State(0),
        Sym::State(1),
        Sym::State(2),
        Sym::Unknown(0),
        Sym::Param(0),
        Sym::Time,
    ];
    let run = |focus: bool| {
        let mut a = Arena::new();
        let roots = build(&mut a);
        let each = a.symbols_each(&roots);
        let mut out = Vec::new();
        for (r, rs) in roots.iter().zip(&each) {
            if focus {
                a.diff_focus(*r, rs);
            }
            for &s in &syms {
                out.push(a.diff(*r, s));
            }
        }
        a.diff_unfocus();
        (out, a.nodes().to_vec())
    };
    let (d0, n0) = run(false);
    let (d1, n1) = run(true);
    assert_eq!(d0, d1);
    assert_eq!(n0, n1);
}

#[test]
fn derivatives_match_hand_rules() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    // f = x * sin(x) / (1 + x^2)
    let s = a.f1(F1::Sin, x);
    let num = a.mul(x, s);
    let two = a.num(2.0);
    let x2 = a.f2(F2::Pow, x, two);
    let one = a.num(1.0);
    let den = a.add(one, x2);
    let f = a.div(num, den);
    let df = a.diff(f, Sym::State(0));
    for &xv in &[-1.3f64, 0.2, 0.7, 2.5] {
        let env = |_s: Sym| xv;
        let exact = ((xv.sin() + xv * xv.cos()) * (1.0 + xv * xv) - xv * xv.sin() * 2.0 * xv)
            / (1.0 + xv * xv).powi(2);
        let got = a.eval(df, &env);
        assert!((got - exact).abs() < 1e-12, "{got} vs {exact}");
    }
}

#[test]
fn substitution_and_eval() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let u = a.sym(Sym::Unknown(0));
    let e = a.mul(x, u);
    let three = a.num(3.0);
    let mut m = FxHashMap::default();
    m.insert(Sym::Unknown(0), three);
    let r = a.subst(e, &m);
    assert_eq!(a.eval(r, &|_| 2.0), 6.0);
}
