//! The iteration matrix `W = fac·I − J` of the stiff methods: the choice of dense, banded or sparse LU
//! from the model's sparsity pattern, its assembly and factorisation, and the solves.

use super::jacobian::SparseJac;
use super::work::Work;
use crate::linalg::{bandwidth, invert, rcm, BandLu, DenseLu, SparseLu};
use crate::model::Model;
use serde::{Deserialize, Serialize};

/// How RODAS solves with its iteration matrix `W = I/(γh) − J`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinearSolver {
    /// No linear algebra (explicit method).
    #[default]
    None,
    /// Dense LU with partial pivoting (`n²` storage, `n³/3` per
    /// factorisation): models without a sparsity pattern, small models, and
    /// patterns with a wide band.
    Dense,
    /// Banded LU with partial pivoting after a reverse Cuthill–McKee
    /// reordering of the Jacobian's sparsity pattern: `lower` sub- and
    /// `upper` superdiagonals in that order (cost linear in `n` for a fixed
    /// bandwidth).
    Banded {
        /// Subdiagonals.
        lower: usize,
        /// Superdiagonals.
        upper: usize,
    },
    /// Sparse LU after a minimum-degree ordering of the pattern, pivots on
    /// the diagonal (patterns a band does not fit: trees, meshes); `fill`
    /// entries in L and U (none beyond the pattern for a tree).
    Sparse {
        /// Stored entries of L and U besides the diagonal.
        fill: usize,
    },
}

/// Largest model RODAS takes with the dense LU: it stores two dense n×n
/// matrices (the Jacobian and the iteration matrix) and factorises one per
/// step. Models with a narrow-banded sparsity pattern
/// ([`Model::jacobian_pattern`](crate::Model::jacobian_pattern)) take the banded LU, and patterns of little
/// fill the sparse LU; those have no such limit.
pub const RODAS_MAX_STATES: usize = 5000;
/// Smallest model for which RODAS considers the banded LU.
pub const BANDED_MIN_STATES: usize = 32;

/// Largest number of update operations per factorisation of RODAS's sparse
/// LU (12 bytes of index each); beyond it, dense or an error.
pub const SPARSE_MAX_UPDATES: usize = 50_000_000;

/// The iteration matrix and its factors.
#[derive(Default)]
pub(super) enum Lin {
    /// Explicit methods.
    #[default]
    None,
    /// Assembled from the dense `Work::jac`.
    Dense(DenseLu),
    /// Assembled from the pattern values, rows and columns renumbered by
    /// `perm` (`perm[new] = old`).
    Banded {
        lu: BandLu,
        perm: Vec<usize>,
        /// Storage position of each pattern entry (`usize::MAX`: ignored).
        pos: Vec<usize>,
        /// Storage position of each diagonal entry.
        dpos: Vec<usize>,
        tmp: Vec<f64>,
    },
    /// Assembled from the pattern values into the sparse factor's storage.
    Sparse {
        lu: SparseLu,
        /// Storage position of each pattern entry (`usize::MAX`: ignored).
        pos: Vec<usize>,
        /// Storage position of each diagonal entry.
        dpos: Vec<usize>,
    },
}

impl Lin {
    /// Solve with the factors in place; `false` on a zero pivot.
    pub(super) fn solve(&mut self, b: &mut [f64]) -> bool {
        match self {
            Lin::None => true,
            Lin::Dense(lu) => lu.solve(b),
            Lin::Banded { lu, perm, tmp, .. } => {
                for (t, &p) in tmp.iter_mut().zip(perm.iter()) {
                    *t = b[p];
                }
                lu.solve(tmp);
                for (t, &p) in tmp.iter().zip(perm.iter()) {
                    b[p] = *t;
                }
                true
            }
            Lin::Sparse { lu, .. } => {
                lu.solve(b);
                true
            }
        }
    }
}

/// `W = fac·I − J` into a factor's storage: the pattern's values at
/// `pos` (`usize::MAX`: not stored), `fac` added at the diagonal's `dpos`.
pub(super) fn assemble_w(w: &mut [f64], pos: &[usize], dpos: &[usize], vals: &[f64], fac: f64) {
    for (&p, &v) in pos.iter().zip(vals) {
        if p != usize::MAX {
            w[p] = -v;
        }
    }
    for &p in dpos {
        w[p] += fac;
    }
}

