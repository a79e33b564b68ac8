//! Rendering a surface to normal, depth, mask and piece maps.

use crate::surface::Surface;
use relief_geom::{DepthMap, Grid, Mask, NormalMap, Projection};

/// The maps of a rendered surface; all of one size.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// Unit camera-frame normals facing the camera; NaN outside the mask.
    pub normals: NormalMap,
    /// Depth along the optical axis; NaN outside the mask.
    pub depth: DepthMap,
    /// Pixels where the surface is defined (see [`render`]).
    pub mask: Mask,
    /// Smooth piece of each pixel inside the mask (0, or 1 right of a step's
    /// jump); `None` outside.
    pub pieces: Grid<Option<u32>>,
}

impl Rendered {
    /// The same maps restricted to `mask` as well: pixels outside it become
    /// NaN / `None` / `false`.
    ///
    /// # Panics
    /// If `mask` is not of the rendered size.
    pub fn masked(mut self, mask: &Mask) -> Self {
        assert_eq!(
            mask.size(),
            self.mask.size(),
            "mask size differs from the rendered size"
        );
        for (i, &inside) in mask.as_slice().iter().enumerate() {
            if !inside {
                self.normals.as_mut_slice()[i] = [f64::NAN; 3];
                self.depth.as_mut_slice()[i] = f64::NAN;
                self.mask.as_mut_slice()[i] = false;
                self.pieces.as_mut_slice()[i] = None;
            }
        }
        self
    }
}

