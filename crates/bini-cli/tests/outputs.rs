//! The output-folder contract of `bini integrate`, on the sample shipped in
//! `data/sample` (160 x 120, perspective, with GT depth): which files exist,
//! what the report holds, that the depth files agree, that the mesh matches
//! the depth and faces the camera, that reruns replace the files, and that an
//! output folder colliding with an input is refused without touching it.

mod common;

use std::path::{Path, PathBuf};

use common::{bini, bini_ok, describe, finite_range, read_depth, sample, stdout_json, Scratch};
use relief_geom::{dot3, NormalFrame};

/// The files every run writes (outputs.rs of the CLI), plus `mesh.obj` with `--obj`.
const CONTRACT: [&str; 10] = [
    "depth.npy",
    "depth.exr",
    "mesh.ply",
    "mesh.obj",
    "weights_horizontal.png",
    "weights_vertical.png",
    "normals.png",
    "depth.png",
    "mesh.png",
    "report.json",
];

/// Arguments integrating the sample (normal map, mask, K.txt, GT depth) into `out`.
fn sample_args(out: &Path) -> Vec<PathBuf> {
    vec![
        "integrate".into(),
        sample("normal_map.png"),
        "--mask".into(),
        sample("mask.png"),
        "-K".into(),
        sample("K.txt"),
        "--gt-depth".into(),
        sample("depth_gt.npy"),
        "-o".into(),
        out.to_path_buf(),
    ]
}

fn with(mut args: Vec<PathBuf>, extra: &[&str]) -> Vec<PathBuf> {
    args.extend(extra.iter().map(PathBuf::from));
    args
}

/// Names in `dir` starting with '.' (staging folders, temporary files).
fn hidden_entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// Sorted names of the entries of `dir`.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn f64_at(report: &serde_json::Value, pointer: &str) -> f64 {
    report
        .pointer(pointer)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("report has no number at {pointer}: {report:#}"))
}

/// Every contract file exists, nothing hidden is left over, and the report
/// (stdout and report.json, identical) holds the documented keys with values
/// that fit the sample: its size and pixel count, one component, perspective,
/// k = 2, a converged run whose energy is the last recorded one, a small MADE
/// against the GT depth and a surface whose normals reproduce the input.
#[test]
fn sample_outputs_follow_the_contract() {
    let scratch = Scratch::new("outputs");
    let out = scratch.join("out");
    let run = bini_ok(with(
        sample_args(&out),
        &["--obj", "--gltf", "--json", "-q"],
    ));
    let report = stdout_json(&run);

    for name in CONTRACT {
        assert!(out.join(name).is_file(), "missing output {name}");
    }
    let glb = std::fs::read(out.join("mesh.glb")).unwrap();
    assert_eq!(&glb[..4], b"glTF", "mesh.glb is binary glTF");
    assert_eq!(
        u32::from_le_bytes([glb[8], glb[9], glb[10], glb[11]]) as usize,
        glb.len()
    );
    assert_eq!(
        hidden_entries(&out),
        Vec::<String>::new(),
        "leftover files in OUT"
    );
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        on_disk, report,
        "report.json differs from the --json stdout"
    );

    let loaded =
        relief_io::read_normal_map(&sample("normal_map.png"), NormalFrame::OpenGl, [false; 3])
            .unwrap();
    let (w, h) = loaded.normals.size();
    let mask = relief_io::read_mask(&sample("mask.png"), Some((w, h))).unwrap();
    assert_eq!(report["width"], w);
    assert_eq!(report["height"], h);
    assert_eq!(report["pixels"], mask.count());
    assert_eq!(report["components"], 1);
    assert_eq!(report["projection"], "perspective");
    assert_eq!(f64_at(&report, "/k"), 2.0);
    assert_eq!(report["converged"], true);
    let iterations = report["iterations"].as_u64().expect("iterations");
    assert!((1..=150).contains(&iterations), "iterations {iterations}");
    let energies = report["energies"].as_array().expect("energies");
    assert_eq!(energies.len() as u64, iterations);
    let energy = f64_at(&report, "/energy");
    assert!(energy.is_finite() && energy >= 0.0, "energy {energy}");
    assert_eq!(energies.last().and_then(|e| e.as_f64()), Some(energy));
    let total = f64_at(&report, "/seconds/total");
    assert!(total > 0.0 && total < 60.0, "seconds.total {total}");

    let gt = read_depth(&sample("depth_gt.npy"));
    let (lo, hi) = finite_range(gt.as_slice());
    let made = f64_at(&report, "/metrics/depth/made");
    assert!(
        made >= 0.0 && made < 1e-3 * (hi - lo),
        "MADE {made} vs GT depth range {}",
        hi - lo
    );
    let mean_deg = f64_at(&report, "/metrics/surface_vs_input_normals/mean_deg");
    assert!((0.0..1.0).contains(&mean_deg), "normal MAE {mean_deg} deg");
    let render = f64_at(&report, "/seconds/render");
    assert!(render > 0.0 && render < total, "seconds.render {render}");
    pictures_are_as_documented(&out, &mask);

    // A later run without --obj and --gltf removes their stale files.
    bini_ok(with(sample_args(&out), &["-q"]));
    assert!(!out.join("mesh.obj").exists() && !out.join("mesh.glb").exists());
    assert!(out.join("mesh.ply").is_file());
}

