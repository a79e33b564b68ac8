//! `bini bench`: every object of a BiNI-layout data folder, in both solver
//! modes, each run as its own `bini integrate` process (so seconds and peak
//! memory are whole-process numbers), beside the reference's recorded values.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use relief_geom::NormalFrame;
use serde_json::Value;

/// Benchmark both solver modes on every object under a folder.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Data folder in the BiNI layout (object folders with normal_map.png, mask.png, optional K.txt and depth_gt.npz).
    pub data: PathBuf,
    /// Folder with the reference's recorded numbers (bini-upstream.md).
    #[arg(long, default_value = "../shared/reference")]
    pub reference: PathBuf,
    /// Modes to run: the BiNI solver modes `reference` and `exact`, and `cc`
    /// (continuous components; perspective objects only).
    #[arg(long, value_delimiter = ',', default_value = "reference,exact,cc")]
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
    seconds: Option<f64>,
    made: Option<f64>,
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
                (
                    cells[0].to_string(),
                    RefRow {
                        iterations: num(cells[4]),
                        energy: num(cells[5]),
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
            "bini bench: {cores} cores; each run is one `bini integrate` process; seconds = median wall time of {} runs of that process (the reference's: its solver call only)",
            self.repeat.max(1)
        );
        println!(
            "{:<22} {:>7} {:>9} {:>5} {:>12} {:>8} {:>7} {:>7} | {:>5} {:>12} {:>8} {:>7} {:>7}",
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
            "ref.MADE"
        );
        let mut rows = Vec::new();
        // Per mode over DiLiGenT: process seconds, reference seconds, MADE,
        // objects, integration seconds.
        let mut totals: Vec<(String, f64, f64, f64, usize, f64)> = Vec::new();
        // Machine calibration: the reference mode's inner CG, in ns per pixel
        // per CG iteration (pixel-iterations, solve seconds), over every
        // reference-mode row.
        let mut calibration = (0.0f64, 0.0f64);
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
                let fmt =
                    |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
                println!(
                    "{:<22} {:>7} {:>9} {:>5} {:>12.4} {:>8.3} {:>7} {:>7} | {:>5} {:>12} {:>8} {:>7} {:>7}",
                    name,
                    r["pixels"],
                    mode,
                    r["iterations"],
                    r["energy"].as_f64().unwrap_or(f64::NAN),
                    seconds,
                    fmt(peak, 0),
                    fmt(made, 3),
                    fmt(rf.iterations, 0),
                    fmt(rf.energy, 2),
                    fmt(rf.seconds, 3),
                    fmt(rf.seconds.map(|s| s / seconds), 2),
                    fmt(rf.made, 3),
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
        if let Some(side) = self.large {
            rows.extend(large_rows(&exe, &scratch, side)?);
        }
        let _ = std::fs::remove_dir_all(&scratch);
        if let Some(p) = &self.json {
            relief_io::write_text(p, &serde_json::to_string_pretty(&rows)?)?;
        }
        Ok(())
    }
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
