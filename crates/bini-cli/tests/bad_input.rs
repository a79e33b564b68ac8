//! `bini integrate` on inputs it cannot use: each must fail with a non-zero
//! exit, exactly one line on stderr naming the offending file and the
//! problem, and no output folder left behind. And one input it can use: a
//! normal map with a few non-finite pixels inside the mask, which are
//! excluded and counted in the report.
//!
//! Inputs are written by the test from a synthetic sphere (relief-synth),
//! 64 x 48 pixels, orthographic.

mod common;

use std::path::{Path, PathBuf};

use common::{bini, bini_ok, describe, stdout_json, Scratch};
use relief_geom::{Grid, Mask};
use relief_synth::{default_orthographic, render, Rendered, Surface};

const W: usize = 64;
const H: usize = 48;

/// The synthetic sphere whose normals and mask the cases start from.
fn sphere() -> Rendered {
    render(&Surface::sphere_default(), W, H, &default_orthographic())
}

/// Writes `mask` as an 8-bit PNG (255 inside).
fn write_mask(path: &Path, mask: &Mask) {
    let gray: Vec<u8> = mask.as_slice().iter().map(|&m| 255 * m as u8).collect();
    relief_io::write_png_gray8(path, mask.width(), mask.height(), &gray).unwrap();
}

/// Writes the sphere's normals as a 16-bit PNG and its mask; returns both paths.
fn good_inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let r = sphere();
    let normals = dir.join("normal_map.png");
    let mask = dir.join("mask.png");
    relief_io::write_normal_map_png16(&normals, &r.normals, &r.mask).unwrap();
    write_mask(&mask, &r.mask);
    (normals, mask)
}

