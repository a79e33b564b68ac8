//! Continuous-components integration (`--method cc`) on the eight DiLiGenT
//! objects of the BiNI data, against the numbers of a faithful numpy port
//! recorded in `shared/reference/continuous-components.md` (MADE in mm,
//! the authors' code could not run), and goblet with a sparse depth prior.
//!
//! With the piece consensus (issue 18, `CcParams::piece_fit`): pot1 0.3948
//! (port 0.392; a pair of its pieces moves), the other seven bit for bit as
//! below: seven within 10 % (all but buddha), mean without goblet 0.140.
//!
//! With the one multigrid stack (issue 19; amg's levels, sweeps and coarsest
//! solve for cc's systems): bear 0.0166 (port 0.017), buddha 0.2383
//! (0.119), cat 0.0371 (0.041), cow 0.0752 (0.091), goblet 9.398 (9.501),
//! pot1 0.4392 (0.392), pot2 0.1227 (0.134), reading 0.0977 (0.105): six
//! within 10 % (not buddha, not pot1 at 1.12x), mean without goblet 0.147.
//!
//! With the two stacks before it and the pair consensus of issue 18
//! (`CcParams::consensus_width`, on by default): bear 0.0184, buddha
//! 0.2365, cat 0.0409, cow 0.0786, goblet 9.392, pot1 0.4271, pot2 0.1260,
//! reading 0.0928: seven within 10 % (all but buddha), mean without goblet
//! 0.146. Goblet's inner and outer surfaces meet at a jump only; the
//! consensus takes the port's guess there (9.39) where the build before it
//! had 2.22 by chance of the merge path.
//!
//! Before it (MADE mm, port in brackets): bear 0.018 (0.017),
//! buddha 0.163 (0.119), cat 0.042 (0.041), cow 0.080 (0.091), goblet 2.22
//! (9.501), pot1 0.427 (0.392), pot2 0.127 (0.134), reading 0.093 (0.105);
//! mean without goblet 0.136 (0.128). The solver changes of the speed work
//! moved them within a few per cent: summation orders and multigrid for
//! buddha's cold scale solves (buddha 0.167 → 0.171, cat 0.039 → 0.043,
//! goblet 2.20 → 1.99), then multigrid over strong couplings for the
//! reweighted scale solves (buddha 0.171 → 0.166, goblet 1.99 → 2.22,
//! reading 0.087 → 0.093), then the two-thread (hybrid) Gauss-Seidel
//! smoother, which changes the five unconverged refinement steps (buddha
//! 0.166 → 0.163, cat 0.044 → 0.042, reading 0.093 → 0.097), then the
//! strong-coupling multigrid for the cold scale solves from 1,024
//! components (pot1 0.424 → 0.427, reading 0.097 → 0.093). Without the final refinement
//! (`refine_iterations = 0`, the paper's method as described) bear was 0.039,
//! cat 0.063 and buddha 0.174: five within 10 %.

mod common;

use common::{bini_ok, read_depth, shared, stdout_json, Scratch};

/// The port's MADE per object (reference file, "MADE mm" column).
const PORT_MADE: [(&str, f64); 8] = [
    ("bear", 0.017),
    ("buddha", 0.119),
    ("cat", 0.041),
    ("cow", 0.091),
    ("goblet", 9.501),
    ("pot1", 0.392),
    ("pot2", 0.134),
    ("reading", 0.105),
];

/// What this implementation reaches today, with headroom for round-off in
/// the IRLS path (the merge decisions are discrete): each object at most
/// this many times its measured MADE.
const MEASURED_MADE: [(&str, f64); 8] = [
    ("bear", 0.0166),
    ("buddha", 0.2383),
    ("cat", 0.0371),
    ("cow", 0.0752),
    ("goblet", 9.398),
    ("pot1", 0.3948),
    ("pot2", 0.1227),
    ("reading", 0.0977),
];
const HEADROOM: f64 = 1.15;

/// `bini integrate` of a DiLiGenT object folder with `method`, its GT depth
/// scored, JSON on stdout, into `out`, with `prior` as `--depth-prior`.
fn integrate_args(
    dir: &std::path::Path,
    method: &str,
    out: &std::path::Path,
    prior: Option<&std::path::Path>,
) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = vec![
        "integrate".into(),
        dir.join("normal_map.png").into(),
        "--mask".into(),
        dir.join("mask.png").into(),
        "-K".into(),
        dir.join("K.txt").into(),
        "--gt-depth".into(),
        dir.join("depth_gt.npz").into(),
        "--method".into(),
        method.into(),
        "--json".into(),
        "-q".into(),
        "-o".into(),
        out.into(),
    ];
    if let Some(p) = prior {
        args.push("--depth-prior".into());
        args.push(p.into());
    }
    args
}

