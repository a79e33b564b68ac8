//! The normals a surface is scored by: [`normals_from_depth`] with the
//! slant test off, so that every pixel with a finite neighbour on each axis
//! gets one (relief-metrics' callers score a depth map's normals with it).

use relief_geom::{DepthMap, NormalMap, Projection};

use crate::from_depth::{normals_from_depth, DepthNormalsParams, DEFAULT_MAX_TURN_DEG};

/// The rule of [`surface_normals`]: no chord is dropped for its slant (a
/// pixel gets a normal wherever each axis has a finite neighbour, so scores
/// cover the same pixels whatever the surface), and the central difference
/// gives way to a one-sided one where the two chords turn by more than
/// [`DEFAULT_MAX_TURN_DEG`].
const SCORE_PARAMS: DepthNormalsParams = DepthNormalsParams {
    max_slant_deg: 90.0,
    max_turn_deg: DEFAULT_MAX_TURN_DEG,
};

/// Normals of `depth` seen through `projection`, facing the camera.
///
/// With `P(col, row) = projection.unproject(col, row, depth)` at pixels of
/// finite depth, the tangent along each image axis is the central difference
/// `(P(+1) - P(-1)) / 2` where both neighbours are finite and the two
/// one-sided chords `P(+1) - P` and `P - P(-1)` turn by at most
/// [`DEFAULT_MAX_TURN_DEG`] (a smooth surface); where they turn more (a depth
/// jump or a crease between them) it is the chord nearer perpendicular to the
/// line of sight, so no difference spans a jump. Where only one neighbour is
/// finite it is that one-sided difference, and where neither is, undefined.
/// The normal is the normalised `t_row x t_col`, flipped if it faces away
/// from the camera (`n · toward_camera < 0`). Pixels without finite depth or
/// without a tangent in either direction get NaN, and so does every pixel
/// for a projection with a zero or non-finite pixel size or focal length.
///
/// On a plane the result is exact up to rounding (every difference is a chord
/// of the plane).
pub fn surface_normals(depth: &DepthMap, projection: &Projection) -> NormalMap {
    // The only errors: an empty map (returned as it is) and a degenerate
    // projection (nothing can be measured through it).
    normals_from_depth(depth, projection, &SCORE_PARAMS)
        .unwrap_or_else(|_| NormalMap::filled(depth.width(), depth.height(), [f64::NAN; 3]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use relief_geom::{dot3, norm3, normalize3, sub3, Grid, Intrinsics, Mask};

    /// The angles (degrees) between `a` and `b` over `mask`, sorted; every
    /// masked pixel of `a` must be finite.
    fn angles_deg(a: &NormalMap, b: &NormalMap, mask: &Mask) -> Vec<f64> {
        let mut v: Vec<f64> = (0..a.len())
            .filter(|&i| mask.as_slice()[i])
            .map(|i| {
                let (x, y) = (a.as_slice()[i], b.as_slice()[i]);
                assert!(x[0].is_finite(), "pixel {i} has no normal");
                dot3(normalize3(x), normalize3(y))
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees()
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v
    }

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
    fn both_sides_of_a_jump_keep_their_plane() {
        // Two planes, the right one 4 pixel spacings farther along the split:
        // central differences next to it would give a wall (about 70° off).
        let (left, right) = ((3.0, 0.3, -0.2), (6.0, -0.1, -0.2));
        for p in projections() {
            let s = match p {
                Projection::Orthographic { pixel_size } => pixel_size,
                Projection::Perspective(k) => 3.0 / k.fx,
            };
            let right = (left.0 + 0.4 * 9.5 * s + 4.0 * s, right.1, right.2);
            let depth = Grid::from_fn(20, 15, |c, r| {
                plane_depth(&p, c as f64, r as f64, if c < 10 { left } else { right })
            });
            let n = surface_normals(&depth, &p);
            for row in 0..15 {
                for col in 0..20 {
                    let (_, b, c) = if col < 10 { left } else { right };
                    let expected = normalize3([b, c, -1.0]);
                    let v = n.at(col, row);
                    assert!(norm3(sub3(v, expected)) < 1e-9, "{p:?} {col} {row} {v:?}");
                }
            }
        }
        // A pixel whose only neighbour is across a jump still gets a normal
        // (the wall's): scores cover every pixel with a neighbour per axis.
        let d = Grid::from_fn(4, 3, |c, _| if c == 0 { 2.0 } else { 60.0 });
        let n = surface_normals(&d, &Projection::default());
        assert!(n.as_slice().iter().all(|v| v[0].is_finite()));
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
        let a = angles_deg(&est, &truth, &mask);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let median = a[a.len() / 2];
        assert!(mean < 0.5 && median < 0.2, "mean {mean} median {median}");
        let inner = Mask::from_fn(64, 64, |col, row| {
            (col as f64 - c).hypot(row as f64 - c) < 0.7 * r
        });
        let a = angles_deg(&est, &truth, &inner);
        let rmse = (a.iter().map(|v| v * v).sum::<f64>() / a.len() as f64).sqrt();
        assert!(rmse < 0.1, "rmse {rmse}");
    }
}
