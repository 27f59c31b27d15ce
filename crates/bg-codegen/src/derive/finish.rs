//! The resolution after the bond variables are built: runs the phases in order and assembles the [`EquationSystem`].

use super::*;

/// The expressions every resolution phase rewrites: the state derivatives,
/// the outputs, the named variables and the energy terms.
pub(super) struct Roots {
    pub(super) derivs: Vec<ExprId>,
    pub(super) outputs: Vec<Named>,
    pub(super) named: NamedList,
    pub(super) energy: Option<(ExprId, ExprId, ExprId)>,
}

/// A residual left for Newton's method: `(unknown, residual, name, span)`.
pub(super) type PendingResidual = (u32, ExprId, String, Span);

impl Deriver<'_> {
    pub(super) fn is_unknown_in(&self, e: ExprId, set: &[u32]) -> bool {
        self.a
            .depends_on(e, &|s| matches!(s, Sym::Unknown(k) if set.contains(&k)))
    }

    /// Resolve loops and derivative causality, derive the Jacobian and the
    /// discontinuity times, and hand the system on with the problems found.
    pub(super) fn finish(mut self) -> (EquationSystem, Vec<Diagnostic>) {
        let lam_ids: Vec<u32> = self.lambdas.iter().map(|l| l.unknown).collect();
        let mut derivs: Vec<ExprId> = self.derivs.iter().map(|d| d.unwrap_or(ExprId(0))).collect();
        if self.derivs.iter().any(|d| d.is_none()) {
            // a storage element with no bond: structural checks should have caught it
            let zero = self.a.num(0.0);
            for (i, d) in self.derivs.iter().enumerate() {
                if d.is_none() {
                    derivs[i] = zero;
                }
            }
        }

        let mut roots = Roots {
            derivs,
            outputs: std::mem::take(&mut self.outputs_tmp),
            named: std::mem::take(&mut self.named),
            energy: self.energy_tmp.take(),
        };
        let (newton_raw, gs) = self.solve_affine_residuals(&lam_ids, &mut roots);
        let newton_ids: Vec<u32> = newton_raw.iter().map(|n| n.0).collect();
        let (newton, mut coupled) = self.order_newton_blocks(newton_raw);
        let derivative = self.eliminate_derivative_causality(
            gs,
            &lam_ids,
            &newton_ids,
            &mut roots,
            newton.len(),
            &mut coupled,
        );
        let Roots {
            derivs,
            outputs,
            named,
            energy,
        } = roots;
        let (jac, jacobian_pattern, dfdt) = self.jacobian(&derivs, &newton, &coupled);
        let disc = self.discontinuities(&derivs, &outputs);

        let params = self
            .m
            .params
            .iter()
            .map(|p| ParamInfo {
                name: p.name.clone(),
                value: p.value,
                unit: p.unit.clone(),
                doc: p.doc.clone(),
                derived: p.expr.is_some(),
                span: p.span,
            })
            .collect();
        let energy = energy.map(|(stored, supplied, dissipated)| EnergyExprs {
            stored,
            supplied,
            dissipated,
            complete: self.energy_complete,
        });
        let errors = std::mem::take(&mut self.errors);
        let sys = EquationSystem {
            name: self.m.name.clone(),
            arena: self.a,
            states: self.states,
            params,
            newton,
            coupled,
            derivs,
            outputs,
            named,
            jacobian: jac,
            jacobian_pattern,
            dfdt,
            energy,
            discontinuities: disc,
            derivative,
            sim: self.m.sim.clone(),
        };
        (sys, errors)
    }
}
