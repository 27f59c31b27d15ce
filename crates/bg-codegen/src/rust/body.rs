//! A function body: which nodes get a `let`, in which scope (main flow or a Newton block's closure), in order.

use super::*;

impl Emitter<'_> {
    /// Statements computing `roots` (with the Newton blocks they need); the
    /// helpers and tables they call are added to `used`.
    pub(super) fn body(
        &self,
        roots: &[ExprId],
        fail: Fail,
        params_only: bool,
        use_cache: bool,
        used: &mut Used,
    ) -> Body {
        let sys = self.sys;
        let nb = self.slots.len();
        // Newton blocks needed, closed under their own dependencies.
        let mut needed = vec![false; nb];
        if !params_only {
            for s in sys.arena.symbols(roots) {
                if let Sym::Unknown(k) = s {
                    if let Some(&j) = self.block_pos.get(&k) {
                        needed[j] = true;
                    }
                }
            }
            for j in (0..nb).rev() {
                if !needed[j] {
                    continue;
                }
                let (guesses, iter_roots) = self.slot_roots(j);
                let mut all = guesses;
                all.extend(iter_roots);
                for s in sys.arena.symbols(&all) {
                    if let Sym::Unknown(k) = s {
                        if let Some(&i) = self.block_pos.get(&k) {
                            if i < j {
                                needed[i] = true;
                            }
                        }
                    }
                }
            }
        }

        // Residual closures: local nodes (depending on the block's unknown)
        // and references out of the closure (those must be bound outside).
        let na = sys.arena.nodes().len();
        // Dense scratch over the arena, this thread's, reset after each use
        // (only the entries touched), so each function is O(its nodes).
        let mut sc = std::mem::take(&mut used.scratch);
        sc.fit(na);
        let Scratch {
            mut uses,
            mut seen,
            mut height,
            mut is_external,
        } = sc;
        let mut external: FxHashSet<ExprId> = FxHashSet::default();
        let mut loop_bound: Vec<(Vec<ExprId>, FxHashSet<ExprId>)> =
            vec![(Vec::new(), FxHashSet::default()); nb];
        let no_force = vec![false; 0];
        for j in 0..nb {
            if !needed[j] {
                continue;
            }
            let lvl = j as u32 + 1;
            let (_, iter_roots) = self.slot_roots(j);
            let mut local: Vec<ExprId> = Vec::new();
            let mut stack = Vec::new();
            for r in iter_roots {
                if self.is_leaf(r, use_cache) {
                    continue;
                }
                if self.level[r.idx()] == lvl {
                    uses[r.idx()] += 1;
                    stack.push(r);
                } else if !is_external[r.idx()] {
                    is_external[r.idx()] = true;
                    external.insert(r);
                }
            }
            while let Some(n) = stack.pop() {
                if seen[n.idx()] {
                    continue;
                }
                seen[n.idx()] = true;
                local.push(n);
                let (cr, m) = self.child_refs(n);
                for &(c, m) in &cr[..m] {
                    if self.is_leaf(c, use_cache) {
                        continue;
                    }
                    if self.level[c.idx()] == lvl {
                        uses[c.idx()] += m;
                        stack.push(c);
                    } else if !is_external[c.idx()] {
                        is_external[c.idx()] = true;
                        external.insert(c);
                    }
                }
            }
            order_marked(&mut local, &seen);
            let bound = self.bind_set(&local, &uses, &no_force, &mut height);
            for &n in &local {
                uses[n.idx()] = 0;
                seen[n.idx()] = false;
            }
            let set: FxHashSet<ExprId> = bound.iter().copied().collect();
            loop_bound[j] = (bound, set);
        }

        // Main flow.
        let mut main_roots: Vec<ExprId> = roots.to_vec();
        for j in (0..nb).filter(|&j| needed[j]) {
            main_roots.extend(self.slot_roots(j).0);
        }
        let mut ext_sorted: Vec<ExprId> = external.iter().copied().collect();
        ext_sorted.sort();
        main_roots.extend(ext_sorted.iter().copied());
        let mut main_nodes: Vec<ExprId> = Vec::new();
        let mut stack = Vec::new();
        for &r in &main_roots {
            if self.is_leaf(r, use_cache) {
                continue;
            }
            uses[r.idx()] += 1;
            stack.push(r);
        }
        while let Some(n) = stack.pop() {
            if seen[n.idx()] {
                continue;
            }
            seen[n.idx()] = true;
            main_nodes.push(n);
            let (cr, m) = self.child_refs(n);
            for &(c, m) in &cr[..m] {
                if !self.is_leaf(c, use_cache) {
                    uses[c.idx()] += m;
                    stack.push(c);
                }
            }
        }
        order_marked(&mut main_nodes, &seen);
        let bound = self.bind_set(&main_nodes, &uses, &is_external, &mut height);
        let coupled_read = self.coupled_read(&needed, &main_roots);
        // back to zero but for `seen`, which becomes the main flow's bound
        // marks (reset when the function is printed)
        for &n in &main_nodes {
            uses[n.idx()] = 0;
            seen[n.idx()] = false;
        }
        for &n in &external {
            is_external[n.idx()] = false;
        }
        let mut main_bound = seen;
        for &n in &bound {
            main_bound[n.idx()] = true;
        }

        let mut f = Func {
            em: self,
            use_cache,
            used: Used::default(),
            params_only,
            fail,
            main_bound,
            loop_bound,
            coupled_read,
            states: IndexSet::with_len(sys.states.len()),
            params: IndexSet::with_len(sys.params.len()),
            cached: IndexSet::with_len(self.cache_nodes.len()),
            time: false,
        };
        // about 29 bytes per `let` on chains of cells
        let mut stmts = String::with_capacity(32 * bound.len());
        let mut order: Vec<ExprId> = bound;
        order.sort_by_key(|&n| (f.em.level[n.idx()], n));
        let mut k = 0;
        for lvl in 0..=nb as u32 {
            while k < order.len() && f.em.level[order[k].idx()] == lvl {
                f.let_to(&mut stmts, order[k], Scope::Main);
                k += 1;
            }
            let j = lvl as usize;
            if j < nb && needed[j] {
                let code = match f.em.slots[j] {
                    BlockRef::Scalar(i) => f.newton(j, i),
                    BlockRef::Coupled(c) => f.coupled(j, c),
                };
                stmts.push_str(&code);
            }
        }
        let roots: Vec<String> = roots.iter().map(|&r| f.expr(r, Scope::Main)).collect();
        let mut seen = std::mem::take(&mut f.main_bound);
        for &n in &order {
            seen[n.idx()] = false;
        }
        used.merge(std::mem::take(&mut f.used));
        used.scratch = Scratch {
            uses,
            seen,
            height,
            is_external,
        };
        Body {
            stmts,
            roots,
            states: f.states.ascending(),
            params: f.params.ascending(),
            cached: f.cached.ascending(),
            time: f.time,
        }
    }

    /// The guesses of Newton block `j` (in `slots`), and the roots of its
    /// iteration (residual and derivative; residuals and ∂R/∂z).
    /// The unknowns of the needed coupled blocks that `main_roots` (the
    /// main flow's) or another needed block's iteration read; empty without
    /// a needed coupled block.
    pub(super) fn coupled_read(&self, needed: &[bool], main_roots: &[ExprId]) -> FxHashSet<u32> {
        let mut read = FxHashSet::default();
        let coupled = |j: usize| matches!(self.slots[j], BlockRef::Coupled(_));
        if !(0..needed.len()).any(|j| needed[j] && coupled(j)) {
            return read;
        }
        let mut note = |roots: &[ExprId], own: Option<usize>| {
            for s in self.sys.arena.symbols(roots) {
                if let Sym::Unknown(k) = s {
                    if let Some(&j) = self.block_pos.get(&k) {
                        if coupled(j) && Some(j) != own {
                            read.insert(k);
                        }
                    }
                }
            }
        };
        note(main_roots, None);
        for j in (0..needed.len()).filter(|&j| needed[j]) {
            note(&self.slot_roots(j).1, Some(j));
        }
        read
    }

    pub(super) fn slot_roots(&self, j: usize) -> (Vec<ExprId>, Vec<ExprId>) {
        match self.slots[j] {
            BlockRef::Scalar(i) => {
                let b = &self.sys.newton[i];
                (vec![b.guess], vec![b.residual, b.dresidual])
            }
            BlockRef::Coupled(c) => {
                let b = &self.sys.coupled[c];
                let iter = b.residuals.iter().chain(&b.jacobian).copied().collect();
                (b.guesses.clone(), iter)
            }
        }
    }

    /// Which of `nodes` (sorted, children first) get a `let`, in the order
    /// of `nodes`. `uses` and `forced` are dense over the arena (`forced`
    /// may be shorter: missing entries are false); `height` is dense zeroed
    /// scratch, left zeroed.
    pub(super) fn bind_set(
        &self,
        nodes: &[ExprId],
        uses: &[u32],
        forced: &[bool],
        height: &mut [u32],
    ) -> Vec<ExprId> {
        let mut bound = Vec::new();
        for &n in nodes {
            let u = uses[n.idx()];
            let (cr, m) = self.child_refs(n);
            let h = 1 + cr[..m]
                .iter()
                .map(|&(c, _)| height[c.idx()])
                .max()
                .unwrap_or(0);
            let b = u > 1
                || forced.get(n.idx()).copied().unwrap_or(false)
                || matches!(self.node(n), Node::Select(..))
                || h > MAX_INLINE_DEPTH;
            if b {
                bound.push(n);
                height[n.idx()] = 0;
            } else {
                height[n.idx()] = h;
            }
        }
        for &n in nodes {
            height[n.idx()] = 0;
        }
        bound
    }
}
