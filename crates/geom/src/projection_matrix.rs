//! 3 x 4 projection matrices `P = K [R | t]` (as DTU, IDR and NeuS store
//! cameras), their decomposition into relief's [`Intrinsics`] and pose, and
//! the few 4 x 4 helpers that go with them.
//!
//! `P` maps a homogeneous world point `(x, y, z, 1)` to `(u w, v w, w)`, with
//! `(u, v)` the pixel `(col, row)` in relief's convention (OpenCV: pixel
//! centres at integer coordinates) and `w > 0` the depth in front of the
//! camera. `R` and `t` are `camera_from_world`; `P` is defined up to a
//! non-zero scale, negative scales included.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3, Vector4};

use crate::{from_matrix3, mat3_det, to_matrix3, Intrinsics, Rigid3};
use crate::{GeomError, Mat3};

/// A 3 x 4 matrix, row-major: `m[row][col]`.
pub type Mat34 = [[f64; 4]; 3];
/// A 4 x 4 matrix, row-major: `m[row][col]`.
pub type Mat4 = [[f64; 4]; 4];

/// The 4 x 4 identity.
pub const IDENTITY_MAT4: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// The largest skew `|K[0][1]|` that [`decompose_projection`] accepts,
/// relative to `fx`. relief's [`Intrinsics`] has no skew term, so a skewed
/// camera is refused rather than silently changed. At `1e-6 * fx` the skew
/// moves a pixel at most `1e-6 * |row - cy|` columns (under 1e-3 px on a
/// 1200-row image); the float32 DTU matrices that IDR ships decompose to skews
/// near `1e-7 * fx`.
pub const MAX_SKEW_RATIO: f64 = 1e-6;

fn to_matrix34(m: &Mat34) -> Matrix3x4<f64> {
    Matrix3x4::from_fn(|i, j| m[i][j])
}

fn from_matrix34(m: &Matrix3x4<f64>) -> Mat34 {
    [0, 1, 2].map(|i| [0, 1, 2, 3].map(|j| m[(i, j)]))
}

fn to_matrix4(m: &Mat4) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| m[i][j])
}

fn from_matrix4(m: &Matrix4<f64>) -> Mat4 {
    [0, 1, 2, 3].map(|i| [0, 1, 2, 3].map(|j| m[(i, j)]))
}

fn homogeneous(p: [f64; 3]) -> Vector4<f64> {
    Vector4::new(p[0], p[1], p[2], 1.0)
}

/// The product `a b` (apply `b` first).
pub fn mat4_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    from_matrix4(&(to_matrix4(a) * to_matrix4(b)))
}

/// The product `a b` of a 3 x 4 and a 4 x 4 matrix (e.g. DTU's
/// `P_world · scale_mat`, the projection of unit-sphere points).
pub fn mat34_mul_mat4(a: &Mat34, b: &Mat4) -> Mat34 {
    from_matrix34(&(to_matrix34(a) * to_matrix4(b)))
}

/// The 3 x 4 matrix as a 4 x 4 one with last row `(0, 0, 0, 1)` (the form
/// of IDR's `world_mat_i`).
pub fn mat34_to_mat4(p: &Mat34) -> Mat4 {
    [p[0], p[1], p[2], [0.0, 0.0, 0.0, 1.0]]
}

/// The first three rows of a 4 x 4 matrix.
pub fn mat4_top_rows(m: &Mat4) -> Mat34 {
    [m[0], m[1], m[2]]
}

/// `m (p, 1)` with the homogeneous coordinate divided out (for affine `m`,
/// such as DTU's scale matrices, simply the transformed point).
pub fn mat4_apply_point(m: &Mat4, p: [f64; 3]) -> [f64; 3] {
    let h = to_matrix4(m) * homogeneous(p);
    [h[0] / h[3], h[1] / h[3], h[2] / h[3]]
}

