//! Forward closed forms: one surfel's alpha profile, the homography against
//! a direct ray-plane intersection, and a plane tiled by surfels rendering
//! the plane's exact depth and normal.

mod common;

use common::*;
use relief_surfel::raster::hit;
use relief_surfel::scene::{logit, quat_to_mat, SH_COEFFS};
use relief_surfel::{CpuRasteriser, Pinhole, Rasteriser, Real, SurfelScene, View};

fn tol() -> Real {
    if F64 {
        1e-9
    } else {
        2e-5
    }
}

fn exact_view(w: usize, h: usize) -> View {
    View {
        intrinsics: Pinhole {
            fx: 40.0,
            fy: 40.0,
            cx: 20.0,
            cy: 15.0,
        },
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
        width: w,
        height: h,
    }
}

#[test]
fn one_facing_surfel_has_alpha_o_at_its_centre_and_o_e_half_at_one_sigma() {
    // Centre on pixel (20, 15) at depth 2; s_u = s_v = 0.2 is 4 px at f = 40.
    let o = 0.6;
    let mut scene = SurfelScene::default();
    scene.push(
        [0.0, 0.0, 2.0],
        [0.2f64.ln() as Real; 2],
        [1.0, 0.0, 0.0, 0.0],
        logit(o),
        [[0.0; 3]; SH_COEFFS],
    );
    let view = exact_view(41, 31);
    let mut r = CpuRasteriser::new();
    let f = r.forward(&scene, &view, 0, [0.0; 3]).clone();
    let at = |x: usize, y: usize| f.alpha[y * 41 + x];
    assert!(
        (at(20, 15) - o).abs() < tol(),
        "centre alpha {}",
        at(20, 15)
    );
    let one_sigma = o * (-0.5 as Real).exp();
    for (x, y) in [(24, 15), (16, 15), (20, 19), (20, 11)] {
        assert!(
            (at(x, y) - one_sigma).abs() < tol(),
            "alpha at ({x}, {y}) = {}, want {one_sigma}",
            at(x, y)
        );
    }
    // Two sigma along the diagonal: u = v = 2^(1/2), u² + v² = 4... at (22, 17): u = v = 0.5.
    let want = o * (-0.25 as Real).exp();
    assert!(
        (at(22, 17) - want).abs() < tol(),
        "alpha at (22, 17) = {}, want {want}",
        at(22, 17)
    );
    // The depth, median and normal of a facing surfel.
    assert!((f.depth_median[15 * 41 + 20] - 2.0).abs() < tol());
    let n = f.normal[15 * 41 + 20];
    assert!(
        (n[2] + o).abs() < tol() && n[0].abs() < tol() && n[1].abs() < tol(),
        "normal {n:?}"
    );
    // Black background, grey colour 0.5 (zero SH): rgb = 0.5 alpha.
    assert!((f.rgb[15 * 41 + 20][1] - 0.5 * o).abs() < tol());
}

