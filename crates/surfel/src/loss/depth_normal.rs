//! The 2DGS "normal from depth": the normal of the surface seen in a depth
//! map, from central differences of the unprojected points, and its exact
//! backward pass.
//!
//! Depth is the camera-frame `z` in scene units (OpenCV frame: x right, y
//! down, z forward). Every pixel is unprojected to
//! `P(x, y) = d(x, y) · ((x − cx)/fx, (y − cy)/fy, 1)`; then
//!
//! ```text
//! dx = P(x+1, y) − P(x−1, y),   dy = P(x, y+1) − P(x, y−1),
//! c  = dy × dx,                 N  = c / |c|.
//! ```
//!
//! `N` is unitless and points toward the camera (`N·P < 0`; `N = (0, 0, −1)`
//! for a fronto-parallel plane). Only the four neighbours' depths enter; the
//! centre's own depth does not. Source: 2DGS paper Sec. 4 (normal
//! consistency) and `../shared/reference/2dgs.md` §1.5; 2DGS takes the
//! differences of world points, which only rotates `N` with the camera.

use rayon::prelude::*;

use crate::{Pinhole, Real};

/// A cross product `|c| ≤ DEGENERATE_CROSS · max(1, d_max²)` is treated as
/// degenerate (normal 0, no gradient). `|c|` scales as `4 d²/(fx fy)` on a
/// fronto-parallel plane (≈4e-6 d² at fx = fy = 1000 px), so this only
/// catches collapsed stencils, where `c/|c|` and its gradient `1/|c|` would
/// blow up; it stays well above the f32 underflow of `|c|²`.
const DEGENERATE_CROSS: Real = 1e-18;

/// The ray `((x − cx)/fx, (y − cy)/fy, 1)` of pixel `(x, y)`: `P = d · ray`.
#[inline]
fn ray(x: usize, y: usize, k: &Pinhole) -> [Real; 3] {
    [(x as Real - k.cx) / k.fx, (y as Real - k.cy) / k.fy, 1.0]
}

#[inline]
fn cross(a: [Real; 3], b: [Real; 3]) -> [Real; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The central-difference stencil of one pixel.
struct Stencil {
    dx: [Real; 3],
    dy: [Real; 3],
    /// `dy × dx / |dy × dx|`.
    normal: [Real; 3],
    /// `|dy × dx|`.
    norm: Real,
}

/// The stencil of pixel `(x, y)`, or `None` at the border, where a neighbour's
/// depth is not finite or `≤ 0`, or where the cross product is degenerate.
#[inline]
fn stencil(
    depth: &[Real],
    width: usize,
    height: usize,
    k: &Pinhole,
    x: usize,
    y: usize,
) -> Option<Stencil> {
    if x == 0 || y == 0 || x + 1 >= width || y + 1 >= height {
        return None;
    }
    let (l, r) = (depth[y * width + x - 1], depth[y * width + x + 1]);
    let (u, d) = (depth[(y - 1) * width + x], depth[(y + 1) * width + x]);
    for v in [l, r, u, d] {
        if !(v.is_finite() && v > 0.0) {
            return None;
        }
    }
    let point = |d: Real, x: usize, y: usize| ray(x, y, k).map(|c| d * c);
    let (pl, pr) = (point(l, x - 1, y), point(r, x + 1, y));
    let (pu, pd) = (point(u, x, y - 1), point(d, x, y + 1));
    let dx = [pr[0] - pl[0], pr[1] - pl[1], pr[2] - pl[2]];
    let dy = [pd[0] - pu[0], pd[1] - pu[1], pd[2] - pu[2]];
    let c = cross(dy, dx);
    let norm = dot(c, c).sqrt();
    let d_max = l.max(r).max(u).max(d);
    // The depths are finite and positive here, so `norm` is not NaN.
    if norm <= DEGENERATE_CROSS * d_max.max(1.0) * d_max.max(1.0) {
        return None;
    }
    Some(Stencil {
        dx,
        dy,
        normal: c.map(|v| v / norm),
        norm,
    })
}

/// The unit normal of the surface in `depth` (`width * height`, row-major,
/// camera-frame z) seen through `k`, written into `out`; see the
/// [module docs](self). `out` is `[0, 0, 0]` at border pixels, where any of
/// the four neighbours' depth is not finite or `≤ 0`, and where the cross
/// product is degenerate (`|c| ≤ 1e-18 · max(1, d_max²)`, `d_max` the largest
/// neighbour depth).
///
/// # Panics
///
/// If `depth` or `out` does not hold `width * height` pixels.
pub fn depth_to_normal(
    depth: &[Real],
    width: usize,
    height: usize,
    k: &Pinhole,
    out: &mut [[Real; 3]],
) {
    assert_eq!(
        depth.len(),
        width * height,
        "depth must hold width * height pixels"
    );
    assert_eq!(
        out.len(),
        width * height,
        "out must hold width * height pixels"
    );
    if width == 0 {
        return;
    }
    out.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            *o = stencil(depth, width, height, k, x, y).map_or([0.0; 3], |s| s.normal);
        }
    });
}

