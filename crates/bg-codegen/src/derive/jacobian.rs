//! Phase 3: the analytic Jacobian, by the chain rule through the Newton unknowns (sparse sensitivities dz/dx).

use super::*;

/// The analytic Jacobian entries `(row, column, ∂f_row/∂x_column)` (none with
/// a coupled block too large for closed-form sensitivities), the structural
/// pattern in that case, and ∂f/∂t.
type JacobianParts = (
    Option<Vec<(usize, usize, ExprId)>>,
    Option<Vec<(usize, usize)>>,
    Vec<ExprId>,
);

impl Deriver<'_> {
    /// Jacobian (analytic; chain rule through the Newton unknowns).
    /// The sensitivities dz_k/dx_j are sparse: a residual reads a few
    /// states and a few earlier unknowns, so row k holds only the states
    /// it reaches, in increasing j. (Dense rows, every block against
    /// every state and every earlier unknown, made this cubic in the
    /// size of a model with a nonlinear loop per cell.) The expressions
    /// are built in the order the dense loops built them, skipping only
    /// terms that are zero, which build no node: the arena, and so the
    /// emitted code, is the same.
    // indices run over states and Newton blocks together (dz[m][j]); ranges read best
    #[allow(clippy::needless_range_loop)]
    pub(super) fn jacobian(
        &mut self,
        derivs: &[ExprId],
        newton: &[NewtonBlock],
        coupled: &[CoupledBlock],
    ) -> JacobianParts {
        let n = self.states.len();
        // every unknown in the order solved, with dz/dx_j and dz/dt
        let mut solved_u: Vec<u32> = Vec::new();
        let mut dz: Vec<Vec<(u32, ExprId)>> = Vec::new(); // (j, dz_k/dx_j), j increasing
        let mut dzdt: Vec<ExprId> = Vec::new();
        // position in solved_u of each unknown solved so far
        let mut solved_at: FxHashMap<u32, usize> = FxHashMap::default();
        let mut has_jacobian = true;
        let before: Vec<usize> = coupled.iter().map(|c| c.before).collect();
        let zero = self.a.num(0.0);
        let newton_syms = self
            .a
            .symbols_each(&newton.iter().map(|b| b.residual).collect::<Vec<_>>());
        for blk_ref in block_order(newton.len(), &before) {
            let k = match blk_ref {
                BlockRef::Scalar(k) => k,
                BlockRef::Coupled(c) => {
                    let from = solved_u.len();
                    has_jacobian &= self.coupled_sensitivities(
                        &coupled[c],
                        &mut solved_u,
                        &solved_at,
                        &mut dz,
                        &mut dzdt,
                    );
                    for (m, &u) in solved_u.iter().enumerate().skip(from) {
                        solved_at.insert(u, m);
                    }
                    continue;
                }
            };
            let blk = &newton[k];
            let (states, earlier) = split_syms(&newton_syms[k], &solved_at);
            let cols = sensitivity_columns(&states, earlier.iter().map(|&m| &dz[m]), n);
            let mut drm: Vec<ExprId> = Vec::with_capacity(earlier.len());
            let mut row = Vec::with_capacity(cols.len());
            for &j in &cols {
                let acc = chain_rule(
                    &mut self.a,
                    blk.residual,
                    Sym::State(j),
                    &earlier,
                    &solved_u,
                    &mut drm,
                    |m| entry(&dz[m], j),
                );
                let q = self.a.div(acc, blk.dresidual);
                let q = self.a.neg(q);
                if q != zero {
                    row.push((j, q));
                }
            }
            let acc = chain_rule(
                &mut self.a,
                blk.residual,
                Sym::Time,
                &earlier,
                &solved_u,
                &mut drm,
                |m| Some(dzdt[m]),
            );
            let q = self.a.div(acc, blk.dresidual);
            dzdt.push(self.a.neg(q));
            dz.push(row);
            solved_at.insert(blk.unknown, solved_u.len());
            solved_u.push(blk.unknown);
        }
        let mut jac = Vec::new();
        let mut dfdt = Vec::new();
        let all_syms = self.a.symbols_each(derivs);
        for (i, &d) in derivs.iter().enumerate() {
            let syms = &all_syms[i];
            // the walks below visit only the nodes that depend on the symbol
            self.a.diff_focus(d, syms);
            let (states, dz_dep) = split_syms(syms, &solved_at);
            let cols = if dz_dep.is_empty() {
                states
            } else {
                sensitivity_columns(&states, dz_dep.iter().map(|&k| &dz[k]), n)
            };
            let mut dd: Vec<ExprId> = Vec::with_capacity(dz_dep.len());
            for &j in &cols {
                let e = chain_rule(
                    &mut self.a,
                    d,
                    Sym::State(j),
                    &dz_dep,
                    &solved_u,
                    &mut dd,
                    |k| entry(&dz[k], j),
                );
                if e != zero {
                    jac.push((i, j as usize, e));
                }
            }
            let et = chain_rule(
                &mut self.a,
                d,
                Sym::Time,
                &dz_dep,
                &solved_u,
                &mut dd,
                |k| Some(dzdt[k]),
            );
            dfdt.push(et);
        }
        self.a.diff_unfocus();
        let mut jacobian_pattern = None;
        if !has_jacobian {
            // the sensitivities of a large coupled block are not derived,
            // but where each derivative can depend on is known
            dfdt.clear();
            jacobian_pattern = Some(self.structural_pattern(&all_syms, newton, coupled));
        }
        (has_jacobian.then_some(jac), jacobian_pattern, dfdt)
    }
}

