//! Which nodes each segment holds: collecting roots' nodes, splitting by dependence, fusing products.

use super::*;

impl Builder<'_> {
    /// The programs of a coupled block: the nodes of its guesses, residuals
    /// and ∂R/∂z not yet [`DONE`], split by dependence on its unknowns.
    pub(super) fn coupled_prog(
        &mut self,
        b: &crate::system::CoupledBlock,
        unknown_reg: &FxHashMap<u32, u32>,
    ) -> CoupledProg {
        let roots: Vec<ExprId> = b
            .guesses
            .iter()
            .chain(&b.residuals)
            .chain(&b.jacobian)
            .copied()
            .collect();
        let list = self.collect(&roots);
        let (pre_nodes, iter_nodes) = self.split_dep(
            &list,
            |n| matches!(n, Node::Sym(Sym::Unknown(u)) if b.unknowns.contains(&u)),
        );
        let reg_of = |u: u32| unknown_reg.get(&u).copied().unwrap_or(u32::MAX);
        CoupledProg {
            names: b.names.join(", "),
            z: b.unknowns.iter().map(|&u| reg_of(u)).collect(),
            guess: b.guesses.iter().map(|g| self.reg[g.idx()]).collect(),
            res: b.residuals.iter().map(|e| self.reg[e.idx()]).collect(),
            jac: b.jacobian.iter().map(|e| self.reg[e.idx()]).collect(),
            pre: self.emit(&pre_nodes),
            iter: self.emit(&iter_nodes),
        }
    }

    /// Parameter-only (hoisted), as the arena classifies it.
    pub(super) fn is_static(&self, i: usize) -> bool {
        self.sys.arena.is_static(ExprId(i as u32))
    }

    /// Dynamic operation nodes needed by `roots` and not yet [`DONE`], in
    /// topological order; marks them done.
    pub(super) fn collect(&mut self, roots: &[ExprId]) -> Vec<usize> {
        let list = self.collect_apart(roots, true, false);
        for &i in &list {
            self.flags[i] |= DONE;
        }
        list
    }

    /// A block's nodes (in id order) apart: those independent of its
    /// unknowns (`is_unknown` on a child) and those that depend on them.
    pub(super) fn split_dep(
        &mut self,
        list: &[usize],
        is_unknown: impl Fn(Node) -> bool,
    ) -> (Vec<usize>, Vec<usize>) {
        let (mut pre, mut iter) = (Vec::new(), Vec::new());
        for &i in list {
            let mut d = false;
            children(self.nodes[i], |c| {
                d |= self.flags[c.idx()] & DEP != 0 || is_unknown(self.nodes[c.idx()])
            });
            if d {
                self.flags[i] |= DEP;
                iter.push(i);
            } else {
                pre.push(i);
            }
        }
        for &i in &iter {
            self.flags[i] &= !DEP;
        }
        (pre, iter)
    }

    /// [`Builder::collect`] without marking them done (and, with
    /// `skip_done` false, not skipping the done ones either: the initial
    /// values are computed apart from the blocks). The nodes visited are
    /// marked [`PICKED`], cleared again before returning.
    ///
    /// With `recount`, the [`USED`] and [`MULTI`] bits of the nodes gathered
    /// count their uses within this list (its edges and `roots`) instead of
    /// over all roots: for a segment, which computes everything it needs
    /// except the hoisted and the Newton blocks' nodes, so a node that
    /// another segment also uses is still used once here and fused (the
    /// inner root of the orifice law's `√√`, which the Jacobian uses too,
    /// was computed apart in the right-hand side). The hoist and Newton
    /// programs, whose registers the segments read, keep the counts over
    /// all roots (they are emitted before any segment).
    pub(super) fn collect_apart(
        &mut self,
        roots: &[ExprId],
        skip_done: bool,
        recount: bool,
    ) -> Vec<usize> {
        // the walk's stack and the nodes it visits live in scratch vectors
        // kept between calls: at 100,000 cells their growth by doubling
        // copied tens of megabytes per segment
        let mut stack = std::mem::take(&mut self.stack);
        let mut seen = std::mem::take(&mut self.seen);
        stack.clear();
        seen.clear();
        stack.reserve(2 * roots.len());
        stack.extend(roots.iter().map(|r| r.idx() as u32));
        let (mut lo, mut hi) = (usize::MAX, 0);
        while let Some(i) = stack.pop() {
            let i = i as usize;
            let f = self.flags[i];
            if f & HELD != 0 || (skip_done && f & DONE != 0) {
                continue;
            }
            if f & PICKED != 0 {
                // a second use (one pop per edge and per root)
                if recount {
                    self.flags[i] |= MULTI;
                }
                continue;
            }
            self.flags[i] = if recount {
                (f & !MULTI) | PICKED | USED
            } else {
                f | PICKED
            };
            seen.push(i as u32);
            lo = lo.min(i);
            hi = hi.max(i);
            children(self.nodes[i], |c| stack.push(c.0));
        }
        // Ascending ids (each is in the list once), allocated once at its
        // size. A large list spans a range not much longer than itself:
        // scanning the marks over that range is linear, where the sort was
        // k log k (a fifth of this stage's instructions at 10,000 cells).
        let mut list = Vec::with_capacity(seen.len());
        if !seen.is_empty() && hi - lo < SCAN_SPAN * seen.len() {
            for (off, p) in self.flags[lo..=hi].iter_mut().enumerate() {
                if *p & PICKED != 0 {
                    *p &= !PICKED;
                    list.push(lo + off);
                }
            }
        } else {
            seen.sort_unstable();
            for &i in &seen {
                self.flags[i as usize] &= !PICKED;
                list.push(i as usize);
            }
        }
        self.stack = stack;
        self.seen = seen;
        list
    }

    pub(super) fn segment(&mut self, roots: &[ExprId], skip_done: bool) -> Segment {
        let list = self.collect_apart(roots, skip_done, true);
        Segment {
            prog: self.emit(&list),
            out: roots.iter().map(|r| self.reg[r.idx()]).collect(),
        }
    }

    /// In the list being emitted and used only once: its consumer may
    /// absorb it.
    pub(super) fn fusable(&self, i: usize) -> bool {
        self.flags[i] & MARK != 0 && used_once(self.flags[i])
    }

    /// A fusable product: a `Mul` node, or a square (`x^2`, which
    /// [`Builder::instr`] runs as `x * x`), in this list and used only once.
    pub(super) fn fusable_mul(&self, c: ExprId) -> Option<(u32, u32)> {
        let i = c.idx();
        match self.nodes[i] {
            Node::F2(F2::Mul, a, b) if self.fusable(i) => {
                Some((self.reg[a.idx()], self.reg[b.idx()]))
            }
            Node::F2(F2::Pow, a, e)
                if self.nodes[e.idx()] == Node::Const(2.0f64.to_bits()) && self.fusable(i) =>
            {
                Some((self.reg[a.idx()], self.reg[a.idx()]))
            }
            _ => None,
        }
    }
}
