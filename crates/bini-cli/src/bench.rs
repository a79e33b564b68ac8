//! `bini bench`: every object of a BiNI-layout data folder, in each solver
//! mode (the reference's inner solve, the exact mode's multigrid CG, the
//! direct sparse Cholesky, and continuous components), each run as its own
//! `bini integrate` process (so seconds and peak memory are whole-process
//! numbers), beside the reference's recorded values.
//!
//! It fails (exits non-zero, after printing the whole table) when a run
//! leaves the recorded reference ([`check_row`]): the reference mode must
//! take the recorded IRLS iteration count and end at the recorded energy
//! within [`PARITY_ENERGY_RTOL`]; the exact and direct modes must end at an
//! energy no higher than the recorded one ([`NOT_ABOVE_RTOL`] slack). The
//! recorded values are `REFERENCE/bini-upstream/<object>/energy.npy` (the
//! upstream code's per-iteration energies) or, without it, the table of
//! `REFERENCE/bini-upstream.md` (within the rounding of its printed digits).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use relief_geom::NormalFrame;
use serde_json::Value;

/// Benchmark every solver mode on every object under a folder; fail when a run leaves the recorded reference.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Data folder in the BiNI layout (object folders with normal_map.png, mask.png, optional K.txt and depth_gt.npz).
    pub data: PathBuf,
    /// Folder with the reference's recorded numbers (bini-upstream.md).
    #[arg(long, default_value = "../shared/reference")]
    pub reference: PathBuf,
    /// Modes to run: the BiNI solver modes `reference`, `exact` (multigrid
    /// CG) and `direct` (sparse Cholesky), and `cc` (continuous components;
    /// perspective objects only).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "reference,exact,direct,cc"
    )]
    pub modes: Vec<String>,
    /// Only objects whose name contains one of these.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Skip objects whose name contains one of these.
    #[arg(long, value_delimiter = ',')]
    pub skip: Vec<String>,
    /// Also write the table as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also integrate a synthetic SIDE x SIDE full-mask normal map (bumps,
    /// orthographic) and report its peak memory: the exact mode runs to the
    /// end, the reference mode one IRLS step (all its buffers are allocated
    /// before the first step, so that is its peak).
    #[arg(long, value_name = "SIDE")]
    pub large: Option<usize>,
    /// Runs per object and mode; the median wall time is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also run `cc` on objects without a K.txt, with a stand-in pinhole of
    /// this focal length in pixels centred on the image (the
    /// continuous-components reference timed Fig5_plant with 1188, its width).
    #[arg(long, value_name = "PX")]
    pub stand_in_focal: Option<f64>,
}

/// Writes a K.txt for a pinhole of focal length `focal` px centred on the
/// image of `normal_map` (pixel centres at integer coordinates).
fn write_stand_in_k(normal_map: &Path, focal: f64, path: &Path) -> Result<()> {
    let (w, h) = relief_io::read_normal_map(normal_map, NormalFrame::OpenGl, [false; 3])?
        .normals
        .size();
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, format!("{focal} 0 {cx}\n0 {focal} {cy}\n0 0 1\n"))?;
    Ok(())
}

/// One row of the reference's table.
#[derive(Clone, Debug, Default)]
struct RefRow {
    iterations: Option<f64>,
    energy: Option<f64>,
    /// Half a unit of the last digit the table prints of the energy.
    energy_rounding: f64,
    seconds: Option<f64>,
    made: Option<f64>,
}

/// Relative tolerance of the reference mode's final energy against the
/// recorded one: the reference parity test's (`ENERGY_RTOL` of
/// `tests/reference_parity.rs`). The reference mode reproduces the upstream
/// arithmetic; what is left is summation order, 1e-7 or less when measured.
pub const PARITY_ENERGY_RTOL: f64 = 1e-4;

/// Relative slack of "the exact and direct modes end no higher than the
/// recorded energy" (as `exact_solver_energy_not_above_reference` of the
/// parity tests): round-off only.
pub const NOT_ABOVE_RTOL: f64 = 1e-9;

