//! Hash-consing: the intern table that finds a structurally equal node, and adding nodes to the arena.

use super::*;

/// The overflow interning table of an [`Arena`]: open addressing over node
/// ids, an id (4 bytes) per slot, compared through the arena's nodes. It
/// holds only the parents of the nodes with more than [`FAN_LIST`] parents
/// (see [`Arena::intern`]); the others are found by their youngest child.
#[derive(Clone, Debug, Default)]
pub(super) struct InternTable {
    /// [`EMPTY`] or a node id; a power of two long, at most half full.
    slots: Vec<u32>,
    len: usize,
}

/// An empty slot of an [`InternTable`], and the end of a parent list.
pub(super) const EMPTY: u32 = u32::MAX;

impl InternTable {
    fn hash(n: &Node) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = rustc_hash::FxHasher::default();
        n.hash(&mut h);
        h.finish()
    }

    /// The slot for a hash: its top bits (FxHash's low bits mix worst).
    fn home(&self, h: u64) -> usize {
        let bits = self.slots.len().trailing_zeros();
        (h.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize
    }

    /// Room for one more id: the table doubles (its ids re-inserted) before
    /// it would be more than half full.
    fn make_room(&mut self, nodes: &[Node]) {
        if 2 * (self.len + 1) <= self.slots.len() {
            return;
        }
        let want = (2 * self.slots.len()).max(64);
        let old = std::mem::replace(&mut self.slots, vec![EMPTY; want]);
        self.len = 0;
        for id in old.into_iter().filter(|&id| id != EMPTY) {
            self.insert(nodes, id);
        }
    }

    /// Insert an id that is not in the table (the caller made room).
    fn insert(&mut self, nodes: &[Node], id: u32) {
        let mask = self.slots.len() - 1;
        let mut i = self.home(Self::hash(&nodes[id as usize]));
        while self.slots[i] != EMPTY {
            i = (i + 1) & mask;
        }
        self.slots[i] = id;
        self.len += 1;
    }

    /// The id of `n`, if the table has it.
    fn find(&self, n: &Node, nodes: &[Node]) -> Option<ExprId> {
        if self.slots.is_empty() {
            return None;
        }
        let mask = self.slots.len() - 1;
        let mut i = self.home(Self::hash(n));
        loop {
            match self.slots[i] {
                EMPTY => return None,
                id if nodes[id as usize] == *n => return Some(ExprId(id)),
                _ => i = (i + 1) & mask,
            }
        }
    }
}

/// The largest child of a node (None for a leaf).
#[inline]
pub(super) fn max_child(n: &Node) -> Option<u32> {
    match *n {
        Node::Const(_) | Node::Sym(_) => None,
        Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => Some(a.0),
        Node::F2(_, a, b) => Some(a.0.max(b.0)),
        Node::Select(c, a, b) => Some(c.0.max(a.0).max(b.0)),
    }
}

impl Arena {
    /// The slot of a symbol's node in the direct-indexed tables (grown to
    /// hold it).
    pub(super) fn sym_slot(&mut self, s: Sym) -> &mut u32 {
        let (v, i) = match s {
            Sym::State(i) => (&mut self.sym_state, i),
            Sym::Param(i) => (&mut self.sym_param, i),
            Sym::Unknown(i) => (&mut self.sym_unknown, i),
            Sym::Time => unreachable!("time has its own slot"),
        };
        let i = i as usize;
        if v.len() <= i {
            v.resize(i + 1, EMPTY);
        }
        &mut v[i]
    }

    pub(super) fn intern(&mut self, n: Node) -> ExprId {
        // symbols: direct-indexed, not hashed
        if let Node::Sym(s) = n {
            let known = match s {
                Sym::Time => self.sym_time,
                _ => {
                    let slot = *self.sym_slot(s);
                    (slot != EMPTY).then_some(ExprId(slot))
                }
            };
            if let Some(id) = known {
                return id;
            }
            let id = self.push_node(n);
            match s {
                Sym::Time => self.sym_time = Some(id),
                _ => *self.sym_slot(s) = id.0,
            }
            return id;
        }
        if let Node::Const(b) = n {
            if let Some(&id) = self.consts.get(&b) {
                return id;
            }
            let id = self.push_node(n);
            self.consts.insert(b, id);
            return id;
        }
        let c = max_child(&n).expect("a node with children") as usize;
        if self.fan[c] <= FAN_LIST {
            // the list holds every node whose youngest child is c
            let mut p = self.parents[c];
            while p != EMPTY {
                if self.nodes[p as usize] == n {
                    return ExprId(p);
                }
                p = self.sibling[p as usize];
            }
            let id = self.push_node(n);
            self.sibling[id.idx()] = self.parents[c];
            self.parents[c] = id.0;
            self.fan[c] += 1;
            if self.fan[c] > FAN_LIST {
                // from now on c's parents are looked up by hash
                let mut p = self.parents[c];
                while p != EMPTY {
                    self.overflow.make_room(&self.nodes);
                    self.overflow.insert(&self.nodes, p);
                    p = self.sibling[p as usize];
                }
            }
            return id;
        }
        if let Some(id) = self.overflow.find(&n, &self.nodes) {
            return id;
        }
        let id = self.push_node(n);
        self.overflow.make_room(&self.nodes);
        self.overflow.insert(&self.nodes, id.0);
        id
    }

    /// Append a node that is not in the arena; its id.
    pub(super) fn push_node(&mut self, n: Node) -> ExprId {
        let id = ExprId(self.nodes.len() as u32);
        let st = match n {
            Node::Const(_) | Node::Sym(Sym::Param(_)) => true,
            Node::Sym(_) => false,
            Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => self.stat[a.idx()],
            Node::F2(_, a, b) => self.stat[a.idx()] && self.stat[b.idx()],
            Node::Select(c, a, b) => self.stat[c.idx()] && self.stat[a.idx()] && self.stat[b.idx()],
        };
        self.stat.push(st);
        self.nodes.push(n);
        self.parents.push(EMPTY);
        self.sibling.push(EMPTY);
        self.fan.push(0);
        id
    }
}
