//! `recon synth dtu`: a DTU-style scan whose truth is known exactly, written
//! as DTU data is distributed (IDR layout plus the evaluation files).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use relief_geom::{Mask, NormalFrame};
use relief_io::{DtuEvalFiles, DtuScan};
use relief_synth::{
    degrade_normals, render_dtu_scene, DtuScene, DtuSceneParams, NormalDegradation,
};

/// Options of `recon synth dtu`.
#[derive(Args, Debug)]
pub struct SynthDtuArgs {
    /// Output folder: OUT/scanN/ (image/, mask/, cameras.npz, depth/ (unit-sphere frame), normal/ (GT), normal_pred/, object_mm.ply) and OUT/Points/, OUT/ObsMask/.
    #[arg(long, short = 'o')]
    pub output: PathBuf,
    /// The object (.obj, .ply, .glb or .gltf, y up); without it a sphere.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Scan number used in the file names.
    #[arg(long, default_value_t = 24)]
    pub scan: u32,
    /// Image width, pixels (DTU: 1600).
    #[arg(long, default_value_t = 400)]
    pub width: usize,
    /// Image height, pixels (DTU: 1200).
    #[arg(long, default_value_t = 300)]
    pub height: usize,
    /// Number of views (DTU: 49 or 64).
    #[arg(long, default_value_t = 49)]
    pub views: usize,
    /// Gaussian angular noise of the predicted normals, degrees.
    #[arg(long, default_value_t = 0.0)]
    pub noise_deg: f64,
    /// Smooth low-frequency bias of the predicted normals, degrees.
    #[arg(long, default_value_t = 0.0)]
    pub bias_deg: f64,
    /// Wavelength of the bias, pixels.
    #[arg(long, default_value_t = 64.0)]
    pub bias_wavelength_px: f64,
    /// Box blur radius of the predicted normals, pixels.
    #[arg(long, default_value_t = 0)]
    pub blur_px: usize,
    /// Use these normal maps as the predicted normals instead of degrading the GT (e.g. StableNormal run on the rendered images): DIR/NNN.npy|exr|png or DIR/NNNNNN.png..., one per view in view order, OpenGL frame unless --pred-frame opencv.
    #[arg(long)]
    pub pred_normals: Option<PathBuf>,
    /// Frame of the --pred-normals files.
    #[arg(long, value_enum, default_value_t = crate::diligent::FileFrame::Opengl)]
    pub pred_frame: crate::diligent::FileFrame,
    /// Spacing of the GT point cloud on the object, mm.
    #[arg(long, default_value_t = 0.5)]
    pub gt_spacing_mm: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replace a scan or evaluation files that already exist in the output folder.
    #[arg(long)]
    pub force: bool,
}

/// The DTU-equivalent evaluation files of `scene`: its GT points (object
/// and table), observability volume and ground plane.
pub fn eval_files(scene: &DtuScene) -> DtuEvalFiles {
    DtuEvalFiles {
        points: [scene.gt_points.as_slice(), &scene.gt_ground_points].concat(),
        observable: scene.observable.clone(),
        plane: scene.ground_plane,
    }
}

impl SynthDtuArgs {
    /// The degradations asked for, in order: bias, blur, noise.
    pub fn degradations(&self) -> Vec<NormalDegradation> {
        let mut d = Vec::new();
        if self.bias_deg > 0.0 {
            d.push(NormalDegradation::LowFrequencyBias {
                amplitude_deg: self.bias_deg,
                wavelength_px: self.bias_wavelength_px,
            });
        }
        if self.blur_px > 0 {
            d.push(NormalDegradation::Blur {
                radius_px: self.blur_px,
            });
        }
        if self.noise_deg > 0.0 {
            d.push(NormalDegradation::GaussianAngular {
                sigma_deg: self.noise_deg,
            });
        }
        d
    }