/// The inverse by LU factorisation with partial pivoting (nalgebra's
/// [`nalgebra::LU`]); `None` if `m` is singular (a pivot below `1e-12` times
/// the largest entry) or not finite.
pub fn mat4_inverse(m: &Mat4) -> Option<Mat4> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let scale = m.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    if scale == 0.0 {
        return None;
    }
    let lu = to_matrix4(m).lu();
    if lu.u().diagonal().iter().any(|d| d.abs() <= 1e-12 * scale) {
        return None;
    }
    lu.try_inverse().map(|inv| from_matrix4(&inv))
}

/// The pixel `(col, row)` at which `p` maps a world point, or `None` if the
/// point is on or behind the camera's plane (`w <= 0`; for a `P` with a
/// negative scale, compare with the decomposed camera instead).
pub fn project_with(p: &Mat34, point: [f64; 3]) -> Option<[f64; 2]> {
    let h = to_matrix34(p) * homogeneous(point);
    (h[2] > 0.0).then(|| [h[0] / h[2], h[1] / h[2]])
}

/// `P = K [R | t]` with `(R, t)` = `world_from_camera.inverse()`
/// (`camera_from_world`), normalised so that `K[2][2] = 1`.
pub fn compose_projection(k: &Intrinsics, world_from_camera: &Rigid3) -> Mat34 {
    let camera_from_world = world_from_camera.inverse().isometry();
    let km = Matrix3::new(k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0);
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(camera_from_world.rotation.matrix());
    rt.set_column(3, &camera_from_world.translation.vector);
    from_matrix34(&(km * rt))
}

fn invalid(problem: String) -> GeomError {
    GeomError::InvalidProjection(problem)
}

/// RQ decomposition `m = k r` of a 3 x 3 matrix, `k` upper triangular with a
/// non-negative diagonal and `r` orthonormal, from nalgebra's Householder QR
/// of the row-reversed transpose: with `J` the exchange matrix,
/// `(J m)ᵀ = Q R'` gives `m = (J R'ᵀ J)(J Qᵀ)`.
fn rq3(m: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let j = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (j * m).transpose().qr();
    let mut k = j * qr.r().transpose() * j;
    let mut r = j * qr.q().transpose();
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            k.column_mut(i).neg_mut();
            r.row_mut(i).neg_mut();
        }
    }
    (k, r)
}

