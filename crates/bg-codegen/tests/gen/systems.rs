//! Hand-built equation systems shared by `rust_golden.rs` and `rust_generated.rs`.

#![allow(dead_code)]

use bg_codegen::expr::{Arena, ExprId, Sym, TableData, F1, F2};
use bg_codegen::system::*;
use bg_lang::ir::{SignalId, Span};
use bg_testkit::equations::{self, empty_system as empty, jacobian, named};

fn param(name: &str, value: f64, unit: &str, doc: Option<&str>, derived: bool) -> ParamInfo {
    equations::param(name, value, unit, doc, derived)
}

fn state(name: &str, init: ExprId, i: usize) -> StateInfo {
    equations::state(name, StateKind::Signal(SignalId::from(i)), init)
}

/// Mass-spring-damper with a step force: q' = p/m, p' = -k q - c p/m + F(t).
pub fn oscillator() -> EquationSystem {
    let mut a = Arena::new();
    let q = a.sym(Sym::State(0));
    let p = a.sym(Sym::State(1));
    let m = a.sym(Sym::Param(0));
    let k = a.sym(Sym::Param(1));
    let c = a.sym(Sym::Param(2));
    let t0 = a.sym(Sym::Param(3));
    let f0 = a.sym(Sym::Param(4));
    let q0 = a.sym(Sym::Param(6));
    let t = a.sym(Sym::Time);
    let v = a.div(p, m);
    let kq = a.mul(k, q);
    let cv = a.mul(c, v);
    let on = a.f2(F2::Le, t0, t);
    let zero = a.num(0.0);
    let force = a.select(on, f0, zero);
    let s1 = a.sub(force, kq);
    let dp = a.sub(s1, cv);
    let derivs = vec![v, dp];
    let jac = jacobian(&mut a, &derivs, 2);
    let half = a.num(0.5);
    let q2 = a.mul(q, q);
    let kq2 = a.mul(k, q2);
    let pv = a.mul(p, v);
    let es = a.add(kq2, pv);
    let stored = a.mul(half, es);
    let supplied = a.mul(force, v);
    let dissipated = a.mul(cv, v);
    let mut s = empty("mass_spring", a);
    s.params = vec![
        param("rig.act.m", 2.0, "kg", Some("Moving mass"), false),
        param("k", 800.0, "N/m", None, false),
        param(
            "c",
            0.1,
            "N*s/m",
            Some("Viscous \"friction\" {coefficient}"),
            false,
        ),
        param("t0", 0.25, "s", None, false),
        param("type", 1e-3, "N", Some("keyword-named force"), false),
        param("omega", 20.0, "", None, true),
        param("Q_0", 0.01, "m", None, false),
    ];
    let zero = s.arena.num(0.0);
    s.states = vec![state("spring.q", q0, 0), state("mass.p", zero, 1)];
    s.derivs = derivs;
    s.outputs = vec![named("x", q), named("v", v), named("F", force)];
    s.jacobian = Some(jac);
    s.energy = Some(EnergyExprs {
        stored,
        supplied,
        dissipated,
        complete: true,
    });
    s.discontinuities = vec![t0];
    s
}

/// Two chained Newton blocks: z + z^3 = x, w = 0.5 tanh(z + w) + p.
pub fn newton() -> EquationSystem {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let y = a.sym(Sym::State(1));
    let z = a.sym(Sym::Unknown(0));
    let w = a.sym(Sym::Unknown(1));
    let p = a.sym(Sym::Param(0));
    let t = a.sym(Sym::Time);
    let three = a.num(3.0);
    let z3 = a.f2(F2::Pow, z, three);
    let zz = a.add(z, z3);
    let r0 = a.sub(zz, x);
    let dr0 = a.diff(r0, Sym::Unknown(0));
    let half = a.num(0.5);
    let zw = a.add(z, w);
    let th = a.f1(F1::Tanh, zw);
    let hth = a.mul(half, th);
    let rhs1 = a.add(hth, p);
    let r1 = a.sub(w, rhs1);
    let dr1 = a.diff(r1, Sym::Unknown(1));
    let st = a.f1(F1::Sin, t);
    let nz = a.neg(z);
    let d0 = a.add(nz, st);
    let wy = a.mul(w, y);
    let d1 = a.sub(wy, y);
    let zero = a.num(0.0);
    let one = a.num(1.0);
    let mut s = empty("newton pair", a);
    s.params = vec![param("p", 0.3, "", None, false)];
    s.states = vec![state("x", one, 0), state("y", one, 1)];
    s.newton = vec![
        NewtonBlock {
            unknown: 0,
            residual: r0,
            dresidual: dr0,
            guess: x,
            name: "effort of bond a -> {b}".into(),
            span: Span::default(),
        },
        NewtonBlock {
            unknown: 1,
            residual: r1,
            dresidual: dr1,
            guess: zero,
            name: "w".into(),
            span: Span::default(),
        },
    ];
    s.derivs = vec![d0, d1];
    s.outputs = vec![named("z", z), named("w", w)];
    s
}

