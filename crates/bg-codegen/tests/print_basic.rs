//! The equation printer on hand-built systems.

use bg_codegen::expr::{Arena, Sym, TableData, F1, F2};
use bg_codegen::print::{equations_latex, equations_text};
use bg_codegen::system::*;
use bg_lang::ir::{NodeId, Span};
use bg_testkit::equations::{self, named, state};

fn param(name: &str, value: f64, unit: &str, derived: bool) -> ParamInfo {
    equations::param(name, value, unit, None, derived)
}

fn oscillator() -> EquationSystem {
    let mut a = Arena::new();
    let p = a.sym(Sym::State(0));
    let q = a.sym(Sym::State(1));
    let m = a.sym(Sym::Param(0));
    let k = a.sym(Sym::Param(1));
    let c = a.sym(Sym::Param(2));
    let x0 = a.sym(Sym::Param(3));
    let v = a.div(p, m);
    let fs = a.mul(k, q);
    let th = a.f1(F1::Tanh, v);
    let fr = a.mul(c, th);
    let s = a.add(fs, fr);
    let dp = a.neg(s);
    let two = a.num(2.0);
    let init_q = a.mul(two, x0);
    let zero = a.num(0.0);
    let power = a.mul(fs, v);
    let mut sys = equations::system(
        "osc",
        a,
        vec![
            state("mass.p", StateKind::Momentum(NodeId(1)), zero),
            state("spring.q", StateKind::Displacement(NodeId(2)), init_q),
        ],
        vec![
            param("m", 2.0, "kg", false),
            param("k", 4.0, "N/m", false),
            param("c", 0.5, "N", false),
            param("x0", 0.25, "m", false),
            param("w", std::f64::consts::SQRT_2, "rad/s", true),
        ],
        vec![dp, v],
    );
    sys.named = vec![
        named("f[j -> mass]", v),
        named("e[j -> spring]", fs),
        named("f[j -> spring]", v),
    ]
    .into();
    sys.outputs = vec![named("power", power)];
    sys
}

#[test]
fn text_of_oscillator() {
    let want = "\
model osc

STATES
  [0] mass.p(0) = 0
  [1] spring.q(0) = 2 * x0

PARAMETERS
  m = 2 kg
  k = 4 N/m
  c = 0.5 N
  x0 = 0.25 m
  w = 1.4142135623730951 rad/s  (derived)

ASSIGNMENTS
  f[j -> mass] = mass.p / m
  e[j -> spring] = k * spring.q

DERIVATIVES
  d/dt mass.p = -(e[j -> spring] + c * tanh(f[j -> mass]))
  d/dt spring.q = f[j -> mass]

OUTPUTS
  power = f[j -> mass] * e[j -> spring]
";
    let sys = oscillator();
    assert_eq!(equations_text(&sys), want);
    assert_eq!(equations_text(&sys), equations_text(&sys.clone()));
}

#[test]
fn latex_of_oscillator() {
    let want = r"% equations of model osc
% parameter m = 2 kg
% parameter k = 4 N/m
% parameter c = 0.5 N
% parameter x0 = 0.25 m
% parameter w = 1.4142135623730951 rad/s (derived)
\begin{align*}
  p_{\mathrm{mass}}(0) &= 0 \\
  q_{\mathrm{spring}}(0) &= 2 \cdot \mathrm{x0} \\
  \mathrm{f[j\ \to{}\ mass]} &= \frac{p_{\mathrm{mass}}}{\mathrm{m}} \\
  \mathrm{e[j\ \to{}\ spring]} &= \mathrm{k} \cdot q_{\mathrm{spring}} \\
  \dot{p}_{\mathrm{mass}} &= -\left(\mathrm{e[j\ \to{}\ spring]} + \mathrm{c} \cdot \tanh\left(\mathrm{f[j\ \to{}\ mass]}\right)\right) \\
  \dot{q}_{\mathrm{spring}} &= \mathrm{f[j\ \to{}\ mass]} \\
  \mathrm{power} &= \mathrm{f[j\ \to{}\ mass]} \cdot \mathrm{e[j\ \to{}\ spring]}
\end{align*}
";
    assert_eq!(equations_latex(&oscillator()), want);
}