/// What the reference recorded for one object: its IRLS iteration count
/// and final energy, and how exactly the energy is known (absolute).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recorded {
    pub iterations: Option<u64>,
    pub energy: f64,
    pub energy_rounding: f64,
}

/// The recorded values of `name`: `energy.npy` under `reference/bini-upstream/`
/// when there is one (exact values), else the markdown table's row.
fn recorded(reference: &Path, name: &str, row: &RefRow) -> Result<Option<Recorded>> {
    let npy = reference
        .join("bini-upstream")
        .join(name)
        .join("energy.npy");
    if npy.exists() {
        let bytes = std::fs::read(&npy).with_context(|| format!("reading {}", npy.display()))?;
        let energies: Vec<f64> = npyz::NpyFile::new(&bytes[..])
            .and_then(|f| f.into_vec::<f64>())
            .with_context(|| format!("{}: not a float64 .npy", npy.display()))?;
        return Ok(energies.last().map(|&energy| Recorded {
            iterations: Some(energies.len() as u64),
            energy,
            energy_rounding: 0.0,
        }));
    }
    Ok(row.energy.map(|energy| Recorded {
        iterations: row.iterations.map(|i| i as u64),
        energy,
        energy_rounding: row.energy_rounding,
    }))
}

/// Where one run leaves the recorded reference (empty: it does not). The
/// reference mode must take the recorded iteration count and end within
/// [`PARITY_ENERGY_RTOL`] of the recorded energy; `exact` and `direct` must
/// end no higher than it ([`NOT_ABOVE_RTOL`]); other modes (`cc`) have no
/// recorded BiNI values. A non-finite energy always fails.
pub fn check_row(mode: &str, iterations: u64, energy: f64, rec: &Recorded) -> Vec<String> {
    let mut problems = Vec::new();
    let r = rec.energy;
    match mode {
        "reference" => {
            if let Some(it) = rec.iterations {
                if iterations != it {
                    problems.push(format!("{iterations} IRLS iterations, recorded {it}"));
                }
            }
            let allowed = PARITY_ENERGY_RTOL * r.abs() + rec.energy_rounding;
            let within = (energy - r).abs() <= allowed;
            if !within {
                problems.push(format!(
                    "energy {energy}, recorded {r} (relative difference {:.2e} > {PARITY_ENERGY_RTOL:e})",
                    (energy - r).abs() / r.abs()
                ));
            }
        }
        "exact" | "direct" => {
            let not_above = energy <= r * (1.0 + NOT_ABOVE_RTOL) + rec.energy_rounding;
            if !not_above {
                problems.push(format!("energy {energy} above the recorded {r}"));
            }
        }
        _ if !energy.is_finite() => problems.push(format!("energy {energy}")),
        _ => {}
    }
    problems
}

fn parse_reference(md: &str) -> Vec<(String, RefRow)> {
    let num = |s: &str| {
        s.trim()
            .replace(',', "")
            .split_whitespace()
            .next()?
            .parse::<f64>()
            .ok()
    };
    md.lines()
        .filter(|l| l.starts_with('|'))
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            (cells.len() == 8 && num(cells[3]).is_some()).then(|| {
                let decimals = cells[5]
                    .split_whitespace()
                    .next()
                    .and_then(|v| v.split_once('.'))
                    .map_or(0, |(_, f)| f.len());
                (
                    cells[0].to_string(),
                    RefRow {
                        iterations: num(cells[4]),
                        energy: num(cells[5]),
                        energy_rounding: 0.5 * 10f64.powi(-(decimals as i32)),
                        seconds: num(cells[6]),
                        made: num(cells[7]),
                    },
                )
            })
        })
        .collect()
}