/// depth.png is the depth picture with its colour bar (relief_viz's layout,
/// the map at the top-left below the margin, NaN black; redrawn here from
/// the float32 depth.npy, so colours may differ by a rounding step); mesh.png holds the
/// camera view and the turned view side by side, shaded where the mesh is.
fn pictures_are_as_documented(out: &Path, mask: &relief_geom::Mask) {
    let (w, h) = mask.size();
    let depth = read_depth(&out.join("depth.npy"));
    let expected = relief_viz::depth_picture(&depth, "");
    let png = image::open(out.join("depth.png")).unwrap().to_rgb8();
    assert_eq!(
        (png.width() as usize, png.height() as usize),
        expected.size()
    );
    let layout = relief_viz::bar_layout(w, h, &relief_viz::depth_scale(&depth), "");
    assert_eq!(expected.size(), (layout.width, layout.height));
    assert!(layout.width > w + 10 && layout.height > h);
    for (c, r) in [(0, 0), (w / 2, h / 2), (w - 1, h - 1)] {
        let px = png.get_pixel(c as u32, (layout.margin + r) as u32).0;
        let want = expected.at(c, layout.margin + r);
        assert!(
            (0..3).all(|k| px[k].abs_diff(want[k]) <= 2),
            "depth.png ({c}, {r}): {px:?} vs {want:?}"
        );
        if depth.at(c, r).is_nan() {
            assert_eq!(px, [0, 0, 0]);
        }
    }

    let png = image::open(out.join("mesh.png")).unwrap().to_rgb8();
    assert_eq!(
        (png.width() as usize, png.height() as usize),
        (2 * w + relief_viz::GAP_PX, h)
    );
    let background = relief_viz::ShadedViewsParams::default().background;
    let shaded = |x0: usize| {
        (0..h)
            .flat_map(|r| (x0..x0 + w).map(move |c| (c, r)))
            .filter(|&(c, r)| png.get_pixel(c as u32, r as u32).0 != background)
            .count()
    };
    let (first, second) = (shaded(0), shaded(w + relief_viz::GAP_PX));
    // The camera view covers the mask but for pixels the rasteriser's
    // top-left rule leaves to no triangle on the mesh's border.
    let inside = mask.count();
    assert!(
        first <= inside && first as f64 > 0.9 * inside as f64,
        "{first} shaded pixels of {inside}"
    );
    assert!(second as f64 > 0.3 * inside as f64, "{second}");
    // Lit from the camera, the sample's front faces it: bright at the centre.
    let centre = png.get_pixel(w as u32 / 2, h as u32 / 2).0;
    if mask.at(w / 2, h / 2) {
        assert!(centre[0] > 128 && centre[0] == centre[1], "{centre:?}");
    }
}

