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
//! in all). A supernodal Cholesky (faer) costs about 0.7 s numeric per IRLS
//! step at Fig5_plant's size, more than a whole AMG-CG solve (~0.35 s).

use crate::amg::Amg;
use crate::pcg::{self, CgInfo, CgWork};
use crate::problem::Problem;
use crate::stencil;
use crate::stencil::Stencil;

/// Relative residual `||b - A x|| / ||b||` at which the exact solve stops.
pub(crate) const EXACT_TOL: f64 = 1e-6;
/// Multigrid-CG iterations before falling back to Jacobi PCG (measured: 20-40
/// per solve on the BiNI examples).
const MG_MAX_ITER: usize = 400;

pub(crate) struct ExactSolver {
    mg: Amg,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

impl ExactSolver {
    pub fn new(p: &Problem, width: usize) -> Self {
        let n = p.n;
        Self {
            mg: Amg::new(p, width),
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
        let (r, z, p, q) = (&mut self.r, &mut self.z, &mut self.p, &mut self.q);
        a.apply_dot(segs, x, &mut q[1..], 1);
        let mut rr = 0.0;
        for i in 1..=n {
            r[i] = rhs[i] - q[i];
            rr += r[i] * r[i];
        }
        if rr.sqrt() <= threshold {
            return CgInfo {
                iterations: 0,
                converged: true,
            };
        }
        self.mg.apply(problem, a, r, z);
        p.copy_from_slice(z);
        let mut rz: f64 = (1..=n).map(|i| r[i] * z[i]).sum();
        let mg_cap = max_iter.min(MG_MAX_ITER);
        for it in 1..=mg_cap {
            let pq = a.apply_dot(segs, p, &mut q[1..], 1);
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
            let mut rr = 0.0;
            for i in 1..=n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                rr += r[i] * r[i];
            }
            if rr.sqrt() <= threshold {
                return CgInfo {
                    iterations: it,
                    converged: true,
                };
            }
            self.mg.apply(problem, a, r, z);
            let rz_new: f64 = (1..=n).map(|i| r[i] * z[i]).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 1..=n {
                p[i] = z[i] + beta * p[i];
            }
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