/// `∂f/∂s + Σ_e ∂f/∂z_e · prev(e)` over the solved unknowns z_e that f
/// reads (`earlier`, positions in `solved_u`): one column of the chain rule,
/// with `prev(e)` the sensitivity dz_e/ds (None where it is zero). The
/// derivatives ∂f/∂z_e are built at the first column and kept in `df_dz`
/// for the others, in the order the dense loops built them, each before
/// its product (the arena's order, and so the output, is theirs).
pub(super) fn chain_rule(
    a: &mut Arena,
    f: ExprId,
    s: Sym,
    earlier: &[usize],
    solved_u: &[u32],
    df_dz: &mut Vec<ExprId>,
    prev: impl Fn(usize) -> Option<ExprId>,
) -> ExprId {
    let mut acc = a.diff(f, s);
    for (x, &e) in earlier.iter().enumerate() {
        if df_dz.len() == x {
            df_dz.push(a.diff(f, Sym::Unknown(solved_u[e])));
        }
        if let Some(p) = prev(e) {
            let t = a.mul(df_dz[x], p);
            acc = a.add(acc, t);
        }
    }
    acc
}

/// The states of `syms` (in its order) and the positions, increasing, of
/// its unknowns solved so far (`solved_at`).
pub(super) fn split_syms(
    syms: &[Sym],
    solved_at: &FxHashMap<u32, usize>,
) -> (Vec<u32>, Vec<usize>) {
    let mut states = Vec::new();
    let mut earlier = Vec::new();
    for s in syms {
        match *s {
            Sym::State(j) => states.push(j),
            Sym::Unknown(u) => {
                if let Some(&m) = solved_at.get(&u) {
                    earlier.push(m);
                }
            }
            _ => {}
        }
    }
    earlier.sort_unstable();
    (states, earlier)
}

/// The columns where a sensitivity can be nonzero, increasing: `states` and
/// those of the `rows` it reads, and column 0 (where the dense loops built
/// the derivatives by the earlier unknowns first; kept for the arena's
/// order) when there are states at all.
pub(super) fn sensitivity_columns<'r>(
    states: &[u32],
    rows: impl Iterator<Item = &'r Vec<(u32, ExprId)>>,
    n: usize,
) -> Vec<u32> {
    let mut cols: Vec<u32> = states.to_vec();
    for r in rows {
        cols.extend(r.iter().map(|e| e.0));
    }
    if n > 0 {
        cols.push(0);
    }
    cols.sort_unstable();
    cols.dedup();
    cols
}

/// Entry `j` of a sparse row (increasing columns).
pub(super) fn entry(row: &[(u32, ExprId)], j: u32) -> Option<ExprId> {
    row.binary_search_by_key(&j, |e| e.0).ok().map(|k| row[k].1)
}
