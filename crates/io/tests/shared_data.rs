//! relief's readers on the real files of `../shared/data` (read in place,
//! never copied). Every expected number names where it comes from: the
//! data folder's `SOURCE.md`, or a NumPy check whose command is given. A
//! missing shared folder fails these tests; it never skips them.

use std::path::PathBuf;

use relief_geom::{norm3, unit_or_nan, NormalFrame};
use relief_io::{
    diligent_intrinsics, is_monosdf_scan, read_depth, read_intrinsics, read_mask,
    read_monosdf_scan, read_normal_map, read_obj, DtuReadOptions,
};

/// A file or folder under `/work/shared/data` (the repository's `../shared/data`).
fn shared_data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")).join(rel)
}

const NO_FLIP: [bool; 3] = [false; 3];

#[test]
fn bear_depth_gt_npz() {
    let d = read_depth(&shared_data("bini/Fig7_diligent/bear/depth_gt.npz")).unwrap();
    // bini/SOURCE.md: 512 x 612, "yes (41,298 finite)"; also
    // `np.isfinite(np.load('bini/Fig7_diligent/bear/depth_gt.npz')['depth_gt']).sum()`
    // -> 41298 (numpy 2.4.6), shape (512, 612).
    assert_eq!((d.height(), d.width()), (512, 612));
    assert_eq!(
        d.as_slice().iter().filter(|v| v.is_finite()).count(),
        41_298
    );
}

#[test]
fn diligent_constants_match_bini_k_txt() {
    // The eight DiLiGenT K.txt files are one file (identical md5sum
    // 50e4cb2ae3a3fccc40cc5045035f0422); relief's constants are its values.
    let objects = [
        "bear", "buddha", "cat", "cow", "goblet", "pot1", "pot2", "reading",
    ];
    for obj in objects {
        let k = read_intrinsics(&shared_data(&format!("bini/Fig7_diligent/{obj}/K.txt"))).unwrap();
        assert_eq!(k, diligent_intrinsics(), "{obj}");
    }
}

#[test]
fn reads_bear_k() {
    let k = read_intrinsics(&shared_data("bini/Fig7_diligent/bear/K.txt")).unwrap();
    // The file's text, `3.772077471010729823e+03 0 3.058750000000000000e+02 /
    // 0 3.759005431071329895e+03 2.551250000000000000e+02 / 0 0 1`
    // (numpy savetxt, OpenCV convention per bini/SOURCE.md), parsed exactly.
    let exact = |t: &str| t.parse::<f64>().unwrap();
    assert_eq!(k.fx, exact("3772.077471010729823"));
    assert_eq!(k.fy, exact("3759.005431071329895"));
    assert_eq!(k.cx, 305.875);
    assert_eq!(k.cy, 255.125);
}

#[test]
fn bear_mask_has_40670_pixels() {
    let m = read_mask(
        &shared_data("bini/Fig7_diligent/bear/mask.png"),
        Some((612, 512)),
    )
    .unwrap();
    // bini/SOURCE.md, table "Objects": bear, 40,670 mask pixels.
    assert_eq!(m.count(), 40_670);
}

#[test]
fn bear_normal_map() {
    let l = read_normal_map(
        &shared_data("bini/Fig7_diligent/bear/normal_map.png"),
        NormalFrame::OpenGl,
        NO_FLIP,
    )
    .unwrap();
    // bini/SOURCE.md: bear is 512 x 612 (H x W), 16-bit.
    assert_eq!(l.bits, Some(16));
    assert_eq!((l.normals.width(), l.normals.height()), (612, 512));
    let mask = read_mask(
        &shared_data("bini/Fig7_diligent/bear/mask.png"),
        Some(l.normals.size()),
    )
    .unwrap();
    // Inside the mask the decoded normals are unit length (to 16-bit
    // quantisation, 0.01) and face the camera (camera frame: z <= 0).
    let mut inside_count = 0;
    for (n, &inside) in l.normals.as_slice().iter().zip(mask.as_slice()) {
        if inside {
            inside_count += 1;
            assert!((norm3(*n) - 1.0).abs() < 0.01 && n[2] <= 1e-3, "{n:?}");
        }
    }
    assert_eq!(inside_count, 40_670);
}

#[test]
fn obj_real_meshes() {
    let bunny = read_obj(&shared_data("stanford-bunny/stanford-bunny.obj")).unwrap();
    // stanford-bunny/SOURCE.md: "35947 vertices, 69451 triangles", no normals.
    assert_eq!(
        (bunny.vertex_count(), bunny.triangle_count()),
        (35947, 69451)
    );
    assert!(bunny.normals.is_empty());
    // stanford-bunny/SOURCE.md: bounding box y in about [0.0330, 0.1873].
    let (lo, hi) = bunny
        .positions
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    assert!(
        (lo - 0.0330).abs() < 1e-3 && (hi - 0.1873).abs() < 1e-3,
        "{lo} {hi}"
    );
    // keenan-spot/SOURCE.md: 2930 vertices, 5856 triangles; the quad mesh has
    // the same vertices and 2928 quads (two triangles each).
    let tri = read_obj(&shared_data("keenan-spot/spot_triangulated.obj")).unwrap();
    assert_eq!((tri.vertex_count(), tri.triangle_count()), (2930, 5856));
    let quad = read_obj(&shared_data("keenan-spot/spot_quadrangulated.obj")).unwrap();
    assert_eq!(
        (quad.vertex_count(), quad.triangle_count()),
        (2930, 2 * 2928)
    );
    assert_eq!(quad.positions, tri.positions);
    // Fan triangulation of each quad: both halves share its first corner.
    assert_eq!(quad.triangles[0][0], quad.triangles[1][0]);
    assert_eq!(quad.triangles[0][2], quad.triangles[1][1]);
}

