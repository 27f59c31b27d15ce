//! Algebraic loops of square-root orifices, solved at the zero flow where an
//! orifice's slope is infinite, against closed forms: the loop's values at
//! t = 0 (the outputs) and over a run (a volume filled at the constant flow).

use bg_runtime::Model;

/// A network between a supply at `ps` and the tank, and the flow and
/// pressures its closed form gives.
struct Case {
    name: &'static str,
    text: &'static str,
    /// `(output, value)` from the closed form.
    expected: Vec<(&'static str, f64)>,
}

const PS: f64 = 1e7;
const C1: f64 = 1e-6;
const C2: f64 = 2e-6;
const C3: f64 = 0.5e-6;

/// Two orifices in series: c1 √Δp1 = c2 √Δp2, Δp1 + Δp2 = ps.
const SERIES: &str = "
param ps = 100e5 [Pa]
param p_ref = 1 [Pa]
param c1 = 1e-6 [m^3/s]
param c2 = 2e-6 [m^3/s]
Se supply = ps
1 line
R o1 { f = c1 * sign(e) * sqrt(abs(e) / p_ref) }
R o2 { f = c2 * sign(e) * sqrt(abs(e) / p_ref) }
supply -> line
line -> o1
line -> o2
state vol = 0 [m^3]
der(vol) = f(o1)
output q = f(o1)
output dp1 = e(o1)
output dp2 = e(o2)
";

/// One orifice in series with two in parallel: c1 √Δp1 = (c2 + c3) √Δp2.
const SERIES_PARALLEL: &str = "
param ps = 100e5 [Pa]
param p_ref = 1 [Pa]
param c1 = 1e-6 [m^3/s]
param c2 = 2e-6 [m^3/s]
param c3 = 0.5e-6 [m^3/s]
Se supply = ps
1 line
0 split
R o1 { f = c1 * sign(e) * sqrt(abs(e) / p_ref) }
R o2 { f = c2 * sign(e) * sqrt(abs(e) / p_ref) }
R o3 { f = c3 * sign(e) * sqrt(abs(e) / p_ref) }
supply -> line
line -> o1
line -> split
split -> o2
split -> o3
output q = f(o1)
output dp1 = e(o1)
output q2 = f(o2)
";

/// Two of the paper's regularised orifices `Q = K Δp / (Δp² + p_tr²)^¼`
/// in series, equal: each takes half the supply pressure.
const REGULARISED: &str = "
param ps = 100e5 [Pa]
param p_tr = 1e5 [Pa]
param p_ref = 1 [Pa]
param k = 1e-6 [m^3/s]
Se supply = ps
1 line
R o1 { f = k * (e / p_ref) / pow((e^2 + p_tr^2) / p_ref^2, 0.25) }
R o2 { f = k * (e / p_ref) / pow((e^2 + p_tr^2) / p_ref^2, 0.25) }
supply -> line
line -> o1
line -> o2
output q = f(o1)
output dp1 = e(o1)
";

fn series_flow(c1: f64, c2: f64) -> f64 {
    c1 * c2 * (PS / (c1 * c1 + c2 * c2)).sqrt()
}

#[test]
fn orifice_loops_at_zero_flow_match_closed_forms() {
    let half = PS / 2.0;
    let regularised_q = 1e-6 * half / (half * half + 1e10).powf(0.25);
    let c23 = C2 + C3;
    let cases = [
        Case {
            name: "series",
            text: SERIES,
            expected: vec![
                ("q", series_flow(C1, C2)),
                ("dp1", PS * C2 * C2 / (C1 * C1 + C2 * C2)),
                ("dp2", PS * C1 * C1 / (C1 * C1 + C2 * C2)),
            ],
        },
        Case {
            name: "series-parallel",
            text: SERIES_PARALLEL,
            expected: vec![
                ("q", series_flow(C1, c23)),
                ("dp1", PS * c23 * c23 / (C1 * C1 + c23 * c23)),
                ("q2", series_flow(C1, c23) * C2 / c23),
            ],
        },
        Case {
            name: "regularised",
            text: REGULARISED,
            expected: vec![("q", regularised_q), ("dp1", half)],
        },
    ];
    for case in cases {
        let model = bg_testkit::evaluator_str(&format!("{}.bg", case.name), case.text);
        let names = model.output_names();
        let mut y = vec![0.0; model.n_states()];
        model.initial_state(&mut y);
        let mut out = vec![0.0; names.len()];
        model
            .outputs(0.0, &y, &mut out)
            .unwrap_or_else(|e| panic!("{}: {e:?}", case.name));
        for (name, want) in case.expected {
            let i = names.iter().position(|n| n == name).expect(name);
            let got = out[i];
            assert!(
                (got - want).abs() <= 1e-9 * want.abs(),
                "{}: {name} = {got:e}, closed form {want:e}",
                case.name
            );
        }
    }
}

#[test]
fn series_orifices_fill_a_volume_at_the_closed_form_flow() {
    let model = bg_testkit::evaluator_str("series.bg", SERIES);
    let o = bg_runtime::SolverOptions::new(bg_runtime::Method::Rodas, 0.0, 0.01)
        .output(bg_runtime::OutputTimes::Every(0.005));
    let r = bg_runtime::simulate(&model, &o);
    assert!(r.error.is_none(), "{:?}", r.error);
    let vol = r.traj.states.to_vecs();
    let last = vol.last().expect("a sample")[0];
    let want = series_flow(C1, C2) * 0.01;
    assert!((last - want).abs() <= 1e-9 * want, "{last:e} vs {want:e}");
}

/// A flow source through an orifice: the orifice is asked for its pressure
/// drop, which its law gives in closed form, Δp = (q/c)² p_ref with the
/// sign of q: no Newton block is left.
#[test]
fn an_orifice_asked_for_its_pressure_drop_is_inverted_symbolically() {
    let text = "
param q0 = -2e-3 [m^3/s]
param p_ref = 1 [Pa]
param c = 1e-6 [m^3/s]
Sf pump = q0
R o { f = c * sign(e) * sqrt(abs(e) / p_ref) }
pump -> o
output dp = e(o)
";
    let sys = bg_testkit::system_str("inverted.bg", text);
    assert!(
        sys.newton.is_empty() && sys.coupled.is_empty(),
        "a Newton block is left"
    );
    let model = bg_codegen::eval::compile(&sys);
    let mut out = [0.0];
    model.outputs(0.0, &[], &mut out).expect("outputs");
    let want = -(2e-3f64 / 1e-6).powi(2);
    assert!(
        (out[0] - want).abs() <= 1e-12 * want.abs(),
        "{:e} vs {want:e}",
        out[0]
    );
}
