//! What integration returns: the output maps, the info struct, progress
//! events and the error type.

use relief_geom::{DepthMap, Grid, Mask};

use crate::Solver;

/// Normals shorter than this are treated as missing ("zero normals").
pub const MIN_NORMAL_LENGTH: f64 = 1e-3;

/// Why integration cannot proceed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BiniError {
    /// Normal map and mask (or prior) differ in size.
    #[error("size mismatch: normal map is {normals:?} (width, height) but {what} is {other:?}")]
    SizeMismatch {
        /// What was compared.
        what: &'static str,
        /// Size of the normal map.
        normals: (usize, usize),
        /// Size of the other input.
        other: (usize, usize),
    },
    /// The mask has no pixel inside.
    #[error("the mask is empty: no pixel to integrate")]
    EmptyMask,
    /// Every mask pixel has an unusable normal.
    #[error("no usable normal inside the mask ({non_finite} non-finite, {zero} zero-length, {grazing} grazing)")]
    NoValidNormals {
        /// Pixels with a NaN or infinite component.
        non_finite: usize,
        /// Pixels with a (near-)zero vector.
        zero: usize,
        /// Pixels excluded as grazing.
        grazing: usize,
    },
    /// Every valid pixel is isolated: no two 4-neighbours to relate.
    #[error("the mask has no two 4-connected pixels ({0} isolated pixels): nothing to integrate")]
    OnlyIsolatedPixels(usize),
    /// A method that needs an orthographic projection was given a camera.
    #[error(
        "{0} integration is orthographic only: drop --intrinsics (or use --method bini or poisson)"
    )]
    NeedsOrthographic(&'static str),
    /// A method that needs camera rays was given an orthographic projection.
    #[error("{0} integration needs a perspective camera: give --intrinsics K.txt (or use --method bini or poisson)")]
    NeedsCamera(&'static str),
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The direct solver's Cholesky factorisation met a system that is not
    /// positive definite (after fixing each free constant, see
    /// [`Solver::Direct`]).
    #[error("direct solve: the IRLS system is not positive definite ({0})")]
    NotPositiveDefinite(String),
    /// The direct solver could not be set up (its symbolic analysis or its
    /// workspace, e.g. out of memory).
    #[error("direct solver failed: {0}")]
    DirectSolverFailed(String),
}

/// Pixels removed from the domain, by cause.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Excluded {
    /// Mask pixels whose normal had a NaN or infinite component.
    pub non_finite: usize,
    /// Mask pixels whose normal was shorter than [`MIN_NORMAL_LENGTH`].
    pub zero: usize,
    /// Mask pixels excluded by [`BiniParams::min_facing_cos`](crate::BiniParams::min_facing_cos).
    pub grazing: usize,
    /// Pixels left without any valid 4-neighbour.
    pub isolated: usize,
}

/// Seconds spent per phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Validation, domain and equation set-up.
    pub setup: f64,
    /// Refilling the system per IRLS step.
    pub assemble: f64,
    /// Inner linear solves.
    pub solve: f64,
    /// Weights and energy updates.
    pub weights: f64,
    /// Everything.
    pub total: f64,
}