/// Object folders (those holding normal_map.png), one level of nesting deep.
pub fn objects(root: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .with_context(|| format!("cannot list {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    for d in dirs {
        let name = d.file_name().unwrap().to_string_lossy().to_string();
        if d.join("normal_map.png").exists() {
            out.push((name, d));
        } else {
            let mut sub: Vec<PathBuf> = std::fs::read_dir(&d)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("normal_map.png").exists())
                .collect();
            sub.sort();
            for s in sub {
                let n = format!("{name}/{}", s.file_name().unwrap().to_string_lossy());
                out.push((n, s));
            }
        }
    }
    if out.is_empty() {
        bail!(
            "no object folder (with normal_map.png) found under {}",
            root.display()
        );
    }
    Ok(out)
}

impl BenchArgs {
    pub fn run(self) -> Result<()> {
        let md_path = self.reference.join("bini-upstream.md");
        let reference = std::fs::read_to_string(&md_path)
            .map(|s| parse_reference(&s))
            .unwrap_or_else(|_| {
                eprintln!(
                    "bini bench: no reference table at {} (ratios left empty)",
                    md_path.display()
                );
                Vec::new()
            });
        let exe = std::env::current_exe()?;
        let scratch = std::env::temp_dir().join(format!("bini-bench-{}", std::process::id()));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        println!(
            "bini bench: {cores} cores; each run is one `bini integrate` process; seconds = median wall time of {} runs of that process (the reference's: its solver call only); check = against the recorded iterations and energy",
            self.repeat.max(1)
        );
        println!(
            "{:<22} {:>7} {:>9} {:>5} {:>12} {:>8} {:>7} {:>7} | {:>5} {:>12} {:>8} {:>7} {:>7} {:>5}",
            "object",
            "pixels",
            "mode",
            "iters",
            "energy",
            "seconds",
            "peakMiB",
            "MADE",
            "ref.it",
            "ref.energy",
            "ref.s",
            "ratio",
            "ref.MADE",
            "check"
        );
        let mut rows = Vec::new();
        // Per mode over DiLiGenT: process seconds, reference seconds, MADE,
        // objects, integration seconds.
        let mut totals: Vec<(String, f64, f64, f64, usize, f64)> = Vec::new();
        // Machine calibration: the reference mode's inner CG, in ns per pixel
        // per CG iteration (pixel-iterations, solve seconds), over every
        // reference-mode row.
        let mut calibration = (0.0f64, 0.0f64);
        // Runs that left the recorded reference.
        let mut failures: Vec<String> = Vec::new();
        for (name, dir) in objects(&self.data)? {
            if !self.only.is_empty() && !self.only.iter().any(|o| name.contains(o.as_str())) {
                continue;
            }
            if self.skip.iter().any(|s| name.contains(s.as_str())) {
                continue;
            }
            let rf = reference
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, r)| r.clone())
                .unwrap_or_default();
            for mode in &self.modes {
                let own_k = dir.join("K.txt");
                let out = scratch.join(name.replace('/', "_")).join(mode);
                let k_path = match (own_k.exists(), mode == "cc", self.stand_in_focal) {
                    (true, _, _) => Some(own_k),
                    (false, true, Some(focal)) => {
                        let k = scratch.join(name.replace('/', "_")).join("stand-in-K.txt");
                        write_stand_in_k(&dir.join("normal_map.png"), focal, &k)?;
                        println!("{name}: cc with a stand-in camera, f = {focal} px, centred");
                        Some(k)
                    }
                    (false, true, None) => continue,
                    (false, false, _) => None,
                };
                let mut cmd = Command::new(&exe);
                cmd.arg("integrate")
                    .arg(dir.join("normal_map.png"))
                    .arg("--mask")
                    .arg(dir.join("mask.png"));
                if mode == "cc" {
                    cmd.args(["--method", "cc"]);
                } else {
                    cmd.args(["--solver", mode]);
                }
                cmd.args(["--quiet", "--json", "-o"]).arg(&out);
                if let Some(k) = &k_path {
                    cmd.arg("--intrinsics").arg(k);
                }
                if dir.join("depth_gt.npz").exists() {
                    cmd.arg("--gt-depth").arg(dir.join("depth_gt.npz"));
                }
                let mut times = Vec::with_capacity(self.repeat.max(1));
                let mut last = None;
                for _ in 0..self.repeat.max(1) {
                    let t0 = Instant::now();
                    let o = cmd
                        .output()
                        .with_context(|| format!("running {}", exe.display()))?;
                    times.push(t0.elapsed().as_secs_f64());
                    if !o.status.success() {
                        bail!(
                            "{name} ({mode}) failed: {}",
                            String::from_utf8_lossy(&o.stderr)
                        );
                    }
                    last = Some(o);
                }
                times.sort_by(f64::total_cmp);
                let seconds = times[times.len() / 2];
                let output = last.expect("at least one run");
                let r: Value = serde_json::from_slice(&output.stdout)?;
                let made = r["metrics"]["depth"]["made"].as_f64();
                let integrate_s = r["seconds"]["integrate"].as_f64().unwrap_or(f64::NAN);
                let peak = r["peak_memory_mib"].as_f64();
                let energy = r["energy"].as_f64().unwrap_or(f64::NAN);
                let check = match recorded(&self.reference, &name, &rf)? {
                    Some(rec) => {
                        let iterations = r["iterations"].as_u64().unwrap_or(0);
                        let problems = check_row(mode, iterations, energy, &rec);
                        failures.extend(problems.iter().map(|p| format!("{name} ({mode}): {p}")));
                        if problems.is_empty() {
                            "ok"
                        } else {
                            "FAIL"
                        }
                    }
                    None => "-",
                };
                let fmt =
                    |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
                println!(
                    "{:<22} {:>7} {:>9} {:>5} {:>12.4} {:>8.3} {:>7} {:>7} | {:>5} {:>12} {:>8} {:>7} {:>7} {:>5}",
                    name,
                    r["pixels"],
                    mode,
                    r["iterations"],
                    energy,
                    seconds,
                    fmt(peak, 0),
                    fmt(made, 3),
                    fmt(rf.iterations, 0),
                    fmt(rf.energy, 2),
                    fmt(rf.seconds, 3),
                    fmt(rf.seconds.map(|s| s / seconds), 2),
                    fmt(rf.made, 3),
                    check,
                );
                if mode == "reference" {
                    if let (Some(px), Some(cg), Some(solve)) = (
                        r["pixels"].as_f64(),
                        r["cg_iterations"].as_f64(),
                        r["seconds"]["solve"].as_f64(),
                    ) {
                        calibration.0 += px * cg;
                        calibration.1 += solve;
                    }
                }
                if name.starts_with("Fig7_diligent/") {
                    match totals.iter_mut().find(|t| t.0 == *mode) {
                        Some(t) => {
                            t.1 += seconds;
                            t.2 += rf.seconds.unwrap_or(0.0);
                            t.3 += made.unwrap_or(0.0);
                            t.4 += 1;
                            t.5 += integrate_s;
                        }
                        None => totals.push((
                            mode.clone(),
                            seconds,
                            rf.seconds.unwrap_or(0.0),
                            made.unwrap_or(0.0),
                            1,
                            integrate_s,
                        )),
                    }
                }
                rows.push(serde_json::json!({
                    "object": name, "mode": mode, "pixels": r["pixels"], "iterations": r["iterations"],
                    "energy": r["energy"], "seconds": seconds, "integrate_seconds": integrate_s, "peak_memory_mib": peak, "made": made,
                    "reference": {"iterations": rf.iterations, "energy": rf.energy, "seconds": rf.seconds, "made": rf.made},
                    "check": check,
                }));
                let _ = std::fs::remove_dir_all(&out);
            }
        }
        for (mode, s, rs, made, n, integrate_s) in &totals {
            println!(
                "DiLiGenT ({n} objects), {mode}: {s:.3} s total ({integrate_s:.3} s integrating) vs reference {rs:.2} s ({:.2}x), mean MADE {:.3} mm",
                rs / s,
                made / *n as f64
            );
        }
        if calibration.0 > 0.0 {
            println!(
                "machine: the reference mode's inner CG ran at {:.2} ns per pixel per CG iteration \
                 (on DiLiGenT's eight, the prototype in bini-upstream.md measured 2.06 ns on 2 threads \
                 on this machine kind; higher means a slower machine today, and the times above scale with it)",
                calibration.1 / calibration.0 * 1e9
            );
        }
        for line in direct_vs_exact(&rows) {
            println!("{line}");
        }
        if let Some(side) = self.large {
            rows.extend(large_rows(&exe, &scratch, side)?);
        }
        let _ = std::fs::remove_dir_all(&scratch);
        if let Some(p) = &self.json {
            relief_io::write_text(p, &serde_json::to_string_pretty(&rows)?)?;
        }
        if !failures.is_empty() {
            bail!(
                "{} run(s) left the recorded reference:\n  {}",
                failures.len(),
                failures.join("\n  ")
            );
        }
        Ok(())
    }
}