/// A Newton block, a select, a table, a shared unnamed node and a
/// derivative-causality report.
fn loop_system() -> EquationSystem {
    let mut a = Arena::new();
    a.tables.push(TableData {
        name: "valve.curve".into(),
        xs: vec![0.0, 1.0],
        ys: vec![0.0, 1.0],
    });
    let x = a.sym(Sym::State(0));
    let y = a.sym(Sym::State(1));
    let t = a.sym(Sym::Time);
    let r0 = a.sym(Sym::Param(0));
    let t_on = a.sym(Sym::Param(1));
    let z = a.sym(Sym::Unknown(3));
    let three = a.num(3.0);
    let z3 = a.f2(F2::Pow, z, three);
    let xy = a.add(x, y);
    let s = a.add(z3, z);
    let res = a.sub(s, xy);
    let dres = a.diff(res, Sym::Unknown(3));
    let guess = a.num(0.0);
    let on = a.f2(F2::Lt, t_on, t);
    let u = a.table(0, xy);
    let half = a.num(0.5);
    let sq = a.f2(F2::Pow, xy, half);
    let src = a.select(on, u, sq);
    let rz = a.mul(r0, z);
    let d0 = a.sub(src, rz);
    let m1 = a.num(-1.5);
    let d1a = a.mul(m1, y);
    let d1 = a.sub(d1a, xy);
    let mut sys = equations::system(
        "osc",
        a,
        vec![
            state("tank.x", StateKind::Signal(bg_lang::ir::SignalId(0)), guess),
            state("tank.y", StateKind::Signal(bg_lang::ir::SignalId(1)), guess),
        ],
        vec![param("R0", 1e-6, "", false), param("t_on", 2.5, "s", false)],
        vec![d0, d1],
    );
    sys.name = "loop".into();
    sys.newton = vec![NewtonBlock {
        unknown: 3,
        residual: res,
        dresidual: dres,
        guess,
        name: "effort of bond a -> b (algebraic loop)".into(),
        span: Span::default(),
    }];
    sys.derivative = Some(DerivativeInfo {
        elements: vec![NodeId(4)],
        element_names: vec![],
        coupled_states: vec!["tank.x".into()],
        matrix: vec![r0],
        rhs: vec![d1a],
        symbolic: true,
    });
    sys
}

