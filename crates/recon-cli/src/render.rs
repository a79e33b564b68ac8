//! `recon render`: renders a surfel PLY (trained by `recon dtu`, or any
//! 2DGS/3DGS-convention splat file with two scales) with a scan's camera.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use relief_geom::Grid;
use relief_surfel::{CpuRasteriser, Rasteriser, View};

use crate::dtu::{load_scan, PriorFrame};
use crate::surfel_files::cloud_to_scene;

/// Options of `recon render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The surfel scene: a splat PLY (x y z, f_dc_*, f_rest_*, opacity, scale_0/1, rot_0..3), in the scan's unit-sphere frame.
    pub scene: PathBuf,
    /// The scan folder (or a folder holding scanN/).
    #[arg(long)]
    pub data_dir: PathBuf,
    /// DTU scan number, when --data-dir holds several scans.
    #[arg(long, default_value_t = 24)]
    pub scan: u32,
    /// The view (camera index) to render with.
    #[arg(long)]
    pub view: usize,
    /// Divide the image size by R (default: as `recon dtu`).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// SH degree (default: the file's).
    #[arg(long)]
    pub sh_degree: Option<usize>,
    /// Output folder: rgb.png, alpha.npy, depth.npy (median, camera z), normal.npy (world frame, Σ w n).
    #[arg(long, short = 'o')]
    pub output: PathBuf,
}

impl RenderArgs {
    /// Renders and writes.
    pub fn run(self) -> Result<()> {
        let cloud = relief_io::read_splat_ply(&self.scene)?;
        if cloud.is_empty() {
            bail!("the splat file has no points: {}", self.scene.display());
        }
        let degree = self
            .sh_degree
            .unwrap_or(cloud.sh_degree().unwrap_or(0))
            .min(3);
        let scene = cloud_to_scene(&cloud);
        if !scene.is_finite() {
            bail!(
                "the splat file holds non-finite values: {}",
                self.scene.display()
            );
        }
        let loaded = load_scan(
            &self.data_dir,
            self.scan,
            self.resolution,
            "none",
            PriorFrame::Opengl,
            false,
            0,
        )?;
        let n = loaded.scan.cameras.len();
        let Some(camera) = loaded.scan.cameras.get(self.view) else {
            bail!(
                "view {} does not exist: the scan has views 0 to {}: {}",
                self.view,
                n - 1,
                loaded.folder.display()
            );
        };
        let view = View::from_camera(camera);
        let mut r = CpuRasteriser::new();
        let f = r.forward(&scene, &view, degree, [0.0; 3]);
        let (w, h) = (f.width, f.height);
        std::fs::create_dir_all(&self.output)?;
        let rgb: Vec<u8> = f
            .rgb
            .iter()
            .flat_map(|c| c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect();
        relief_io::write_png_rgb8(&self.output.join("rgb.png"), w, h, &rgb)?;
        let alpha = Grid::from_vec(w, h, f.alpha.iter().map(|&v| v as f64).collect())?;
        relief_io::write_npy_f32(&self.output.join("alpha.npy"), &alpha)?;
        let depth = Grid::from_vec(w, h, f.depth_median.iter().map(|&v| v as f64).collect())?;
        relief_io::write_npy_f32(&self.output.join("depth.npy"), &depth)?;
        let world = Grid::from_vec(
            w,
            h,
            f.normal
                .iter()
                .map(|n| view.rotate_back(*n).map(|v| v as f64))
                .collect(),
        )?;
        relief_io::write_npy_normals_f32(&self.output.join("normal.npy"), &world)?;
        println!(
            "{}: view {} of {} surfels at {w} x {h}, SH degree {degree}; {} pixels with alpha above 0.5",
            self.output.display(),
            self.view,
            scene.len(),
            f.alpha.iter().filter(|&&a| a > 0.5).count()
        );
        Ok(())
    }
}
