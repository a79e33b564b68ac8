//! `recon synth diligent` and `recon diligent` end to end: DiLiGenT-style
//! renders of the Stanford bunny, Spot and a sphere, written in the DiLiGenT
//! layout, read back, turned into normals (ground truth, photometric stereo),
//! integrated with BiNI and scored. Bad inputs give clear errors and write
//! nothing.

use std::path::Path;

use serde_json::Value;

mod common;
use common::{num, ok, recon, s, shared, Scratch};

/// Bunny and Spot (and optionally a sphere) at a quarter of DiLiGenT's size.
fn synth(dir: &Path, extra: &[&str]) {
    let bunny = shared("data/stanford-bunny/stanford-bunny.obj");
    let spot = shared("data/keenan-spot/spot_triangulated.obj");
    let mut args = vec![
        "synth",
        "diligent",
        "-o",
        s(dir),
        "--mesh",
        s(&bunny),
        "--mesh",
        s(&spot),
        "--downscale",
        "4",
    ];
    args.extend_from_slice(extra);
    ok(recon(&args));
}

fn row<'a>(table: &'a Value, object: &str, source: &str) -> &'a Value {
    table["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["object"] == object && r["source"] == source)
        .unwrap_or_else(|| panic!("no row {object} / {source}"))
}

#[test]
fn bunny_and_spot_through_the_whole_pipeline() {
    let data = Scratch::new("data");
    let out = Scratch::new("out");
    synth(&data.0, &[]);
    let text = ok(recon(&[
        "diligent",
        s(&data.0),
        "--normals",
        "gt,ps,ps-robust",
        "-o",
        s(&out.0),
        "--json",
    ]));
    let table: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(table["rows"].as_array().unwrap().len(), 6);
    assert_eq!(table["means"].as_array().unwrap().len(), 3);
    for object in ["stanford-bunnyPNG", "spot_triangulatedPNG"] {
        let gt = row(&table, object, "gt");
        let ps = row(&table, object, "ps");
        let robust = row(&table, object, "ps-robust");
        println!("{object}: gt {gt}\nps {ps}\nps-robust {robust}");
        // Ground truth round-trips through Normal_gt.mat exactly.
        assert!(num(gt, "mae_deg") < 1e-6 && num(gt, "n_rmse") < 1e-8);
        // BiNI on the GT normals: the depth error is what self-occlusion
        // jumps leave (a few mm on a ~130 mm object at 1500 mm), and the
        // integrated surface's normals stay close to the GT.
        assert!(num(gt, "made_mm") < 8.0, "gt MADE {}", num(gt, "made_mm"));
        assert!(num(gt, "surface_mae_deg") < 4.0);
        // Photometric stereo is measurably worse than GT, but bounded; the
        // robust variant beats plain least squares on shadowed meshes.
        for r in [ps, robust] {
            assert!(num(r, "mae_deg") > 0.5 && num(r, "mae_deg") < 6.0, "{r}");
            assert!(num(r, "surface_mae_deg") > num(gt, "surface_mae_deg"));
            assert!(num(r, "d_rmse_m") < 3.0 * num(gt, "d_rmse_m"), "{r}");
            assert!(num(r, "made_mm") < 20.0, "{r}");
        }
        assert!(num(robust, "mae_deg") < 0.85 * num(ps, "mae_deg"));
        // The output contract, per source and object.
        for source in ["gt", "ps", "ps-robust"] {
            for f in [
                "normals.npy",
                "normals.png",
                "error.png",
                "depth.npy",
                "mesh.ply",
                "report.json",
            ] {
                let p = out.0.join(source).join(object).join(f);
                assert!(p.is_file(), "missing {}", p.display());
            }
        }
    }
    // The GT row is what BiNI makes of the renderer's normals in memory:
    // the DiLiGenT files (Normal_gt.mat, mask, K.txt, depth_gt.npy) lose
    // nothing that matters on the way.
    let mesh = relief_io::read_obj(&shared("data/stanford-bunny/stanford-bunny.obj")).unwrap();
    let (k, w, h) = relief_synth::diligent_camera_downscaled(4);
    let pose = relief_synth::fit_to_view(
        &mesh,
        &k,
        w,
        h,
        relief_synth::DILIGENT_OBJECT_DEPTH_MM,
        0.8,
        relief_synth::CAMERA_FROM_Y_UP,
    );
    let scene = relief_synth::PhotometricScene::from_mesh(
        &mesh,
        &pose,
        &k,
        w,
        h,
        relief_synth::Shading::Smooth,
    );
    let direct = relief_bini::integrate(
        &scene.normals,
        &scene.mask,
        &relief_geom::Projection::Perspective(k),
        &relief_bini::BiniParams::default(),
    )
    .unwrap();
    let made = relief_metrics::bini_made(&direct.depth, &scene.depth).unwrap();
    let via_files = num(row(&table, "stanford-bunnyPNG", "gt"), "made_mm");
    println!("bunny, GT normals: MADE {via_files} mm via the files, {made} mm in memory");
    assert!(
        (via_files - made).abs() < 1e-3 * made,
        "{via_files} vs {made}"
    );

    // The mean rows average the objects.
    let mean = table["means"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["source"] == "ps")
        .unwrap();
    let expected = (num(row(&table, "stanford-bunnyPNG", "ps"), "mae_deg")
        + num(row(&table, "spot_triangulatedPNG", "ps"), "mae_deg"))
        / 2.0;
    assert!((num(mean, "mae_deg") - expected).abs() < 1e-12);

    // Normals written by one run are a files: source for the next, and score
    // the same (float32 storage).
    let again = Scratch::new("again");
    let files = format!("files:{}", s(&out.0.join("ps-robust")));
    let text = ok(recon(&[
        "diligent",
        s(&data.0),
        "--normals",
        &files,
        "-o",
        s(&again.0),
        "--json",
    ]));
    let t2: Value = serde_json::from_str(&text).unwrap();
    for object in ["stanford-bunnyPNG", "spot_triangulatedPNG"] {
        let a = num(row(&table, object, "ps-robust"), "mae_deg");
        let b = num(row(&t2, object, "files-ps-robust"), "mae_deg");
        assert!((a - b).abs() < 1e-3, "{object}: {a} vs {b}");
        // One source: OUT/<object>/.
        assert!(again.0.join(object).join("depth.npy").is_file());
        // Pixels photometric stereo left without a normal are zeros in the
        // file, and stay uncovered when it is read back.
        let cover = num(row(&table, object, "ps-robust"), "coverage");
        assert!(cover > 0.99, "{cover}");
        assert_eq!(num(row(&t2, object, "files-ps-robust"), "coverage"), cover);
    }
    // Two file sources keep their own rows, means and folders.
    let both = Scratch::new("both");
    let gt_files = format!("files:{}", s(&out.0.join("gt")));
    let t3: Value = serde_json::from_str(&ok(recon(&[
        "diligent",
        s(&data.0),
        "--normals",
        &format!("{files},{gt_files},{files}"),
        "-o",
        s(&both.0),
        "--json",
    ])))
    .unwrap();
    let means: Vec<&str> = t3["means"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["source"].as_str().unwrap())
        .collect();
    assert_eq!(means, ["files-ps-robust", "files-gt"]);
    assert!(num(row(&t3, "stanford-bunnyPNG", "files-gt"), "mae_deg") < 1e-3);
    assert!(both
        .0
        .join("files-gt/stanford-bunnyPNG/normals.npy")
        .is_file());
}

