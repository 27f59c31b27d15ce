//! Linear algebra for the stiff integrator: the LU factorisations of the
//! iteration matrix `W = I/(γh) − J` and the orderings and colourings
//! computed once per simulation from the Jacobian's sparsity pattern.
//!
//! * [`DenseLu`]: dense LU with partial pivoting, factorised in place (no
//!   allocation per factorisation). The factorisation performs the same
//!   floating-point operations in the same order as nalgebra's `LU`, so its
//!   factors are bit-for-bit those of nalgebra, except that U's diagonal is
//!   kept as the pivots' reciprocals (which the factorisation computes
//!   anyway): the triangular solves then multiply instead of dividing, and
//!   agree with nalgebra's to round-off. A solve's divisions were a chain
//!   of latencies on every Newton iteration and RODAS stage.
//! * [`BandLu`]: banded LU with partial pivoting in the style of LAPACK's
//!   `dgbtrf`/`dgbtrs`: `kl` sub- and `ku` superdiagonals, room for the
//!   upper bandwidth to grow to `kl + ku` by row interchanges. Cost
//!   `O(n·kl·(kl + ku))` per factorisation, `O(n·(2kl + ku))` per solve.
//! * [`SparseLu`]: sparse LU for patterns a band does not fit (trees,
//!   meshes): a [`min_degree`] ordering of the symmetrised pattern, the
//!   fill computed once, pivots on the diagonal with a size check, a
//!   factorisation of precomputed update triples. A tree has no fill.
//! * [`rcm`]: reverse Cuthill–McKee ordering of the symmetrised pattern,
//!   which brings chains and thin graphs to a small bandwidth.
//! * [`bandwidth`] of a pattern under an ordering, and [`color_columns`]: the
//!   Curtis–Powell–Reid greedy grouping of columns that share no row, so a
//!   finite-difference Jacobian needs one right-hand side per group.

/// Dense `n × n` LU with partial pivoting, column-major, in place.
#[derive(Clone, Debug, Default)]
pub struct DenseLu {
    n: usize,
    /// The matrix (column-major, `a[j * n + i]` = row `i`, column `j`);
    /// after [`DenseLu::factor`], L (unit diagonal, below) and U, whose
    /// diagonal is kept as reciprocals (the solves multiply: no division).
    a: Vec<f64>,
    /// Row interchanges `(i, p)` in the order they were made.
    swaps: Vec<(usize, usize)>,
}

