//! `recon eval dtu`: the DTU protocol on a mesh of a DTU-layout scan.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use relief_geom::{mat4_inverse, Camera, Mask, Mat4, TriMesh};
use relief_io::{DtuReadOptions, DtuScan};
use relief_metrics::{DistanceLimit, DtuParams, DtuScores};
use serde_json::json;

use crate::eval::read_geometry;

/// The frame a mesh to evaluate is stored in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MeshFrame {
    /// The scan's unit-sphere frame (what 2DGS and NeuS extract meshes in).
    Unit,
    /// DTU world millimetres.
    Mm,
}

/// How distances beyond `--max-dist` count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LimitArg {
    /// Capped at the limit (the protocol as relief states it).
    Cap,
    /// Left out of the means (the Python script of 2DGS and NeuS).
    Exclude,
}

/// Options of `recon eval dtu`.
#[derive(Args, Debug)]
pub struct EvalDtuArgs {
    /// The mesh to evaluate (PLY, OBJ or glTF).
    pub mesh: PathBuf,
    /// DTU scan number.
    #[arg(long)]
    pub scan: u32,
    /// Folder holding the scan (`scanN/` in the IDR layout or `dtu_scanN/` in the NeuS layout, with cameras and masks), or the scan folder itself.
    #[arg(long)]
    pub data_dir: PathBuf,
    /// Folder holding the evaluation files `Points/stl/stlNNN_total.ply`, `ObsMask/ObsMaskN_10.mat`, `ObsMask/PlaneN.mat` (default: the data folder).
    #[arg(long)]
    pub eval_dir: Option<PathBuf>,
    /// Frame the mesh is stored in.
    #[arg(long, value_enum, default_value_t = MeshFrame::Unit)]
    pub mesh_frame: MeshFrame,
    /// Mask dilation for culling, pixels.
    #[arg(long, default_value_t = relief_metrics::DTU_MASK_DILATION_PX)]
    pub dilation: usize,
    /// Distance limit, mm.
    #[arg(long, default_value_t = relief_metrics::DTU_MAX_DIST_MM)]
    pub max_dist: f64,
    /// Cap distances at the limit, or exclude them.
    #[arg(long, value_enum, default_value_t = LimitArg::Cap)]
    pub limit: LimitArg,
    /// F-score threshold, mm.
    #[arg(long, default_value_t = relief_metrics::DEFAULT_DTU_FSCORE_THRESHOLD_MM)]
    pub threshold: f64,
    /// Evaluate meshes with edges shared by more than two triangles too.
    #[arg(long)]
    pub allow_non_manifold: bool,
    /// Print one JSON object (accuracy, completeness, chamfer, fscore in mm, ...).
    #[arg(long)]
    pub json: bool,
}

/// The scan folder for scan `n` under `dir` (or `dir` itself).
pub fn scan_folder(dir: &Path, n: u32) -> Result<PathBuf> {
    for name in [format!("scan{n}"), format!("dtu_scan{n}")] {
        let p = dir.join(name);
        if p.is_dir() {
            return Ok(p);
        }
    }
    if ["cameras.npz", "cameras_sphere.npz"]
        .iter()
        .any(|f| dir.join(f).is_file())
    {
        return Ok(dir.to_path_buf());
    }
    bail!(
        "no DTU scan {n} (looked for scan{n}/ and dtu_scan{n}/, or cameras.npz in the folder itself): {}",
        dir.display()
    )
}

/// The cameras and masks (no images) of scan `n` under `dir`, and its folder.
pub fn read_scan_geometry(dir: &Path, n: u32) -> Result<(PathBuf, DtuScan)> {
    let folder = scan_folder(dir, n)?;
    let scan = relief_io::read_dtu_scan(
        &folder,
        &DtuReadOptions {
            downscale: 1,
            load_images: false,
        },
    )?;
    Ok((folder, scan))
}

