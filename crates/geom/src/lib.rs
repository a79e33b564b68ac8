//! Core types of relief: images on a pixel grid, normal and depth maps, masks,
//! cameras and triangle meshes, plus the conversions between normal-map frames
//! and the project's deterministic pseudo-random numbers ([`SplitMix64`]).
//!
//! Conventions used everywhere in relief (see the project's `ARCHITECTURE.md`):
//! - camera frame OpenCV: x right, y down, z forward; pixel `(col, row)` has its
//!   centre at image coordinates `(col, row)`;
//! - normals in memory are unit vectors in the camera frame pointing toward the
//!   camera;
//! - depth is z along the optical axis, NaN where invalid.
//!
//! Small dense linear algebra (3 x 3 and 4 x 4 products, inverses, the RQ
//! split of a projection matrix, rotations and quaternions) is
//! [nalgebra](https://nalgebra.org)'s, re-exported as [`nalgebra`]; the
//! public values stay row-major arrays named by their frames
//! (`world_from_camera: Rigid3`).
//!
//! ```
//! use relief_geom::{Grid, Mask, NormalFrame};
//! // A 3 x 2 mask with one hole, and its 4-connected components.
//! let mask = Mask::from_vec(3, 2, vec![true, false, true, true, false, true]).unwrap();
//! let (labels, count) = mask.components();
//! assert_eq!(count, 2);
//! assert_eq!(labels.at(0, 1), Some(0));
//! // OpenGL-frame normal (x right, y up, z toward the viewer) to the camera frame.
//! let n_cam = NormalFrame::OpenGl.to_camera([0.0, 0.6, 0.8]);
//! assert_eq!(n_cam, [0.0, -0.6, -0.8]);
//! # let _ = Grid::<f64>::filled(1, 1, 0.0);
//! ```

mod camera;
mod frame;
mod grid;
mod projection_matrix;
mod resample;
mod rigid;
mod rng;
mod trimesh;
mod union_find;
mod voxel_mask;

pub use camera::{Intrinsics, Projection};
pub use frame::NormalFrame;
pub use grid::{Grid, Mask};
pub use projection_matrix::{
    compose_projection, decompose_projection, mat34_mul_mat4, mat34_to_mat4, mat4_apply_point,
    mat4_inverse, mat4_mul, mat4_top_rows, project_with, world_projection_mat, Mat34, Mat4,
    IDENTITY_MAT4, MAX_SKEW_RATIO,
};
pub use resample::{
    box_downscale_normals, box_downscale_rgb, majority_downscale, resize_normal_map, unit_or_nan,
};
pub use rigid::{
    from_matrix3, mat3_apply, mat3_det, mat3_mul, mat3_transpose, rotation_about, to_matrix3,
    Camera, Mat3, Rigid3, IDENTITY_ROTATION,
};

/// nalgebra, the linear algebra under [`Rigid3`], [`decompose_projection`]
/// and [`mat4_inverse`], re-exported so that downstream crates use the same
/// version (`relief_geom::nalgebra::{Matrix3, UnitQuaternion, SymmetricEigen}`).
pub use nalgebra;
pub use rng::{mix64, stream_key, SplitMix64};
pub use trimesh::{area_weighted_normals, TriMesh};
pub use union_find::UnionFind;
pub use voxel_mask::VoxelMask;

/// A map of unit normals in the camera frame (see crate docs); NaN where unknown.
pub type NormalMap = Grid<[f64; 3]>;
/// A map of depth along the optical axis; NaN where invalid.
pub type DepthMap = Grid<f64>;

/// Errors of the core types.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GeomError {
    /// A buffer does not hold `width * height` elements.
    #[error("grid of {width} x {height} needs {expected} values, got {got}")]
    SizeMismatch {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// `width * height`.
        expected: usize,
        /// Length of the buffer that was given.
        got: usize,
    },
    /// Intrinsics that cannot describe a pinhole camera.
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
    /// A voxel volume whose sizes disagree.
    #[error("invalid voxel volume: {0}")]
    InvalidVolume(String),
    /// A 3 x 4 projection matrix that is not a skew-free pinhole camera.
    #[error("invalid projection matrix: {0}")]
    InvalidProjection(String),
}

/// Dot product of two 3-vectors.
#[inline]
pub fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm of a 3-vector.
#[inline]
pub fn norm3(a: [f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

/// `a` scaled to unit length (NaN for a zero vector).
#[inline]
pub fn normalize3(a: [f64; 3]) -> [f64; 3] {
    let n = norm3(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Cross product `a x b`.
#[inline]
pub fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a - b`.
#[inline]
pub fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
