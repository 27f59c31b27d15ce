//! The direct evaluator on hand-built equation systems.

use bg_codegen::eval::{compile, compile_with, with_params, Compiled, Options};
use bg_codegen::expr::{Arena, ExprId, Node, Sym, TableData, F1, F2};
use bg_codegen::system::*;
use bg_lang::ir::{SignalId, Span};
use bg_runtime::{Model, RhsError};
use bg_testkit::equations::{self, jacobian, named};

fn state(name: &str, init: ExprId) -> StateInfo {
    equations::state(name, StateKind::Signal(SignalId(0)), init)
}

fn param(name: &str, value: f64) -> ParamInfo {
    equations::param(name, value, "", None, false)
}

fn oscillator() -> EquationSystem {
    let mut a = Arena::new();
    let y0 = a.sym(Sym::State(0));
    let y1 = a.sym(Sym::State(1));
    let k = a.sym(Sym::Param(0));
    let x0 = a.sym(Sym::Param(1));
    let ky = a.mul(k, y0);
    let d1 = a.neg(ky);
    let derivs = vec![y1, d1];
    let jac = jacobian(&mut a, &derivs, 2);
    let two = a.num(2.0);
    let init0 = a.mul(two, x0);
    let zero = a.num(0.0);
    let half_k = a.div(k, two);
    let y0sq = a.mul(y0, y0);
    let y1sq = a.mul(y1, y1);
    let pe = a.mul(half_k, y0sq);
    let half = a.num(0.5);
    let ke = a.mul(half, y1sq);
    let stored = a.add(pe, ke);
    let mut sys = equations::system(
        "test",
        a,
        vec![state("osc.x", init0), state("osc.v", zero)],
        vec![param("k", 4.0), param("x0", 0.25)],
        derivs,
    );
    sys.outputs = vec![named("force", d1)];
    sys.jacobian = Some(jac);
    sys.energy = Some(EnergyExprs {
        stored,
        supplied: zero,
        dissipated: zero,
        complete: true,
    });
    sys
}

#[test]
fn oscillator_rhs_jacobian_outputs_energy() {
    let sys = oscillator();
    let m = compile(&sys);
    assert_eq!(m.name(), "test");
    assert_eq!(m.n_states(), 2);
    assert_eq!(m.state_names(), vec!["osc.x", "osc.v"]);
    let mut y = [0.0; 2];
    m.initial_state(&mut y);
    assert_eq!(y, [0.5, 0.0]);

    let mut dy = [0.0; 2];
    m.rhs(0.0, &[0.3, -1.5], &mut dy).unwrap();
    assert_eq!(dy, [-1.5, -4.0 * 0.3]);

    let mut jac = [f64::NAN; 4];
    assert!(m.jacobian(0.0, &[0.3, -1.5], &mut jac).unwrap());
    assert_eq!(jac, [0.0, 1.0, -4.0, 0.0]);

    assert_eq!(m.output_names(), vec!["force"]);
    let mut out = [0.0];
    m.outputs(0.0, &[0.3, -1.5], &mut out).unwrap();
    assert_eq!(out, [-1.2]);

    let e = m.energy(0.0, &[0.3, -1.5]).unwrap();
    assert_eq!(e.stored, 2.0 * 0.09 + 0.5 * 2.25);
    assert_eq!(e.supplied, 0.0);
    assert_eq!(e.dissipated, 0.0);
    assert!(m.discontinuities().is_empty());
}