#[test]
fn diligent_made_against_the_port() {
    let tmp = Scratch::new("cc_diligent");
    let out = bini_ok([
        "compare".as_ref(),
        shared("data/bini/Fig7_diligent").as_os_str(),
        "--methods".as_ref(),
        "cc".as_ref(),
        "--json".as_ref(),
        "-o".as_ref(),
        tmp.path().as_os_str(),
    ]);
    let rows = stdout_json(&out);
    let rows = rows.as_array().expect("a JSON array");
    assert_eq!(rows.len(), 8, "one row per object");
    let mut within = 0;
    let mut sum_without_goblet = 0.0;
    for (name, port) in PORT_MADE {
        let row = rows
            .iter()
            .find(|r| r["object"] == name)
            .unwrap_or_else(|| panic!("no row for {name}"));
        let made = row["made"].as_f64().expect("MADE");
        let measured = MEASURED_MADE.iter().find(|m| m.0 == name).unwrap().1;
        println!(
            "{name}: MADE {made:.4} mm (port {port}), {} s",
            row["seconds"]
        );
        assert!(
            made <= measured * HEADROOM,
            "{name}: MADE {made:.4} above the measured {measured} (+15 %)"
        );
        if made <= port * 1.1 {
            within += 1;
        }
        if name != "goblet" {
            sum_without_goblet += made;
        }
    }
    let mean = sum_without_goblet / 7.0;
    println!("{within} of 8 within 10 % of the port; mean without goblet {mean:.4} mm");
    assert!(mean < 0.15, "mean MADE without goblet {mean:.4} mm");
    // The issue asks for six; this build reaches seven (all but buddha).
    assert!(within >= 6, "only {within} objects within 10 % of the port");
}

#[test]
fn goblet_with_a_one_percent_prior_is_below_1_mm() {
    let dir = shared("data/bini/Fig7_diligent/goblet");
    let gt = read_depth(&dir.join("depth_gt.npz"));
    // 1 % of the GT pixels, chosen by a fixed LCG.
    let valid: Vec<usize> = (0..gt.as_slice().len())
        .filter(|&i| gt.as_slice()[i].is_finite() && gt.as_slice()[i] > 0.0)
        .collect();
    let mut prior = relief_geom::Grid::filled(gt.width(), gt.height(), f64::NAN);
    let mut state = 12345u64;
    let mut picked = 0;
    while picked < valid.len() / 100 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let i = valid[(state >> 33) as usize % valid.len()];
        if prior.as_slice()[i].is_nan() {
            prior.as_mut_slice()[i] = gt.as_slice()[i];
            picked += 1;
        }
    }
    let tmp = Scratch::new("cc_goblet_prior");
    let prior_path = tmp.join("prior.npy");
    relief_io::write_npy_f32(&prior_path, &prior).unwrap();
    let made = |method: &str, with_prior: bool| {
        let out = tmp.join(&format!("{method}_{with_prior}"));
        let prior = with_prior.then_some(prior_path.as_path());
        let report = stdout_json(&bini_ok(integrate_args(&dir, method, &out, prior)));
        report["metrics"]["depth"]["made"]
            .as_f64()
            .expect("MADE in the report")
    };
    let without = made("cc", false);
    let with = made("cc", true);
    println!("goblet cc: MADE {without:.3} mm without prior, {with:.3} mm with 1 % prior");
    assert!(
        without > 1.0,
        "goblet without a prior should fail: {without:.3}"
    );
    assert!(with < 1.0, "goblet with a 1 % prior: MADE {with:.3} mm");
}

