//! Normals of a point cloud by principal component analysis of each point's
//! k nearest neighbours (Hoppe et al., "Surface reconstruction from
//! unorganized points", SIGGRAPH 1992), with Pauly's surface variation
//! (Pauly, Gross, Kobbelt, "Efficient simplification of point-sampled
//! surfaces", IEEE Visualization 2002).
//!
//! For each point, its `k` nearest points (itself included; kiddo's
//! `ImmutableKdTree`, exact Euclidean search) give the covariance
//! `C = (1/k) Σ (q - q̄)(q - q̄)ᵀ` about their centroid `q̄`. With eigenvalues
//! `λ0 <= λ1 <= λ2` of `C` ([`symmetric_eigen3`]), the normal is the unit
//! eigenvector of `λ0`, oriented toward the viewpoint
//! (`n · (viewpoint - p) > 0`), and the surface variation is
//! `λ0 / (λ0 + λ1 + λ2)`: 0 on a plane, at most 1/3 (isotropic scatter).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use relief_geom::nalgebra::{Matrix3, SymmetricEigen};
use relief_geom::{dot3, sub3, DepthMap, NormalMap, Projection};

use crate::from_depth::validate_projection;
use crate::NormalsError;

/// Default [`PointNormalsParams::k`]: 16 neighbours. relief's choice: enough
/// points to average sensor noise, few enough to follow curvature.
pub const DEFAULT_K: usize = 16;

/// A neighbourhood whose middle eigenvalue is at most this fraction of the
/// largest spans no plane (its points are collinear or coincident): its
/// normal is NaN.
pub const DEGENERATE_EIGENVALUE_RATIO: f64 = 1e-12;

/// Parameters of [`normals_from_points`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointNormalsParams {
    /// Number of nearest points in each neighbourhood, the point itself
    /// included; at least 3. Clouds of fewer points use all of them.
    /// Default [`DEFAULT_K`].
    pub k: usize,
}

impl Default for PointNormalsParams {
    fn default() -> Self {
        Self { k: DEFAULT_K }
    }
}

/// Result of [`normals_from_points`], one entry per input point.
#[derive(Clone, Debug, PartialEq)]
pub struct PointNormals {
    /// Unit normals oriented toward the viewpoint; NaN where the
    /// neighbourhood spans no plane (see [`DEGENERATE_EIGENVALUE_RATIO`]).
    pub normals: Vec<[f64; 3]>,
    /// Surface variation `λ0 / (λ0 + λ1 + λ2)` of the neighbourhood, in
    /// `[0, 1/3]`: 0 where the neighbours are coplanar, larger with curvature
    /// and noise; NaN where all neighbours coincide.
    pub surface_variation: Vec<f64>,
}

/// Iteration cap of nalgebra's symmetric QR in [`symmetric_eigen3`]:
/// relief's choice, far above the handful of implicit shifts a 3 x 3 matrix
/// needs, so that only non-finite input can reach it.
const EIGEN_MAX_ITERATIONS: usize = 1000;

/// Eigen-decomposition of a symmetric 3 x 3 matrix: nalgebra's
/// [`SymmetricEigen`] (Householder tridiagonalisation, then implicit
/// symmetric QR steps with Wilkinson shifts; Golub and Van Loan, "Matrix
/// Computations", 4th ed., Sec. 8.3), backward stable for every symmetric
/// matrix, repeated eigenvalues included (any orthonormal basis of the
/// eigenspace is then returned).
///
/// Returns the eigenvalues in ascending order and the matching unit
/// eigenvectors: `vectors[i]` belongs to `values[i]`, and the three form a
/// right-handed orthonormal basis. Only `a`'s upper triangle is read.
/// Non-finite entries give NaN results.
pub fn symmetric_eigen3(a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let m = Matrix3::new(
        a[0][0], a[0][1], a[0][2], a[0][1], a[1][1], a[1][2], a[0][2], a[1][2], a[2][2],
    );
    if m.iter().any(|v| !v.is_finite()) {
        return ([f64::NAN; 3], [[f64::NAN; 3]; 3]);
    }
    let Some(eigen) = SymmetricEigen::try_new(m, f64::EPSILON, EIGEN_MAX_ITERATIONS) else {
        return ([f64::NAN; 3], [[f64::NAN; 3]; 3]);
    };
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    let values = order.map(|i| eigen.eigenvalues[i]);
    let v = &eigen.eigenvectors;
    let mut vectors = order.map(|i| [v[(0, i)], v[(1, i)], v[(2, i)]]);
    // The basis may be left-handed (a reflection, or the permutation).
    if dot3(relief_geom::cross3(vectors[0], vectors[1]), vectors[2]) < 0.0 {
        vectors[2] = vectors[2].map(|x| -x);
    }
    (values, vectors)
}

