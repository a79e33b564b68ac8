//! `recon eval`: scores of reconstructed geometry. `recon eval chamfer`
//! compares two point clouds or meshes; `recon eval dtu` applies the DTU
//! protocol (mask culling, 0.2 mm sampling, observability, ground plane,
//! 20 mm cap) to a mesh of a DTU-layout scan.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use relief_geom::TriMesh;
use serde_json::json;

/// Evaluation commands.
#[derive(Subcommand, Debug)]
pub enum EvalCommand {
    /// Point-to-point Chamfer distance and F-score between two point clouds or meshes.
    Chamfer(ChamferArgs),
    /// The DTU protocol: accuracy, completeness and Chamfer in mm of a mesh of a DTU scan.
    Dtu(crate::eval_dtu::EvalDtuArgs),
}

impl EvalCommand {
    /// Runs the evaluation.
    pub fn run(self) -> Result<()> {
        match self {
            EvalCommand::Chamfer(a) => a.run(),
            EvalCommand::Dtu(a) => a.run(),
        }
    }
}

/// Options of `recon eval chamfer`.
#[derive(Args, Debug)]
pub struct ChamferArgs {
    /// Prediction: a PLY or OBJ point cloud (no faces), or a PLY, OBJ or glTF mesh.
    pub pred: PathBuf,
    /// Ground truth: a PLY or OBJ point cloud, or a PLY, OBJ or glTF mesh.
    pub gt: PathBuf,
    /// F-score threshold, in the files' units.
    #[arg(long, default_value_t = 0.01)]
    pub threshold: f64,
    /// Points sampled uniformly by area from each mesh (point clouds are taken as they are).
    #[arg(long, default_value_t = 1_000_000)]
    pub samples: usize,
    /// Seed of the mesh sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object (accuracy, completeness, chamfer, fscore, ...).
    #[arg(long)]
    pub json: bool,
}

/// Reads a PLY, OBJ or glTF file as a mesh (a point cloud has no triangles).
pub fn read_geometry(path: &Path) -> Result<TriMesh> {
    Ok(relief_io::read_mesh(path)?)
}

/// The points a file contributes: a mesh's area-uniform samples, a cloud's points.
pub fn points_of(mesh: &TriMesh, samples: usize, seed: u64, path: &Path) -> Result<Vec<[f64; 3]>> {
    if mesh.positions.is_empty() {
        bail!("no vertices: {}", path.display());
    }
    if mesh.triangles.is_empty() {
        return Ok(mesh.positions.clone());
    }
    if samples == 0 {
        bail!("--samples must be positive for a mesh: {}", path.display());
    }
    Ok(relief_metrics::sample_mesh_uniform(mesh, samples, seed))
}

impl ChamferArgs {
    fn run(self) -> Result<()> {
        let t = Instant::now();
        let pred_mesh = read_geometry(&self.pred)?;
        let gt_mesh = read_geometry(&self.gt)?;
        let pred = points_of(&pred_mesh, self.samples, self.seed, &self.pred)?;
        let gt = points_of(&gt_mesh, self.samples, self.seed.wrapping_add(1), &self.gt)?;
        let s = relief_metrics::chamfer(&pred, &gt, self.threshold, None)
            .with_context(|| format!("{} against {}", self.pred.display(), self.gt.display()))?;
        let seconds = t.elapsed().as_secs_f64();
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&json!({
                    "accuracy": s.accuracy,
                    "completeness": s.completeness,
                    "chamfer": s.chamfer,
                    "fscore": s.fscore,
                    "precision": s.precision,
                    "recall": s.recall,
                    "threshold": s.threshold,
                    "pred_points": s.pred_points,
                    "gt_points": s.gt_points,
                    "seconds": seconds,
                }))?
            );
        } else {
            println!(
                "accuracy {:.6}  completeness {:.6}  chamfer {:.6}  F-score@{} {:.4} (precision {:.4}, recall {:.4}); {} pred / {} GT points, {:.2} s",
                s.accuracy,
                s.completeness,
                s.chamfer,
                s.threshold,
                s.fscore,
                s.precision,
                s.recall,
                s.pred_points,
                s.gt_points,
                seconds
            );
        }
        Ok(())
    }
}
