//! 3 x 3 matrices, rigid transforms named by their frames
//! (`world_from_camera`: `p_world = world_from_camera.apply(p_camera)`), and
//! posed pinhole cameras.
//!
//! The values are plain row-major arrays (what files store and what the
//! per-pixel code reads); the algebra on them is nalgebra's: [`to_matrix3`]
//! and [`from_matrix3`] convert, [`Rigid3::isometry`] and
//! [`Rigid3::from_isometry`] give an [`IsometryMatrix3`], and
//! [`Rigid3::quaternion`] and [`Rigid3::from_quaternion`] a
//! [`UnitQuaternion`].

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::{Intrinsics, TriMesh};

/// A 3 x 3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY_ROTATION: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The row-major array as an nalgebra matrix (column-major inside).
#[inline]
pub fn to_matrix3(m: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

/// The nalgebra matrix as a row-major array.
#[inline]
pub fn from_matrix3(m: &Matrix3<f64>) -> Mat3 {
    [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]])
}

/// `m v`.
#[inline]
pub fn mat3_apply(m: &Mat3, v: [f64; 3]) -> [f64; 3] {
    (to_matrix3(m) * Vector3::from(v)).into()
}

/// The product `a b` (apply `b` first).
pub fn mat3_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    from_matrix3(&(to_matrix3(a) * to_matrix3(b)))
}

/// The transpose (the inverse of a rotation).
pub fn mat3_transpose(m: &Mat3) -> Mat3 {
    from_matrix3(&to_matrix3(m).transpose())
}

/// The determinant.
pub fn mat3_det(m: &Mat3) -> f64 {
    to_matrix3(m).determinant()
}

/// The rotation by `angle_rad` about `axis` (any non-zero length),
/// right-handed (Rodrigues' formula, nalgebra's
/// [`Rotation3::from_axis_angle`]).
pub fn rotation_about(axis: [f64; 3], angle_rad: f64) -> Mat3 {
    let axis = Unit::new_normalize(Vector3::from(axis));
    from_matrix3(Rotation3::from_axis_angle(&axis, angle_rad).matrix())
}

/// A rigid transform `p_to = rotation p_from + translation`. Name values by
/// their frames, read right to left: `world_from_camera.apply(p_camera)` is
/// a world point, and `world_from_camera.compose(&camera_from_object)` is
/// `world_from_object` (see [`Rigid3::compose`]).
///
/// ```
/// use relief_geom::{rotation_about, Rigid3};
/// use relief_geom::nalgebra::{UnitQuaternion, Vector3};
/// let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
/// let world_from_camera = Rigid3::from_quaternion(&q, [1.0, 2.0, 3.0]);
/// let r = rotation_about([0.0, 1.0, 0.0], 0.5);
/// assert!((0..3).all(|i| (0..3).all(|j| (world_from_camera.rotation[i][j] - r[i][j]).abs() < 1e-15)));
/// let p_world = world_from_camera.apply([0.0, 0.0, 1.0]);
/// let back = world_from_camera.inverse().apply(p_world);
/// assert!((back[2] - 1.0).abs() < 1e-15);
/// assert!(world_from_camera.quaternion().angle_to(&q) < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid3 {
    /// A rotation matrix (orthonormal, determinant 1).
    pub rotation: Mat3,
    /// Where the source frame's origin lands in the target frame.
    pub translation: [f64; 3],
}

impl Default for Rigid3 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Rigid3 {
    /// The identity.
    pub const IDENTITY: Rigid3 = Rigid3 {
        rotation: IDENTITY_ROTATION,
        translation: [0.0; 3],
    };

    /// The rigid transform of an nalgebra isometry (rotation kept as a
    /// matrix).
    pub fn from_isometry(iso: &IsometryMatrix3<f64>) -> Rigid3 {
        Rigid3 {
            rotation: from_matrix3(iso.rotation.matrix()),
            translation: iso.translation.vector.into(),
        }
    }

