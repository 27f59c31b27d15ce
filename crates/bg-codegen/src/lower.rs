//! Numeric lowering: the last rewrite of the equation system before any back
//! end sees it.
//!
//! Two rewrites that a careful engineer does by hand when the parameters are
//! fixed per run, applied to every root of the system (derivatives,
//! Jacobian, outputs, energy, Newton blocks, …):
//!
//! - **Division by a parameter-only divisor** `x / b` (b has no state, time
//!   or unknown) becomes `x * (1 / b)`. The reciprocal is parameter-only, so
//!   both back ends compute it once per parameter set (the hoisted cache of
//!   the generated code, the hoist program of the direct evaluator) and the
//!   per-evaluation code multiplies. A chamber pressure `q / (V/β)`, a speed
//!   `p / J` and a spring `φ / (1/k)` each cost a multiplication instead of a
//!   division (several times its latency).
//! - **Gathering parameter-only factors** of a product: `s1 * (s2 * x)`
//!   becomes `(s1 * s2) * x`, one multiplication per evaluation fewer with
//!   the product of the two hoisted. Only factors that are parameter-only on
//!   both sides are moved, so no product that other expressions share is
//!   split (which could add work).
//!
//! Both rewrite the rounding (one extra rounding per quotient, a different
//! association of a product): the results move by a few ulps against the
//! written form. Because it is done once in the DAG, the generated Rust and
//! the direct evaluator compute exactly the same operations and agree bit
//! for bit.

use crate::expr::{Arena, ExprId, Node, Sym, F2};
use crate::system::EquationSystem;

/// Apply the numeric lowering to every root of `sys` (in place).
pub fn lower(sys: &mut EquationSystem) {
    let mut roots: Vec<ExprId> = Vec::new();
    visit_roots(sys, |e| roots.push(*e));
    let mut l = Lowering::new(&sys.arena, &roots);
    let map = l.run(&mut sys.arena);
    visit_roots(sys, |e| *e = map[e.idx()]);
}

/// Every expression root of the system, mutably.
fn visit_roots(sys: &mut EquationSystem, mut f: impl FnMut(&mut ExprId)) {
    for s in &mut sys.states {
        f(&mut s.init);
    }
    for b in &mut sys.newton {
        f(&mut b.residual);
        f(&mut b.dresidual);
        f(&mut b.guess);
    }
    sys.derivs.iter_mut().for_each(&mut f);
    for o in sys.outputs.iter_mut().chain(sys.named.iter_mut()) {
        f(&mut o.expr);
    }
    if let Some(j) = &mut sys.jacobian {
        for e in j {
            f(&mut e.2);
        }
    }
    sys.dfdt.iter_mut().for_each(&mut f);
    if let Some(en) = &mut sys.energy {
        f(&mut en.stored);
        f(&mut en.supplied);
        f(&mut en.dissipated);
    }
    sys.discontinuities.iter_mut().for_each(&mut f);
    if let Some(d) = &mut sys.derivative {
        d.matrix.iter_mut().for_each(&mut f);
        d.rhs.iter_mut().for_each(&mut f);
    }
}

struct Lowering {
    /// Nodes reachable from the roots (dense over the arena at the start).
    reach: Vec<bool>,
    /// Per node: parameter-only (no state, time or unknown). Grows with the
    /// nodes the rewriting appends.
    stat: Vec<bool>,
}

impl Lowering {
    fn new(a: &Arena, roots: &[ExprId]) -> Self {
        let len = a.len();
        let mut reach = vec![false; len];
        for r in roots {
            reach[r.idx()] = true;
        }
        // children precede their parents in the arena
        for i in (0..len).rev() {
            if reach[i] {
                let (k, m) = kids(a.node(ExprId(i as u32)));
                for c in &k[..m] {
                    reach[c.idx()] = true;
                }
            }
        }
        Lowering {
            reach,
            stat: Vec::with_capacity(len),
        }
    }

    /// Whether `id` is parameter-only (computing the flags of the nodes
    /// before it first: children precede their parents).
    fn is_static(&mut self, a: &Arena, id: ExprId) -> bool {
        while self.stat.len() <= id.idx() {
            let nd = a.node(ExprId(self.stat.len() as u32));
            let s = match nd {
                Node::Const(_) | Node::Sym(Sym::Param(_)) => true,
                Node::Sym(_) => false,
                _ => {
                    let (k, m) = kids(nd);
                    k[..m].iter().all(|c| self.stat[c.idx()])
                }
            };
            self.stat.push(s);
        }
        self.stat[id.idx()]
    }

    /// The old → new map over the nodes present at the start.
    fn run(&mut self, a: &mut Arena) -> Vec<ExprId> {
        let len = self.reach.len();
        let mut map: Vec<ExprId> = (0..len as u32).map(ExprId).collect();
        for i in 0..len {
            if !self.reach[i] {
                continue;
            }
            let id = ExprId(i as u32);
            let m = |e: ExprId| map[e.idx()];
            map[i] = match a.node(id) {
                Node::Const(_) | Node::Sym(_) => id,
                Node::F1(f, x) if m(x) != x => a.f1(f, m(x)),
                Node::F1(..) => id,
                Node::F2(F2::Div, x, y) => {
                    let (x, y) = (m(x), m(y));
                    if !self.is_static(a, x) && self.is_static(a, y) {
                        let r = recip(a, y);
                        self.mul(a, x, r)
                    } else {
                        a.div(x, y)
                    }
                }
                Node::F2(F2::Mul, x, y) => {
                    let (x, y) = (m(x), m(y));
                    self.mul(a, x, y)
                }
                Node::F2(f, x, y) if (m(x), m(y)) != (x, y) => a.f2(f, m(x), m(y)),
                Node::F2(..) => id,
                Node::Select(c, x, y) if (m(c), m(x), m(y)) != (c, x, y) => {
                    a.select(m(c), m(x), m(y))
                }
                Node::Select(..) => id,
                Node::Table(t, x) if m(x) != x => a.table(t, m(x)),
                Node::Table(..) => id,
                Node::TableSlope(t, x) if m(x) != x => a.table_slope(t, m(x)),
                Node::TableSlope(..) => id,
            };
        }
        map
    }

