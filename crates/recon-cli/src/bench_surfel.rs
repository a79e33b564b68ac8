//! `recon bench surfel`: the surfel rasteriser and training step on a scan
//! (seconds per iteration, forward and backward split, nanoseconds per
//! splat-pixel evaluation, surfels, peak memory).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use relief_surfel::init::{init_scene, InitParams};
use relief_surfel::{TrainParams, Trainer};

use crate::dtu::{load_scan, training_views, PriorFrame};

/// Options of `recon bench surfel`.
#[derive(Args, Debug)]
pub struct BenchSurfelArgs {
    /// The scan folder (or a folder holding scanN/), e.g. made by `recon synth dtu`.
    #[arg(long)]
    pub data_dir: PathBuf,
    /// DTU scan number.
    #[arg(long, default_value_t = 24)]
    pub scan: u32,
    /// Divide the image size by R (default: as `recon dtu`).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Surfels to start from (random in the masks' visual hull).
    #[arg(long, default_value_t = 100_000)]
    pub surfels: usize,
    /// Training iterations to time (without densification).
    #[arg(long, default_value_t = 30)]
    pub iterations: usize,
    /// Iterations run first and not timed.
    #[arg(long, default_value_t = 20)]
    pub warmup: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Peak resident memory of this process (Linux `VmHWM`), MiB.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

impl BenchSurfelArgs {
    /// Runs the benchmark and prints one table.
    pub fn run(self) -> Result<()> {
        let loaded = load_scan(
            &self.data_dir,
            self.scan,
            self.resolution,
            "auto",
            PriorFrame::Opengl,
            true,
            0,
        )?;
        let views = training_views(&loaded);
        let (scene, _) = init_scene(
            &views,
            &InitParams {
                count: self.surfels,
                ..InitParams::default()
            },
        )?;
        // The 7,000-iteration preset's losses, all on, no densification.
        let mut params = TrainParams::for_iterations(7000);
        params.distortion_from = 0;
        params.normal_from = 0;
        params.densify_until = 0;
        let mut trainer = Trainer::new(scene, &views, params)?;
        for _ in 0..self.warmup {
            trainer.step(&views)?;
        }
        let (mut total, mut fwd, mut bwd, mut loss, mut upd, mut ns) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let mut evals = Vec::new();
        let mut proj = Vec::new();
        let mut entries = Vec::new();
        let mut ns_b = Vec::new();
        let t = Instant::now();
        for _ in 0..self.iterations.max(1) {
            let i = trainer.step(&views)?;
            let f = i.raster.seconds_project + i.raster.seconds_forward;
            total.push(i.seconds);
            fwd.push(f);
            proj.push(i.raster.seconds_project);
            entries.push(i.raster.tile_entries as f64);
            bwd.push(i.raster.seconds_backward);
            loss.push(i.seconds_losses);
            upd.push(i.seconds_update);
            evals.push(i.raster.evaluations as f64);
            ns.push(i.raster.seconds_forward * 1e9 / i.raster.evaluations.max(1) as f64);
            ns_b.push(i.raster.seconds_backward * 1e9 / i.raster.evaluations.max(1) as f64);
        }
        let cam = &loaded.scan.cameras[0];
        println!(
            "recon bench surfel: {} ({} views at {} x {}), {} surfels, {} threads, {} timed iterations after {} ({:.1} s)",
            loaded.folder.display(),
            views.len(),
            cam.width,
            cam.height,
            trainer.state.scene.len(),
            rayon::current_num_threads(),
            self.iterations,
            self.warmup,
            t.elapsed().as_secs_f64()
        );
        println!("{:<34} {:>10}", "median per iteration", "");
        println!("{:<34} {:>10.4} s", "  step", median(total));
        println!(
            "{:<34} {:>10.4} s",
            "  forward (preprocess, bin, composite)",
            median(fwd)
        );
        println!(
            "{:<34} {:>10.4} s",
            "  backward (pixels, surfels)",
            median(bwd)
        );
        println!("{:<34} {:>10.4} s", "  losses", median(loss));
        println!("{:<34} {:>10.4} s", "  Adam", median(upd));
        println!(
            "{:<34} {:>10.2} M",
            "  splat-pixel evaluations",
            median(evals) / 1e6
        );
        println!(
            "{:<34} {:>10.2} ns",
            "  forward ns per evaluation",
            median(ns)
        );
        println!(
            "{:<34} {:>10.0} MiB",
            "peak memory",
            peak_memory_mib().unwrap_or(f64::NAN)
        );
        Ok(())
    }
}
