//! Phase 2: derivative causality. λ of each storage element in derivative causality is eliminated: the coupled states' derivatives solve M(x) · ẋ_U = b(x), in closed form or as a coupled block.

use super::*;

use super::finish::Roots;

impl Deriver<'_> {
    /// Eliminate the λ unknowns from `roots`: `None` when no element is in
    /// derivative causality or the elimination failed (with an error).
    /// A system too large for Cramer's rule becomes a coupled block,
    /// solved after the `newton_len` scalar blocks.
    // indices run over states (gmat[k][j]); ranges read best
    #[allow(clippy::needless_range_loop)]
    pub(super) fn eliminate_derivative_causality(
        &mut self,
        gs: Vec<ExprId>,
        lam_ids: &[u32],
        newton_ids: &[u32],
        roots: &mut Roots,
        newton_len: usize,
        coupled: &mut Vec<CoupledBlock>,
    ) -> Option<DerivativeInfo> {
        let mut derivative = None;
        if !self.lambdas.is_empty() {
            let n = self.states.len();
            for (k, &g) in gs.iter().enumerate() {
                if self.is_unknown_in(g, lam_ids) || self.is_unknown_in(g, newton_ids) {
                    let node = self.m.node(self.lambdas[k].node);
                    self.errors.push(
                        Diagnostic::error(
                            codes::DERIVATIVE_CAUSALITY_FED_BY_LOOP,
                            format!(
                                "`{}` is in derivative causality, but its input depends on an algebraic loop or another derivative element",
                                self.m.name(node.name)
                            ),
                            node.span,
                        )
                        .with_label("in derivative causality")
                        .with_help(
                            "write its law in the direction that gives the stored quantity (`q = ...` for a C, `p = ...` for an I), or add a compliance or inertia so that it gets integral causality",
                        ),
                    );
                }
            }
            let depends_lam: Vec<bool> = roots
                .derivs
                .iter()
                .map(|&d| self.is_unknown_in(d, lam_ids))
                .collect();
            let mut gmat: Vec<Vec<ExprId>> = Vec::new();
            let mut gt: Vec<ExprId> = Vec::new();
            for &g in &gs {
                let row: Vec<ExprId> = (0..n)
                    .map(|j| self.a.diff(g, Sym::State(j as u32)))
                    .collect();
                gmat.push(row);
                gt.push(self.a.diff(g, Sym::Time));
            }
            let zero = self.a.num(0.0);
            let u: Vec<usize> = (0..n)
                .filter(|&j| depends_lam[j] && gmat.iter().any(|row| row[j] != zero))
                .collect();
            {
                let mut wsym = Vec::new();
                for _ in &u {
                    let (k, w) = self.unknown();
                    wsym.push((k, w));
                }
                // λ_k = Σ_j G_kj ẋ_j + ∂g/∂t, with ẋ_j = W_j for j in U
                let mut lam_expr = Vec::new();
                for (k, row) in gmat.iter().enumerate() {
                    let mut acc = gt[k];
                    for j in 0..n {
                        if row[j] == zero {
                            continue;
                        }
                        let xd = match u.iter().position(|&x| x == j) {
                            Some(p) => wsym[p].1,
                            None => roots.derivs[j],
                        };
                        let t = self.a.mul(row[j], xd);
                        acc = self.a.add(acc, t);
                    }
                    lam_expr.push(acc);
                }
                let mut lmap = FxHashMap::default();
                for (k, l) in self.lambdas.iter().enumerate() {
                    lmap.insert(Sym::Unknown(l.unknown), lam_expr[k]);
                }
                // residuals r_i = W_i − ẋ_i(λ(W))
                let mut amat = Vec::new();
                let mut bvec = Vec::new();
                let wids: Vec<u32> = wsym.iter().map(|w| w.0).collect();
                let mut zero_w = FxHashMap::default();
                for &(k, _) in &wsym {
                    zero_w.insert(Sym::Unknown(k), zero);
                }
                let mut ok = true;
                let mut residuals = Vec::with_capacity(u.len());
                for (i, &j) in u.iter().enumerate() {
                    let xd = self.a.subst(roots.derivs[j], &lmap);
                    let r = self.a.sub(wsym[i].1, xd);
                    residuals.push(r);
                    for &(k, _) in &wsym {
                        let a_il = self.a.diff(r, Sym::Unknown(k));
                        if self.is_unknown_in(a_il, &wids) {
                            ok = false;
                        }
                        amat.push(a_il);
                    }
                    let r0 = self.a.subst(r, &zero_w);
                    bvec.push(self.a.neg(r0));
                }
                if !ok {
                    let node = self.m.node(self.lambdas[0].node);
                    self.errors.push(
                        Diagnostic::error(
                            codes::NONLINEAR_ACCELERATIONS,
                            "the accelerations enter nonlinearly through derivative causality; not supported",
                            node.span,
                        )
                        .with_label("in derivative causality")
                        .with_help(
                            "add a compliance or an inertia beside this element so that it gets integral causality, or make the law it feeds linear in its input",
                        ),
                    );
                } else {
                    let symbolic = u.len() <= MAX_CRAMER;
                    // λ as it is substituted from here on, and the coupled
                    // derivatives' values
                    let (lsub, wval) = if symbolic {
                        // like terms, as a hand derivation collects them (the
                        // pendulum's centripetal terms cancel, sin² + cos² = 1)
                        for x in amat.iter_mut().chain(bvec.iter_mut()) {
                            *x = crate::collect::collect_terms(&mut self.a, *x);
                        }
                        let sol = solve_small(&mut self.a, &amat, &bvec, u.len());
                        let mut wmap = FxHashMap::default();
                        for (i, &(k, _)) in wsym.iter().enumerate() {
                            wmap.insert(Sym::Unknown(k), sol[i]);
                        }
                        let mut lfinal = FxHashMap::default();
                        for (k, l) in self.lambdas.iter().enumerate() {
                            let e = self.a.subst(lam_expr[k], &wmap);
                            lfinal.insert(Sym::Unknown(l.unknown), e);
                        }
                        (lfinal, sol)
                    } else {
                        // Beyond the closed form: the residuals r(W) = 0
                        // (linear in the coupled derivatives W) become a
                        // coupled block, solved at each evaluation after
                        // every other block (they may read the other loops'
                        // unknowns); Newton's method on it is one LU solve
                        // and a check. Its sensitivities, and so the
                        // analytic Jacobian, follow the block's size limit.
                        let span = self.m.node(self.lambdas[0].node).span;
                        coupled.push(CoupledBlock {
                            unknowns: wids.clone(),
                            residuals,
                            jacobian: amat.clone(),
                            guesses: vec![zero; u.len()],
                            names: u
                                .iter()
                                .map(|&j| format!("d/dt {}", self.states[j].name))
                                .collect(),
                            spans: vec![span; u.len()],
                            before: newton_len,
                        });
                        (lmap, wsym.iter().map(|w| w.1).collect())
                    };
                    for d in roots.derivs.iter_mut() {
                        *d = self.a.subst(*d, &lsub);
                    }
                    // The coupled states' derivatives are the solution itself
                    // (r_i = W_i − ẋ_i = 0 there): the same value as ẋ_i with
                    // λ substituted, without computing the balance again.
                    for (i, &j) in u.iter().enumerate() {
                        roots.derivs[j] = wval[i];
                    }
                    for o in roots.outputs.iter_mut() {
                        o.expr = self.a.subst(o.expr, &lsub);
                    }
                    for x in roots.named.exprs_mut() {
                        *x = self.a.subst(*x, &lsub);
                    }
                    if let Some((s, p, d)) = roots.energy.as_mut() {
                        *s = self.a.subst(*s, &lsub);
                        *p = self.a.subst(*p, &lsub);
                        *d = self.a.subst(*d, &lsub);
                    }
                    derivative = Some(DerivativeInfo {
                        elements: self.lambdas.iter().map(|l| l.node).collect(),
                        element_names: self
                            .lambdas
                            .iter()
                            .map(|l| self.m.node_name(l.node).to_string())
                            .collect(),
                        coupled_states: u.iter().map(|&j| self.states[j].name.clone()).collect(),
                        matrix: amat,
                        rhs: bvec,
                        symbolic,
                    });
                }
            }
        }
        derivative
    }
}