    /// `x * y`, with a parameter-only factor of one operand gathered into the
    /// other when that one is parameter-only: `s1 * (s2 * d) = (s1 s2) * d`.
    fn mul(&mut self, a: &mut Arena, x: ExprId, y: ExprId) -> ExprId {
        let (sx, sy) = (self.is_static(a, x), self.is_static(a, y));
        let (s, d) = match (sx, sy) {
            (true, false) => (x, y),
            (false, true) => (y, x),
            _ => return a.mul(x, y),
        };
        if let Node::F2(F2::Mul, p, q) = a.node(d) {
            let (sp, sq) = (self.is_static(a, p), self.is_static(a, q));
            let pair = match (sp, sq) {
                (true, false) => Some((p, q)),
                (false, true) => Some((q, p)),
                _ => None,
            };
            if let Some((s2, d2)) = pair {
                let ss = static_mul(a, s, s2);
                return a.mul(ss, d2);
            }
        }
        a.mul(s, d)
    }
}

/// The product of two parameter-only factors, as one fraction when either
/// is one: `(n1/d1) (n2/d2) = (n1 n2) / (d1 d2)`, so that `1/m * 1/v_s`
/// reads (and is hoisted as) `1 / (m v_s)`.
fn static_mul(a: &mut Arena, x: ExprId, y: ExprId) -> ExprId {
    let frac = |a: &mut Arena, e: ExprId| match a.node(e) {
        Node::F2(F2::Div, n, d) => (n, d),
        _ => (e, a.num(1.0)),
    };
    let (nx, dx) = frac(a, x);
    let (ny, dy) = frac(a, y);
    if a.as_const(dx) == Some(1.0) && a.as_const(dy) == Some(1.0) {
        return a.mul(x, y);
    }
    let n = a.mul(nx, ny);
    let d = a.mul(dx, dy);
    a.div(n, d)
}

/// `1 / b` for a parameter-only `b`, written the simplest way: `1 / (1/k)`
/// is `k` and `1 / (V/β)` is `β / V` (each the same value as the written
/// reciprocal up to rounding, and computed once per parameter set).
fn recip(a: &mut Arena, b: ExprId) -> ExprId {
    let one = a.num(1.0);
    match a.node(b) {
        Node::F2(F2::Div, n, d) if a.as_const(n) == Some(1.0) => d,
        Node::F2(F2::Div, n, d) => a.div(d, n),
        _ => a.div(one, b),
    }
}

/// Children of a node, in order, without allocating: `k[..m]`.
fn kids(n: Node) -> ([ExprId; 3], usize) {
    match n {
        Node::Const(_) | Node::Sym(_) => ([ExprId(0); 3], 0),
        Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => ([a; 3], 1),
        Node::F2(_, a, b) => ([a, b, b], 2),
        Node::Select(c, a, b) => ([c, a, b], 3),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Sym;

    #[test]
    fn divisions_by_parameters_become_products_and_factors_gather() {
        let mut a = Arena::new();
        let (x, k, m) = (
            a.sym(Sym::State(0)),
            a.sym(Sym::Param(0)),
            a.sym(Sym::Param(1)),
        );
        // k * (m * x) / m  and  x / (k * m) and  m / x
        let mx = a.mul(m, x);
        let kmx = a.mul(k, mx);
        let e1 = a.div(kmx, m);
        let km = a.mul(k, m);
        let e2 = a.div(x, km);
        let e3 = a.div(m, x);
        let mut l = Lowering::new(&a, &[e1, e2, e3]);
        let map = l.run(&mut a);
        let (f1, f2, f3) = (map[e1.idx()], map[e2.idx()], map[e3.idx()]);
        // e1 = ((k m) / m) x: one product per evaluation, the fraction hoisted
        let krm = a.div(km, m);
        assert_eq!(a.node(f1), Node::F2(F2::Mul, krm.min(x), krm.max(x)));
        // e2 = x (1/(k m))
        let one = a.num(1.0);
        let rkm = a.div(one, km);
        assert_eq!(a.node(f2), Node::F2(F2::Mul, x.min(rkm), x.max(rkm)));
        // a dynamic divisor stays a division
        assert_eq!(f3, e3);
        // values agree with the written forms to rounding
        let env = |s: Sym| match s {
            Sym::State(_) => 0.37,
            Sym::Param(0) => 3.0,
            _ => 7.0e-3,
        };
        for (e, f) in [(e1, f1), (e2, f2), (e3, f3)] {
            let (u, v) = (a.eval(e, &env), a.eval(f, &env));
            assert!((u - v).abs() <= 4.0 * f64::EPSILON * u.abs(), "{u} {v}");
        }
    }
}