impl DenseLu {
    /// A zero `n × n` matrix.
    pub fn new(n: usize) -> Self {
        DenseLu {
            n,
            a: vec![0.0; n * n],
            swaps: Vec::with_capacity(n),
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Mutable entry at row `i`, column `j` (before factorising).
    #[inline]
    pub fn at(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.a[j * self.n + i]
    }

    /// Factorise in place; `false` when the matrix is singular (a column
    /// with no non-zero pivot candidate).
    pub fn factor(&mut self) -> bool {
        self.swaps.clear();
        macro_rules! fixed {
            ($($k:literal)*) => {
                match self.n {
                    $($k => factor_cols::<$k>(&mut self.a, &mut self.swaps),)*
                    _ => factor_dyn(self.n, &mut self.a, &mut self.swaps),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12)
    }

    /// Solve `A x = b` in place with the factors; `false` on a zero pivot.
    pub fn solve(&self, b: &mut [f64]) -> bool {
        for &(i, p) in &self.swaps {
            b.swap(i, p);
        }
        macro_rules! fixed {
            ($($k:literal)*) => {
                match self.n {
                    $($k => solve_cols::<$k>(&self.a, b),)*
                    _ => solve_dyn(self.n, &self.a, b),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12)
    }
}

// The LU kernels. `factor_dyn`/`solve_dyn` work for any order; the
// `*_cols::<N>` copies are the same operations in the same order for a
// fixed order N ≤ 12, which the compiler unrolls: the models of the paper
// have 5 and 8 states, and at that size the loop overhead of the general
// kernels (slices of length 1..N, vectorised bodies with their prologues)
// was most of a RODAS step (H1: 40 % of its instructions in `factor` and
// `solve`). Results are bit-identical between the two.

fn factor_dyn(n: usize, a: &mut [f64], swaps: &mut Vec<(usize, usize)>) -> bool {
    for i in 0..n {
        // first entry of largest magnitude in column i, rows i..
        let mut piv = i;
        let mut best = a[i * n + i].abs();
        for r in i + 1..n {
            let v = a[i * n + r].abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        let diag = a[i * n + piv];
        if diag == 0.0 {
            return false;
        }
        if piv != i {
            swaps.push((i, piv));
            for c in 0..n {
                a.swap(c * n + i, c * n + piv);
            }
        }
        let inv = 1.0 / diag;
        // the solves multiply by the pivot's reciprocal, kept in its place
        a[i * n + i] = inv;
        let (left, right) = a.split_at_mut((i + 1) * n);
        let coeffs = &mut left[i * n + i + 1..];
        for l in coeffs.iter_mut() {
            *l *= inv;
        }
        for c in 0..n - i - 1 {
            let col = &mut right[c * n..(c + 1) * n];
            let u = -col[i];
            for (y, &l) in col[i + 1..].iter_mut().zip(coeffs.iter()) {
                *y += u * l;
            }
        }
    }
    true
}

fn solve_dyn(n: usize, a: &[f64], b: &mut [f64]) -> bool {
    for i in 0..n.saturating_sub(1) {
        let c = -b[i];
        for (y, &l) in b[i + 1..].iter_mut().zip(&a[i * n + i + 1..(i + 1) * n]) {
            *y += c * l;
        }
    }
    for i in (0..n).rev() {
        // the pivot's reciprocal (0 only for a matrix never factorised)
        let d = a[i * n + i];
        if d == 0.0 {
            return false;
        }
        let c = b[i] * d;
        b[i] = c;
        let c = -c;
        for (y, &u) in b[..i].iter_mut().zip(&a[i * n..i * n + i]) {
            *y += c * u;
        }
    }
    true
}

/// `factor_dyn` for the fixed order `N` (columns as arrays).
// Index loops: the same operations, written as the general kernels are.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn factor_cols<const N: usize>(a: &mut [f64], swaps: &mut Vec<(usize, usize)>) -> bool {
    let (cols, _) = a.as_chunks_mut::<N>();
    let cols = &mut cols[..N];
    for i in 0..N {
        let mut piv = i;
        let mut best = cols[i][i].abs();
        for r in i + 1..N {
            let v = cols[i][r].abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        let diag = cols[i][piv];
        if diag == 0.0 {
            return false;
        }
        if piv != i {
            swaps.push((i, piv));
            for col in cols.iter_mut() {
                col.swap(i, piv);
            }
        }
        let inv = 1.0 / diag;
        cols[i][i] = inv;
        for r in i + 1..N {
            cols[i][r] *= inv;
        }
        let l = cols[i];
        for col in cols[i + 1..].iter_mut() {
            let u = -col[i];
            for r in i + 1..N {
                col[r] += u * l[r];
            }
        }
    }
    true
}

/// `solve_dyn` for the fixed order `N`.
// Index loops: the same operations, written as the general kernels are.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn solve_cols<const N: usize>(a: &[f64], b: &mut [f64]) -> bool {
    let (cols, _) = a.as_chunks::<N>();
    let cols = &cols[..N];
    let out: &mut [f64; N] = (&mut b[..N]).try_into().expect("length N");
    // a local copy the unrolled loops keep in registers
    let mut b = *out;
    for i in 0..N {
        let c = -b[i];
        for r in i + 1..N {
            b[r] += c * cols[i][r];
        }
    }
    for i in (0..N).rev() {
        let d = cols[i][i];
        if d == 0.0 {
            return false;
        }
        let c = b[i] * d;
        b[i] = c;
        let c = -c;
        for r in 0..i {
            b[r] += c * cols[i][r];
        }
    }
    *out = b;
    true
}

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
    vals: Vec<f64>,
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

/// Banded `n × n` LU with partial pivoting (LAPACK `dgbtrf`/`dgbtrs` style).
///
/// Row `i` stores columns `i − kl ..= i + ku + kl` (row-major, width
/// `2·kl + ku + 1`); the extra `kl` superdiagonals take the fill of row
/// interchanges.
#[derive(Clone, Debug, Default)]
pub struct BandLu {
    n: usize,
    kl: usize,
    ku: usize,
    w: usize,
    ab: Vec<f64>,
    ipiv: Vec<usize>,
    /// `1 / U[k][k]`, kept by [`BandLu::factor`]: the back substitution is a
    /// dependency chain through one operation per row, and a product there
    /// has a third of a division's latency.
    dinv: Vec<f64>,
}

impl BandLu {
    /// A zero matrix with `kl` sub- and `ku` superdiagonals.
    pub fn new(n: usize, kl: usize, ku: usize) -> Self {
        let w = 2 * kl + ku + 1;
        BandLu {
            n,
            kl,
            ku,
            w,
            ab: vec![0.0; n * w],
            ipiv: vec![0; n],
            dinv: vec![0.0; n],
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// `(kl, ku)`: sub- and superdiagonals of the matrix (before fill).
    pub fn bands(&self) -> (usize, usize) {
        (self.kl, self.ku)
    }

    /// Entries stored (`n·(2·kl + ku + 1)`).
    pub fn storage(&self) -> usize {
        self.ab.len()
    }

    /// Index into the storage of row `i`, column `j`; `None` outside the
    /// band (`j < i − kl` or `j > i + ku`).
    #[inline]
    pub fn index(&self, i: usize, j: usize) -> Option<usize> {
        (i < self.n && j < self.n && j + self.kl >= i && j <= i + self.ku)
            .then(|| i * self.w + (j + self.kl - i))
    }

    /// Set every entry to zero (before assembling a new matrix).
    pub fn clear(&mut self) {
        self.ab.fill(0.0);
    }

    /// The storage, to be written at positions from [`BandLu::index`].
    #[inline]
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.ab
    }

    /// Factorise in place; `false` when the matrix is singular (no non-zero
    /// pivot candidate in some column).
    pub fn factor(&mut self) -> bool {
        let (n, kl, ku, w) = (self.n, self.kl, self.ku, self.w);
        let ab = &mut self.ab;
        // storage offset of (i, j) with j − i in [−kl, ku + kl]
        let at = |i: usize, j: usize| i * w + (j + kl - i);
        let mut ju = 0usize; // last column touched by the pivot rows so far
        for k in 0..n {
            let km = kl.min(n - 1 - k);
            let mut p = k;
            let mut best = ab[at(k, k)].abs();
            for r in k + 1..=k + km {
                let v = ab[at(r, k)].abs();
                if v > best {
                    best = v;
                    p = r;
                }
            }
            let d = ab[at(p, k)];
            if d == 0.0 {
                return false;
            }
            self.ipiv[k] = p;
            ju = ju.max((p + ku).min(n - 1));
            let len = ju - k + 1;
            if p != k {
                let (top, bot) = ab.split_at_mut(p * w);
                let rk = &mut top[at(k, k)..at(k, k) + len];
                let o = k + kl - p;
                rk.swap_with_slice(&mut bot[o..o + len]);
            }
            let inv = 1.0 / d;
            self.dinv[k] = inv;
            let (top, bot) = ab.split_at_mut((k + 1) * w);
            let urow = &top[at(k, k) + 1..at(k, k) + len];
            for r in k + 1..=k + km {
                let base = (r - k - 1) * w + (k + kl - r);
                let l = bot[base] * inv;
                bot[base] = l;
                if l != 0.0 {
                    let row = &mut bot[base + 1..base + len];
                    for (y, &u) in row.iter_mut().zip(urow) {
                        *y -= l * u;
                    }
                }
            }
        }
        true
    }

    /// Solve `A x = b` in place with the factors.
    pub fn solve(&self, b: &mut [f64]) {
        let (n, kl, w) = (self.n, self.kl, self.w);
        let kv = self.kl + self.ku;
        let ab = &self.ab;
        for k in 0..n {
            let p = self.ipiv[k];
            if p != k {
                b.swap(k, p);
            }
            let bk = b[k];
            if bk != 0.0 {
                for r in k + 1..=(k + kl).min(n - 1) {
                    b[r] -= ab[r * w + (k + kl - r)] * bk;
                }
            }
        }
        for k in (0..n).rev() {
            let last = (k + kv).min(n - 1);
            let row = &ab[k * w + kl..k * w + kl + (last - k) + 1];
            let mut s = b[k];
            for (u, x) in row[1..].iter().zip(&b[k + 1..=last]) {
                s -= u * x;
            }
            b[k] = s * self.dinv[k];
        }
    }
}

/// Reverse Cuthill–McKee ordering of the graph of `A + Aᵀ` for the pattern
/// `(row, col)` of an `n × n` matrix: `perm[new] = old`. Each connected
/// component starts from a pseudo-peripheral node (George–Liu); neighbours
/// are visited in order of increasing degree.
pub fn rcm(n: usize, pattern: &[(usize, usize)]) -> Vec<usize> {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in pattern {
        if i != j && i < n && j < n {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    let deg: Vec<usize> = adj.iter().map(Vec::len).collect();
    for a in &mut adj {
        a.sort_by_key(|&v| (deg[v], v));
    }
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    let mut level = vec![usize::MAX; n];
    // BFS from `s` over unplaced nodes: (nodes in BFS order, last level).
    let bfs = |s: usize, placed: &[bool], level: &mut [usize]| -> (Vec<usize>, usize) {
        let mut q = vec![s];
        level[s] = 0;
        let mut h = 0;
        while h < q.len() {
            let u = q[h];
            h += 1;
            for &v in &adj[u] {
                if !placed[v] && level[v] == usize::MAX {
                    level[v] = level[u] + 1;
                    q.push(v);
                }
            }
        }
        let ecc = level[*q.last().unwrap()];
        (q, ecc)
    };
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&v| (deg[v], v));
    for &s0 in &by_degree {
        if placed[s0] {
            continue;
        }
        // pseudo-peripheral start
        let mut s = s0;
        let (mut q, mut ecc) = bfs(s, &placed, &mut level);
        loop {
            let cand = q
                .iter()
                .copied()
                .filter(|&v| level[v] == ecc)
                .min_by_key(|&v| (deg[v], v))
                .unwrap();
            for &v in &q {
                level[v] = usize::MAX;
            }
            let (q2, ecc2) = bfs(cand, &placed, &mut level);
            if ecc2 > ecc {
                s = cand;
                q = q2;
                ecc = ecc2;
            } else {
                for &v in &q2 {
                    level[v] = usize::MAX;
                }
                break;
            }
        }
        for &v in &q {
            level[v] = usize::MAX;
        }
        // Cuthill–McKee from s
        let start = order.len();
        order.push(s);
        placed[s] = true;
        let mut h = start;
        while h < order.len() {
            let u = order[h];
            h += 1;
            for &v in &adj[u] {
                if !placed[v] {
                    placed[v] = true;
                    order.push(v);
                }
            }
        }
    }
    order.reverse();
    order
}

/// Inverse of a permutation: `inv[perm[k]] = k`.
pub fn invert(perm: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; perm.len()];
    for (k, &p) in perm.iter().enumerate() {
        inv[p] = k;
    }
    inv
}

/// `(kl, ku)`: sub- and superdiagonals of the pattern with rows and columns
/// renumbered by `inv` (`inv[old] = new`; `None`: as they are).
pub fn bandwidth(pattern: &[(usize, usize)], inv: Option<&[usize]>) -> (usize, usize) {
    let (mut kl, mut ku) = (0, 0);
    for &(i, j) in pattern {
        let (a, b) = match inv {
            Some(p) => (p[i], p[j]),
            None => (i, j),
        };
        if a > b {
            kl = kl.max(a - b);
        } else {
            ku = ku.max(b - a);
        }
    }
    (kl, ku)
}

/// Curtis–Powell–Reid grouping: colours of the `n` columns such that no two
/// columns of one colour have an entry in the same row. Greedy, visiting
/// columns in `order`; returns the colour of each column and the number of
/// colours.
pub fn color_columns(n: usize, pattern: &[(usize, usize)], order: &[usize]) -> (Vec<usize>, usize) {
    let mut row_cols: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut col_rows: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(i, j) in pattern {
        row_cols[i].push(j);
        col_rows[j].push(i);
    }
    let mut color = vec![usize::MAX; n];
    let mut stamp: Vec<usize> = Vec::new(); // stamp[c] = last column forbidding colour c
    let mut ncolors = 0;
    for &j in order {
        for &r in &col_rows[j] {
            for &c in &row_cols[r] {
                let k = color[c];
                if k != usize::MAX {
                    stamp[k] = j;
                }
            }
        }
        let k = (0..ncolors).find(|&k| stamp[k] != j).unwrap_or_else(|| {
            stamp.push(usize::MAX);
            ncolors += 1;
            ncolors - 1
        });
        color[j] = k;
    }
    (color, ncolors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// xorshift64*: deterministic test data without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        fn below(&mut self, n: usize) -> usize {
            ((self.next() + 1.0) * 0.5 * n as f64) as usize % n.max(1)
        }
    }

    fn shuffle(rng: &mut Rng, n: usize) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            p.swap(i, rng.below(i + 1));
        }
        p
    }

    /// A random banded matrix; `dominant` adds a large diagonal (no pivoting
    /// needed), otherwise the diagonal is small and pivoting is required.
    fn random_band(rng: &mut Rng, n: usize, kl: usize, ku: usize, dominant: bool) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kl)..(i + ku + 1).min(n) {
                a[(i, j)] = rng.next();
            }
            a[(i, i)] = if dominant {
                (kl + ku + 1) as f64 + rng.next()
            } else {
                1e-3 * rng.next()
            };
        }
        a
    }

    fn band_of(a: &DMatrix<f64>, kl: usize, ku: usize) -> BandLu {
        let n = a.nrows();
        let mut b = BandLu::new(n, kl, ku);
        for i in 0..n {
            for j in 0..n {
                if a[(i, j)] != 0.0 {
                    let k = b.index(i, j).expect("inside the band");
                    b.values_mut()[k] = a[(i, j)];
                }
            }
        }
        b
    }

    fn max_diff(x: &[f64], y: &[f64]) -> f64 {
        x.iter()
            .zip(y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn band_lu_matches_dense_lu() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for &(n, kl, ku) in &[
            (1, 0, 0),
            (2, 1, 1),
            (7, 0, 0),
            (10, 1, 1),
            (30, 2, 3),
            (40, 5, 1),
            (50, 0, 4),
            (64, 3, 0),
            (200, 4, 4),
        ] {
            for dominant in [true, false] {
                let a = random_band(&mut rng, n, kl, ku, dominant);
                let rhs: Vec<f64> = (0..n).map(|_| rng.next()).collect();
                let x_ref = a
                    .clone()
                    .lu()
                    .solve(&DVector::from_vec(rhs.clone()))
                    .unwrap();
                let mut b = band_of(&a, kl, ku);
                assert!(b.factor(), "n = {n} kl = {kl} ku = {ku}");
                let mut x = rhs.clone();
                b.solve(&mut x);
                let scale = x_ref.amax().max(1.0);
                let d = max_diff(&x, x_ref.as_slice());
                assert!(
                    d <= 1e-10 * scale,
                    "n = {n} kl = {kl} ku = {ku} dominant = {dominant}: {d:e}"
                );
                // and the residual
                let r = &a * DVector::from_vec(x) - DVector::from_vec(rhs);
                assert!(r.amax() <= 1e-10 * scale, "residual {:e}", r.amax());
            }
        }
    }

    #[test]
    fn band_lu_pivots_when_the_diagonal_is_zero() {
        // [[0, 1], [1, 0]] and a tridiagonal matrix with zero diagonal
        let n = 9;
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            a[(i, i + 1)] = 1.0 + i as f64;
            a[(i + 1, i)] = 2.0 - 0.1 * i as f64;
        }
        a[(n - 1, n - 1)] = 3.0; // n odd: the zero-diagonal part alone is singular
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let x_ref = a
            .clone()
            .lu()
            .solve(&DVector::from_vec(rhs.clone()))
            .unwrap();
        let mut b = band_of(&a, 1, 1);
        assert!(b.factor());
        let mut x = rhs;
        b.solve(&mut x);
        assert!(max_diff(&x, x_ref.as_slice()) <= 1e-12 * x_ref.amax().max(1.0));
    }

    #[test]
    fn band_lu_reports_singular() {
        let n = 6;
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n {
            a[(i, i)] = 1.0;
            if i + 1 < n {
                a[(i, i + 1)] = 2.0;
            }
        }
        // column 3 zero below and on the diagonal after elimination: zero it
        for i in 0..n {
            a[(i, 3)] = 0.0;
        }
        let mut b = band_of(&a, 1, 1);
        assert!(!b.factor());
        let mut z = BandLu::new(4, 1, 1);
        assert!(!z.factor());
    }

    /// The dense LU does what nalgebra's does: the factors bit for bit
    /// (U's diagonal as reciprocals), the solves to round-off; every order
    /// with a fixed-size kernel (1..=12), the general kernel beyond.
    #[test]
    fn dense_lu_is_nalgebra_bit_for_bit() {
        let mut rng = Rng(12345);
        for n in (0usize..=13).chain([33, 90]) {
            for rep in 0..3 {
                let mut a = DMatrix::<f64>::zeros(n, n);
                for i in 0..n {
                    for j in 0..n {
                        a[(i, j)] = rng.next();
                    }
                    if rep == 0 {
                        a[(i, i)] += n as f64;
                    }
                }
                let mut d = DenseLu::new(n);
                for i in 0..n {
                    for j in 0..n {
                        *d.at(i, j) = a[(i, j)];
                    }
                }
                assert!(d.factor());
                let rhs: Vec<f64> = (0..n).map(|_| rng.next()).collect();
                let mut x = rhs.clone();
                assert!(d.solve(&mut x));
                let lu = a.clone().lu();
                let mut want = lu.lu_internal().clone();
                for i in 0..n {
                    want[(i, i)] = 1.0 / want[(i, i)];
                }
                assert_eq!(d.a.as_slice(), want.as_slice(), "n = {n}");
                let mut xr = DVector::from_vec(rhs);
                if n > 0 {
                    assert!(lu.solve_mut(&mut xr));
                }
                let scale = xr.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for (p, q) in x.iter().zip(xr.iter()) {
                    assert!((p - q).abs() <= 1e-13 * scale, "n = {n}: {p} vs {q}");
                }
            }
        }
        let mut s = DenseLu::new(3);
        *s.at(0, 0) = 1.0;
        *s.at(1, 0) = 1.0;
        *s.at(2, 2) = 1.0;
        assert!(!s.factor(), "column 1 is zero");
    }

    /// A random sparse matrix: a random tree, `extra` random entries (which
    /// close cycles, so the factor fills in), some of them one-sided (an
    /// unsymmetric pattern), and a diagonal large enough for pivots on the
    /// diagonal.
    fn random_sparse(rng: &mut Rng, n: usize, extra: usize) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 1..n {
            let p = rng.below(i);
            e.push((i, p, rng.next()));
            e.push((p, i, rng.next()));
        }
        for _ in 0..extra {
            let (i, j) = (rng.below(n), rng.below(n));
            if i != j {
                e.push((i, j, rng.next()));
            }
        }
        for i in 0..n {
            e.push((i, i, 4.0 + rng.next()));
        }
        e
    }