/// Choose RODAS's linear solver from the model's sparsity pattern: banded
/// when the pattern exists and its reverse Cuthill–McKee bandwidth is small
/// beside `n`, dense otherwise (refused beyond [`RODAS_MAX_STATES`]).
pub(super) fn setup_linear<M: Model + ?Sized>(
    model: &M,
    n: usize,
) -> Result<(Lin, Option<SparseJac>, LinearSolver), String> {
    let too_big = |n: usize| {
        format!(
            "rodas works with dense {n}×{n} matrices ({:.1} GB) and is limited to {RODAS_MAX_STATES} states \
             unless the model's Jacobian pattern is banded or sparse with little fill; use dopri5 or rk4 for this model",
            2.0 * 8.0 * (n as f64).powi(2) / 1e9
        )
    };
    let Some(pattern) = model.jacobian_pattern() else {
        if n > RODAS_MAX_STATES {
            return Err(too_big(n));
        }
        return Ok((Lin::Dense(DenseLu::new(n)), None, LinearSolver::Dense));
    };
    let valid: Vec<(usize, usize)> = pattern
        .iter()
        .copied()
        .filter(|&(i, j)| i < n && j < n)
        .collect();
    // below BANDED_MIN_STATES the matrix is dense whatever its band: no
    // ordering to compute (it was a third of a small model's set-up)
    let small = n < BANDED_MIN_STATES;
    let (perm, inv, kl, ku) = if small {
        (Vec::new(), Vec::new(), 0, 0)
    } else {
        let perm = rcm(n, &valid);
        let inv = invert(&perm);
        let (kl, ku) = bandwidth(&valid, Some(&inv));
        (perm, inv, kl, ku)
    };
    let width = 2 * kl + ku + 1;
    let banded = !small
        && (4 * width <= n
            || (n > RODAS_MAX_STATES && width * n <= 2 * RODAS_MAX_STATES * RODAS_MAX_STATES));
    // beyond a band: a sparse LU when its fill keeps it cheaper than dense
    let sparse = if !banded && n >= BANDED_MIN_STATES {
        let dense_cost = (n as f64).powi(3) / 12.0;
        let cap = (SPARSE_MAX_UPDATES as f64).min(dense_cost) as usize;
        SparseLu::analyse(n, &valid, cap)
    } else {
        None
    };
    if !banded && sparse.is_none() && n > RODAS_MAX_STATES {
        return Err(too_big(n));
    }
    let group_order = if banded { perm.clone() } else { Vec::new() };
    let mut col_ptr = vec![0usize; n + 1];
    for &(i, j) in &pattern {
        if i < n && j < n {
            col_ptr[j + 1] += 1;
        }
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    let mut fill = col_ptr.clone();
    let mut col_ent = vec![0usize; col_ptr[n]];
    for (k, &(i, j)) in pattern.iter().enumerate() {
        if i < n && j < n {
            col_ent[fill[j]] = k;
            fill[j] += 1;
        }
    }
    let sp = SparseJac {
        vals: vec![0.0; pattern.len()],
        pattern,
        groups: Vec::new(),
        group_order,
        col_ptr,
        col_ent,
        dj: vec![0.0; n],
    };
    if let Some(lu) = sparse {
        let pos = sp
            .pattern
            .iter()
            .map(|&(i, j)| {
                if i < n && j < n {
                    lu.index(i, j).expect("entry of the pattern")
                } else {
                    usize::MAX
                }
            })
            .collect();
        let dpos = (0..n).map(|a| lu.index(a, a).expect("diagonal")).collect();
        let fill = lu.fill();
        return Ok((
            Lin::Sparse { lu, pos, dpos },
            Some(sp),
            LinearSolver::Sparse { fill },
        ));
    }
    if !banded {
        return Ok((Lin::Dense(DenseLu::new(n)), Some(sp), LinearSolver::Dense));
    }
    let lu = BandLu::new(n, kl, ku);
    let pos = sp
        .pattern
        .iter()
        .map(|&(i, j)| {
            if i < n && j < n {
                lu.index(inv[i], inv[j]).expect("entry inside the band")
            } else {
                usize::MAX
            }
        })
        .collect();
    let dpos = (0..n).map(|a| lu.index(a, a).expect("diagonal")).collect();
    Ok((
        Lin::Banded {
            lu,
            perm,
            pos,
            dpos,
            tmp: vec![0.0; n],
        },
        Some(sp),
        LinearSolver::Banded {
            lower: kl,
            upper: ku,
        },
    ))
}

impl<M: Model + ?Sized> Work<'_, M> {
    /// Factorise the iteration matrix `W = fac·I − J` from the current
    /// Jacobian (RODAS: `fac = 1/(γh)`; BDF: `1/c`); `false` on a zero pivot.
    #[inline(always)]
    pub(super) fn factor_w<const N: usize>(&mut self, fac: f64) -> bool {
        let n = if N == 0 { self.n } else { N };
        self.stats.factorizations += 1;
        match &mut self.lin {
            Lin::None => true,
            Lin::Dense(lu) => {
                for j in 0..n {
                    for i in 0..n {
                        *lu.at(i, j) = -self.jac[i * n + j];
                    }
                    *lu.at(j, j) += fac;
                }
                lu.factor()
            }
            Lin::Banded { lu, pos, dpos, .. } => {
                lu.clear();
                let vals = &self.sp.as_ref().expect("banded needs the pattern").vals;
                assemble_w(lu.values_mut(), pos, dpos, vals, fac);
                lu.factor()
            }
            Lin::Sparse { lu, pos, dpos } => {
                lu.clear();
                let vals = &self.sp.as_ref().expect("sparse needs the pattern").vals;
                assemble_w(lu.values_mut(), pos, dpos, vals, fac);
                lu.factor()
            }
        }
    }
}
