//! Coupled nonlinear algebraic loops (several unknowns solved together by
//! Newton's method with a dense LU): the expected values are derived by hand
//! from the circuit laws, never taken from bgc's output.

use bg_runtime::{Method, Model, OutputTimes, SolverOptions};
use bg_testkit::wrappers::RhsOnly;

fn system_file(path: &str) -> bg_codegen::EquationSystem {
    bg_testkit::system_file(path)
}

fn system_str(text: &str) -> bg_codegen::EquationSystem {
    bg_testkit::system_str("net.bg", text)
}

/// A two-node resistor network: source E0 through r1 into node a, r2 from
/// a to b, r4 from a to ground, r3 from b to ground. With every conductance
/// law written `f = c g(e)` and the node efforts not imposed by anything,
/// the two node efforts are the unknowns of one algebraic loop.
fn network(law: &str, c1: &str) -> String {
    format!(
        "param E0 = 5
param c1 = {c1}
param c = 1
Se src = E0
0 na, nb
1 j1, j2
R r1 {{ f = c1 * {law} }}
R r2 {{ f = c * {law} }}
R r3 {{ f = c * {law} }}
R r4 {{ f = c * {law} }}
src -> j1 -> na
j1 -> r1
na -> j2 -> nb
j2 -> r2
na -> r4
nb -> r3
output e_a = e(na)
output e_b = e(nb)
output f_1 = f(r1)
"
    )
}

fn outputs(sys: &bg_codegen::EquationSystem) -> Vec<f64> {
    let m = bg_codegen::eval::compile(sys);
    let mut out = vec![0.0; sys.outputs.len()];
    m.outputs(0.0, &[], &mut out).unwrap();
    out
}

/// The linear network (all conductances 1, E0 = 5): node equations
/// (5 − a) = (a − b) + a and (a − b) = b give b = a / 2, 5 − a = 1.5 a, so
/// a = 2, b = 1, and the source current is 3. Linear loops are eliminated
/// symbolically (no Newton block at all).
#[test]
fn linear_two_node_network_has_the_closed_form_solution() {
    let sys = system_str(&network("e", "1"));
    assert!(sys.newton.is_empty() && sys.coupled.is_empty());
    let out = outputs(&sys);
    for (got, want) in out.iter().zip([2.0, 1.0, 3.0]) {
        assert!((got - want).abs() <= 1e-12 * want, "{out:?}");
    }
}

/// The same network with nonlinear conductances g(e) = e + e³, which make
/// the two node efforts one coupled block. The solution a = 2, b = 1 is
/// manufactured: node b needs c2 g(1) = c3 g(1) (c2 = c3 = 1), node a needs
/// c1 g(5 − 2) = c2 g(1) + c4 g(2), i.e. 30 c1 = 2 + 10, so c1 = 0.4; the
/// source current is c1 g(3) = 12. The laws are strictly increasing, so the
/// solution is unique.
#[test]
fn nonlinear_two_node_network_is_one_coupled_block() {
    let sys = system_str(&network("(e + e^3)", "0.4"));
    assert!(sys.newton.is_empty(), "{} scalar blocks", sys.newton.len());
    assert_eq!(sys.coupled.len(), 1);
    assert_eq!(sys.coupled[0].unknowns.len(), 2);
    assert_eq!(sys.coupled[0].jacobian.len(), 4);
    let out = outputs(&sys);
    for (got, want) in out.iter().zip([2.0, 1.0, 12.0]) {
        assert!((got - want).abs() <= 1e-12 * want, "{out:?}");
    }
    // the report names the block and its residuals
    let text = bg_codegen::print::equations_text(&sys);
    assert!(
        text.contains("z0..z1 (coupled, 2 unknowns solved together"),
        "{text}"
    );
    assert!(text.contains("solve for z0, z1 together:"), "{text}");
}