/// depth.npy and depth.exr hold the same float32 values (NaN in the same
/// places); mesh.ply has one vertex (with a normal) per finite depth pixel,
/// the report's triangle count, and every face faces the camera; mesh.obj
/// has the same vertices and faces.
#[test]
fn sample_depth_and_mesh_files_agree() {
    let scratch = Scratch::new("outputs-mesh");
    let out = scratch.join("out");
    let report = stdout_json(&bini_ok(with(
        sample_args(&out),
        &["--obj", "--json", "-q"],
    )));

    let npy = read_depth(&out.join("depth.npy"));
    let exr = read_depth(&out.join("depth.exr"));
    assert_eq!(npy.size(), exr.size());
    assert_eq!(npy.size(), (160, 120));
    let mut finite = 0;
    for (i, (a, b)) in npy.as_slice().iter().zip(exr.as_slice()).enumerate() {
        assert_eq!(a.is_finite(), b.is_finite(), "pixel {i}: npy {a}, exr {b}");
        if a.is_finite() {
            assert_eq!(*a as f32, *b as f32, "pixel {i}");
            assert!(
                *a > 0.0,
                "perspective depth must be positive, pixel {i}: {a}"
            );
            finite += 1;
        }
    }
    assert_eq!(report["pixels"], finite);

    let mesh = relief_io::read_ply(&out.join("mesh.ply")).unwrap();
    assert_eq!(
        mesh.vertex_count(),
        finite,
        "one vertex per finite depth pixel"
    );
    assert_eq!(mesh.normals.len(), finite, "one vertex normal per vertex");
    assert_eq!(report["mesh"]["vertices"], finite);
    assert_eq!(report["mesh"]["triangles"], mesh.triangle_count());
    assert!(
        mesh.triangle_count() > finite,
        "a grid mesh has ~2 triangles per pixel"
    );
    for t in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangles[t].map(|i| mesh.positions[i as usize]);
        let centroid = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
        let toward_camera = centroid.map(|v| -v);
        let facing = dot3(mesh.face_normal(t), toward_camera);
        assert!(
            facing > 0.0,
            "triangle {t} faces away from the camera ({facing})"
        );
    }
    for (i, n) in mesh.normals.iter().enumerate() {
        let p = mesh.positions[i];
        assert!(
            dot3(*n, p.map(|v| -v)) > 0.0,
            "vertex normal {i} faces away"
        );
    }

    let obj = std::fs::read_to_string(out.join("mesh.obj")).unwrap();
    let count = |prefix: &str| obj.lines().filter(|l| l.starts_with(prefix)).count();
    assert_eq!(count("v "), finite, "mesh.obj vertices");
    assert_eq!(count("vn "), finite, "mesh.obj normals");
    assert_eq!(count("f "), mesh.triangle_count(), "mesh.obj faces");
}

/// Without --json, stdout is exactly one line, the summary starting "bini:"
/// (the progress bar, if any, is not on stdout).
#[test]
fn summary_is_one_line_on_stdout() {
    let scratch = Scratch::new("outputs-summary");
    let run = bini_ok(sample_args(&scratch.join("out")));
    let stdout = String::from_utf8(run.stdout.clone()).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "stdout: {stdout:?}");
    assert!(lines[0].starts_with("bini:"), "stdout: {stdout:?}");
    assert!(stdout.ends_with('\n'), "{}", describe(&run));
}

/// A second run into the same OUT replaces every file: outputs damaged after
/// the first run come back whole and equal to the first run's (the result
/// does not depend on anything but the inputs).
#[test]
fn rerun_replaces_outputs() {
    let scratch = Scratch::new("outputs-rerun");
    let out = scratch.join("out");
    let args = with(sample_args(&out), &["--json", "-q"]);
    let first = stdout_json(&bini_ok(&args));
    let depth_first = std::fs::read(out.join("depth.npy")).unwrap();
    for name in ["depth.npy", "depth.exr", "mesh.ply", "report.json"] {
        std::fs::write(out.join(name), b"damaged").unwrap();
    }
    let second = stdout_json(&bini_ok(&args));
    assert_eq!(first["iterations"], second["iterations"]);
    assert_eq!(first["energy"], second["energy"]);
    assert_eq!(std::fs::read(out.join("depth.npy")).unwrap(), depth_first);
    read_depth(&out.join("depth.exr"));
    relief_io::read_ply(&out.join("mesh.ply")).unwrap();
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(on_disk, second);
    assert_eq!(hidden_entries(&out), Vec::<String>::new());
}

/// An OUT that is the input's folder, where an output name (`normals.png`)
/// is the normal map's, is refused: non-zero exit, the input byte-identical
/// and nothing added to the folder.
#[test]
fn output_colliding_with_input_is_refused() {
    let scratch = Scratch::new("outputs-collide");
    let dir = scratch.path();
    for (from, to) in [
        ("normal_map.png", "normals.png"),
        ("mask.png", "mask.png"),
        ("K.txt", "K.txt"),
    ] {
        std::fs::copy(sample(from), dir.join(to)).unwrap();
    }
    let before = std::fs::read(dir.join("normals.png")).unwrap();
    let listing = entries(dir);
    let run = bini([
        "integrate".as_ref(),
        dir.join("normals.png").as_os_str(),
        "--mask".as_ref(),
        dir.join("mask.png").as_os_str(),
        "-K".as_ref(),
        dir.join("K.txt").as_os_str(),
        "-o".as_ref(),
        dir.as_os_str(),
        "-q".as_ref(),
    ]);
    assert!(
        !run.status.success(),
        "collision accepted: {}",
        describe(&run)
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("normals.png"), "stderr: {stderr}");
    assert_eq!(std::fs::read(dir.join("normals.png")).unwrap(), before);
    assert_eq!(entries(dir), listing, "the folder changed");
}

