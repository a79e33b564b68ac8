//! The rasteriser: per-view images of a surfel scene and the backward pass
//! from per-pixel gradients to per-surfel ones, behind the [`Rasteriser`]
//! trait so that another backend (a GPU one) can replace the CPU one.
//!
//! Per pixel, surfels are composited front to back (2DGS paper Sec. 4;
//! facts in `../shared/reference/2dgs.md` §1.3-1.4): with
//! `w_i = α_i Π_{j<i} (1 - α_j)`,
//! colour `Σ w_i c_i + T bg`, alpha `Σ w_i`, depth sum `Σ w_i z_i`,
//! normal `Σ w_i n_i` (camera frame, unnormalised), the median depth (the
//! `z` of the last surfel before which the transmittance is above 0.5) and
//! the depth distortion `Σ_{i>j} w_i w_j (m_i - m_j)²` with
//! `m = f/(f-n) (1 - n/z)`, `n = 0.2`, `f = 100`.

mod bin;
mod cpu;
mod hit;

pub use bin::{TileBins, TILE};
pub use cpu::CpuRasteriser;
pub use hit::{clip_span, hit, hit_in_row, row_setup, Hit, RowSetup};

use crate::scene::{SceneGrad, SurfelScene};
use crate::view::View;
use crate::Real;

/// Far plane of the distortion loss's depth map `m` (2DGS).
pub const DISTORTION_FAR: Real = 100.0;

/// The distortion loss's depth map `m(z) = f/(f-n) (1 - n/z)` and `dm/dz`.
#[inline]
pub fn ndc_depth(z: Real) -> (Real, Real) {
    let n = crate::project::NEAR;
    let f = DISTORTION_FAR;
    let s = f / (f - n);
    (s * (1.0 - n / z), s * n / (z * z))
}

/// What a view renders, row-major images of `width x height`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Colour, composited over the background.
    pub rgb: Vec<[Real; 3]>,
    /// Accumulated opacity `Σ w_i = 1 - T`.
    pub alpha: Vec<Real>,
    /// `Σ w_i z_i`: the expected depth times alpha.
    pub depth_sum: Vec<Real>,
    /// The median depth; 0 where no surfel contributes.
    pub depth_median: Vec<Real>,
    /// `Σ w_i n_i`, camera frame, unnormalised (its length is about alpha).
    pub normal: Vec<[Real; 3]>,
    /// The depth distortion per pixel.
    pub distortion: Vec<Real>,
}

impl Frame {
    /// Resizes every channel to `width x height` and clears it.
    pub fn reset(&mut self, width: usize, height: usize) {
        let n = width * height;
        self.width = width;
        self.height = height;
        for v in [
            &mut self.alpha,
            &mut self.depth_sum,
            &mut self.depth_median,
            &mut self.distortion,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        for v in [&mut self.rgb, &mut self.normal] {
            v.clear();
            v.resize(n, [0.0; 3]);
        }
    }

    /// The expected depth `Σ w_i z_i / Σ w_i` (0 where alpha is 0).
    pub fn depth_expected(&self) -> Vec<Real> {
        self.depth_sum
            .iter()
            .zip(&self.alpha)
            .map(|(&d, &a)| if a > 0.0 { d / a } else { 0.0 })
            .collect()
    }
}

/// Gradients of a loss with respect to a [`Frame`]'s channels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PixelGrads {
    /// d/d rgb.
    pub rgb: Vec<[Real; 3]>,
    /// d/d alpha.
    pub alpha: Vec<Real>,
    /// d/d depth sum.
    pub depth_sum: Vec<Real>,
    /// d/d median depth.
    pub depth_median: Vec<Real>,
    /// d/d normal.
    pub normal: Vec<[Real; 3]>,
    /// d/d distortion.
    pub distortion: Vec<Real>,
}

impl PixelGrads {
    /// Zero gradients for `n` pixels, reusing the storage.
    pub fn reset(&mut self, n: usize) {
        for v in [
            &mut self.alpha,
            &mut self.depth_sum,
            &mut self.depth_median,
            &mut self.distortion,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        for v in [&mut self.rgb, &mut self.normal] {
            v.clear();
            v.resize(n, [0.0; 3]);
        }
    }
}

/// Per-surfel facts of the last backward pass, for densification.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewStats {
    /// Whether the surfel took part in the view.
    pub visible: Vec<bool>,
    /// `‖dL/d(projected centre)‖` in NDC units (pixels · 2 / size), from
    /// the disk branch only, as 2DGS's densification statistic.
    pub centre_grad_ndc: Vec<Real>,
    /// Screen radius, pixels (half the larger side of the screen box).
    pub radius_px: Vec<Real>,
}

/// Counters of one forward and backward pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RasterCounts {
    /// Visible splats.
    pub visible: usize,
    /// Tile-list entries (splat-tile pairs).
    pub tile_entries: usize,
    /// Splat-pixel evaluations in the forward pass.
    pub evaluations: u64,
    /// Seconds: preprocess and binning.
    pub seconds_project: f64,
    /// Seconds: compositing.
    pub seconds_forward: f64,
    /// Seconds: the backward pass (pixels and surfels).
    pub seconds_backward: f64,
}

/// A backend that renders surfel scenes and back-propagates pixel
/// gradients to surfel gradients.
pub trait Rasteriser {
    /// Renders `scene` from `view` with SH up to `sh_degree`, over
    /// `background`.
    fn forward(
        &mut self,
        scene: &SurfelScene,
        view: &View,
        sh_degree: usize,
        background: [Real; 3],
    ) -> &Frame;

    /// After [`forward`](Rasteriser::forward) with the same arguments:
    /// adds to `grad` (sized to the scene) the gradient of a loss whose
    /// gradient with respect to the frame is `pixel_grads`, and fills
    /// `stats`.
    fn backward(
        &mut self,
        scene: &SurfelScene,
        view: &View,
        pixel_grads: &PixelGrads,
        grad: &mut SceneGrad,
        stats: &mut ViewStats,
    );

    /// The counters of the last passes.
    fn counts(&self) -> RasterCounts;
}