/// "AMG-CG vs Cholesky", measured: per object run in both `exact` and
/// `direct` mode, their seconds and peak memory side by side, and the sums
/// over DiLiGenT's objects.
fn direct_vs_exact(rows: &[Value]) -> Vec<String> {
    let find = |object: &Value, mode: &str| {
        rows.iter()
            .find(|r| r["object"] == *object && r["mode"] == mode)
    };
    let mut lines = Vec::new();
    let (mut s_exact, mut s_direct, mut n) = (0.0, 0.0, 0);
    for r in rows.iter().filter(|r| r["mode"] == "exact") {
        let Some(d) = find(&r["object"], "direct") else {
            continue;
        };
        let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        let (se, sd) = (f(r, "seconds"), f(d, "seconds"));
        lines.push(format!(
            "direct (Cholesky) vs exact (AMG-CG), {}: {sd:.3} s vs {se:.3} s ({:.2}x), peak {:.0} MiB vs {:.0} MiB, {} vs {} IRLS steps",
            r["object"].as_str().unwrap_or("?"),
            sd / se,
            f(d, "peak_memory_mib"),
            f(r, "peak_memory_mib"),
            d["iterations"],
            r["iterations"],
        ));
        if r["object"]
            .as_str()
            .is_some_and(|o| o.starts_with("Fig7_diligent/"))
        {
            s_exact += se;
            s_direct += sd;
            n += 1;
        }
    }
    if n > 0 {
        lines.push(format!(
            "direct vs exact, DiLiGenT ({n} objects): {s_direct:.3} s vs {s_exact:.3} s ({:.2}x)",
            s_direct / s_exact
        ));
    }
    lines
}

