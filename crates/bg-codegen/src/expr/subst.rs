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
        fold_post_order(
            self,
            |arena| arena,
            e,
            memo,
            |arena, n, memo| match arena.node(n) {
                Node::Const(_) => n,
                Node::Sym(s) => map.get(&s).copied().unwrap_or(n),
                Node::F1(f, a) => {
                    let a = memo[&a];
                    arena.f1(f, a)
                }
                Node::F2(f, a, b) => {
                    let (a, b) = (memo[&a], memo[&b]);
                    arena.f2(f, a, b)
                }
                Node::Select(c, a, b) => {
                    let (c, a, b) = (memo[&c], memo[&a], memo[&b]);
                    arena.select(c, a, b)
                }
                Node::Table(t, a) => {
                    let a = memo[&a];
                    arena.table(t, a)
                }
                Node::TableSlope(t, a) => {
                    let a = memo[&a];
                    arena.intern(Node::TableSlope(t, a))
                }
            },
        )
    }

    /// Evaluate with a symbol lookup (reference semantics for tests and folding).
    pub fn eval(&self, e: ExprId, env: &dyn Fn(Sym) -> f64) -> f64 {
        let mut memo: FxHashMap<ExprId, f64> = FxHashMap::default();
        let mut arena = self;
        fold_post_order(
            &mut arena,
            |arena| *arena,
            e,
            &mut memo,
            |arena, n, memo| match arena.node(n) {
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
                Node::Table(t, a) => arena.tables[t as usize].eval(memo[&a]),
                Node::TableSlope(t, a) => arena.tables[t as usize].slope(memo[&a]),
            },
        )
    }
}

/// The value of `root` from its children's, each node under it computed
/// once, children before parents, and kept in `memo` (a node already there
/// is not visited again). `arena` finds the DAG in the context `cx` that
/// `value` may change (the arena itself, for a substitution that interns).
fn fold_post_order<C, T: Copy>(
    cx: &mut C,
    arena: fn(&C) -> &Arena,
    root: ExprId,
    memo: &mut FxHashMap<ExprId, T>,
    mut value: impl FnMut(&mut C, ExprId, &FxHashMap<ExprId, T>) -> T,
) -> T {
    let mut stack = vec![(root, false)];
    while let Some((n, expanded)) = stack.pop() {
        if memo.contains_key(&n) {
            continue;
        }
        if !expanded {
            stack.push((n, true));
            let (k, m) = arena(cx).kids(n);
            for &c in &k[..m] {
                if !memo.contains_key(&c) {
                    stack.push((c, false));
                }
            }
            continue;
        }
        let v = value(cx, n, memo);
        memo.insert(n, v);
    }
    memo[&root]
}
