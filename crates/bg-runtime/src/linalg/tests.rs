//! Tests of the factorisations against nalgebra and each other, and of the orderings.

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
    let dense: Vec<(usize, usize)> = (0..40).flat_map(|i| (0..40).map(move |j| (i, j))).collect();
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