#[test]
fn text_of_loop() {
    let want = "\
model loop

STATES
  [0] tank.x(0) = 0
  [1] tank.y(0) = 0

PARAMETERS
  R0 = 1e-6
  t_on = 2.5 s

DERIVATIVE CAUSALITY
  elements in derivative causality: node #4
  coupled states: tank.x
  M * d/dt [tank.x] = b, solved symbolically, with
    M[0,0] = R0
    b[0] = -1.5 * tank.y

ALGEBRAIC LOOPS (solved by Newton's method at each evaluation)
  z0: effort of bond a -> b (algebraic loop)

ASSIGNMENTS
  t1 = tank.x + tank.y
  solve for z0 (effort of bond a -> b (algebraic loop)): 0 = z0 + z0^3 - t1

DERIVATIVES
  d/dt tank.x = (if t_on < t then valve.curve(t1) else sqrt(t1)) - R0 * z0
  d/dt tank.y = -1.5 * tank.y - t1
";
    assert_eq!(equations_text(&loop_system()), want);
}

#[test]
fn latex_of_loop() {
    let want = r"% equations of model loop
% parameter R0 = 1e-6
% parameter t_on = 2.5 s
% z_0: effort of bond a -> b (algebraic loop)
\begin{align*}
  x_{\mathrm{tank.x}}(0) &= 0 \\
  x_{\mathrm{tank.y}}(0) &= 0 \\
  M_{0,0} &= \mathrm{R0} \\
  b_{0} &= -1.5 \cdot x_{\mathrm{tank.y}} \\
  t_{1} &= x_{\mathrm{tank.x}} + x_{\mathrm{tank.y}} \\
  0 &= z_{0} + z_{0}^{3} - t_{1} && \text{solve for } z_{0} \\
  \dot{x}_{\mathrm{tank.x}} &= \begin{cases} \mathrm{valve.curve}\left(t_{1}\right) & \text{if } \mathrm{t\_on} < t \\ \sqrt{t_{1}} & \text{otherwise} \end{cases} - \mathrm{R0} \cdot z_{0} \\
  \dot{x}_{\mathrm{tank.y}} &= -1.5 \cdot x_{\mathrm{tank.y}} - t_{1}
\end{align*}
";
    assert_eq!(equations_latex(&loop_system()), want);
}

/// Precedence and minimal parentheses, one expression at a time.
#[test]
fn precedence_and_parentheses() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let y = a.sym(Sym::State(1));
    let k = a.sym(Sym::Param(0));
    let two = a.num(2.0);
    let m2 = a.num(-2.0);
    let mut exprs = Vec::new();
    let xy = a.add(x, y);
    let e = a.sub(x, xy); // x - (x + y)
    exprs.push(e);
    let e = a.mul(xy, k); // k * (x + y)
    exprs.push(e);
    let m = a.mul(m2, y);
    let e = a.add(x, m); // x + (-2 y) -> x - 2 * y
    exprs.push(e);
    let e = a.sub(x, m); // x - (-2 y) -> x + 2 * y
    exprs.push(e);
    let e = a.neg(m); // -(-2 y)
    exprs.push(e);
    let d = a.div(x, y);
    let e = a.div(d, xy); // x / y / (x + y)
    exprs.push(e);
    let p = a.f2(F2::Pow, xy, two);
    let e = a.f2(F2::Pow, p, m2); // ((x + y)^2)^(-2)
    exprs.push(e);
    let lt = a.f2(F2::Lt, x, y);
    let le = a.f2(F2::Le, y, k);
    let and = a.f2(F2::And, lt, le);
    let not = a.f1(F1::Not, and);
    let e = a.select(not, x, y);
    exprs.push(e);
    let mx = a.f2(F2::Max, x, k);
    let e = a.f1(F1::Abs, mx);
    exprs.push(e);
    let small = a.num(1.25e-9);
    let e = a.mul(small, x);
    exprs.push(e);
    let ky = a.mul(k, y);
    let s = a.sub(m, ky);
    let e = a.add(x, s); // x + (-2 y - k y) -> x - 2 * y - k * y
    exprs.push(e);
    let e = a.sub(x, s); // x - (-2 y - k y): parentheses kept
    exprs.push(e);
    let zero = a.num(0.0);
    let sys = equations::system(
        "osc",
        a,
        vec![
            state("x", StateKind::Signal(bg_lang::ir::SignalId(0)), zero),
            state("y", StateKind::Signal(bg_lang::ir::SignalId(1)), zero),
        ],
        vec![param("k", 1.0, "", false)],
        vec![],
    );
    // one system per expression, so no subexpression is shared
    let outputs: Vec<String> = exprs
        .iter()
        .map(|&e| {
            let mut s = sys.clone();
            s.outputs = vec![named("o", e)];
            let text = equations_text(&s);
            let line = text
                .split("OUTPUTS\n")
                .nth(1)
                .unwrap()
                .lines()
                .next()
                .unwrap();
            line.trim_start_matches("  o = ").to_string()
        })
        .collect();
    assert_eq!(
        outputs,
        vec![
            "x - (x + y)",
            "k * (x + y)",
            "x - 2 * y",
            "x + 2 * y",
            "-(-2 * y)",
            "x / y / (x + y)",
            "((x + y)^2)^(-2)",
            "if not (x < y and y <= k) then x else y",
            "abs(max(x, k))",
            "1.25e-9 * x",
            "x - 2 * y - k * y",
            "x - (-2 * y - k * y)",
        ]
    );
}

#[test]
fn deep_expressions_are_split() {
    let mut a = Arena::new();
    let x = a.sym(Sym::State(0));
    let mut acc = x;
    for i in 0..200 {
        let c = a.num(i as f64 + 1.0);
        let s = a.f1(F1::Sin, acc);
        acc = a.mul(c, s);
    }
    let zero = a.num(0.0);
    let sys = equations::system(
        "osc",
        a,
        vec![state(
            "x",
            StateKind::Signal(bg_lang::ir::SignalId(0)),
            zero,
        )],
        vec![],
        vec![acc],
    );
    let text = equations_text(&sys);
    assert!(text.contains("  t1 = "), "{text}");
    assert!(text.lines().all(|l| l.len() < 2000));
}
