//! Derivation on hand-built causal graphs, checked against textbook equations.

use bg_causality::{CausalModel, LawDirection, StorageCausality};
use bg_codegen::expr::Sym;
use bg_lang::ir::*;

fn node(name: &str, kind: NodeKind, law: Law) -> (&str, NodeKind, Law) {
    (name, kind, law)
}

/// The model with these top-level nodes (names in `node_names`).
fn with_nodes(mut m: FlatModel, nodes: Vec<(&str, NodeKind, Law)>) -> FlatModel {
    for (name, kind, law) in nodes {
        let name = m.push_node_name("", name);
        m.nodes.push(Node {
            name,
            kind,
            domain: None,
            law,
            init: None,
            doc: None,
            span: Span::default(),
        });
    }
    m
}

fn bond(from: usize, to: usize) -> Bond {
    Bond {
        from: NodeId::from(from),
        to: NodeId::from(to),
        forced: None,
        domain: None,
        span: Span::default(),
    }
}

fn param(name: &str, v: f64) -> Param {
    Param {
        name: name.into(),
        value: v,
        dim: Dim::ONE,
        unit: String::new(),
        expr: None,
        doc: None,
        span: Span::default(),
    }
}

fn causal(
    model: &FlatModel,
    strokes: Vec<Stroke>,
    storage: Vec<Option<StorageCausality>>,
) -> CausalModel {
    let mut g = petgraph::graph::DiGraph::new();
    for i in 0..model.nodes.len() {
        g.add_node(NodeId::from(i));
    }
    for (i, b) in model.bonds.iter().enumerate() {
        g.add_edge(
            petgraph::graph::NodeIndex::new(b.from.idx()),
            petgraph::graph::NodeIndex::new(b.to.idx()),
            BondId::from(i),
        );
    }
    CausalModel {
        graph: g,
        strokes,
        storage,
        direction: vec![None::<LawDirection>; model.nodes.len()],
        loops: vec![],
        trace: vec![],
        warnings: vec![],
    }
}

/// Mass–spring–damper: dq/dt = p/m, dp/dt = F − k q − b p / m.
#[test]
fn mass_spring_damper() {
    let p = |i: u32| Expr::Param(ParamId(i));
    let model = with_nodes(
        FlatModel {
            name: "msd".into(),
            params: vec![
                param("F", 3.0),
                param("m", 2.0),
                param("k", 50.0),
                param("b", 0.7),
            ],
            bonds: vec![bond(0, 1), bond(1, 2), bond(1, 3), bond(1, 4)],
            ..Default::default()
        },
        vec![
            node("force", NodeKind::Se, Law::Param(p(0))),
            node("v", NodeKind::One, Law::None),
            node("mass", NodeKind::I, Law::Param(p(1))),
            node(
                "spring",
                NodeKind::C,
                Law::Param(Expr::bin(BinOp::Div, Expr::Num(1.0), p(2))),
            ),
            node("damper", NodeKind::R, Law::Param(p(3))),
        ],
    );
    let c = causal(
        &model,
        vec![Stroke::AtTo, Stroke::AtTo, Stroke::AtFrom, Stroke::AtFrom],
        vec![
            None,
            None,
            Some(StorageCausality::Integral),
            Some(StorageCausality::Integral),
            None,
        ],
    );
    let sys = bg_codegen::derive(&model, &c).expect("derives");
    assert_eq!(sys.states.len(), 2);
    let names = sys.state_names();
    let ip = names.iter().position(|n| n == "mass.p").unwrap();
    let iq = names.iter().position(|n| n == "spring.q").unwrap();
    let (pv, qv) = (0.4, -0.03);
    let env = |s: Sym| match s {
        Sym::State(i) if i as usize == ip => pv,
        Sym::State(i) if i as usize == iq => qv,
        Sym::Param(i) => model.params[i as usize].value,
        _ => 0.0,
    };
    let dq = sys.arena.eval(sys.derivs[iq], &env);
    let dp = sys.arena.eval(sys.derivs[ip], &env);
    assert!((dq - pv / 2.0).abs() < 1e-14);
    assert!((dp - (3.0 - 50.0 * qv - 0.7 * pv / 2.0)).abs() < 1e-12);
    // Jacobian: d(dp)/dq = -k, d(dp)/dp = -b/m, d(dq)/dp = 1/m
    let jac = sys.jacobian.as_ref().unwrap();
    let get = |r: usize, c: usize| {
        jac.iter()
            .find(|(i, j, _)| *i == r && *j == c)
            .map(|(_, _, e)| sys.arena.eval(*e, &env))
            .unwrap_or(0.0)
    };
    assert!((get(ip, iq) + 50.0).abs() < 1e-12);
    assert!((get(ip, ip) + 0.35).abs() < 1e-12);
    assert!((get(iq, ip) - 0.5).abs() < 1e-12);
    assert!(get(iq, iq).abs() < 1e-15);
    // energy: stored = p^2/2m + q^2 k/2, supplied = F v, dissipated = b v^2
    let en = sys.energy.as_ref().unwrap();
    let v = pv / 2.0;
    assert!((sys.arena.eval(en.stored, &env) - (pv * pv / 4.0 + qv * qv * 25.0)).abs() < 1e-14);
    assert!((sys.arena.eval(en.supplied, &env) - 3.0 * v).abs() < 1e-14);
    assert!((sys.arena.eval(en.dissipated, &env) - 0.7 * v * v).abs() < 1e-14);
}

