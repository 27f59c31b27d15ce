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

mod band;
mod coloring;
mod dense;
mod sparse;
#[cfg(test)]
mod tests;

pub use band::{bandwidth, invert, rcm, BandLu};
pub use coloring::color_columns;
pub use dense::DenseLu;
pub use sparse::{min_degree, SparseLu};