    /// As an nalgebra isometry with a rotation matrix (the entries are taken
    /// as they are, not re-orthonormalised).
    #[inline]
    pub fn isometry(&self) -> IsometryMatrix3<f64> {
        IsometryMatrix3::from_parts(
            Translation3::from(Vector3::from(self.translation)),
            Rotation3::from_matrix_unchecked(to_matrix3(&self.rotation)),
        )
    }

    /// The rigid transform `p -> q p + translation` of a unit quaternion.
    pub fn from_quaternion(q: &UnitQuaternion<f64>, translation: [f64; 3]) -> Rigid3 {
        Rigid3 {
            rotation: from_matrix3(q.to_rotation_matrix().matrix()),
            translation,
        }
    }

    /// The rotation as a unit quaternion (the nearest one if `rotation` is
    /// orthonormal only up to rounding).
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(to_matrix3(
            &self.rotation,
        )))
    }

    /// `rotation p + translation`.
    #[inline]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        self.isometry()
            .transform_point(&nalgebra::Point3::from(p))
            .into()
    }

    /// `rotation v`: a direction or normal.
    #[inline]
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        mat3_apply(&self.rotation, v)
    }

    /// The inverse: `camera_from_world = world_from_camera.inverse()`.
    pub fn inverse(&self) -> Rigid3 {
        Rigid3::from_isometry(&self.isometry().inverse())
    }

    /// `a_from_c = a_from_b.compose(&b_from_c)`: apply `b_from_c` first.
    pub fn compose(&self, b_from_c: &Rigid3) -> Rigid3 {
        Rigid3::from_isometry(&(self.isometry() * b_from_c.isometry()))
    }

    /// The mesh with positions transformed and normals rotated.
    pub fn transform_mesh(&self, mesh: &TriMesh) -> TriMesh {
        TriMesh {
            positions: mesh.positions.iter().map(|&p| self.apply(p)).collect(),
            normals: mesh.normals.iter().map(|&n| self.rotate(n)).collect(),
            triangles: mesh.triangles.clone(),
        }
    }
}

/// A posed pinhole camera with its image size: relief's multi-view camera
/// (OpenCV frame, see the crate docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics, pixels.
    pub intrinsics: Intrinsics,
    /// The camera's pose: camera-frame points to world points.
    pub world_from_camera: Rigid3,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
}

impl Camera {
    /// World points to camera-frame points.
    pub fn camera_from_world(&self) -> Rigid3 {
        self.world_from_camera.inverse()
    }

    /// The camera centre in the world.
    pub fn centre(&self) -> [f64; 3] {
        self.world_from_camera.translation
    }

    /// Pixel coordinates `(col, row)` and depth of a world point; `None`
    /// behind the camera (depth <= 0).
    pub fn project(&self, p_world: [f64; 3]) -> Option<([f64; 2], f64)> {
        let p = self.camera_from_world().apply(p_world);
        (p[2] > 0.0).then(|| (self.intrinsics.project(p), p[2]))
    }

    /// The world point seen at pixel `(col, row)` at depth `depth`.
    pub fn unproject(&self, col: f64, row: f64, depth: f64) -> [f64; 3] {
        let r = self.intrinsics.ray(col, row);
        self.world_from_camera
            .apply([r[0] * depth, r[1] * depth, depth])
    }