/// Compiled without the energy bookkeeping (as `bgc run` does unless
/// `--energy`): no energy, and the same right-hand side, Jacobian and
/// outputs as with it, to the bit.
#[test]
fn energy_is_compiled_on_request_only() {
    let sys = oscillator();
    let with = compile(&sys);
    let without = compile_with(&sys, &sys.param_values(), Options { energy: false });
    assert!(without.energy(0.0, &[0.3, -1.5]).is_none());
    assert!(with.energy(0.0, &[0.3, -1.5]).is_some());
    assert!(without.stats().registers < with.stats().registers);
    assert_eq!(without.stats().energy, 0);
    let y = [0.3, -1.5];
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    with.rhs(0.0, &y, &mut a).unwrap();
    without.rhs(0.0, &y, &mut b).unwrap();
    assert_eq!(a, b);
    let (mut ja, mut jb) = ([0.0; 4], [0.0; 4]);
    with.jacobian(0.0, &y, &mut ja).unwrap();
    without.jacobian(0.0, &y, &mut jb).unwrap();
    assert_eq!(ja, jb);
    let (mut oa, mut ob) = ([0.0], [0.0]);
    with.outputs(0.0, &y, &mut oa).unwrap();
    without.outputs(0.0, &y, &mut ob).unwrap();
    assert_eq!(oa, ob);
}

#[test]
fn no_jacobian_means_finite_differences() {
    let mut sys = oscillator();
    sys.jacobian = None;
    let m = compile(&sys);
    let mut jac = [0.0; 4];
    assert!(!m.jacobian(0.0, &[1.0, 1.0], &mut jac).unwrap());
}

#[test]
fn param_hoisting_honours_with_params_and_set_param() {
    let mut sys = oscillator();
    sys.params.push(ParamInfo {
        derived: true,
        ..param("w", 2.0)
    });
    let m = with_params(&sys, &[9.0, 1.0]);
    let mut dy = [0.0; 2];
    m.rhs(0.0, &[1.0, 0.0], &mut dy).unwrap();
    assert_eq!(dy, [0.0, -9.0]);
    let mut y = [0.0; 2];
    m.initial_state(&mut y);
    assert_eq!(y, [2.0, 0.0]);
    let mut jac = [0.0; 4];
    m.jacobian(0.0, &[1.0, 0.0], &mut jac).unwrap();
    assert_eq!(jac, [0.0, 1.0, -9.0, 0.0]);

    let mut m: Compiled = m;
    m.set_param("k", 16.0).unwrap();
    m.rhs(0.0, &[1.0, 0.0], &mut dy).unwrap();
    assert_eq!(dy, [0.0, -16.0]);
    assert_eq!(m.params()[0], 16.0);
    assert!(m
        .set_param("nope", 1.0)
        .unwrap_err()
        .contains("unknown parameter"));
    assert!(m.set_param("w", 1.0).unwrap_err().contains("derived"));
    m.set_params(&[1.0, 3.0]);
    m.initial_state(&mut y);
    assert_eq!(y, [6.0, 0.0]);
    // constants are hoisted: nothing but the negated product runs per call
    assert_eq!(m.stats().rhs, 1);
}

/// `0 = z^3 + z - x`, `dx/dt = -z`, output z.
fn cubic_newton(
    residual_override: Option<fn(&mut Arena, ExprId, ExprId) -> ExprId>,
) -> EquationSystem {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let z = a.sym(Sym::Unknown(7));
    let r = match residual_override {
        Some(f) => f(&mut a, z, x),
        None => {
            let three = a.num(3.0);
            let z3 = a.f2(F2::Pow, z, three);
            let s = a.add(z3, z);
            a.sub(s, x)
        }
    };
    let dr = a.diff(r, Sym::Unknown(7));
    let guess = a.num(0.0);
    let d = a.neg(z);
    let derivs = vec![d];
    let mut jac = Vec::new();
    // dz/dx = -(dR/dx)/(dR/dz); df/dx = -dz/dx
    let drx = a.diff(r, Sym::State(0));
    let q = a.div(drx, dr);
    jac.push((0, 0, q));
    let mut sys = equations::system("test", a, vec![state("x", guess)], vec![], derivs);
    sys.newton = vec![NewtonBlock {
        unknown: 7,
        residual: r,
        dresidual: dr,
        guess,
        name: "effort of bond a -> b (algebraic loop)".into(),
        span: Span::default(),
    }];
    sys.outputs = vec![named("z", z)];
    sys.jacobian = Some(jac);
    sys
}

