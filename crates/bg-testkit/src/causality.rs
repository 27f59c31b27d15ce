//! The causal analysis checked by its definition: the invariants of a causal
//! model, and an exhaustive search for the fewest storage elements in
//! derivative causality (bg-causality's tests).

use bg_causality::{CausalModel, LawDirection, StorageCausality};
use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind, Stroke};

/// The bonds at each node.
pub fn adj(m: &FlatModel) -> Vec<Vec<BondId>> {
    let mut a = vec![Vec::new(); m.nodes.len()];
    for (j, b) in m.bonds.iter().enumerate() {
        a[b.from.idx()].push(BondId::from(j));
        a[b.to.idx()].push(BondId::from(j));
    }
    a
}

/// Is the causal stroke of bond `b` at node `n`'s end?
fn recv(m: &FlatModel, s: &[Stroke], b: BondId, n: NodeId) -> bool {
    let bond = &m.bonds[b.idx()];
    match s[b.idx()] {
        Stroke::AtTo => bond.to == n,
        Stroke::AtFrom => bond.from == n,
    }
}

/// Is a stroke vector a valid causal assignment? Returns the number of
/// storage elements in derivative causality if so.
pub fn valid(m: &FlatModel, a: &[Vec<BondId>], s: &[Stroke]) -> Option<usize> {
    let mut der = 0;
    for (j, bond) in m.bonds.iter().enumerate() {
        if let Some(f) = bond.forced {
            if f != s[j] {
                return None;
            }
        }
    }
    for (i, node) in m.nodes.iter().enumerate() {
        let n = NodeId::from(i);
        let r = a[i].iter().filter(|&&b| recv(m, s, b, n)).count();
        let deg = a[i].len();
        let ok = match node.kind {
            NodeKind::Zero => r == 1,
            NodeKind::One => r + 1 == deg,
            NodeKind::TF | NodeKind::MTF => r == 1,
            NodeKind::GY | NodeKind::MGY => r == 0 || r == 2,
            NodeKind::Se | NodeKind::MSe => r == 0,
            NodeKind::Sf | NodeKind::MSf => r == 1,
            NodeKind::C => {
                der += r;
                true
            }
            NodeKind::I => {
                der += 1 - r;
                true
            }
            NodeKind::R | NodeKind::MR => true,
        };
        if !ok {
            return None;
        }
    }
    Some(der)
}

/// Check every invariant of a causal model; panics with a message if broken.
pub fn check(m: &FlatModel, c: &CausalModel) -> usize {
    let a = adj(m);
    assert_eq!(c.strokes.len(), m.bonds.len());
    let der =
        valid(m, &a, &c.strokes).unwrap_or_else(|| panic!("invalid assignment {:?}", c.strokes));
    for (i, node) in m.nodes.iter().enumerate() {
        let n = NodeId::from(i);
        let k = node.kind;
        if k.is_storage() {
            let b = a[i][0];
            let integral = recv(m, &c.strokes, b, n) == (k == NodeKind::I);
            match &c.storage[i] {
                Some(StorageCausality::Integral) => {
                    assert!(integral, "{} marked integral", m.name(node.name))
                }
                Some(StorageCausality::Derivative { .. }) => {
                    assert!(!integral, "{} marked derivative", m.name(node.name))
                }
                None => panic!("no storage causality for {}", m.name(node.name)),
            }
        } else {
            assert!(c.storage[i].is_none());
        }
        if k.is_junction() || k.is_two_port() {
            assert!(c.direction[i].is_none());
        } else {
            let b = a[i][0];
            let want = if recv(m, &c.strokes, b, n) {
                LawDirection::FlowOut
            } else {
                LawDirection::EffortOut
            };
            assert_eq!(
                c.direction[i],
                Some(want),
                "direction of {}",
                m.name(node.name)
            );
        }
    }
    assert_eq!(der, c.derivative_storage().count());
    der
}

/// Brute force over all 2^bonds assignments: the minimal derivative count,
/// or None if no assignment exists.
pub fn brute_min(m: &FlatModel) -> Option<usize> {
    let a = adj(m);
    let nb = m.bonds.len();
    assert!(nb <= 20);
    let mut best: Option<usize> = None;
    let mut s = vec![Stroke::AtTo; nb];
    for mask in 0u32..(1u32 << nb) {
        for (j, x) in s.iter_mut().enumerate() {
            *x = if mask >> j & 1 == 1 {
                Stroke::AtFrom
            } else {
                Stroke::AtTo
            };
        }
        if let Some(d) = valid(m, &a, &s) {
            best = Some(best.map_or(d, |b: usize| b.min(d)));
        }
    }
    best
}
