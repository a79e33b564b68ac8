//! `bini bench` on a folder whose object has no K.txt: `cc` is skipped unless
//! `--stand-in-focal` gives it a centred pinhole, and that stand-in camera is
//! the one an explicit K.txt with the same numbers gives. The bench fails
//! when a run leaves the recorded reference, and the direct solver's rows
//! stand beside the exact mode's.

mod common;

use common::{bini, bini_ok, describe, sample, stdout_json, Scratch};
use serde_json::Value;

/// The sample's normal map and mask (160 x 120), without its K.txt.
fn folder_without_camera(scratch: &Scratch) -> std::path::PathBuf {
    let obj = scratch.join("data/obj");
    std::fs::create_dir_all(&obj).unwrap();
    for f in ["normal_map.png", "mask.png"] {
        std::fs::copy(sample(f), obj.join(f)).unwrap();
    }
    scratch.join("data")
}

fn bench_rows(scratch: &Scratch, extra: &[&str]) -> Vec<Value> {
    let json = scratch.join("bench.json");
    let _ = std::fs::remove_file(&json);
    let data = folder_without_camera(scratch);
    let mut args: Vec<String> = vec![
        "bench".into(),
        data.display().to_string(),
        "--modes".into(),
        "cc".into(),
        "--repeat".into(),
        "1".into(),
        "--reference".into(),
        scratch.join("no-reference").display().to_string(),
        "--json".into(),
        json.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    bini_ok(&args);
    serde_json::from_str::<Vec<Value>>(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

#[test]
fn cc_needs_a_camera_or_a_stand_in() {
    let scratch = Scratch::new("bench");
    assert!(bench_rows(&scratch, &[]).is_empty());

    let rows = bench_rows(&scratch, &["--stand-in-focal", "160"]);
    assert_eq!(rows.len(), 1, "{rows:?}");
    let row = &rows[0];
    assert_eq!(row["object"], "obj");
    assert_eq!(row["mode"], "cc");

    // The same camera written out by hand: fx = fy = 160, centre (79.5, 59.5).
    let k = scratch.join("K.txt");
    std::fs::write(&k, "160 0 79.5\n0 160 59.5\n0 0 1\n").unwrap();
    let data = scratch.join("data/obj");
    let out = bini_ok([
        "integrate".as_ref(),
        data.join("normal_map.png").as_os_str(),
        "--mask".as_ref(),
        data.join("mask.png").as_os_str(),
        "--intrinsics".as_ref(),
        k.as_os_str(),
        "--method".as_ref(),
        "cc".as_ref(),
        "--quiet".as_ref(),
        "--json".as_ref(),
        "-o".as_ref(),
        scratch.join("out").as_os_str(),
    ]);
    let report = stdout_json(&out);
    assert_eq!(row["iterations"], report["iterations"]);
    assert_eq!(row["pixels"], report["pixels"]);
    let (a, b) = (
        row["energy"].as_f64().unwrap(),
        report["energy"].as_f64().unwrap(),
    );
    assert!(a == b, "energy {a} vs {b}");
}

#[test]
fn the_reference_mode_prints_its_ns_per_pixel_per_cg_iteration() {
    // The machine line: solve seconds over pixels times CG iterations, from the
    // same run's reference-mode report.
    let scratch = Scratch::new("bench-machine");
    let data = folder_without_camera(&scratch);
    let out = bini_ok([
        "bench".as_ref(),
        data.as_os_str(),
        "--modes".as_ref(),
        "reference".as_ref(),
        "--repeat".as_ref(),
        "1".as_ref(),
        "--reference".as_ref(),
        scratch.join("no-reference").as_os_str(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("machine: "))
        .unwrap_or_else(|| panic!("no machine line in:\n{text}"));
    let ns: f64 = line
        .split(" ran at ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no number in {line}"));
    // A CG iteration touches a few vectors per pixel: well above 0.1 ns and
    // far below a microsecond on any machine this runs on.
    assert!((0.1..1000.0).contains(&ns), "{ns} ns in {line}");
}

/// A reference folder recording `energies` for the object `obj`.
fn reference_with(scratch: &Scratch, tag: &str, energies: &[f64]) -> std::path::PathBuf {
    let dir = scratch.join(tag);
    std::fs::create_dir_all(dir.join("bini-upstream/obj")).unwrap();
    npyz::to_file_1d(
        dir.join("bini-upstream/obj/energy.npy"),
        energies.iter().copied(),
    )
    .unwrap();
    dir
}

#[test]
fn the_bench_fails_when_a_run_leaves_the_recorded_reference() {
    let scratch = Scratch::new("bench-parity");
    let data = folder_without_camera(&scratch);
    let obj = scratch.join("data/obj");
    // What the reference mode gives on this object (the process is
    // deterministic): its per-step energies stand in for the upstream's.
    let report = stdout_json(&bini_ok([
        "integrate".as_ref(),
        obj.join("normal_map.png").as_os_str(),
        "--mask".as_ref(),
        obj.join("mask.png").as_os_str(),
        "--quiet".as_ref(),
        "--json".as_ref(),
        "-o".as_ref(),
        scratch.join("out").as_os_str(),
    ]));
    let energies: Vec<f64> = report["energies"]
        .as_array()
        .expect("report.energies")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(
        energies.len() as u64,
        report["iterations"].as_u64().unwrap()
    );
    let last = *energies.last().unwrap();
    let run = |reference: &std::path::Path, modes: &str| {
        bini([
            "bench".as_ref(),
            data.as_os_str(),
            "--modes".as_ref(),
            modes.as_ref(),
            "--repeat".as_ref(),
            "1".as_ref(),
            "--reference".as_ref(),
            reference.as_os_str(),
        ])
    };

    // Matching: every mode passes (exact and direct end no higher).
    let good = reference_with(&scratch, "good", &energies);
    let out = run(&good, "reference,exact,direct");
    assert!(out.status.success(), "{}", describe(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("obj ") && l.ends_with(" ok"))
            .count(),
        3,
        "{text}"
    );
    assert!(
        text.lines()
            .any(|l| l.starts_with("direct (Cholesky) vs exact (AMG-CG), obj: ")),
        "{text}"
    );

    // One IRLS step more recorded: the reference mode fails, naming it.
    let mut longer = energies.clone();
    longer.push(last);
    let out = run(&reference_with(&scratch, "longer", &longer), "reference");
    assert!(!out.status.success(), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("left the recorded reference"), "{err}");
    assert!(
        err.contains(&format!(
            "obj (reference): {} IRLS iterations, recorded {}",
            energies.len(),
            longer.len()
        )),
        "{err}"
    );

    // A recorded energy 2e-4 lower: the reference mode is off by more than
    // its tolerance, and the exact mode now ends above it.
    let mut lower = energies.clone();
    *lower.last_mut().unwrap() = last * (1.0 - 2e-4);
    let out = run(
        &reference_with(&scratch, "lower", &lower),
        "reference,exact",
    );
    assert!(!out.status.success(), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("2 run(s) left the recorded reference"),
        "{err}"
    );
    assert!(err.contains("obj (reference): energy"), "{err}");
    assert!(err.contains("obj (exact): energy"), "{err}");
}
