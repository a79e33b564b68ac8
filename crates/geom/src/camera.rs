//! Pinhole intrinsics and the projection a normal map was taken with.

use crate::GeomError;

/// Pinhole intrinsics in pixels, OpenCV convention: origin at the top-left
/// pixel's centre, `cx` a column and `cy` a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x (columns), pixels.
    pub fx: f64,
    /// Focal length along y (rows), pixels.
    pub fy: f64,
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// Checks that the focal lengths are finite and positive and the principal
    /// point finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self, GeomError> {
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(GeomError::InvalidIntrinsics(format!(
                "focal lengths must be positive and finite, got fx = {fx}, fy = {fy}"
            )));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(GeomError::InvalidIntrinsics(format!(
                "principal point must be finite, got ({cx}, {cy})"
            )));
        }
        Ok(Self { fx, fy, cx, cy })
    }

    /// The ray through pixel `(col, row)` with unit z: `K^-1 (col, row, 1)`.
    #[inline]
    pub fn ray(&self, col: f64, row: f64) -> [f64; 3] {
        [(col - self.cx) / self.fx, (row - self.cy) / self.fy, 1.0]
    }

    /// Pixel coordinates `(col, row)` of a camera-frame point.
    #[inline]
    pub fn project(&self, p_camera: [f64; 3]) -> [f64; 2] {
        [
            self.fx * p_camera[0] / p_camera[2] + self.cx,
            self.fy * p_camera[1] / p_camera[2] + self.cy,
        ]
    }
}

/// How pixels relate to camera-frame points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays along +z; pixel `(col, row)` sees x = col * pixel_size,
    /// y = row * pixel_size.
    Orthographic {
        /// Spacing of pixels in scene units (1: depth in pixel units).
        pixel_size: f64,
    },
    /// A pinhole camera.
    Perspective(Intrinsics),
}

impl Default for Projection {
    fn default() -> Self {
        Projection::Orthographic { pixel_size: 1.0 }
    }
}

impl Projection {
    /// The camera-frame point seen at pixel `(col, row)` at depth `depth`.
    #[inline]
    pub fn unproject(&self, col: f64, row: f64, depth: f64) -> [f64; 3] {
        match self {
            Projection::Orthographic { pixel_size } => [col * pixel_size, row * pixel_size, depth],
            Projection::Perspective(k) => {
                let r = k.ray(col, row);
                [r[0] * depth, r[1] * depth, depth]
            }
        }
    }

    /// Unit direction from the point seen at `(col, row)` toward the camera.
    #[inline]
    pub fn toward_camera(&self, col: f64, row: f64) -> [f64; 3] {
        match self {
            Projection::Orthographic { .. } => [0.0, 0.0, -1.0],
            Projection::Perspective(k) => {
                let r = k.ray(col, row);
                let n = crate::norm3(r);
                [-r[0] / n, -r[1] / n, -r[2] / n]
            }
        }
    }

    /// `"orthographic"` or `"perspective"`.
    pub fn name(&self) -> &'static str {
        match self {
            Projection::Orthographic { .. } => "orthographic",
            Projection::Perspective(_) => "perspective",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_unproject() {
        let k = Intrinsics::new(500.0, 480.0, 320.5, 240.25).unwrap();
        let p = Projection::Perspective(k).unproject(17.0, 301.0, 2.5);
        let [c, r] = k.project(p);
        assert!((c - 17.0).abs() < 1e-12 && (r - 301.0).abs() < 1e-12);
        assert!((p[2] - 2.5).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_focal() {
        assert!(Intrinsics::new(0.0, 1.0, 0.0, 0.0).is_err());
        assert!(Intrinsics::new(1.0, f64::NAN, 0.0, 0.0).is_err());
    }
}
