//! Parity of `bini integrate` (reference solver, the default) with the
//! authors' BiNI implementation, on every object of the upstream example data.
//!
//! Data: `shared/data/bini/<object>/{normal_map.png, mask.png, K.txt?, depth_gt.npz?}`.
//! Reference: `shared/reference/bini-upstream/<object>/{energy.npy, depth.npy}`
//! (per-iteration energies and the output depth of the upstream code) and the
//! MADE column of `shared/reference/bini-upstream.md`.
//!
//! The reference mode claims to reproduce the upstream arithmetic, so the IRLS
//! iteration count must be identical, the final energy equal to 1e-4 relative
//! and the depth equal up to its free offset (orthographic) or scale
//! (perspective). The exact solver is a different answer; it ends at an
//! energy no higher than the reference's on every object (under upstream's
//! one-step stop rule it would not on three: `ONE_STEP_RULE_ENDS_HIGHER`).

mod common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use common::{bini_ok, finite_range, median, read_depth, read_npy_f64_1d, shared, stdout_json};

/// Relative tolerance on the final IRLS energy.
const ENERGY_RTOL: f64 = 1e-4;
/// Median absolute depth difference allowed, as a fraction of the reference's depth range.
const DEPTH_RTOL: f64 = 1e-4;
/// Allowed MADE difference (mm) to the recorded value: equal to 3 decimals.
const MADE_ATOL: f64 = 5e-4;
/// The large object, run only by its own ignored test.
const PLANT: &str = "Fig5_plant";

/// One object of the data folder.
struct Object {
    /// Path relative to the data folder, e.g. `Fig7_diligent/bear`.
    name: String,
    dir: PathBuf,
}

impl Object {
    fn file(&self, name: &str) -> Option<PathBuf> {
        let p = self.dir.join(name);
        p.exists().then_some(p)
    }

    fn reference(&self, file: &str) -> PathBuf {
        shared(&format!("reference/bini-upstream/{}/{file}", self.name))
    }

    fn is_perspective(&self) -> bool {
        self.file("K.txt").is_some()
    }
}

/// Every folder under `data/bini` (one level of nesting, as `Fig7_diligent/*`)
/// that holds a `normal_map.png`, sorted by name. Asserts that all 18 are there.
fn objects() -> Vec<Object> {
    let root = shared("data/bini");
    let mut found = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(dir) = stack.pop() {
        let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries {
            let path = entry.expect("read_dir entry").path();
            if !path.is_dir() {
                continue;
            }
            if path.join("normal_map.png").exists() {
                let name = path
                    .strip_prefix(&root)
                    .expect("under root")
                    .to_string_lossy()
                    .replace('\\', "/");
                found.push(Object { name, dir: path });
            } else {
                stack.push(path);
            }
        }
    }
    found.sort_by(|a, b| a.name.cmp(&b.name));
    assert_eq!(
        found.len(),
        18,
        "expected 17 objects + Fig5_plant under {}, found {:?}",
        root.display(),
        found.iter().map(|o| &o.name).collect::<Vec<_>>()
    );
    found
}

/// The MADE column of the "Measured" table of `bini-upstream.md`, by object.
fn recorded_made() -> Vec<(String, f64)> {
    let text = std::fs::read_to_string(shared("reference/bini-upstream.md")).unwrap();
    let section = text
        .split("## Measured")
        .nth(1)
        .expect("bini-upstream.md has a Measured section");
    let section = section.split("\n## ").next().unwrap();
    let mut made = Vec::new();
    for line in section.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if let (Some(name), Some(last)) = (cells.first(), cells.last()) {
            if let Ok(v) = last.parse::<f64>() {
                made.push((name.to_string(), v));
            }
        }
    }
    made
}