/// Runs `bini integrate ARGS -o OUT -q` with an OUT that does not exist, and
/// checks the failure contract: non-zero exit, one non-empty stderr line that
/// names `offending` (a file name) and contains `problem` (case-insensitive),
/// and OUT still absent.
fn assert_fails_cleanly(case: &str, dir: &Path, args: &[&Path], offending: &str, problem: &str) {
    let out = dir.join(format!("out-{case}"));
    assert!(!out.exists());
    let mut all: Vec<&std::ffi::OsStr> = vec!["integrate".as_ref()];
    all.extend(args.iter().map(|a| a.as_os_str()));
    all.extend(["-o".as_ref(), out.as_os_str(), "-q".as_ref()]);
    let run = bini(&all);
    let context = format!("case {case}: {}", describe(&run));
    assert!(!run.status.success(), "{context}");
    let stderr = String::from_utf8_lossy(&run.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{context}");
    let line = lines[0];
    println!("{case}: {line}");
    assert!(
        line.contains(offending),
        "case {case}: the error does not name {offending}: {line}"
    );
    assert!(
        line.to_lowercase().contains(&problem.to_lowercase()),
        "case {case}: the error does not say {problem:?}: {line}"
    );
    assert!(
        !out.exists(),
        "case {case}: OUT was created: {}",
        out.display()
    );
}

/// Each unusable file, one at a time, the other inputs being valid.
#[test]
fn unusable_inputs_fail_cleanly() {
    let scratch = Scratch::new("bad");
    let dir = scratch.path();
    let (normals, mask) = good_inputs(dir);
    let r = sphere();

    // A 16-bit PNG cut to half its bytes.
    let truncated = dir.join("truncated_normals.png");
    let bytes = std::fs::read(&normals).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert_fails_cleanly(
        "truncated-png",
        dir,
        &[&truncated, "--mask".as_ref(), &mask],
        "truncated_normals.png",
        "truncated",
    );

    // An EXR with two channels (X, Y): a normal map needs three.
    let two_channels = dir.join("two_channels.exr");
    write_exr_xy(&two_channels, &r);
    assert_fails_cleanly(
        "exr-2-channels",
        dir,
        &[&two_channels, "--mask".as_ref(), &mask],
        "two_channels.exr",
        "channel",
    );

    // A mask one row short.
    let small = dir.join("small_mask.png");
    write_mask(&small, &Grid::from_fn(W, H - 1, |c, row| r.mask.at(c, row)));
    assert_fails_cleanly(
        "mask-size",
        dir,
        &[&normals, "--mask".as_ref(), &small],
        "small_mask.png",
        &format!("{W} x {}", H - 1),
    );

    // An all-NaN float normal map (H x W x 3 float32), with a valid mask ...
    let nan = dir.join("all_nan.npy");
    relief_io::write_npy_normals_f32(&nan, &Grid::filled(W, H, [f64::NAN; 3])).unwrap();
    assert_fails_cleanly(
        "all-nan",
        dir,
        &[&nan, "--mask".as_ref(), &mask],
        "all_nan.npy",
        "non-finite",
    );
    // ... and with the default mask (no usable pixel at all).
    assert_fails_cleanly("all-nan-default-mask", dir, &[&nan], "all_nan.npy", "empty");

    // A tolerance for the prior's agreement that is not a number.
    assert_fails_cleanly(
        "prior-tolerance-nan",
        dir,
        &[
            &normals,
            "--mask".as_ref(),
            &mask,
            "--prior-tolerance-percent".as_ref(),
            "NaN".as_ref(),
        ],
        "--prior-tolerance-percent",
        "finite",
    );

    // K.txt with 8 numbers.
    let k8 = dir.join("eight_numbers_K.txt");
    std::fs::write(&k8, "50 0 31.5\n0 50 23.5\n0 0\n").unwrap();
    assert_fails_cleanly(
        "k-8-numbers",
        dir,
        &[&normals, "--mask".as_ref(), &mask, "-K".as_ref(), &k8],
        "eight_numbers_K.txt",
        "9 numbers",
    );
}

/// Masks of the right size whose content leaves nothing to integrate: all
/// zero, and a checkerboard (no two 4-connected pixels). The failure contract
/// holds except that the message must name the mask; it names the normal map.
fn unusable_mask_contents(offending_is_mask: bool) {
    let scratch = Scratch::new("bad-mask");
    let dir = scratch.path();
    let (normals, _) = good_inputs(dir);
    let offending = |mask: &str| {
        if offending_is_mask {
            mask.to_string()
        } else {
            "normal_map.png".into()
        }
    };

    let empty = dir.join("empty_mask.png");
    write_mask(&empty, &Grid::filled(W, H, false));
    assert_fails_cleanly(
        "empty-mask",
        dir,
        &[&normals, "--mask".as_ref(), &empty],
        &offending("empty_mask.png"),
        "empty",
    );

    let checker = dir.join("checker_mask.png");
    write_mask(&checker, &Grid::from_fn(W, H, |c, r| (c + r) % 2 == 0));
    assert_fails_cleanly(
        "checkerboard-mask",
        dir,
        &[&normals, "--mask".as_ref(), &checker],
        &offending("checker_mask.png"),
        "isolated",
    );
}

/// Empty and checkerboard masks fail cleanly (exit, one line, no OUT), and
/// the line names the mask file, the file at fault.
#[test]
fn unusable_mask_contents_fail_cleanly() {
    unusable_mask_contents(true);
}

/// A float normal map with NaN at a few pixels inside the mask integrates;
/// those pixels are excluded, counted in `excluded.non_finite`, and NaN in
/// the output depth.
#[test]
fn non_finite_normals_inside_the_mask_are_excluded() {
    let scratch = Scratch::new("nan-pixels");
    let dir = scratch.path();
    let r = sphere();
    let mut normals = r.normals.clone();
    // Well inside the sphere's silhouette and not neighbours of each other,
    // so that no other pixel becomes isolated.
    let holes = [(32, 24), (28, 20), (36, 28), (30, 27), (35, 21)];
    for &(c, row) in &holes {
        assert!(r.mask.at(c, row), "({c}, {row}) is inside the sphere");
        normals.set(c, row, [f64::NAN, 0.0, f64::NAN]);
    }
    let npy = dir.join("normals.npy");
    relief_io::write_npy_normals_f32(&npy, &normals).unwrap();
    let mask = dir.join("mask.png");
    write_mask(&mask, &r.mask);
    let out = dir.join("out");
    // write_npy_normals_f32 stores the camera frame (OpenCV).
    let run = bini_ok([
        "integrate".as_ref(),
        npy.as_os_str(),
        "--mask".as_ref(),
        mask.as_os_str(),
        "--normal-frame".as_ref(),
        "opencv".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
        "--json".as_ref(),
        "-q".as_ref(),
    ]);
    let report = stdout_json(&run);
    assert_eq!(report["excluded"]["non_finite"], holes.len(), "{report:#}");
    assert_eq!(report["mask_pixels"], r.mask.count());
    assert_eq!(report["pixels"], r.mask.count() - holes.len());
    let depth = relief_io::read_depth(&out.join("depth.npy")).unwrap();
    for &(c, row) in &holes {
        assert!(depth.at(c, row).is_nan(), "depth at excluded ({c}, {row})");
    }
    assert_eq!(
        depth.as_slice().iter().filter(|d| d.is_finite()).count(),
        r.mask.count() - holes.len()
    );
}

/// Writes the sphere's x and y normal components as a two-channel EXR (X, Y).
fn write_exr_xy(path: &Path, r: &Rendered) {
    use exr::prelude::{
        AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, SmallVec,
        WritableImage,
    };
    let component = |k: usize| -> Vec<f32> {
        r.normals
            .as_slice()
            .iter()
            .map(|n| if n[k].is_finite() { n[k] as f32 } else { 0.0 })
            .collect()
    };
    let channels = vec![
        AnyChannel::new("X", FlatSamples::F32(component(0))),
        AnyChannel::new("Y", FlatSamples::F32(component(1))),
    ];
    let layer = Layer::new(
        (W, H),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    Image::from_layer(layer)
        .write()
        .to_file(path)
        .expect("write the two-channel EXR");
}

/// A spectral method given a camera says it is orthographic only, naming the
/// K.txt, and writes nothing.
#[test]
fn spectral_method_with_a_camera_fails_cleanly() {
    let scratch = Scratch::new("bad-method-camera");
    let sample =
        |n: &str| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/sample")).join(n);
    let (normals, k) = (sample("normal_map.png"), sample("K.txt"));
    for method in ["fc", "dct"] {
        assert_fails_cleanly(
            &format!("method-{method}"),
            scratch.path(),
            &[
                &normals,
                "-K".as_ref(),
                &k,
                "--method".as_ref(),
                method.as_ref(),
            ],
            "K.txt",
            "orthographic",
        );
    }
}
