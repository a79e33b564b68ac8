//! Scores of normal maps, depth maps, point clouds and meshes: angular
//! errors between normal maps, normals of depth maps, depth errors after
//! alignment, point-to-point Chamfer scores and F-score, and the DTU protocol.
//!
//! ```
//! use relief_geom::{DepthMap, Grid, Mask, NormalMap};
//! use relief_metrics::{angular_error, depth_error, Alignment};
//!
//! // Two normals 90° apart.
//! let a = NormalMap::filled(2, 1, [0.0, 0.0, -1.0]);
//! let b = NormalMap::filled(2, 1, [1.0, 0.0, 0.0]);
//! let s = angular_error(&a, &b, &Mask::filled(2, 1, true)).unwrap();
//! assert!((s.mean_deg - 90.0).abs() < 1e-12 && s.pct_under_30 == 0.0);
//!
//! // A depth map off by a constant: no error once the offset is removed.
//! let gt = DepthMap::from_fn(4, 3, |c, r| 1.0 + c as f64 + 0.5 * r as f64);
//! let est = gt.map(|d| d + 3.0);
//! let e = depth_error(&est, &gt, &Grid::filled(4, 3, Some(0)), Alignment::Offset).unwrap();
//! assert_eq!(e.groups[0].offset_or_scale, -3.0);
//! assert!(e.made < 1e-12 && e.rmse < 1e-12);
//!
//! // A point set 0.1 away from the ground truth.
//! use relief_metrics::chamfer;
//! let gt: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 0.0, 0.0]).collect();
//! let pred: Vec<[f64; 3]> = gt.iter().map(|p| [p[0], 0.1, 0.0]).collect();
//! let c = chamfer(&pred, &gt, 0.05, None).unwrap();
//! assert!((c.chamfer - 0.1).abs() < 1e-12 && c.fscore == 0.0);
//! ```
//!
//! # Definitions
//!
//! **Angular error** ([`angular_error`]) between normal maps `a` and `b` over a
//! mask: both vectors are normalised, pixels where either is non-finite or
//! zero are skipped, and the angle is `atan2(|a x b|, a · b)` in degrees
//! (accurate for small and near-opposite angles, unlike `acos(a · b)`).
//! - `mean_deg`: the mean angle, the "MAE" of DiLiGenT (Shi et al., CVPR 2016)
//!   and of BiNI's tables (Cao et al., ECCV 2022);
//! - `median_deg`: the median (numpy's: mean of the two middle values for an
//!   even count), `rmse_deg`: `sqrt(mean angle²)`;
//! - `pct_under_11_25`, `pct_under_22_5`, `pct_under_30`: the percentage
//!   (0..100) of pixels with an angle strictly below 11.25°, 22.5° and 30°
//!   (Fouhey et al., ICCV 2013; the standard normal-estimation scores, e.g.
//!   StableNormal, 2024);
//! - `n_rmse`: `sqrt(mean |a_unit - b_unit|²)`, the RMSE of the unit vectors
//!   (StableNormal / DiLiGenT-style N-RMSE).
//!
//! **Depth errors** ([`depth_error`]), per group of pixels (e.g. connected
//! components or smooth pieces, which integration recovers only up to their
//! own offset or scale), over pixels finite in both maps:
//! - [`Alignment::Offset`]: `aligned = est + median(gt - est)`;
//! - [`Alignment::Scale`]: `aligned = median(gt / est) * est`, with numpy's
//!   `nanmedian` (BiNI's DiLiGenT protocol);
//! - MADE `= mean |aligned - gt|`, RMSE `= sqrt(mean (aligned - gt)²)` over
//!   all compared pixels.
//!
//! [`bini_made`] is BiNI's own evaluation: one global scale
//! `s = nanmedian(gt / est)`, `MADE = nanmean(|s * est - gt|)`.
//! [`relative_rmse_ls`] aligns each group by least squares instead and
//! returns the worst group's RMSE divided by that group's ground-truth depth
//! range; relief's integrator tests bound it ("within 1e-3 of the depth
//! range").
//!
//! **Point-set scores** ([`chamfer`], over [`PointIndex`], a k-d tree):
//! with `d(p, S)` the distance from `p` to the nearest point of `S`,
//! accuracy `= mean_{p in PRED} d(p, GT)`, completeness
//! `= mean_{q in GT} d(q, PRED)`, Chamfer `= (accuracy + completeness) / 2`
//! (the mean-of-distances form of the DTU evaluation; the squared form of
//! many learning papers, `mean d² + mean d²`, is not comparable), each
//! distance optionally capped; precision and recall are the fractions (0..1)
//! of PRED within the threshold of GT and of GT within it of PRED (strictly
//! closer), F-score `= 2 P R / (P + R)`.
//!
//! **Mesh samples** ([`sample_mesh_uniform`], [`sample_mesh_spacing`],
//! [`thin_points`]): uniform by area with a seeded SplitMix64, DTU's regular
//! barycentric grid per triangle, and greedy thinning to a minimum spacing
//! (a fixed pseudo-random order instead of the script's shuffle).
//!
//! **The DTU protocol** ([`dtu_evaluate`], [`DtuParams`]; Aanæs et al., IJCV
//! 2016, as DTUeval-python computes it): the mesh is sampled and thinned to
//! 0.2 mm, samples are kept in the observability box padded by 60 mm (and
//! 120 mm above), accuracy averages the distances of the samples in
//! observable voxels to the ground-truth points, completeness those of the
//! ground-truth points above the ground plane to the samples in the box,
//! each distance capped at 20 mm (or, as the script does, excluded at 20 mm
//! and beyond: [`DistanceLimit`]); Chamfer is their mean.
//! [`cull_mesh_by_masks`] is 2DGS's culling before it: vertices a view sees
//! outside its mask dilated by a 24-pixel disk are dropped.

