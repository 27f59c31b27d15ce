//! Phase 1: residuals affine in their unknown, or odd power laws of it (`power_law`), are solved
//! symbolically; the others are ordered into scalar and coupled Newton blocks.

use super::*;

use super::finish::{PendingResidual, Roots};

impl Deriver<'_> {
    /// Solve the residuals affine in their unknown and substitute the
    /// solutions into `roots`; the rest are returned for Newton's method,
    /// with the energy variables g of the derivative-causality elements.
    pub(super) fn solve_affine_residuals(
        &mut self,
        lam_ids: &[u32],
        roots: &mut Roots,
    ) -> (Vec<PendingResidual>, Vec<ExprId>) {
        let mut solved: FxHashMap<Sym, ExprId> = FxHashMap::default();
        let mut newton_raw: Vec<PendingResidual> = Vec::new();
        let residuals = std::mem::take(&mut self.residuals);
        for r in residuals {
            let z = Sym::Unknown(r.unknown);
            let rr = self.a.subst(r.residual, &solved);
            if self.is_unknown_in(rr, lam_ids) {
                self.errors.push(
                    Diagnostic::error(
                        codes::LOOP_THROUGH_DERIVATIVE_STORAGE,
                        format!("{}: the loop involves a storage element in derivative causality", r.name),
                        r.span,
                    )
                    .with_help("add a compliance or inertia to break the loop, or reorder the model so the storage elements get integral causality"),
                );
                continue;
            }
            let dr = self.a.diff(rr, z);
            let affine = !self.a.depends_on(dr, &|s| s == z);
            let zero_dr = self.a.as_const(dr) == Some(0.0);
            if zero_dr {
                self.errors.push(
                    Diagnostic::error(
                        codes::LOOP_UNDETERMINED,
                        format!("{}: the equation does not determine the unknown", r.name),
                        r.span,
                    )
                    .with_help(
                        "the loop is singular: check for redundant sources or a zero resistance",
                    ),
                );
                continue;
            }
            let solution = if affine {
                let zero = self.a.num(0.0);
                let mut m0 = FxHashMap::default();
                m0.insert(z, zero);
                let r0 = self.a.subst(rr, &m0);
                let nr0 = self.a.neg(r0);
                Some(self.a.div(nr0, dr))
            } else {
                self.invert_power_law(rr, z)
            };
            if let Some(sol) = solution {
                let mut one = FxHashMap::default();
                one.insert(z, sol);
                let mut keys: Vec<Sym> = solved.keys().copied().collect();
                keys.sort();
                for k in keys {
                    let v = solved[&k];
                    let v2 = self.a.subst(v, &one);
                    solved.insert(k, v2);
                }
                for nr in newton_raw.iter_mut() {
                    nr.1 = self.a.subst(nr.1, &one);
                }
                solved.insert(z, sol);
            } else {
                newton_raw.push((r.unknown, rr, r.name, r.span));
            }
        }
        for d in roots.derivs.iter_mut() {
            *d = self.a.subst(*d, &solved);
        }
        for o in roots.outputs.iter_mut() {
            o.expr = self.a.subst(o.expr, &solved);
        }
        for x in roots.named.exprs_mut() {
            *x = self.a.subst(*x, &solved);
        }
        if let Some((s, p, d)) = roots.energy.as_mut() {
            *s = self.a.subst(*s, &solved);
            *p = self.a.subst(*p, &solved);
            *d = self.a.subst(*d, &solved);
        }
        let gs: Vec<ExprId> = self
            .lambdas
            .iter()
            .map(|l| l.g)
            .collect::<Vec<_>>()
            .into_iter()
            .map(|g| self.a.subst(g, &solved))
            .collect();
        (newton_raw, gs)
    }

    /// Newton unknowns, ordered so each depends only on earlier ones: the
    /// first residual (in the order found) whose other unknowns are all
    /// solved is next; when none is, the first group that reads only
    /// itself and solved ones is a coupled block. Each residual's reads
    /// are found once, and a count of its unsolved ones says when it is
    /// ready (asking every remaining residual again at every pick made
    /// this cubic in the number of loops).
    pub(super) fn order_newton_blocks(
        &mut self,
        newton_raw: Vec<PendingResidual>,
    ) -> (Vec<NewtonBlock>, Vec<CoupledBlock>) {
        let newton_ids: Vec<u32> = newton_raw.iter().map(|n| n.0).collect();
        let mut newton: Vec<NewtonBlock> = Vec::new();
        let mut coupled: Vec<CoupledBlock> = Vec::new();
        use std::collections::BTreeSet;
        let at: FxHashMap<u32, usize> = newton_ids
            .iter()
            .enumerate()
            .map(|(i, &k)| (k, i))
            .collect();
        let roots: Vec<ExprId> = newton_raw.iter().map(|n| n.1).collect();
        let mut pending = vec![0usize; newton_raw.len()];
        let mut readers: Vec<Vec<usize>> = vec![Vec::new(); newton_raw.len()];
        for (i, syms) in self.a.symbols_each(&roots).into_iter().enumerate() {
            for sym in syms {
                if let Sym::Unknown(u) = sym {
                    if let Some(&j) = at.get(&u) {
                        if j != i {
                            pending[i] += 1;
                            readers[j].push(i);
                        }
                    }
                }
            }
        }
        let mut remaining: BTreeSet<usize> = (0..newton_raw.len()).collect();
        let mut ready: BTreeSet<usize> = remaining
            .iter()
            .copied()
            .filter(|&i| pending[i] == 0)
            .collect();
        let mut raw: Vec<Option<(u32, ExprId, String, Span)>> =
            newton_raw.into_iter().map(Some).collect();
        let solved = |i: usize,
                      remaining: &BTreeSet<usize>,
                      pending: &mut Vec<usize>,
                      ready: &mut BTreeSet<usize>| {
            for &r in &readers[i] {
                pending[r] -= 1;
                if pending[r] == 0 && remaining.contains(&r) {
                    ready.insert(r);
                }
            }
        };
        while !remaining.is_empty() {
            if let Some(i) = ready.pop_first() {
                remaining.remove(&i);
                let (k, r, name, span) = raw[i].take().expect("each residual once");
                let z = Sym::Unknown(k);
                let dr = self.a.diff(r, z);
                let guess = self.a.num(0.0);
                newton.push(NewtonBlock {
                    unknown: k,
                    residual: r,
                    dresidual: dr,
                    guess,
                    name,
                    span,
                });
                solved(i, &remaining, &mut pending, &mut ready);
            } else {
                // every remaining residual reads another remaining
                // unknown: solve the first group that reads only
                // itself (and earlier blocks) together
                let order: Vec<usize> = remaining.iter().copied().collect();
                let rest: Vec<(u32, ExprId, String, Span)> = order
                    .iter()
                    .map(|&i| raw[i].clone().expect("a remaining residual"))
                    .collect();
                let group = self.coupled_group(&rest);
                let block = self.coupled_block(&rest, &group, newton.len());
                for &g in &group {
                    let i = order[g];
                    remaining.remove(&i);
                    raw[i] = None;
                }
                for &g in &group {
                    solved(order[g], &remaining, &mut pending, &mut ready);
                }
                coupled.push(block);
            }
        }
        (newton, coupled)
    }
}