/// The `--large` rows: memory on a big full-mask map.
fn large_rows(exe: &Path, scratch: &Path, side: usize) -> Result<Vec<Value>> {
    let dir = scratch.join(format!("large-{side}"));
    let status = Command::new(exe)
        .args(["sample", "--surface", "bumps", "--ortho", "--width"])
        .arg(side.to_string())
        .arg("--height")
        .arg(side.to_string())
        .arg("-o")
        .arg(&dir)
        .output()?;
    if !status.status.success() {
        bail!(
            "bini sample failed: {}",
            String::from_utf8_lossy(&status.stderr)
        );
    }
    let mut rows = Vec::new();
    for (mode, extra) in [("exact", vec![]), ("reference", vec!["--max-iter", "1"])] {
        let t0 = Instant::now();
        let o = Command::new(exe)
            .arg("integrate")
            .arg(dir.join("normal_map.png"))
            .arg("--mask")
            .arg(dir.join("mask.png"))
            .args(["--solver", mode, "--quiet", "--json", "-o"])
            .arg(dir.join(format!("out-{mode}")))
            .args(&extra)
            .output()?;
        let seconds = t0.elapsed().as_secs_f64();
        if !o.status.success() {
            bail!(
                "large {mode} failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        let r: Value = serde_json::from_slice(&o.stdout)?;
        println!(
            "synthetic {side}x{side} full mask, {mode}{}: {} px, {} iterations, {seconds:.1} s, peak memory {:.0} MiB",
            if extra.is_empty() { "" } else { " (1 IRLS step)" },
            r["pixels"],
            r["iterations"],
            r["peak_memory_mib"].as_f64().unwrap_or(f64::NAN)
        );
        rows.push(serde_json::json!({
            "object": format!("synthetic-{side}"), "mode": mode, "pixels": r["pixels"],
            "iterations": r["iterations"], "seconds": seconds, "peak_memory_mib": r["peak_memory_mib"],
        }));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(iterations: u64, energy: f64) -> Recorded {
        Recorded {
            iterations: Some(iterations),
            energy,
            energy_rounding: 0.0,
        }
    }

    #[test]
    fn the_reference_mode_must_match_iterations_and_energy() {
        let r = rec(142, 25646.11);
        assert!(check_row("reference", 142, 25646.11 * (1.0 + 0.9e-4), &r).is_empty());
        assert!(check_row("reference", 142, 25646.11 * (1.0 - 0.9e-4), &r).is_empty());
        let p = check_row("reference", 143, 25646.11, &r);
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(p[0].contains("143 IRLS iterations, recorded 142"), "{p:?}");
        let p = check_row("reference", 142, 25646.11 * (1.0 + 1.1e-4), &r);
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(p[0].contains("energy"), "{p:?}");
        assert_eq!(check_row("reference", 1, f64::NAN, &r).len(), 2);
    }

    #[test]
    fn exact_modes_must_not_end_above_the_recorded_energy() {
        let r = rec(142, 1000.0);
        for mode in ["exact", "direct"] {
            // Any iteration count, any lower energy.
            assert!(check_row(mode, 300, 500.0, &r).is_empty());
            assert!(check_row(mode, 7, 1000.0 * (1.0 + 0.5e-9), &r).is_empty());
            assert_eq!(check_row(mode, 7, 1000.0 * (1.0 + 2e-9), &r).len(), 1);
            assert_eq!(check_row(mode, 7, f64::NAN, &r).len(), 1);
        }
        // Continuous components have no recorded BiNI energy.
        assert!(check_row("cc", 3, 5000.0, &r).is_empty());
        assert_eq!(check_row("cc", 3, f64::INFINITY, &r).len(), 1);
    }

    #[test]
    fn the_table_energy_counts_with_its_rounding() {
        let md = "| object | H x W | proj | pixels | IRLS iters | final energy | solver call s | MADE mm |\n\
                  |---|---|---|---|---|---|---|---|\n\
                  | supp_limitation3 | 64x64 | ortho | 4,096 | 150 | 589.9 | 0.678 | |\n\
                  | Fig5_plant | 1188x1188 | ortho | 503,840 | 142 | 25646.11 | 424.1 (peak memory 811 MiB) | |\n";
        let rows = parse_reference(md);
        assert_eq!(rows.len(), 2, "{rows:?}");
        let (name, row) = &rows[0];
        assert_eq!(name, "supp_limitation3");
        assert_eq!((row.iterations, row.energy), (Some(150.0), Some(589.9)));
        assert!((row.energy_rounding - 0.05).abs() < 1e-12);
        assert!((rows[1].1.energy_rounding - 0.005).abs() < 1e-12);
        // The table's row stands in when there is no energy.npy.
        let r = recorded(Path::new("/nonexistent"), name, row)
            .unwrap()
            .unwrap();
        assert_eq!(r.iterations, Some(150));
        // 589.953906 (the upstream's unrounded value) is within the rounding
        // of 589.9 and the relative tolerance; 590.1 is not.
        assert!(check_row("reference", 150, 589.953906, &r).is_empty());
        assert_eq!(check_row("reference", 150, 590.1, &r).len(), 1);
    }
}
