//! Dense LU with partial pivoting, in place, bit for bit nalgebra's factors (U's diagonal kept as
//! reciprocals), with kernels unrolled for orders up to 12.

/// Dense `n × n` LU with partial pivoting, column-major, in place.
#[derive(Clone, Debug, Default)]
pub struct DenseLu {
    n: usize,
    /// The matrix (column-major, `a[j * n + i]` = row `i`, column `j`);
    /// after [`DenseLu::factor`], L (unit diagonal, below) and U, whose
    /// diagonal is kept as reciprocals (the solves multiply: no division).
    pub(super) a: Vec<f64>,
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
