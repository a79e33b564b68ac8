//! The final pixel-level refinement of continuous-components integration
//! (relief's addition to the paper's method; step 6 of the list in
//! [`super`]).
//!
//! The scale IRLS moves whole components: every pixel of a component keeps
//! the shape the fill gave it, and small components hang on the few edges
//! that cross into them. The refinement frees every pixel once more: one
//! weighted least-squares solve over all edges of the 8-neighbourhood,
//!
//! ```text
//! sum_e W_e (u_a - u_b - log_ratio_e)^2  (+ prior),
//! ```
//!
//! with `W_e = 1` on surely continuous edges and, on the others, the soft
//! outlier factor of the edge's current residual, squared (suspect edges
//! times their small weight). Squaring keeps the jumps that cc found cut
//! (a residual of 1e-3 weighs 4e-4) while edges that fit within 1e-5 enter
//! at full weight. It starts from the cc result and takes a few
//! multigrid-preconditioned CG steps ([`super::CcParams::refine_iterations`]).
//!
//! Measured on the eight DiLiGenT objects when it landed (MADE mm, without → with, at most
//! 5 CG steps): bear 0.039 → 0.018, buddha 0.174 → 0.167, cat 0.063 →
//! 0.039, cow 0.085 → 0.078, pot2 0.135 → 0.126, reading 0.097 → 0.090,
//! pot1 0.417 → 0.423, goblet 2.19 → 2.20. Solving it fully (to 1e-4, 8-25
//! steps) gives the same picture (bear 0.017, buddha 0.155, cat 0.034, pot1
//! 0.437) at about twice the cost.

use rayon::prelude::*;

use super::edges::Edges;
use super::graph::gauge_ridge;
use super::multigrid::mg_cg_csr;
use super::{outlier_factor, residual, SUSPECT_WEIGHT};

/// Refines log depths `u` in place; returns the CG iterations taken.
/// `prior` holds prior log depths per unknown (NaN where none) and their
/// weight.
pub(super) fn refine(
    edges: &Edges,
    u: &mut [f64],
    prior: Option<&(Vec<f64>, f64)>,
    iterations: usize,
    tol: f64,
) -> usize {
    if iterations == 0 || edges.len() == 0 {
        return 0;
    }
    let u_now: &[f64] = u;
    let weights: Vec<f64> = (0..edges.len())
        .into_par_iter()
        .with_min_len(4096)
        .map(|e| {
            if edges.continuous[e] {
                1.0
            } else {
                let base = if edges.suspect[e] {
                    SUSPECT_WEIGHT
                } else {
                    1.0
                };
                base * outlier_factor(residual(edges, u_now, e)).powi(2)
            }
        })
        .collect();
    // The system in compressed rows, each pixel's row gathered in parallel
    // (the prior on the diagonal, then the gauge ridge).
    let rows: Vec<u32> = (0..u.len() as u32).collect();
    let (a, rhs) = edges.pixel_csr(
        &rows,
        |j| j,
        |e| Some(weights[e]),
        |i| match prior {
            Some((pv, lambda)) if pv[i].is_finite() => (*lambda, lambda * pv[i]),
            _ => (0.0, 0.0),
        },
        gauge_ridge,
    );
    mg_cg_csr(a, &rhs, u, tol, iterations).0
}