#[test]
fn newton_block_solves_cubic() {
    let sys = cubic_newton(None);
    let m = compile(&sys);
    let mut dy = [0.0];
    for (x, root) in [
        (2.0, 1.0),
        (10.0, 2.0),
        (30.0, 3.0),
        (-10.0, -2.0),
        (0.0, 0.0),
    ] {
        m.rhs(0.0, &[x], &mut dy).unwrap();
        assert!(
            (dy[0] + root).abs() < 1e-14,
            "x = {x}: {} vs {root}",
            -dy[0]
        );
    }
    // hand-solved: z^3 + z = 3 at z = 1.2134116627622296...
    let mut out = [0.0];
    m.outputs(0.0, &[3.0], &mut out).unwrap();
    assert!((out[0] - 1.213_411_662_762_229_6).abs() < 1e-14);
    // Jacobian: dz/dx = 1/(3 z^2 + 1), f = -z
    let mut jac = [0.0];
    m.jacobian(0.0, &[10.0], &mut jac).unwrap();
    assert!((jac[0] + 1.0 / 13.0).abs() < 1e-15);
}

#[test]
fn newton_failure_is_recoverable() {
    // z^2 + 1 + x^2 = 0 has no real root
    let sys = cubic_newton(Some(|a, z, x| {
        let z2 = a.mul(z, z);
        let x2 = a.mul(x, x);
        let one = a.num(1.0);
        let s = a.add(z2, one);
        a.add(s, x2)
    }));
    let m = compile(&sys);
    let mut dy = [0.0];
    match m.rhs(1.5, &[0.5], &mut dy) {
        Err(RhsError::Recoverable(msg)) => {
            assert!(
                msg.starts_with("Newton iteration for effort of bond a -> b (algebraic loop) did not converge at t = 1.5: |R| = "),
                "{msg}"
            );
            // the last iterate, its residual and slope, as R(z) = z² + 1 + x²
            // and dR/dz = 2z give them at x = 0.5
            let num = |key: &str| -> f64 {
                let rest =
                    &msg[msg.find(key).unwrap_or_else(|| panic!("{key} in {msg}")) + key.len()..];
                rest.split([',', ' ']).next().unwrap().parse().unwrap()
            };
            let (r, z, dr) = (num("|R| = "), num("at z = "), num("dR/dz = "));
            assert!((r - (z * z + 1.25)).abs() <= 1e-12 * r, "{msg}");
            assert!((dr - 2.0 * z).abs() <= 1e-12 * (1.0 + dr.abs()), "{msg}");
        }
        other => panic!("expected a recoverable error, got {other:?}"),
    }
    assert!(m.energy(0.0, &[0.5]).is_none());
}

#[test]
fn select_is_eager_but_nan_does_not_leak() {
    let mut a = Arena::new();
    let y = a.sym(Sym::State(0));
    let t = a.sym(Sym::Time);
    let t_on = a.sym(Sym::Param(0));
    let c = a.f2(F2::Lt, t, t_on);
    let ten = a.num(10.0);
    let ym = a.sub(y, ten);
    let ln = a.f1(F1::Ln, ym); // NaN for y < 10
    let d = a.select(c, y, ln);
    let two = a.num(2.0);
    let t2 = a.mul(two, t_on);
    let mut sys = equations::system(
        "test",
        a,
        vec![state("y", ten)],
        vec![param("t_on", 1.0)],
        vec![d],
    );
    sys.discontinuities = vec![t2, t_on, t_on];
    let m = compile(&sys);
    let mut dy = [0.0];
    m.rhs(0.5, &[1.0], &mut dy).unwrap();
    assert_eq!(dy[0], 1.0);
    m.rhs(1.5, &[1.0], &mut dy).unwrap();
    assert!(dy[0].is_nan());
    m.rhs(1.5, &[10.0 + std::f64::consts::E], &mut dy).unwrap();
    assert!((dy[0] - 1.0).abs() < 1e-15);
    assert_eq!(m.discontinuities(), vec![1.0, 2.0]);
}

