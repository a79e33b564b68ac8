//! The shaded mesh views against closed forms: planes facing and tilted from
//! the camera, a sphere, and the turned second view.

use relief_geom::{dot3, normalize3, Intrinsics, Projection, TriMesh};
use relief_viz::{gray, lambert_view, shaded_views, ShadedViewsParams, GAP_PX};

/// A grid mesh of `(n + 1)^2` vertices over `[x0, x1] x [y0, y1]` at depth
/// `z(x, y)`.
fn plane(
    n: usize,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    z: impl Fn(f64, f64) -> f64,
) -> TriMesh {
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let x = x0 + (x1 - x0) * i as f64 / n as f64;
            let y = y0 + (y1 - y0) * j as f64 / n as f64;
            positions.push([x, y, z(x, y)]);
        }
    }
    let v = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            triangles.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
            triangles.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
        }
    }
    TriMesh {
        positions,
        normals: Vec::new(),
        triangles,
    }
}

fn covered(view: &relief_geom::Grid<f64>) -> Vec<(usize, usize, f64)> {
    let (w, h) = view.size();
    (0..h)
        .flat_map(|r| (0..w).map(move |c| (c, r)))
        .filter_map(|(c, r)| {
            let i = view.at(c, r);
            (!i.is_nan()).then_some((c, r, i))
        })
        .collect()
}

#[test]
fn a_plane_facing_the_camera_is_uniformly_lit() {
    // Orthographic, pixel size 0.5: the plane x, y in [5, 25] spans pixel
    // centres 10..=50; the rasteriser's top-left rule leaves the centres on
    // its right and bottom edges to a neighbour, so it covers 10..50.
    let ortho = Projection::Orthographic { pixel_size: 0.5 };
    let mesh = plane(8, (5.0, 25.0), (5.0, 25.0), |_, _| 40.0);
    let view = lambert_view(&mesh, &ortho, 64, 64, 0.0).unwrap();
    let px = covered(&view);
    assert_eq!(px.len(), 40 * 40);
    assert!(px.iter().all(|&(c, r, i)| (10..50).contains(&c)
        && (10..50).contains(&r)
        && (i - 1.0).abs() < 1e-9));
    let img = shaded_views(&mesh, &ortho, 64, 64, &ShadedViewsParams::default()).unwrap();
    assert_eq!(img.size(), (2 * 64 + GAP_PX, 64));
    assert_eq!(img.at(30, 30), [255; 3]);
    assert_eq!(img.at(0, 0), ShadedViewsParams::default().background);

    // A tilted plane z = 40 + 0.75 x: intensity 1 / sqrt(1 + 0.75^2) = 0.8 everywhere.
    let tilted = plane(8, (5.0, 25.0), (5.0, 25.0), |x, _| 40.0 + 0.75 * x);
    let view = lambert_view(&tilted, &ortho, 64, 64, 0.0).unwrap();
    let px = covered(&view);
    assert_eq!(px.len(), 40 * 40);
    assert!(
        px.iter().all(|&(_, _, i)| (i - 0.8).abs() < 1e-6),
        "{:?}",
        px[0]
    );
    assert_eq!(gray(0.8), [204; 3]);

    // Perspective, a plane at z = 10: intensity -n . l = cos of the ray angle.
    let k = Intrinsics::new(60.0, 60.0, 31.5, 31.5).unwrap();
    let mesh = plane(4, (-4.0, 4.0), (-4.0, 4.0), |_, _| 10.0);
    let view = lambert_view(&mesh, &Projection::Perspective(k), 64, 64, 0.0).unwrap();
    let px = covered(&view);
    assert!(px.len() > 40 * 40, "{}", px.len());
    for (c, r, i) in px {
        let d = normalize3(k.ray(c as f64, r as f64));
        assert!((i - d[2]).abs() < 1e-9, "({c}, {r}): {i} vs {}", d[2]);
    }
}

