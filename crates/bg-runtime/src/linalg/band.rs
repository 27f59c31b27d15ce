//! Banded LU with partial pivoting (LAPACK `dgbtrf`/`dgbtrs` style), and the reverse Cuthill–McKee
//! ordering and bandwidth that bring a pattern to a band.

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
