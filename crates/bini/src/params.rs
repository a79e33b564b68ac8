//! Parameters of [`integrate`](crate::integrate).

use relief_geom::DepthMap;

/// Sigmoid sharpness of the bilateral weights (BiNI paper, Sec. 3.2; upstream default).
pub const DEFAULT_K: f64 = 2.0;
/// IRLS stops when the relative energy change falls below this (upstream default).
pub const DEFAULT_TOL: f64 = 1e-4;
/// At most this many IRLS iterations (linear solves) (upstream default).
pub const DEFAULT_MAX_ITER: usize = 150;
/// IRLS stop window of the reference mode: the relative change of one step
/// (upstream's rule).
pub const DEFAULT_STOP_WINDOW: usize = 1;
/// IRLS stop window of [`BiniParams::exact`]: the energy's relative change over
/// the last 10 steps must fall below 10 x `tol`. BiNI's energy can stall for a
/// step or two and then fall again (supp_limitation2: a change of 4e-6 at
/// step 3, then 97 % lower by step 70), which stops the one-step rule early.
pub const EXACT_STOP_WINDOW: usize = 10;
/// IRLS iteration cap of [`BiniParams::exact`]: twice upstream's, since with
/// exact steps the energy keeps falling where upstream's cap cuts it
/// (supp_limitation3 stops by the window rule at step 264).
pub const EXACT_MAX_ITER: usize = 300;
/// Relative residual at which the reference inner CG stops (upstream default).
pub const REFERENCE_CG_TOL: f64 = 1e-3;
/// Iteration cap of the reference inner CG (upstream default).
pub const REFERENCE_CG_MAX_ITER: usize = 5000;

/// How each IRLS step's linear system is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Solver {
    /// The reference implementation's inner solve: Jacobi-preconditioned CG,
    /// warm-started from the previous depth, stopped at a relative residual of
    /// [`REFERENCE_CG_TOL`] or after [`REFERENCE_CG_MAX_ITER`] iterations. It
    /// reproduces the authors' iteration counts and energies. The inexact inner
    /// solve is part of what the reference computes.
    #[default]
    Reference,
    /// Each IRLS step's system solved to a relative residual of 1e-6 by CG
    /// preconditioned with an algebraic multigrid cycle that aggregates along
    /// strong couplings (so it does not glue the two sides of a detected
    /// discontinuity): the IRLS trajectory of the BiNI energy with (nearly)
    /// exact inner solves. A different answer than the reference's, reaching a
    /// lower energy when run with [`BiniParams::exact`]'s stop rule.
    Exact,
    /// Each IRLS step's system solved directly by a sparse Cholesky
    /// factorisation (faer; fill-reducing ordering and symbolic analysis
    /// once, a numeric factorisation per step), each piece's free constant
    /// held at its current value. The oracle of [`Solver::Exact`]: the same
    /// IRLS trajectory without an inner tolerance, at the cost of the
    /// factor's fill-in (time and memory grow faster than the pixel count).
    /// Run with [`BiniParams::direct`]'s stop rule (the exact mode's).
    Direct,
}

impl Solver {
    /// `"reference"`, `"exact"` or `"direct"`.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Reference => "reference",
            Solver::Exact => "exact",
            Solver::Direct => "direct",
        }
    }
}

/// BiNI's prior weight lambda1 used by the CLI when none is given.
pub const DEFAULT_PRIOR_WEIGHT: f64 = 1e-4;

/// Continuous components' prior weight used by the CLI when none is given:
/// one prior pixel counts as much as one edge.
pub const DEFAULT_CC_PRIOR_WEIGHT: f64 = 1.0;

/// A depth prior: known depths on some pixels pull the solution toward them.
#[derive(Clone, Debug)]
pub struct DepthPrior {
    /// Prior depth per pixel (same size as the normal map); NaN means no prior.
    pub depth: DepthMap,
    /// Weight lambda1 of the prior term (BiNI paper, Eq. 12).
    pub weight: f64,
}

/// Parameters of bilateral normal integration. `Default` gives the paper's and
/// the reference implementation's defaults.
#[derive(Clone, Debug)]
pub struct BiniParams {
    /// Sigmoid sharpness k of the bilateral weights; k = 0 gives equal weights
    /// (a Poisson-style smooth integration).
    pub k: f64,
    /// Relative energy change (per step, averaged over `stop_window` steps)
    /// below which IRLS stops.
    pub tol: f64,
    /// IRLS stops at step `i` when `|E(i - w) - E(i)| / E(i - w) < w * tol`
    /// for `w = stop_window` (`E(0)` is the energy before the first solve).
    /// 1 is upstream's rule; [`EXACT_STOP_WINDOW`] that of the exact mode.
    pub stop_window: usize,
    /// Maximum number of IRLS iterations.
    pub max_iter: usize,
    /// Inner solver.
    pub solver: Solver,
    /// Relative residual tolerance of the inner CG (reference solver only).
    pub cg_tol: f64,
    /// Iteration cap of the inner CG.
    pub cg_max_iter: usize,
    /// Pixels whose normal faces the camera less than this cosine are excluded
    /// (counted as grazing). `None` (the default, as the reference) keeps them:
    /// BiNI's equations are scaled by the facing component rather than divided
    /// by it, so grazing and even slightly back-facing normals stay finite.
    pub min_facing_cos: Option<f64>,
    /// Optional depth prior.
    pub prior: Option<DepthPrior>,
    /// Worker threads of the inner solve (`0`: automatic, up to two, one per
    /// 8k unknowns). The exact solver only tells one from more: above 1 it
    /// runs on rayon's pool, with all of that pool's threads. Results do not
    /// depend on it. The direct solver factorises on this many of rayon's
    /// threads.
    pub threads: usize,
}

impl Default for BiniParams {
    fn default() -> Self {
        Self {
            k: DEFAULT_K,
            tol: DEFAULT_TOL,
            stop_window: DEFAULT_STOP_WINDOW,
            max_iter: DEFAULT_MAX_ITER,
            solver: Solver::Reference,
            cg_tol: REFERENCE_CG_TOL,
            cg_max_iter: REFERENCE_CG_MAX_ITER,
            min_facing_cos: None,
            prior: None,
            threads: 0,
        }
    }
}

impl BiniParams {
    /// The exact mode: [`Solver::Exact`] with a stop rule and a cap that let
    /// the exact IRLS run to its end ([`EXACT_STOP_WINDOW`],
    /// [`EXACT_MAX_ITER`]); everything else as [`Default`].
    pub fn exact() -> Self {
        Self {
            solver: Solver::Exact,
            stop_window: EXACT_STOP_WINDOW,
            max_iter: EXACT_MAX_ITER,
            ..Self::default()
        }
    }

    /// [`Solver::Direct`] with the exact mode's stop rule and cap, so that
    /// the two differ only in how each step is solved.
    pub fn direct() -> Self {
        Self {
            solver: Solver::Direct,
            ..Self::exact()
        }
    }
}