    #[test]
    fn sparse_lu_solves_like_dense_lu() {
        let mut rng = Rng(777);
        for (n, extra) in [(1usize, 0usize), (2, 1), (10, 0), (60, 20), (300, 150)] {
            let e = random_sparse(&mut rng, n, extra);
            let pattern: Vec<(usize, usize)> = e.iter().map(|&(i, j, _)| (i, j)).collect();
            let mut lu = SparseLu::analyse(n, &pattern, usize::MAX).expect("analysed");
            let mut a = DMatrix::<f64>::zeros(n, n);
            for &(i, j, v) in &e {
                a[(i, j)] += v;
                let k = lu.index(i, j).expect("in the pattern");
                lu.values_mut()[k] += v;
            }
            assert!(lu.factor(), "n = {n}");
            let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let mut x = b.clone();
            lu.solve(&mut x);
            let xr = a
                .clone()
                .lu()
                .solve(&DVector::from_vec(b))
                .expect("regular");
            let scale = xr.amax().max(1.0);
            for (p, q) in x.iter().zip(xr.iter()) {
                assert!((p - q).abs() <= 1e-12 * scale, "n = {n}: {p} vs {q}");
            }
            // factorising again from cleared values gives the same factors
            let before = lu.vals.clone();
            lu.clear();
            for &(i, j, v) in &e {
                let k = lu.index(i, j).unwrap();
                lu.values_mut()[k] += v;
            }
            assert!(lu.factor());
            assert_eq!(before, lu.vals);
        }
    }

