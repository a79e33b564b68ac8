#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
//! 2D Gaussian surfels (Huang et al., "2D Gaussian Splatting for
//! Geometrically Accurate Radiance Fields", SIGGRAPH 2024) on the CPU, with
//! the normal prior of the StableNormal author's 2DGS fork. Pure
//! computation: scenes, views and images in memory, no files.
//!
//! - [`SurfelScene`]: the surfels' raw parameters in structure-of-arrays
//!   form (f32; f64 with the `f64` feature, for the finite-difference
//!   tests), and [`SceneGrad`], a gradient of the same shape.
//! - [`Rasteriser`] and its CPU implementation [`CpuRasteriser`]: a
//!   [`View`] of a scene as a [`Frame`] (colour, alpha, depth, median depth,
//!   normal, distortion), and the hand-written backward pass from
//!   [`PixelGrads`] to a [`SceneGrad`].
//! - [`loss`]: every image loss with its gradient; [`Trainer`]: one 2DGS
//!   iteration at a time (losses, Adam, densification), from
//!   [`init::init_scene`]'s random start; [`TrainState`] as bytes for
//!   checkpoints.
//!
//! ```
//! use relief_surfel::scene::{logit, SH_COEFFS};
//! use relief_surfel::{CpuRasteriser, Pinhole, Rasteriser, Real, SurfelScene, View};
//!
//! // One surfel facing a camera at the origin, 2 units away, opacity 0.6,
//! // scale 0.2 (4 px at a focal length of 40 px).
//! let mut scene = SurfelScene::default();
//! scene.push([0.0, 0.0, 2.0], [(0.2 as Real).ln(); 2], [1.0, 0.0, 0.0, 0.0], logit(0.6), [[0.0; 3]; SH_COEFFS]);
//! let view = View {
//!     intrinsics: Pinhole { fx: 40.0, fy: 40.0, cx: 20.0, cy: 15.0 },
//!     rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
//!     translation: [0.0; 3],
//!     width: 41,
//!     height: 31,
//! };
//! let frame = CpuRasteriser::new().forward(&scene, &view, 0, [0.0; 3]).clone();
//! // Alpha is the opacity at the centre and o·e^(-1/2) one sigma away.
//! assert!((frame.alpha[15 * 41 + 20] - 0.6).abs() < 1e-5);
//! assert!((frame.alpha[15 * 41 + 24] - 0.6 * (-0.5 as Real).exp()).abs() < 1e-5);
//! assert!((frame.depth_median[15 * 41 + 20] - 2.0).abs() < 1e-5);
//! ```

pub mod adam;
pub mod checkpoint;
pub mod densify;
pub mod init;
pub mod loss;
pub mod project;
pub mod raster;
pub mod scene;
pub mod sh;
pub mod train;
pub mod view;

pub use project::{Splat, SplatGrad};
pub use raster::{CpuRasteriser, Frame, PixelGrads, Rasteriser, ViewStats};
pub use scene::{SceneGrad, SurfelScene};
pub use train::{StepInfo, TrainParams, TrainState, TrainView, Trainer};
pub use view::View;

/// The scalar type of all surfel arithmetic: `f32`, or `f64` with the
/// crate's `f64` feature (finite-difference tests).
#[cfg(not(feature = "f64"))]
pub type Real = f32;
/// The scalar type of all surfel arithmetic: `f32`, or `f64` with the
/// crate's `f64` feature (finite-difference tests).
#[cfg(feature = "f64")]
pub type Real = f64;

/// Pinhole intrinsics in pixels, OpenCV convention (pixel centres at
/// integer coordinates, x right, y down, z forward).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length along x, pixels.
    pub fx: Real,
    /// Focal length along y, pixels.
    pub fy: Real,
    /// Principal point column.
    pub cx: Real,
    /// Principal point row.
    pub cy: Real,
}

/// Errors of surfel training.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SurfelError {
    /// Training needs at least one view.
    #[error("no training views")]
    NoViews,
    /// The scene has no surfels (or the masks carved every initial point away).
    #[error("the surfel scene is empty (no initial point projects inside every mask that sees it: do the masks and cameras agree?)")]
    EmptyScene,
    /// An image, mask or prior of the wrong size.
    #[error("view {view}: the {what} holds {got} pixels, the camera {expected}")]
    SizeMismatch {
        /// Which input.
        what: &'static str,
        /// The view.
        view: usize,
        /// Pixels of the camera.
        expected: usize,
        /// Pixels given.
        got: usize,
    },
    /// A saved training state that does not fit the views.
    #[error("{0}")]
    BadState(String),
    /// Training diverged.
    #[error("{0} is not finite (training diverged)")]
    NotFinite(String),
}