/// `--gt-normals` scores both the input and the integrated surface: with the
/// input itself as ground truth, the input's error is zero and the surface's
/// equals its error against the input.
#[test]
fn gt_normals_are_scored() {
    let scratch = Scratch::new("outputs-gt-normals");
    let mut args = with(
        sample_args(&scratch.join("out")),
        &["--json", "-q", "--gt-normals"],
    );
    args.push(sample("normal_map.png"));
    let report = stdout_json(&bini_ok(&args));
    let input = f64_at(&report, "/metrics/input_vs_gt_normals/mean_deg");
    assert!(input.abs() < 1e-9, "input vs itself: {input} deg");
    let surface = f64_at(&report, "/metrics/surface_vs_gt_normals/mean_deg");
    let surface_input = f64_at(&report, "/metrics/surface_vs_input_normals/mean_deg");
    assert!(
        (surface - surface_input).abs() < 1e-12,
        "{surface} vs {surface_input}"
    );
    assert!(surface < 1.0, "surface normal error {surface} deg");
}

/// Writes the orthographic bump sample into `scratch/ortho` with `bini sample`.
fn ortho_sample(scratch: &Scratch) -> PathBuf {
    let data = scratch.join("ortho");
    bini_ok([
        "sample".as_ref(),
        "--surface".as_ref(),
        "bumps".as_ref(),
        "--ortho".as_ref(),
        "-o".as_ref(),
        data.as_os_str(),
    ]);
    data
}

/// Every `--method` writes the same contract files and records itself in the
/// report; on the orthographic bump sample all recover the depth closely.
#[test]
fn every_method_writes_the_contract() {
    let scratch = Scratch::new("outputs-methods");
    let data = ortho_sample(&scratch);
    for method in ["bini", "poisson", "fc", "dct"] {
        let out = scratch.join(&format!("out-{method}"));
        let args: Vec<PathBuf> = vec![
            "integrate".into(),
            data.join("normal_map.png"),
            "--mask".into(),
            data.join("mask.png"),
            "--gt-depth".into(),
            data.join("depth_gt.npy"),
            "--method".into(),
            method.into(),
            "--obj".into(),
            "--json".into(),
            "-q".into(),
            "-o".into(),
            out.clone(),
        ];
        let report = stdout_json(&bini_ok(&args));
        assert_eq!(report["method"], method, "{report:#}");
        for name in CONTRACT {
            assert!(out.join(name).is_file(), "{method}: missing {name}");
        }
        let made = f64_at(&report, "/metrics/depth/made");
        // The sample's depth range is about 44 units; fc is the loosest (it
        // assumes a periodic surface): 0.4 there, below 0.01 for the others.
        let bound = if method == "fc" { 1.0 } else { 0.01 };
        assert!(made < bound, "{method}: MADE {made}");
    }
}