/// Tables, selects, comparisons and every function and power form.
pub fn zoo() -> EquationSystem {
    let mut a = Arena::new();
    a.tables.push(TableData {
        name: "curve".into(),
        xs: vec![-1.0, 0.0, 0.5, 2.0],
        ys: vec![0.0, 1.0, 0.25, 3.0],
    });
    let x = a.sym(Sym::State(0));
    let y = a.sym(Sym::State(1));
    let p = a.sym(Sym::Param(0));
    let cd = a.sym(Sym::Param(1));
    let t = a.sym(Sym::Time);
    let mut terms = vec![];
    let tab = a.table(0, x);
    terms.push(tab);
    let sl = a.diff(tab, Sym::State(0));
    terms.push(sl);
    for e in [2.0, 3.0, 0.5, -1.0, 4.0, -3.0, 1.7, 70.0] {
        let c = a.num(e);
        let ax = a.f1(F1::Abs, x);
        let b = a.add(ax, cd);
        terms.push(a.f2(F2::Pow, b, c));
    }
    let ay = a.f1(F1::Abs, y);
    let base = a.add(ay, cd);
    terms.push(a.f2(F2::Pow, base, y)); // non-constant exponent
    for f in [
        F1::Sign,
        F1::Tanh,
        F1::Exp,
        F1::Sin,
        F1::Cos,
        F1::Atan,
        F1::Not,
    ] {
        terms.push(a.f1(f, x));
    }
    terms.push(a.f1(F1::Sqrt, base));
    terms.push(a.f1(F1::Ln, base));
    let small = a.num(0.1);
    let xs = a.mul(x, small);
    terms.push(a.f1(F1::Tan, xs));
    for f in [
        F2::Min,
        F2::Max,
        F2::Atan2,
        F2::Lt,
        F2::Le,
        F2::Eq,
        F2::Ne,
        F2::And,
        F2::Or,
    ] {
        terms.push(a.f2(f, x, y));
    }
    // select with a comparison condition (single use) and shared branches
    let lt = a.f2(F2::Lt, x, p);
    let xy = a.mul(x, y);
    let e1 = a.f1(F1::Exp, xy);
    let sel = a.select(lt, xy, e1);
    terms.push(sel);
    // select with a non-comparison condition
    let andc = a.f2(F2::And, y, t);
    let two = a.num(2.0);
    let xt = a.mul(x, t);
    let sel2 = a.select(andc, xt, two);
    terms.push(sel2);
    terms.push(andc);
    // a select of two constants as a method receiver (type inference)
    let one = a.num(1.0);
    let sel3 = a.select(lt, one, two);
    let sel3s = a.f1(F1::Sin, sel3);
    terms.push(sel3s);
    let sel3c = a.f1(F1::Cos, sel3);
    terms.push(sel3c);
    // unfolded constant arithmetic as a receiver: (1 / 0).atan()
    let zero_c = a.num(0.0);
    let inf = a.div(one, zero_c);
    terms.push(a.f1(F1::Atan, inf));
    // a negated product and a constant-receiver method
    let m3 = a.num(-3.0);
    let ln = a.f1(F1::Ln, m3);
    terms.push(ln);
    let neg = a.neg(xy);
    terms.push(neg);
    let sum = a.sum(&terms);
    // a long single-use chain (deep inline expression)
    let mut chain = y;
    for i in 0..40 {
        let c = a.num(1.0 + i as f64 * 0.01);
        let m = a.mul(chain, c);
        chain = a.sin_like(m);
    }
    let sq = a.mul(sum, small);
    let d0 = a.sub(sq, x);
    let d1 = a.sub(chain, y);
    let derivs = vec![d0, d1];
    let jac = jacobian(&mut a, &derivs, 2);
    let mut s = empty("zoo", a);
    s.params = vec![
        param("p", 0.5, "", None, false),
        param(
            "valve_T.C_d",
            0.61,
            "",
            Some("discharge coefficient"),
            false,
        ),
    ];
    let zero = s.arena.num(0.0);
    let iy = s.arena.num(0.3);
    s.states = vec![state("x", zero, 0), state("y", iy, 1)];
    s.derivs = derivs;
    s.jacobian = Some(jac);
    s.outputs = vec![named("table", tab), named("sel", sel)];
    s
}

/// Helper trait so the chain above stays readable.
trait SinLike {
    fn sin_like(&mut self, e: ExprId) -> ExprId;
}
impl SinLike for Arena {
    fn sin_like(&mut self, e: ExprId) -> ExprId {
        let one = self.num(1.0);
        self.add(e, one)
    }
}

/// No states, no parameters: the degenerate module must compile too.
pub fn empty_model() -> EquationSystem {
    empty("nothing", Arena::new())
}

pub fn all() -> Vec<(&'static str, EquationSystem)> {
    vec![
        ("oscillator", oscillator()),
        ("newton", newton()),
        ("zoo", zoo()),
        ("empty", empty_model()),
    ]
}
