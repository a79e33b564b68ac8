//! The multigrid of an assembled matrix (the continuous-components graph
//! systems): every level, the finest included, a [`Level`] of the one stack.

use super::aggregation::Aggregation;
use super::coarsen::{coarse_levels, level_of};
use super::cycle::cycle;
use super::dense::DenseSemidefinite;
use super::level::Level;
use super::COARSE_SCALE;
use crate::csr::Csr;

/// A symmetric multigrid preconditioner for a weighted graph Laplacian (plus
/// a non-negative diagonal) given in compressed rows: one cycle from zero, a
/// forward Gauss-Seidel sweep before the coarse correction and a backward
/// one after (in two row halves on large levels), two coarse visits per
/// coarse level (a W-cycle), each coarse correction scaled by
/// [`COARSE_SCALE`] as in the exact mode, the dense semi-definite solve at
/// the bottom.
pub(crate) struct AssembledAmg {
    levels: Vec<Level>,
    dense: DenseSemidefinite,
}

impl AssembledAmg {
    /// The hierarchy of `a` under `aggregation`; the two halves of large
    /// levels run side by side on rayon's pool (the same bits on any thread
    /// count).
    pub fn new(a: Csr, aggregation: Aggregation) -> Self {
        let fine = level_of(a);
        let (levels, dense) =
            coarse_levels(fine, true, aggregation, &mut Vec::new(), &mut Vec::new());
        Self { levels, dense }
    }

    /// The finest level's matrix (its rows' entries lower columns first).
    pub fn matrix(&self) -> &Csr {
        &self.levels[0].a
    }

    /// `z = M^-1 r`.
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.levels[0].b.copy_from_slice(r);
        cycle(&mut self.levels, &self.dense, 0, COARSE_SCALE, false);
        z.copy_from_slice(&self.levels[0].x);
    }

    /// The rows of the finest level that read across its two halves, or
    /// `None` when it is swept in order.
    #[cfg(test)]
    pub fn fine_boundary_rows(&self) -> Option<usize> {
        self.levels[0].halves.as_ref().map(|h| h.boundary_rows())
    }
}