    /// Renders and writes the scan.
    pub fn run(self) -> Result<()> {
        if self.width < 16 || self.height < 16 || self.views < 2 {
            bail!("--width and --height must be at least 16 and --views at least 2");
        }
        let eval = relief_io::DtuEvalPaths::new(&self.output, self.scan);
        let scan_dir = self.output.join(format!("scan{}", self.scan));
        if !self.force {
            for existing in [
                scan_dir.join("cameras.npz"),
                eval.points,
                eval.obs_mask,
                eval.plane,
            ] {
                if existing.exists() {
                    bail!(
                        "refusing to replace existing data (pass --force to overwrite): {}",
                        existing.display()
                    );
                }
            }
        }
        let mesh = match &self.mesh {
            Some(p) => relief_io::read_mesh(p)?,
            None => relief_mesh::sphere_by_marching_cubes(1.0, 48)?,
        };
        let params = DtuSceneParams {
            width: self.width,
            height: self.height,
            views: self.views,
            gt_spacing_mm: self.gt_spacing_mm,
            seed: self.seed,
            ..DtuSceneParams::default()
        };
        let t = Instant::now();
        let scene = render_dtu_scene(&mesh, &params);
        let render_seconds = t.elapsed().as_secs_f64();
        let supplied = match &self.pred_normals {
            Some(dir) => Some(read_supplied_normals(dir, &scene, self.pred_frame)?),
            None => None,
        };
        let t = Instant::now();
        write_scene(
            &self.output,
            self.scan,
            &scene,
            &self.degradations(),
            supplied.as_deref(),
            self.seed,
        )?;
        println!(
            "{}: scan {} with {} views of {} x {}, {} GT points, rendered in {:.1} s, written in {:.1} s",
            self.output.display(),
            self.scan,
            self.views,
            self.width,
            self.height,
            scene.gt_points.len(),
            render_seconds,
            t.elapsed().as_secs_f64()
        );
        Ok(())
    }
}

/// The user's normal maps for every view of `scene`, camera frame: the
/// files of `dir` with a normal-map extension, sorted by name.
fn read_supplied_normals(
    dir: &Path,
    scene: &DtuScene,
    frame: crate::diligent::FileFrame,
) -> Result<Vec<relief_geom::NormalMap>> {
    let files = crate::files::view_files(dir, &["npy", "exr", "png"], "predicted normal maps")?;
    if files.len() != scene.normals.len() {
        bail!(
            "{} normal maps for {} views: {}",
            files.len(),
            scene.normals.len(),
            dir.display()
        );
    }
    let frame = frame.frame();
    files
        .iter()
        .zip(&scene.normals)
        .map(|(path, gt)| {
            let n = relief_io::read_normal_map(path, frame, [false; 3])?.normals;
            if n.size() != gt.size() {
                bail!(
                    "normal map is {} x {} but the views are {} x {}: {}",
                    n.width(),
                    n.height(),
                    gt.width(),
                    gt.height(),
                    path.display()
                );
            }
            Ok(n)
        })
        .collect()
}

/// Writes `scene` as DTU scan `scan` under `out` (see [`SynthDtuArgs::output`]);
/// the predicted normals are `supplied` if given, else the GT degraded by
/// `degradation`.
pub fn write_scene(
    out: &Path,
    scan: u32,
    scene: &DtuScene,
    degradation: &[NormalDegradation],
    supplied: Option<&[relief_geom::NormalMap]>,
    seed: u64,
) -> Result<()> {
    let dir = out.join(format!("scan{scan}"));
    let cameras = scene.cameras_unit();
    let dtu = DtuScan::from_unit_cameras(
        &format!("scan{scan}"),
        scene.images.clone(),
        scene.masks.clone(),
        cameras.clone(),
        scene.mm_from_unit,
    )
    .context("the scene's scale matrix is not invertible")?;
    relief_io::write_dtu_scan_idr(&dir, &dtu)?;
    for sub in ["depth", "normal", "normal_pred"] {
        std::fs::create_dir_all(dir.join(sub))
            .with_context(|| format!("cannot create {}", dir.join(sub).display()))?;
    }
    for (i, (normals, camera)) in scene.normals.iter().zip(&cameras).enumerate() {
        relief_io::write_npy_f32(&dir.join(format!("depth/{i:03}.npy")), &scene.depth_unit(i))?;
        let valid = Mask::from_vec(
            normals.width(),
            normals.height(),
            normals
                .as_slice()
                .iter()
                .map(|n| n[0].is_finite())
                .collect(),
        )?;
        relief_io::write_npy_normals_in_frame(
            &dir.join(format!("normal/{i:03}.npy")),
            normals,
            &valid,
            NormalFrame::OpenGl,
        )?;
        let projection = relief_geom::Projection::Perspective(camera.intrinsics);
        let pred = match supplied {
            Some(maps) => maps[i].clone(),
            None => degrade_normals(normals, &valid, &projection, degradation, seed ^ i as u64),
        };
        relief_io::write_npy_normals_in_frame(
            &dir.join(format!("normal_pred/{i:03}.npy")),
            &pred,
            &valid,
            NormalFrame::OpenGl,
        )?;
    }
    relief_io::write_ply(&dir.join("object_mm.ply"), &scene.object_mm)?;
    relief_io::write_dtu_eval(out, scan, &eval_files(scene))?;
    Ok(())
}