mod angular;
mod chamfer;
mod cull;
mod depth;
mod dtu;
mod sampling;
mod stats;
mod thin;

pub use angular::{angular_error, angular_error_map, AngularErrorStats, ANGLE_THRESHOLDS_DEG};
pub use chamfer::{chamfer, ChamferScores, DistanceLimit, PointIndex};
pub use cull::{cull_mesh_by_masks, dilate_mask_disk, DTU_MASK_DILATION_PX};
pub use depth::{
    bini_made, depth_error, depth_error_map, relative_rmse_ls, Alignment, DepthErrorStats,
    GroupAlignment,
};
pub use dtu::{
    dtu_evaluate, DtuParams, DtuScores, DtuTimings, DEFAULT_DTU_FSCORE_THRESHOLD_MM,
    DTU_MAX_DIST_MM, DTU_PATCH_MM, DTU_SAMPLE_SPACING_MM,
};
pub use sampling::{sample_mesh_spacing, sample_mesh_uniform};
pub use stats::{nanmean, nanmedian};
pub use thin::thin_points;

/// Errors of the point-set and mesh scores (the map scores take grids whose
/// sizes they check by panicking, see their `# Panics`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricsError {
    /// A point set that must hold points has none.
    #[error("the {0} point set is empty")]
    EmptyPointSet(&'static str),
    /// A point with a NaN or infinite coordinate.
    #[error("point {index} of the {set} point set is not finite")]
    NonFinitePoint {
        /// Which point set.
        set: &'static str,
        /// Index of the first such point.
        index: usize,
    },
    /// More points than a `u32` index can address.
    #[error("the {set} point set has {count} points, more than u32 indices address")]
    TooManyPoints {
        /// Which point set.
        set: &'static str,
        /// Its number of points.
        count: usize,
    },
    /// A parameter out of its range (the message says which and why).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// Selection left nothing to score.
    #[error("nothing to evaluate: {0}")]
    NothingToEvaluate(&'static str),
}