    #[test]
    fn minimum_degree_gives_a_tree_no_fill() {
        let mut rng = Rng(99);
        let n = 500;
        let e = random_sparse(&mut rng, n, 0);
        let pattern: Vec<(usize, usize)> = e.iter().map(|&(i, j, _)| (i, j)).collect();
        let lu = SparseLu::analyse(n, &pattern, usize::MAX).unwrap();
        assert_eq!(lu.fill(), 2 * (n - 1));
        let order = min_degree(n, &pattern);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..n).collect::<Vec<_>>(), "a permutation");
        // a cycle fills: eliminating any node of a 4-cycle joins its two
        // neighbours, one fill entry each way
        let cycle = [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 0),
            (1, 0),
            (2, 1),
            (3, 2),
            (0, 3),
        ];
        assert_eq!(SparseLu::analyse(4, &cycle, usize::MAX).unwrap().fill(), 10);
        // the update cap refuses a dense pattern
        let dense: Vec<(usize, usize)> =
            (0..40).flat_map(|i| (0..40).map(move |j| (i, j))).collect();
        assert!(SparseLu::analyse(40, &dense, 1000).is_none());
    }

    #[test]
    fn sparse_lu_refuses_a_zero_or_tiny_pivot() {
        // [[0, 1], [1, 0]]: regular, but its diagonal pivots are zero
        let p = [(0, 1), (1, 0)];
        let mut lu = SparseLu::analyse(2, &p, usize::MAX).unwrap();
        let (a, b) = (lu.index(0, 1).unwrap(), lu.index(1, 0).unwrap());
        lu.values_mut()[a] = 1.0;
        lu.values_mut()[b] = 1.0;
        assert!(!lu.factor());
        // a pivot of 1e-14 against entries of 1
        let mut lu = SparseLu::analyse(2, &p, usize::MAX).unwrap();
        let (d0, d1) = (lu.index(0, 0).unwrap(), lu.index(1, 1).unwrap());
        lu.values_mut()[d0] = 1e-14;
        lu.values_mut()[d1] = 1.0;
        lu.values_mut()[a] = 1.0;
        lu.values_mut()[b] = 1.0;
        assert!(!lu.factor());
    }

    fn chain_pattern(n: usize) -> Vec<(usize, usize)> {
        let mut p = Vec::new();
        for i in 0..n {
            p.push((i, i));
            if i + 1 < n {
                p.push((i, i + 1));
                p.push((i + 1, i));
            }
        }
        p
    }

    #[test]
    fn rcm_recovers_the_bandwidth_of_a_shuffled_chain() {
        let mut rng = Rng(777);
        for n in [1usize, 2, 5, 100, 1000] {
            let s = shuffle(&mut rng, n); // s[k] = new name of chain node k
            let pat: Vec<(usize, usize)> = chain_pattern(n)
                .into_iter()
                .map(|(i, j)| (s[i], s[j]))
                .collect();
            let perm = rcm(n, &pat);
            let mut seen = perm.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "a permutation");
            let inv = invert(&perm);
            assert_eq!(bandwidth(&pat, Some(&inv)), (n.min(2) - 1, n.min(2) - 1));
            if n >= 100 {
                assert!(bandwidth(&pat, None).0 > 10, "the shuffle spread the band");
            }
        }
        // two components and an isolated node
        let pat = vec![(0, 3), (3, 0), (3, 5), (5, 3), (1, 4), (4, 1), (2, 2)];
        let perm = rcm(6, &pat);
        assert_eq!(bandwidth(&pat, Some(&invert(&perm))), (1, 1));
    }

    #[test]
    fn rcm_orders_a_chain_of_cells_to_a_small_band() {
        // 2 states per cell (x_i, v_i); x_i couples to v_i, v_i to x_{i-1},
        // x_i, v_{i±1}; numbered x_0..x_{N-1}, v_0..v_{N-1} (band N).
        let cells = 300;
        let mut pat = Vec::new();
        for i in 0..cells {
            let (x, v) = (i, cells + i);
            pat.push((x, v));
            pat.push((v, x));
            pat.push((v, v));
            if i > 0 {
                pat.push((v, i - 1));
                pat.push((v, cells + i - 1));
                pat.push((cells + i - 1, x));
            }
        }
        assert!(bandwidth(&pat, None).0 >= cells - 1);
        let inv = invert(&rcm(2 * cells, &pat));
        let (kl, ku) = bandwidth(&pat, Some(&inv));
        assert!(kl <= 3 && ku <= 3, "({kl}, {ku})");
    }

    #[test]
    fn lu_of_a_permuted_band_matrix() {
        // a band matrix with rows and columns shuffled: RCM + band LU solve it
        let mut rng = Rng(4242);
        let n = 120;
        let a = random_band(&mut rng, n, 2, 2, false);
        let s = shuffle(&mut rng, n);
        let mut ap = DMatrix::zeros(n, n);
        let mut pat = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if a[(i, j)] != 0.0 {
                    ap[(s[i], s[j])] = a[(i, j)];
                    pat.push((s[i], s[j]));
                }
            }
        }
        let perm = rcm(n, &pat);
        let inv = invert(&perm);
        let (kl, ku) = bandwidth(&pat, Some(&inv));
        assert!(kl <= 4 && ku <= 4, "({kl}, {ku})");
        let mut b = BandLu::new(n, kl, ku);
        for &(i, j) in &pat {
            let k = b.index(inv[i], inv[j]).unwrap();
            b.values_mut()[k] = ap[(i, j)];
        }
        assert!(b.factor());
        let rhs: Vec<f64> = (0..n).map(|_| rng.next()).collect();
        let mut x: Vec<f64> = perm.iter().map(|&p| rhs[p]).collect();
        b.solve(&mut x);
        let mut xo = vec![0.0; n];
        for (k, &p) in perm.iter().enumerate() {
            xo[p] = x[k];
        }
        let x_ref = ap.lu().solve(&DVector::from_vec(rhs)).unwrap();
        assert!(max_diff(&xo, x_ref.as_slice()) <= 1e-10 * x_ref.amax().max(1.0));
    }

    #[test]
    fn column_groups_of_a_band() {
        let n = 50;
        let pat = chain_pattern(n);
        let order: Vec<usize> = (0..n).collect();
        let (color, k) = color_columns(n, &pat, &order);
        assert_eq!(k, 3);
        for &(i, j) in &pat {
            for &(i2, j2) in &pat {
                if i == i2 && j != j2 {
                    assert_ne!(color[j], color[j2]);
                }
            }
        }
    }
}