/// The cubic laws g(e) = e³ have zero slope at the guess z = 0, so ∂R/∂z
/// is singular there: the iteration takes its first Jacobian a little off
/// the guess and goes on. Node b: (a − b)³ = b³, so b = a / 2; node a:
/// c1 (5 − a)³ = (a/2)³ + a³, so 5 − a = a (1.125 / c1)^⅓.
#[test]
fn a_singular_jacobian_at_the_guess_is_stepped_off() {
    let sys = system_str(&network("e^3", "0.4"));
    assert_eq!(sys.coupled.len(), 1);
    let a = 5.0 / (1.0 + (1.125f64 / 0.4).cbrt());
    let out = outputs(&sys);
    for (got, want) in out.iter().zip([a, a / 2.0, 0.4 * (5.0 - a).powi(3)]) {
        assert!((got - want).abs() <= 1e-9 * want, "{out:?}");
    }
}

/// A coupled block without a solution (every conductance passes at least
/// c, g(e) = 1 + e², and c1 is too small for node a to balance) fails with
/// a recoverable error that names the loop and gives ‖R‖ and z.
#[test]
fn a_coupled_block_without_a_solution_fails_recoverably() {
    let sys = system_str(&network("(1 + e^2)", "0.01"));
    assert_eq!(sys.coupled.len(), 1);
    let m = bg_codegen::eval::compile(&sys);
    let mut out = vec![0.0; 3];
    let err = m.outputs(0.0, &[], &mut out).unwrap_err();
    let msg = format!("{err:?}");
    assert!(msg.contains("Recoverable"), "{msg}");
    assert!(msg.contains("coupled loop"), "{msg}");
    assert!(msg.contains("‖R‖ = "), "{msg}");
    assert!(msg.contains("at z = ["), "{msg}");
}

// ------------------------------------------------- the valve under load

struct Valve {
    p_s: f64,
    p_t: f64,
    w: f64,
    p_tr: f64,
    w_l: f64,
    x_l: f64,
    r_leak: f64,
    x_cmd: f64,
}

/// The values of models/characteristics/valve_load.bg and servo_valve.bg.
const VALVE: Valve = Valve {
    p_s: 21e6,
    p_t: 0.0,
    w: 0.02,
    p_tr: 1e5,
    w_l: 0.02,
    x_l: 0.25e-3,
    r_leak: 1e14,
    x_cmd: 0.25e-3,
};

