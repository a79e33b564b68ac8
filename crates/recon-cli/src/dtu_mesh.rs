//! What `recon dtu` does with a trained scene: TSDF fusion of the median
//! depths (2DGS's DTU meshing), renders, PSNR, agreement with the masks and
//! the DTU scores.

use std::path::Path;

use anyhow::Result;
use relief_geom::{Grid, TriMesh};
use relief_io::DtuScan;
use relief_mesh::{TsdfParams, TsdfVolume};
use relief_metrics::DtuParams;
use relief_surfel::loss::psnr;
use relief_surfel::{Real, TrainView, Trainer, View};
use serde_json::{json, Value};

use crate::dtu::LoadedScan;

/// Depth pixels whose alpha is below this are not fused (2DGS: 0.5).
pub const FUSE_MIN_ALPHA: Real = 0.5;

/// The fused mesh.
pub struct Fused {
    /// The largest component, unit-sphere frame.
    pub mesh_unit: TriMesh,
}

/// The median depth of a frame as a depth map: NaN where alpha is below
/// [`FUSE_MIN_ALPHA`], outside `mask`, or where nothing was hit.
pub fn fusable_depth(
    frame: &relief_surfel::Frame,
    mask: Option<&relief_geom::Mask>,
) -> relief_geom::DepthMap {
    Grid::from_fn(frame.width, frame.height, |x, y| {
        let i = y * frame.width + x;
        let inside = mask.is_none_or(|m| m.at(x, y));
        let d = frame.depth_median[i];
        if inside && frame.alpha[i] >= FUSE_MIN_ALPHA && d > 0.0 {
            d as f64
        } else {
            f64::NAN
        }
    })
}

/// Renders every view (SH degree 0, as 2DGS meshes) and fuses the median
/// depths with 2DGS's DTU settings (voxel 0.004, truncation 0.016, depth
/// cut-off 3, unit-sphere frame); keeps the largest component.
pub fn fuse_views(trainer: &mut Trainer, scan: &DtuScan) -> Result<Fused> {
    let mut volume = TsdfVolume::new(&TsdfParams::default())?;
    for (i, camera) in scan.cameras.iter().enumerate() {
        let view = View::from_camera(camera);
        let frame = trainer.render(&view, 0);
        let depth = fusable_depth(frame, scan.masks.get(i));
        volume.integrate(&depth, camera, None)?;
    }
    let mesh = volume.extract_mesh();
    if mesh.triangles.is_empty() {
        anyhow::bail!("fusion produced an empty mesh: no view rendered alpha above {FUSE_MIN_ALPHA} (training diverged, or the surfels left the cameras' views)");
    }
    Ok(Fused {
        mesh_unit: relief_mesh::largest_component(&mesh),
    })
}

/// The unit normal map of a frame (camera frame, NaN where alpha < 0.5).
fn normal_map(frame: &relief_surfel::Frame) -> relief_geom::NormalMap {
    Grid::from_fn(frame.width, frame.height, |x, y| {
        let i = y * frame.width + x;
        let n = frame.normal[i].map(|v| v as f64);
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if frame.alpha[i] >= FUSE_MIN_ALPHA && len > 0.0 {
            n.map(|v| v / len)
        } else {
            [f64::NAN; 3]
        }
    })
}

/// Writes RGB, normal and depth PNGs of the first, middle and last views
/// into `dir` (`view_NNN_rgb.png`, `_normal.png`, `_depth.png`).
pub fn write_renders(
    trainer: &mut Trainer,
    scan: &DtuScan,
    views: &[TrainView],
    dir: &Path,
) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let n = views.len();
    let mut picks = vec![0, n / 2, n - 1];
    picks.dedup();
    for i in picks {
        let frame = trainer.render(&views[i].view, 3).clone();
        let (w, h) = (frame.width, frame.height);
        let rgb: Vec<u8> = frame
            .rgb
            .iter()
            .flat_map(|c| c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect();
        relief_io::write_png_rgb8(&dir.join(format!("view_{i:03}_rgb.png")), w, h, &rgb)?;
        let normals = normal_map(&frame);
        let valid = normals.map(|n| n[0].is_finite());
        relief_io::write_normals_png(
            &dir.join(format!("view_{i:03}_normal.png")),
            &normals,
            &valid,
        )?;
        let depth = fusable_depth(&frame, scan.masks.get(i));
        relief_io::write_rgb_png(
            &dir.join(format!("view_{i:03}_depth.png")),
            &relief_viz::depth_picture(&depth, ""),
        )?;
    }
    Ok(())
}

/// Image scores over the training views.
pub struct ViewScores {
    /// Mean PSNR (dB) against the training images (times the mask where
    /// there is one).
    pub psnr: f64,
    /// Mean angle between the rendered normal and the prior, degrees, over
    /// pixels with a prior and alpha above 0.5 (None without a prior).
    pub prior_angle_deg: Option<f64>,
}