#[test]
fn table_interpolation_and_slope() {
    let mut a = Arena::new();
    a.tables.push(TableData {
        name: "curve".into(),
        xs: vec![0.0, 1.0, 3.0],
        ys: vec![0.0, 2.0, 3.0],
    });
    let y = a.sym(Sym::State(0));
    let tab = a.table(0, y);
    let derivs = vec![tab];
    let jac = jacobian(&mut a, &derivs, 1);
    assert!(matches!(a.node(jac[0].2), Node::TableSlope(0, _)));
    let zero = a.num(0.0);
    let mut sys = equations::system("test", a, vec![state("y", zero)], vec![], derivs);
    sys.jacobian = Some(jac);
    let m = compile(&sys);
    let mut dy = [0.0];
    let mut j = [0.0];
    for (x, v, s) in [
        (-1.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (0.5, 1.0, 2.0),
        (1.0, 2.0, 0.5),
        (2.0, 2.5, 0.5),
        (3.0, 3.0, 0.0),
        (7.0, 3.0, 0.0),
    ] {
        m.rhs(0.0, &[x], &mut dy).unwrap();
        m.jacobian(0.0, &[x], &mut j).unwrap();
        assert_eq!((dy[0], j[0]), (v, s), "at x = {x}");
    }
}

// ---------------------------------------------------------------------------
// randomized agreement with the reference semantics

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const F1S: [F1; 12] = [
    F1::Neg,
    F1::Abs,
    F1::Sign,
    F1::Tanh,
    F1::Sqrt,
    F1::Exp,
    F1::Ln,
    F1::Sin,
    F1::Cos,
    F1::Tan,
    F1::Atan,
    F1::Not,
];
const F2S: [F2; 14] = [
    F2::Add,
    F2::Sub,
    F2::Mul,
    F2::Div,
    F2::Pow,
    F2::Min,
    F2::Max,
    F2::Atan2,
    F2::Lt,
    F2::Le,
    F2::Eq,
    F2::Ne,
    F2::And,
    F2::Or,
];

/// A random system over `n` states and 3 params with about `size` nodes.
fn random_system(rng: &mut Rng, n: usize, size: usize) -> EquationSystem {
    let mut a = Arena::new();
    a.tables.push(TableData {
        name: "t".into(),
        xs: vec![-1.0, 0.0, 0.5, 2.0],
        ys: vec![1.0, -1.0, 0.25, 4.0],
    });
    let mut pool: Vec<ExprId> = Vec::new();
    for i in 0..n {
        pool.push(a.sym(Sym::State(i as u32)));
    }
    for i in 0..3 {
        pool.push(a.sym(Sym::Param(i)));
    }
    pool.push(a.sym(Sym::Time));
    for c in [0.5, 2.0, 3.0, -1.0, 1.5, 7.0] {
        pool.push(a.num(c));
    }
    while a.len() < size {
        // prefer recent nodes so the DAG gets deep
        let pick = |rng: &mut Rng, pool: &[ExprId]| {
            if rng.below(3) == 0 {
                pool[rng.below(pool.len())]
            } else {
                pool[pool.len() - 1 - rng.below(pool.len().min(8))]
            }
        };
        let x = pick(rng, &pool);
        let y = pick(rng, &pool);
        let e = match rng.below(20) {
            0..=2 => a.f1(F1S[rng.below(F1S.len())], x),
            3..=5 => a.f2(F2S[rng.below(F2S.len())], x, y),
            6..=8 => a.add(x, y),
            9..=11 => a.mul(x, y),
            12 | 13 => a.sub(x, y),
            14 => {
                let c = pick(rng, &pool);
                a.select(c, x, y)
            }
            15 => a.table(0, x),
            16 => {
                let e = [2.0, 3.0, 0.5, -1.0, 4.0, -2.0, 1.7][rng.below(7)];
                let e = a.num(e);
                a.f2(F2::Pow, x, e)
            }
            17 => a.div(x, y),
            _ => {
                let m = a.mul(x, y);
                let z = pick(rng, &pool);
                a.add(m, z)
            }
        };
        pool.push(e);
    }
    let mut derivs = Vec::new();
    for _ in 0..n {
        derivs.push(pool[pool.len() - 1 - rng.below(pool.len().min(20))]);
    }
    let jac = jacobian(&mut a, &derivs, n);
    let zero = a.num(0.0);
    let states = (0..n).map(|i| state(&format!("x{i}"), zero)).collect();
    let params = (0..3)
        .map(|i| param(&format!("p{i}"), 0.3 + i as f64))
        .collect();
    let mut sys = equations::system("test", a, states, params, derivs.clone());
    sys.outputs = derivs.iter().rev().map(|&d| named("o", d)).collect();
    sys.jacobian = Some(jac);
    sys
}

fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-15 * a.abs().max(b.abs())
}

