//! `recon bench diligent`: the pipeline's phases timed per object (load 96
//! 16-bit images, estimate normals, integrate), medians of several runs.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use relief_bini::BiniParams;
use relief_geom::NormalFrame;

use crate::diligent::ObjectView;
use crate::sources::Source;

/// Benchmarks.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Per object of a DiLiGenT-layout folder: load, estimation, integration and total seconds.
    Diligent(BenchDiligentArgs),
    /// A DTU-style scene: TSDF fusion, marching cubes and DTU-protocol evaluation seconds, and the protocol at scale.
    Dtu(crate::bench_dtu::BenchDtuArgs),
    /// The DiLiGenT-style photometric render of a mesh: rasterisation, every light with and without cast shadows.
    Render(crate::bench_render::BenchRenderArgs),
    /// The surfel training step on a scan: seconds per iteration, forward/backward split, ns per splat-pixel evaluation, peak memory.
    Surfel(crate::bench_surfel::BenchSurfelArgs),
    /// StableNormal's YOSO step stage by stage (VAE encode, ControlNet, UNet, VAE decode), peak memory.
    #[cfg(feature = "stablenormal")]
    Normals(crate::bench_normals::BenchNormalsArgs),
}

impl BenchCommand {
    /// Runs the benchmark.
    pub fn run(self) -> Result<()> {
        match self {
            BenchCommand::Diligent(a) => a.run(),
            BenchCommand::Dtu(a) => a.run(),
            BenchCommand::Render(a) => a.run(),
            BenchCommand::Surfel(a) => a.run(),
            #[cfg(feature = "stablenormal")]
            BenchCommand::Normals(a) => a.run(),
        }
    }
}

/// Options of `recon bench diligent`.
#[derive(Args, Debug)]
pub struct BenchDiligentArgs {
    /// One object folder or a folder of them.
    pub data: PathBuf,
    /// Normal source to time (ps, ps-robust, gt, files:DIR, stablenormal:MODEL_DIR).
    #[arg(long, default_value = "ps-robust")]
    pub normals: Source,
    /// Runs per object; medians are printed.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

impl BenchDiligentArgs {
    fn run(self) -> Result<()> {
        let objects = relief_io::find_diligent_objects(&self.data)?;
        let repeats = self.repeats.max(1);
        println!(
            "recon bench diligent: {} object(s), normals {}, median of {repeats} run(s), {} threads",
            objects.len(),
            self.normals,
            rayon::current_num_threads()
        );
        println!(
            "{:<22} {:>6} {:>9} {:>8} {:>8} {:>9} {:>8} {:>8}",
            "object", "images", "size", "pixels", "load s", "estimate s", "integr s", "total s"
        );
        let mut totals = [0.0f64; 4];
        for dir in &objects {
            let mut runs = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
            let mut shape = (0, 0, 0, 0);
            for _ in 0..repeats {
                let t0 = Instant::now();
                let object = relief_io::read_diligent_object(dir)?;
                let load = t0.elapsed().as_secs_f64();
                let ov = ObjectView::of(&object);
                let projection = ov.projection;
                let view = ov.input(&object);
                let estimator = self.normals.estimator(&object, NormalFrame::OpenGl)?;
                let t1 = Instant::now();
                let normals = estimator.estimate(&view)?;
                let estimate = t1.elapsed().as_secs_f64();
                let t2 = Instant::now();
                let out = relief_bini::integrate(
                    &normals,
                    &object.mask,
                    &projection,
                    &BiniParams::default(),
                )?;
                let integrate = t2.elapsed().as_secs_f64();
                std::hint::black_box(&out.depth);
                for (v, x) in
                    runs.iter_mut()
                        .zip([load, estimate, integrate, load + estimate + integrate])
                {
                    v.push(x);
                }
                shape = (
                    object.images.len(),
                    object.mask.width(),
                    object.mask.height(),
                    object.mask.count(),
                );
            }
            let m = runs.map(median);
            for (t, x) in totals.iter_mut().zip(m) {
                *t += x;
            }
            let name = dir
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned());
            println!(
                "{:<22} {:>6} {:>9} {:>8} {:>8.3} {:>9.3} {:>8.3} {:>8.3}",
                name,
                shape.0,
                format!("{}x{}", shape.1, shape.2),
                shape.3,
                m[0],
                m[1],
                m[2],
                m[3]
            );
        }
        println!(
            "{:<22} {:>6} {:>9} {:>8} {:>8.3} {:>9.3} {:>8.3} {:>8.3}",
            "sum", "", "", "", totals[0], totals[1], totals[2], totals[3]
        );
        if totals[3] > 0.0 {
            println!(
                "shares of the total: load {:.0} %, estimate {:.0} %, integrate {:.0} %",
                100.0 * totals[0] / totals[3],
                100.0 * totals[1] / totals[3],
                100.0 * totals[2] / totals[3]
            );
        }
        Ok(())
    }
}