/// `bini integrate` arguments for an object, writing into `out`.
fn integrate_args(o: &Object, out: &Path, solver: &str) -> Vec<PathBuf> {
    let mut args: Vec<PathBuf> = vec!["integrate".into(), o.dir.join("normal_map.png")];
    args.extend(["--mask".into(), o.dir.join("mask.png")]);
    if let Some(k) = o.file("K.txt") {
        args.extend(["-K".into(), k]);
    }
    if let Some(gt) = o.file("depth_gt.npz") {
        args.extend(["--gt-depth".into(), gt]);
    }
    args.extend([
        "--solver".into(),
        solver.into(),
        "-o".into(),
        out.to_path_buf(),
        "--json".into(),
        "-q".into(),
    ]);
    args
}

/// Runs the reference mode on one object and returns its problems (empty: parity holds).
fn check_object(o: &Object, made: &[(String, f64)]) -> Vec<String> {
    let scratch = common::Scratch::new("parity");
    let out_dir = scratch.join("out");
    let t0 = Instant::now();
    let run = bini_ok(integrate_args(o, &out_dir, "reference"));
    let seconds = t0.elapsed().as_secs_f64();
    let report = stdout_json(&run);
    let mut problems = Vec::new();

    // IRLS iterations and final energy against energy.npy.
    let energies = read_npy_f64_1d(&o.reference("energy.npy"));
    let ref_energy = *energies.last().expect("energy.npy is not empty");
    let iterations = report["iterations"].as_u64().expect("report.iterations");
    let energy = report["energy"].as_f64().expect("report.energy");
    if iterations != energies.len() as u64 {
        problems.push(format!(
            "iterations {iterations}, reference {}",
            energies.len()
        ));
    }
    let energy_rel = (energy - ref_energy).abs() / ref_energy.abs();
    if energy_rel.is_nan() || energy_rel > ENERGY_RTOL {
        problems.push(format!(
            "energy {energy}, reference {ref_energy} (relative difference {energy_rel:.2e})"
        ));
    }

    // Depth against the reference depth, up to offset (orthographic) or scale (perspective).
    let ours = read_depth(&out_dir.join("depth.npy"));
    let theirs = read_depth(&o.reference("depth.npy"));
    assert_eq!(ours.size(), theirs.size(), "{}: depth size", o.name);
    let perspective = o.is_perspective();
    let value = |d: f64| if perspective { d.ln() } else { d };
    let (ours_v, theirs_v): (Vec<f64>, Vec<f64>) = (
        ours.as_slice().iter().map(|&d| value(d)).collect(),
        theirs.as_slice().iter().map(|&d| value(d)).collect(),
    );
    let finite_ours = ours_v.iter().filter(|v| v.is_finite()).count();
    let finite_theirs = theirs_v.iter().filter(|v| v.is_finite()).count();
    let pattern_differs = ours_v
        .iter()
        .zip(&theirs_v)
        .filter(|(a, b)| a.is_finite() != b.is_finite())
        .count();
    if finite_ours != finite_theirs || pattern_differs != 0 {
        problems.push(format!(
            "finite pixels {finite_ours}, reference {finite_theirs}, {pattern_differs} differ in finiteness"
        ));
    }
    let mut diff: Vec<f64> = ours_v
        .iter()
        .zip(&theirs_v)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| a - b)
        .collect();
    let offset = median(&mut diff.clone());
    for d in &mut diff {
        *d = (*d - offset).abs();
    }
    let median_abs = median(&mut diff);
    let (lo, hi) = finite_range(&theirs_v);
    let range = hi - lo;
    if !(range > 0.0 && median_abs < DEPTH_RTOL * range) {
        problems.push(format!(
            "median |depth difference| {median_abs:.3e} {} >= {DEPTH_RTOL} of the reference range {range:.4}",
            if perspective { "(log-depth)" } else { "" }
        ));
    }

    // MADE against the recorded value (DiLiGenT objects only).
    let recorded = made.iter().find(|(n, _)| *n == o.name).map(|&(_, v)| v);
    let made_now = report["metrics"]["depth"]["made"].as_f64();
    match (recorded, made_now) {
        (Some(r), Some(m)) if (m - r).abs() >= MADE_ATOL => {
            problems.push(format!("MADE {m:.4}, recorded {r:.3}"))
        }
        (Some(_), None) => problems.push("report has no metrics.depth.made".into()),
        (None, Some(_)) if o.file("depth_gt.npz").is_some() => {
            problems.push("no recorded MADE for an object with GT depth".into())
        }
        _ => {}
    }

    println!(
        "{:<22} {:>3} iters (ref {:>3}), energy {:>10.3} (ref {:>10.3}, rel {:.1e}), \
         depth median diff {:.1e} of range, MADE {}, {:.2} s{}",
        o.name,
        iterations,
        energies.len(),
        energy,
        ref_energy,
        energy_rel,
        median_abs / range,
        made_now.map_or("-".to_string(), |m| format!("{m:.4}")),
        seconds,
        if problems.is_empty() { "" } else { "  FAIL" }
    );
    problems
        .into_iter()
        .map(|p| format!("{}: {p}", o.name))
        .collect()
}

