//! Analytic test surfaces with closed-form depth and normals, rendered
//! orthographically or in perspective: ground truth for relief's integrators,
//! meshes and scores.
//!
//! ```
//! use relief_geom::dot3;
//! use relief_synth::{default_orthographic, default_perspective, render, Surface};
//!
//! for projection in [default_orthographic(), default_perspective(64, 64)] {
//!     let r = render(&Surface::sphere_default(), 64, 64, &projection);
//!     assert!(r.mask.count() > 1000);
//!     let n = r.normals.at(32, 32);
//!     // Unit, facing the camera (z < 0 in the camera frame).
//!     assert!((dot3(n, n) - 1.0).abs() < 1e-12 && n[2] < 0.0);
//!     // Outside the silhouette: NaN.
//!     assert!(r.depth.at(0, 0).is_nan() && !r.mask.at(0, 0));
//! }
//! ```
//!
//! # Surfaces
//!
//! Every [`Surface`] is described in image-relative units so that its default
//! parameters suit any image size and both projections (see [`Scene`]):
//! lateral positions in normalised image coordinates
//! `(xi, eta) = ((col, row) - centre) / (min(width, height) / 2)`, depth
//! offsets in scene units (`unit`, the length half the smaller image side
//! spans at the reference depth). Perspective scenes lie around depth
//! [`PERSPECTIVE_REFERENCE_DEPTH`] (= 3, depths of about 2 to 4);
//! orthographic ones around `3 * unit` (pixel size 1: `unit` is half the
//! image side in pixels, so depth variations are comparable to the image
//! size and slopes moderate, below 1.5 for the defaults).
//!
//! - [`Surface::TiltedPlane`]: `z = a + b·x + c·y` in camera coordinates.
//! - [`Surface::SphereCap`]: a sphere in front of the camera; depth from the
//!   exact ray–sphere intersection, normal `(P − C) / R`.
//! - [`Surface::Bumps`]: Gaussian bumps over the reference depth, as a depth
//!   function of pixel coordinates.
//! - [`Surface::Step`]: a tilted surface with a bump and a depth jump across
//!   a vertical line; the two sides are pieces 0 and 1.
//!
//! Except for the sphere, normals come from the analytic derivatives of the
//! depth `d(col, row)`: the normalised cross product of `∂P/∂row` and
//! `∂P/∂col` of `P = projection.unproject(col, row, d)`, facing the camera
//! ([`normal_from_depth_derivatives`]); the step's derivative ignores the
//! jump.

mod normal;
mod render;
mod scene;
mod surface;

pub use normal::normal_from_depth_derivatives;
pub use render::{render, Rendered};
pub use scene::{
    default_orthographic, default_perspective, Scene, DEFAULT_FOCAL_PER_WIDTH,
    ORTHOGRAPHIC_REFERENCE_DEPTH_UNITS, PERSPECTIVE_REFERENCE_DEPTH,
};
pub use surface::{
    Bump, BumpsParams, PlaneParams, PreparedSurface, Sample, SphereParams, StepParams, Surface,
    MIN_FACING_COSINE,
};
