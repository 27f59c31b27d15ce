//! Compiling a system: the build of every program and segment (hoist, Newton blocks, rhs, outputs, Jacobian, energy).

use super::*;

impl<'a> Builder<'a> {
    pub(super) fn new(sys: &'a EquationSystem, opts: Options) -> Self {
        let nodes = sys.arena.nodes();
        let len = nodes.len();
        Builder {
            sys,
            opts,
            nodes,
            reg: vec![u32::MAX; len],
            flags: vec![0; len],
            stack: Vec::new(),
            seen: Vec::new(),
        }
    }

    pub(super) fn all_roots(&self) -> Vec<ExprId> {
        let s = self.sys;
        // sized at once: grown by doubling it copied megabytes at 100,000
        // cells (a million roots)
        let cap = s.states.len()
            + 3 * s.newton.len()
            + s.coupled
                .iter()
                .map(|b| b.guesses.len() + b.residuals.len() + b.jacobian.len())
                .sum::<usize>()
            + s.derivs.len()
            + s.outputs.len()
            + s.jacobian.as_ref().map_or(0, |j| j.len() + s.dfdt.len())
            + 3
            + s.discontinuities.len();
        let mut roots: Vec<ExprId> = Vec::with_capacity(cap);
        roots.extend(s.states.iter().map(|x| x.init));
        for b in &s.newton {
            roots.extend([b.guess, b.residual, b.dresidual]);
        }
        for b in &s.coupled {
            roots.extend(b.guesses.iter().chain(&b.residuals).chain(&b.jacobian));
        }
        roots.extend(&s.derivs);
        roots.extend(s.outputs.iter().map(|o| o.expr));
        if let Some(j) = &s.jacobian {
            roots.extend(j.iter().map(|e| e.2));
            roots.extend(&s.dfdt);
        }
        if let Some(e) = s.energy.as_ref().filter(|_| self.opts.energy) {
            roots.extend([e.stored, e.supplied, e.dissipated]);
        }
        roots.extend(&s.discontinuities);
        roots
    }

