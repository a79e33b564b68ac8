//! `bini compare`: every integration method on every object of a BiNI-layout
//! folder, one table, and per object a picture of the depth-error maps of
//! all methods side by side, titled, on one scale with a labelled colour
//! bar.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use relief_bini::{BiniParams, Method};
use relief_geom::{NormalFrame, Projection};
use relief_metrics::Alignment;
use serde_json::{json, Value};

use crate::bench::objects;

/// Methods `compare` can run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CompareMethod {
    /// Bilateral normal integration.
    Bini,
    /// Continuous components (perspective only).
    Cc,
    /// Poisson (equal weights).
    Poisson,
    /// Frankot-Chellappa (orthographic only).
    Fc,
    /// DCT Poisson (orthographic only).
    Dct,
}

impl CompareMethod {
    fn method(self) -> Method {
        match self {
            CompareMethod::Bini => Method::Bini,
            CompareMethod::Cc => Method::Cc,
            CompareMethod::Poisson => Method::Poisson,
            CompareMethod::Fc => Method::FrankotChellappa,
            CompareMethod::Dct => Method::Dct,
        }
    }
}

/// Run every method on every object and print one table.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Folder of objects in the BiNI layout (normal_map.png, mask.png, optional K.txt and depth_gt.npz), or one object folder.
    pub data: PathBuf,
    /// Methods to run (the orthographic-only ones are skipped on perspective objects, cc on orthographic ones).
    #[arg(long, value_delimiter = ',', value_enum, default_values_t = [CompareMethod::Bini, CompareMethod::Cc, CompareMethod::Poisson, CompareMethod::Fc, CompareMethod::Dct])]
    pub methods: Vec<CompareMethod>,
    /// Folder for the per-object error pictures (`<object>_depth_error.png`).
    #[arg(long, short = 'o', default_value = "out/compare")]
    pub output: PathBuf,
    /// Print the table as JSON instead.
    #[arg(long)]
    pub json: bool,
}

impl CompareArgs {
    pub fn run(self) -> Result<()> {
        let list = if self.data.join("normal_map.png").exists() {
            let name = self
                .data
                .file_name()
                .map_or("object".into(), |n| n.to_string_lossy().to_string());
            vec![(name, self.data.clone())]
        } else {
            objects(&self.data)?
        };
        if self.methods.is_empty() {
            bail!("--methods is empty");
        }
        std::fs::create_dir_all(&self.output)?;
        let mut rows = Vec::new();
        if !self.json {
            println!(
                "{:<22} {:>8} {:>8} {:>6} {:>10} {:>10} {:>10}",
                "object", "method", "seconds", "iters", "MADE", "depthRMSE", "MAE(deg)"
            );
        }
        for (name, dir) in list {
            let loaded = relief_io::read_normal_map(
                &dir.join("normal_map.png"),
                NormalFrame::OpenGl,
                [false; 3],
            )?;
            let normals = loaded.normals;
            let mask = relief_io::read_mask(&dir.join("mask.png"), Some(normals.size()))?;
            let projection = if dir.join("K.txt").exists() {
                Projection::Perspective(relief_io::read_intrinsics(&dir.join("K.txt"))?)
            } else {
                Projection::default()
            };
            let gt = ["depth_gt.npz", "depth_gt.npy"]
                .iter()
                .map(|f| dir.join(f))
                .find(|p| p.exists())
                .map(|p| relief_io::read_depth(&p))
                .transpose()?;
            let (mut panels, mut titles) = (Vec::new(), Vec::new());
            for &m in &self.methods {
                let spectral = matches!(m, CompareMethod::Fc | CompareMethod::Dct);
                let perspective = matches!(projection, Projection::Perspective(_));
                if (spectral && perspective) || (m == CompareMethod::Cc && !perspective) {
                    continue;
                }
                let t0 = Instant::now();
                let out = relief_bini::integrate_method(
                    m.method(),
                    &normals,
                    &mask,
                    &projection,
                    &BiniParams::default(),
                    &mut |_| {},
                )?;
                let seconds = t0.elapsed().as_secs_f64();
                let surface = relief_normals::surface_normals(&out.depth, &projection);
                let mae = relief_metrics::angular_error(&surface, &normals, &out.domain)
                    .map(|s| s.mean_deg);
                let (labels, _) = out.domain.components();
                let alignment = match projection {
                    Projection::Orthographic { .. } => Alignment::Offset,
                    Projection::Perspective(_) => Alignment::Scale,
                };
                let stats = gt
                    .as_ref()
                    .and_then(|g| relief_metrics::depth_error(&out.depth, g, &labels, alignment));
                let method = format!("{m:?}").to_lowercase();
                if let (Some(g), Some(s)) = (&gt, &stats) {
                    let map = relief_metrics::depth_error_map(&out.depth, g, &labels, alignment, s);
                    panels.push(map);
                    titles.push(method.clone());
                }
                let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                if !self.json {
                    println!(
                        "{:<22} {:>8} {:>8.3} {:>6} {:>10} {:>10} {:>10}",
                        name,
                        method,
                        seconds,
                        out.info.iterations,
                        fmt(stats.as_ref().map(|s| s.made)),
                        fmt(stats.as_ref().map(|s| s.rmse)),
                        fmt(mae),
                    );
                }
                rows.push(json!({
                    "object": name, "method": method, "seconds": seconds,
                    "iterations": out.info.iterations, "pixels": out.info.pixels,
                    "made": stats.as_ref().map(|s| s.made), "depth_rmse": stats.as_ref().map(|s| s.rmse),
                    "normal_mae_deg": mae,
                }));
            }
            if !panels.is_empty() {
                let file = self
                    .output
                    .join(format!("{}_depth_error.png", name.replace('/', "_")));
                // One turbo scale from 0 to the 99th percentile of all
                // errors, a labelled colour bar, each panel titled with
                // its method.
                let titles: Vec<&str> = titles.iter().map(String::as_str).collect();
                let unit = crate::outputs::depth_unit(&projection);
                let picture = relief_viz::heatmap(&panels, &titles, unit, None)?;
                relief_io::write_rgb_png(&file, &picture.image)?;
            }
        }
        if self.json {
            println!("{}", serde_json::to_string_pretty(&Value::Array(rows))?);
        }
        Ok(())
    }
}