/// Fails listing every object whose parity check found a problem.
fn assert_no_problems(problems: Vec<String>) {
    assert!(
        problems.is_empty(),
        "reference parity failed:\n{}",
        problems.join("\n")
    );
}

/// The 17 objects other than Fig5_plant, one after the other: iterations,
/// final energy, depth and (DiLiGenT) MADE match the upstream reference.
#[test]
fn reference_mode_matches_upstream() {
    let made = recorded_made();
    assert_eq!(
        made.iter()
            .filter(|(n, _)| n.starts_with("Fig7_diligent/"))
            .count(),
        8,
        "the Measured table of bini-upstream.md should give MADE for the 8 DiLiGenT objects: {made:?}"
    );
    let objects = objects();
    let mut problems = Vec::new();
    let mut checked = 0;
    for o in objects.iter().filter(|o| o.name != PLANT) {
        problems.extend(check_object(o, &made));
        checked += 1;
    }
    assert_eq!(checked, 17);
    assert_no_problems(problems);
}

/// Fig5_plant (504k pixels): the same checks, in a test of its own because
/// it takes about a minute (it runs in CI; `bini bench` checks it too).
#[test]
fn reference_mode_matches_upstream_plant() {
    let objects = objects();
    let plant = objects
        .iter()
        .find(|o| o.name == PLANT)
        .expect("Fig5_plant");
    assert_no_problems(check_object(plant, &recorded_made()));
}

/// Objects on which exact inner solves under upstream's one-step stop rule
/// (`--stop-window 1 --max-iter 150`) end above the reference's inexact ones,
/// with the energy an independent scipy BiNI with a direct sparse solve ends
/// at (`scripts/bini_exact_vs_reference.py`, 2026-12-18; it reproduces the
/// recorded energies with Jacobi CG). Each IRLS step minimises the previous
/// weights' quadratic, not the final energy, so two trajectories are not
/// ordered, and the one-step rule stops on a stall (supp_limitation2, step 3)
/// or at the cap (supp_limitation3). The exact mode's own rule
/// ([`relief_bini::EXACT_STOP_WINDOW`]) runs on past both.
const ONE_STEP_RULE_ENDS_HIGHER: [(&str, f64); 3] = [
    ("Fig5_human", 2582.367673),
    ("supp_limitation2", 1083.903296),
    ("supp_limitation3", 589.953906),
];

/// The same independent scipy BiNI with a direct sparse solve and the exact
/// mode's stop rule (window 10, at most 300 steps; same script and date): its
/// IRLS iterations and final energy on the three objects above.
const EXACT_MODE_INDEPENDENT: [(&str, u64, f64); 3] = [
    ("Fig5_human", 72, 2576.617335),
    ("supp_limitation2", 83, 25.640968),
    ("supp_limitation3", 264, 533.478211),
];