fn scan24() -> PathBuf {
    shared_data("dtu-scan24-monosdf")
}

#[test]
fn scan24_cameras_see_the_unit_sphere_centre() {
    let dir = scan24();
    assert!(is_monosdf_scan(&dir));
    let (scan, normals) = read_monosdf_scan(
        &dir,
        &DtuReadOptions {
            load_images: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(scan.name, "dtu-scan24-monosdf");
    // dtu-scan24-monosdf/SOURCE.md: 49 views, the normals of the 25 even ones.
    assert_eq!((scan.cameras.len(), normals.len()), (49, 49));
    assert!(scan.masks.is_empty() && scan.images.is_empty());
    // View 0's capture K (SOURCE.md) cropped and scaled by 0.32.
    let k = scan.cameras[0].intrinsics;
    let want = [
        0.32 * 2892.33,
        0.32 * 2883.18,
        0.32 * (823.21 - 200.0 + 0.5) - 0.5,
        0.32 * (619.07 + 0.5) - 0.5,
    ];
    for (got, want) in [k.fx, k.fy, k.cx, k.cy].into_iter().zip(want) {
        assert!((got - want).abs() < 0.01, "{k:?}");
    }
    // The origin of the unit sphere (the object's centre) projects into
    // every image, near its centre.
    let mut worst = (0, 0.0);
    for (i, cam) in scan.cameras.iter().enumerate() {
        assert_eq!((cam.width, cam.height), (384, 384));
        let (p, depth) = cam.project([0.0; 3]).unwrap();
        let off = ((p[0] - 191.5).powi(2) + (p[1] - 191.5).powi(2)).sqrt();
        if i == 0 {
            eprintln!(
                "view 0: origin at ({:.2}, {:.2}), depth {depth:.3}",
                p[0], p[1]
            );
        }
        if off > worst.1 {
            worst = (i, off);
        }
        assert!(
            (0.0..384.0).contains(&p[0]) && (0.0..384.0).contains(&p[1]),
            "view {i}: {p:?}"
        );
    }
    eprintln!(
        "farthest from the centre: view {} at {:.1} px",
        worst.0, worst.1
    );
    // A crop offset off by its 200 columns would move it 64 px.
    assert!(worst.1 < 20.0, "{worst:?}");
    // Normals for the even views only (the shared copy).
    for (i, m) in normals.iter().enumerate() {
        assert_eq!(m.is_some(), i % 2 == 0, "view {i}");
    }
}

#[test]
fn scan24_view0_normals_face_the_camera() {
    let (scan, normals) = read_monosdf_scan(&scan24(), &DtuReadOptions::default()).unwrap();
    assert_eq!(scan.images.len(), 49);
    assert_eq!(scan.images[0].size(), (384, 384));
    assert!(scan.images[0]
        .as_slice()
        .iter()
        .flatten()
        .all(|v| (0.0..=1.0).contains(v)));
    let m = normals[0].as_ref().unwrap();
    assert_eq!(m.size(), (384, 384));
    let mut mean = [0.0; 3];
    let mut count = 0;
    for v in m.as_slice() {
        if v[0].is_finite() {
            assert!((norm3(*v) - 1.0).abs() < 1e-9);
            (0..3).for_each(|k| mean[k] += v[k]);
            count += 1;
        }
    }
    // Omnidata's lengths on view 0 lie in 0.54 .. 1.27 (`a = np.load('000000_normal.npy')
    // * 2 - 1; np.linalg.norm(a, axis=0)`: min 0.5425, max 1.2654): no pixel dropped.
    assert_eq!(count, 384 * 384);
    let mean = mean.map(|s| s / count as f64);
    eprintln!("view 0 mean normal {mean:?}");
    // The same NumPy check on the normalised vectors: mean (0.113, -0.169, -0.741)
    // (SOURCE.md quotes the unnormalised mean, (0.11, -0.17, -0.72)).
    assert!(mean[2] < -0.5, "{mean:?}");

    // Downscaled by 2: images, cameras and normals follow.
    let (half, hn) = read_monosdf_scan(
        &scan24(),
        &DtuReadOptions {
            downscale: 2,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(half.images[3].size(), (192, 192));
    assert_eq!(half.cameras[3], scan.cameras[3].downscaled(2));
    let h0 = hn[0].as_ref().unwrap();
    assert_eq!(h0.size(), (192, 192));
    let mut sum = [0.0; 3];
    for (x, y) in [(20, 30), (21, 30), (20, 31), (21, 31)] {
        (0..3).for_each(|k| sum[k] += m.at(x, y)[k]);
    }
    let want = unit_or_nan(sum);
    assert!((0..3).all(|k| (h0.at(10, 15)[k] - want[k]).abs() < 1e-12));
}
