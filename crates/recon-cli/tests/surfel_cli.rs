//! `recon dtu` (2D Gaussian surfels) and `recon render` end to end on tiny
//! synthetic DTU-style scans: the outputs and the report, determinism across
//! thread counts, bit-for-bit resume, scans without masks, the normal prior's
//! source, and bad inputs that must fail with one clear line and write
//! nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{fails, num, ok, recon, s, Scratch};

/// The synthetic scan number, and the training options that keep a run at a
/// few seconds on two cores (8 views of 80 x 60, 2000 surfels, 20 steps).
const SCAN: &str = "1";
const TINY: [&str; 5] = ["--iterations", "20", "--init-points", "2000", "-q"];
const VIEWS: usize = 8;
const WIDTH: u32 = 80;
const HEIGHT: u32 = 60;

/// A tiny synthetic scan (sphere, scan 1) with evaluation files under `dir`.
fn synth(dir: &Path) {
    ok(recon(&[
        "synth",
        "dtu",
        "-o",
        s(dir),
        "--width",
        "80",
        "--height",
        "60",
        "--views",
        "8",
        "--scan",
        SCAN,
        "--gt-spacing-mm",
        "4",
    ]));
}

/// `recon dtu` of the scan under `data` into `out` with `extra` options and
/// the environment `env`.
fn dtu(data: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    dtu_command(data, out, extra, env)
        .output()
        .expect("recon runs")
}

fn dtu_command(data: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_recon"));
    c.args(["dtu", "--data-dir", s(data), "--scan", SCAN, "-o", s(out)])
        .args(extra)
        .envs(env.iter().copied());
    c
}

