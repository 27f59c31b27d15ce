//! Symbolic differentiation, memoised over the DAG (optionally focused on the nodes that depend on a symbol).

use super::*;

impl Arena {
    /// Restrict the following [`Arena::diff`] calls on `root`'s sub-DAG to
    /// the nodes that depend on the symbol differentiated by: `syms` must be
    /// every symbol reachable from `root` (as [`Arena::symbols_each`] gives
    /// them). A node that does not depend on `s` has ∂/∂s = 0, which
    /// `diff_node` would return without interning anything, so the results
    /// and the arena are the same as without the focus; only the walk is
    /// shorter. Ends with [`Arena::diff_unfocus`].
    pub fn diff_focus(&mut self, root: ExprId, syms: &[Sym]) {
        self.focus_syms.clear();
        self.focus_syms
            .extend(syms.iter().copied().filter(|s| !matches!(s, Sym::Param(_))));
        if self.focus_syms.len() > 64 {
            self.focus_on = false;
            return;
        }
        self.focus_on = true;
        if next_generation(&mut self.focus_gen, &mut self.focus_stamp, self.nodes.len()) {
            self.focus_mask.resize(self.nodes.len(), 0);
        }
        // post-order: children (smaller ids) before their parents
        let mut stack = std::mem::take(&mut self.diff_stack);
        stack.clear();
        stack.push((root, false));
        while let Some((n, expanded)) = stack.pop() {
            let i = n.idx();
            if !expanded {
                if self.focus_stamp[i] == self.focus_gen {
                    continue;
                }
                stack.push((n, true));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if self.focus_stamp[c.idx()] != self.focus_gen {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            if self.focus_stamp[i] == self.focus_gen {
                continue;
            }
            let mask = match self.node(n) {
                Node::Sym(t) => self
                    .focus_syms
                    .iter()
                    .position(|&x| x == t)
                    .map_or(0, |b| 1u64 << b),
                _ => {
                    let (k, m) = self.kids(n);
                    k[..m]
                        .iter()
                        .fold(0, |acc, c| acc | self.focus_mask[c.idx()])
                }
            };
            self.focus_mask[i] = mask;
            self.focus_stamp[i] = self.focus_gen;
        }
        self.diff_stack = stack;
    }

    /// End of [`Arena::diff_focus`].
    pub fn diff_unfocus(&mut self) {
        self.focus_on = false;
    }

    /// The bit of `s` in the focus, when `e` lies in it; `Some(0)`: `e` does
    /// not depend on `s`.
    pub(super) fn focus_bit(&self, e: ExprId, s: Sym) -> Option<u64> {
        if !self.focus_on || matches!(s, Sym::Param(_)) {
            return None;
        }
        if self.focus_stamp.get(e.idx()) != Some(&self.focus_gen) {
            return None;
        }
        Some(
            self.focus_syms
                .iter()
                .position(|&x| x == s)
                .map_or(0, |b| 1u64 << b),
        )
    }

    /// ∂e/∂s, simplified, memoised.
    pub fn diff(&mut self, e: ExprId, s: Sym) -> ExprId {
        let bit = self.focus_bit(e, s);
        if let Some(b) = bit {
            if self.focus_mask[e.idx()] & b == 0 {
                return self.num(0.0);
            }
        }
        let slot = self.diff_slot.get(&s).map(|&k| k as usize);
        if self.memoised.get(e.idx()) == Some(&true) {
            if let Some(&d) = slot.and_then(|k| self.diff_memo[k].get(&e)) {
                return d;
            }
        }
        if let Some(k) = slot {
            self.cur = std::mem::take(&mut self.diff_memo[k]);
        }
        if next_generation(&mut self.generation, &mut self.stamp, self.nodes.len()) {
            self.local.resize(self.nodes.len(), PENDING);
            self.memoised.resize(self.nodes.len(), false);
        }
        // iterative post-order to avoid deep recursion on long chains
        let mut stack = std::mem::take(&mut self.diff_walk);
        stack.clear();
        stack.push((e, NOT_EXPANDED));
        // interned here rather than per node: nothing else is interned
        // before the first `diff_node`, so the ids are the same
        let zero = self.num(0.0);
        let bit = bit.unwrap_or(0);
        // nodes differentiated so far in this call
        let mut done = 0u32;
        while let Some((n, at)) = stack.pop() {
            if self.known(n, zero, bit) {
                continue;
            }
            if at == NOT_EXPANDED {
                stack.push((n, done));
                let (k, m) = self.kids(n);
                for &c in &k[..m] {
                    if !self.known(c, zero, bit) {
                        stack.push((c, NOT_EXPANDED));
                    }
                }
                continue;
            }
            let d = self.diff_node(n, s, zero);
            let i = n.idx();
            self.local[i] = d;
            if done - at >= MEMO_WORK {
                self.cur.insert(n, d);
                self.memoised[i] = true;
            }
            done += 1;
        }
        let r = self.local[e.idx()];
        self.diff_walk = stack;
        match slot {
            Some(k) => self.diff_memo[k] = std::mem::take(&mut self.cur),
            None if !self.cur.is_empty() => {
                self.diff_slot.insert(s, self.diff_memo.len() as u32);
                self.diff_memo.push(std::mem::take(&mut self.cur));
            }
            None => {}
        }
        r
    }

    /// Is ∂n/∂s known in the current [`Arena::diff`] call (from this call or
    /// an earlier one for the same symbol)? Only nodes that existed when the
    /// call started are asked.
    /// With a focus bit (`bit != 0`, see [`Arena::diff_focus`]), a node of
    /// the focus that does not depend on the symbol is known to be 0 (and
    /// not stored in the symbol's memo).
    #[inline]
    pub(super) fn known(&mut self, n: ExprId, zero: ExprId, bit: u64) -> bool {
        let i = n.idx();
        if self.stamp[i] == self.generation {
            return self.local[i] != PENDING;
        }
        self.stamp[i] = self.generation;
        if bit != 0
            && self.focus_stamp.get(i) == Some(&self.focus_gen)
            && self.focus_mask[i] & bit == 0
        {
            self.local[i] = zero;
            return true;
        }
        if self.memoised[i] {
            return self.recall(n);
        }
        self.local[i] = PENDING;
        false
    }

    /// [`Arena::known`] for a node in some symbol's memo: is it in this one?
    #[cold]
    #[inline(never)]
    pub(super) fn recall(&mut self, n: ExprId) -> bool {
        let d = self.cur.get(&n).copied().unwrap_or(PENDING);
        self.local[n.idx()] = d;
        d != PENDING
    }

    /// ∂n/∂s of a child, computed earlier in the same [`Arena::diff`].
    pub(super) fn d(&self, n: ExprId, _s: Sym) -> ExprId {
        let d = self.local[n.idx()];
        debug_assert!(d != PENDING && self.stamp[n.idx()] == self.generation);
        d
    }

    pub(super) fn diff_node(&mut self, n: ExprId, s: Sym, zero: ExprId) -> ExprId {
        match self.node(n) {
            Node::Const(_) => zero,
            Node::Sym(t) => {
                if t == s {
                    self.num(1.0)
                } else {
                    zero
                }
            }
            Node::F1(f, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                let g = match f {
                    F1::Neg => return self.neg(da),
                    F1::Abs => self.f1(F1::Sign, a),
                    F1::Sign | F1::Not => return zero,
                    F1::Tanh => {
                        let th = self.f1(F1::Tanh, a);
                        let th2 = self.mul(th, th);
                        let one = self.num(1.0);
                        self.sub(one, th2)
                    }
                    F1::Sqrt => {
                        let sq = self.f1(F1::Sqrt, a);
                        let two = self.num(2.0);
                        let den = self.mul(two, sq);
                        let one = self.num(1.0);
                        self.div(one, den)
                    }
                    F1::Exp => self.f1(F1::Exp, a),
                    F1::Ln => {
                        let one = self.num(1.0);
                        self.div(one, a)
                    }
                    F1::Sin => self.f1(F1::Cos, a),
                    F1::Cos => {
                        let s = self.f1(F1::Sin, a);
                        self.neg(s)
                    }
                    F1::Tan => {
                        let t = self.f1(F1::Tan, a);
                        let t2 = self.mul(t, t);
                        let one = self.num(1.0);
                        self.add(one, t2)
                    }
                    F1::Atan => {
                        let a2 = self.mul(a, a);
                        let one = self.num(1.0);
                        let den = self.add(one, a2);
                        self.div(one, den)
                    }
                };
                self.mul(g, da)
            }
            Node::F2(f, a, b) => {
                let (da, db) = (self.d(a, s), self.d(b, s));
                if da == zero && db == zero {
                    return zero;
                }
                match f {
                    F2::Add => self.add(da, db),
                    F2::Sub => self.sub(da, db),
                    F2::Mul => {
                        let x = self.mul(da, b);
                        let y = self.mul(a, db);
                        self.add(x, y)
                    }
                    F2::Div => {
                        // (da*b - a*db)/b^2 = da/b - (a/b)*db/b
                        let q = self.div(da, b);
                        if db == zero {
                            return q;
                        }
                        let ab = self.div(n, b);
                        let r = self.mul(ab, db);
                        self.sub(q, r)
                    }
                    F2::Pow => {
                        if let Some(c) = self.as_const(b) {
                            let cm1 = self.num(c - 1.0);
                            let cc = self.num(c);
                            let p = self.f2(F2::Pow, a, cm1);
                            let g = self.mul(cc, p);
                            self.mul(g, da)
                        } else {
                            // d(a^b) = a^b (db ln a + b da / a)
                            let ln = self.f1(F1::Ln, a);
                            let t1 = self.mul(db, ln);
                            let ba = self.div(b, a);
                            let t2 = self.mul(ba, da);
                            let sum = self.add(t1, t2);
                            self.mul(n, sum)
                        }
                    }
                    F2::Min => {
                        let c = self.f2(F2::Le, a, b);
                        self.select(c, da, db)
                    }
                    F2::Max => {
                        let c = self.f2(F2::Le, b, a);
                        self.select(c, da, db)
                    }
                    F2::Atan2 => {
                        // atan2(y, x): (x dy - y dx) / (x^2 + y^2)
                        let x_dy = self.mul(b, da);
                        let y_dx = self.mul(a, db);
                        let num = self.sub(x_dy, y_dx);
                        let x2 = self.mul(b, b);
                        let y2 = self.mul(a, a);
                        let den = self.add(x2, y2);
                        self.div(num, den)
                    }
                    F2::Lt | F2::Le | F2::Eq | F2::Ne | F2::And | F2::Or => zero,
                }
            }
            Node::Select(c, a, b) => {
                let (da, db) = (self.d(a, s), self.d(b, s));
                self.select(c, da, db)
            }
            Node::Table(t, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                let sl = self.intern(Node::TableSlope(t, a));
                self.mul(sl, da)
            }
            Node::TableSlope(..) => zero,
        }
    }
}
