//! `bini sample`: writes a small synthetic input in the BiNI layout, with the
//! exact answer beside it (rendered by `relief-synth` from a closed form).

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use relief_geom::Projection;
use relief_synth::Surface;

/// Which analytic surface to render.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SurfaceArg {
    /// A tilted plane.
    Plane,
    /// A sphere cap.
    Sphere,
    /// A smooth field of Gaussian bumps.
    Bumps,
    /// A bumpy surface with a depth step (a discontinuity).
    Step,
}

/// Write normal_map.png (16-bit), mask.png, K.txt and depth_gt.npy for an analytic surface.
#[derive(Args, Debug)]
pub struct SampleArgs {
    /// Output folder (created; existing sample files in it are replaced).
    #[arg(long, short = 'o')]
    pub output: PathBuf,
    /// Surface.
    #[arg(long, value_enum, default_value_t = SurfaceArg::Bumps)]
    pub surface: SurfaceArg,
    /// Width in pixels.
    #[arg(long, default_value_t = 160)]
    pub width: usize,
    /// Height in pixels.
    #[arg(long, default_value_t = 120)]
    pub height: usize,
    /// Orthographic instead of perspective (then no K.txt is written).
    #[arg(long)]
    pub ortho: bool,
}

impl SampleArgs {
    pub fn run(self) -> Result<()> {
        if self.width < 4 || self.height < 4 {
            bail!("sample must be at least 4 x 4 pixels");
        }
        let surface = match self.surface {
            SurfaceArg::Plane => Surface::plane_default(),
            SurfaceArg::Sphere => Surface::sphere_default(),
            SurfaceArg::Bumps => Surface::bumps_default(),
            SurfaceArg::Step => Surface::step_default(),
        };
        let projection = if self.ortho {
            relief_synth::default_orthographic()
        } else {
            relief_synth::default_perspective(self.width, self.height)
        };
        let r = relief_synth::render(&surface, self.width, self.height, &projection);
        std::fs::create_dir_all(&self.output)?;
        let o = &self.output;
        relief_io::write_normal_map_png16(&o.join("normal_map.png"), &r.normals, &r.mask)?;
        let mask: Vec<u8> = r
            .mask
            .as_slice()
            .iter()
            .map(|&m| if m { 255 } else { 0 })
            .collect();
        relief_io::write_png_gray8(&o.join("mask.png"), self.width, self.height, &mask)?;
        relief_io::write_npy_f32(&o.join("depth_gt.npy"), &r.depth)?;
        if let Projection::Perspective(k) = projection {
            let text = format!(
                "{:.18e} {:.18e} {:.18e}\n{:.18e} {:.18e} {:.18e}\n{:.18e} {:.18e} {:.18e}\n",
                k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0
            );
            relief_io::write_text(&o.join("K.txt"), &text)?;
        }
        println!(
            "bini sample: {} {}x{} ({}, {} mask pixels) written to {}",
            surface.name(),
            self.width,
            self.height,
            projection.name(),
            r.mask.count(),
            o.display()
        );
        Ok(())
    }
}
