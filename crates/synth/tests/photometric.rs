//! Rasterised meshes and DiLiGenT-style photometric renders against closed
//! forms: planes, spheres, a cast shadow, noise, and the real bunny and Spot
//! meshes (read with relief-io).

mod common;

use relief_geom::{dot3, norm3, normalize3, sub3, Grid, Intrinsics, Projection, TriMesh};
use relief_synth::{
    default_perspective, diligent_camera, diligent_camera_downscaled, diligent_light_intensities,
    diligent_lights, fit_to_view, fully_lit_mask, rasterize, render_photometric, Albedo, Exposure,
    MeshRender, PhotometricParams, PhotometricScene, Pose, Shading, Surface, CAMERA_FROM_Y_UP,
    DILIGENT_OBJECT_DEPTH_MM, FULL_SCALE, IDENTITY_ROTATION,
};

use common::{icosphere, shared_data};

/// The plane `z = a + b x + c y` over `[-half, half]^2` in x and y, as a grid
/// of `n x n` quads split along alternating diagonals.
fn plane_mesh(a: f64, b: f64, c: f64, half: f64, n: usize) -> TriMesh {
    let mut mesh = TriMesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let x = -half + 2.0 * half * i as f64 / n as f64;
            let y = -half + 2.0 * half * j as f64 / n as f64;
            mesh.positions.push([x, y, a + b * x + c * y]);
        }
    }
    let v = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            let (p, q, r, s) = (v(i, j), v(i + 1, j), v(i, j + 1), v(i + 1, j + 1));
            if (i + j) % 2 == 0 {
                mesh.triangles.extend([[p, q, s], [p, s, r]]);
            } else {
                mesh.triangles.extend([[p, q, r], [q, s, r]]);
            }
        }
    }
    mesh
}