/// Culls `mesh_unit` by the masks of the unit-frame `cameras`, turns it to
/// millimetres by `mm_from_unit` and scores it with the DTU protocol;
/// returns the scores and the vertices left after culling.
pub fn evaluate(
    mesh_unit: &TriMesh,
    cameras: &[Camera],
    masks: &[Mask],
    mm_from_unit: &Mat4,
    eval: &relief_io::DtuEvalFiles,
    params: &DtuParams,
) -> Result<(DtuScores, usize)> {
    let culled =
        relief_metrics::cull_mesh_by_masks(mesh_unit, cameras, masks, params.mask_dilation_px)?;
    let kept = culled.vertex_count();
    let mesh_mm = culled.mapped(mm_from_unit);
    let scores =
        relief_metrics::dtu_evaluate(&mesh_mm, &eval.points, &eval.observable, eval.plane, params)?;
    Ok((scores, kept))
}

impl EvalDtuArgs {
    /// Runs the evaluation and prints the scores.
    pub fn run(self) -> Result<()> {
        let t = Instant::now();
        let mesh = read_geometry(&self.mesh)?;
        if mesh.triangles.is_empty() {
            bail!(
                "the DTU protocol samples a mesh's surface; this file has no faces: {}",
                self.mesh.display()
            );
        }
        let report = relief_mesh::manifold_report(&mesh);
        if report.non_manifold_edges > 0 && !self.allow_non_manifold {
            bail!(
                "mesh is not manifold ({report}); pass --allow-non-manifold to evaluate it anyway: {}",
                self.mesh.display()
            );
        }
        let (folder, scan) = read_scan_geometry(&self.data_dir, self.scan)?;
        if scan.masks.is_empty() {
            bail!(
                "scan has no mask/ folder; the DTU protocol culls the mesh with the views' masks (IDR and NeuS scans hold them): {}",
                folder.join("mask").display()
            );
        }
        let eval_dir = self.eval_dir.as_deref().unwrap_or(&self.data_dir);
        let eval = relief_io::read_dtu_eval(eval_dir, self.scan)?;
        let mesh_unit = match self.mesh_frame {
            MeshFrame::Unit => mesh,
            MeshFrame::Mm => {
                let unit_from_mm = mat4_inverse(&scan.mm_from_unit())
                    .context("the scan's scale matrix is not invertible")?;
                mesh.mapped(&unit_from_mm)
            }
        };
        let params = DtuParams {
            mask_dilation_px: self.dilation,
            max_dist_mm: self.max_dist,
            distance_limit: match self.limit {
                LimitArg::Cap => DistanceLimit::Cap,
                LimitArg::Exclude => DistanceLimit::Exclude,
            },
            fscore_threshold_mm: self.threshold,
            ..DtuParams::default()
        };
        let (s, kept) = evaluate(
            &mesh_unit,
            &scan.cameras,
            &scan.masks,
            &scan.mm_from_unit(),
            &eval,
            &params,
        )
        .with_context(|| format!("evaluating {}", self.mesh.display()))?;
        let seconds = t.elapsed().as_secs_f64();
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&json!({
                    "scan": self.scan,
                    "accuracy": s.accuracy_mm,
                    "completeness": s.completeness_mm,
                    "chamfer": s.chamfer_mm,
                    "fscore": s.fscore,
                    "precision": s.precision,
                    "recall": s.recall,
                    "fscore_threshold_mm": self.threshold,
                    "units": "mm",
                    "vertices_after_culling": kept,
                    "pred_points_sampled": s.pred_points_sampled,
                    "pred_points_evaluated": s.pred_points_evaluated,
                    "gt_points_evaluated": s.gt_points_evaluated,
                    "seconds": seconds,
                }))?
            );
        } else {
            println!(
                "scan {}: accuracy {:.3} mm  completeness {:.3} mm  chamfer {:.3} mm  F-score@{} mm {:.4}; {} mesh / {} GT points evaluated, {:.1} s",
                self.scan,
                s.accuracy_mm,
                s.completeness_mm,
                s.chamfer_mm,
                self.threshold,
                s.fscore,
                s.pred_points_evaluated,
                s.gt_points_evaluated,
                seconds
            );
        }
        Ok(())
    }
}
