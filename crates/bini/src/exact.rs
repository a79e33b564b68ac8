//! The exact inner solve: CG preconditioned by one algebraic multigrid cycle
//! per iteration ([`crate::amg`]), warm-started, run to a relative residual of
//! [`EXACT_TOL`].
//!
//! Why this solver (measured on this 2-core machine, ARCHITECTURE.md):
//! Jacobi PCG needs 10^3-10^4 iterations per solve at this tolerance, growing
//! with the grid side; a geometric 2 x 2 multigrid stalls once the bilateral
//! weights cut the grid at discontinuities (80+ iterations per solve on
//! Fig5_plant); aggregation along strong couplings with a full W-cycle keeps
//! it at about 15 (Fig5_plant: 2027 CG iterations over 134 IRLS steps, 51 s
//! in all, when measured). A supernodal Cholesky (faer) costs about 0.7 s
//! numeric per IRLS step at Fig5_plant's size, more than a whole AMG-CG solve
//! (~0.35 s then; ~0.21 s since the coarse sweeps read only what they need,
//! and the fine level, the large coarse levels and the CG run on two
//! threads).

use crate::amg::Amg;
use crate::par::{self, Raw};
use crate::pcg::{self, CgInfo, CgWork};
use crate::problem::Problem;
use crate::stencil::{self, Chunk, Stencil};

/// Relative residual `||b - A x|| / ||b||` at which the exact solve stops.
pub(crate) const EXACT_TOL: f64 = 1e-6;
/// Multigrid-CG iterations before falling back to Jacobi PCG (measured: 20-40
/// per solve on the BiNI examples).
const MG_MAX_ITER: usize = 400;

pub(crate) struct ExactSolver {
    mg: Amg,
    /// Fixed chunks of the CG passes (see [`crate::par`]).
    chunks: Vec<Chunk>,
    parallel: bool,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

impl ExactSolver {
    /// `parallel`: run the passes over the unknowns on rayon's pool (the
    /// results do not depend on it).
    pub fn new(p: &Problem, width: usize, parallel: bool) -> Self {
        let n = p.n;
        Self {
            mg: Amg::new(p, width, parallel),
            chunks: stencil::make_chunks(&p.segments),
            parallel,
            r: vec![0.0; n + 2],
            z: vec![0.0; n + 2],
            p: vec![0.0; n + 2],
            q: vec![0.0; n + 2],
        }
    }

