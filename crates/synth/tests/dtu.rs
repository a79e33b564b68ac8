//! DTU-like multi-view scenes against their own geometry: cameras that see
//! the object, depth that agrees across views, camera-facing normals,
//! ground-truth points on the mesh, the observability volume, the table,
//! the real bunny; and the normal degradations against their closed forms.

mod common;

use std::sync::OnceLock;

use relief_geom::{cross3, dot3, norm3, normalize3, sub3, Grid, Mask, NormalMap, Projection};
use relief_synth::{
    degrade_normals, dtu_intrinsics, observable_volume, render_dtu_scene, sample_mesh_surface,
    DtuScene, DtuSceneParams, NormalDegradation, Shading, MIN_NORMAL_FACING, UNIT_SPHERE_MARGIN,
};

use common::{icosphere, shared_data};

/// The test rig: 160 x 120, 12 views.
fn small_params() -> DtuSceneParams {
    DtuSceneParams {
        width: 160,
        height: 120,
        views: 12,
        ..DtuSceneParams::default()
    }
}

/// A flat-shaded icosphere (radius 100 mm) in the small rig.
fn sphere_scene() -> &'static DtuScene {
    static SCENE: OnceLock<DtuScene> = OnceLock::new();
    SCENE.get_or_init(|| {
        let params = DtuSceneParams {
            shading: Shading::Flat,
            ..small_params()
        };
        render_dtu_scene(&icosphere(2), &params)
    })
}

/// The Stanford bunny in the small rig.
fn bunny_scene() -> &'static DtuScene {
    static SCENE: OnceLock<DtuScene> = OnceLock::new();
    SCENE.get_or_init(|| {
        let mesh = relief_io::read_obj(&shared_data("stanford-bunny/stanford-bunny.obj")).unwrap();
        render_dtu_scene(&mesh, &small_params())
    })
}

/// The centre of the unit sphere, mm.
fn centre(scene: &DtuScene) -> [f64; 3] {
    let m = scene.mm_from_unit;
    [m[0][3], m[1][3], m[2][3]]
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm3(cross3(a, b)).atan2(dot3(a, b)).to_degrees()
}

#[test]
fn every_camera_sees_the_object() {
    for scene in [sphere_scene(), bunny_scene()] {
        assert_eq!(scene.cameras_mm.len(), 12);
        for (v, (camera, mask)) in scene.cameras_mm.iter().zip(&scene.masks).enumerate() {
            assert_eq!((camera.width, camera.height), (160, 120));
            assert!(mask.count() > 0, "view {v}");
            let ([col, row], d) = camera.project(centre(scene)).unwrap();
            assert!((0.0..160.0).contains(&col) && (0.0..120.0).contains(&row));
            assert!((d - 600.0).abs() < 1e-9, "{d}");
            // The centre's pixel sees the object (both shapes are solid
            // there).
            assert!(
                mask.at(col.round() as usize, row.round() as usize),
                "view {v}"
            );
        }
    }
}

