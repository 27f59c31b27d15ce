//! Coupled algebraic loops: grouping mutually dependent unknowns into a block, its structure and sensitivities.

use super::*;

/// Largest coupled block whose sensitivities dz/dx are derived in closed
/// form (Cramer's rule on ∂R/∂z); larger blocks leave the model without an
/// analytic Jacobian (the runtime then uses finite differences).
pub(super) const MAX_CRAMER: usize = 3;

impl Deriver<'_> {
    /// The first group of mutually dependent unknowns among `remaining`
    /// (each `(unknown, residual, name, span)`) that reads no other remaining
    /// unknown: a sink strongly connected component of the graph "residual k
    /// reads unknown j". Indices into `remaining`, ascending.
    pub(super) fn coupled_group(&self, remaining: &[(u32, ExprId, String, Span)]) -> Vec<usize> {
        let r = remaining.len();
        let pos: FxHashMap<u32, usize> = remaining
            .iter()
            .enumerate()
            .map(|(i, x)| (x.0, i))
            .collect();
        let roots: Vec<ExprId> = remaining.iter().map(|x| x.1).collect();
        let reads: Vec<Vec<usize>> = self
            .a
            .symbols_each(&roots)
            .into_iter()
            .map(|syms| {
                syms.into_iter()
                    .filter_map(|s| match s {
                        Sym::Unknown(u) => pos.get(&u).copied(),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        // reach[i]: the unknowns residual i reads, directly or through others
        let reach: Vec<Vec<bool>> = (0..r)
            .map(|i| {
                let mut seen = vec![false; r];
                let mut stack = vec![i];
                while let Some(k) = stack.pop() {
                    for &j in &reads[k] {
                        if !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
                seen
            })
            .collect();
        for (i, ri) in reach.iter().enumerate() {
            // i's component: the unknowns that reach i back
            let comp: Vec<usize> = (0..r)
                .filter(|&j| j == i || (ri[j] && reach[j][i]))
                .collect();
            if (0..r).all(|j| !ri[j] || comp.contains(&j)) {
                return comp;
            }
        }
        // unreachable (a finite graph has a sink component); solve all together
        (0..r).collect()
    }

    /// The coupled block of `remaining[group]`, solved before the scalar
    /// block `before`.
    pub(super) fn coupled_block(
        &mut self,
        remaining: &[(u32, ExprId, String, Span)],
        group: &[usize],
        before: usize,
    ) -> CoupledBlock {
        let unknowns: Vec<u32> = group.iter().map(|&i| remaining[i].0).collect();
        let residuals: Vec<ExprId> = group.iter().map(|&i| remaining[i].1).collect();
        let mut jacobian = Vec::with_capacity(group.len() * group.len());
        for &r in &residuals {
            for &u in &unknowns {
                let d = self.a.diff(r, Sym::Unknown(u));
                jacobian.push(d);
            }
        }
        let zero = self.a.num(0.0);
        CoupledBlock {
            unknowns,
            residuals,
            jacobian,
            guesses: vec![zero; group.len()],
            names: group.iter().map(|&i| remaining[i].2.clone()).collect(),
            spans: group.iter().map(|&i| remaining[i].3).collect(),
            before,
        }
    }

    /// The structural nonzeros `(i, j)` of ∂f/∂x from the symbols each
    /// derivative reads (`deriv_syms`): its states, directly or through the
    /// unknowns of the blocks
    /// (an unknown reads what its block's residuals read, the unknowns of
    /// earlier blocks included). Rows ascending, columns ascending in each.
    pub(super) fn structural_pattern(
        &self,
        deriv_syms: &[Vec<Sym>],
        newton: &[NewtonBlock],
        coupled: &[CoupledBlock],
    ) -> Vec<(usize, usize)> {
        // the states each unknown depends on, sorted
        let mut reads: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
        let states_of = |syms: &[Sym], reads: &FxHashMap<u32, Vec<u32>>, out: &mut Vec<u32>| {
            for s in syms {
                match s {
                    Sym::State(j) => out.push(*j),
                    Sym::Unknown(k) => {
                        if let Some(r) = reads.get(k) {
                            out.extend_from_slice(r);
                        }
                    }
                    _ => {}
                }
            }
        };
        let before: Vec<usize> = coupled.iter().map(|c| c.before).collect();
        for b in block_order(newton.len(), &before) {
            let (unknowns, residuals): (Vec<u32>, Vec<ExprId>) = match b {
                BlockRef::Scalar(k) => (vec![newton[k].unknown], vec![newton[k].residual]),
                BlockRef::Coupled(c) => (coupled[c].unknowns.clone(), coupled[c].residuals.clone()),
            };
            let mut dep = Vec::new();
            for syms in self.a.symbols_each(&residuals) {
                states_of(&syms, &reads, &mut dep);
            }
            dep.sort_unstable();
            dep.dedup();
            for u in unknowns {
                reads.insert(u, dep.clone());
            }
        }
        let mut pattern = Vec::new();
        let mut cols = Vec::new();
        for (i, syms) in deriv_syms.iter().enumerate() {
            cols.clear();
            states_of(syms, &reads, &mut cols);
            cols.sort_unstable();
            cols.dedup();
            pattern.extend(cols.iter().map(|&j| (i, j as usize)));
        }
        pattern
    }

    /// dz/dx_j and dz/dt of a coupled block by implicit differentiation,
    /// ∂R/∂z · dz = −(∂R/∂x + Σ ∂R/∂z_e · dz_e) over the earlier unknowns
    /// z_e, solved by Cramer's rule; appended to `solved_u`, `dz` (sparse
    /// rows, as in [`Deriver::finish`]), `dzdt`. False (empty rows and NaN
    /// for dz/dt: the Jacobian is not used) for a block larger than
    /// [`MAX_CRAMER`].
    pub(super) fn coupled_sensitivities(
        &mut self,
        blk: &CoupledBlock,
        solved_u: &mut Vec<u32>,
        solved_at: &FxHashMap<u32, usize>,
        dz: &mut Vec<Vec<(u32, ExprId)>>,
        dzdt: &mut Vec<ExprId>,
    ) -> bool {
        let n = self.states.len();
        let m = blk.unknowns.len();
        if m > MAX_CRAMER {
            let nan = self.a.num(f64::NAN);
            for &u in &blk.unknowns {
                solved_u.push(u);
                dz.push(Vec::new());
                dzdt.push(nan);
            }
            return false;
        }
        let zero = self.a.num(0.0);
        // each residual's symbols by a walk of its own size (one array of
        // the arena per block would be quadratic in the number of blocks)
        let per: Vec<(Vec<u32>, Vec<usize>)> = blk
            .residuals
            .iter()
            .map(|&r| split_syms(&self.a.symbols(&[r]), solved_at))
            .collect();
        let states: Vec<u32> = per.iter().flat_map(|p| p.0.iter().copied()).collect();
        let mut earlier: Vec<usize> = per.iter().flat_map(|p| p.1.iter().copied()).collect();
        earlier.sort_unstable();
        earlier.dedup();
        let cols = sensitivity_columns(&states, earlier.iter().map(|&e| &dz[e]), n);
        // ∂R_r/∂z_e of each residual, built at the first column
        let mut dre: Vec<Vec<ExprId>> = vec![Vec::new(); m];
        let mut column = |a: &mut Arena, s: Sym, prev: &dyn Fn(usize) -> Option<ExprId>| {
            let mut rhs = Vec::with_capacity(m);
            for (ri, &r) in blk.residuals.iter().enumerate() {
                let acc = chain_rule(a, r, s, &per[ri].1, solved_u, &mut dre[ri], prev);
                rhs.push(a.neg(acc));
            }
            solve_small(a, &blk.jacobian, &rhs, m)
        };
        let mut rows: Vec<Vec<(u32, ExprId)>> = vec![Vec::new(); m];
        for &j in &cols {
            let sol = column(&mut self.a, Sym::State(j), &|e| entry(&dz[e], j));
            for (row, x) in rows.iter_mut().zip(sol) {
                if x != zero {
                    row.push((j, x));
                }
            }
        }
        let t_sol = column(&mut self.a, Sym::Time, &|e| Some(dzdt[e]));
        for ((&u, row), t) in blk.unknowns.iter().zip(rows).zip(t_sol) {
            solved_u.push(u);
            dz.push(row);
            dzdt.push(t);
        }
        true
    }
}
