//! How a surface described in image-relative units is placed in front of a
//! camera: the scene unit, the reference depth and the default cameras.

use relief_geom::{Intrinsics, Projection};

/// Focal length of [`default_perspective`] as a multiple of the image width
/// (a moderate field of view of about 45° horizontally; chosen for relief's
/// tests, not taken from a data set).
pub const DEFAULT_FOCAL_PER_WIDTH: f64 = 1.2;

/// Reference depth of perspective scenes in scene units: surfaces lie at
/// depths of roughly 2 to 4 around it.
pub const PERSPECTIVE_REFERENCE_DEPTH: f64 = 3.0;

/// Reference depth of orthographic scenes in scene units ([`Scene::unit`]):
/// far enough from zero that scale alignment of depth is well conditioned.
pub const ORTHOGRAPHIC_REFERENCE_DEPTH_UNITS: f64 = 3.0;

/// A pinhole camera for a `width x height` image: `fx = fy =`
/// [`DEFAULT_FOCAL_PER_WIDTH`]` * width`, principal point at the image centre
/// `((width - 1) / 2, (height - 1) / 2)` (pixel centres at integer coordinates).
pub fn default_perspective(width: usize, height: usize) -> Projection {
    let f = DEFAULT_FOCAL_PER_WIDTH * width.max(1) as f64;
    Projection::Perspective(Intrinsics {
        fx: f,
        fy: f,
        cx: (width as f64 - 1.0) / 2.0,
        cy: (height as f64 - 1.0) / 2.0,
    })
}

/// The orthographic projection with `pixel_size = 1` (depth in pixel units).
pub fn default_orthographic() -> Projection {
    Projection::Orthographic { pixel_size: 1.0 }
}

/// The placement of image-relative surface parameters for one image size and
/// projection.
///
/// Surfaces are described in normalised image coordinates
/// `xi = (col - centre_col) / half_size`, `eta = (row - centre_row) / half_size`
/// with `half_size = min(width, height) / 2`, and depth offsets in multiples of
/// [`unit`](Scene::unit), the scene length that half the smaller image side
/// spans at the reference depth. A depth function `d = reference_depth +
/// unit * f(xi, eta)` then has slopes `dz/dx` close to those of `f` in both
/// projections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The projection.
    pub projection: Projection,
    /// Column of the image centre, `(width - 1) / 2`.
    pub centre_col: f64,
    /// Row of the image centre, `(height - 1) / 2`.
    pub centre_row: f64,
    /// Half the smaller image side in pixels, `min(width, height) / 2`.
    pub half_size: f64,
    /// Scene length spanned by `half_size` pixels at the reference depth:
    /// `half_size * pixel_size` (orthographic) or
    /// `reference_depth * half_size / min(fx, fy)` (perspective).
    pub unit: f64,
    /// Depth of the scene's reference point on the ray through the image
    /// centre: [`PERSPECTIVE_REFERENCE_DEPTH`] (perspective) or
    /// [`ORTHOGRAPHIC_REFERENCE_DEPTH_UNITS`]` * unit` (orthographic).
    pub reference_depth: f64,
}

impl Scene {
    /// The placement for a `width x height` image seen through `projection`.
    pub fn new(width: usize, height: usize, projection: &Projection) -> Self {
        let centre_col = (width as f64 - 1.0) / 2.0;
        let centre_row = (height as f64 - 1.0) / 2.0;
        let half_size = (width.min(height).max(1) as f64) / 2.0;
        let (unit, reference_depth) = match projection {
            Projection::Orthographic { pixel_size } => {
                let unit = half_size * pixel_size.abs();
                (unit, ORTHOGRAPHIC_REFERENCE_DEPTH_UNITS * unit)
            }
            Projection::Perspective(k) => {
                let z = PERSPECTIVE_REFERENCE_DEPTH;
                (z * half_size / k.fx.abs().min(k.fy.abs()), z)
            }
        };
        Self {
            width,
            height,
            projection: *projection,
            centre_col,
            centre_row,
            half_size,
            unit,
            reference_depth,
        }
    }

    /// Normalised image coordinates `(xi, eta)` of pixel `(col, row)`.
    #[inline]
    pub fn normalised(&self, col: f64, row: f64) -> (f64, f64) {
        (
            (col - self.centre_col) / self.half_size,
            (row - self.centre_row) / self.half_size,
        )
    }

    /// Pixel coordinates `(col, row)` of normalised image coordinates.
    #[inline]
    pub fn pixel(&self, xi: f64, eta: f64) -> (f64, f64) {
        (
            self.centre_col + xi * self.half_size,
            self.centre_row + eta * self.half_size,
        )
    }

    /// The camera-frame point seen at normalised coordinates `(xi, eta)` at the
    /// reference depth.
    pub fn reference_point(&self, xi: f64, eta: f64) -> [f64; 3] {
        let (col, row) = self.pixel(xi, eta);
        self.projection.unproject(col, row, self.reference_depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_perspective_is_centred() {
        let Projection::Perspective(k) = default_perspective(64, 48) else {
            panic!("not perspective");
        };
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (76.8, 76.8, 31.5, 23.5));
    }

    #[test]
    fn unit_spans_half_the_image() {
        for p in [default_orthographic(), default_perspective(40, 30)] {
            let s = Scene::new(40, 30, &p);
            let a = s.reference_point(0.0, 0.0);
            let b = s.reference_point(0.0, 1.0);
            assert!((b[1] - a[1] - s.unit).abs() < 1e-12, "{p:?}");
            assert!((a[2] - s.reference_depth).abs() < 1e-12);
        }
    }
}