/// Renders `surface` into a `width x height` image seen through `projection`.
///
/// Depth and normals are the closed forms of [`PreparedSurface::sample`] at
/// every pixel centre. The mask holds the
/// pixels where the surface is defined and faces the camera with a cosine of
/// at least [`MIN_FACING_COSINE`](crate::MIN_FACING_COSINE) (the sphere's
/// `min_facing_cosine`): for the sphere, its silhouette less a grazing
/// margin; for the plane, bumps and step with their default parameters, the
/// full image. Use [`Rendered::masked`] for other domains.
///
/// [`PreparedSurface::sample`]: crate::PreparedSurface::sample
pub fn render(surface: &Surface, width: usize, height: usize, projection: &Projection) -> Rendered {
    let prepared = surface.prepare(width, height, projection);
    let samples = Grid::from_fn(width, height, |col, row| {
        prepared.sample(col as f64, row as f64)
    });
    Rendered {
        normals: samples.map(|s| s.map_or([f64::NAN; 3], |s| s.normal)),
        depth: samples.map(|s| s.map_or(f64::NAN, |s| s.depth)),
        mask: samples.map(|s| s.is_some()),
        pieces: samples.map(|s| s.map(|s| s.piece)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        default_orthographic, default_perspective, PreparedSurface, Scene, MIN_FACING_COSINE,
    };
    use relief_geom::{cross3, dot3, norm3, normalize3, sub3, Intrinsics};

    fn projections(w: usize, h: usize) -> Vec<Projection> {
        vec![
            default_orthographic(),
            Projection::Orthographic { pixel_size: 0.01 },
            default_perspective(w, h),
            // Off-centre principal point and unequal focal lengths.
            Projection::Perspective(Intrinsics::new(70.0, 64.0, 20.0, 25.0).unwrap()),
        ]
    }

    /// The normal from central differences of `P = unproject(col, row, depth)`
    /// with step `h` in pixels.
    fn numeric_normal(s: &PreparedSurface, col: f64, row: f64, h: f64) -> [f64; 3] {
        let proj = &s.scene().projection;
        let p = |c: f64, r: f64| proj.unproject(c, r, s.sample(c, r).unwrap().depth);
        let t_col = sub3(p(col + h, row), p(col - h, row));
        let t_row = sub3(p(col, row + h), p(col, row - h));
        normalize3(cross3(t_row, t_col))
    }

    #[test]
    fn normals_are_unit_and_face_the_camera() {
        for (w, h) in [(64, 64), (48, 40)] {
            for proj in projections(w, h) {
                for surface in Surface::defaults() {
                    let r = render(&surface, w, h, &proj);
                    assert!(r.mask.count() > w * h / 3, "{} {proj:?}", surface.name());
                    if !matches!(surface, Surface::SphereCap(_)) {
                        assert_eq!(r.mask.count(), w * h, "{} {proj:?}", surface.name());
                    }
                    for row in 0..h {
                        for col in 0..w {
                            let n = r.normals.at(col, row);
                            if !r.mask.at(col, row) {
                                assert!(
                                    n.iter().all(|v| v.is_nan()) && r.depth.at(col, row).is_nan()
                                );
                                assert_eq!(r.pieces.at(col, row), None);
                                continue;
                            }
                            assert!((norm3(n) - 1.0).abs() < 1e-12);
                            let facing = dot3(n, proj.toward_camera(col as f64, row as f64));
                            assert!(facing >= MIN_FACING_COSINE - 1e-12, "{facing}");
                            assert!(n[2] < 0.0);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn plane_normal_matches_numeric_derivative_and_closed_form() {
        for proj in projections(32, 24) {
            let surface = Surface::plane_default();
            let Surface::TiltedPlane(p) = &surface else {
                unreachable!()
            };
            let expected = normalize3([p.slope_x, p.slope_y, -1.0]);
            let s = surface.prepare(32, 24, &proj);
            for (col, row) in [(0.0, 0.0), (31.0, 23.0), (10.0, 17.0)] {
                let n = s.sample(col, row).unwrap().normal;
                let num = numeric_normal(&s, col, row, 1e-3);
                assert!(norm3(sub3(n, num)) < 1e-6, "{proj:?} {n:?} {num:?}");
                assert!(norm3(sub3(n, expected)) < 1e-12, "{proj:?}");
                // The point lies on z = a + b x + c y through the centre point.
                let q = proj.unproject(col, row, s.sample(col, row).unwrap().depth);
                let sc = s.scene();
                let c = proj.unproject(sc.centre_col, sc.centre_row, sc.reference_depth);
                let z = c[2] + p.slope_x * (q[0] - c[0]) + p.slope_y * (q[1] - c[1]);
                assert!((q[2] - z).abs() < 1e-9 * z.abs().max(1.0));
            }
        }
    }

    #[test]
    fn sphere_points_lie_on_the_sphere() {
        for (w, h) in [(64, 64), (50, 30)] {
            for proj in projections(w, h) {
                let s = Surface::sphere_default().prepare(w, h, &proj);
                let (c, radius) = s.sphere().unwrap();
                let r = render(&Surface::sphere_default(), w, h, &proj);
                let mut min_facing = f64::INFINITY;
                for row in 0..h {
                    for col in 0..w {
                        if !r.mask.at(col, row) {
                            continue;
                        }
                        let p = proj.unproject(col as f64, row as f64, r.depth.at(col, row));
                        let d = sub3(p, c);
                        assert!((norm3(d) - radius).abs() < 1e-9 * radius.max(1.0));
                        let n = r.normals.at(col, row);
                        assert!(
                            norm3(sub3(n, [d[0] / radius, d[1] / radius, d[2] / radius])) < 1e-12
                        );
                        let num = numeric_normal(&s, col as f64, row as f64, 1e-4);
                        assert!(norm3(sub3(n, num)) < 1e-5, "{proj:?} {col} {row}");
                        min_facing =
                            min_facing.min(s.sample(col as f64, row as f64).unwrap().facing);
                    }
                }
                // The margin is the grazing cutoff and no more.
                assert!((0.1..0.35).contains(&min_facing), "{min_facing} {proj:?}");
            }
        }
    }

    #[test]
    fn bumps_and_step_normals_match_numeric_derivatives() {
        for proj in projections(40, 32) {
            for surface in [Surface::bumps_default(), Surface::step_default()] {
                let s = surface.prepare(40, 32, &proj);
                for row in (1..31).step_by(3) {
                    for col in (1..39).step_by(3) {
                        if matches!(surface, Surface::Step(_)) && (19..=20).contains(&col) {
                            continue;
                        }
                        let n = s.sample(col as f64, row as f64).unwrap().normal;
                        let num = numeric_normal(&s, col as f64, row as f64, 1e-4);
                        assert!(norm3(sub3(n, num)) < 1e-6, "{} {proj:?}", surface.name());
                    }
                }
            }
        }
    }

    #[test]
    fn step_has_two_pieces_and_a_jump() {
        for proj in projections(40, 32) {
            let surface = Surface::step_default();
            let Surface::Step(p) = &surface else {
                unreachable!()
            };
            let r = render(&surface, 40, 32, &proj);
            assert_eq!(p.column(40), 20);
            for row in 0..32 {
                for col in 0..40 {
                    assert_eq!(r.pieces.at(col, row), Some(u32::from(col >= 20)));
                }
                let (l, m, rr) = (
                    r.depth.at(18, row),
                    r.depth.at(19, row),
                    r.depth.at(20, row),
                );
                let scene = Scene::new(40, 32, &proj);
                let (xi, eta) = scene.normalised(20.0, row as f64);
                let (line_xi, _) = scene.normalised(19.5, row as f64);
                let jump = p.height + p.tilt_change[0] * (xi - line_xi) + p.tilt_change[1] * eta;
                // The jump dominates the smooth change of one pixel.
                let smooth = (m - l).abs();
                assert!(((rr - m) - jump * scene.unit).abs() < 3.0 * smooth + 1e-12);
            }
            let (_, n) = r.mask.components();
            assert_eq!(n, 1);
        }
    }

    #[test]
    fn default_scales() {
        // Orthographic, pixel size 1: slopes at most 1.5; depth variation
        // comparable to the image size.
        let o = default_orthographic();
        for surface in Surface::defaults() {
            let r = render(&surface, 64, 64, &o);
            let min_facing = r
                .normals
                .as_slice()
                .iter()
                .filter(|n| n[0].is_finite())
                .map(|n| -n[2])
                .fold(f64::INFINITY, f64::min);
            if !matches!(surface, Surface::SphereCap(_)) {
                assert!(
                    min_facing > 1.0 / (1.0f64 + 1.5 * 1.5).sqrt(),
                    "{}",
                    surface.name()
                );
            }
            let (lo, hi) = range(&r.depth);
            assert!(
                hi - lo > 5.0 && hi - lo < 128.0 && lo > 0.0,
                "{} {lo} {hi}",
                surface.name()
            );
        }
        let p = default_perspective(64, 64);
        for surface in Surface::defaults() {
            let (lo, hi) = range(&render(&surface, 64, 64, &p).depth);
            assert!(lo > 2.0 && hi < 4.0, "{} {lo} {hi}", surface.name());
        }
    }

    fn range(d: &DepthMap) -> (f64, f64) {
        d.as_slice()
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            })
    }

    #[test]
    fn masked_restricts() {
        let r = render(&Surface::plane_default(), 4, 3, &default_orthographic());
        let m = Mask::from_fn(4, 3, |c, _| c != 1);
        let r = r.masked(&m);
        assert_eq!(r.mask, m);
        assert!(r.depth.at(1, 2).is_nan() && r.pieces.at(1, 0).is_none());
        assert!(r.depth.at(0, 0).is_finite());
    }
}