/// Splits `P = λ K [R | t]` into relief's intrinsics and the camera's pose
/// `world_from_camera` (the inverse of `(R, t)`).
///
/// The left 3 x 3 block `M` is RQ-decomposed (nalgebra's Householder QR on
/// the row-reversed transpose): `M = K R` with `K` upper triangular with a positive
/// diagonal and `R` orthonormal. `P` is defined up to scale, so if
/// `det M < 0` the whole of `P` is negated first, which makes `R` a proper
/// rotation (determinant +1) and puts the scene in front of the camera for
/// the sign convention of [`compose_projection`]; `K` is then divided by
/// `K[2][2]` and `t = K⁻¹ p₄` with the unnormalised `K`.
///
/// Errors ([`GeomError::InvalidProjection`]): a non-finite entry; a
/// degenerate `M` (`|det M|` below `1e-12` times the product of its row
/// norms: the rows do not span space); a skew `|K[0][1]|` above
/// [`MAX_SKEW_RATIO`]` * fx` (relief's [`Intrinsics`] have no skew).
///
/// ```
/// use relief_geom::{compose_projection, decompose_projection, rotation_about, Intrinsics, Rigid3};
/// let k = Intrinsics::new(2892.3, 2883.2, 823.2, 619.1)?;
/// let pose = Rigid3 { rotation: rotation_about([0.1, 1.0, 0.2], 0.3), translation: [10.0, -5.0, -600.0] };
/// let mut p = compose_projection(&k, &pose);
/// // P is defined up to scale, negative scales included.
/// p.iter_mut().flatten().for_each(|v| *v *= -0.01);
/// let (k2, pose2) = decompose_projection(&p)?;
/// assert!((k2.fx - k.fx).abs() < 1e-9 && (k2.cy - k.cy).abs() < 1e-9);
/// assert!((pose2.translation[2] + 600.0).abs() < 1e-9);
/// # Ok::<(), relief_geom::GeomError>(())
/// ```
pub fn decompose_projection(p: &Mat34) -> Result<(Intrinsics, Rigid3), GeomError> {
    if p.iter().flatten().any(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "projection matrix has a non-finite entry: {p:?}"
        )));
    }
    let mut m: Mat3 = [0, 1, 2].map(|i| [p[i][0], p[i][1], p[i][2]]);
    let mut p4 = [p[0][3], p[1][3], p[2][3]];
    let det = mat3_det(&m);
    let norms: f64 = m.iter().map(|r| crate::norm3(*r)).product();
    if det.abs() <= 1e-12 * norms {
        return Err(invalid(format!(
            "projection matrix is degenerate (its left 3 x 3 block has determinant {det:e}, \
             rank below 3): {p:?}"
        )));
    }
    if det < 0.0 {
        m = m.map(|r| r.map(|v| -v));
        p4 = p4.map(|v| -v);
    }
    let (k, rotation) = rq3(&to_matrix3(&m));
    let k33 = k[(2, 2)];
    let (fx, skew, cx) = (k[(0, 0)] / k33, k[(0, 1)] / k33, k[(0, 2)] / k33);
    let (fy, cy) = (k[(1, 1)] / k33, k[(1, 2)] / k33);
    if skew.abs() > MAX_SKEW_RATIO * fx {
        return Err(invalid(format!(
            "projection matrix has skew K[0][1] = {skew} (fx = {fx}); relief's intrinsics have \
             no skew and accept at most {MAX_SKEW_RATIO:e} * fx"
        )));
    }
    let intrinsics = Intrinsics::new(fx, fy, cx, cy)?;
    // t = K^-1 p4 by back substitution with the unnormalised K (skew kept);
    // K's diagonal is positive here (the determinant test above).
    let t = k
        .solve_upper_triangular(&Vector3::from(p4))
        .expect("K has a positive diagonal");
    let camera_from_world = Rigid3 {
        rotation: from_matrix3(&rotation),
        translation: t.into(),
    };
    Ok((intrinsics, camera_from_world.inverse()))
}