#[test]
fn random_dags_agree_with_arena_eval() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut checked = 0usize;
    for case in 0..200 {
        let n = 1 + rng.below(4);
        let size = 20 + rng.below(200);
        let sys = random_system(&mut rng, n, size);
        let params: Vec<f64> = (0..3).map(|_| rng.unit() * 4.0 - 1.0).collect();
        let m = with_params(&sys, &params);
        let jac = sys.jacobian.as_ref().unwrap();
        for _ in 0..5 {
            let y: Vec<f64> = (0..n).map(|_| rng.unit() * 6.0 - 3.0).collect();
            let t = rng.unit() * 3.0;
            let env = |s: Sym| match s {
                Sym::State(i) => y[i as usize],
                Sym::Param(i) => params[i as usize],
                Sym::Time => t,
                Sym::Unknown(_) => f64::NAN,
            };
            let mut dy = vec![0.0; n];
            m.rhs(t, &y, &mut dy).unwrap();
            for (i, &d) in sys.derivs.iter().enumerate() {
                let want = sys.arena.eval(d, &env);
                assert!(
                    same(dy[i], want),
                    "case {case}: dy[{i}] = {} vs {want}",
                    dy[i]
                );
                checked += 1;
            }
            let mut out = vec![0.0; n];
            m.outputs(t, &y, &mut out).unwrap();
            for (k, o) in sys.outputs.iter().enumerate() {
                assert!(
                    same(out[k], sys.arena.eval(o.expr, &env)),
                    "case {case}: output {k}"
                );
            }
            let mut jm = vec![f64::NAN; n * n];
            m.jacobian(t, &y, &mut jm).unwrap();
            let mut want = vec![0.0; n * n];
            for &(i, j, e) in jac {
                want[i * n + j] = sys.arena.eval(e, &env);
            }
            for k in 0..n * n {
                assert!(
                    same(jm[k], want[k]),
                    "case {case}: jac[{k}] = {} vs {}",
                    jm[k],
                    want[k]
                );
            }
        }
    }
    assert!(checked > 1000);
}

// ---------------------------------------------------------------------------
// informal timing (run with `cargo test --release -- --nocapture`)