/// The exact mode (its defaults) on every object but the plant (run by the
/// benchmark): the final energy is no higher than the reference's recorded
/// one (1e-9 relative slack) on all 17; on the objects of
/// [`EXACT_MODE_INDEPENDENT`] the iteration count equals the independent
/// check's and the energy matches it to 1e-6 relative.
#[test]
fn exact_solver_energy_not_above_reference() {
    let t0 = Instant::now();
    let objects = objects();
    let run: Vec<&Object> = objects.iter().filter(|o| o.name != PLANT).collect();
    assert_eq!(run.len(), 17, "17 objects besides the plant");
    assert_eq!(
        run.iter()
            .filter(|o| o.name.starts_with("Fig7_diligent/"))
            .count(),
        8,
        "8 DiLiGenT objects"
    );
    for (name, _, _) in EXACT_MODE_INDEPENDENT {
        assert!(run.iter().any(|o| o.name == name), "{name} is missing");
    }
    let mut problems = Vec::new();
    for &o in &run {
        let scratch = common::Scratch::new("exact");
        let report = stdout_json(&bini_ok(integrate_args(o, &scratch.join("out"), "exact")));
        assert_eq!(report["solver"], "exact", "{}: report.solver", o.name);
        assert_eq!(
            report["stop_window"],
            relief_bini::EXACT_STOP_WINDOW,
            "{}: report.stop_window",
            o.name
        );
        let energy = report["energy"].as_f64().expect("report.energy");
        let reference = recorded_energy(o);
        println!(
            "{:<22} exact energy {energy:.6}, reference {reference:.6}, {} iterations",
            o.name, report["iterations"]
        );
        if energy.is_nan() || energy > reference * (1.0 + 1e-9) {
            problems.push(format!(
                "{}: exact energy {energy} vs reference {reference}",
                o.name
            ));
        }
        if let Some(&(_, iterations, independent)) =
            EXACT_MODE_INDEPENDENT.iter().find(|(n, _, _)| *n == o.name)
        {
            if report["iterations"] != iterations
                || ((energy - independent) / independent).abs() >= 1e-6
            {
                problems.push(format!(
                    "{}: exact mode {} iterations, energy {energy}; independent direct solve {iterations}, {independent}",
                    o.name, report["iterations"]
                ));
            }
        }
    }
    println!(
        "exact solver, {} objects: {:.1} s",
        run.len(),
        t0.elapsed().as_secs_f64()
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Exact inner solves under upstream's stop rule end where the independent
/// direct solve ends (1e-6 relative), above the reference, on the three
/// objects of [`ONE_STEP_RULE_ENDS_HIGHER`].
#[test]
fn exact_steps_under_the_one_step_rule_match_an_independent_direct_solve() {
    let objects = objects();
    let mut problems = Vec::new();
    for (name, independent) in ONE_STEP_RULE_ENDS_HIGHER {
        let o = objects
            .iter()
            .find(|o| o.name == name)
            .unwrap_or_else(|| panic!("{name} is missing"));
        let scratch = common::Scratch::new("exact1");
        let mut args = integrate_args(o, &scratch.join("out"), "exact");
        args.extend(["--stop-window", "1", "--max-iter", "150"].map(PathBuf::from));
        let report = stdout_json(&bini_ok(args));
        let energy = report["energy"].as_f64().expect("report.energy");
        let reference = recorded_energy(o);
        println!(
            "{name:<22} exact steps, one-step rule: energy {energy:.6} ({} iterations), independent {independent:.6}, reference {reference:.6}",
            report["iterations"]
        );
        if !(((energy - independent) / independent).abs() < 1e-6 && energy > reference) {
            problems.push(format!(
                "{name}: energy {energy}, independent direct solve {independent}, reference {reference}"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The reference's final recorded energy.
fn recorded_energy(o: &Object) -> f64 {
    *read_npy_f64_1d(&o.reference("energy.npy"))
        .last()
        .expect("energy.npy is not empty")
}
