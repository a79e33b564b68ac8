//! The exact inner solve (placeholder until the multigrid lands): Jacobi PCG
//! to a relative residual of 1e-10.

use crate::pcg::{self, CgInfo, CgWork};
use crate::problem::Problem;
use crate::stencil::{self, Chunk, Stencil};

/// Relative residual of the exact inner solve.
pub(crate) const EXACT_TOL: f64 = 1e-10;

pub(crate) struct ExactSolver {
    chunks: Vec<Chunk>,
    work: CgWork,
    inv_diag: Vec<f64>,
}

impl ExactSolver {
    pub fn new(p: &Problem) -> Self {
        Self {
            chunks: stencil::make_chunks(&p.segments),
            work: CgWork::new(p.n),
            inv_diag: vec![0.0; p.n + 2],
        }
    }

    pub fn solve(
        &mut self,
        p: &Problem,
        a: &Stencil,
        rhs: &[f64],
        x: &mut [f64],
        max_iter: usize,
    ) -> CgInfo {
        pcg::jacobi_inverse(&a.diag, &mut self.inv_diag);
        pcg::solve(
            p,
            &self.chunks,
            a,
            &self.inv_diag,
            rhs,
            x,
            EXACT_TOL,
            max_iter.max(20_000),
            if p.n >= 16_384 { 2 } else { 1 },
            &mut self.work,
        )
    }
}