    /// The same camera on an image downsampled by `factor` (pixel centres
    /// stay consistent: `c' = (c - (f - 1) / 2) / f`).
    pub fn downscaled(&self, factor: usize) -> Camera {
        let f = factor.max(1) as f64;
        let shift = (f - 1.0) / 2.0;
        let k = self.intrinsics;
        Camera {
            intrinsics: Intrinsics {
                fx: k.fx / f,
                fy: k.fy / f,
                cx: (k.cx - shift) / f,
                cy: (k.cy - shift) / f,
            },
            world_from_camera: self.world_from_camera,
            width: self.width / factor.max(1),
            height: self.height / factor.max(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < tol)
    }

    #[test]
    fn inverse_and_compose() {
        let a = Rigid3 {
            rotation: rotation_about([1.0, 2.0, 3.0], 0.7),
            translation: [1.0, -2.0, 0.5],
        };
        let b = Rigid3 {
            rotation: rotation_about([0.0, 1.0, 0.0], -1.2),
            translation: [0.1, 0.2, 0.3],
        };
        let p = [0.3, -0.4, 2.0];
        assert!(close(a.inverse().apply(a.apply(p)), p, 1e-12));
        assert!(close(a.compose(&b).apply(p), a.apply(b.apply(p)), 1e-12));
        assert!((mat3_det(&a.rotation) - 1.0).abs() < 1e-12);
        let i = a.compose(&a.inverse());
        assert!(close(i.translation, [0.0; 3], 1e-12));
    }

    #[test]
    fn isometries_and_quaternions_round_trip() {
        let a = Rigid3 {
            rotation: rotation_about([1.0, -2.0, 0.5], 2.9),
            translation: [4.0, 0.5, -7.0],
        };
        let back = Rigid3::from_isometry(&a.isometry());
        assert_eq!(back, a);
        let q = a.quaternion();
        let again = Rigid3::from_quaternion(&q, a.translation);
        for i in 0..3 {
            assert!(
                close(again.rotation[i], a.rotation[i], 1e-15),
                "{again:?} {a:?}"
            );
        }
        // The quaternion of a rotation about an axis has that axis and angle.
        let (axis, angle) = q.axis_angle().unwrap();
        let n = crate::normalize3([1.0, -2.0, 0.5]);
        assert!((angle - 2.9).abs() < 1e-14);
        assert!(close([axis.x, axis.y, axis.z], n, 1e-14));
        // A composition of quaternions is the composition of the matrices.
        let b = Rigid3::from_quaternion(
            &nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
            [0.0, 1.0, 0.0],
        );
        let qab = Rigid3::from_quaternion(&(q * b.quaternion()), a.apply(b.translation));
        let ab = a.compose(&b);
        for i in 0..3 {
            assert!(close(qab.rotation[i], ab.rotation[i], 1e-15));
        }
        assert!(close(qab.translation, ab.translation, 1e-15));
        let m = to_matrix3(&a.rotation);
        assert_eq!(from_matrix3(&m), a.rotation);
        assert_eq!(m[(0, 2)], a.rotation[0][2]);
    }

    #[test]
    fn camera_projects_and_unprojects() {
        let cam = Camera {
            intrinsics: Intrinsics::new(500.0, 510.0, 319.5, 239.5).unwrap(),
            world_from_camera: Rigid3 {
                rotation: rotation_about([0.2, 1.0, 0.1], 0.4),
                translation: [0.5, 0.1, -3.0],
            },
            width: 640,
            height: 480,
        };
        let p = cam.unproject(100.0, 200.0, 2.5);
        let ([c, r], d) = cam.project(p).unwrap();
        assert!((c - 100.0).abs() < 1e-9 && (r - 200.0).abs() < 1e-9 && (d - 2.5).abs() < 1e-12);
        // Behind the camera: no projection.
        let behind = cam.world_from_camera.apply([0.0, 0.0, -1.0]);
        assert!(cam.project(behind).is_none());
        // Downscaling by 2 maps pixel (2c + 0.5, 2r + 0.5) to (c, r).
        let half = cam.downscaled(2);
        let q = cam.unproject(2.0 * 10.0 + 0.5, 2.0 * 20.0 + 0.5, 3.0);
        let ([c2, r2], _) = half.project(q).unwrap();
        assert!((c2 - 10.0).abs() < 1e-9 && (r2 - 20.0).abs() < 1e-9);
        assert_eq!((half.width, half.height), (320, 240));
    }
}
