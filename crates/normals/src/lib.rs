//! Normal estimators of relief. So far: calibrated photometric stereo
//! (Woodham 1980), Lambertian least squares per pixel, and a robust variant
//! that discards shadows and highlights.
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

mod photometric;

pub use photometric::{photometric_stereo, LightSet, PsOutput, PsParams};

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
}
