//! Substitution of symbols and numeric evaluation of an expression.

use super::*;

impl Arena {
    /// Replace symbols by expressions (memoised per call).
    pub fn subst(&mut self, e: ExprId, map: &FxHashMap<Sym, ExprId>) -> ExprId {
        let mut memo: FxHashMap<ExprId, ExprId> = FxHashMap::default();
        self.subst_memo(e, map, &mut memo)
    }

    /// Substitution sharing a memo across several roots.
    pub fn subst_memo(
        &mut self,
        e: ExprId,
        map: &FxHashMap<Sym, ExprId>,
        memo: &mut FxHashMap<ExprId, ExprId>,
    ) -> ExprId {
        if map.is_empty() {
            return e;
        }
        let mut stack = vec![(e, false)];
        while let Some((n, expanded)) = stack.pop() {
            if memo.contains_key(&n) {
                continue;
            }
            if !expanded {
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !memo.contains_key(&c) {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            let r = match self.node(n) {
                Node::Const(_) => n,
                Node::Sym(s) => map.get(&s).copied().unwrap_or(n),
                Node::F1(f, a) => {
                    let a = memo[&a];
                    self.f1(f, a)
                }
                Node::F2(f, a, b) => {
                    let (a, b) = (memo[&a], memo[&b]);
                    self.f2(f, a, b)
                }
                Node::Select(c, a, b) => {
                    let (c, a, b) = (memo[&c], memo[&a], memo[&b]);
                    self.select(c, a, b)
                }
                Node::Table(t, a) => {
                    let a = memo[&a];
                    self.table(t, a)
                }
                Node::TableSlope(t, a) => {
                    let a = memo[&a];
                    self.intern(Node::TableSlope(t, a))
                }
            };
            memo.insert(n, r);
        }
        memo[&e]
    }

    /// Evaluate with a symbol lookup (reference semantics for tests and folding).
    pub fn eval(&self, e: ExprId, env: &dyn Fn(Sym) -> f64) -> f64 {
        let mut memo: FxHashMap<ExprId, f64> = FxHashMap::default();
        let mut stack = vec![(e, false)];
        while let Some((n, expanded)) = stack.pop() {
            if memo.contains_key(&n) {
                continue;
            }
            if !expanded {
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !memo.contains_key(&c) {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            let v = match self.node(n) {
                Node::Const(b) => f64::from_bits(b),
                Node::Sym(s) => env(s),
                Node::F1(f, a) => f1_eval(f, memo[&a]),
                Node::F2(f, a, b) => f2_eval(f, memo[&a], memo[&b]),
                Node::Select(c, a, b) => {
                    if memo[&c] != 0.0 {
                        memo[&a]
                    } else {
                        memo[&b]
                    }
                }
                Node::Table(t, a) => self.tables[t as usize].eval(memo[&a]),
                Node::TableSlope(t, a) => self.tables[t as usize].slope(memo[&a]),
            };
            memo.insert(n, v);
        }
        memo[&e]
    }
}