#[test]
fn cc_on_orthographic_input_says_it_needs_a_camera() {
    let dir = shared("data/bini/supp_vase");
    let out = common::bini([
        "integrate".as_ref(),
        dir.join("normal_map.png").as_os_str(),
        "--method".as_ref(),
        "cc".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        Scratch::new("cc_ortho").path().as_os_str(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("needs a perspective camera"), "{err}");
}

#[test]
fn a_sparse_prior_draws_a_warning_for_bini_and_none_for_cc() {
    // Goblet with 12 GT pixels (0.05 % of its mask), and with every tenth
    // GT pixel (10 %): BiNI warns about the sparse one only (stderr and
    // `report.json`), cc about neither; the report records the coverage.
    // BiNI at its default weight (1e-4) follows neither prior: the surface
    // ends past 0.2 % from all 12 and 2,458 of 2,471 pixels (measured;
    // MADE 9.02 mm as without), and it says so; cc meets both (0 of 12, 0
    // of 2,471; measured within 0.003 and 0.07 %).
    let dir = shared("data/bini/Fig7_diligent/goblet");
    let gt = read_depth(&dir.join("depth_gt.npz"));
    let mask =
        relief_io::read_mask(&dir.join("mask.png"), Some((gt.width(), gt.height()))).unwrap();
    let valid: Vec<usize> = (0..gt.as_slice().len())
        .filter(|&i| mask.as_slice()[i] && gt.as_slice()[i].is_finite() && gt.as_slice()[i] > 0.0)
        .collect();
    let tmp = Scratch::new("sparse_prior_warning");
    let write = |name: &str, step: usize| {
        let mut prior = relief_geom::Grid::filled(gt.width(), gt.height(), f64::NAN);
        for &i in valid.iter().step_by(step) {
            prior.as_mut_slice()[i] = gt.as_slice()[i];
        }
        let path = tmp.join(name);
        relief_io::write_npy_f32(&path, &prior).unwrap();
        (path, valid.len().div_ceil(step))
    };
    let sparse = write("sparse.npy", valid.len() / 12 + 1);
    let dense = write("dense.npy", 10);
    assert_eq!(sparse.1, 12);
    for (method, (prior, count), warns, misses) in [
        ("bini", &sparse, true, true),
        ("cc", &sparse, false, false),
        ("bini", &dense, false, true),
        ("cc", &dense, false, false),
    ] {
        let out = bini_ok([
            "integrate".as_ref(),
            dir.join("normal_map.png").as_os_str(),
            "--mask".as_ref(),
            dir.join("mask.png").as_os_str(),
            "-K".as_ref(),
            dir.join("K.txt").as_os_str(),
            "--method".as_ref(),
            method.as_ref(),
            "--depth-prior".as_ref(),
            prior.as_os_str(),
            "--json".as_ref(),
            "-q".as_ref(),
            "-o".as_ref(),
            tmp.join(&format!("{method}_{count}")).as_os_str(),
        ]);
        let report = stdout_json(&out);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(report["prior"]["pixels"].as_u64(), Some(*count as u64));
        let warnings = report["warnings"].as_array().expect("a warnings array");
        assert_eq!(
            warnings.len(),
            usize::from(warns) + usize::from(misses),
            "{method}, {count} prior pixels: {warnings:?}"
        );
        assert_eq!(
            stderr.contains("warning: the depth prior covers"),
            warns,
            "{stderr}"
        );
        assert_eq!(
            stderr.contains("warning: the surface ends more than 0.2 % from the depth prior"),
            misses,
            "{stderr}"
        );
        let agreement = &report["prior"]["agreement"];
        let over = agreement["over_tolerance"]
            .as_u64()
            .expect("prior.agreement");
        assert_eq!(agreement["pixels"].as_u64(), Some(*count as u64));
        if misses {
            assert!(over as f64 > 0.9 * *count as f64, "{agreement:#}");
        } else {
            assert_eq!(over, 0, "{agreement:#}");
        }
    }
}

/// Issue 18 on real normals: cc's map of pieces (`report.json` `cc.pieces`)
/// calls no piece of seven DiLiGenT objects unknown, and on goblet, the
/// one whose cc depth fails (9.4 mm MADE), the piece it names is the one
/// that is wrong (measured: 7,827 pixels, 26 mm off after the median
/// scale). The true depth at its sample pixel and at piece 1's brings
/// goblet to 1.17 mm (bound 2: a fifth of the failure).
#[test]
fn the_map_names_goblets_wrong_piece_and_two_prior_pixels_place_it() {
    let tmp = Scratch::new("cc_diligent_pieces");
    let run = |name: &str, prior: Option<&std::path::Path>| {
        let dir = shared(&format!("data/bini/Fig7_diligent/{name}"));
        let out = tmp.join(&format!("{name}_{}", prior.is_some()));
        stdout_json(&bini_ok(integrate_args(&dir, "cc", &out, prior)))
    };
    let mut goblet = None;
    for (name, _) in PORT_MADE {
        let report = run(name, None);
        let unknown = report["cc"]["pieces"]["unknown"]
            .as_array()
            .expect("cc.pieces.unknown")
            .clone();
        println!("{name}: {} unknown pieces", unknown.len());
        if name == "goblet" {
            assert_eq!(unknown.len(), 1, "goblet: {unknown:?}");
            goblet = Some(report);
        } else {
            assert!(unknown.is_empty(), "{name}: {unknown:?}");
        }
    }
    let report = goblet.unwrap();
    let pieces = &report["cc"]["pieces"];
    let sample = |v: &serde_json::Value| {
        (
            v["sample"][0].as_u64().unwrap() as usize,
            v["sample"][1].as_u64().unwrap() as usize,
        )
    };
    let dir = shared("data/bini/Fig7_diligent/goblet");
    let gt = read_depth(&dir.join("depth_gt.npz"));
    let mut prior = relief_geom::Grid::filled(gt.width(), gt.height(), f64::NAN);
    for (c, r) in [sample(&pieces["unknown"][0]), sample(&pieces["known"][0])] {
        let i = r * gt.width() + c;
        assert!(gt.as_slice()[i] > 0.0, "sample ({c}, {r}) has no GT depth");
        prior.as_mut_slice()[i] = gt.as_slice()[i];
    }
    let path = tmp.join("two_pixels.npy");
    relief_io::write_npy_f32(&path, &prior).unwrap();
    let without = report["metrics"]["depth"]["made"].as_f64().unwrap();
    let with = run("goblet", Some(&path))["metrics"]["depth"]["made"]
        .as_f64()
        .unwrap();
    println!("goblet: MADE {without:.3} mm, {with:.3} with two prior pixels");
    assert!(with < 2.0, "goblet with two prior pixels: {with:.3} mm");
}