#[test]
fn depth_agrees_across_views() {
    // Flat shading: each pixel's normal is its facet's, so a point seen in
    // view a lies on the plane of the facet seen at its pixel in view b
    // whenever that facet has the same normal (the same facet, or the table).
    let scene = sphere_scene();
    let cams = &scene.cameras_mm;
    let mut checked = 0usize;
    let mut projected = 0usize;
    let mut worst: f64 = 0.0;
    for (a, b) in [(0, 1), (0, 5), (3, 9), (11, 2), (6, 7)] {
        let (ca, cb) = (&cams[a], &cams[b]);
        let (w, h) = (ca.width, ca.height);
        for row in 0..h {
            for col in 0..w {
                let da = scene.depth[a].at(col, row);
                if da.is_nan() {
                    continue;
                }
                let x = ca.unproject(col as f64, row as f64, da);
                let n_a = ca.world_from_camera.rotate(scene.normals[a].at(col, row));
                let Some(([u, v], zb)) = cb.project(x) else {
                    continue;
                };
                let (qc, qr) = (u.round(), v.round());
                if !(qc >= 0.0 && qr >= 0.0 && qc < w as f64 && qr < h as f64) {
                    continue;
                }
                let (qc, qr) = (qc as usize, qr as usize);
                let db = scene.depth[b].at(qc, qr);
                if db.is_nan() {
                    continue;
                }
                projected += 1;
                let n_b_cam = scene.normals[b].at(qc, qr);
                if angle_deg(n_a, cb.world_from_camera.rotate(n_b_cam)) > 1e-7 {
                    continue; // another facet: an edge or an occlusion
                }
                // B's depth at the exact projection, from the plane of its
                // pixel: the ray K^-1 (u, v, 1) meets n · (X - X_q) = 0.
                let xq = cb.intrinsics.ray(qc as f64, qr as f64).map(|r| r * db);
                let ray = cb.intrinsics.ray(u, v);
                let predicted = dot3(n_b_cam, xq) / dot3(n_b_cam, ray);
                let rel = (predicted - zb).abs() / zb;
                worst = worst.max(rel);
                checked += 1;
            }
        }
    }
    println!("depth across views: {checked} of {projected} projected pixels on the same facet, worst relative difference {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
    assert!(
        checked as f64 > 0.5 * projected as f64,
        "{checked} / {projected}"
    );
}

#[test]
fn normals_are_unit_and_face_the_camera() {
    for scene in [sphere_scene(), bunny_scene()] {
        for (v, camera) in scene.cameras_mm.iter().enumerate() {
            let (w, h) = (camera.width, camera.height);
            let mut ground = 0;
            for row in 0..h {
                for col in 0..w {
                    let n = scene.normals[v].at(col, row);
                    let d = scene.depth[v].at(col, row);
                    assert_eq!(n[0].is_nan(), d.is_nan());
                    if d.is_nan() {
                        assert!(!scene.masks[v].at(col, row));
                        assert_eq!(scene.images[v].at(col, row), [0.0; 3]);
                        continue;
                    }
                    assert!((norm3(n) - 1.0).abs() < 1e-12);
                    let ray = normalize3(camera.intrinsics.ray(col as f64, row as f64));
                    assert!(dot3(n, ray) <= -MIN_NORMAL_FACING + 1e-12, "{n:?}");
                    if !scene.masks[v].at(col, row) {
                        // The table: z = 0, normal up.
                        ground += 1;
                        let p = camera.unproject(col as f64, row as f64, d);
                        assert!(p[2].abs() < 1e-9 * d, "{p:?}");
                        let up = camera.world_from_camera.rotate(n);
                        assert!(angle_deg(up, [0.0, 0.0, 1.0]) < 1e-9);
                    }
                }
            }
            assert!(ground > w * h / 10, "view {v}: {ground} table pixels");
        }
    }
}

#[test]
fn gt_points_lie_on_their_triangles() {
    for scene in [sphere_scene(), bunny_scene()] {
        let mesh = &scene.object_mm;
        assert_eq!(scene.gt_points.len(), scene.gt_triangles.len());
        let step = (scene.gt_points.len() / 500).max(1);
        for (p, &t) in scene
            .gt_points
            .iter()
            .zip(&scene.gt_triangles)
            .step_by(step)
        {
            let [a, b, c] = mesh.triangles[t as usize].map(|i| mesh.positions[i as usize]);
            let n = cross3(sub3(b, a), sub3(c, a));
            let nn = dot3(n, n);
            // Distance to the plane, and barycentrics inside.
            let dist = dot3(n, sub3(*p, a)).abs() / nn.sqrt();
            assert!(dist < 1e-9, "{dist}");
            let la = dot3(n, cross3(sub3(c, b), sub3(*p, b))) / nn;
            let lb = dot3(n, cross3(sub3(a, c), sub3(*p, c))) / nn;
            for l in [la, lb, 1.0 - la - lb] {
                assert!(l > -1e-12 && l < 1.0 + 1e-12, "{l}");
            }
        }
    }
    // Dense: 0.5 mm spacing on a 100 mm sphere (area 126 000 mm^2) gives
    // several hundred thousand samples, of which the observed part is kept.
    let scene = sphere_scene();
    let (all, _) = sample_mesh_surface(&scene.object_mm, 0.5);
    let kept = scene.gt_points.len() as f64 / all.len() as f64;
    println!(
        "sphere: {} samples, {} observed ({:.0} %)",
        all.len(),
        scene.gt_points.len(),
        100.0 * kept
    );
    assert!(all.len() > 400_000, "{}", all.len());
    assert!((0.4..0.95).contains(&kept), "{kept}");
}

#[test]
fn observable_volume_holds_what_the_cameras_see() {
    for scene in [sphere_scene(), bunny_scene()] {
        let vol = &scene.observable;
        assert!(scene.gt_points.iter().all(|&p| vol.contains(p)));
        // Every pixel's unprojected depth, object and table (inside the box).
        let (lo, hi) = vol.bounds();
        let inside = |p: [f64; 3]| (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]);
        let mut seen = 0;
        for (v, camera) in scene.cameras_mm.iter().enumerate() {
            for row in 0..camera.height {
                for col in 0..camera.width {
                    let d = scene.depth[v].at(col, row);
                    if d.is_nan() {
                        continue;
                    }
                    let p = camera.unproject(col as f64, row as f64, d);
                    if scene.masks[v].at(col, row) || inside(p) {
                        assert!(vol.contains(p), "view {v} ({col}, {row}): {p:?}");
                        seen += 1;
                    }
                }
            }
        }
        assert!(seen > 1000);
        let c = centre(scene);
        // Far from the object: outside the volume.
        for p in [[c[0] + 400.0, c[1], c[2]], [c[0], c[1], c[2] + 300.0]] {
            assert!(!vol.contains(p));
        }
        // Below the table: hidden. Under the object, just below it; around
        // it, the bottom layer, 9.5 mm below (at 160 x 120 a pixel spans
        // 6 mm of table, whose depth at the lowest cameras grows by as much
        // from one pixel to the next).
        assert!(!vol.contains([c[0], c[1], -2.0]));
        assert!((lo[2] + 9.5).abs() < 1e-9, "{lo:?}");
        assert!((0..vol.dims[0] * vol.dims[1]).all(|i| !vol.data[i]));
        // Free space between the object and the first camera: observed.
        let cam = scene.cameras_mm[0].centre();
        let toward = normalize3(sub3(cam, c));
        let front = scene
            .object_mm
            .positions
            .iter()
            .map(|&p| dot3(sub3(p, c), toward))
            .fold(f64::MIN, f64::max);
        let free = [0, 1, 2].map(|a| c[a] + (front + 6.0) * toward[a]);
        assert!(inside(free) && vol.contains(free), "{free:?}");
    }
    // The sphere's inside is hidden from every camera; its underside, facing
    // the table, is not observed, its top is.
    let scene = sphere_scene();
    let c = centre(scene);
    assert!(!scene.observable.contains(c));
    assert!(!scene.observable.contains([c[0], c[1], c[2] - 60.0]));
    let (all, _) = sample_mesh_surface(&scene.object_mm, 0.5);
    let top = all.iter().fold(
        [0.0, 0.0, f64::MIN],
        |m, p| if p[2] > m[2] { *p } else { m },
    );
    let bottom = all.iter().fold(
        [0.0, 0.0, f64::MAX],
        |m, p| if p[2] < m[2] { *p } else { m },
    );
    assert!(scene.observable.contains(top) && !scene.observable.contains(bottom));
}