/// `bini compare` on one object folder: one JSON row per method (all four on
/// an orthographic object), the error picture written, and the same MADE as
/// `integrate` reports for BiNI.
#[test]
fn compare_runs_every_method() {
    let scratch = Scratch::new("outputs-compare");
    let data = ortho_sample(&scratch);
    let pictures = scratch.join("pictures");
    let rows = stdout_json(&bini_ok([
        "compare".as_ref(),
        data.as_os_str(),
        "--json".as_ref(),
        "-o".as_ref(),
        pictures.as_os_str(),
    ]));
    let rows = rows.as_array().expect("a JSON array");
    let methods: Vec<&str> = rows.iter().map(|r| r["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["bini", "poisson", "fc", "dct"]);
    let made = |m: &str| {
        rows.iter().find(|r| r["method"] == m).unwrap()["made"]
            .as_f64()
            .unwrap()
    };
    assert!(made("bini") < 0.01 && made("dct") < 0.01, "{rows:?}");
    assert!(pictures.join("ortho_depth_error.png").is_file());
    let single = stdout_json(&bini_ok([
        "integrate".as_ref(),
        data.join("normal_map.png").as_os_str(),
        "--mask".as_ref(),
        data.join("mask.png").as_os_str(),
        "--gt-depth".as_ref(),
        data.join("depth_gt.npy").as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        scratch.join("single").as_os_str(),
    ]));
    let integrate_made = f64_at(&single, "/metrics/depth/made");
    assert!(
        (integrate_made - made("bini")).abs() < 1e-12,
        "{integrate_made} vs {}",
        made("bini")
    );
}

/// `--method cc` also writes `pieces.png` (16-bit labels, 0 outside the
/// domain, 1 the reference piece) and `report.json`'s `cc.pieces`; a later
/// run of another method into the same folder removes the stale map.
#[test]
fn cc_writes_its_pieces_and_other_methods_remove_them() {
    let scratch = Scratch::new("outputs-cc-pieces");
    let out = scratch.join("out");
    let report = stdout_json(&bini_ok(with(
        sample_args(&out),
        &["--method", "cc", "--json", "-q"],
    )));
    let pieces = &report["cc"]["pieces"];
    let count = pieces["count"].as_u64().expect("cc.pieces.count") as u32;
    assert!(count >= 1, "{pieces:#}");
    assert_eq!(pieces["known"][0]["label"], 1, "{pieces:#}");
    let img = image::open(out.join("pieces.png")).expect("pieces.png");
    let img = img.as_luma16().expect("16-bit gray");
    let mask = relief_io::read_mask(&sample("mask.png"), None).unwrap();
    assert_eq!(
        (img.width() as usize, img.height() as usize),
        (mask.width(), mask.height())
    );
    let mut per_label = vec![0u64; count as usize + 1];
    for (i, p) in img.pixels().enumerate() {
        let l = u32::from(p.0[0]);
        assert!(l <= count, "label {l} of {count}");
        assert_eq!(l > 0, mask.as_slice()[i], "pixel {i}: label {l}");
        per_label[l as usize] += 1;
    }
    // The sample is one smooth surface: piece 1 holds nearly all of it.
    let domain: u64 = per_label[1..].iter().sum();
    assert_eq!(per_label[1], pieces["known"][0]["pixels"].as_u64().unwrap());
    assert!(per_label[1] as f64 > 0.99 * domain as f64, "{per_label:?}");
    assert_eq!(
        pieces["unknown"].as_array().map(Vec::len),
        Some(0),
        "{pieces:#}"
    );
    bini_ok(with(sample_args(&out), &["-q"]));
    assert!(!out.join("pieces.png").exists(), "stale pieces.png left");
}

/// A depth prior given as a few pixels in a CSV file (`col,row,depth`): the
/// pixels with a positive depth are used and met (`prior.agreement`), one
/// that is not (0: a perspective depth must be positive) draws a warning; a
/// pixel outside the image is refused before any output is written.
#[test]
fn a_prior_of_a_few_pixels_in_a_csv_file_is_used_and_checked() {
    let scratch = Scratch::new("outputs-prior-csv");
    let gt = read_depth(&sample("depth_gt.npy"));
    let mask = relief_io::read_mask(&sample("mask.png"), Some(gt.size())).unwrap();
    let (w, h) = gt.size();
    let inside: Vec<(usize, usize)> = [(w / 2, h / 2), (w / 2 + 7, h / 2 - 5)]
        .into_iter()
        .filter(|&(c, r)| mask.at(c, r) && gt.at(c, r).is_finite())
        .collect();
    assert_eq!(inside.len(), 2, "the sample's centre is inside its mask");
    let unused = (w / 2 - 9, h / 2 + 3);
    let mut text = String::from("col,row,depth\n");
    for &(c, r) in &inside {
        text += &format!("{c},{r},{}\n", gt.at(c, r));
    }
    text += &format!("{} {} 0 # not a depth\n", unused.0, unused.1);
    let csv = scratch.join("anchors.csv");
    std::fs::write(&csv, text).unwrap();
    let out = scratch.join("out");
    let report = stdout_json(&bini_ok(with(
        sample_args(&out),
        &[
            "--method",
            "cc",
            "--depth-prior",
            csv.to_str().unwrap(),
            "--json",
            "-q",
        ],
    )));
    assert_eq!(report["prior"]["pixels"], 2, "{:#}", report["prior"]);
    let agreement = &report["prior"]["agreement"];
    assert_eq!(agreement["pixels"], 2, "{agreement:#}");
    assert_eq!(agreement["over_tolerance"], 0, "{agreement:#}");
    let warnings: Vec<&str> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str())
        .collect();
    assert!(
        warnings
            .iter()
            .any(|w| w.starts_with("1 of 3 depth-prior pixels are not used")),
        "{warnings:?}"
    );
    // The prior places the surface: its depth at the prior pixels is the GT's.
    let depth = read_depth(&out.join("depth.npy"));
    for &(c, r) in &inside {
        let rel = depth.at(c, r) / gt.at(c, r) - 1.0;
        assert!(rel.abs() < 1e-3, "({c}, {r}): {rel:.2e}");
    }

    let bad = scratch.join("outside_image.csv");
    std::fs::write(&bad, format!("{w} 0 1.0\n")).unwrap();
    let out_bad = scratch.join("out_bad");
    let run = common::bini(with(
        sample_args(&out_bad),
        &[
            "--method",
            "cc",
            "--depth-prior",
            bad.to_str().unwrap(),
            "-q",
        ],
    ));
    assert!(!run.status.success(), "{}", describe(&run));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("outside_image.csv line 1: column") && err.contains("outside the image"),
        "{err}"
    );
    assert!(!out_bad.exists(), "an output folder was created");
}