/// The tiny training run's options followed by `more`.
fn tiny(more: &[&'static str]) -> Vec<&'static str> {
    TINY.iter().chain(more).copied().collect()
}

fn report(out: &Path) -> Value {
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The single line of stderr of a failed run (panics when there are more,
/// or when it is not the binary's error line).
fn one_line(stderr: &str) -> &str {
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one error line expected:\n{stderr}");
    assert!(lines[0].starts_with("recon: error: "), "{stderr}");
    lines[0]
}

/// A run that must fail with one line naming all of `words`, and leave
/// `out` uncreated.
fn refused(run: Output, out: &Path, words: &[&str]) -> String {
    let e = fails(run);
    let line = one_line(&e).to_string();
    for w in words {
        assert!(line.contains(w), "{w:?} missing in: {line}");
    }
    assert!(!out.exists(), "{} was created", out.display());
    line
}

/// Copies the folder `from` to `to` (files and sub-folders).
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// The `.npz` archive at `path` rewritten without the array `name`.
fn drop_npz_array(path: &Path, name: &str) {
    use npyz::WriterBuilder;
    let mut archive = npyz::npz::NpzArchive::open(path).unwrap();
    let names: Vec<String> = archive.array_names().map(str::to_string).collect();
    let mut arrays = Vec::new();
    for n in names.iter().filter(|n| *n != name) {
        let a = archive.by_name(n).unwrap().unwrap();
        let shape = a.shape().to_vec();
        arrays.push((n.clone(), shape, a.into_vec::<f64>().unwrap()));
    }
    assert_eq!(arrays.len() + 1, names.len(), "{name} was in the archive");
    let mut npz = npyz::npz::NpzWriter::new(std::io::Cursor::new(Vec::new()));
    for (n, shape, data) in &arrays {
        let mut w = npz
            .array::<f64>(n, Default::default())
            .unwrap()
            .default_dtype()
            .shape(shape)
            .begin_nd()
            .unwrap();
        w.extend(data.iter().copied()).unwrap();
        w.finish().unwrap();
    }
    let bytes = npz.zip_writer().finish().unwrap().into_inner();
    std::fs::write(path, bytes).unwrap();
}

/// The PNG files of a folder, sorted.
fn pngs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    v.sort();
    v
}

#[test]
fn dtu_writes_mesh_splats_report_renders_and_checkpoint() {
    let dir = Scratch::new("surfel-e2e");
    let data = dir.0.join("data");
    synth(&data);
    let out = dir.0.join("out");
    let t = Instant::now();
    let run = dtu(&data, &out, &TINY, &[]);
    let summary = ok(run);
    println!("{summary} ({:.1} s)", t.elapsed().as_secs_f64());
    assert!(summary.contains("surfels") && summary.contains("chamfer"));

    let r = report(&out);
    println!("{r}");
    for key in [
        "iterations",
        "seconds_training",
        "seconds_per_iteration",
        "surfels",
        "final_loss",
        "psnr_training_views",
        "normal_prior",
        "dtu",
    ] {
        assert!(r.get(key).is_some(), "{key} missing in {r}");
    }
    assert_eq!(r["iterations"].as_u64(), Some(20));
    assert_eq!(r["resumed_from"].as_u64(), Some(0));
    assert_eq!(r["masks"], Value::Bool(true));
    let training = num(&r, "seconds_training");
    let per_it = num(&r, "seconds_per_iteration");
    assert!(training > 0.0 && per_it > 0.0);
    assert!(
        (per_it * 20.0 - training).abs() <= 1e-9 * training.max(1.0),
        "{r}"
    );
    // 20 steps on 8 views of a lit sphere: well above noise, and finite losses.
    let psnr = num(&r, "psnr_training_views");
    assert!((10.0..60.0).contains(&psnr), "PSNR {psnr} dB");
    let total = num(&r["final_loss"], "total");
    assert!(total.is_finite() && total > 0.0, "{r}");
    // The synthetic scan carries Points/ and ObsMask/: the mesh is scored.
    let dtu = &r["dtu"];
    assert!(dtu.is_object(), "dtu: {dtu}");
    let chamfer = num(dtu, "chamfer");
    let (acc, comp) = (num(dtu, "accuracy"), num(dtu, "completeness"));
    assert!(chamfer.is_finite() && chamfer > 0.0, "{dtu}");
    assert!((chamfer - (acc + comp) / 2.0).abs() < 1e-9, "{dtu}");
    // The sphere has a 100 mm radius; a 20-step fit is within a few cm (9 mm now).
    assert!(chamfer < 50.0, "chamfer {chamfer} mm");

    let mesh = relief_io::read_ply(&out.join("mesh.ply")).unwrap();
    assert!(!mesh.triangles.is_empty());
    assert_eq!(
        mesh.triangles.len() as u64,
        r["mesh_triangles"].as_u64().unwrap()
    );
    let cloud = relief_io::read_splat_ply(&out.join("point_cloud.ply")).unwrap();
    let surfels = r["surfels"].as_u64().unwrap();
    assert!(surfels > 0);
    assert_eq!(cloud.len() as u64, surfels);

    let renders = pngs(&out.join("renders"));
    assert!(!renders.is_empty(), "no renders");
    for p in &renders {
        let img = image::open(p).unwrap();
        if p.to_string_lossy().ends_with("_depth.png") {
            // The depth picture: the view-sized map with a labelled colour
            // bar to its right (relief_viz's layout; the height does not
            // depend on the labels).
            let layout = relief_viz::ColourBarLayout::new(WIDTH as usize, HEIGHT as usize, 0);
            assert_eq!(img.height() as usize, layout.height, "{}", p.display());
            assert!(img.width() as usize > layout.width, "{}", p.display());
            continue;
        }
        assert_eq!(
            (img.width(), img.height()),
            (WIDTH, HEIGHT),
            "{}",
            p.display()
        );
    }
    assert!(renders
        .iter()
        .any(|p| p.to_string_lossy().ends_with("_depth.png")));
    assert!(renders
        .iter()
        .any(|p| p.to_string_lossy().ends_with("_rgb.png")));
    let ckpt = std::fs::metadata(out.join("checkpoint.bin")).unwrap();
    assert!(ckpt.len() > 0);

    // The splats render again with the scan's camera.
    let view = dir.0.join("view3");
    ok(recon(&[
        "render",
        s(&out.join("point_cloud.ply")),
        "--data-dir",
        s(&data),
        "--scan",
        SCAN,
        "--view",
        "3",
        "-o",
        s(&view),
    ]));
    let rgb = image::open(view.join("rgb.png")).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (WIDTH, HEIGHT));
    for f in ["alpha.npy", "depth.npy", "normal.npy"] {
        assert!(view.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn dtu_is_deterministic_across_thread_counts() {
    let dir = Scratch::new("surfel-threads");
    let data = dir.0.join("data");
    synth(&data);
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.0.join(format!("t{threads}"));
        ok(dtu(&data, &out, &TINY, &[("RAYON_NUM_THREADS", threads)]));
        outs.push(out);
    }
    for f in ["mesh.ply", "point_cloud.ply"] {
        let a = std::fs::read(outs[0].join(f)).unwrap();
        let b = std::fs::read(outs[1].join(f)).unwrap();
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
}

#[test]
fn resume_continues_bit_for_bit() {
    let dir = Scratch::new("surfel-resume");
    let data = dir.0.join("data");
    synth(&data);
    let a = dir.0.join("a");
    ok(dtu(&data, &a, &TINY, &[]));

    // The schedule scales with --iterations, so the interrupted run must
    // have the same options: start the 20-step run, checkpointing every 5,
    // and kill it when the first checkpoint lands (writes are atomic).
    let b = dir.0.join("b");
    let mut child = dtu_command(&data, &b, &tiny(&["--checkpoint-every", "5"]), &[])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ckpt = b.join("checkpoint.bin");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if ckpt.exists() {
            child.kill().unwrap();
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint was seen"
        );
        assert!(Instant::now() < deadline, "no checkpoint after 60 s");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.wait().unwrap();
    assert!(!b.join("report.json").exists(), "killed too late");

    ok(dtu(&data, &b, &tiny(&["--resume"]), &[]));
    let rb = report(&b);
    let from = rb["resumed_from"].as_u64().unwrap();
    assert!(
        from > 0 && from < 20 && from.is_multiple_of(5),
        "resumed from {from}"
    );
    println!("resumed from iteration {from}");
    for f in ["point_cloud.ply", "mesh.ply"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(
            x == y,
            "{f}: resumed at {from} differs from the straight run"
        );
    }
    assert_eq!(report(&a)["surfels"], rb["surfels"]);
}

#[test]
fn resume_with_other_iterations_is_refused_or_exact() {
    let dir = Scratch::new("surfel-resume-iters");
    let data = dir.0.join("data");
    synth(&data);
    let a = dir.0.join("a");
    ok(dtu(&data, &a, &TINY, &[]));
    let b = dir.0.join("b");
    // The 10-step run may fail at scoring (see the scoring test); its
    // checkpoint at 10 is written either way.
    let _ = dtu(
        &data,
        &b,
        &["--iterations", "10", "--init-points", "2000", "-q"],
        &[],
    );
    assert!(b.join("checkpoint.bin").is_file());
    let run = dtu(&data, &b, &tiny(&["--resume"]), &[]);
    if run.status.success() {
        let x = std::fs::read(a.join("point_cloud.ply")).unwrap();
        let y = std::fs::read(b.join("point_cloud.ply")).unwrap();
        assert!(x == y, "resumed with other options and differs");
    } else {
        let e = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(
            e.contains("--iterations") && e.contains("checkpoint"),
            "{e}"
        );
    }
}

#[test]
fn resume_on_another_scan_is_an_error_not_a_panic() {
    let dir = Scratch::new("surfel-resume-scan");
    let data = dir.0.join("data");
    synth(&data);
    let out = dir.0.join("out");
    ok(dtu(&data, &out, &TINY, &[]));
    let other = dir.0.join("other");
    ok(recon(&[
        "synth",
        "dtu",
        "-o",
        s(&other),
        "--width",
        "64",
        "--height",
        "48",
        "--views",
        "6",
        "--scan",
        SCAN,
        "--gt-spacing-mm",
        "4",
    ]));
    let run = dtu(
        &other,
        &out,
        &[
            "--resume",
            "--iterations",
            "30",
            "--init-points",
            "2000",
            "-q",
        ],
        &[],
    );
    assert_ne!(run.status.code(), Some(101), "panicked");
    let e = fails(run);
    assert!(e.contains("checkpoint.bin"), "{e}");
}

#[test]
fn a_mesh_outside_the_observable_voxels_still_gets_a_report() {
    let dir = Scratch::new("surfel-unscored");
    let data = dir.0.join("data");
    synth(&data);
    let out = dir.0.join("out");
    let run = dtu(
        &data,
        &out,
        &["--iterations", "2", "--init-points", "200", "-q"],
        &[],
    );
    ok(run);
    assert!(out.join("report.json").is_file());
}

#[test]
fn an_output_inside_the_scan_is_refused_every_time() {
    let dir = Scratch::new("surfel-inside");
    let data = dir.0.join("data");
    synth(&data);
    let inside = data.join("scan1").join("out");
    let e = fails(dtu(&data, &inside, &TINY, &[]));
    assert!(e.contains("refusing to write into the data"), "{e}");
    assert!(!inside.exists());
}

#[test]
fn dtu_refuses_bad_input_with_one_line_and_writes_nothing() {
    let dir = Scratch::new("surfel-bad");
    let data = dir.0.join("data");
    synth(&data);
    let scan = data.join("scan1");
    let out = dir.0.join("never");
    let quick = ["--iterations", "2", "--init-points", "200", "-q"];

    // No scan under --data-dir: say how to make one.
    let empty = dir.0.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        dtu(&empty, &out, &quick, &[]),
        &out,
        &["no DTU scan 1", "recon synth dtu", s(&empty)],
    );

    // A --normals folder with one map too few.
    let seven = dir.0.join("seven");
    copy_dir(&scan.join("normal_pred"), &seven);
    std::fs::remove_file(seven.join("007.npy")).unwrap();
    let mut args = quick.to_vec();
    args.extend(["--normals", s(&seven)]);
    refused(
        dtu(&data, &out, &args, &[]),
        &out,
        &["7", "8 views", s(&seven)],
    );

    // A --normals folder of square maps for 4:3 views.
    let square = dir.0.join("square");
    std::fs::create_dir_all(&square).unwrap();
    let map = relief_geom::Grid::filled(60, 60, [0.0, 0.0, 1.0]);
    for v in 0..VIEWS {
        relief_io::write_npy_normals_f32(&square.join(format!("{v:03}.npy")), &map).unwrap();
    }
    let mut args = quick.to_vec();
    args.extend(["--normals", s(&square)]);
    refused(
        dtu(&data, &out, &args, &[]),
        &out,
        &["aspect", "60 x 60", "80 x 60", s(&square)],
    );

    // cameras.npz without world_mat_3.
    let nocam = dir.0.join("nocam");
    copy_dir(&scan, &nocam);
    drop_npz_array(&nocam.join("cameras.npz"), "world_mat_3");
    refused(
        dtu(&nocam, &out, &quick, &[]),
        &out,
        &["world_mat_3", s(&nocam.join("cameras.npz"))],
    );

    // Nine images (and masks) for eight cameras.
    let nine = dir.0.join("nine");
    copy_dir(&scan, &nine);
    std::fs::copy(nine.join("image/000007.png"), nine.join("image/000008.png")).unwrap();
    std::fs::copy(nine.join("mask/007.png"), nine.join("mask/008.png")).unwrap();
    refused(
        dtu(&nine, &out, &quick, &[]),
        &out,
        &["world_mat_8", "9 images", s(&nine.join("cameras.npz"))],
    );
}

/// 64 small surfels on a sphere of radius 0.5 about the origin (the scan's
/// unit-sphere frame), facing outwards, half opaque, mid grey.
fn small_cloud() -> relief_io::SplatCloud {
    let mut c = relief_io::SplatCloud::default();
    for i in 0..64 {
        let (theta, phi) = (0.3 + 0.04 * i as f32, 0.7 * i as f32);
        let n = [
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        ];
        c.positions.push(n.map(|v| 0.5 * v));
        c.normals.push(n);
        c.f_dc.push([0.0; 3]);
        c.opacity_logit.push(0.0);
        c.log_scales.push([-3.0, -3.0]);
        c.rotations_wxyz.push([1.0, 0.0, 0.0, 0.0]);
    }
    c
}

#[test]
fn render_refuses_bad_input_with_one_line_and_writes_nothing() {
    let dir = Scratch::new("surfel-render-bad");
    let data = dir.0.join("data");
    synth(&data);
    let out = dir.0.join("never");
    let render = |scene: &Path, view: &str| {
        recon(&[
            "render",
            s(scene),
            "--data-dir",
            s(&data),
            "--scan",
            SCAN,
            "--view",
            view,
            "-o",
            s(&out),
        ])
    };

    // A splat PLY cut inside its header, and one cut inside its vertices.
    let full_ply = dir.0.join("splats.ply");
    relief_io::write_splat_ply(&full_ply, &small_cloud()).unwrap();
    let full = std::fs::read(&full_ply).unwrap();
    let header = dir.0.join("header_cut.ply");
    std::fs::write(&header, &full[..200]).unwrap();
    refused(render(&header, "0"), &out, &["truncated", s(&header)]);
    let body = dir.0.join("body_cut.ply");
    std::fs::write(&body, &full[..full.len() - 100]).unwrap();
    refused(render(&body, "0"), &out, &["truncated", s(&body)]);

    // A text file.
    let text = dir.0.join("notes.ply");
    std::fs::write(&text, "these are not splats\n").unwrap();
    refused(render(&text, "0"), &out, &["not a PLY", s(&text)]);

    // A view the scan does not have: name the range.
    let line = refused(render(&full_ply, "99"), &out, &["99", s(&data)]);
    assert!(
        ["0..8", "0..=7", "0 to 7", "0-7"]
            .iter()
            .any(|r| line.contains(r)),
        "no view range in: {line}"
    );
}

#[test]
fn a_scan_without_masks_trains_on_whole_images_unscored() {
    let dir = Scratch::new("surfel-nomask");
    let data = dir.0.join("data");
    synth(&data);
    std::fs::remove_dir_all(data.join("scan1/mask")).unwrap();
    let out = dir.0.join("out");
    let run = dtu(&data, &out, &TINY, &[]);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    ok(run);
    assert!(stderr.contains("no masks"), "{stderr}");
    let r = report(&out);
    assert_eq!(r["masks"], Value::Bool(false), "{r}");
    assert!(r["dtu"].is_null(), "{r}");
    assert!(r["surfels"].as_u64().unwrap() > 0);
    let mesh = relief_io::read_ply(&out.join("mesh.ply")).unwrap();
    assert!(!mesh.triangles.is_empty());
}

/// The first stderr line of `recon dtu` on `data` with `extra`, then the
/// process is killed (the preset's training is minutes long).
fn first_line(data: &Path, out: &Path, extra: &[&str]) -> String {
    use std::io::BufRead;
    let mut child = dtu_command(data, out, extra, &[])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("recon runs");
    let mut line = String::new();
    std::io::BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    line
}

#[test]
fn the_preset_trains_7000_iterations_with_masks_and_3000_without() {
    let dir = Scratch::new("surfel-preset");
    let data = dir.0.join("data");
    synth(&data);
    let masked = first_line(&data, &dir.0.join("a"), &["--init-points", "2000", "-q"]);
    assert!(
        masked.contains("; 7000 iterations (the preset)"),
        "{masked}"
    );
    let chosen = first_line(&data, &dir.0.join("b"), &tiny(&[]));
    assert!(chosen.trim_end().ends_with("; 20 iterations"), "{chosen}");
    std::fs::remove_dir_all(data.join("scan1/mask")).unwrap();
    let unmasked = first_line(&data, &dir.0.join("c"), &["--init-points", "2000", "-q"]);
    assert!(
        unmasked.contains("no masks")
            && unmasked.contains("; 3000 iterations (the preset without masks)"),
        "{unmasked}"
    );
}

#[test]
fn the_report_names_the_normal_prior() {
    let dir = Scratch::new("surfel-prior");
    let data = dir.0.join("data");
    synth(&data);
    let none = dir.0.join("none");
    ok(dtu(&data, &none, &tiny(&["--normals", "none"]), &[]));
    let auto = dir.0.join("auto");
    ok(dtu(&data, &auto, &tiny(&["--normals", "auto"]), &[]));
    let prior_none = report(&none)["normal_prior"].as_str().unwrap().to_string();
    let prior_auto = report(&auto)["normal_prior"].as_str().unwrap().to_string();
    assert_eq!(prior_none, "none");
    let dir_auto = data.join("scan1/normal_pred");
    assert!(
        prior_auto.contains("normal_pred") && prior_auto.contains(s(&dir_auto)),
        "{prior_auto}"
    );
    // Without the prior term the fit differs.
    assert!(
        std::fs::read(none.join("point_cloud.ply")).unwrap()
            != std::fs::read(auto.join("point_cloud.ply")).unwrap()
    );
    // StableNormal (the random-weight tiny model) as the prior source.
    #[cfg(feature = "stablenormal")]
    {
        let sn = dir.0.join("sn");
        let spec: &'static str = concat!(
            "stablenormal:",
            env!("CARGO_MANIFEST_DIR"),
            "/../stablenormal/tests/data/tiny-yoso"
        );
        ok(dtu(
            &data,
            &sn,
            &tiny(&["--normals", spec, "--prior-resolution", "64"]),
            &[],
        ));
        let prior_sn = report(&sn)["normal_prior"].as_str().unwrap().to_string();
        assert!(
            prior_sn.starts_with("StableNormal YOSO") && prior_sn.contains("tiny-yoso"),
            "{prior_sn}"
        );
        assert!(
            std::fs::read(sn.join("point_cloud.ply")).unwrap()
                != std::fs::read(none.join("point_cloud.ply")).unwrap()
        );
        // The full model: YOSO then SG-DRN.
        let full = dir.0.join("full");
        let spec: &'static str = concat!(
            "stablenormal:",
            env!("CARGO_MANIFEST_DIR"),
            "/../stablenormal/tests/data/tiny-yoso,",
            env!("CARGO_MANIFEST_DIR"),
            "/../stablenormal/tests/data/tiny-sgdrn"
        );
        ok(dtu(
            &data,
            &full,
            &tiny(&["--normals", spec, "--prior-resolution", "64"]),
            &[],
        ));
        let prior_full = report(&full)["normal_prior"].as_str().unwrap().to_string();
        assert!(
            prior_full.contains("+ SG-DRN") && prior_full.contains("tiny-sgdrn"),
            "{prior_full}"
        );
        assert!(
            std::fs::read(full.join("point_cloud.ply")).unwrap()
                != std::fs::read(sn.join("point_cloud.ply")).unwrap(),
            "the refined prior trains another scene"
        );
    }
}

/// The prior's worth at a tiny scale (the full-size numbers are in the
/// README): the bunny at 120 x 90 over 16 views, 600 iterations from 5,000
/// surfels. GT normals as the prior must lower the DTU Chamfer by at least
/// 3 % against no prior, and 5° noisy predicted normals (the synthetic
/// scan's `normal_pred/`) must still lower it, a 30° biased prediction must
/// not be more than 5 % worse; every mesh's Chamfer must stay below 2.6 mm. Measured when written (2026-12-20): none 2.293 mm, GT
/// 2.085 mm (-9 %), noisy 2.113 mm (-8 %); with the constant prior weight
/// (2026-12-22): none 2.186, GT 2.026 (-7.3 %), noisy 1.999 (-8.6 %),
/// 30° biased 2.027 (-7.3 %).
#[test]
fn a_good_normal_prior_lowers_the_chamfer_distance() {
    let dir = Scratch::new("surfel-prior-worth");
    let data = dir.0.join("data");
    let bunny = common::shared("data/stanford-bunny/stanford-bunny.obj");
    ok(recon(&[
        "synth",
        "dtu",
        "-o",
        s(&data),
        "--mesh",
        s(&bunny),
        "--scan",
        SCAN,
        "--width",
        "120",
        "--height",
        "90",
        "--views",
        "16",
        "--gt-spacing-mm",
        "1",
        "--noise-deg",
        "5",
    ]));
    // The same scene with a 30° biased prediction as its normal_pred/.
    let biased = dir.0.join("biased");
    ok(recon(&[
        "synth",
        "dtu",
        "-o",
        s(&biased),
        "--mesh",
        s(&bunny),
        "--scan",
        SCAN,
        "--width",
        "120",
        "--height",
        "90",
        "--views",
        "16",
        "--gt-spacing-mm",
        "1",
        "--bias-deg",
        "30",
    ]));
    let gt = data.join("scan1/normal");
    let chamfer_of = |data: &Path, name: &str, normals: &str| {
        let out = dir.0.join(name);
        let args = [
            "--iterations",
            "600",
            "--init-points",
            "5000",
            "-q",
            "--normals",
            normals,
        ];
        let run = dtu(data, &out, &args, &[]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        num(&report(&out)["dtu"], "chamfer")
    };
    let chamfer = |name: &str, normals: &str| chamfer_of(&data, name, normals);
    let none = chamfer("none", "none");
    let with_gt = chamfer("gt", s(&gt));
    let noisy = chamfer("noisy", "auto");
    let bias = chamfer_of(&biased, "bias", "auto");
    eprintln!(
        "chamfer: no prior {none:.3} mm, GT prior {with_gt:.3} mm, 5° noisy prior {noisy:.3} mm, 30° biased prior {bias:.3} mm"
    );
    for (what, c) in [
        ("none", none),
        ("GT", with_gt),
        ("noisy", noisy),
        ("biased", bias),
    ] {
        assert!(c < 2.6, "{what}: Chamfer {c} mm above the 2.6 mm bound");
    }
    assert!(
        bias < 1.05 * none,
        "30° biased prior {bias} mm more than 5 % worse than no prior {none} mm"
    );
    assert!(
        with_gt < 0.97 * none,
        "GT prior {with_gt} mm against no prior {none} mm"
    );
    assert!(
        noisy < none,
        "5° noisy prior {noisy} mm against no prior {none} mm"
    );
}