/// Two masses rigidly coupled by a TF (r = -1): one in derivative causality.
/// Force F on m1: (m1 + m2) dv/dt = F, with the state p1 = m1 v:
/// dp1/dt = m1 F / (m1 + m2).
#[test]
fn rigid_coupling_merges_masses() {
    let p = |i: u32| Expr::Param(ParamId(i));
    let model = with_nodes(
        FlatModel {
            name: "two".into(),
            params: vec![param("F", 6.0), param("m1", 2.0), param("m2", 1.0)],
            bonds: vec![bond(0, 1), bond(1, 2), bond(1, 3), bond(3, 4), bond(4, 5)],
            ..Default::default()
        },
        vec![
            node("force", NodeKind::Se, Law::Param(p(0))),
            node("v1", NodeKind::One, Law::None),
            node("m1", NodeKind::I, Law::Param(p(1))),
            node("tf", NodeKind::TF, Law::Param(Expr::Num(-1.0))),
            node("v2", NodeKind::One, Law::None),
            node("m2", NodeKind::I, Law::Param(p(2))),
        ],
    );
    // force->v1 stroke at v1; v1->m1 at m1 (integral); v1->tf: v1 gives effort? No:
    // v1's flow comes from m1, so v1 imposes flow on tf: tf receives flow, gives effort:
    // stroke at v1 end (AtFrom). tf->v2: tf gives flow to v2: v2 gives effort to tf:
    // stroke at tf end (AtFrom). v2->m2: v2 gives flow to m2: m2 gives effort: stroke at v2 (AtFrom).
    let c = causal(
        &model,
        vec![
            Stroke::AtTo,
            Stroke::AtTo,
            Stroke::AtFrom,
            Stroke::AtFrom,
            Stroke::AtFrom,
        ],
        vec![
            None,
            None,
            Some(StorageCausality::Integral),
            None,
            None,
            Some(StorageCausality::Derivative {
                depends_on: vec![NodeId(2)],
                path: vec![],
            }),
        ],
    );
    let sys = bg_codegen::derive(&model, &c).expect("derives");
    assert_eq!(sys.states.len(), 1);
    let env = |s: Sym| match s {
        Sym::State(_) => 0.8,
        Sym::Param(i) => model.params[i as usize].value,
        _ => 0.0,
    };
    let dp1 = sys.arena.eval(sys.derivs[0], &env);
    assert!((dp1 - 2.0 * 6.0 / 3.0).abs() < 1e-12, "{dp1}");
}

/// R–R divider between an effort source and ground, with an I in series after it:
/// Se -> 0(n) ; n -> R1 (to ground) ... here: Se -> 1(j) with R1 and a 0(n) with R2 and
/// a C: a linear algebraic loop resolved symbolically.
#[test]
fn linear_loop_is_solved_symbolically() {
    // Se E -> 1 j; j -> R1; j -> 0 n; n -> R2; n -> C.
    // With C integral (gives effort e_C on n), all determined: no loop. Instead
    // force a loop: Se -> 0 a; a -> 1 j; j -> R1; j -> 0 n; n -> R2; n -> R3.
    // e_n: 0-junction n strong bond from j? Choose j gives effort to n:
    // e_n = E - R1 f_j, f_j = e_n/R2 + e_n/R3  => loop on f_j.
    let p = |i: u32| Expr::Param(ParamId(i));
    let model = with_nodes(
        FlatModel {
            name: "div".into(),
            params: vec![
                param("E", 10.0),
                param("R1", 1.0),
                param("R2", 4.0),
                param("R3", 4.0),
            ],
            bonds: vec![bond(0, 1), bond(1, 2), bond(1, 3), bond(3, 4), bond(3, 5)],
            outputs: vec![Output {
                name: "e_n".into(),
                expr: Expr::NodeVar(NodeId(3), PortVar::E),
                span: Span::default(),
            }],
            ..Default::default()
        },
        vec![
            node("src", NodeKind::Se, Law::Param(p(0))),
            node("j", NodeKind::One, Law::None),
            node("R1", NodeKind::R, Law::Param(p(1))),
            node("n", NodeKind::Zero, Law::None),
            node("R2", NodeKind::R, Law::Param(p(2))),
            node("R3", NodeKind::R, Law::Param(p(3))),
        ],
    );
    // src->j: j receives effort (AtTo). j->R1: R1 receives flow (stroke at j: AtFrom).
    // j->n: j gives effort?? j's strong bond must give flow to j: the only candidates are
    // R1 and n; choose n: n gives flow to j -> j gives effort to n: stroke at n (AtTo).
    // n->R2, n->R3: n imposes effort: stroke at R (AtTo).
    let c = causal(
        &model,
        vec![
            Stroke::AtTo,
            Stroke::AtFrom,
            Stroke::AtTo,
            Stroke::AtTo,
            Stroke::AtTo,
        ],
        vec![None; 6],
    );
    let sys = bg_codegen::derive(&model, &c).expect("derives");
    assert!(
        sys.newton.is_empty(),
        "linear loop must be solved symbolically"
    );
    let env = |s: Sym| match s {
        Sym::Param(i) => model.params[i as usize].value,
        _ => 0.0,
    };
    let e_n = sys.arena.eval(sys.outputs[0].expr, &env);
    // R2 || R3 = 2; divider: E * 2 / (1 + 2)
    assert!((e_n - 10.0 * 2.0 / 3.0).abs() < 1e-12, "{e_n}");
}