#[test]
fn the_top_of_a_sphere_points_up_in_the_image() {
    let data = Scratch::new("frames");
    let out = Scratch::new("frames-out");
    ok(recon(&[
        "synth",
        "diligent",
        "-o",
        s(&data.0),
        "--surface",
        "sphere",
        "--downscale",
        "4",
        "--lights",
        "24",
    ]));
    let object = relief_io::read_diligent_object(&data.0.join("spherePNG")).unwrap();
    let gt = object.normals_gt.as_ref().unwrap();
    let (w, h) = object.mask.size();
    let top = (0..h)
        .find(|&r| (0..w).any(|c| object.mask.at(c, r)))
        .unwrap();
    let bottom = (0..h)
        .rev()
        .find(|&r| (0..w).any(|c| object.mask.at(c, r)))
        .unwrap();
    let mid = |r: usize| {
        let cols: Vec<usize> = (0..w).filter(|&c| object.mask.at(c, r)).collect();
        cols[cols.len() / 2]
    };
    // Camera frame: y down, so "up in the image" is y < 0.
    let n_top = gt.at(mid(top), top);
    let n_bottom = gt.at(mid(bottom), bottom);
    assert!(n_top[1] < -0.5, "top normal {n_top:?}");
    assert!(n_bottom[1] > 0.5, "bottom normal {n_bottom:?}");
    // The lights read back are on the camera side (z < 0 in the camera frame).
    assert!(object.light_directions.iter().all(|l| l[2] < 0.0));
    // Photometric stereo recovers it, and the normals.npy written is in
    // DiLiGenT's frame: y up, so +y at the top.
    ok(recon(&[
        "diligent",
        s(&data.0),
        "--normals",
        "ps-robust",
        "-o",
        s(&out.0),
    ]));
    let bytes = std::fs::read(out.0.join("spherePNG").join("normals.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[h as u64, w as u64, 3]);
    let v: Vec<f32> = npy.into_vec().unwrap();
    let at = |c: usize, r: usize| [0, 1, 2].map(|k| v[(r * w + c) * 3 + k]);
    assert!(at(mid(top), top)[1] > 0.5, "{:?}", at(mid(top), top));
    assert!(at(mid(top), top)[2] > 0.0, "faces the camera");
    assert_eq!(at(0, 0), [0.0; 3], "zeros outside the mask");
}

/// One object folder to break, and the command that must then fail.
fn broken(tag: &str, damage: impl Fn(&Path)) -> (String, Scratch) {
    let data = Scratch::new(tag);
    ok(recon(&[
        "synth",
        "diligent",
        "-o",
        s(&data.0),
        "--surface",
        "sphere",
        "--downscale",
        "8",
        "--lights",
        "12",
    ]));
    let object = data.0.join("spherePNG");
    damage(&object);
    let out = data.0.join("out");
    let run = recon(&["diligent", s(&object), "-o", s(&out)]);
    assert!(!run.status.success(), "{tag}: recon accepted broken input");
    assert!(!out.exists(), "{tag}: something was written");
    (String::from_utf8_lossy(&run.stderr).into_owned(), data)
}

#[test]
fn bad_inputs_are_clear_errors_and_write_nothing() {
    let (e, _d) = broken("lights95", |dir| {
        let p = dir.join("light_directions.txt");
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        std::fs::write(&p, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    });
    assert!(
        e.contains("11") && e.contains("12") && e.contains("light_directions.txt"),
        "{e}"
    );

    let (e, _d) = broken("8bit", |dir| {
        let p = dir.join("003.png");
        let img = image::open(&p).unwrap().to_rgb8();
        img.save(&p).unwrap();
    });
    assert!(e.contains("003.png") && e.contains("16-bit"), "{e}");

    let (e, _d) = broken("nomask", |dir| {
        std::fs::remove_file(dir.join("mask.png")).unwrap()
    });
    assert!(e.contains("mask.png"), "{e}");

    let (e, _d) = broken("v73", |dir| {
        // A MATLAB v7.3 file: text header, then an HDF5 superblock at 512.
        let mut bytes = vec![b' '; 512];
        let head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 .";
        bytes[..head.len()].copy_from_slice(head);
        bytes[124..128].copy_from_slice(&[0x00, 0x02, b'I', b'M']);
        bytes.extend_from_slice(b"\x89HDF\r\n\x1a\n");
        bytes.extend_from_slice(&[0u8; 64]);
        std::fs::write(dir.join("Normal_gt.mat"), bytes).unwrap();
    });
    assert!(e.contains("7.3") && e.contains("Normal_gt.mat"), "{e}");
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn synth_mesh_reads_gltf_as_it_reads_the_same_obj() {
    // Spot written as binary glTF by relief's writer, with the OBJ's y-up
    // coordinates as the file's: write_glb turns (x, y, z) into
    // (x, -y, -z), so it is given the OBJ's vertices turned so already.
    let obj = shared("data/keenan-spot/spot_triangulated.obj");
    let spot = relief_io::read_obj(&obj).unwrap();
    let turned = relief_geom::TriMesh {
        positions: spot
            .positions
            .iter()
            .map(|p| [p[0], -p[1], -p[2]])
            .collect(),
        ..spot.clone()
    };
    let meshes = Scratch::new("gltf-mesh");
    let glb = meshes.0.join("spot_triangulated.glb");
    relief_io::write_glb(&glb, &turned).unwrap();
    let read = relief_io::read_mesh(&glb).unwrap();
    assert_eq!(read.triangles, spot.triangles);
    for (a, b) in read.positions.iter().zip(&spot.positions) {
        // f32 in the file.
        assert!((0..3).all(|k| (a[k] - b[k]).abs() <= 1e-6 * b[k].abs().max(1.0)));
    }
    let from_obj = Scratch::new("synth-obj");
    let from_glb = Scratch::new("synth-glb");
    for (dir, mesh) in [(&from_obj, &obj), (&from_glb, &glb)] {
        ok(recon(&[
            "synth",
            "diligent",
            "-o",
            s(&dir.0),
            "--mesh",
            s(mesh),
            "--downscale",
            "8",
        ]));
    }
    let files = files_under(&from_obj.0);
    assert_eq!(files, files_under(&from_glb.0));
    assert!(
        files.iter().any(|f| f.ends_with("Normal_gt.mat")),
        "{files:?}"
    );
    // The renders agree to f32 rounding of the vertices: same mask, normals
    // within 1e-4 (the MAT file holds f64).
    let mask = |d: &Path| std::fs::read(d.join("spot_triangulatedPNG/mask.png")).unwrap();
    assert_eq!(mask(&from_obj.0), mask(&from_glb.0));
    let normals = |d: &Path| {
        relief_io::read_mat_array(&d.join("spot_triangulatedPNG/Normal_gt.mat"), None)
            .unwrap()
            .data
    };
    let (a, b) = (normals(&from_obj.0), normals(&from_glb.0));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "largest normal difference {worst}");
}

/// `recon bench render` renders Spot with a few lights and prints one line
/// with the three medians; a light count outside DiLiGenT's 96 is refused.
#[test]
fn bench_render_prints_its_timings_and_refuses_bad_light_counts() {
    let spot = shared("data/keenan-spot/spot_triangulated.obj");
    let out = ok(recon(&[
        "bench",
        "render",
        "--mesh",
        s(&spot),
        "--lights",
        "2",
        "--repeats",
        "1",
    ]));
    let line = out
        .lines()
        .find(|l| l.starts_with("recon bench render:"))
        .unwrap_or_else(|| panic!("no timing line in {out}"));
    assert!(
        line.contains("612 x 512") && line.contains("2 lights"),
        "{line}"
    );
    for key in ["rasterise", "with cast shadows", "without"] {
        assert!(line.contains(key), "{key} missing: {line}");
    }
    let pixels: usize = line
        .split(", ")
        .find_map(|part| part.strip_suffix(" mask pixels"))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no pixel count in {line}"));
    assert!(
        pixels > 10_000,
        "Spot fills 0.8 of the view: {pixels} pixels"
    );
    let err = common::fails(recon(&[
        "bench",
        "render",
        "--mesh",
        s(&spot),
        "--lights",
        "97",
    ]));
    assert!(err.contains("--lights must be 1-96"), "{err}");
}
