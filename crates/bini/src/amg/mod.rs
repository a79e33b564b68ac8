//! The crate's one algebraic multigrid: [`Amg`] for the BiNI normal
//! equations (matrix-free fine level on the pixel stencil) and
//! [`AssembledAmg`] for the continuous-components graph systems (every level
//! in compressed rows), over the same coarse [`level::Level`]s, two-half
//! sweeps, Galerkin product, W-cycle and dense coarsest solve; they differ in
//! the fine level and the [`Aggregation`] rule.
//!
//! The system matrix `A'WA` is a weighted graph Laplacian on the 4-neighbour
//! pixel graph (plus a diagonal from a depth prior). Across a detected depth
//! discontinuity the bilateral weights make the couplings nearly vanish, so
//! fixed geometric 2 x 2 blocks would glue the two sides together on coarse
//! levels and ruin convergence. Instead each level aggregates unknowns along
//! *strong* couplings only (a coupling is strong when it is at least 0.25
//! times the node's largest one, [`Aggregation::Strength`]), greedily, as in
//! smoothed aggregation AMG; the Galerkin operator `P' A P` of the
//! piecewise-constant prolongation is formed per IRLS step (aggregates follow
//! the weights).
//!
//! The fine level keeps the matrix-free stencil and is smoothed by red-black
//! Gauss-Seidel (red then black before the coarse correction, black then red
//! after); coarse levels are CSR matrices smoothed by forward/backward
//! Gauss-Seidel; the coarsest is solved by a dense semi-definite Cholesky. The
//! W-cycle is therefore symmetric and serves as a CG preconditioner.

mod aggregation;
mod assembled;
mod coarsen;
mod cycle;
mod dense;
mod fine;
mod halves;
mod level;

use aggregation::aggregate_strength;
pub(crate) use aggregation::Aggregation;
pub(crate) use assembled::AssembledAmg;
use coarsen::{coarse_levels, galerkin};
use cycle::solve_coarse;
use dense::DenseSemidefinite;
use fine::{each_red, half_sweep, red_residual};
use level::Level;

use crate::par::{self, Raw};
use crate::problem::{Problem, NONE};
use crate::stencil::{self, Chunk, Stencil};

/// Stop coarsening at this many unknowns (solved densely).
pub(super) const COARSEST_MAX: usize = 150;
/// Over-correction of the piecewise-constant coarse correction (a standard
/// remedy for plain aggregation, whose coarse spaces are too smooth); chosen by
/// measurement on the BiNI examples (1.0 to 1.9 tried).
pub(crate) const COARSE_SCALE: f64 = 1.6;
pub(super) const UNSET: u32 = u32::MAX;
/// Relative floor on the diagonals the smoothers and the coarsest solve
/// divide by. The bilateral weights can all but cut a pixel or a region off
/// the rest (couplings of 1e-30 and less); dividing by such a diagonal would
/// put huge, nearly-null-space components into the preconditioned residual,
/// and rounding in `p'Ap` then breaks CG. The preconditioner need not be exact,
/// only SPD and bounded.
pub(super) const DIAG_FLOOR: f64 = 1e-10;

pub(crate) struct Amg {
    /// Fixed chunks of the fine level's passes (see [`crate::par`]).
    chunks: Vec<Chunk>,
    /// Run the fine level's passes on rayon's pool.
    parallel: bool,
    /// Fine-level residuals of the red unknowns, before restriction.
    red_residual: Vec<f64>,
    colour: Vec<u8>,
    fine_inv_diag: Vec<f64>,
    /// Aggregate (0-based, level 1) of each fine unknown (guarded index).
    fine_agg: Vec<u32>,
    coarse: Vec<Level>,
    dense: DenseSemidefinite,
    /// Unknowns per level, for reports.
    pub sizes: Vec<usize>,
    /// Coarse-correction scale in use ([`COARSE_SCALE`], or 1 after a breakdown).
    pub scale: f64,
}

impl Amg {
    pub fn new(p: &Problem, width: usize, parallel: bool) -> Self {
        let colour = p
            .segments
            .iter()
            .map(|s| {
                let px = p.pixel[s.start as usize - 1] as usize;
                ((px % width + px / width) % 2) as u8
            })
            .collect();
        let n = p.n;
        Self {
            chunks: stencil::make_chunks(&p.segments),
            parallel,
            red_residual: vec![0.0; n + 2],
            colour,
            fine_inv_diag: vec![0.0; n + 2],
            fine_agg: vec![UNSET; n + 2],
            coarse: Vec::new(),
            dense: DenseSemidefinite::new(0),
            sizes: Vec::new(),
            scale: COARSE_SCALE,
        }
    }

