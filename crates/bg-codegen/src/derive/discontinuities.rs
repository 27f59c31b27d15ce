//! Phase 4: discontinuity times, the comparisons of t with parameter-only expressions.

use super::*;

impl Deriver<'_> {
    /// Parameter-only expressions that t is compared with (or subtracted
    /// from) in the derivatives and outputs, each once, in DAG order.
    pub(super) fn discontinuities(&mut self, derivs: &[ExprId], outputs: &[Named]) -> Vec<ExprId> {
        let mut disc = Vec::new();
        let roots: Vec<ExprId> = derivs
            .iter()
            .copied()
            .chain(outputs.iter().map(|o| o.expr))
            .collect();
        let time = self.a.sym(Sym::Time);
        for id in self.a.topo(&roots) {
            let cand = match self.a.node(id) {
                Node::F2(F2::Lt | F2::Le, x, y) if x == time => Some(y),
                Node::F2(F2::Lt | F2::Le, x, y) if y == time => Some(x),
                Node::F2(F2::Sub, x, y) if x == time => Some(y),
                _ => None,
            };
            if let Some(c) = cand {
                let only_params = !self.a.depends_on(c, &|s| !matches!(s, Sym::Param(_)));
                if only_params && !disc.contains(&c) {
                    disc.push(c);
                }
            }
        }
        disc
    }
}