/// The backward pass of [`depth_to_normal`]: **adds** `∂L/∂depth` to
/// `grad_depth` given `grad_normal = ∂L/∂out`. Pixels whose output is 0 (see
/// [`depth_to_normal`]) pass no gradient.
///
/// With `N = c/|c|`, `∂L/∂c = (g − N (N·g))/|c|`; through `c = dy × dx`,
/// `∂L/∂dy = dx × ∂L/∂c` and `∂L/∂dx = ∂L/∂c × dy`; each difference passes
/// `±ray · ∂L/∂d…` to the depths of its two end pixels. The scatter is done as
/// a gather per pixel, parallel over rows and independent of the thread count.
///
/// # Panics
///
/// If `depth`, `grad_normal` or `grad_depth` does not hold `width * height`
/// pixels.
pub fn depth_to_normal_backward(
    depth: &[Real],
    width: usize,
    height: usize,
    k: &Pinhole,
    grad_normal: &[[Real; 3]],
    grad_depth: &mut [Real],
) {
    let n = width * height;
    assert_eq!(depth.len(), n, "depth must hold width * height pixels");
    assert_eq!(
        grad_normal.len(),
        n,
        "grad_normal must hold width * height pixels"
    );
    assert_eq!(
        grad_depth.len(),
        n,
        "grad_depth must hold width * height pixels"
    );
    if width == 0 {
        return;
    }
    // ∂L/∂dx and ∂L/∂dy of every centre pixel (0 where the output is 0).
    let mut grad_diff = vec![[[0.0; 3]; 2]; n];
    grad_diff
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, gd) in row.iter_mut().enumerate() {
                let Some(s) = stencil(depth, width, height, k, x, y) else {
                    continue;
                };
                let g = grad_normal[y * width + x];
                let ng = dot(s.normal, g);
                let gc = [
                    (g[0] - s.normal[0] * ng) / s.norm,
                    (g[1] - s.normal[1] * ng) / s.norm,
                    (g[2] - s.normal[2] * ng) / s.norm,
                ];
                *gd = [cross(gc, s.dy), cross(s.dx, gc)];
            }
        });
    // Pixel (x, y) is the + end of dx at (x−1, y) and the − end at (x+1, y);
    // likewise for dy at (x, y−1) and (x, y+1).
    let grad_diff = &grad_diff;
    grad_depth
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, gdep) in row.iter_mut().enumerate() {
                let mut v = [0.0; 3];
                let mut add = |w: [Real; 3], sign: Real| {
                    for c in 0..3 {
                        v[c] += sign * w[c];
                    }
                };
                if x >= 1 {
                    add(grad_diff[y * width + x - 1][0], 1.0);
                }
                if x + 1 < width {
                    add(grad_diff[y * width + x + 1][0], -1.0);
                }
                if y >= 1 {
                    add(grad_diff[(y - 1) * width + x][1], 1.0);
                }
                if y + 1 < height {
                    add(grad_diff[(y + 1) * width + x][1], -1.0);
                }
                *gdep += dot(v, ray(x, y, k));
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::test_rng::TestRng;
    use crate::loss::wide;

    fn camera(width: usize, height: usize, f: Real) -> Pinhole {
        Pinhole {
            fx: f,
            fy: 1.1 * f,
            cx: 0.5 * (width as Real - 1.0) + 0.3,
            cy: 0.5 * (height as Real - 1.0) - 0.2,
        }
    }

    fn normalize(v: [Real; 3]) -> [Real; 3] {
        let n = dot(v, v).sqrt();
        v.map(|c| c / n)
    }

    fn is_interior(x: usize, y: usize, w: usize, h: usize) -> bool {
        x >= 1 && y >= 1 && x + 1 < w && y + 1 < h
    }

    #[test]
    fn fronto_parallel_plane_faces_the_camera() {
        let (w, h) = (8, 6);
        let k = camera(w, h, 10.0);
        let depth = vec![2.5; w * h];
        let mut out = vec![[9.0; 3]; w * h];
        depth_to_normal(&depth, w, h, &k, &mut out);
        for y in 0..h {
            for x in 0..w {
                let n = out[y * w + x];
                if is_interior(x, y, w, h) {
                    assert!(n[2] < 0.0);
                    assert!((n[2] + 1.0).abs() < 1e-6 && n[0].abs() < 1e-6 && n[1].abs() < 1e-6);
                } else {
                    assert_eq!(n, [0.0; 3]);
                }
            }
        }
    }

    #[test]
    fn tilted_plane_gives_the_plane_normal() {
        // The plane n·X = c_m seen in perspective: d = c_m / (n·ray). The points
        // of every stencil lie on the plane, so dx, dy are in it and the
        // result is exactly −n (toward the camera) up to rounding.
        let (w, h) = (40, 30);
        let k = camera(w, h, 35.0);
        let n = normalize([0.3, -0.2, 1.0]);
        let c_m: Real = 2.0;
        let depth: Vec<Real> = (0..w * h)
            .map(|i| c_m / dot(n, ray(i % w, i / w, &k)))
            .collect();
        let mut out = vec![[0.0; 3]; w * h];
        depth_to_normal(&depth, w, h, &k, &mut out);
        let tol: Real = if cfg!(feature = "f64") { 1e-10 } else { 1e-4 };
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let o = out[y * w + x];
                for c in 0..3 {
                    assert!((o[c] + n[c]).abs() < tol, "({x},{y}): {o:?} vs {n:?}");
                }
            }
        }
    }

    #[test]
    fn sphere_normals_within_a_small_angle() {
        // Sphere of radius R about C, background at +∞ (no neighbour there).
        let (w, h) = (64, 48);
        let k = camera(w, h, 60.0);
        let centre: [f64; 3] = [0.1, -0.05, 3.0];
        let radius = 1.0f64;
        let depth: Vec<Real> = (0..w * h)
            .map(|i| {
                let r = ray(i % w, i / w, &k).map(wide);
                let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                let rc = r[0] * centre[0] + r[1] * centre[1] + r[2] * centre[2];
                let cc = centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2];
                let disc = rc * rc - rr * (cc - radius * radius);
                if disc < 0.0 {
                    Real::INFINITY
                } else {
                    ((rc - disc.sqrt()) / rr) as Real
                }
            })
            .collect();
        let mut out = vec![[0.0; 3]; w * h];
        depth_to_normal(&depth, w, h, &k, &mut out);
        let mut checked = 0;
        let mut worst = 0.0f64;
        for y in 0..h {
            for x in 0..w {
                let o = out[y * w + x];
                let i = y * w + x;
                let hits = is_interior(x, y, w, h)
                    && [i - 1, i + 1, i - w, i + w]
                        .iter()
                        .all(|&j| depth[j].is_finite());
                if !hits {
                    assert_eq!(o, [0.0; 3], "({x},{y})");
                    continue;
                }
                let p = ray(x, y, &k).map(|c| wide(depth[i]) * wide(c));
                // The centre itself may miss at the limb; then skip the angle.
                if !depth[i].is_finite() {
                    continue;
                }
                let truth = [
                    (p[0] - centre[0]) / radius,
                    (p[1] - centre[1]) / radius,
                    (p[2] - centre[2]) / radius,
                ];
                let o64 = o.map(wide);
                let cos = o64[0] * truth[0] + o64[1] * truth[1] + o64[2] * truth[2];
                // Faces the camera everywhere it is defined.
                assert!(o64[0] * p[0] + o64[1] * p[1] + o64[2] * p[2] < 0.0);
                // Away from the limb the central differences are O(h²) accurate.
                // Measured worst angles (f32) by band of −n_z:
                // [0.5, 0.6) 5.7°, [0.6, 0.7) 2.9°, [0.7, 0.8) 0.62°,
                // [0.8, 0.9) 0.19°, [0.9, 1] 0.074°: near the limb (≈ 21 px
                // radius here) the depth is ∝ √(distance to the limb).
                if truth[2] < -0.8 {
                    let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
                    worst = worst.max(angle);
                    checked += 1;
                }
            }
        }
        assert!(checked > 500, "{checked}");
        assert!(worst < 0.25, "worst angle {worst} deg");
    }

    #[test]
    fn invalid_neighbours_give_zero() {
        let (w, h) = (5, 5);
        let k = camera(w, h, 5.0);
        let mut depth = vec![1.0; w * h];
        depth[2 * w + 1] = Real::NAN; // (1, 2): left of (2, 2), below (1, 1), above (1, 3)
        depth[w + 3] = -1.0; // (3, 1): above (3, 2), right of (2, 1)
        depth[2 * w + 2] = Real::INFINITY; // (2, 2): the centre of its own stencil
        let mut out = vec![[0.0; 3]; w * h];
        depth_to_normal(&depth, w, h, &k, &mut out);
        for (x, y) in [(2, 2), (1, 1), (1, 3), (3, 2), (2, 1)] {
            assert_eq!(out[y * w + x], [0.0; 3], "({x},{y})");
        }
        // (3, 3): neighbours (2,3), (4,3), (3,2), (3,4) are all fine.
        assert!(out[3 * w + 3][2] < -0.99);
        let mut g = vec![0.0; w * h];
        depth_to_normal_backward(&depth, w, h, &k, &vec![[1.0; 3]; w * h], &mut g);
        assert!(g.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn backward_matches_central_differences() {
        let (w, h) = (9, 7);
        let k = camera(w, h, 8.0);
        let mut rng = TestRng::new(99);
        let depth: Vec<Real> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as Real, (i / w) as Real);
                2.0 + 0.3 * (0.7 * x + 0.2).sin() * (0.5 * y).cos()
                    + 0.2 * (0.3 * x * y / 4.0).sin()
                    + rng.uniform(-0.02, 0.02)
            })
            .collect();
        let upstream: Vec<[Real; 3]> = (0..w * h)
            .map(|_| {
                [
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                ]
            })
            .collect();
        let loss = |d: &[Real]| -> f64 {
            let mut out = vec![[0.0; 3]; w * h];
            depth_to_normal(d, w, h, &k, &mut out);
            out.iter()
                .zip(&upstream)
                .map(|(o, g)| wide(dot(*o, *g)))
                .sum()
        };
        let mut grad = vec![0.5; w * h];
        depth_to_normal_backward(&depth, w, h, &k, &upstream, &mut grad);
        // f32: h = 1e-2 on depths ~2. The loss changes only at the ≤ 4
        // pixels whose stencil holds that depth, each normal rounded to
        // ~1e-7, so the FD rounding is ~2e-5. The normal depends on the depth
        // differences across a stencil (Δd ~ 0.1 here), so the truncation is
        // ~(h/Δd)²/6 of the O(1) gradient, ~2e-4 absolute (measured worst
        // 1.7e-4, at an entry of 5e-3). Hence relative 1e-2 plus absolute
        // 5e-4. f64: h = 1e-5, truncation ~1e-9 relative (measured worst
        // 4e-8 relative, 2e-10 absolute): relative 1e-6 plus absolute 1e-9.
        let (step, rel_tol, abs_tol): (Real, f64, f64) = if cfg!(feature = "f64") {
            (1e-5, 1e-6, 1e-9)
        } else {
            (1e-2, 1e-2, 5e-4)
        };
        let mut nonzero = 0;
        for i in 0..w * h {
            let mut dp = depth.clone();
            dp[i] += step;
            let mut dm = depth.clone();
            dm[i] -= step;
            let fd = (loss(&dp) - loss(&dm)) / (2.0 * wide(step));
            let an = wide(grad[i] - 0.5);
            assert!(
                (fd - an).abs() <= abs_tol + rel_tol * an.abs(),
                "pixel {i}: fd {fd} analytic {an}"
            );
            if an.abs() > 1e-3 {
                nonzero += 1;
            }
        }
        // The four corners are nobody's neighbour; most others are.
        assert_eq!(grad[0], 0.5);
        assert!(nonzero > 40, "{nonzero}");
    }
}
