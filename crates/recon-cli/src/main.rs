//! `recon`: surfaces from normals end to end. So far on photometric-stereo
//! data in the DiLiGenT layout: estimate normals (photometric stereo, ground
//! truth, or normal files from any estimator), integrate them with BiNI,
//! mesh, and score against the ground truth; make DiLiGenT-style synthetic
//! data; benchmark the pipeline. All algorithms live in the library crates;
//! this binary parses arguments, reads and writes files, and shows progress.

mod bench;
mod bench_dtu;
#[cfg(feature = "stablenormal")]
mod bench_normals;
mod bench_render;
mod bench_surfel;
mod diligent;
mod dtu;
mod dtu_mesh;
mod eval;
mod eval_dtu;
mod files;
mod fuse;
#[cfg(feature = "stablenormal")]
mod normals;
mod render;
mod sources;
mod surfel_files;
mod synth;
mod synth_dtu;
mod synth_suite;

use clap::{Parser, Subcommand};

/// Surfaces from normals: photometric stereo, normal integration, scores.
#[derive(Parser)]
#[command(name = "recon", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Normals -> BiNI -> mesh on DiLiGenT-layout objects, one table row per object and normal source.
    Diligent(diligent::DiligentArgs),
    /// Write synthetic data sets.
    #[command(subcommand)]
    Synth(synth::SynthCommand),
    /// Reconstruct a DTU-layout scan with 2D Gaussian surfels (optionally with a normal prior), mesh it and score it.
    Dtu(dtu::DtuArgs),
    /// Render a surfel PLY with a scan's camera (rgb.png, alpha/depth/normal .npy).
    Render(render::RenderArgs),
    /// Normal maps from photos (StableNormal's YOSO on candle).
    #[cfg(feature = "stablenormal")]
    #[command(subcommand)]
    Normals(normals::NormalsCommand),
    /// Fuse a DTU-layout scan's depth maps into a mesh (TSDF, marching cubes).
    Fuse(fuse::FuseArgs),
    /// Score reconstructions: Chamfer distance, F-score, the DTU protocol.
    #[command(subcommand)]
    Eval(eval::EvalCommand),
    /// Time the pipeline's phases.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Diligent(a) => a.run(),
        Command::Synth(c) => c.run(),
        Command::Dtu(a) => a.run(),
        Command::Render(a) => a.run(),
        #[cfg(feature = "stablenormal")]
        Command::Normals(c) => c.run(),
        Command::Fuse(a) => a.run(),
        Command::Eval(c) => c.run(),
        Command::Bench(c) => c.run(),
    };
    if let Err(e) = result {
        eprintln!("recon: error: {e:#}");
        std::process::exit(1);
    }
}