/// Normal and surface variation of the neighbourhood `ids` of `points`.
fn pca(points: &[[f64; 3]], ids: impl Iterator<Item = usize> + Clone) -> ([f64; 3], f64) {
    let mut mean = [0.0; 3];
    let mut count = 0usize;
    for i in ids.clone() {
        let q = points[i];
        for a in 0..3 {
            mean[a] += q[a];
        }
        count += 1;
    }
    let mean = mean.map(|x| x / count as f64);
    // Second pass about the centroid: no cancellation far from the origin.
    let mut c = [[0.0; 3]; 3];
    for i in ids {
        let d = sub3(points[i], mean);
        for r in 0..3 {
            for s in r..3 {
                c[r][s] += d[r] * d[s];
            }
        }
    }
    let (values, vectors) = symmetric_eigen3(c);
    let l = values.map(|x| x.max(0.0));
    let variation = l[0] / (l[0] + l[1] + l[2]);
    if l[1] <= DEGENERATE_EIGENVALUE_RATIO * l[2] {
        return ([f64::NAN; 3], variation);
    }
    (vectors[0], variation)
}

/// The PCA normals of `points`, each flipped so that `n · toward(i) >= 0`.
fn estimate(
    points: &[[f64; 3]],
    k: usize,
    toward: impl Fn(usize) -> [f64; 3] + Sync,
) -> Result<PointNormals, NormalsError> {
    if points.len() < 3 {
        return Err(NormalsError::TooFewPoints(points.len()));
    }
    if k < 3 {
        return Err(NormalsError::InvalidParameter(format!(
            "k must be at least 3, got {k}"
        )));
    }
    if let Some(i) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(NormalsError::NonFinitePoint(i));
    }
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(points)
        .map_err(|_| NormalsError::TooManyPoints(points.len()))?;
    let k = NonZeroUsize::new(k.min(points.len())).expect("k >= 3");
    let (normals, surface_variation) = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let neighbours = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .execute();
            let (n, variation) = pca(points, neighbours.iter().map(|r| r.item as usize));
            let n = if dot3(n, toward(i)) < 0.0 {
                n.map(|x| -x)
            } else {
                n
            };
            (n, variation)
        })
        .unzip();
    Ok(PointNormals {
        normals,
        surface_variation,
    })
}

/// PCA normals of a point cloud from each point's `params.k` nearest
/// neighbours, oriented toward `viewpoint` (`n · (viewpoint - p) > 0`; a
/// normal exactly perpendicular to that direction is left as computed).
/// Parallel over points.
///
/// # Errors
/// [`NormalsError::TooFewPoints`] below 3 points,
/// [`NormalsError::InvalidParameter`] for `k < 3` or a non-finite viewpoint,
/// [`NormalsError::NonFinitePoint`] naming the first point with a NaN or
/// infinite coordinate, [`NormalsError::TooManyPoints`] past the k-d tree's
/// `u32` indices.
pub fn normals_from_points(
    points: &[[f64; 3]],
    viewpoint: [f64; 3],
    params: &PointNormalsParams,
) -> Result<PointNormals, NormalsError> {
    if viewpoint.iter().any(|v| !v.is_finite()) {
        return Err(NormalsError::InvalidParameter(format!(
            "the viewpoint must be finite, got {viewpoint:?}"
        )));
    }
    estimate(points, params.k, |i| sub3(viewpoint, points[i]))
}

/// PCA normals ([`normals_from_points`]) of the points of a depth map: the
/// unprojected pixels of finite depth, with neighbours found in 3-D (so they
/// do not mix the two sides of a depth jump larger than the neighbourhood),
/// each normal facing the camera (`n · toward_camera >= 0`, which also holds
/// in orthographic projection). NaN at pixels of non-finite depth.
///
/// # Errors
/// [`NormalsError::InvalidProjection`] for a zero or non-finite pixel size or
/// focal length, [`NormalsError::TooFewPoints`] below 3 pixels of finite
/// depth, [`NormalsError::InvalidParameter`] for `k < 3`.
pub fn normals_from_depth_points(
    depth: &DepthMap,
    projection: &Projection,
    params: &PointNormalsParams,
) -> Result<NormalMap, NormalsError> {
    validate_projection(projection)?;
    let w = depth.width();
    let pixels: Vec<usize> = (0..depth.len())
        .filter(|&i| depth.as_slice()[i].is_finite())
        .collect();
    let pixel = |i: usize| ((i % w) as f64, (i / w) as f64);
    let points: Vec<[f64; 3]> = pixels
        .iter()
        .map(|&i| {
            let (col, row) = pixel(i);
            projection.unproject(col, row, depth.as_slice()[i])
        })
        .collect();
    let est = estimate(&points, params.k, |j| {
        let (col, row) = pixel(pixels[j]);
        projection.toward_camera(col, row)
    })?;
    let mut normals = NormalMap::filled(depth.width(), depth.height(), [f64::NAN; 3]);
    for (&i, n) in pixels.iter().zip(est.normals) {
        normals.as_mut_slice()[i] = n;
    }
    Ok(normals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collinear_neighbourhoods_have_no_normal() {
        let points: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 2.0 * i as f64, 1.0]).collect();
        let est = normals_from_points(&points, [0.0; 3], &PointNormalsParams::default()).unwrap();
        assert!(est.normals.iter().all(|n| n[0].is_nan()));
        assert!(est.surface_variation.iter().all(|v| v.abs() < 1e-12));
        let same = vec![[1.0, 2.0, 3.0]; 5];
        let est = normals_from_points(&same, [0.0; 3], &PointNormalsParams::default()).unwrap();
        assert!(est.normals[0][0].is_nan() && est.surface_variation[0].is_nan());
    }
}