/// A chain of `n` masses with linear springs and tanh friction, built as a
/// DAG, together with the same model written by hand in Rust.
fn chain(n: usize, nonlinear: bool) -> EquationSystem {
    let mut a = Arena::new();
    let k = a.sym(Sym::Param(0));
    let c = a.sym(Sym::Param(1));
    let v0 = a.sym(Sym::Param(2));
    let m = a.sym(Sym::Param(3));
    let t = a.sym(Sym::Time);
    let w = a.num(3.0);
    let wt = a.mul(w, t);
    let drive = a.f1(F1::Sin, wt);
    let x: Vec<ExprId> = (0..n).map(|i| a.sym(Sym::State(2 * i as u32))).collect();
    let p: Vec<ExprId> = (0..n)
        .map(|i| a.sym(Sym::State(2 * i as u32 + 1)))
        .collect();
    let vel: Vec<ExprId> = p.iter().map(|&pi| a.div(pi, m)).collect();
    let mut springs = Vec::new();
    for i in 0..n {
        let left = if i == 0 { drive } else { x[i - 1] };
        let dx = a.sub(left, x[i]);
        springs.push(a.mul(k, dx));
    }
    let mut derivs = Vec::new();
    for i in 0..n {
        derivs.push(vel[i]);
        let r = a.div(vel[i], v0);
        let th = if nonlinear { a.f1(F1::Tanh, r) } else { r };
        let fr = a.mul(c, th);
        let f_in = springs[i];
        let f_out = if i + 1 < n {
            springs[i + 1]
        } else {
            a.num(0.0)
        };
        let net = a.sub(f_in, f_out);
        derivs.push(a.sub(net, fr));
    }
    let jac = jacobian(&mut a, &derivs, 2 * n);
    let zero = a.num(0.0);
    let states = (0..2 * n).map(|i| state(&format!("s{i}"), zero)).collect();
    let params = vec![
        param("k", 3.0),
        param("c", 0.4),
        param("v0", 0.1),
        param("m", 1.5),
    ];
    let mut sys = equations::system("test", a, states, params, derivs);
    sys.jacobian = Some(jac);
    sys
}

fn chain_native(n: usize, nonlinear: bool, t: f64, y: &[f64], dy: &mut [f64]) {
    let (k, c, v0, m) = (3.0, 0.4, 0.1, 1.5);
    let drive = (3.0 * t).sin();
    let spring = |i: usize| {
        let left = if i == 0 { drive } else { y[2 * (i - 1)] };
        k * (left - y[2 * i])
    };
    for i in 0..n {
        let v = y[2 * i + 1] / m;
        dy[2 * i] = v;
        let f_out = if i + 1 < n { spring(i + 1) } else { 0.0 };
        let r = v / v0;
        let th = if nonlinear { r.tanh() } else { r };
        dy[2 * i + 1] = (spring(i) - f_out) - c * th;
    }
}

#[test]
fn timing_rhs_vs_arena_eval() {
    for nonlinear in [true, false] {
        use std::hint::black_box;
        use std::time::Instant;
        let n = 20;
        let sys = chain(n, nonlinear);
        let reach = sys.arena.topo(&sys.derivs).len();
        let m = compile(&sys);
        let y: Vec<f64> = (0..2 * n).map(|i| 0.1 * i as f64 - 0.7).collect();
        let mut dy = vec![0.0; 2 * n];
        let mut dn = vec![0.0; 2 * n];
        m.rhs(0.3, &y, &mut dy).unwrap();
        chain_native(n, nonlinear, 0.3, &y, &mut dn);
        for i in 0..2 * n {
            assert!((dy[i] - dn[i]).abs() <= 1e-15 * dn[i].abs().max(1.0), "{i}");
        }
        let iters = if cfg!(debug_assertions) {
            2_000
        } else {
            200_000
        };
        let time = |f: &mut dyn FnMut(f64)| {
            let start = Instant::now();
            for k in 0..iters {
                f(k as f64 * 1e-6);
            }
            start.elapsed().as_nanos() as f64 / iters as f64
        };
        let t_compiled = time(&mut |t| {
            m.rhs(black_box(t), black_box(&y), &mut dy).unwrap();
            black_box(&dy);
        });
        let t_native = time(&mut |t| {
            chain_native(n, nonlinear, black_box(t), black_box(&y), &mut dn);
            black_box(&dn);
        });
        let params = sys.param_values();
        let arena_iters = iters / 20;
        let start = Instant::now();
        for k in 0..arena_iters {
            let t = k as f64 * 1e-6;
            let env = |s: Sym| match s {
                Sym::State(i) => y[i as usize],
                Sym::Param(i) => params[i as usize],
                Sym::Time => t,
                Sym::Unknown(_) => f64::NAN,
            };
            for (i, &d) in sys.derivs.iter().enumerate() {
                dn[i] = sys.arena.eval(d, &env);
            }
            black_box(&dn);
        }
        let t_arena = start.elapsed().as_nanos() as f64 / arena_iters as f64;
        let st = m.stats();
        println!(
            "chain of {n} masses ({}): {reach} DAG nodes, {} rhs instructions ({} hoisted), {} registers",
            if nonlinear { "tanh friction" } else { "linear friction" },
            st.rhs, st.hoisted, st.registers
        );
        println!(
            "ns per rhs call: compiled {t_compiled:.1}, hand-written Rust {t_native:.1} (ratio {:.2}), Arena::eval {t_arena:.0} (ratio {:.0})",
            t_compiled / t_native,
            t_arena / t_compiled
        );
    }
}

