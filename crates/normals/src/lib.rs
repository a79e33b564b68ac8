//! Normal estimators of relief, each a free function with a params struct:
//! - [`photometric_stereo`] ([`PsParams`], [`LightSet`]): calibrated
//!   photometric stereo (Woodham 1980), Lambertian least squares per pixel,
//!   and a robust variant that discards shadows and highlights;
//! - [`normals_from_depth`] ([`DepthNormalsParams`]): normals of a depth map
//!   from differences of its unprojected points, one-sided next to depth
//!   jumps so that no difference crosses one; [`surface_normals`] is it with
//!   the slant test off, the normals a depth map is scored by (every pixel
//!   with a finite neighbour on each axis gets one);
//! - [`normals_from_points`] ([`PointNormalsParams`], giving
//!   [`PointNormals`]): PCA normals of a point cloud from each point's k
//!   nearest neighbours, oriented toward a viewpoint, with the surface
//!   variation of each neighbourhood; [`normals_from_depth_points`] runs it
//!   on the points of a depth map.
//!
//! Normals are unit vectors in the camera frame (x right, y down, z forward)
//! facing the camera (or the viewpoint), NaN where unknown.
//!
//! ```
//! use relief_geom::{Grid, Mask};
//! use relief_normals::{photometric_stereo, LightSet, PsParams};
//! // One pixel facing the camera (normal (0, 0, -1) in the camera frame, z
//! // forward) with albedo 0.8, three unit lights on the camera side.
//! let lights = LightSet::white(vec![[0.6, 0.0, -0.8], [0.0, 0.6, -0.8], [0.0, 0.0, -1.0]]);
//! let images: Vec<Grid<[f64; 3]>> = lights
//!     .directions
//!     .iter()
//!     .map(|l| {
//!         let v = 0.8 * -l[2];
//!         Grid::filled(1, 1, [v, v, v])
//!     })
//!     .collect();
//! let out = photometric_stereo(&images, &lights, &Mask::filled(1, 1, true), &PsParams::default()).unwrap();
//! let est = out.normals.at(0, 0);
//! assert!((est[2] + 1.0).abs() < 1e-9 && (out.albedo.at(0, 0) - 0.8).abs() < 1e-9);
//! ```
//!
//! Normals of a tilted plane `z = 10 + 0.5 x` seen orthographically, from its
//! depth map and from its points:
//!
//! ```
//! use relief_geom::{DepthMap, Projection};
//! use relief_normals::{normals_from_depth, normals_from_points, DepthNormalsParams, PointNormalsParams};
//! let depth = DepthMap::from_fn(8, 6, |col, _| 10.0 + 0.5 * col as f64);
//! let n = normals_from_depth(&depth, &Projection::default(), &DepthNormalsParams::default()).unwrap();
//! let expected = [0.5 / 1.25f64.sqrt(), 0.0, -1.0 / 1.25f64.sqrt()];
//! assert!((0..3).all(|a| (n.at(0, 5)[a] - expected[a]).abs() < 1e-12));
//!
//! let points: Vec<[f64; 3]> = (0..48).map(|i| {
//!     let (x, y) = ((i % 8) as f64, (i / 8) as f64);
//!     [x, y, 10.0 + 0.5 * x]
//! }).collect();
//! // Viewed from the camera at the origin.
//! let est = normals_from_points(&points, [0.0; 3], &PointNormalsParams::default()).unwrap();
//! assert!((0..3).all(|a| (est.normals[17][a] - expected[a]).abs() < 1e-9));
//! assert!(est.surface_variation[17] < 1e-12);
//! ```

mod estimator;
mod from_depth;
mod from_points;
mod photometric;
mod surface;

pub use estimator::{
    check_size, masked, FromDepth, NormalEstimator, PhotometricStereo, Precomputed, ViewInput,
};
pub use from_depth::{
    normals_from_depth, DepthNormalsParams, DEFAULT_MAX_SLANT_DEG, DEFAULT_MAX_TURN_DEG,
};
pub use from_points::{
    normals_from_depth_points, normals_from_points, symmetric_eigen3, PointNormals,
    PointNormalsParams, DEFAULT_K, DEGENERATE_EIGENVALUE_RATIO,
};
pub use photometric::{photometric_stereo, LightSet, PsOutput, PsParams};
pub use surface::surface_normals;

/// Why an estimator cannot run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NormalsError {
    /// No images were given.
    #[error("photometric stereo needs at least 3 images, got {0}")]
    TooFewImages(usize),
    /// Images and lights disagree in number.
    #[error("{images} images but {lights} light directions and {intensities} light intensities")]
    LightCount {
        /// Number of images.
        images: usize,
        /// Number of light directions.
        lights: usize,
        /// Number of light intensities.
        intensities: usize,
    },
    /// Images differ in size from the mask.
    #[error("image {index} is {got:?} (width, height) but the mask is {expected:?}")]
    SizeMismatch {
        /// Index of the offending image.
        index: usize,
        /// Its size.
        got: (usize, usize),
        /// The mask's size.
        expected: (usize, usize),
    },
    /// A light direction or intensity is unusable.
    #[error("light {0} has a zero or non-finite direction or intensity")]
    BadLight(usize),
    /// The depth map has no pixels.
    #[error("the depth map has no pixels")]
    EmptyDepth,
    /// The projection cannot map pixels to distinct points.
    #[error("invalid projection: {0}")]
    InvalidProjection(String),
    /// A parameter is out of its range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// A point cloud has fewer than 3 points.
    #[error("normals of a point cloud need at least 3 points, got {0}")]
    TooFewPoints(usize),
    /// A point has a NaN or infinite coordinate.
    #[error("point {0} has a non-finite coordinate")]
    NonFinitePoint(usize),
    /// More points than the nearest-neighbour index can address.
    #[error("{0} points are more than the k-d tree's u32 indices can address")]
    TooManyPoints(usize),
    /// The view lacks an input this estimator needs.
    #[error("{0}")]
    MissingInput(&'static str),
    /// An estimator outside this crate failed (e.g. a normal file could not be read).
    #[error("{0}")]
    Source(String),
}
