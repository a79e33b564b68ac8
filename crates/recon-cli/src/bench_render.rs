//! `recon bench render`: the DiLiGenT-style photometric render of a mesh
//! (rasterisation, then every light with and without cast shadows), medians
//! of several runs.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use relief_synth::{
    diligent_camera, diligent_light_intensities, diligent_lights, fit_to_view, render_photometric,
    PhotometricParams, PhotometricScene, Shading, CAMERA_FROM_Y_UP, DILIGENT_OBJECT_DEPTH_MM,
};

use crate::bench::median;

/// Options of `recon bench render`.
#[derive(Args, Debug)]
pub struct BenchRenderArgs {
    /// Mesh to render (obj, ply, glb, gltf; y up), fitted to 0.8 of the image at 1500 mm as `recon synth diligent` does.
    #[arg(
        long,
        default_value = "../shared/data/stanford-bunny/stanford-bunny.obj"
    )]
    pub mesh: PathBuf,
    /// Number of lights (DiLiGenT's 96 directions, first N).
    #[arg(long, default_value_t = 96)]
    pub lights: usize,
    /// Runs; medians are printed.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
}

impl BenchRenderArgs {
    /// Runs the benchmark and prints the timings.
    pub fn run(self) -> Result<()> {
        anyhow::ensure!(
            (1..=96).contains(&self.lights),
            "--lights must be 1-96, got {}",
            self.lights
        );
        let mesh = relief_io::read_mesh(&self.mesh)?;
        let (k, w, h) = diligent_camera();
        let pose = fit_to_view(
            &mesh,
            &k,
            w,
            h,
            DILIGENT_OBJECT_DEPTH_MM,
            0.8,
            CAMERA_FROM_Y_UP,
        );
        let lights = diligent_lights(self.lights);
        let intensities = diligent_light_intensities(self.lights, 0);
        let no_shadows = PhotometricParams {
            cast_shadows: false,
            ..PhotometricParams::default()
        };
        let repeats = self.repeats.max(1);
        let (mut raster, mut shadowed, mut plain) = (Vec::new(), Vec::new(), Vec::new());
        let mut pixels = 0;
        for _ in 0..repeats {
            let t0 = Instant::now();
            let scene = PhotometricScene::from_mesh(&mesh, &pose, &k, w, h, Shading::Smooth);
            let t1 = Instant::now();
            let out =
                render_photometric(&scene, &lights, &intensities, &PhotometricParams::default());
            let t2 = Instant::now();
            render_photometric(&scene, &lights, &intensities, &no_shadows);
            let t3 = Instant::now();
            pixels = out.mask.count();
            raster.push((t1 - t0).as_secs_f64());
            shadowed.push((t2 - t1).as_secs_f64());
            plain.push((t3 - t2).as_secs_f64());
        }
        println!(
            "recon bench render: {} at {w} x {h}, {pixels} mask pixels, {} lights, {} threads, median of {repeats}: rasterise {:.3} s, lights with cast shadows {:.3} s, without {:.3} s",
            self.mesh.display(),
            self.lights,
            rayon::current_num_threads(),
            median(raster),
            median(shadowed),
            median(plain)
        );
        Ok(())
    }
}