#[test]
fn the_table_is_below_the_object_and_the_unit_sphere_holds_it() {
    for scene in [sphere_scene(), bunny_scene()] {
        let [a, b, c, d] = scene.ground_plane;
        let m = scene.mm_from_unit;
        let s = m[0][0];
        assert!(s >= UNIT_SPHERE_MARGIN * 100.0 - 1e-9 && m[1][1] == s && m[2][2] == s);
        let o = centre(scene);
        for p in &scene.object_mm.positions {
            assert!(a * p[0] + b * p[1] + c * p[2] + d > 0.0);
            // In unit coordinates, inside the sphere of radius 1 / 1.1.
            let r = norm3(sub3(*p, o)) / s;
            assert!(r <= 1.0 / UNIT_SPHERE_MARGIN + 1e-12, "{r}");
        }
        let low = scene
            .object_mm
            .positions
            .iter()
            .map(|p| p[2])
            .fold(f64::MAX, f64::min);
        assert!((low - 0.5).abs() < 1e-12, "{low}");
    }
}

#[test]
fn images_are_textured_shaded_and_shadowed() {
    let scene = bunny_scene();
    for (v, image) in scene.images.iter().enumerate() {
        let values: Vec<f64> = image
            .as_slice()
            .iter()
            .zip(scene.masks[v].as_slice())
            .filter(|(_, &m)| m)
            .map(|(p, _)| p[1])
            .collect();
        assert!(values.iter().all(|x| (0.0..=1.0).contains(x)));
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let sd =
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt();
        assert!(
            mean > 0.15 && mean < 0.9 && sd > 0.03,
            "view {v}: {mean} {sd}"
        );
    }
    // Without cast shadows some table pixels get brighter (the bunny's
    // shadow), none darker.
    let mesh = relief_io::read_obj(&shared_data("stanford-bunny/stanford-bunny.obj")).unwrap();
    let params = DtuSceneParams {
        cast_shadows: false,
        voxel_size_mm: 5.0,
        ..small_params()
    };
    let lit = render_dtu_scene(&mesh, &params);
    let (mut brighter, mut darker) = (0, 0);
    for (p, q) in scene.images[0]
        .as_slice()
        .iter()
        .zip(lit.images[0].as_slice())
    {
        brighter += usize::from(q[0] > p[0] + 1e-12);
        darker += usize::from(q[0] < p[0] - 1e-12);
    }
    assert!(brighter > 20 && darker == 0, "{brighter} {darker}");
}

