//! Builders of hand-made equation systems (bg-codegen's tests of the
//! evaluator, the printer and the emitter): the parts of an
//! [`EquationSystem`] with the defaults those tests take.

use bg_codegen::expr::{Arena, ExprId, Sym};
use bg_codegen::system::{EquationSystem, Named, NamedList, ParamInfo, StateInfo, StateKind};
use bg_lang::ir::{SimSettings, Span};

/// A parameter.
pub fn param(name: &str, value: f64, unit: &str, doc: Option<&str>, derived: bool) -> ParamInfo {
    ParamInfo {
        name: name.into(),
        value,
        unit: unit.into(),
        doc: doc.map(Into::into),
        derived,
        span: Span::default(),
    }
}

/// A state of the given kind, starting at `init`.
pub fn state(name: &str, kind: StateKind, init: ExprId) -> StateInfo {
    StateInfo {
        name: name.into(),
        kind,
        init,
        span: Span::default(),
    }
}

/// A named quantity (an output or an intermediate).
pub fn named(name: &str, expr: ExprId) -> Named {
    Named {
        name: name.into(),
        expr,
        span: Span::default(),
    }
}

/// A system with nothing in it but its name and arena.
pub fn empty_system(name: &str, arena: Arena) -> EquationSystem {
    EquationSystem {
        name: name.into(),
        arena,
        states: vec![],
        params: vec![],
        newton: vec![],
        coupled: vec![],
        derivs: vec![],
        outputs: vec![],
        named: NamedList::new(),
        jacobian: None,
        jacobian_pattern: None,
        dfdt: vec![],
        energy: None,
        discontinuities: vec![],
        derivative: None,
        sim: SimSettings::default(),
    }
}

/// A system of `states`, `params` and their derivatives `derivs`, the
/// rest empty.
pub fn system(
    name: &str,
    arena: Arena,
    states: Vec<StateInfo>,
    params: Vec<ParamInfo>,
    derivs: Vec<ExprId>,
) -> EquationSystem {
    EquationSystem {
        states,
        params,
        derivs,
        ..empty_system(name, arena)
    }
}

/// The analytic Jacobian entries `(row, column, expression)` of `derivs`
/// over `n` states, by symbolic differentiation (zero entries left out).
pub fn jacobian(a: &mut Arena, derivs: &[ExprId], n: usize) -> Vec<(usize, usize, ExprId)> {
    let zero = a.num(0.0);
    let mut out = Vec::new();
    for (i, &d) in derivs.iter().enumerate() {
        for j in 0..n {
            let e = a.diff(d, Sym::State(j as u32));
            if e != zero {
                out.push((i, j, e));
            }
        }
    }
    out
}
