//! Walks over the DAG: children, symbol dependencies, topological order.

use super::*;

/// The visited nodes of one walk over an arena of `len` nodes: a hash set
/// while the walk is small, a mark per node once it has visited more than
/// one in 64 of them. A walk costs its own size either way: called once
/// per Newton block (on its residual) or per emitted block, a mark per
/// node of the arena made the callers quadratic in the model's size.
pub(super) struct Visited {
    set: rustc_hash::FxHashSet<u32>,
    marks: Vec<bool>,
    len: usize,
}

impl Visited {
    fn new(len: usize) -> Self {
        Visited {
            set: Default::default(),
            marks: Vec::new(),
            len,
        }
    }

    /// Mark `n`; true the first time.
    fn insert(&mut self, n: ExprId) -> bool {
        if !self.marks.is_empty() {
            return !std::mem::replace(&mut self.marks[n.idx()], true);
        }
        let new = self.set.insert(n.0);
        if new && self.set.len() * 64 > self.len {
            self.marks = vec![false; self.len];
            for &k in &self.set {
                self.marks[k as usize] = true;
            }
            self.set = Default::default();
        }
        new
    }
}

/// Start a new generation of a generation-stamped table (an entry is valid
/// when its stamp equals the generation): bump the counter, clearing the
/// stamps when it wraps, and grow the table to `len` entries. Returns
/// whether it grew, so the caller grows its tables of values with it.
pub(super) fn next_generation(generation: &mut u32, stamp: &mut Vec<u32>, len: usize) -> bool {
    *generation = generation.wrapping_add(1);
    if *generation == 0 {
        stamp.fill(0);
        *generation = 1;
    }
    if stamp.len() < len {
        stamp.resize(len, 0);
        true
    } else {
        false
    }
}

impl Arena {
    /// Children of a node, in order.
    pub fn children(&self, id: ExprId) -> Vec<ExprId> {
        let (k, m) = self.kids(id);
        k[..m].to_vec()
    }

    /// Children of a node, in order, without allocating: `k[..m]`.
    #[inline]
    pub(super) fn kids(&self, id: ExprId) -> ([ExprId; 3], usize) {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => ([id; 3], 0),
            Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => ([a; 3], 1),
            Node::F2(_, a, b) => ([a, b, b], 2),
            Node::Select(c, a, b) => ([c, a, b], 3),
        }
    }

    /// Does `e` depend on symbol `s`? (memo-free DFS with a visited set)
    pub fn depends_on(&self, e: ExprId, pred: &dyn Fn(Sym) -> bool) -> bool {
        let mut seen = Visited::new(self.nodes.len());
        let mut stack = vec![e];
        while let Some(n) = stack.pop() {
            if !seen.insert(n) {
                continue;
            }
            match self.node(n) {
                Node::Sym(s) if pred(s) => return true,
                _ => {
                    let (k, m) = self.kids(n);
                    stack.extend_from_slice(&k[..m]);
                }
            }
        }
        false
    }

    /// All symbols reachable from the roots.
    pub fn symbols(&self, roots: &[ExprId]) -> Vec<Sym> {
        let mut seen = Visited::new(self.nodes.len());
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(n) = stack.pop() {
            if !seen.insert(n) {
                continue;
            }
            match self.node(n) {
                Node::Sym(s) => out.push(s),
                _ => {
                    let (k, m) = self.kids(n);
                    stack.extend_from_slice(&k[..m]);
                }
            }
        }
        out.sort();
        out
    }

    /// The symbols of each root separately, in one pass over a shared visit
    /// stamp (linear in the sum of the roots' DAG sizes, not roots × arena).
    pub fn symbols_each(&self, roots: &[ExprId]) -> Vec<Vec<Sym>> {
        let mut stamp = vec![0u32; self.nodes.len()];
        let mut out = Vec::with_capacity(roots.len());
        let mut stack = Vec::new();
        // collected in one scratch buffer, then copied at their exact size
        // (no Vec grown per root)
        let mut syms = Vec::new();
        for (i, &r) in roots.iter().enumerate() {
            let mark = i as u32 + 1;
            syms.clear();
            stack.push(r);
            while let Some(n) = stack.pop() {
                if stamp[n.idx()] == mark {
                    continue;
                }
                stamp[n.idx()] = mark;
                match self.node(n) {
                    Node::Sym(s) => syms.push(s),
                    Node::Const(_) => {}
                    Node::F1(_, a) | Node::Table(_, a) | Node::TableSlope(_, a) => stack.push(a),
                    Node::F2(_, a, b) => {
                        stack.push(a);
                        stack.push(b);
                    }
                    Node::Select(c, a, b) => {
                        stack.push(c);
                        stack.push(a);
                        stack.push(b);
                    }
                }
            }
            syms.sort();
            out.push(syms.to_vec());
        }
        out
    }
}

impl Arena {
    /// Nodes reachable from `roots`, children before parents (a topological order).
    pub fn topo(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        // one stack for all the roots (not a Vec allocated per root)
        let mut stack = Vec::new();
        for &r in roots {
            stack.clear();
            stack.push((r, false));
            while let Some((n, expanded)) = stack.pop() {
                if expanded {
                    out.push(n);
                    continue;
                }
                if seen[n.idx()] {
                    continue;
                }
                seen[n.idx()] = true;
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in k[..m].iter().rev() {
                    if !seen[c.idx()] {
                        stack.push((c, false));
                    }
                }
            }
        }
        out
    }
}