#[test]
fn bunny_and_spot_masks_are_plausible() {
    let spot = relief_io::read_obj(&shared_data("keenan-spot/spot_triangulated.obj")).unwrap();
    let spot = render_dtu_scene(
        &spot,
        &DtuSceneParams {
            voxel_size_mm: 4.0,
            ..small_params()
        },
    );
    for (name, scene) in [("bunny", bunny_scene()), ("spot", &spot)] {
        for (v, mask) in scene.masks.iter().enumerate() {
            let fraction = mask.count() as f64 / mask.len() as f64;
            println!("{name} view {v}: mask {:.1} %", 100.0 * fraction);
            assert!(
                (0.08..0.6).contains(&fraction),
                "{name} view {v}: {fraction}"
            );
            let (_, components) = mask.components();
            assert!(components <= 6, "{name} view {v}: {components} components");
        }
        assert!(
            scene.gt_points.len() > 100_000,
            "{name}: {}",
            scene.gt_points.len()
        );
    }
}

/// A `w x h` map of one normal, all inside the mask.
fn constant_map(w: usize, h: usize, n: [f64; 3]) -> (NormalMap, Mask) {
    (Grid::filled(w, h, normalize3(n)), Mask::filled(w, h, true))
}

/// Mean and RMS of the angles between two maps over the mask, degrees.
fn angle_stats(a: &NormalMap, b: &NormalMap, mask: &Mask) -> (f64, f64, f64) {
    let angles: Vec<f64> = (0..a.len())
        .filter(|&i| mask.as_slice()[i])
        .map(|i| angle_deg(a.as_slice()[i], b.as_slice()[i]))
        .collect();
    let n = angles.len() as f64;
    let mean = angles.iter().sum::<f64>() / n;
    let rms = (angles.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (mean, rms, angles.iter().cloned().fold(0.0, f64::max))
}

fn check_unit_and_facing(n: &NormalMap, projection: &Projection) {
    for row in 0..n.height() {
        for col in 0..n.width() {
            let m = n.at(col, row);
            assert!((norm3(m) - 1.0).abs() < 1e-12);
            let to_camera = projection.toward_camera(col as f64, row as f64);
            assert!(dot3(m, to_camera) >= MIN_NORMAL_FACING - 1e-12, "{m:?}");
        }
    }
}

fn dtu_projection(w: usize, h: usize) -> Projection {
    Projection::Perspective(dtu_intrinsics(w, h))
}

#[test]
fn gaussian_noise_has_the_rayleigh_mean() {
    // The angle is sigma times a Rayleigh variable: mean sigma sqrt(pi / 2),
    // RMS sigma sqrt(2). 19 200 pixels: the mean's standard error is
    // sqrt((4 - pi) / pi) / sqrt(19 200) = 0.38 %.
    let (w, h) = (160, 120);
    let projection = dtu_projection(w, h);
    let (n, mask) = constant_map(w, h, [0.2, -0.1, -1.0]);
    for sigma in [1.0, 5.0, 10.0] {
        let d = [NormalDegradation::GaussianAngular { sigma_deg: sigma }];
        let out = degrade_normals(&n, &mask, &projection, &d, 7);
        check_unit_and_facing(&out, &projection);
        let (mean, rms, _) = angle_stats(&n, &out, &mask);
        let want = sigma * (std::f64::consts::PI / 2.0).sqrt();
        println!("sigma {sigma}°: mean {mean:.4}° (want {want:.4}°), RMS {rms:.4}°");
        assert!((mean / want - 1.0).abs() < 0.02, "{mean} {want}");
        assert!((rms / (sigma * 2f64.sqrt()) - 1.0).abs() < 0.02, "{rms}");
        assert_eq!(out, degrade_normals(&n, &mask, &projection, &d, 7));
        assert_ne!(out, degrade_normals(&n, &mask, &projection, &d, 8));
    }
}

#[test]
fn bias_turns_every_normal_by_its_amplitude_smoothly() {
    let (w, h) = (160, 120);
    let projection = dtu_projection(w, h);
    let (n, mask) = constant_map(w, h, [-0.1, 0.3, -1.0]);
    let d = [NormalDegradation::LowFrequencyBias {
        amplitude_deg: 3.0,
        wavelength_px: 80.0,
    }];
    let out = degrade_normals(&n, &mask, &projection, &d, 3);
    check_unit_and_facing(&out, &projection);
    let (mean, _, max) = angle_stats(&n, &out, &mask);
    assert!(
        (mean - 3.0).abs() < 1e-9 && (max - 3.0).abs() < 1e-9,
        "{mean} {max}"
    );
    // Low frequency: neighbours differ by at most 2 sin(3°) * 2 pi / 80 rad
    // (0.49°), while across the image the error changes direction.
    let mut spread: f64 = 0.0;
    for row in 0..h {
        for col in 0..w {
            let m = out.at(col, row);
            if col + 1 < w {
                assert!(angle_deg(m, out.at(col + 1, row)) < 0.5);
            }
            spread = spread.max(angle_deg(m, out.at(0, 0)));
        }
    }
    assert!(spread > 4.0, "{spread}");
}

#[test]
fn blur_keeps_planes_and_rounds_creases() {
    let (w, h) = (60, 40);
    let projection = dtu_projection(w, h);
    // A plane: unchanged (a disc mask, so the window meets the edge).
    let (n, _) = constant_map(w, h, [0.3, 0.2, -1.0]);
    let disc = Mask::from_fn(w, h, |c, r| {
        let (x, y) = (c as f64 - 30.0, r as f64 - 20.0);
        x * x + y * y < 15.0 * 15.0
    });
    for radius_px in [1, 3, 6] {
        let out = degrade_normals(
            &n,
            &disc,
            &projection,
            &[NormalDegradation::Blur { radius_px }],
            0,
        );
        let (_, _, max) = angle_stats(&n, &out, &disc);
        assert!(max < 1e-10, "{max}");
    }
    // A crease: left half and right half 40° apart.
    let (a, b) = (
        normalize3([-0.35, 0.0, -1.0]),
        normalize3([0.35, 0.0, -1.0]),
    );
    let roof = Grid::from_fn(w, h, |c, _| if c < 30 { a } else { b });
    let all = Mask::filled(w, h, true);
    let mut previous = 0.0;
    for radius_px in [1, 3, 6] {
        let out = degrade_normals(
            &roof,
            &all,
            &projection,
            &[NormalDegradation::Blur { radius_px }],
            0,
        );
        check_unit_and_facing(&out, &projection);
        for row in 0..h {
            for col in 0..w {
                let e = angle_deg(roof.at(col, row), out.at(col, row));
                let from_crease = if col < 30 { 29 - col } else { col - 30 };
                if from_crease >= radius_px {
                    assert!(e < 1e-10, "r {radius_px} ({col}, {row}): {e}");
                } else {
                    assert!(e > 1.0, "r {radius_px} ({col}, {row}): {e}");
                }
            }
        }
        let (mean, _, _) = angle_stats(&roof, &out, &all);
        assert!(mean > previous);
        previous = mean;
    }
    // Outside the mask: unchanged, and not used.
    let half = Mask::from_fn(w, h, |c, _| c < 30);
    let out = degrade_normals(
        &roof,
        &half,
        &projection,
        &[NormalDegradation::Blur { radius_px: 4 }],
        0,
    );
    for row in 0..h {
        for col in 0..w {
            if col < 30 {
                assert!(angle_deg(out.at(col, row), a) < 1e-10);
            } else {
                assert_eq!(out.at(col, row), b);
            }
        }
    }
}

#[test]
fn degradations_compose_and_keep_normals_facing() {
    // Grazing normals under strong noise: every result still faces the
    // camera.
    let (w, h) = (80, 60);
    let projection = dtu_projection(w, h);
    let (n, mask) = constant_map(w, h, [1.0, 0.0, -0.02]);
    let d = [
        NormalDegradation::GaussianAngular { sigma_deg: 20.0 },
        NormalDegradation::None,
        NormalDegradation::LowFrequencyBias {
            amplitude_deg: 10.0,
            wavelength_px: 30.0,
        },
        NormalDegradation::Blur { radius_px: 2 },
    ];
    let out = degrade_normals(&n, &mask, &projection, &d, 11);
    check_unit_and_facing(&out, &projection);
    let (mean, _, _) = angle_stats(&n, &out, &mask);
    assert!(mean > 5.0 && mean < 40.0, "{mean}");
    // On DTU-rendered normals: the noise's mean error, and noise then blur
    // stays unit and facing.
    let scene = sphere_scene();
    let p = Projection::Perspective(scene.cameras_mm[0].intrinsics);
    let gt = &scene.normals[0];
    let mask = &scene.masks[0];
    let noisy = degrade_normals(
        gt,
        mask,
        &p,
        &[NormalDegradation::GaussianAngular { sigma_deg: 4.0 }],
        1,
    );
    let smoothed = degrade_normals(
        gt,
        mask,
        &p,
        &[
            NormalDegradation::GaussianAngular { sigma_deg: 4.0 },
            NormalDegradation::Blur { radius_px: 2 },
        ],
        1,
    );
    let (e_noisy, _, _) = angle_stats(gt, &noisy, mask);
    let (e_smoothed, _, _) = angle_stats(gt, &smoothed, mask);
    println!("sphere view 0: noise 4°: {e_noisy:.2}°, then blur r = 2: {e_smoothed:.2}°");
    assert!((e_noisy / (4.0 * 1.2533) - 1.0).abs() < 0.05);
    check_unit_and_facing(
        &smoothed.map(|n| if n[0].is_nan() { [0.0, 0.0, -1.0] } else { *n }),
        &p,
    );
}

/// The observability volume is a function of the cameras and depths alone:
/// computed twice from the scene's cameras and depth maps (in parallel) it
/// is the same voxel for voxel, on both objects of the small rig. (The
/// scene's own volume is not this raw one: `render_dtu_scene` also marks
/// the voxels around every unprojected depth, so the full-size timing run's
/// former `assert_eq!(again, scene.observable)` could not hold; it never ran.)
#[test]
fn the_observable_volume_is_deterministic() {
    let params = small_params();
    for scene in [sphere_scene(), bunny_scene()] {
        let bounds = scene.observable.bounds();
        let volume = || {
            observable_volume(
                &scene.cameras_mm,
                &scene.depth,
                bounds,
                params.voxel_size_mm,
                params.observable_margin_mm,
            )
        };
        let (a, b) = (volume(), volume());
        assert!(a.data.iter().any(|&v| v), "something is observed");
        assert_eq!(a, b);
    }
}