/// Solve A x = b (n ≤ 3, row-major A) symbolically by Cramer's rule.
pub(super) fn solve_small(a: &mut Arena, m: &[ExprId], b: &[ExprId], n: usize) -> Vec<ExprId> {
    let det = |a: &mut Arena, mm: &[ExprId]| -> ExprId { det_n(a, mm, n) };
    let d = det(a, m);
    (0..n)
        .map(|col| {
            let mut mc = m.to_vec();
            for row in 0..n {
                mc[row * n + col] = b[row];
            }
            let dc = det(a, &mc);
            a.div(dc, d)
        })
        .collect()
}

pub(super) fn det_n(a: &mut Arena, m: &[ExprId], n: usize) -> ExprId {
    match n {
        0 => a.num(1.0),
        1 => m[0],
        2 => {
            let x = a.mul(m[0], m[3]);
            let y = a.mul(m[1], m[2]);
            a.sub(x, y)
        }
        _ => {
            // 3x3 by cofactor expansion on the first row
            let mut acc = a.num(0.0);
            for c in 0..3 {
                let mut minor = Vec::with_capacity(4);
                for r in 1..3 {
                    for cc in 0..3 {
                        if cc != c {
                            minor.push(m[r * 3 + cc]);
                        }
                    }
                }
                let dm = det_n(a, &minor, 2);
                let t = a.mul(m[c], dm);
                acc = if c == 1 { a.sub(acc, t) } else { a.add(acc, t) };
            }
            acc
        }
    }
}
