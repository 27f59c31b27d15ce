//! Sparse LU with a fixed pattern: the minimum-degree ordering, the fill computed once, pivots on the
//! diagonal.

use super::invert;

/// Sparse LU of a matrix with a fixed sparsity pattern, for the patterns a
/// band does not fit (trees of cells, meshes): a minimum-degree ordering
/// of the symmetrised pattern, the fill computed once, and per
/// factorisation a right-looking elimination over precomputed update
/// triples.
///
/// Pivots are taken on the (reordered) diagonal, without row interchanges,
/// so the structure is fixed: a pivot smaller than `1e-12` times the
/// largest entry of its column and row makes [`SparseLu::factor`] report
/// failure instead of going on with a large growth. RODAS's iteration
/// matrix `W = I/(γh) − J` is dominated by its diagonal for small `h`, so
/// the integrator answers a failure by a smaller step.
#[derive(Clone, Debug, Default)]
pub struct SparseLu {
    n: usize,
    /// `perm[k]` = original index of the k-th pivot; `pos` its inverse.
    perm: Vec<usize>,
    pos: Vec<usize>,
    /// Pivot k's neighbours at its elimination (later pivots, ascending):
    /// rows of L's column k and columns of U's row k, `idx[start[k]..start[k + 1]]`.
    start: Vec<usize>,
    idx: Vec<u32>,
    /// Values: the diagonal (n), then L (one per `idx` entry), then U.
    pub(super) vals: Vec<f64>,
    /// Per pivot, `upd[ustart[k]..ustart[k + 1]]`: (target, L entry, U entry).
    ustart: Vec<usize>,
    upd: Vec<[u32; 3]>,
    tmp: Vec<f64>,
    /// `1 / U[k][k]`, kept by [`SparseLu::factor`] for the back
    /// substitution (see `BandLu::dinv`).
    dinv: Vec<f64>,
}

impl SparseLu {
    /// The ordering and fill of the pattern (entries `(i, j)` with
    /// `i, j < n`; the diagonal is always included). `None` when the
    /// factor would need more than `max_updates` update operations per
    /// factorisation (or indices beyond `u32`).
    pub fn analyse(n: usize, pattern: &[(usize, usize)], max_updates: usize) -> Option<Self> {
        let perm = min_degree(n, pattern);
        let pos = invert(&perm);
        // symmetrised adjacency in pivot positions
        let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &(i, j) in pattern {
            if i < n && j < n && i != j {
                let (a, b) = (pos[i], pos[j]);
                adj[a].push(b as u32);
                adj[b].push(a as u32);
            }
        }
        // elimination in pivot order: the later neighbours of k form a clique
        let mut start = vec![0usize; n + 1];
        let mut idx: Vec<u32> = Vec::new();
        for k in 0..n {
            let mut nb = std::mem::take(&mut adj[k]);
            nb.retain(|&v| v as usize > k);
            nb.sort_unstable();
            nb.dedup();
            for (x, &a) in nb.iter().enumerate() {
                // a's later neighbours gain the rest of the clique
                let rest = nb[x + 1..].iter().chain(&nb[..x]);
                adj[a as usize].extend(rest);
            }
            idx.extend_from_slice(&nb);
            start[k + 1] = idx.len();
            let updates: usize = nb.len() * nb.len();
            if idx.len() > u32::MAX as usize / 4 || updates > max_updates {
                return None;
            }
        }
        let nnz = idx.len();
        let mut lu = SparseLu {
            n,
            perm,
            pos,
            start,
            idx,
            vals: vec![0.0; n + 2 * nnz],
            ustart: vec![0; n + 1],
            upd: Vec::new(),
            tmp: vec![0.0; n],
            dinv: vec![0.0; n],
        };
        let mut total = 0usize;
        for k in 0..n {
            let r = lu.start[k]..lu.start[k + 1];
            total += r.len() * r.len();
            if total > max_updates {
                return None;
            }
            for pl in r.clone() {
                for pu in r.clone() {
                    let (a, b) = (lu.idx[pl] as usize, lu.idx[pu] as usize);
                    let t = lu.slot(a, b).expect("fill closes the clique");
                    lu.upd
                        .push([t as u32, (n + pl) as u32, (n + nnz + pu) as u32]);
                }
            }
            lu.ustart[k + 1] = lu.upd.len();
        }
        Some(lu)
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Entries of L and U (below and above the diagonal).
    pub fn fill(&self) -> usize {
        2 * self.idx.len()
    }

    /// Storage index of entry (a, b) in pivot positions.
    fn slot(&self, a: usize, b: usize) -> Option<usize> {
        let nnz = self.idx.len();
        if a == b {
            return Some(a);
        }
        let (k, other, base) = if a < b {
            (a, b, self.n + nnz)
        } else {
            (b, a, self.n)
        };
        let r = &self.idx[self.start[k]..self.start[k + 1]];
        r.binary_search(&(other as u32))
            .ok()
            .map(|p| base + self.start[k] + p)
    }

    /// Storage index (into [`SparseLu::values_mut`]) of entry `(i, j)` of
    /// the original matrix; `None` outside the pattern's fill.
    pub fn index(&self, i: usize, j: usize) -> Option<usize> {
        self.slot(self.pos[i], self.pos[j])
    }

    /// All stored values (set them through [`SparseLu::index`]).
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.vals
    }