/// What happened during integration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BiniInfo {
    /// IRLS iterations done (= linear solves).
    pub iterations: usize,
    /// Energy after each iteration (the reference's `energy_list`).
    pub energies: Vec<f64>,
    /// Energy at the start (z = 0, weights 0.5): `0.5 b'b`.
    pub initial_energy: f64,
    /// True when the relative energy change fell below the tolerance.
    pub converged: bool,
    /// Inner CG iterations of each solve.
    pub cg_iterations: Vec<usize>,
    /// Inner solves that hit their iteration cap.
    pub cg_capped: usize,
    /// Pixels integrated.
    pub pixels: usize,
    /// Connected components integrated.
    pub components: usize,
    /// Pixels removed from the domain.
    pub excluded: Excluded,
    /// Mask pixels with a facing cosine <= 0.05 (kept unless excluded).
    pub grazing_kept: usize,
    /// Seconds per phase.
    pub seconds: Timings,
    /// Solver used.
    pub solver: Solver,
    /// Continuous-components integration: initial components (0 otherwise).
    pub continuous_components: usize,
    /// Continuous-components integration: merge steps done.
    pub merges: usize,
    /// Continuous-components integration: edges whose predicted depth ratio
    /// was out of range (kept as weak links).
    pub suspect_edges: usize,
    /// Continuous-components integration: CG steps of the final pixel-level
    /// refinement (0 when it is off).
    pub refine_cg_iterations: usize,
    /// Continuous-components integration: piece pairs whose relative offset
    /// the piece consensus moved.
    pub piece_moves: usize,
    /// Continuous-components integration with a depth prior: pieces moved
    /// as a whole to their prior pixels' depth (the `anchors` module).
    pub prior_piece_moves: usize,
}

impl BiniInfo {
    /// Final energy (the initial one when no iteration ran).
    pub fn energy(&self) -> f64 {
        self.energies.last().copied().unwrap_or(self.initial_energy)
    }
}

/// One IRLS step, as reported to a progress callback.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Iteration just finished (1-based).
    pub iteration: usize,
    /// Maximum iterations.
    pub max_iter: usize,
    /// Energy after it.
    pub energy: f64,
    /// Relative energy change.
    pub relative_change: f64,
    /// Inner CG iterations it took.
    pub cg_iterations: usize,
}

/// Result of [`integrate`](crate::integrate).
#[derive(Clone, Debug)]
pub struct BiniOutput {
    /// Depth along the optical axis; NaN outside the integrated domain.
    pub depth: DepthMap,
    /// Bilateral weight of each pixel's "up" equation (its "down" one has one
    /// minus it); NaN outside.
    pub weights_vertical: Grid<f64>,
    /// Bilateral weight of each pixel's "right" equation (its "left" one has
    /// one minus it); NaN outside.
    pub weights_horizontal: Grid<f64>,
    /// The domain actually integrated (mask minus excluded pixels).
    pub domain: Mask,
    /// Iterations, energies, timings.
    pub info: BiniInfo,
    /// Continuous-components integration: which pieces' depths the input
    /// fixes (`None` for the other methods).
    pub pieces: Option<Pieces>,
}

/// The pieces of a continuous-components result (issue 18): pixels whose
/// log depths are tied together by edges that fit. Two pieces that meet
/// only at depth jumps no normal sees (an object in front of another, a
/// head in front of its own body) have a relative depth that nothing in
/// the normals fixes: every method puts them somewhere. Piece 1, the
/// largest, is the reference; without a depth prior every other piece's
/// depth relative to it is unknown, and with one, the pieces that hold
/// prior pixels are known.
#[derive(Clone, Debug, PartialEq)]
pub struct Pieces {
    /// Per pixel: its piece's index into `pieces` plus one; 0 outside the
    /// domain.
    pub label: Grid<u32>,
    /// The pieces, largest first.
    pub pieces: Vec<Piece>,
}

/// One piece of a continuous-components result ([`Pieces`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// Pixels in it.
    pub pixels: usize,
    /// Of them, pixels with a depth-prior value.
    pub prior_pixels: usize,
    /// Its depth is fixed: the reference piece without a prior, or a piece
    /// holding prior pixels.
    pub known: bool,
    /// A pixel of the piece near its centroid, `(col, row)`: where one
    /// depth-prior value anchors it.
    pub sample: (usize, usize),
}

impl Pieces {
    /// The pieces whose depth is unknown and that hold at least
    /// `min_pixels` pixels: (label, piece).
    pub fn unknown(&self, min_pixels: usize) -> impl Iterator<Item = (u32, &Piece)> {
        self.pieces
            .iter()
            .enumerate()
            .filter(move |(_, p)| !p.known && p.pixels >= min_pixels)
            .map(|(i, p)| (i as u32 + 1, p))
    }
}