impl Valve {
    /// C_d sqrt(2 / rho), with C_d = 0.61 and rho = 850 kg/m^3.
    fn k(&self) -> f64 {
        0.61 * (2.0f64 / 850.0).sqrt()
    }
    /// The regularised orifice law of servo_valve.bg: flow through area a.
    fn q(&self, dp: f64, a: f64) -> f64 {
        self.k() * a * dp / (dp * dp + self.p_tr * self.p_tr).powf(0.25)
    }
    /// Flow balances at A and B (into the node positive) for a spool at
    /// xv > 0 (lands P-A and B-T open, A-T and P-B closed), with the load
    /// orifice from A to B and the four leakage resistances.
    fn balances(&self, xv: f64, p_a: f64, p_b: f64) -> (f64, f64) {
        let a_open = self.w * xv;
        let q_l = self.q(p_a - p_b, self.w_l * self.x_l);
        let leak = |dp: f64| dp / self.r_leak;
        let at_a =
            self.q(self.p_s - p_a, a_open) + leak(self.p_s - p_a) - leak(p_a - self.p_t) - q_l;
        let at_b =
            q_l + leak(self.p_s - p_b) - self.q(p_b - self.p_t, a_open) - leak(p_b - self.p_t);
        (at_a, at_b)
    }
    /// The load pressure p_L = p_A − p_B at spool position xv. The bridge is
    /// symmetric under A ↔ B, p ↦ p_s − p (the same law on P-A and B-T,
    /// equal leakages; p_t = 0), so p_A + p_B = p_s, and then the
    /// balance at A reads q(p_s − p_A) − p_L / R_leak = q_L(p_L) with
    /// p_s − p_A = (p_s − p_L) / 2: one equation, decreasing in p_L on
    /// [0, p_s], solved by bisection.
    fn load_pressure(&self, xv: f64) -> f64 {
        let f = |pl: f64| {
            self.q((self.p_s - pl) / 2.0, self.w * xv)
                - pl / self.r_leak
                - self.q(pl, self.w_l * self.x_l)
        };
        let (mut lo, mut hi) = (0.0, self.p_s);
        assert!(f(lo) > 0.0 && f(hi) < 0.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

fn valve_model() -> bg_codegen::eval::Compiled {
    bg_codegen::eval::compile(&system_file("models/characteristics/valve_load.bg"))
}

/// After the spool step has settled, the port pressures solve the
/// hand-derived bridge equations; with equal open lands and load orifice,
/// and neglecting leakage and the regularisation, the turbulent law
/// K sqrt((p_s − p_L)/2) = K sqrt(p_L) gives p_L = p_s / 3.
#[test]
fn valve_under_load_settles_at_the_bridge_solution() {
    let sys = system_file("models/characteristics/valve_load.bg");
    assert_eq!(
        sys.coupled.len(),
        1,
        "the port pressures are one coupled block"
    );
    assert_eq!(sys.coupled[0].unknowns.len(), 2);
    assert!(sys.jacobian.is_some());
    let model = valve_model();
    let opts = SolverOptions::new(Method::Rodas, 0.0, 0.02)
        .tol(1e-10, 1e-9)
        .output(OutputTimes::Every(1e-3));
    let r = bg_runtime::simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    let names = model.output_names();
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let last = r.traj.outputs.last().unwrap();
    let (xv, p_a, p_b, p_l, q_l, pl_m) = (
        last[col("xv")],
        last[col("p_A")],
        last[col("p_B")],
        last[col("p_L")],
        last[col("Q_L")],
        last[col("pL_m")],
    );
    let v = &VALVE;
    // the spool has settled to within exp(-9.5) of its command
    assert!((xv - v.x_cmd).abs() < 1e-4 * v.x_cmd, "xv = {xv}");
    // both node balances hold at the computed pressures (flows ~ 4e-4 m^3/s)
    let (at_a, at_b) = v.balances(xv, p_a, p_b);
    assert!(
        at_a.abs() < 1e-14 && at_b.abs() < 1e-14,
        "{at_a:e} {at_b:e}"
    );
    // symmetry of the bridge
    assert!(
        (p_a + p_b - v.p_s).abs() < 1e-3,
        "p_A + p_B = {}",
        p_a + p_b
    );
    // the load pressure and flow from the reduced equation
    let want = v.load_pressure(xv);
    assert!((p_l - want).abs() < 1e-9 * want, "p_L = {p_l}, hand {want}");
    let q_want = v.q(want, v.w_l * v.x_l);
    assert!(
        (q_l - q_want).abs() < 1e-9 * q_want,
        "Q_L = {q_l}, hand {q_want}"
    );
    // the closed form of the ideal bridge
    assert!(
        (p_l - v.p_s / 3.0).abs() < 1e-3 * v.p_s / 3.0,
        "p_L = {p_l}"
    );
    // the transducer has caught up within its lag
    assert!((pl_m - p_l).abs() < 1e-3 * p_l, "pL_m = {pl_m}");
}

/// Column `j` of the Jacobian at `(t, y)` by central differences of the
/// right side with step `h`: `(f(y + h e_j) − f(y − h e_j)) / 2h`.
fn central_difference(model: &dyn Model, t: f64, y: &[f64], j: usize, h: f64) -> Vec<f64> {
    let n = y.len();
    let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
    yp[j] += h;
    ym[j] -= h;
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    model.rhs(t, &yp, &mut fp).unwrap();
    model.rhs(t, &ym, &mut fm).unwrap();
    (0..n).map(|i| (fp[i] - fm[i]) / (2.0 * h)).collect()
}

/// While the spool moves, the analytic Jacobian (implicit differentiation
/// through the coupled block: ∂R/∂z · dz/dx = −∂R/∂x) matches central
/// differences of the right side.
#[test]
fn valve_under_load_jacobian_matches_finite_differences() {
    let model = valve_model();
    let n = model.n_states();
    assert_eq!(n, 2);
    for (t, y) in [
        (2e-3, [0.8e-4, 1.0e6]),
        (3e-3, [1.7e-4, 4.0e6]),
        (5e-3, [0.05e-4, 2.0e6]),
    ] {
        let mut jac = vec![0.0; n * n];
        assert!(model.jacobian(t, &y, &mut jac).unwrap());
        for j in 0..n {
            let h = 1e-6 * y[j].abs().max(1e-9);
            let column = central_difference(&model, t, &y, j, h);
            for i in 0..n {
                let fd = column[i];
                let an = jac[i * n + j];
                let scale = an.abs().max(fd.abs()).max(1e-12);
                assert!(
                    (an - fd).abs() <= 1e-5 * scale,
                    "t = {t}, d f{i} / d x{j}: analytic {an:e}, differences {fd:e}"
                );
            }
        }
    }
}

/// The centred spool closes all four lands: the leakage alone decides the
/// port pressures, p_A = p_B = p_s / 2 by symmetry (no load flow).
#[test]
fn valve_under_load_centred_spool_gives_half_supply() {
    let model = valve_model();
    let mut out = vec![0.0; model.output_names().len()];
    model.outputs(0.0, &[0.0, 0.0], &mut out).unwrap();
    let names = model.output_names();
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    assert!((out[col("p_A")] - 10.5e6).abs() < 1e-6, "{out:?}");
    assert!((out[col("p_B")] - 10.5e6).abs() < 1e-6, "{out:?}");
    assert!(out[col("Q_L")].abs() < 1e-18, "{out:?}");
}

// ------------------------------------- scalar, coupled and scalar blocks

/// tests/models/coupled_network.bg: at x = 0 the manufactured solution
/// (see the model's comment) e(r7) = 5, e(na) = 2, e(nb) = 1, e(r6) = 1; at
/// x = 1 the first flow is 131, so e(r7) solves e + e^3 = 131 (bisection
/// here) and the rest follows from the network's balances, checked
/// directly.
#[test]
fn blocks_are_solved_in_dependency_order() {
    let sys = system_file("tests/models/coupled_network.bg");
    use bg_codegen::system::BlockRef;
    assert_eq!(
        sys.blocks(),
        vec![
            BlockRef::Scalar(0),
            BlockRef::Coupled(0),
            BlockRef::Scalar(1)
        ]
    );
    let model = bg_codegen::eval::compile(&sys);
    let mut out = vec![0.0; 4];
    model.outputs(0.0, &[0.0], &mut out).unwrap();
    for (got, want) in out.iter().zip([5.0, 2.0, 1.0, 1.0]) {
        assert!((got - want).abs() <= 1e-12 * want, "{out:?}");
    }
    model.outputs(0.0, &[1.0], &mut out).unwrap();
    let g = |e: f64| e + e * e * e;
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if g(m) < 131.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    let e7 = 0.5 * (lo + hi);
    let [o7, a, b, e6] = [out[0], out[1], out[2], out[3]];
    assert!((o7 - e7).abs() < 1e-12 * e7, "{out:?}");
    // node b: g(a - b) = g(b); node a: 0.4 g(e7 - a) = g(a - b) + g(a); r6: g(e6) = a
    assert!((g(a - b) - g(b)).abs() < 1e-12, "{out:?}");
    assert!((0.4 * g(e7 - a) - g(a - b) - g(a)).abs() < 1e-12, "{out:?}");
    assert!((g(e6) - a).abs() < 1e-12, "{out:?}");
}

/// The Jacobian through the three blocks matches central differences.
#[test]
fn jacobian_through_scalar_and_coupled_blocks_matches_finite_differences() {
    let model = bg_codegen::eval::compile(&system_file("tests/models/coupled_network.bg"));
    for x in [0.0, 0.5, -3.0, 40.0] {
        let mut jac = [0.0];
        assert!(model.jacobian(0.0, &[x], &mut jac).unwrap());
        let h = 1e-6 * x.abs().max(1.0);
        let (mut fp, mut fm) = ([0.0], [0.0]);
        model.rhs(0.0, &[x + h], &mut fp).unwrap();
        model.rhs(0.0, &[x - h], &mut fm).unwrap();
        let fd = (fp[0] - fm[0]) / (2.0 * h);
        assert!(
            (jac[0] - fd).abs() <= 1e-6 * fd.abs().max(1.0),
            "x = {x}: analytic {}, differences {fd}",
            jac[0]
        );
    }
}

// --------------------------------------- a block beyond the closed form

/// A ladder of `n` coupled node efforts with the manufactured solution
/// n, n − 1, …, 1 (see the models' comments), and the state
/// x' = (e(n_n) − x) / tau, x(0) = 0, which follows x = 1 − exp(−t). The
/// block is larger than the closed-form sensitivities cover (3), so there
/// is no analytic Jacobian (never a wrong one): `rodas` differentiates
/// numerically.
fn ladder_solves(path: &str, n: usize) {
    let sys = system_file(path);
    assert_eq!(sys.coupled.len(), 1);
    assert_eq!(sys.coupled[0].unknowns.len(), n);
    assert!(sys.jacobian.is_none());
    let model = bg_codegen::eval::compile(&sys);
    let mut jac = [0.0];
    assert!(!model.jacobian(0.0, &[0.0], &mut jac).unwrap());
    let mut out = vec![0.0; n];
    model.outputs(0.0, &[0.0], &mut out).unwrap();
    for (k, got) in out.iter().enumerate() {
        let want = (n - k) as f64;
        assert!((got - want).abs() <= 1e-12 * want, "{out:?}");
    }
    let opts = SolverOptions::new(Method::Rodas, 0.0, 1.0)
        .tol(1e-10, 1e-12)
        .output(OutputTimes::Every(0.25));
    let r = bg_runtime::simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    for (t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let want = 1.0 - (-t).exp();
        assert!((y[0] - want).abs() < 1e-7, "x({t}) = {}, want {want}", y[0]);
    }
}

/// tests/models/ladder4.bg: four coupled node efforts.
#[test]
fn a_block_of_four_has_no_analytic_jacobian_and_still_simulates() {
    ladder_solves("tests/models/ladder4.bg", 4);
}

/// tests/models/ladder10.bg: ten coupled node efforts, more than the
/// direct evaluator's Newton iteration keeps on the stack (8).
#[test]
fn a_block_of_ten_solves_on_the_heap_path() {
    ladder_solves("tests/models/ladder10.bg", 10);
}

// ------------------------- derivative causality beyond the closed form

/// The five-mass model's right side by hand (see tests/models/five_masses.bg):
/// states p1..p4 of the four driven masses (the junction's own inertia
/// follows from them), returning dp/dt and the junction's effort.
fn five_masses_by_hand(p: &[f64; 4]) -> ([f64; 4], f64) {
    let (m0, m, f, b) = (2.0, [1.0, 3.0, 0.5, 4.0], [1.0, -2.0, 0.5, 3.0], 2.0);
    let v: Vec<f64> = (0..4).map(|k| p[k] / m[k]).collect();
    let num: f64 = (0..4)
        .map(|k| (f[k] - (k + 1) as f64 * b * v[k]) / m[k])
        .sum();
    let den = 1.0 + m0 * m.iter().map(|mk| 1.0 / mk).sum::<f64>();
    let e = m0 * num / den;
    let mut dp = [0.0; 4];
    for k in 0..4 {
        dp[k] = f[k] - (k + 1) as f64 * b * v[k] - e;
    }
    (dp, e)
}

/// Derivative causality coupling four state derivatives (one inertia's
/// momentum is m0 times the sum of four velocities): no closed form, so
/// the derivatives are a coupled block solved at each evaluation. The
/// outputs (the junction's effort and all five velocities) follow a
/// hand-written integration of the hand-derived equations (classical RK4,
/// h = 1e-4 s).
#[test]
fn derivative_causality_coupling_four_derivatives_is_solved_as_a_block() {
    let sys = system_file("tests/models/five_masses.bg");
    let d = sys.derivative.as_ref().expect("derivative causality");
    assert_eq!(d.coupled_states.len(), 4, "{:?}", d.coupled_states);
    assert!(!d.symbolic);
    assert_eq!(sys.coupled.len(), 1);
    assert_eq!(sys.coupled[0].unknowns.len(), 4);
    let model = bg_codegen::eval::compile(&sys);
    let names = model.output_names();
    let col = |s: &str| names.iter().position(|x| x == s).unwrap();

    // at rest: e = m0 Σ F_k / m_k / (1 + m0 Σ 1 / m_k)
    let mut out = vec![0.0; names.len()];
    model
        .outputs(0.0, &vec![0.0; model.n_states()], &mut out)
        .unwrap();
    let (_, e0) = five_masses_by_hand(&[0.0; 4]);
    assert!((out[col("e_n")] - e0).abs() < 1e-12, "{out:?} vs {e0}");

    let opts = SolverOptions::new(Method::Rodas, 0.0, 3.0)
        .tol(1e-9, 1e-12)
        .output(OutputTimes::Every(0.5));
    let r = bg_runtime::simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    let h = 1e-4;
    let mut p = [0.0; 4];
    let mut t = 0.0;
    for (k, &tk) in r.traj.times.iter().enumerate() {
        while t < tk - h / 2.0 {
            let add = |p: &[f64; 4], d: &[f64; 4], s: f64| {
                let mut q = *p;
                for i in 0..4 {
                    q[i] += s * d[i];
                }
                q
            };
            let k1 = five_masses_by_hand(&p).0;
            let k2 = five_masses_by_hand(&add(&p, &k1, h / 2.0)).0;
            let k3 = five_masses_by_hand(&add(&p, &k2, h / 2.0)).0;
            let k4 = five_masses_by_hand(&add(&p, &k3, h)).0;
            for i in 0..4 {
                p[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            t += h;
        }
        let m = [1.0, 3.0, 0.5, 4.0];
        let v: Vec<f64> = (0..4).map(|i| p[i] / m[i]).collect();
        let (_, e) = five_masses_by_hand(&p);
        let o = &r.traj.outputs[k];
        let want = [
            ("e_n", e),
            ("v0", v.iter().sum()),
            ("v1", v[0]),
            ("v2", v[1]),
            ("v3", v[2]),
            ("v4", v[3]),
        ];
        for (name, w) in want {
            let got = o[col(name)];
            assert!((got - w).abs() < 1e-7, "{name}({tk}) = {got}, by hand {w}");
        }
    }
}

// ------------------ the structural pattern without an analytic Jacobian

/// A chain of `n` mass–spring–damper cells whose driving force comes from
/// tests/models/ladder4.bg's nonlinear ladder (a block of four, so no
/// analytic Jacobian), whose source in turn reads the first spring's
/// displacement: the derivatives read the ladder's unknowns, which read a
/// state.
fn chain_with_ladder(n: usize) -> String {
    let mut s = String::from(
        "param F0 = 1 [N]
param b = 0.5 [N*s/m]
param k = 1000 [N/m]
param cx = 100 [1/m]
param E0 = 5
param cg = 1
0 n1, n2, n3, n4
1 j01, j12, j23, j34
MSe src = E0 + cx * q(k0)
R r01 { f = 55 * (e + e^3) }
R r12 { f = 21 * (e + e^3) }
R r23 { f = 6 * (e + e^3) }
R r34 { f = 1 * (e + e^3) }
R g1 { f = cg * (e + e^3) }
R g2 { f = cg * (e + e^3) }
R g3 { f = cg * (e + e^3) }
R g4 { f = cg * (e + e^3) }
src -> j01 -> n1
j01 -> r01
n1 -> j12 -> n2
j12 -> r12
n2 -> j23 -> n3
j23 -> r23
n3 -> j34 -> n4
j34 -> r34
n1 -> g1
n2 -> g2
n3 -> g3
n4 -> g4
MSe F = F0 * e(n4)
",
    );
    for i in 0..n {
        let parent = if i == 0 {
            "F".to_string()
        } else {
            format!("n{}c", i - 1)
        };
        s.push_str(&format!(
            "1 v{i}\n0 n{i}c\nI m{i} = {} [kg]\nR b{i} = b\nC k{i} = 1 / k\n{parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i}c -> k{i}\n",
            1 + i % 7
        ));
    }
    s
}

/// The model above has no analytic Jacobian but its structural pattern:
/// a superset of the nonzeros of a (central-difference) Jacobian at states
/// along a run, and sparse, so RODAS differences it in a few column groups
/// and factors it banded, with the same result as dense differences.
#[test]
fn large_block_models_still_give_the_jacobians_structure() {
    let sys = system_str(&chain_with_ladder(40));
    assert!(sys.jacobian.is_none());
    assert_eq!(sys.coupled.len(), 1);
    let model = bg_codegen::eval::compile(&sys);
    let n = model.n_states();
    assert_eq!(n, 80);
    let pattern = model.jacobian_pattern().expect("a structural pattern");
    assert!(pattern.len() < 4 * n, "{} entries", pattern.len());
    let opts = SolverOptions::new(Method::Rodas, 0.0, 0.5)
        .tol(1e-8, 1e-11)
        .output(OutputTimes::Every(0.05));
    let r = bg_runtime::simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert!(
        r.stats.fd_groups > 0 && r.stats.fd_groups < n / 4,
        "{:?}",
        r.stats
    );
    assert!(
        matches!(
            r.stats.linear_solver,
            bg_runtime::LinearSolver::Banded { .. }
        ),
        "{:?}",
        r.stats.linear_solver
    );
    let mut seen = 0;
    for (&t, y) in r.traj.times.iter().zip(&r.traj.states) {
        let mut f0 = vec![0.0; n];
        model.rhs(t, y, &mut f0).unwrap();
        for j in 0..n {
            let h = 1e-6 * y[j].abs().max(1e-6);
            let column = central_difference(&model, t, y, j, h);
            for i in 0..n {
                let d = column[i];
                // beyond the differences' rounding (about eps |f| / h)
                if d.abs() > 1e-12 * f0[i].abs().max(1.0) / h {
                    assert!(
                        pattern.contains(&(i, j)),
                        "t = {t}: ∂f{i}/∂x{j} = {d:e} outside the pattern"
                    );
                    seen += 1;
                }
            }
        }
    }
    assert!(seen > 2 * n, "{seen} nonzeros seen");

    let d = bg_runtime::simulate(&RhsOnly(&model), &opts);
    assert!(d.error.is_none(), "{:?}", d.error);
    assert_eq!(d.stats.linear_solver, bg_runtime::LinearSolver::Dense);
    let (a, b) = (r.traj.states.last().unwrap(), d.traj.states.last().unwrap());
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for i in 0..n {
        assert!(
            (a[i] - b[i]).abs() <= 1e-6 * scale,
            "x{i}: {} vs {}",
            a[i],
            b[i]
        );
    }
}

/// The five masses' energy closes: the kinetic energy of all five (the
/// one in derivative causality included, through the block's solution)
/// changes by the sources' work less the dampers' (trapezoidal rule).
#[test]
fn five_masses_energy_balance_closes() {
    let model = bg_codegen::eval::compile(&system_file("tests/models/five_masses.bg"));
    let opts = SolverOptions::new(Method::Rodas, 0.0, 3.0)
        .tol(1e-10, 1e-13)
        .output(OutputTimes::Every(1e-3));
    let r = bg_runtime::simulate(&model, &opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    let e: Vec<bg_runtime::Energy> = r
        .traj
        .times
        .iter()
        .zip(&r.traj.states)
        .map(|(&t, y)| model.energy(t, y).expect("energy"))
        .collect();
    let (mut supplied, mut dissipated) = (0.0, 0.0);
    for k in 1..e.len() {
        let dt = r.traj.times[k] - r.traj.times[k - 1];
        supplied += 0.5 * dt * (e[k].supplied + e[k - 1].supplied);
        dissipated += 0.5 * dt * (e[k].dissipated + e[k - 1].dissipated);
    }
    let stored = e.last().unwrap().stored - e[0].stored;
    assert!(stored > 0.1, "stored {stored}");
    assert!(
        (stored - (supplied - dissipated)).abs() < 1e-5 * supplied,
        "ΔE {stored}, supplied {supplied}, dissipated {dissipated}"
    );
}
