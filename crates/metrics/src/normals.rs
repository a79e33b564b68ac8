//! Normals of a depth map by finite differences.

use relief_geom::{cross3, dot3, normalize3, sub3, DepthMap, NormalMap, Projection};

/// Normals of `depth` seen through `projection`, facing the camera.
///
/// With `P(col, row) = projection.unproject(col, row, depth)` at pixels of
/// finite depth, the tangent along each image axis is the central difference
/// `(P(+1) - P(-1)) / 2` where both neighbours are finite, the one-sided
/// difference where only one is, and undefined where neither is. The normal
/// is the normalised `t_row x t_col`, flipped if it faces away from the camera
/// (`n · toward_camera < 0`). Pixels without finite depth or without a
/// tangent in either direction get NaN.
///
/// On a plane the result is exact up to rounding (every difference is a chord
/// of the plane).
pub fn surface_normals(depth: &DepthMap, projection: &Projection) -> NormalMap {
    let (w, h) = depth.size();
    let point = |col: usize, row: usize| {
        let d = depth.at(col, row);
        d.is_finite()
            .then(|| projection.unproject(col as f64, row as f64, d))
    };
    let points = relief_geom::Grid::from_fn(w, h, point);
    let tangent =
        |prev: Option<[f64; 3]>, here: [f64; 3], next: Option<[f64; 3]>| match (prev, next) {
            (Some(p), Some(n)) => Some(sub3(n, p).map(|v| v / 2.0)),
            (None, Some(n)) => Some(sub3(n, here)),
            (Some(p), None) => Some(sub3(here, p)),
            (None, None) => None,
        };
    NormalMap::from_fn(w, h, |col, row| {
        const NAN: [f64; 3] = [f64::NAN; 3];
        let Some(here) = points.at(col, row) else {
            return NAN;
        };
        let left = if col > 0 {
            points.at(col - 1, row)
        } else {
            None
        };
        let right = if col + 1 < w {
            points.at(col + 1, row)
        } else {
            None
        };
        let up = if row > 0 {
            points.at(col, row - 1)
        } else {
            None
        };
        let down = if row + 1 < h {
            points.at(col, row + 1)
        } else {
            None
        };
        let (Some(t_col), Some(t_row)) = (tangent(left, here, right), tangent(up, here, down))
        else {
            return NAN;
        };
        let n = normalize3(cross3(t_row, t_col));
        if dot3(n, projection.toward_camera(col as f64, row as f64)) < 0.0 {
            n.map(|v| -v)
        } else {
            n
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angular_error;
    use relief_geom::{norm3, Grid, Intrinsics, Mask};

    fn projections() -> [Projection; 2] {
        [
            Projection::Orthographic { pixel_size: 0.5 },
            Projection::Perspective(Intrinsics::new(40.0, 44.0, 9.5, 7.0).unwrap()),
        ]
    }

    /// Depth of the plane z = a + b x + c y at pixel (col, row).
    fn plane_depth(p: &Projection, col: f64, row: f64, (a, b, c): (f64, f64, f64)) -> f64 {
        match p {
            Projection::Orthographic { pixel_size: s } => a + b * col * s + c * row * s,
            Projection::Perspective(k) => {
                let r = k.ray(col, row);
                a / (1.0 - b * r[0] - c * r[1])
            }
        }
    }

    #[test]
    fn exact_on_a_plane_with_holes() {
        let abc = (3.0, 0.3, -0.2);
        let expected = normalize3([0.3, -0.2, -1.0]);
        for p in projections() {
            let mut depth = Grid::from_fn(20, 15, |c, r| plane_depth(&p, c as f64, r as f64, abc));
            // Holes make one-sided differences.
            depth.set(5, 5, f64::NAN);
            depth.set(6, 5, f64::NAN);
            depth.set(0, 3, f64::NAN);
            let n = surface_normals(&depth, &p);
            let mut defined = 0;
            for row in 0..15 {
                for col in 0..20 {
                    let v = n.at(col, row);
                    if depth.at(col, row).is_nan() {
                        assert!(v[0].is_nan());
                        continue;
                    }
                    defined += 1;
                    assert!(norm3(sub3(v, expected)) < 1e-9, "{p:?} {col} {row} {v:?}");
                }
            }
            assert_eq!(defined, 300 - 3);
        }
    }

    #[test]
    fn isolated_pixels_have_no_normal() {
        // A single column: no horizontal tangent.
        let d = Grid::from_fn(3, 3, |c, _| if c == 1 { 2.0 } else { f64::NAN });
        let n = surface_normals(&d, &Projection::default());
        assert!(n.as_slice().iter().all(|v| v[0].is_nan()));
    }

    #[test]
    fn close_on_a_sphere() {
        // Orthographic hemisphere of radius 30 pixels centred in a 64 x 64 image.
        let (c, r) = (31.5, 30.0);
        let depth = Grid::from_fn(64, 64, |col, row| {
            let q = r * r - (col as f64 - c).powi(2) - (row as f64 - c).powi(2);
            if q > (0.3 * r).powi(2) {
                100.0 - q.sqrt()
            } else {
                f64::NAN
            }
        });
        let truth = Grid::from_fn(64, 64, |col, row| {
            let z = depth.at(col, row);
            normalize3([col as f64 - c, row as f64 - c, z - 100.0])
        });
        let p = Projection::default();
        let est = surface_normals(&depth, &p);
        let mask = depth.map(|d| d.is_finite());
        let s = angular_error(&est, &truth, &mask).unwrap();
        assert!(s.mean_deg < 0.5 && s.median_deg < 0.2, "{s:?}");
        let inner = Mask::from_fn(64, 64, |col, row| {
            (col as f64 - c).hypot(row as f64 - c) < 0.7 * r
        });
        let s = angular_error(&est, &truth, &inner).unwrap();
        assert!(s.rmse_deg < 0.1, "{s:?}");
    }
}