/// Depth where the ray of `(col, row)` first meets the sphere, if it does.
fn ray_sphere(k: &Intrinsics, col: f64, row: f64, centre: [f64; 3], radius: f64) -> Option<f64> {
    let r = k.ray(col, row);
    let a = dot3(r, r);
    let b = dot3(r, centre);
    let c = dot3(centre, centre) - radius * radius;
    let disc = b * b - a * c;
    (disc > 0.0).then(|| (b - disc.sqrt()) / a)
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    dot3(a, b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Every masked normal is unit and faces the camera; outside the mask all
/// is NaN / None.
fn check_facing(r: &MeshRender) {
    let (w, h) = r.mask.size();
    for row in 0..h {
        for col in 0..w {
            let n = r.normals.at(col, row);
            if !r.mask.at(col, row) {
                assert!(n[0].is_nan() && r.depth.at(col, row).is_nan());
                assert!(r.triangle.at(col, row).is_none());
                continue;
            }
            assert!((norm3(n) - 1.0).abs() < 1e-12, "{col} {row} {n:?}");
            let ray = r.intrinsics.ray(col as f64, row as f64);
            assert!(dot3(n, ray) < 0.0, "{col} {row} {n:?}");
        }
    }
}

/// The normal at the top of the mask (its smallest row) points up in the
/// image: camera-frame y < 0.
fn check_top_points_up(normals: &Grid<[f64; 3]>, mask: &Grid<bool>) {
    let (w, h) = mask.size();
    let top = (0..h)
        .find(|&row| (0..w).any(|col| mask.at(col, row)))
        .expect("empty mask");
    for col in (0..w).filter(|&col| mask.at(col, top)) {
        let n = normals.at(col, top);
        assert!(n[1] < 0.0, "top row {top}, col {col}: {n:?}");
    }
}

#[test]
fn plane_depth_is_exact_and_normals_constant() {
    let (k, w, h) = diligent_camera_downscaled(4);
    let (a, b, c) = (1500.0, 0.3, -0.2);
    let mesh = plane_mesh(a, b, c, 250.0, 7);
    let expected = normalize3([b, c, -1.0]);
    for shading in [Shading::Smooth, Shading::Flat] {
        let r = rasterize(&mesh, &Pose::IDENTITY, &k, w, h, shading);
        // The plane covers the view: no pixel is missed on the shared edges.
        assert_eq!(r.mask.count(), w * h);
        check_facing(&r);
        for row in 0..h {
            for col in 0..w {
                let ray = k.ray(col as f64, row as f64);
                let z = a / (1.0 - b * ray[0] - c * ray[1]);
                let d = r.depth.at(col, row);
                assert!((d - z).abs() <= 1e-9 * z, "{col} {row}: {d} vs {z}");
                let n = r.normals.at(col, row);
                assert!(norm3(sub3(n, expected)) < 1e-12, "{shading:?} {n:?}");
            }
        }
    }
    // Rotated and scaled by a pose: the same plane, from a mesh of half size.
    let small = plane_mesh(0.0, b, c, 125.0, 3);
    let pose = Pose {
        rotation: IDENTITY_ROTATION,
        translation: [0.0, 0.0, a],
        scale: 2.0,
    };
    let r = rasterize(&small, &pose, &k, w, h, Shading::Flat);
    assert_eq!(r.mask.count(), w * h);
    let ray = k.ray(17.0, 90.0);
    let z = a / (1.0 - b * ray[0] - c * ray[1]);
    assert!((r.depth.at(17, 90) - z).abs() <= 1e-9 * z);
}

#[test]
fn sphere_depth_and_normals_match_the_ray_sphere_intersection() {
    let (k, w, h) = diligent_camera_downscaled(2);
    let (centre, radius) = ([20.0, -10.0, 1500.0], 80.0);
    let unit = icosphere(5);
    let pose = Pose {
        rotation: IDENTITY_ROTATION,
        translation: centre,
        scale: radius,
    };
    let mut worst = [0.0f64; 3];
    for shading in [Shading::Smooth, Shading::Flat] {
        let r = rasterize(&unit, &pose, &k, w, h, shading);
        check_facing(&r);
        check_top_points_up(&r.normals, &r.mask);
        let (mut max_depth, mut max_angle, mut covered) = (0.0f64, 0.0f64, 0);
        for row in 0..h {
            for col in 0..w {
                let (c, rr) = (col as f64, row as f64);
                let Some(t) = ray_sphere(&k, c, rr, centre, radius) else {
                    // The inscribed polyhedron lies inside the sphere.
                    assert!(!r.mask.at(col, row), "{col} {row}");
                    continue;
                };
                let p = [t * k.ray(c, rr)[0], t * k.ray(c, rr)[1], t];
                let normal = sub3(p, centre).map(|v| v / radius);
                let facing = -dot3(normal, normalize3(k.ray(c, rr)));
                if facing < 0.3 {
                    continue;
                }
                assert!(r.mask.at(col, row), "{col} {row}");
                covered += 1;
                // The distance to the sphere along its normal: the depth
                // error times the facing cosine.
                max_depth = max_depth.max((r.depth.at(col, row) - t).abs() * facing);
                max_angle = max_angle.max(angle_deg(r.normals.at(col, row), normal));
            }
        }
        assert!(covered > 20_000, "{covered}");
        // Level 5: edges of about 2 degrees (up to 30 % more on the largest
        // faces); the flat faces lie at most about R (1 - cos 1.5°) = 3.4e-4 R
        // inside the sphere.
        assert!(
            max_depth < 4e-4 * radius,
            "{shading:?} depth error {max_depth}"
        );
        let bound = if shading == Shading::Smooth { 0.5 } else { 2.0 };
        assert!(max_angle < bound, "{shading:?} normal error {max_angle}°");
        worst[usize::from(shading == Shading::Flat)] = max_angle;
        worst[2] = worst[2].max(max_depth);
    }
    println!(
        "icosphere level 5: max normal error smooth {:.3}°, flat {:.3}°; max depth error x facing {:.4} mm (R = {radius})",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn analytic_sphere_top_points_up_and_shades_like_lambert() {
    let projection = default_perspective(64, 64);
    let scene = PhotometricScene::from_surface(&Surface::sphere_default(), 64, 64, &projection);
    check_top_points_up(&scene.normals, &scene.mask);
    let lights = diligent_lights(96);
    let e = diligent_light_intensities(96, 11);
    let params = PhotometricParams {
        albedo: Albedo::Uniform([0.6, 0.5, 0.4]),
        exposure: Exposure::Fixed(1.0),
        ..PhotometricParams::default()
    };
    let out = render_photometric(&scene, &lights, &e, &params);
    assert_eq!(out.mask, scene.mask);
    let mut attached = 0;
    for (k, image) in out.images.iter().enumerate() {
        for (i, v) in image.as_slice().iter().enumerate() {
            if !out.mask.as_slice()[i] {
                assert_eq!(*v, [0.0; 3]);
                continue;
            }
            let ndl = dot3(out.normals_gt.as_slice()[i], lights[k]);
            attached += usize::from(ndl <= 0.0);
            // A convex surface casts no shadow on itself (away from the rim,
            // where the grid mesh's facets differ from the sphere).
            if ndl > 0.05 {
                assert!(!out.cast_shadows[k].as_slice()[i], "light {k} pixel {i}");
            }
            if out.cast_shadows[k].as_slice()[i] {
                continue;
            }
            for c in 0..3 {
                let want = [0.6, 0.5, 0.4][c] * e[k][c] * ndl.max(0.0);
                assert!(
                    (v[c] - want).abs() <= 0.5 / FULL_SCALE + 1e-12,
                    "{} {want}",
                    v[c]
                );
            }
        }
    }
    // Lights up to 40° off axis, normals up to 84°: some attached shadows.
    assert!(attached > 1000, "{attached}");
}

#[test]
fn lambertian_plane_image_is_albedo_times_intensity_times_cosine() {
    let (k, w, h) = diligent_camera_downscaled(4);
    let (a, b, c) = (1500.0, 0.3, -0.2);
    let mesh = plane_mesh(a, b, c, 250.0, 7);
    let n = normalize3([b, c, -1.0]);
    let scene = PhotometricScene::from_mesh(&mesh, &Pose::IDENTITY, &k, w, h, Shading::Smooth);
    let lights = diligent_lights(96);
    let e = diligent_light_intensities(96, 1);
    let albedo = [0.7, 0.5, 0.3];
    let params = PhotometricParams {
        albedo: Albedo::Uniform(albedo),
        exposure: Exposure::Fixed(0.9),
        ..PhotometricParams::default()
    };
    // Every light lies in the lit hemisphere of the plane: a shadow-free
    // scene, and cast shadows (on) must find none.
    assert_eq!(
        fully_lit_mask(&scene.normals, &scene.mask, &lights, 0.4).count(),
        w * h
    );
    let out = render_photometric(&scene, &lights, &e, &params);
    assert_eq!(out.images.len(), 96);
    assert_eq!(out.exposure, 0.9);
    assert_eq!(out.projection, Projection::Perspective(k));
    for (kk, image) in out.images.iter().enumerate() {
        assert_eq!(
            out.cast_shadows[kk].count(),
            0,
            "light {kk}: self-shadowing"
        );
        let ndl = dot3(n, lights[kk]);
        for v in image.as_slice() {
            for ch in 0..3 {
                let want = 0.9 * albedo[ch] * e[kk][ch] * ndl;
                assert!((v[ch] - want).abs() <= 0.5 / FULL_SCALE + 1e-12);
                // Quantised to 16-bit codes.
                let code = v[ch] * FULL_SCALE;
                assert!((code - code.round()).abs() < 1e-9);
            }
        }
    }
    // Peak exposure: the brightest value is 0.8 of full scale.
    let auto = render_photometric(&scene, &lights[..4], &e[..4], &PhotometricParams::default());
    let max = auto
        .images
        .iter()
        .flat_map(|im| im.as_slice().iter().flatten())
        .fold(0.0f64, |m, &v| m.max(v));
    assert!((max - 0.8).abs() <= 0.5 / FULL_SCALE, "{max}");
}

#[test]
fn small_occluder_casts_the_expected_shadow() {
    let (k, w, h) = diligent_camera_downscaled(2);
    // Floor z = 1500 (triangles 0 and 1), a 40 mm square 100 mm in front of it.
    let mut mesh = plane_mesh(1500.0, 0.0, 0.0, 400.0, 1);
    let base = mesh.positions.len() as u32;
    let (s, zs) = (20.0, 1400.0);
    mesh.positions
        .extend([[-s, -s, zs], [s, -s, zs], [s, s, zs], [-s, s, zs]]);
    mesh.triangles
        .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    let l = normalize3([0.5, 0.2, -1.0]);
    // Floor point X is shadowed iff X + t (0.5, 0.2, -1) meets the square:
    // t = 100, so x + 50 and y + 20 in [-20, 20].
    let shadow_box = ([-70.0, -30.0], [-40.0, 0.0]);
    let margin = 2.0; // mm; a texel is about 0.8 mm.
    let scene = PhotometricScene::from_mesh(&mesh, &Pose::IDENTITY, &k, w, h, Shading::Flat);
    let render = rasterize(&mesh, &Pose::IDENTITY, &k, w, h, Shading::Flat);
    let params = PhotometricParams {
        albedo: Albedo::Uniform([0.5; 3]),
        exposure: Exposure::Fixed(1.0),
        ..PhotometricParams::default()
    };
    let out = render_photometric(&scene, &[l], &[[1.0; 3]], &params);
    let lit = quantise(0.5 * -l[2]);
    let (mut inside, mut outside) = (0, 0);
    for row in 0..h {
        for col in 0..w {
            if render.triangle.at(col, row).unwrap() >= 2 {
                continue; // the occluder itself
            }
            let x = Projection::Perspective(k).unproject(col as f64, row as f64, 1500.0);
            let dist_in = (x[0] - shadow_box.0[0])
                .min(shadow_box.0[1] - x[0])
                .min(x[1] - shadow_box.1[0])
                .min(shadow_box.1[1] - x[1]);
            let value = out.images[0].at(col, row)[0];
            let shadowed = out.cast_shadows[0].at(col, row);
            if dist_in > margin {
                assert!(shadowed && value == 0.0, "{col} {row}");
                inside += 1;
            } else if dist_in < -margin {
                assert!(!shadowed && value == lit, "{col} {row}");
                outside += 1;
            }
        }
    }
    assert!(inside > 1000 && outside > 10_000, "{inside} {outside}");
    // One pixel inside, one outside, by hand.
    let px = |x: f64, y: f64| {
        let p = k.project([x, y, 1500.0]);
        (p[0].round() as usize, p[1].round() as usize)
    };
    let (c, r) = px(-50.0, -20.0);
    assert_eq!(out.images[0].at(c, r), [0.0; 3]);
    let (c, r) = px(50.0, -20.0);
    assert_eq!(out.images[0].at(c, r), [lit; 3]);
}

fn quantise(x: f64) -> f64 {
    (x * FULL_SCALE).round() / FULL_SCALE
}

#[test]
fn noise_has_the_requested_standard_deviation() {
    let (k, w, h) = diligent_camera_downscaled(4);
    let mesh = plane_mesh(1500.0, 0.1, 0.1, 250.0, 2);
    let scene = PhotometricScene::from_mesh(&mesh, &Pose::IDENTITY, &k, w, h, Shading::Smooth);
    let lights = diligent_lights(8);
    let e = diligent_light_intensities(8, 5);
    let sigma = 0.01;
    let clean = PhotometricParams {
        exposure: Exposure::Fixed(0.6),
        cast_shadows: false,
        ..PhotometricParams::default()
    };
    let noisy = PhotometricParams {
        noise_sigma: sigma,
        seed: 42,
        ..clean.clone()
    };
    let a = render_photometric(&scene, &lights, &e, &clean);
    let b = render_photometric(&scene, &lights, &e, &noisy);
    let diffs: Vec<f64> = a
        .images
        .iter()
        .zip(&b.images)
        .flat_map(|(x, y)| {
            x.as_slice()
                .iter()
                .zip(y.as_slice())
                .flat_map(|(p, q)| (0..3).map(move |c| q[c] - p[c]))
        })
        .collect();
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let std = (diffs.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / n).sqrt();
    println!(
        "noise: {} samples, mean {mean:.2e}, std {std:.5} (sigma {sigma})",
        diffs.len()
    );
    assert!((std - sigma).abs() < 0.1 * sigma, "{std}");
    assert!(mean.abs() < 0.05 * sigma, "{mean}");
    // Deterministic from the seed; another seed gives other noise.
    let again = render_photometric(&scene, &lights, &e, &noisy);
    assert_eq!(again.images, b.images);
    let other = render_photometric(
        &scene,
        &lights,
        &e,
        &PhotometricParams { seed: 43, ..noisy },
    );
    assert_ne!(other.images, b.images);
}

#[test]
fn specular_lobe_peaks_at_the_mirror_direction() {
    let projection = default_perspective(96, 96);
    let scene = PhotometricScene::from_surface(&Surface::sphere_default(), 96, 96, &projection);
    let l = normalize3([0.3, -0.2, -1.0]);
    let base = PhotometricParams {
        exposure: Exposure::Fixed(0.5),
        cast_shadows: false,
        ..PhotometricParams::default()
    };
    let shiny = PhotometricParams {
        specular: 0.5,
        specular_exponent: 60.0,
        ..base.clone()
    };
    let a = render_photometric(&scene, &[l], &[[1.0; 3]], &base);
    let b = render_photometric(&scene, &[l], &[[1.0; 3]], &shiny);
    let (mut best, mut best_i) = (f64::MIN, 0);
    for (i, (p, q)) in a.images[0]
        .as_slice()
        .iter()
        .zip(b.images[0].as_slice())
        .enumerate()
    {
        assert!(q[0] >= p[0]);
        if q[0] - p[0] > best {
            (best, best_i) = (q[0] - p[0], i);
        }
    }
    let (col, row) = ((best_i % 96) as f64, (best_i / 96) as f64);
    let v = projection.toward_camera(col, row);
    let half = normalize3([l[0] + v[0], l[1] + v[1], l[2] + v[2]]);
    let n = scene.normals.as_slice()[best_i];
    assert!(angle_deg(n, half) < 2.0, "{}", angle_deg(n, half));
}

/// Reads an OBJ and fits it to DiLiGenT's full-size view at 1500 mm.
fn fitted(rel: &str) -> (TriMesh, Pose) {
    let mesh = relief_io::read_obj(&shared_data(rel)).unwrap();
    let (k, w, h) = diligent_camera();
    let pose = fit_to_view(
        &mesh,
        &k,
        w,
        h,
        DILIGENT_OBJECT_DEPTH_MM,
        0.8,
        CAMERA_FROM_Y_UP,
    );
    (mesh, pose)
}

#[test]
fn bunny_and_spot_render_plausibly() {
    let (k, w, h) = diligent_camera();
    for (rel, scale_range) in [
        ("stanford-bunny/stanford-bunny.obj", 900.0..1300.0),
        // Spot is about 1.7 units tall.
        ("keenan-spot/spot_triangulated.obj", 80.0..120.0),
        ("keenan-spot/spot_quadrangulated.obj", 80.0..120.0),
    ] {
        let (mesh, pose) = fitted(rel);
        assert!(
            scale_range.contains(&pose.scale),
            "{rel}: scale {}",
            pose.scale
        );
        let r = rasterize(&mesh, &pose, &k, w, h, Shading::Smooth);
        let fraction = r.mask.count() as f64 / (w * h) as f64;
        assert!(
            (0.15..0.6).contains(&fraction),
            "{rel}: mask fraction {fraction}"
        );
        check_facing(&r);
        check_top_points_up(&r.normals, &r.mask);
        // Depths within the scaled bounding box around 1500 mm.
        let cam: Vec<[f64; 3]> = mesh.positions.iter().map(|&p| pose.apply(p)).collect();
        let (lo, hi) = cam
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[2]), b.max(p[2])));
        assert!((0.5 * (lo + hi) - 1500.0).abs() < 1e-6);
        for d in r.depth.as_slice().iter().filter(|d| d.is_finite()) {
            assert!(*d >= lo - 1e-9 && *d <= hi + 1e-9);
        }
        // The projected bounding box spans 80 % of the 512 rows or less along
        // the other side.
        let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
        for row in 0..h {
            for col in 0..w {
                if r.mask.at(col, row) {
                    (r0, r1, c0, c1) = (r0.min(row), r1.max(row), c0.min(col), c1.max(col));
                }
            }
        }
        let span = (r1 - r0).max(c1 - c0) as f64;
        assert!((span - 0.8 * 512.0).abs() < 4.0, "{rel}: span {span}");
        println!(
            "{rel}: scale {:.1}, mask {:.1} %, span {span} px",
            pose.scale,
            100.0 * fraction
        );
    }
}

#[test]
fn bunny_cast_shadows_are_clean_and_present() {
    let (mesh, pose) = fitted("stanford-bunny/stanford-bunny.obj");
    let (k, w, h) = diligent_camera();
    let scene = PhotometricScene::from_mesh(&mesh, &pose, &k, w, h, Shading::Smooth);
    let corner = diligent_lights(96)[0];
    let lights = [[0.0, 0.0, -1.0], corner];
    let out = render_photometric(
        &scene,
        &lights,
        &[[1.0; 3]; 2],
        &PhotometricParams::default(),
    );
    let lit_side = |k: usize| {
        out.normals_gt
            .as_slice()
            .iter()
            .filter(|n| dot3(**n, lights[k]) > 0.0)
            .count()
    };
    let shadowed = |k: usize| out.cast_shadows[k].count() as f64 / lit_side(k) as f64;
    println!(
        "bunny cast shadows: axial light {:.3} %, corner light {:.2} % of lit pixels",
        100.0 * shadowed(0),
        100.0 * shadowed(1)
    );
    // Light along the view axis: almost nothing visible is shadowed (no acne).
    assert!(shadowed(0) < 0.005, "{}", shadowed(0));
    // From a corner light at 40°, the ears and head shadow the body.
    assert!(shadowed(1) > 0.01, "{}", shadowed(1));
}