/// Orthographic depth has no sign: a prior pixel at a negative depth counts
/// and is used (in perspective it would be skipped and reported unused).
#[test]
fn an_orthographic_prior_may_be_negative() {
    let scratch = Scratch::new("outputs-prior-ortho");
    let data = ortho_sample(&scratch);
    let gt = read_depth(&data.join("depth_gt.npy"));
    let (c, r) = (gt.width() / 2, gt.height() / 2);
    let csv = scratch.join("anchors.csv");
    std::fs::write(&csv, format!("{c} {r} {}\n", gt.at(c, r) - 1000.0)).unwrap();
    let out = scratch.join("out");
    let report = stdout_json(&bini_ok([
        "integrate".as_ref(),
        data.join("normal_map.png").as_os_str(),
        "--mask".as_ref(),
        data.join("mask.png").as_os_str(),
        "--depth-prior".as_ref(),
        csv.as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]));
    assert!(gt.at(c, r) - 1000.0 < 0.0, "the prior is negative");
    assert_eq!(report["prior"]["pixels"], 1, "{:#}", report["prior"]);
    assert_eq!(
        report["prior"]["agreement"]["pixels"], 1,
        "{:#}",
        report["prior"]
    );
    let warnings = report["warnings"].as_array().unwrap();
    assert!(
        !warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("are not used")),
        "{warnings:?}"
    );
}

/// A dense prior map (finite outside the mask too, as a sensor's depth map
/// is) counts only inside the mask: no "not used" warning; and the spectral
/// methods, which take no prior, say that they ignore it.
#[test]
fn a_dense_prior_map_counts_inside_the_mask_and_fc_says_it_ignores_priors() {
    let scratch = Scratch::new("outputs-prior-dense");
    let gt = read_depth(&sample("depth_gt.npy"));
    let (w, h) = gt.size();
    let half = scratch.join("left_half.png");
    image::GrayImage::from_fn(w as u32, h as u32, |c, _| {
        image::Luma([if (c as usize) < w / 2 { 255 } else { 0 }])
    })
    .save(&half)
    .unwrap();
    let out = scratch.join("out");
    let report = stdout_json(&bini_ok([
        "integrate".as_ref(),
        sample("normal_map.png").as_os_str(),
        "--mask".as_ref(),
        half.as_os_str(),
        "-K".as_ref(),
        sample("K.txt").as_os_str(),
        "--method".as_ref(),
        "cc".as_ref(),
        "--depth-prior".as_ref(),
        sample("depth_gt.npy").as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]));
    let inside = (w / 2) * h;
    assert_eq!(report["prior"]["pixels"], inside, "{:#}", report["prior"]);
    let warnings = report["warnings"].as_array().unwrap();
    assert!(
        !warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("are not used")),
        "{warnings:?}"
    );

    let data = ortho_sample(&scratch);
    let out_fc = scratch.join("out_fc");
    let report = stdout_json(&bini_ok([
        "integrate".as_ref(),
        data.join("normal_map.png").as_os_str(),
        "--method".as_ref(),
        "fc".as_ref(),
        "--depth-prior".as_ref(),
        data.join("depth_gt.npy").as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        out_fc.as_os_str(),
    ]));
    assert!(
        report["prior"].get("agreement").is_none(),
        "{:#}",
        report["prior"]
    );
    let warnings: Vec<&str> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str())
        .collect();
    assert_eq!(
        warnings,
        ["--method fc does not take a depth prior: --depth-prior is ignored"],
        "{warnings:?}"
    );
}
