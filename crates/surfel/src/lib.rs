#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
//! 2D Gaussian surfels (Huang et al., "2D Gaussian Splatting for
//! Geometrically Accurate Radiance Fields", SIGGRAPH 2024) on the CPU.
//!
//! Work in progress: see the module docs.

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
    /// Training diverged.
    #[error("{0} is not finite (training diverged)")]
    NotFinite(String),
}