/// PSNR and prior agreement of the current scene over all views.
pub fn training_psnr(trainer: &mut Trainer, views: &[TrainView]) -> ViewScores {
    let mut psnr_sum = 0.0;
    let (mut angle_sum, mut angle_count) = (0.0f64, 0usize);
    let bg = trainer.params.background;
    for v in views {
        let frame = trainer.render(&v.view, 3);
        let target: Vec<[Real; 3]> = match &v.mask {
            Some(m) => v
                .image
                .iter()
                .zip(m)
                .map(|(&c, &i)| if i { c } else { bg })
                .collect(),
            None => v.image.clone(),
        };
        psnr_sum += psnr(&frame.rgb, &target) as f64;
        if let Some(prior) = &v.prior {
            for (i, p) in prior.iter().enumerate() {
                let n = frame.normal[i].map(|x| x as f64);
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if !p[0].is_finite() || frame.alpha[i] < FUSE_MIN_ALPHA || len == 0.0 {
                    continue;
                }
                let p = p.map(|x| x as f64);
                let pl = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let c = ((n[0] * p[0] + n[1] * p[1] + n[2] * p[2]) / (len * pl)).clamp(-1.0, 1.0);
                angle_sum += c.acos().to_degrees();
                angle_count += 1;
            }
        }
    }
    ViewScores {
        psnr: psnr_sum / views.len().max(1) as f64,
        prior_angle_deg: (angle_count > 0).then(|| angle_sum / angle_count as f64),
    }
}

/// Per view, the fraction of the mesh's vertices that project inside the
/// image and land inside the mask.
#[derive(Clone, Copy, Debug)]
pub struct MaskAgreement {
    /// Median over views.
    pub median: f64,
    /// Worst view.
    pub worst: f64,
}

/// How well a unit-frame mesh agrees with the scan's masks.
pub fn mask_agreement(mesh_unit: &TriMesh, scan: &DtuScan) -> MaskAgreement {
    let mut fractions: Vec<f64> = scan
        .cameras
        .iter()
        .zip(&scan.masks)
        .map(|(cam, mask)| {
            let (mut seen, mut inside) = (0usize, 0usize);
            for &p in &mesh_unit.positions {
                let Some(([c, r], _)) = cam.project(p) else {
                    continue;
                };
                let (x, y) = (c.round(), r.round());
                if x < 0.0 || y < 0.0 || x >= cam.width as f64 || y >= cam.height as f64 {
                    continue;
                }
                seen += 1;
                if mask.at(x as usize, y as usize) {
                    inside += 1;
                }
            }
            if seen == 0 {
                1.0
            } else {
                inside as f64 / seen as f64
            }
        })
        .collect();
    fractions.sort_by(f64::total_cmp);
    MaskAgreement {
        median: fractions[fractions.len() / 2],
        worst: fractions[0],
    }
}

/// The DTU scores of a unit-frame mesh where the evaluation files exist
/// (next to the scan or in `data_dir`); None (and a note) otherwise.
pub fn score_mesh(
    data_dir: &Path,
    loaded: &LoadedScan,
    scan: u32,
    mesh_unit: &TriMesh,
) -> Result<Option<Value>> {
    let candidates = [
        Some(data_dir.to_path_buf()),
        loaded.folder.parent().map(Path::to_path_buf),
    ];
    let Some(eval_dir) = candidates
        .into_iter()
        .flatten()
        .find(|d| relief_io::DtuEvalPaths::new(d, scan).all_exist())
    else {
        eprintln!("recon dtu: no DTU evaluation files (Points/stl/, ObsMask/) for scan {scan}: not scored");
        return Ok(None);
    };
    if loaded.scan.masks.is_empty() {
        eprintln!(
            "recon dtu: the scan has no masks and the DTU protocol culls with them: not scored"
        );
        return Ok(None);
    }
    let eval = relief_io::read_dtu_eval(&eval_dir, scan)?;
    // Cull with the full-resolution masks and cameras, as the protocol does.
    let (_, full) = crate::eval_dtu::read_scan_geometry(&loaded.folder, scan)?;
    let (s, kept) = crate::eval_dtu::evaluate(
        mesh_unit,
        &full.cameras,
        &full.masks,
        &full.mm_from_unit(),
        &eval,
        &DtuParams::default(),
    )?;
    Ok(Some(json!({
        "accuracy": s.accuracy_mm,
        "completeness": s.completeness_mm,
        "chamfer": s.chamfer_mm,
        "fscore": s.fscore,
        "units": "mm",
        "vertices_after_culling": kept,
        "eval_dir": eval_dir.display().to_string(),
    })))
}