#[test]
fn a_sphere_is_shaded_as_n_dot_l() {
    // An icosphere (20,480 triangles, exact vertex normals) of radius 1 at
    // depth 5, seen through a pinhole: the closed form is the ray-sphere hit
    // point's normal dotted with the direction to the camera.
    let k = Intrinsics::new(200.0, 200.0, 63.5, 63.5).unwrap();
    let centre = [0.1, -0.05, 5.0];
    let mut mesh = relief_synth::sphere_mesh(1.0, 5);
    for p in &mut mesh.positions {
        for a in 0..3 {
            p[a] += centre[a];
        }
    }
    let view = lambert_view(&mesh, &Projection::Perspective(k), 128, 128, 0.0).unwrap();
    let (mut checked, mut worst) = (0, 0.0f64);
    for (c, r, i) in covered(&view) {
        let d = normalize3(k.ray(c as f64, r as f64));
        // |t d - C| = 1: t^2 - 2 t (d.C) + |C|^2 - 1 = 0, nearer root.
        let b = dot3(d, centre);
        let disc = b * b - dot3(centre, centre) + 1.0;
        if disc <= 0.0 {
            continue;
        }
        let t = b - disc.sqrt();
        let n = [0, 1, 2].map(|a| t * d[a] - centre[a]);
        let expected = -dot3(n, d);
        // Away from the silhouette, where a chord of the mesh and the
        // sphere part most.
        if expected < 0.2 {
            continue;
        }
        worst = worst.max((i - expected).abs());
        checked += 1;
    }
    eprintln!("sphere: {checked} pixels, worst |I - n.l| = {worst:.2e}");
    assert!(checked > 2000, "{checked} pixels");
    assert!(worst < 0.01, "worst |I - n.l| = {worst}");
}

#[test]
fn the_second_view_turns_a_plane_to_the_right() {
    let turn = 45f64.to_radians();
    // Turned about the vertical axis, the plane's normal (0, 0, -1) becomes
    // (-sin 45, 0, -cos 45).
    let n_turned = [-turn.sin(), 0.0, -turn.cos()];

    // Orthographic: lit at cos 45 everywhere, its width shrunk by cos 45.
    let ortho = Projection::Orthographic { pixel_size: 1.0 };
    let mesh = plane(8, (10.0, 50.0), (10.0, 50.0), |_, _| 100.0);
    let view = lambert_view(&mesh, &ortho, 64, 64, turn).unwrap();
    let px = covered(&view);
    assert!(px.iter().all(|&(_, _, i)| (i - turn.cos()).abs() < 1e-6));
    let cols: Vec<usize> = px.iter().map(|p| p.0).collect();
    let span = (cols.iter().max().unwrap() - cols.iter().min().unwrap()) as f64;
    assert!((span - 40.0 * turn.cos()).abs() <= 1.0, "{span}");
    // Rows (the vertical axis) are unchanged.
    assert!(px.iter().all(|&(_, r, _)| (10..=50).contains(&r)));

    // Perspective: intensity n' . (-d), and the right side, now nearer, is
    // taller in the picture than the left.
    let k = Intrinsics::new(60.0, 60.0, 31.5, 31.5).unwrap();
    let mesh = plane(4, (-3.0, 3.0), (-3.0, 3.0), |_, _| 10.0);
    let view = lambert_view(&mesh, &Projection::Perspective(k), 64, 64, turn).unwrap();
    let px = covered(&view);
    for &(c, r, i) in &px {
        let d = normalize3(k.ray(c as f64, r as f64));
        assert!((i + dot3(n_turned, d)).abs() < 1e-9, "({c}, {r})");
    }
    let (c_lo, c_hi) = (
        px.iter().map(|p| p.0).min().unwrap(),
        px.iter().map(|p| p.0).max().unwrap(),
    );
    let height_at = |col: usize| px.iter().filter(|p| p.0 == col).count();
    assert!(
        height_at(c_hi) > height_at(c_lo) + 4,
        "left {} right {}",
        height_at(c_lo),
        height_at(c_hi)
    );
    // The same view is the picture's right panel.
    let img = shaded_views(
        &mesh,
        &Projection::Perspective(k),
        64,
        64,
        &ShadedViewsParams::default(),
    )
    .unwrap();
    let (c, r, i) = px[px.len() / 2];
    assert_eq!(img.at(64 + GAP_PX + c, r), gray(i));
}

#[test]
fn bad_input() {
    let mesh = plane(1, (0.0, 1.0), (0.0, 1.0), |_, _| 1.0);
    let ortho = Projection::Orthographic { pixel_size: 1.0 };
    assert!(lambert_view(&mesh, &ortho, 0, 4, 0.0).is_err());
    assert!(lambert_view(
        &mesh,
        &Projection::Orthographic { pixel_size: 0.0 },
        4,
        4,
        0.0
    )
    .is_err());
    let mut broken = mesh.clone();
    broken.triangles.push([0, 1, 9]);
    assert!(lambert_view(&broken, &ortho, 4, 4, 0.0).is_err());
    let empty = TriMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        triangles: Vec::new(),
    };
    let view = lambert_view(&empty, &ortho, 4, 4, 0.0).unwrap();
    assert!(view.as_slice().iter().all(|v| v.is_nan()));
}
