//! Lambert-shaded pictures of a mesh, lit from the camera: the view of the
//! camera that saw it, and a view from beside it, so that its 3-D shape shows
//! without a mesh viewer.
//!
//! The triangles are drawn by relief-synth's z-buffer rasteriser
//! ([`relief_synth::rasterize`]: exact pixel-centre coverage, depth from each
//! pixel's ray, smooth normals from area-weighted vertex normals, both sides
//! of every triangle, each normal turned to face the camera). An
//! orthographic projection is drawn through a pinhole `10^6` times the
//! mesh's size away with the focal length that keeps its pixel size, which
//! moves no pixel by more than `10^-6` of its distance from the image
//! origin.

use relief_geom::{dot3, normalize3, rotation_about, Grid, Intrinsics, Projection, TriMesh};
use relief_synth::{rasterize, Pose, Shading};

use crate::colour_bar::GAP_PX;
use crate::{RgbImage, VizError};

/// How far the orthographic stand-in camera sits, in mesh sizes.
const FAR: f64 = 1e6;

/// Parameters of [`shaded_views`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadedViewsParams {
    /// The second view's turn about the vertical axis through the mesh's
    /// centroid, degrees (see [`lambert_view`]).
    pub turn_deg: f64,
    /// Colour where no triangle is seen.
    pub background: [u8; 3],
}

impl Default for ShadedViewsParams {
    fn default() -> Self {
        Self {
            turn_deg: 45.0,
            background: [40, 48, 64],
        }
    }
}

/// The Lambert intensity `max(0, n · l)` per pixel of a `width x height`
/// view of `mesh` (camera-frame positions, as `projection` sees them), lit
/// by a light at the camera: `l` is the unit vector from the surface toward
/// the camera (`-ray` for a pinhole, `(0, 0, -1)` for an orthographic
/// projection) and `n` the camera-facing smooth normal; NaN where no
/// triangle covers the pixel centre.
///
/// With `turn_rad != 0` the mesh is first turned by `turn_rad` about the
/// vertical axis (camera y) through its centroid (the mean of its
/// vertices), right-handed about y (which points down): the mesh's right
/// side (+x) comes toward the camera, as if the camera had orbited that far
/// to the right around the centroid. Parts that turn out of the frame are
/// cut.
///
/// # Errors
/// [`VizError::EmptySize`] for a zero width or height,
/// [`VizError::BadMesh`] for a triangle past the vertices or normals not one
/// per vertex, [`VizError::BadProjection`] for an orthographic pixel size
/// that is not positive and finite.
pub fn lambert_view(
    mesh: &TriMesh,
    projection: &Projection,
    width: usize,
    height: usize,
    turn_rad: f64,
) -> Result<Grid<f64>, VizError> {
    if width == 0 || height == 0 {
        return Err(VizError::EmptySize(width, height));
    }
    let n = mesh.positions.len();
    if !mesh.normals.is_empty() && mesh.normals.len() != n {
        return Err(VizError::BadMesh(format!(
            "{n} vertices but {} normals",
            mesh.normals.len()
        )));
    }
    if mesh.triangles.iter().flatten().any(|&i| i as usize >= n) {
        return Err(VizError::BadMesh(format!(
            "a triangle refers past the {n} vertices"
        )));
    }
    let finite: Vec<[f64; 3]> = mesh
        .positions
        .iter()
        .copied()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    if finite.is_empty() || mesh.triangles.is_empty() {
        return Ok(Grid::filled(width, height, f64::NAN));
    }
    let mut centroid = [0.0; 3];
    for p in &finite {
        for k in 0..3 {
            centroid[k] += p[k] / finite.len() as f64;
        }
    }
    let rotation = rotation_about([0.0, 1.0, 0.0], turn_rad);
    let turned = Pose::new(rotation, [0.0; 3]);
    let rc = turned.apply(centroid);
    // p -> R (p - c) + c.
    let mut pose = Pose::new(rotation, [0, 1, 2].map(|k| centroid[k] - rc[k]));
    let (intrinsics, light) = match *projection {
        Projection::Perspective(k) => (k, None),
        Projection::Orthographic { pixel_size } => {
            if !(pixel_size.is_finite() && pixel_size > 0.0) {
                return Err(VizError::BadProjection(format!(
                    "orthographic pixel size {pixel_size}"
                )));
            }
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for p in &finite {
                let q = pose.apply(*p);
                for k in 0..3 {
                    lo[k] = lo[k].min(q[k]);
                    hi[k] = hi[k].max(q[k]);
                }
            }
            let size = (0..3)
                .map(|k| hi[k] - lo[k])
                .fold(pixel_size * width.max(height) as f64, f64::max);
            let z0 = FAR * size;
            pose.translation[2] += z0 - centroid[2];
            let f = z0 / pixel_size;
            let k = Intrinsics::new(f, f, 0.0, 0.0)
                .map_err(|e| VizError::BadProjection(e.to_string()))?;
            (k, Some([0.0, 0.0, -1.0]))
        }
    };
    let render = rasterize(mesh, &pose, &intrinsics, width, height, Shading::Smooth);
    Ok(Grid::from_fn(width, height, |col, row| {
        let n = render.normals.at(col, row);
        if !render.mask.at(col, row) || !n.iter().all(|v| v.is_finite()) {
            return f64::NAN;
        }
        let l = light.unwrap_or_else(|| {
            let d = normalize3(intrinsics.ray(col as f64, row as f64));
            d.map(|v| -v)
        });
        dot3(n, l).max(0.0)
    }))
}

/// The gray level of Lambert intensity `i`: `round(255 i)` (clamped).
pub fn gray(i: f64) -> [u8; 3] {
    let g = (i.clamp(0.0, 1.0) * 255.0).round() as u8;
    [g; 3]
}

/// Two [`lambert_view`]s of `mesh` side by side, [`GAP_PX`] apart on the
/// background: the camera's view (`turn 0`) and the view turned by
/// `params.turn_deg`, each `width x height` (the picture is
/// `2 width + GAP_PX` by `height`), intensity `i` drawn as [`gray`]`(i)`.
///
/// # Errors
/// As [`lambert_view`].
pub fn shaded_views(
    mesh: &TriMesh,
    projection: &Projection,
    width: usize,
    height: usize,
    params: &ShadedViewsParams,
) -> Result<RgbImage, VizError> {
    let views = [
        lambert_view(mesh, projection, width, height, 0.0)?,
        lambert_view(
            mesh,
            projection,
            width,
            height,
            params.turn_deg.to_radians(),
        )?,
    ];
    let mut image = RgbImage::filled(2 * width + GAP_PX, height, params.background);
    for (k, view) in views.iter().enumerate() {
        for row in 0..height {
            for col in 0..width {
                let i = view.at(col, row);
                if !i.is_nan() {
                    image.set(k * (width + GAP_PX) + col, row, gray(i));
                }
            }
        }
    }
    Ok(image)
}