#[test]
fn the_homography_intersection_equals_a_direct_ray_plane_intersection() {
    let scene = small_scene(8, 3);
    let view = turned_view(40, 30, 35.0, 0.3, 0.0);
    let mut r = CpuRasteriser::new();
    r.forward(&scene, &view, 0, [0.0; 3]);
    let k = view.intrinsics;
    let mut checked = 0;
    for (i, s) in r.splats().iter().enumerate().filter(|(_, s)| s.visible) {
        let rot = quat_to_mat(scene.rotations[i]);
        let col = |c: usize| view.rotate([rot[0][c], rot[1][c], rot[2][c]]);
        let (tu, tv, tw) = (col(0), col(1), col(2));
        let [su, sv] = scene.log_scales[i].map(|l| l.exp());
        let pc = view.to_camera(scene.positions[i]);
        let dot = |a: [Real; 3], b: [Real; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        for y in (0..30).step_by(3) {
            for x in (0..40).step_by(3) {
                let Some(hv) = hit(s, x as Real, y as Real) else {
                    continue;
                };
                if !hv.disk {
                    continue;
                }
                let d = [(x as Real - k.cx) / k.fx, (y as Real - k.cy) / k.fy, 1.0];
                let lambda = dot(tw, pc) / dot(tw, d);
                let p = d.map(|v| v * lambda);
                let rel = [p[0] - pc[0], p[1] - pc[1], p[2] - pc[2]];
                let (u, v) = (dot(rel, tu) / su, dot(rel, tv) / sv);
                let e = (u - hv.u)
                    .abs()
                    .max((v - hv.v).abs())
                    .max((lambda - hv.z).abs() / lambda);
                assert!(e < 50.0 * tol(), "surfel {i} pixel ({x}, {y}): homography ({}, {}, z {}) direct ({u}, {v}, z {lambda})", hv.u, hv.v, hv.z);
                checked += 1;
            }
        }
    }
    assert!(checked > 50, "only {checked} pixels compared");
}

#[test]
fn a_plane_tiled_by_opaque_surfels_renders_its_exact_depth_and_normal() {
    // The plane n·X = c with n tilted 30° from the optical axis, tiled by
    // surfels in the plane on a 0.05 grid with scale 0.05 and opacity 0.99.
    let n = [0.5 as Real * 0.6, 0.5 * 0.8, -(0.75 as Real).sqrt()];
    let c: Real = -2.5; // n·X = c at X = (0, 0, 2.887)
    let q = quat_facing(n.map(|v| v as f64), 0.4);
    let rot = quat_to_mat(q);
    let (tu, tv) = (
        [rot[0][0], rot[1][0], rot[2][0]],
        [rot[0][1], rot[1][1], rot[2][1]],
    );
    let p0 = n.map(|v| v * c);
    let mut scene = SurfelScene::default();
    for i in -70..=70 {
        for j in -70..=70 {
            let (a, b) = (i as Real * 0.05, j as Real * 0.05);
            let p = [0, 1, 2].map(|k| p0[k] + a * tu[k] + b * tv[k]);
            scene.push(
                p,
                [(0.05 as Real).ln(); 2],
                q,
                logit(0.99),
                [[0.0; 3]; SH_COEFFS],
            );
        }
    }
    let view = exact_view(41, 31);
    let mut r = CpuRasteriser::new();
    let f = r.forward(&scene, &view, 0, [0.0; 3]);
    let k = view.intrinsics;
    for y in 0..31 {
        for x in 0..41 {
            let i = y * 41 + x;
            let d = [(x as Real - k.cx) / k.fx, (y as Real - k.cy) / k.fy, 1.0];
            let z = c / (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
            assert!(f.alpha[i] > 0.99, "alpha {} at ({x}, {y})", f.alpha[i]);
            assert!(
                (f.depth_median[i] - z).abs() < 20.0 * tol() * z,
                "median {} vs {z} at ({x}, {y})",
                f.depth_median[i]
            );
            let expected = f.depth_sum[i] / f.alpha[i];
            assert!(
                (expected - z).abs() < 20.0 * tol() * z,
                "expected depth {expected} vs {z}"
            );
            let m = f.normal[i];
            let len = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
            for a in 0..3 {
                assert!(
                    (m[a] / len - n[a]).abs() < 20.0 * tol(),
                    "normal {m:?} vs {n:?}"
                );
            }
            // A single surface has no depth distortion.
            assert!(
                f.distortion[i].abs() < 20.0 * tol(),
                "distortion {}",
                f.distortion[i]
            );
        }
    }
}

#[test]
fn the_row_form_of_the_intersection_equals_the_cross_product_within_the_row_span() {
    use relief_surfel::raster::{clip_span, hit_in_row, row_setup};
    let mut compared = 0;
    // Small views with small homography entries, and DTU-like ones (f = 900
    // px, surfels of 0.5-5 px) whose entries are in the hundreds: f32
    // cancellation in the span's quadratic once lost whole rows there.
    for seed in 1..60 {
        let mut scene = small_scene(if seed < 30 { 8 } else { 400 }, seed);
        let (view, w, h) = if seed < 30 {
            (turned_view(40, 30, 35.0, 0.3, 0.0), 40, 30)
        } else {
            for l in scene.log_scales.iter_mut().flatten() {
                *l -= 3.5;
            }
            (turned_view(384, 300, 900.0, 0.3, 0.0), 384, 300)
        };
        let mut r = CpuRasteriser::new();
        r.forward(&scene, &view, 0, [0.0; 3]);
        for s in r.splats().iter().filter(|s| s.visible) {
            let t = &s.t;
            for y in 0..h {
                let row = row_setup(s, y as Real);
                let (lo, hi) = clip_span(row.span, 0, w);
                for x in 0..w {
                    let Some(h) = hit_in_row(s, &row, x as Real) else {
                        continue;
                    };
                    assert!(
                        x >= lo && x < hi,
                        "({x}, {y}) hits (alpha {}) outside the row span {lo}..{hi}",
                        h.alpha
                    );
                    // The paper's form: q = (x T_w - T_u) × (y T_w - T_v).
                    let (xf, yf) = (x as f64, y as f64);
                    let hx: [f64; 3] = [0, 1, 2].map(|j| xf * t[2][j] as f64 - t[0][j] as f64);
                    let hy: [f64; 3] = [0, 1, 2].map(|j| yf * t[2][j] as f64 - t[1][j] as f64);
                    let q = [
                        hx[1] * hy[2] - hx[2] * hy[1],
                        hx[2] * hy[0] - hx[0] * hy[2],
                        hx[0] * hy[1] - hx[1] * hy[0],
                    ];
                    let (u, v) = (q[0] / q[2], q[1] / q[2]);
                    let e = (u - h.u as f64).abs().max((v - h.v as f64).abs())
                        / (1.0 + u.abs().max(v.abs()));
                    assert!(
                        e < 1e3 * tol() as f64,
                        "({x}, {y}): row form ({}, {}), cross product ({u}, {v})",
                        h.u,
                        h.v
                    );
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 1000, "{compared}");
}

/// Splats of a trained DTU scan 24 (view 0) whose row spans came out empty
/// when the span's quadratic was solved in f32 (b² - 4ac lost to
/// cancellation), though they cover the pixel with alpha up to 0.38.
#[test]
fn the_row_span_keeps_real_splats_whose_quadratic_cancels_in_f32() {
    use relief_surfel::raster::{clip_span, row_setup};
    use relief_surfel::Splat;
    // (T rows, projected centre, ρ_cut, the covered pixel)
    type Case = ([[f64; 3]; 3], [f64; 2], f64, [usize; 2]);
    let cases: [Case; 3] = [
        (
            [
                [-0.9680543, -2.0148287, 462.79263],
                [0.76469254, 4.431316, 158.11084],
                [-0.0013642269, 0.0048682396, 2.4891644],
            ],
            [185.9229, 63.519646],
            1.1813781,
            [187, 62],
        ),
        (
            [
                [-1.6291373, 3.6975331, 959.4946],
                [9.965914, 9.023157, 650.887],
                [-0.014286467, 0.008029086, 3.4634151],
            ],
            [277.03714, 187.93214],
            10.968463,
            [278, 193],
        ),
        (
            [
                [3.8720894, 0.5885705, 757.5663],
                [8.496307, 0.47926867, 257.14877],
                [-0.0047526625, 0.0010692758, 2.943462],
            ],
            [257.37256, 87.3627],
            7.5950894,
            [256, 85],
        ),
    ];
    for (t, centre, rho_cut, [x, y]) in cases {
        let s = Splat {
            t: t.map(|r| r.map(|v| v as Real)),
            centre_px: centre.map(|v| v as Real),
            bbox: [0, 0, 400, 400],
            opacity: ((rho_cut / 2.0).exp() / 255.0) as Real,
            rho_cut: rho_cut as Real,
            depth: t[2][2] as Real,
            visible: true,
            ..Splat::default()
        };
        let h = hit(&s, x as Real, y as Real).expect("the pixel is covered");
        let (lo, hi) = clip_span(row_setup(&s, y as Real).span, 0, 400);
        assert!(
            x >= lo && x < hi,
            "({x}, {y}) alpha {} outside the span {lo}..{hi}",
            h.alpha
        );
    }
}