    /// Rebuilds the hierarchy for the current fine stencil.
    pub fn refill(&mut self, p: &Problem, a: &Stencil) {
        let n = p.n;
        let floor = DIAG_FLOOR * a.diag[1..=n].iter().fold(0.0f64, |m, &d| m.max(d));
        for i in 1..=n {
            self.fine_inv_diag[i] = 1.0 / a.diag[i].max(floor).max(f64::MIN_POSITIVE);
        }
        self.sizes = vec![n];
        // Keep the previous step's buffers (same sizes, roughly) to refill.
        let mut spare: Vec<Level> = std::mem::take(&mut self.coarse);
        spare.reverse();
        // Fine-level neighbours with their (negated, positive) couplings.
        let neighbours = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            for (j, c) in [
                (p.right[i], a.right[i]),
                (p.left[i], a.right[i - 1]),
                (p.down[i], a.down[i]),
                (
                    p.up[i],
                    if p.up[i] == NONE {
                        0.0
                    } else {
                        a.down[p.up[i] as usize]
                    },
                ),
            ] {
                if j != NONE {
                    f(j as usize - 1, c);
                }
            }
        };
        if n <= COARSEST_MAX {
            self.fine_agg.fill(UNSET);
            self.dense = DenseSemidefinite::new(n);
            let diag: Vec<f64> = a.diag[1..=n].to_vec();
            self.dense
                .factor_from(n, &diag, |i, f| neighbours(i + 1, f), 0.0);
            return;
        }
        let diag0: Vec<f64> = a.diag[1..=n].to_vec();
        let (agg, nc) = aggregate_strength(n, |i, f| neighbours(i + 1, f));
        self.fine_agg[1..=n].copy_from_slice(&agg);
        let first = galerkin(
            n,
            &diag0,
            &agg,
            nc,
            |i, f| neighbours(i + 1, f),
            spare.pop(),
        );
        (self.coarse, self.dense) = coarse_levels(
            first,
            self.parallel,
            Aggregation::Strength,
            &mut spare,
            &mut self.sizes,
        );
    }

    /// `z = M^-1 r`: one cycle from zero, one red-black sweep before and after
    /// the coarse correction on the fine level (measured on Fig5_plant: 2 and
    /// 3 sweeps cut CG iterations by 7 % and 10 % but cost more time). The fine level exploits red-black
    /// structure: after the forward sweep (red, then black) the black
    /// residuals are zero, so only red residuals are restricted; the backward
    /// sweep (black, then red) overwrites every black value before reading
    /// it, so the coarse correction is added to red unknowns only. Both are
    /// exact rewrites of the plain cycle, not approximations. The fine-level
    /// passes run over fixed chunks ([`crate::par`]); the coarse levels run on
    /// the calling thread. Returns `r'z`.
    pub fn apply(&mut self, p: &Problem, a: &Stencil, r: &[f64], z: &mut [f64]) -> f64 {
        let n = p.n;
        if self.coarse.is_empty() {
            self.dense.solve(&r[1..=n], &mut z[1..=n]);
            return (1..=n).map(|i| r[i] * z[i]).sum();
        }
        let (segs, colour, inv) = (&p.segments, &self.colour, &self.fine_inv_diag);
        let (chunks, parallel) = (&self.chunks, self.parallel);
        assert!(r.len() == n + 2 && z.len() == n + 2 && inv.len() == n + 2);
        let zs = Raw::new(z);
        // Forward sweep from zero: red = D^-1 b (its neighbours are zero), then black.
        each_red(chunks, parallel, segs, colour, |i| {
            // SAFETY: i <= n lies in this chunk, which alone touches it.
            unsafe { zs.set(i, r[i] * inv[i]) };
        });
        half_sweep(chunks, parallel, segs, colour, 1, a, inv, r, zs);
        let res = Raw::new(&mut self.red_residual);
        par::each(chunks, parallel, |c| {
            red_residual(
                &segs[c.segments.0..c.segments.1],
                &colour[c.segments.0..c.segments.1],
                a,
                r,
                zs,
                res,
            )
        });
        let cb = &mut self.coarse[0].b;
        cb.fill(0.0);
        let agg = &self.fine_agg;
        for (s, &c0) in segs.iter().zip(colour) {
            let first = usize::from(c0 != 0);
            for i in (s.start as usize + first..s.end as usize).step_by(2) {
                cb[agg[i] as usize] += self.red_residual[i];
            }
        }
        solve_coarse(&mut self.coarse, &self.dense, 0, self.scale);
        let (e, scale) = (&self.coarse[0].x, self.scale);
        each_red(chunks, parallel, segs, colour, |i| {
            // SAFETY: i lies in this chunk, which alone touches it.
            unsafe { zs.set(i, zs.get(i) + scale * e[agg[i] as usize]) };
        });
        half_sweep(chunks, parallel, segs, colour, 1, a, inv, r, zs);
        half_sweep(chunks, parallel, segs, colour, 0, a, inv, r, zs);
        par::sum(chunks, parallel, |c| {
            // SAFETY: z is only read during this pass.
            let zc = &unsafe { zs.all() }[c.pixels.0..c.pixels.1];
            r[c.pixels.0..c.pixels.1]
                .iter()
                .zip(zc.iter())
                .map(|(ri, zi)| ri * zi)
                .sum()
        })
    }
}