    pub fn solve(
        &mut self,
        problem: &Problem,
        a: &Stencil,
        rhs: &[f64],
        x: &mut [f64],
        max_iter: usize,
    ) -> CgInfo {
        let n = problem.n;
        let segs = &problem.segments;
        assert!(rhs.len() == n + 2 && x.len() == n + 2);
        let b_norm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
        if b_norm == 0.0 {
            x.fill(0.0);
            return CgInfo {
                iterations: 0,
                converged: true,
            };
        }
        self.mg.refill(problem, a);
        let threshold = EXACT_TOL * b_norm;
        let (chunks, parallel) = (&self.chunks, self.parallel);
        // Each pass below touches, per chunk, only that chunk's own range
        // of the vectors it writes (`Raw::range`); the vectors it reads
        // elsewhere are not written during the pass.
        let (xs, rs, ps, qs) = (
            Raw::new(x),
            Raw::new(&mut self.r),
            Raw::new(&mut self.p),
            Raw::new(&mut self.q),
        );
        let rr = par::sum(chunks, parallel, |c| {
            let (lo, hi) = c.pixels;
            // SAFETY: x is read-only in this pass; q and r own range only.
            let (xa, qc, rc) = unsafe { (xs.all(), qs.range(lo, hi), rs.range(lo, hi)) };
            a.apply_dot(&segs[c.segments.0..c.segments.1], xa, qc, lo);
            let mut rr = 0.0;
            for (k, (ri, qi)) in rc.iter_mut().zip(qc.iter()).enumerate() {
                *ri = rhs[lo + k] - qi;
                rr += *ri * *ri;
            }
            rr
        });
        if rr.sqrt() <= threshold {
            return CgInfo {
                iterations: 0,
                converged: true,
            };
        }
        // r and p are reached only through their `Raw`s from here on (a
        // direct borrow would invalidate the raw pointers).
        // SAFETY: nothing writes r during the cycle, nor p during the copy.
        let mut rz = self.mg.apply(problem, a, unsafe { rs.all() }, &mut self.z);
        unsafe { ps.range(0, n + 2) }.copy_from_slice(&self.z);
        let mg_cap = max_iter.min(MG_MAX_ITER);
        for it in 1..=mg_cap {
            let pq = par::sum(chunks, parallel, |c| {
                let (lo, hi) = c.pixels;
                // SAFETY: p is read-only in this pass; q own range only.
                let (pa, qc) = unsafe { (ps.all(), qs.range(lo, hi)) };
                a.apply_dot(&segs[c.segments.0..c.segments.1], pa, qc, lo)
            });
            if !(pq > 0.0 && rz > 0.0) {
                // The over-corrected cycle lost definiteness on this system:
                // continue with the plain cycle (scale 1, always SPD), and
                // with Jacobi PCG if even that breaks down.
                if self.mg.scale != 1.0 {
                    self.mg.scale = 1.0;
                    let info = self.solve(problem, a, rhs, x, max_iter.saturating_sub(it));
                    return CgInfo {
                        iterations: it + info.iterations,
                        converged: info.converged,
                    };
                }
                return self.fallback(problem, a, rhs, x, max_iter, it);
            }
            let alpha = rz / pq;
            let rr = par::sum(chunks, parallel, |c| {
                let (lo, hi) = c.pixels;
                // SAFETY: every vector touched here is accessed in own range only.
                let (xc, rc, pc, qc) = unsafe {
                    (
                        xs.range(lo, hi),
                        rs.range(lo, hi),
                        ps.range(lo, hi),
                        qs.range(lo, hi),
                    )
                };
                let mut rr = 0.0;
                for k in 0..xc.len() {
                    xc[k] += alpha * pc[k];
                    rc[k] -= alpha * qc[k];
                    rr += rc[k] * rc[k];
                }
                rr
            });
            if rr.sqrt() <= threshold {
                return CgInfo {
                    iterations: it,
                    converged: true,
                };
            }
            // SAFETY: nothing writes r during the cycle.
            let rz_new = self.mg.apply(problem, a, unsafe { rs.all() }, &mut self.z);
            let beta = rz_new / rz;
            rz = rz_new;
            let zv = &self.z;
            par::each(chunks, parallel, |c| {
                let (lo, hi) = c.pixels;
                // SAFETY: own range only.
                let pc = unsafe { ps.range(lo, hi) };
                for (k, pk) in pc.iter_mut().enumerate() {
                    *pk = zv[lo + k] + beta * *pk;
                }
            });
        }
        self.fallback(problem, a, rhs, x, max_iter, mg_cap)
    }

    /// Jacobi PCG to the same tolerance from the current `x`.
    fn fallback(
        &mut self,
        problem: &Problem,
        a: &Stencil,
        rhs: &[f64],
        x: &mut [f64],
        max_iter: usize,
        done: usize,
    ) -> CgInfo {
        let inv_diag = &mut self.z;
        pcg::jacobi_inverse(&a.diag, inv_diag);
        let chunks = stencil::make_chunks(&problem.segments);
        let mut work = CgWork::new(problem.n);
        let info = pcg::solve(
            &pcg::StencilOp {
                problem,
                chunks: &chunks,
                a,
            },
            inv_diag,
            rhs,
            x,
            EXACT_TOL,
            max_iter.saturating_sub(done).max(1),
            1,
            &mut work,
        );
        CgInfo {
            iterations: done + info.iterations,
            converged: info.converged,
        }
    }
}