/// Nested square roots, each used once: the evaluator fuses `√√a` into one
/// instruction, and a third root must read the second, not the first it
/// skipped (it read a register never written: NaN). `(x⁸)^(1/8) = x`, and
/// with the innermost node not a root: `√√√16 = 16^(1/8) = √2`.
#[test]
fn three_nested_square_roots_are_evaluated() {
    let mut a = Arena::new();
    let y = a.sym(Sym::State(0));
    let s1 = a.f1(F1::Sqrt, y);
    let s2 = a.f1(F1::Sqrt, s1);
    let s3 = a.f1(F1::Sqrt, s2);
    let one = a.num(1.0);
    let zero = a.num(0.0);
    let mut sys = equations::system("test", a, vec![state("x", one)], vec![], vec![zero]);
    sys.outputs = vec![named("root8", s3)];
    let m = compile(&sys);
    let mut out = [f64::NAN];
    m.outputs(0.0, &[16.0], &mut out).unwrap();
    assert!((out[0] - 2f64.sqrt()).abs() < 1e-15, "{}", out[0]);
    m.outputs(0.0, &[256.0], &mut out).unwrap();
    assert!((out[0] - 2.0).abs() < 1e-15, "{}", out[0]);
}

/// The orifice law `x / ⁴√(x² + c)` with its Jacobian: the square and the
/// inner root are used by the Jacobian too, but once each within the
/// right-hand side, which fuses them there (`x·x + c`, `√√`, the division:
/// three instructions, where it ran five). Values against the law and its
/// derivative written out: (x² + c)^(−1/4) − x²/2 · (x² + c)^(−5/4).
#[test]
fn right_hand_side_fuses_nodes_the_jacobian_shares() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let c = a.sym(Sym::Param(0));
    let two = a.num(2.0);
    let sq = a.f2(F2::Pow, x, two);
    let s = a.add(sq, c);
    let r1 = a.f1(F1::Sqrt, s);
    let r2 = a.f1(F1::Sqrt, r1);
    let f = a.div(x, r2);
    let jac = jacobian(&mut a, &[f], 1);
    let one = a.num(1.0);
    let mut sys = equations::system(
        "test",
        a,
        vec![state("x", one)],
        vec![param("c", 0.3)],
        vec![f],
    );
    sys.jacobian = Some(jac);
    let m = compile(&sys);
    assert_eq!(m.stats().rhs, 3, "{:?}", m.stats());
    for xv in [-2.0, -0.1, 0.0, 0.7, 5.0] {
        let mut dy = [f64::NAN];
        m.rhs(0.0, &[xv], &mut dy).unwrap();
        let s = xv * xv + 0.3;
        let want = xv / s.powf(0.25);
        assert!(
            (dy[0] - want).abs() <= 1e-15 * want.abs().max(1.0),
            "{xv}: {}",
            dy[0]
        );
        let mut j = [f64::NAN];
        assert!(m.jacobian(0.0, &[xv], &mut j).unwrap());
        let dwant = s.powf(-0.25) - xv * xv / 2.0 * s.powf(-1.25);
        assert!(
            (j[0] - dwant).abs() <= 1e-14 * dwant.abs().max(1.0),
            "{xv}: {}",
            j[0]
        );
    }
}
