//! The emitter's plan before printing: Newton block levels, parameter names, literals and the hoisted cache.

use super::*;

impl<'a> Emitter<'a> {
    pub(super) fn new(sys: &'a EquationSystem, opts: &'a EmitOptions) -> Self {
        let mut block_pos = FxHashMap::default();
        let slots = sys.blocks();
        for (j, &slot) in slots.iter().enumerate() {
            match slot {
                BlockRef::Scalar(i) => {
                    block_pos.insert(sys.newton[i].unknown, j);
                }
                BlockRef::Coupled(c) => {
                    for &u in &sys.coupled[c].unknowns {
                        block_pos.insert(u, j);
                    }
                }
            }
        }
        let nodes = sys.arena.nodes();
        let mut level = vec![0u32; nodes.len()];
        let mut no_sym = vec![false; nodes.len()];
        // children always precede their parents in the arena
        for (i, &n) in nodes.iter().enumerate() {
            let (k, m) = kids(n);
            level[i] = match n {
                Node::Sym(Sym::Unknown(k)) => block_pos.get(&k).map_or(0, |&j| j as u32 + 1),
                _ => k[..m].iter().map(|c| level[c.idx()]).max().unwrap_or(0),
            };
            no_sym[i] = match n {
                Node::Sym(_) => false,
                _ => k[..m].iter().all(|c| no_sym[c.idx()]),
            };
        }
        let lits = nodes
            .iter()
            .enumerate()
            .filter_map(|(i, &n)| match n {
                Node::Const(b) => Some((ExprId(i as u32), f64_lit(f64::from_bits(b)))),
                _ => None,
            })
            .collect();
        let mut used = HashSet::new();
        let fields = sys
            .params
            .iter()
            .map(|p| {
                if p.derived {
                    return None;
                }
                let base = field_name(&p.name);
                let mut f = base.clone();
                let mut k = 2;
                while !used.insert(f.clone()) {
                    f = format!("{base}_{k}");
                    k += 1;
                }
                Some(f)
            })
            .collect();
        Emitter {
            sys,
            rt: opts.runtime.clone(),
            level,
            block_pos,
            slots,
            fields,
            no_sym,
            lits,
            cache: vec![NONE; nodes.len()],
            cache_nodes: Vec::new(),
        }
    }

    /// Find the maximal parameter-only (no state, time or unknown) non-leaf
    /// nodes reachable from the per-evaluation roots (derivatives, Jacobian
    /// entries, outputs, energy, Newton blocks): they are computed once per
    /// parameter set into the model's cache and read as leaves per call.
    pub(super) fn plan_cache(&mut self) {
        let sys = self.sys;
        let n = sys.states.len();
        let nodes = sys.arena.nodes();
        let mut roots: Vec<ExprId> = sys.derivs.clone();
        if let Some(j) = &sys.jacobian {
            roots.extend(j.iter().filter(|e| e.0 < n && e.1 < n).map(|e| e.2));
        }
        roots.extend(sys.outputs.iter().map(|o| o.expr));
        if let Some(en) = &sys.energy {
            roots.extend([en.stored, en.supplied, en.dissipated]);
        }
        for b in &sys.newton {
            roots.extend([b.guess, b.residual, b.dresidual]);
        }
        for b in &sys.coupled {
            roots.extend(b.guesses.iter().chain(&b.residuals).chain(&b.jacobian));
        }
        let mut seen = vec![false; nodes.len()];
        let mut hoisted: Vec<ExprId> = Vec::new();
        let mut stack = roots;
        while let Some(id) = stack.pop() {
            if self.is_leaf(id, false) || seen[id.idx()] {
                continue;
            }
            seen[id.idx()] = true;
            if sys.arena.is_static(id) {
                hoisted.push(id);
            } else {
                let nd = self.node(id);
                let (k, m) = kids(nd);
                stack.extend_from_slice(&k[..m]);
            }
        }
        hoisted.sort();
        self.cache = vec![NONE; nodes.len()];
        for (k, &id) in hoisted.iter().enumerate() {
            self.cache[id.idx()] = k as u32;
        }
        self.cache_nodes = hoisted;
    }

    pub(super) fn node(&self, id: ExprId) -> Node {
        self.sys.arena.node(id)
    }

    /// A leaf: a constant, a symbol, or (in the per-evaluation functions,
    /// `use_cache`) a hoisted node.
    pub(super) fn is_leaf(&self, id: ExprId, use_cache: bool) -> bool {
        matches!(self.node(id), Node::Const(_) | Node::Sym(_))
            || (use_cache && self.cache[id.idx()] != NONE)
    }

    /// The cache slot of a hoisted node, in the per-evaluation functions.
    pub(super) fn cached(&self, id: ExprId, use_cache: bool) -> Option<usize> {
        if use_cache && self.cache[id.idx()] != NONE {
            Some(self.cache[id.idx()] as usize)
        } else {
            None
        }
    }

    /// References from a parent to its children, with multiplicity (an
    /// operand of `x^2` is read twice).
    pub(super) fn child_refs(&self, id: ExprId) -> ([(ExprId, u32); 3], usize) {
        match self.node(id) {
            Node::F2(F2::Pow, a, b) => match self.sys.arena.as_const(b) {
                Some(c) => {
                    let m = if c == 2.0 {
                        2
                    } else if c == 3.0 {
                        3
                    } else {
                        1
                    };
                    ([(a, m); 3], 1)
                }
                None => ([(a, 1), (b, 1), (b, 1)], 2),
            },
            n => {
                let (k, m) = kids(n);
                (k.map(|c| (c, 1)), m)
            }
        }
    }

    pub(super) fn is_comparison(&self, id: ExprId) -> bool {
        matches!(
            self.node(id),
            Node::F2(F2::Lt | F2::Le | F2::Eq | F2::Ne, _, _)
        )
    }
}