    /// Zero every stored value.
    pub fn clear(&mut self) {
        self.vals.fill(0.0);
    }

    /// Factorise in place; `false` on a zero or too small pivot.
    pub fn factor(&mut self) -> bool {
        let (n, nnz) = (self.n, self.idx.len());
        let vals = &mut self.vals;
        for k in 0..n {
            let (l0, l1) = (n + self.start[k], n + self.start[k + 1]);
            let (u0, u1) = (l0 + nnz, l1 + nnz);
            let d = vals[k];
            let big = vals[l0..l1]
                .iter()
                .chain(&vals[u0..u1])
                .fold(0.0f64, |m, v| m.max(v.abs()));
            // (false for a NaN too)
            let pivot_ok = d.is_finite() && d.abs() > 1e-12 * big;
            if !pivot_ok {
                return false;
            }
            let inv = 1.0 / d;
            self.dinv[k] = inv;
            for v in &mut vals[l0..l1] {
                *v *= inv;
            }
            for &[t, pl, pu] in &self.upd[self.ustart[k]..self.ustart[k + 1]] {
                let u = vals[pl as usize] * vals[pu as usize];
                vals[t as usize] -= u;
            }
        }
        true
    }

    /// Solve `A x = b` in place with the factors.
    pub fn solve(&mut self, b: &mut [f64]) {
        let (n, nnz) = (self.n, self.idx.len());
        let y = &mut self.tmp;
        for (k, &p) in self.perm.iter().enumerate() {
            y[k] = b[p];
        }
        let (vals, idx, start) = (&self.vals, &self.idx, &self.start);
        for k in 0..n {
            let c = y[k];
            for p in start[k]..start[k + 1] {
                y[idx[p] as usize] -= vals[n + p] * c;
            }
        }
        for k in (0..n).rev() {
            let mut s = y[k];
            for p in start[k]..start[k + 1] {
                s -= vals[n + nnz + p] * y[idx[p] as usize];
            }
            y[k] = s * self.dinv[k];
        }
        for (k, &p) in self.perm.iter().enumerate() {
            b[p] = y[k];
        }
    }
}

/// Minimum-degree ordering of the symmetrised pattern, by explicit
/// elimination (each eliminated node joins its neighbours into a clique),
/// the smallest current degree first, ties to the smallest index.
/// Eliminates the leaves of a tree first, so a tree gets no fill.
pub fn min_degree(n: usize, pattern: &[(usize, usize)]) -> Vec<usize> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in pattern {
        if i < n && j < n && i != j {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    let mut gone = vec![false; n];
    let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
        (0..n).map(|v| Reverse((adj[v].len(), v))).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(Reverse((d, v))) = heap.pop() {
        if gone[v] || d != adj[v].len() {
            continue;
        }
        gone[v] = true;
        order.push(v);
        let nb = std::mem::take(&mut adj[v]);
        for &u in &nb {
            let a = &mut adj[u];
            a.retain(|&w| w != v);
            a.extend(nb.iter().copied().filter(|&w| w != u));
            a.sort_unstable();
            a.dedup();
            heap.push(Reverse((a.len(), u)));
        }
    }
    order
}
