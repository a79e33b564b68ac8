//! The final pixel-level refinement of continuous-components integration
//! (relief's addition to the paper's method; see the crate-level list in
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
//! Measured on the eight DiLiGenT objects (MADE mm, without → with, at most
//! 5 CG steps): bear 0.039 → 0.018, buddha 0.174 → 0.167, cat 0.063 →
//! 0.039, cow 0.084 → 0.078, pot2 0.135 → 0.126, reading 0.097 → 0.090,
//! pot1 0.417 → 0.423, goblet 2.19 → 2.20. Solving it fully (to 1e-4, 8-25
//! steps) gives the same picture (bear 0.017, buddha 0.155, cat 0.034, pot1
//! 0.437) at about twice the cost.

use super::edges::Edges;
use super::graph::{mg_cg, GraphSystem};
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
    if iterations == 0 || edges.a.is_empty() {
        return 0;
    }
    let n = u.len();
    let mut ends = Vec::with_capacity(edges.len());
    let mut weights = Vec::with_capacity(edges.len());
    let mut diag = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for e in 0..edges.len() {
        let w = if edges.continuous[e] {
            1.0
        } else {
            let base = if edges.suspect[e] {
                SUSPECT_WEIGHT
            } else {
                1.0
            };
            base * outlier_factor(residual(edges, u, e)).powi(2)
        };
        let (a, b) = (edges.a[e], edges.b[e]);
        ends.push((a, b));
        weights.push(w);
        diag[a as usize] += w;
        diag[b as usize] += w;
        rhs[a as usize] += w * edges.log_ratio[e];
        rhs[b as usize] -= w * edges.log_ratio[e];
    }
    if let Some((pv, lambda)) = prior {
        for (i, p) in pv.iter().enumerate() {
            if p.is_finite() {
                diag[i] += lambda;
                rhs[i] += lambda * p;
            }
        }
    }
    // The same tiny ridge as the other cc solves: each connected part keeps
    // a determined gauge.
    for d in &mut diag {
        *d *= 1.0 + 1e-12;
    }
    let sys = GraphSystem {
        pairs: &ends,
        weights: &weights,
        diag: &diag,
    };
    mg_cg(&sys, &rhs, u, tol, iterations).0
}
