//! Normals of a depth function of pixel coordinates, from its derivatives.

use relief_geom::{cross3, dot3, normalize3, Projection};

/// The unit normal, facing the camera, of the surface
/// `P(col, row) = projection.unproject(col, row, d(col, row))` at a pixel
/// where the depth is `depth` and its derivatives are `d_col = ∂d/∂col` and
/// `d_row = ∂d/∂row`.
///
/// The tangents are `∂P/∂col` and `∂P/∂row`: orthographic
/// `(s, 0, d_col)` and `(0, s, d_row)` for pixel size `s`; perspective
/// `d_col * r + depth * (1/fx, 0, 0)` and `d_row * r + depth * (0, 1/fy, 0)`
/// with `r = K^-1 (col, row, 1)`. The normal is `∂P/∂row x ∂P/∂col`, which in
/// relief's camera frame (x right, y down, z forward) faces the camera
/// whenever `fx * fy > 0`; it is flipped if it does not (`n · toward_camera`
/// negative), so the result always faces the camera.
pub fn normal_from_depth_derivatives(
    projection: &Projection,
    col: f64,
    row: f64,
    depth: f64,
    d_col: f64,
    d_row: f64,
) -> [f64; 3] {
    let (t_col, t_row) = match projection {
        Projection::Orthographic { pixel_size: s } => ([*s, 0.0, d_col], [0.0, *s, d_row]),
        Projection::Perspective(k) => {
            let r = k.ray(col, row);
            (
                [d_col * r[0] + depth / k.fx, d_col * r[1], d_col],
                [d_row * r[0], d_row * r[1] + depth / k.fy, d_row],
            )
        }
    };
    let n = normalize3(cross3(t_row, t_col));
    if dot3(n, projection.toward_camera(col, row)) < 0.0 {
        [-n[0], -n[1], -n[2]]
    } else {
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use relief_geom::Intrinsics;

    #[test]
    fn flat_fronto_parallel_faces_minus_z() {
        let o = Projection::Orthographic { pixel_size: 0.5 };
        assert_eq!(
            normal_from_depth_derivatives(&o, 3.0, 4.0, 2.0, 0.0, 0.0),
            [0.0, 0.0, -1.0]
        );
        let p = Projection::Perspective(Intrinsics::new(100.0, 100.0, 10.0, 10.0).unwrap());
        let n = normal_from_depth_derivatives(&p, 30.0, -5.0, 2.0, 0.0, 0.0);
        assert!((n[0]).abs() < 1e-15 && (n[1]).abs() < 1e-15 && (n[2] + 1.0).abs() < 1e-15);
    }

    #[test]
    fn orthographic_slope() {
        // z = 2 + 0.5 x: normal (0.5, 0, -1) / |.|.
        let o = Projection::Orthographic { pixel_size: 2.0 };
        let n = normal_from_depth_derivatives(&o, 1.0, 1.0, 3.0, 1.0, 0.0);
        let m = (1.25f64).sqrt();
        assert!((n[0] - 0.5 / m).abs() < 1e-15 && n[1] == 0.0 && (n[2] + 1.0 / m).abs() < 1e-15);
    }
}