/// The 4 x 4 projection matrix (last row `(0, 0, 0, 1)`) of `camera`, posed
/// in a unit frame, for points of a world frame with `x_world =
/// world_from_unit · x_unit`: `P = K [R | t]_unit · world_from_unit⁻¹`, so
/// that a world point projects as its unit-frame preimage does. IDR and NeuS
/// store it as `world_mat_i` (DTU: the unit sphere and millimetres). `None`
/// if `world_from_unit` is not invertible.
pub fn world_projection_mat(camera: &crate::Camera, world_from_unit: &Mat4) -> Option<Mat4> {
    let unit_from_world = mat4_inverse(world_from_unit)?;
    let p_unit = compose_projection(&camera.intrinsics, &camera.world_from_camera);
    Some(mat34_to_mat4(&mat34_mul_mat4(&p_unit, &unit_from_world)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rotation_about, Camera, SplitMix64};

    /// A deterministic stream of numbers in [0, 1) (SplitMix64).
    struct Stream(SplitMix64);

    impl Stream {
        fn next(&mut self) -> f64 {
            self.0.next_u64() as f64 / 2f64.powi(64)
        }

        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// A camera with DTU-like intrinsics at 400-800 mm, looking roughly at
    /// the origin.
    fn random_camera(s: &mut Stream) -> (Intrinsics, Rigid3) {
        let k = Intrinsics::new(
            s.range(500.0, 3000.0),
            s.range(500.0, 3000.0),
            s.range(300.0, 900.0),
            s.range(200.0, 700.0),
        )
        .unwrap();
        let axis = [s.range(-1.0, 1.0), s.range(-1.0, 1.0), s.range(-1.0, 1.0)];
        let pose = Rigid3 {
            rotation: rotation_about(axis, s.range(-3.0, 3.0)),
            translation: [
                s.range(-800.0, 800.0),
                s.range(-800.0, 800.0),
                s.range(-800.0, 800.0),
            ],
        };
        (k, pose)
    }

    fn scaled(p: &Mat34, s: f64) -> Mat34 {
        p.map(|r| r.map(|v| v * s))
    }

    fn assert_same_camera(a: (Intrinsics, Rigid3), b: (Intrinsics, Rigid3), tol: f64) {
        let (ka, pa) = a;
        let (kb, pb) = b;
        for (x, y) in [
            (ka.fx, kb.fx),
            (ka.fy, kb.fy),
            (ka.cx, kb.cx),
            (ka.cy, kb.cy),
        ] {
            assert!((x - y).abs() < tol, "{ka:?} vs {kb:?}");
        }
        for i in 0..3 {
            assert!(
                (pa.translation[i] - pb.translation[i]).abs() < tol,
                "{pa:?} {pb:?}"
            );
            for j in 0..3 {
                assert!(
                    (pa.rotation[i][j] - pb.rotation[i][j]).abs() < tol,
                    "{pa:?} {pb:?}"
                );
            }
        }
    }

    #[test]
    fn compose_then_decompose_recovers_the_camera() {
        let mut s = Stream(SplitMix64::new(7));
        for _ in 0..200 {
            let (k, pose) = random_camera(&mut s);
            let p = compose_projection(&k, &pose);
            let back = decompose_projection(&p).unwrap();
            assert_same_camera(back, (k, pose), 1e-9);
            assert!((mat3_det(&back.1.rotation) - 1.0).abs() < 1e-12);
            // P is defined up to scale, negative scales included.
            for factor in [-3.7, 1e-4, 250.0] {
                let again = decompose_projection(&scaled(&p, factor)).unwrap();
                assert_same_camera(again, (k, pose), 1e-9);
            }
        }
    }

    #[test]
    fn projections_agree_with_the_decomposed_camera() {
        let mut s = Stream(SplitMix64::new(11));
        for _ in 0..50 {
            let (k, pose) = random_camera(&mut s);
            let p = scaled(&compose_projection(&k, &pose), -3.7);
            let (k2, pose2) = decompose_projection(&p).unwrap();
            let cam = Camera {
                intrinsics: k2,
                world_from_camera: pose2,
                width: 1600,
                height: 1200,
            };
            for _ in 0..20 {
                // A point in front of the original camera.
                let q = pose.apply([
                    s.range(-300.0, 300.0),
                    s.range(-300.0, 300.0),
                    s.range(100.0, 900.0),
                ]);
                let ([c, r], _) = cam.project(q).expect("in front");
                // With P's own homogeneous division (sign-independent).
                let h = [q[0], q[1], q[2], 1.0];
                let row = |i: usize| (0..4).map(|j| p[i][j] * h[j]).sum::<f64>();
                let (u, v) = (row(0) / row(2), row(1) / row(2));
                assert!(
                    (u - c).abs() < 1e-6 && (v - r).abs() < 1e-6,
                    "{u} {v} {c} {r}"
                );
                let direct = project_with(&scaled(&p, -1.0), q).unwrap();
                assert!((direct[0] - c).abs() < 1e-6 && (direct[1] - r).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn skewed_and_degenerate_matrices_error() {
        let k = Intrinsics::new(1000.0, 1000.0, 320.0, 240.0).unwrap();
        let mut p = compose_projection(&k, &Rigid3::IDENTITY);
        p[0][1] = 0.01; // skew 1e-5 * fx
        let e = decompose_projection(&p).unwrap_err().to_string();
        assert!(e.contains("skew") && e.contains("no skew"), "{e}");
        p[0][1] = 1e-4; // 1e-7 * fx: accepted
        assert!(decompose_projection(&p).is_ok());
        let mut flat = p;
        flat[2] = [0.0, 0.0, 0.0, 1.0];
        let e = decompose_projection(&flat).unwrap_err().to_string();
        assert!(e.contains("degenerate"), "{e}");
        let mut nan = p;
        nan[1][3] = f64::NAN;
        assert!(decompose_projection(&nan).is_err());
    }

    #[test]
    fn world_projection_projects_world_points_as_their_unit_preimages() {
        let mut s = Stream(SplitMix64::new(19));
        let mut seen = 0;
        for _ in 0..20 {
            let (k, pose) = random_camera(&mut s);
            // Unit frame -> millimetres: scale 300, shift (10, -20, 500).
            let scale = 300.0;
            let world_from_unit = [
                [scale, 0.0, 0.0, 10.0],
                [0.0, scale, 0.0, -20.0],
                [0.0, 0.0, scale, 500.0],
                [0.0, 0.0, 0.0, 1.0],
            ];
            // The camera in the unit frame.
            let unit_pose = Rigid3 {
                rotation: pose.rotation,
                translation: [0, 1, 2]
                    .map(|a| (pose.translation[a] - world_from_unit[a][3]) / scale),
            };
            let cam = Camera {
                intrinsics: k,
                world_from_camera: unit_pose,
                width: 64,
                height: 48,
            };
            let p = world_projection_mat(&cam, &world_from_unit).unwrap();
            assert_eq!(p[3], [0.0, 0.0, 0.0, 1.0]);
            let p34 = mat4_top_rows(&p);
            for _ in 0..10 {
                let x_unit = [0, 1, 2].map(|_| s.range(-0.5, 0.5));
                let x_world = mat4_apply_point(&world_from_unit, x_unit);
                match (project_with(&p34, x_world), cam.project(x_unit)) {
                    (Some(a), Some((b, _))) => {
                        let tol = 1e-9 * (1.0 + b[0].abs() + b[1].abs());
                        assert!(
                            (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol,
                            "{a:?} {b:?}"
                        );
                        seen += 1;
                    }
                    (None, None) => {}
                    (a, b) => panic!("in front for one only: {a:?} {b:?}"),
                }
            }
        }
        assert!(seen > 20, "{seen} points in front");
        let singular = [[0.0; 4]; 4];
        let (k, pose) = random_camera(&mut s);
        let cam = Camera {
            intrinsics: k,
            world_from_camera: pose,
            width: 1,
            height: 1,
        };
        assert!(world_projection_mat(&cam, &singular).is_none());
    }

    #[test]
    fn mat4_helpers() {
        let scale_mat: Mat4 = [
            [210.0, 0.0, 0.0, -12.5],
            [0.0, 210.0, 0.0, 30.0],
            [0.0, 0.0, 210.0, 640.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let inv = mat4_inverse(&scale_mat).unwrap();
        let id = mat4_mul(&scale_mat, &inv);
        for i in 0..4 {
            for j in 0..4 {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((id[i][j] - expected).abs() < 1e-12);
            }
        }
        let q = mat4_apply_point(&scale_mat, [1.0, 0.0, -1.0]);
        assert_eq!(q, [197.5, 30.0, 430.0]);
        let back = mat4_apply_point(&inv, q);
        assert!((0..3).all(|i| (back[i] - [1.0, 0.0, -1.0][i]).abs() < 1e-12));
        let mut singular = scale_mat;
        singular[2] = [0.0; 4];
        assert!(mat4_inverse(&singular).is_none());
        // P_unit = P_world · scale_mat projects unit points as P_world their images.
        let k = Intrinsics::new(800.0, 810.0, 400.0, 300.0).unwrap();
        let pose = Rigid3 {
            rotation: rotation_about([0.0, 1.0, 0.0], 0.2),
            translation: [0.0, 0.0, -200.0],
        };
        let p_world = compose_projection(&k, &pose);
        let p_unit = mat34_mul_mat4(&p_world, &scale_mat);
        let x_unit = [0.1, -0.2, 0.3];
        let a = project_with(&p_unit, x_unit).unwrap();
        let b = project_with(&p_world, mat4_apply_point(&scale_mat, x_unit)).unwrap();
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        assert_eq!(mat4_top_rows(&mat34_to_mat4(&p_world)), p_world);
    }
}