    pub(super) fn build(mut self, params_in: &[f64]) -> Compiled {
        let sys = self.sys;
        let len = self.nodes.len();
        let n = sys.states.len();
        let roots = self.all_roots();

        // Register layout: the states, time, the unknowns, the parameters,
        // then the other leaves (constants, and NaN for a state or unknown
        // without a slot), then the hoisted (parameter-only) operations and
        // the others, each group in id order. Two passes over the nodes
        // (there were seven; at 100,000 cells each streams 40 MB): the
        // first, backward, marks what the roots reach and counts uses (ids
        // are topological, so a node's reach is final when the pass comes
        // to it) and places the leaves; the second, forward, the operations.
        let time_reg = n as u32;
        let mut next = n as u32 + 1;
        let unknown_regs: Vec<(u32, u32)> = sys
            .newton
            .iter()
            .map(|b| b.unknown)
            .chain(sys.coupled.iter().flat_map(|b| b.unknowns.iter().copied()))
            .map(|u| {
                let r = next;
                next += 1;
                (u, r)
            })
            .collect();
        // looked up per unknown node: a map (a search of the list per node
        // was quadratic in the number of Newton blocks)
        let mut unknown_reg: FxHashMap<u32, u32> = FxHashMap::default();
        for &(u, r) in &unknown_regs {
            unknown_reg.entry(u).or_insert(r);
        }
        let param_base = next;
        let mut n_params = sys.params.len();
        // the leaves that take a register after the parameters, newest first
        let mut fresh: Vec<u32> = Vec::new();
        let mut n_static = 0usize;
        // reached = used once at least (a root or a reached node's child):
        // the USED bit, where an array of its own streamed another byte per
        // node and faulted in its pages
        for &r in &roots {
            count_use(&mut self.flags[r.idx()]);
        }
        for i in (0..len).rev() {
            if self.flags[i] & USED == 0 {
                continue;
            }
            let node = self.nodes[i];
            let flags = &mut self.flags;
            children(node, |c| count_use(&mut flags[c.idx()]));
            if !matches!(node, Node::Const(_) | Node::Sym(_)) && !self.is_static(i) {
                // a dynamic operation: its register comes in the second pass
                continue;
            }
            self.flags[i] |= HELD;
            self.reg[i] = match node {
                Node::Sym(Sym::State(j)) if (j as usize) < n => j,
                Node::Sym(Sym::Time) => time_reg,
                Node::Sym(Sym::Param(p)) => {
                    n_params = n_params.max(p as usize + 1);
                    param_base + p
                }
                Node::Sym(Sym::Unknown(u)) => match unknown_reg.get(&u) {
                    Some(&r) => r,
                    None => {
                        fresh.push(i as u32);
                        continue;
                    }
                },
                Node::Const(_) | Node::Sym(_) => {
                    fresh.push(i as u32);
                    continue;
                }
                _ => {
                    n_static += 1;
                    continue;
                }
            };
        }
        next = param_base + n_params as u32;
        let mut consts: Vec<(u32, f64)> = Vec::new();
        // unknowns without a Newton block (should not occur) read a NaN register
        let mut nan_regs: Vec<u32> = Vec::new();
        for &i in fresh.iter().rev() {
            let i = i as usize;
            self.reg[i] = next;
            match self.nodes[i] {
                Node::Const(b) => consts.push((next, f64::from_bits(b))),
                _ => nan_regs.push(next),
            }
            next += 1;
        }
        // the operations: hoisted ones first, then the dynamic ones
        let mut hoist_nodes = Vec::with_capacity(n_static);
        let mut next_dyn = next + n_static as u32;
        for i in 0..len {
            let f = self.flags[i];
            if f & USED != 0 && self.reg[i] == u32::MAX {
                if f & HELD != 0 {
                    self.reg[i] = next;
                    next += 1;
                    hoist_nodes.push(i);
                } else {
                    self.reg[i] = next_dyn;
                    next_dyn += 1;
                }
            }
        }
        next = next_dyn;

        // hoist program
        let hoist = self.emit(&hoist_nodes);

        // Newton blocks
        let mut newton = Vec::new();
        let mut coupled = Vec::new();
        let order = sys.blocks();
        for &blk in &order {
            let k = match blk {
                BlockRef::Scalar(k) => k,
                BlockRef::Coupled(c) => {
                    let prog = self.coupled_prog(&sys.coupled[c], &unknown_reg);
                    coupled.push(prog);
                    continue;
                }
            };
            let b = &sys.newton[k];
            let list = self.collect(&[b.guess, b.residual, b.dresidual]);
            let z_sym = b.unknown;
            let (pre_nodes, iter_nodes) =
                self.split_dep(&list, |n| n == Node::Sym(Sym::Unknown(z_sym)));
            newton.push(NewtonProg {
                name: b.name.clone(),
                z: unknown_regs[k].1,
                guess: self.reg[b.guess.idx()],
                res: self.reg[b.residual.idx()],
                dres: self.reg[b.dresidual.idx()],
                pre: self.emit(&pre_nodes),
                iter: self.emit(&iter_nodes),
            });
        }

        let init_roots: Vec<ExprId> = sys.states.iter().map(|s| s.init).collect();
        let init = self.segment(&init_roots, false);
        let rhs = self.segment(&sys.derivs, true);
        let out_roots: Vec<ExprId> = sys.outputs.iter().map(|o| o.expr).collect();
        let outputs = self.segment(&out_roots, true);
        let jac = sys.jacobian.as_ref().map(|j| {
            let roots: Vec<ExprId> = j.iter().map(|e| e.2).collect();
            let seg = self.segment(&roots, true);
            // sized at once: a filtered collect grows by doubling, copying
            // megabytes at 100,000 cells
            let mut entries = Vec::with_capacity(j.len());
            entries.extend(
                j.iter()
                    .zip(&seg.out)
                    .filter(|(e, _)| e.0 < n && e.1 < n)
                    .map(|(e, &r)| (e.0 * n + e.1, r)),
            );
            (seg.prog, entries)
        });
        let dfdt = (sys.jacobian.is_some() && sys.dfdt.len() == n).then(|| {
            let (at, roots) = sys.dfdt_nonzero();
            if roots.is_empty() {
                // autonomous between discontinuities (no walk over the DAG)
                return (Vec::new(), Vec::new());
            }
            let seg = self.segment(&roots, true);
            (seg.prog, at.into_iter().zip(seg.out).collect())
        });
        let energy = sys
            .energy
            .as_ref()
            .filter(|_| self.opts.energy)
            .map(|e| self.segment(&[e.stored, e.supplied, e.dissipated], true));
        let disc = sys
            .discontinuities
            .iter()
            .map(|d| self.reg[d.idx()])
            .collect();

        let mut params: Vec<f64> = sys.param_values();
        params.resize(n_params, f64::NAN);
        for (p, &v) in params.iter_mut().zip(params_in) {
            *p = v;
        }
        let mut regs = vec![f64::NAN; next as usize];
        for &(r, v) in &consts {
            regs[r as usize] = v;
        }
        for &r in &nan_regs {
            regs[r as usize] = f64::NAN;
        }
        let mut c = Compiled {
            name: sys.name.clone(),
            state_names: Names::new(sys.states.iter().map(|x| x.name.as_str())),
            output_names: Names::new(sys.outputs.iter().map(|x| x.name.as_str())),
            param_names: sys.params.iter().map(|p| p.name.clone()).collect(),
            param_derived: sys.params.iter().map(|p| p.derived).collect(),
            n,
            time_reg,
            param_base,
            params,
            tables: sys.arena.tables.clone(),
            hoist,
            init,
            newton,
            coupled,
            order,
            rhs,
            outputs,
            jac,
            dfdt,
            pattern: sys.jacobian_pattern.clone(),
            energy,
            disc,
            regs: RefCell::new(regs),
        };
        c.rehoist();
        c
    }
}
