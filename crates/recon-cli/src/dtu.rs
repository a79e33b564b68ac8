//! `recon dtu`: 2D Gaussian surfels (2DGS) on a DTU-layout scan, optionally
//! regularised by predicted normals, meshed by TSDF fusion of the median
//! depths and scored where evaluation data is present.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use relief_geom::{NormalFrame, NormalMap};
use relief_io::{DtuReadOptions, DtuScan};
use relief_surfel::init::{init_scene, InitParams};
use relief_surfel::{TrainParams, TrainState, TrainView, Trainer};
use serde_json::json;

use crate::dtu_mesh::{fuse_views, mask_agreement, score_mesh, training_psnr};
use crate::surfel_files::{scene_to_cloud, train_view};

/// The frame of a folder of normal maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PriorFrame {
    /// x right, y up, z toward the viewer (StableNormal, DiLiGenT, BiNI).
    Opengl,
    /// x right, y down, z forward (MonoSDF's Omnidata normals).
    Opencv,
}

/// The small preset's training iterations on a scan with masks (2DGS's
/// 30000-iteration schedule scaled; scan 65 at 400 x 300 in 15.5 min).
pub const PRESET_ITERATIONS: usize = 7000;

/// The preset on a scan without masks: every pixel, background included,
/// trains and densifies, so the surfel count and the time per iteration keep
/// rising (scan 24 at 384 x 384: iteration 2000 of 7000 after 12.8 min, at
/// 0.57 s/it); 3000 iterations took 10.5 min there (0.206 s/it, 40.5 k surfels).
pub const PRESET_ITERATIONS_UNMASKED: usize = 3000;

/// Options of `recon dtu`.
#[derive(Args, Debug)]
pub struct DtuArgs {
    /// DTU scan number.
    #[arg(long, default_value_t = 24)]
    pub scan: u32,
    /// The scan folder itself, or a folder holding scanN/ or dtu_scanN/ (IDR, NeuS, MonoSDF or `recon synth dtu` layouts).
    #[arg(long, default_value = "data/dtu")]
    pub data_dir: PathBuf,
    /// Normal prior: `auto` (the scan's own predicted normals: normal_pred/ of a synthetic scan, MonoSDF's *_normal.npy), `none`, a folder of per-view normal maps (NNN.npy|exr|png), or `stablenormal:MODEL_DIR` (StableNormal's YOSO on each training image; `stablenormal:YOSO_DIR,REFINE_DIR` adds SG-DRN, the full model).
    #[arg(long, default_value = "auto")]
    pub normals: String,
    /// Frame of the maps in a --normals folder.
    #[arg(long, value_enum, default_value_t = PriorFrame::Opengl)]
    pub normal_frame: PriorFrame,
    /// Training iterations [default: the small preset, 7000 on a scan with masks, 3000 without (every pixel trains then; 10.5 min on DTU scan 24 at 384 x 384); 2DGS: 30000 at --resolution 2]. Every milestone of 2DGS's schedule scales with it.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Divide the image size by R (2DGS's -r); default: the factor that brings the width to about 400 px.
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Weight of the normal prior at the start (it decays linearly to --prior-floor times this).
    #[arg(long, default_value_t = 0.05)]
    pub prior_weight: f64,
    /// The fraction of --prior-weight left at the last iteration (1: constant; 0: the StableNormal fork's linear decay to 0).
    #[arg(long, default_value_t = 1.0)]
    pub prior_floor: f64,
    /// With --normals stablenormal:DIR: the network's processing resolution (longer side; StableNormal's 768).
    #[arg(long, default_value_t = 768)]
    pub prior_resolution: usize,
    /// Initial surfels.
    #[arg(long, default_value_t = 20_000)]
    pub init_points: usize,
    /// Largest surfel count densification may reach.
    #[arg(long, default_value_t = 300_000)]
    pub max_surfels: usize,
    /// Train the first F of the iterations at half the resolution (as the StableNormal author's 2DGS fork trains at lower resolutions first); 0 trains at full size throughout.
    #[arg(long, default_value_t = 0.3)]
    pub progressive: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from OUT/checkpoint.bin (same scan and options) bit for bit.
    #[arg(long)]
    pub resume: bool,
    /// Save OUT/checkpoint.bin every this many iterations (and at the end).
    #[arg(long, default_value_t = 1000)]
    pub checkpoint_every: usize,
    /// Output folder.
    #[arg(long, short = 'o', default_value = "out/dtu")]
    pub output: PathBuf,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// A scan ready for training.
pub struct LoadedScan {
    /// The scan folder.
    pub folder: PathBuf,
    /// Cameras, images, masks (empty without), at the training size.
    pub scan: DtuScan,
    /// The layout's name.
    pub layout: &'static str,
    /// Per view, the predicted normals (camera frame), if any.
    pub priors: Vec<Option<NormalMap>>,
    /// Where the priors came from.
    pub prior_source: String,
    /// The scan's own predicted normals (whatever the prior), for scoring.
    pub scan_priors: Option<Vec<Option<NormalMap>>>,
    /// Where those came from.
    pub scan_prior_source: Option<String>,
}

/// The scan folder for `scan` under `dir`, with the error a user needs.
pub fn find_scan(dir: &Path, scan: u32) -> Result<PathBuf> {
    if dir.join("cameras.npz").is_file() || dir.join("cameras_sphere.npz").is_file() {
        return Ok(dir.to_path_buf());
    }
    for name in [format!("scan{scan}"), format!("dtu_scan{scan}")] {
        let p = dir.join(name);
        if p.is_dir() {
            return Ok(p);
        }
    }
    bail!(
        "no DTU scan {scan}: looked for scan{scan}/ and dtu_scan{scan}/ (or cameras.npz) in {}. \
         Make a synthetic one with `recon synth dtu -o {} --scan {scan}`, or download the preprocessed \
         DTU of IDR/NeuS/2DGS (e.g. the 2DGS authors' DTU release) and pass --data-dir",
        dir.display(),
        dir.display()
    )
}

/// The image size divisor for a scan of width `width`.
pub fn default_resolution(width: usize) -> usize {
    ((width as f64 / 400.0).round() as usize).max(1)
}

/// Reads the scan at the training size with its priors.
pub fn load_scan(
    data_dir: &Path,
    scan: u32,
    resolution: Option<usize>,
    normals: &str,
    frame: PriorFrame,
    load_images: bool,
    prior_resolution: usize,
) -> Result<LoadedScan> {
    let folder = find_scan(data_dir, scan)?;
    let monosdf = relief_io::is_monosdf_scan(&folder);
    let probe = |f: usize| DtuReadOptions {
        downscale: f,
        load_images: false,
    };
    let full_width = if monosdf {
        relief_io::read_monosdf_scan(&folder, &probe(1))?.0.cameras[0].width
    } else {
        relief_io::read_dtu_scan(&folder, &probe(1))?.cameras[0].width
    };
    let r = resolution.unwrap_or_else(|| default_resolution(full_width));
    if r == 0 {
        bail!("--resolution must be at least 1");
    }
    let options = DtuReadOptions {
        downscale: r,
        load_images,
    };
    let (scan_data, own_priors, layout) = if monosdf {
        let (s, p) = relief_io::read_monosdf_scan(&folder, &options)?;
        (s, Some(p), "MonoSDF")
    } else {
        let s = relief_io::read_dtu_scan(&folder, &options)?;
        let layout = if folder.join("normal_pred").is_dir() {
            "relief synthetic (IDR)"
        } else {
            "IDR/NeuS"
        };
        (s, None, layout)
    };
    let n = scan_data.cameras.len();
    let (w, h) = (scan_data.cameras[0].width, scan_data.cameras[0].height);
    // The scan's own predicted normals, if it has any: the `auto` prior, and
    // what every run's rendered normals are compared with.
    let own: Option<(Vec<Option<NormalMap>>, String)> = if let Some(p) = own_priors {
        let count = p.iter().filter(|m| m.is_some()).count();
        Some((p, format!("MonoSDF *_normal.npy ({count} of {n} views)")))
    } else if folder.join("normal_pred").is_dir() {
        let dir = folder.join("normal_pred");
        let maps = relief_io::read_view_normal_maps(&dir, n, NormalFrame::OpenGl, w, h)?;
        Some((
            maps.into_iter().map(Some).collect(),
            format!("{} (OpenGL frame)", dir.display()),
        ))
    } else {
        None
    };
    let (priors, prior_source) = match normals {
        "none" => (vec![None; n], "none".to_string()),
        "auto" => match &own {
            Some((p, source)) => (p.clone(), source.clone()),
            None => (
                vec![None; n],
                "none (the scan has no predicted normals)".to_string(),
            ),
        },
        spec if spec.starts_with("stablenormal:") => {
            // stablenormal:YOSO_DIR, or stablenormal:YOSO_DIR,REFINE_DIR for
            // the full model (YOSO then SG-DRN).
            let rest = &spec["stablenormal:".len()..];
            let (model, refine) = match rest.split_once(',') {
                Some((a, b)) => (PathBuf::from(a), Some(PathBuf::from(b))),
                None => (PathBuf::from(rest), None),
            };
            if !load_images {
                bail!("--normals stablenormal:DIR needs the scan's images");
            }
            let what = match &refine {
                Some(r) => format!(
                    "StableNormal YOSO ({}) + SG-DRN ({})",
                    model.display(),
                    r.display()
                ),
                None => format!("StableNormal YOSO ({})", model.display()),
            };
            (
                stablenormal_priors(
                    &model,
                    refine.as_deref(),
                    &scan_data.images,
                    prior_resolution,
                )?,
                format!("{what} on the {w} x {h} training images"),
            )
        }
        dir => {
            let dir = PathBuf::from(dir);
            let f = match frame {
                PriorFrame::Opengl => NormalFrame::OpenGl,
                PriorFrame::Opencv => NormalFrame::OpenCv,
            };
            let maps = relief_io::read_view_normal_maps(&dir, n, f, w, h)?;
            (
                maps.into_iter().map(Some).collect(),
                format!("{} ({frame:?} frame)", dir.display()),
            )
        }
    };
    let (scan_priors, scan_prior_source) = own.unzip();
    Ok(LoadedScan {
        folder,
        scan: scan_data,
        layout,
        priors,
        prior_source,
        scan_priors,
        scan_prior_source,
    })
}

/// Without candle: a clear error.
#[cfg(not(feature = "stablenormal"))]
fn stablenormal_priors(
    _: &Path,
    _: Option<&Path>,
    _: &[relief_geom::Grid<[f64; 3]>],
    _: usize,
) -> Result<Vec<Option<NormalMap>>> {
    bail!("this recon was built without the `stablenormal` feature (candle)")
}

/// StableNormal's normals of every view (camera frame), with the model in
/// `model_dir` (and SG-DRN from `refine_dir`) at its default settings (seed
/// 0 for every view).
#[cfg(feature = "stablenormal")]
fn stablenormal_priors(
    model_dir: &Path,
    refine_dir: Option<&Path>,
    images: &[relief_geom::Grid<[f64; 3]>],
    processing_resolution: usize,
) -> Result<Vec<Option<NormalMap>>> {
    use relief_stablenormal::{
        DType, Device, EstimateParams, PreprocessParams, Sgdrn, StableNormal, Yoso,
    };
    let device = Device::Cpu;
    let default = PreprocessParams::default();
    // StableNormal's own sizes at its processing resolution; at another,
    // the image goes to that size directly.
    let preprocess = if processing_resolution == default.processing_resolution {
        default
    } else {
        PreprocessParams {
            resolution: processing_resolution.max(64),
            processing_resolution,
            ..default
        }
    };
    let est = StableNormal {
        model: Yoso::load(model_dir, &device, DType::F32)?,
        refiner: match refine_dir {
            Some(d) => Some(Sgdrn::load(d, None, &device, DType::F32)?),
            None => None,
        },
        params: EstimateParams {
            preprocess,
            ..EstimateParams::default()
        },
        device,
    };
    let t = std::time::Instant::now();
    let mut out = Vec::with_capacity(images.len());
    for (i, img) in images.iter().enumerate() {
        let (w, h) = img.size();
        let photo = relief_geom::Grid::from_vec(
            w,
            h,
            img.as_slice().iter().map(|p| p.map(|v| v as f32)).collect(),
        )
        .expect("sizes match");
        out.push(Some(est.estimate_image(&photo, 0)?));
        eprintln!(
            "recon dtu: StableNormal view {}/{} ({:.1} s)",
            i + 1,
            images.len(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(out)
}

/// The training views of a loaded scan.
pub fn training_views(s: &LoadedScan) -> Vec<TrainView> {
    let masks = !s.scan.masks.is_empty();
    (0..s.scan.cameras.len())
        .map(|i| {
            train_view(
                &s.scan.cameras[i],
                &s.scan.images[i],
                masks.then(|| &s.scan.masks[i]),
                s.priors[i].as_ref(),
            )
        })
        .collect()
}

impl DtuArgs {
    /// Trains, meshes, scores and writes.
    pub fn run(self) -> Result<()> {
        let t0 = Instant::now();
        let loaded = load_scan(
            &self.data_dir,
            self.scan,
            self.resolution,
            &self.normals,
            self.normal_frame,
            true,
            self.prior_resolution,
        )?;
        crate::files::refuse_inside(
            &self.output.join("mesh.ply"),
            std::slice::from_ref(&loaded.folder),
        )?;
        let has_masks = !loaded.scan.masks.is_empty();
        let iterations = self.iterations.unwrap_or(if has_masks {
            PRESET_ITERATIONS
        } else {
            PRESET_ITERATIONS_UNMASKED
        });
        if iterations == 0 {
            bail!("--iterations must be at least 1");
        }
        if self.init_points == 0 {
            bail!("--init-points must be at least 1");
        }
        if !(0.0..=1.0).contains(&self.prior_floor) {
            bail!(
                "--prior-floor must be a fraction in [0, 1], got {}",
                self.prior_floor
            );
        }
        if !(self.prior_weight >= 0.0 && self.prior_weight.is_finite()) {
            bail!(
                "--prior-weight must be a finite weight >= 0, got {}",
                self.prior_weight
            );
        }
        let views = training_views(&loaded);
        if !(0.0..=1.0).contains(&self.progressive) {
            bail!(
                "--progressive must be a fraction in [0, 1], got {}",
                self.progressive
            );
        }
        let half_until = (self.progressive * iterations as f64).round() as usize;
        let half: Vec<TrainView> = if half_until > 0 {
            views.iter().map(|v| v.downscaled(2)).collect()
        } else {
            Vec::new()
        };
        let cam = &loaded.scan.cameras[0];
        eprintln!(
            "recon dtu: {} ({}), {} views at {} x {}; {}; normal prior: {}; {iterations} iterations{}",
            loaded.folder.display(),
            loaded.layout,
            views.len(),
            cam.width,
            cam.height,
            if has_masks {
                "masks: mask loss on, mesh culled by masks"
            } else {
                "no masks: training on whole images, no mask loss or culling"
            },
            loaded.prior_source,
            match (self.iterations, has_masks) {
                (Some(_), _) => "",
                (None, true) => " (the preset)",
                (None, false) => " (the preset without masks)",
            }
        );
        let mut params = TrainParams::for_iterations(iterations);
        params.seed = self.seed;
        params.lambda_prior = self.prior_weight as relief_surfel::Real;
        params.prior_floor = self.prior_floor as relief_surfel::Real;
        params.densify.max_surfels = self.max_surfels;
        let ckpt = self.output.join("checkpoint.bin");
        let ckpt_options = self.output.join("checkpoint.json");
        let options = json!({
            "folder": loaded.folder.canonicalize().unwrap_or(loaded.folder.clone()).display().to_string(),
            "views": views.len(),
            "width": cam.width,
            "height": cam.height,
            "normals": loaded.prior_source,
            "iterations": iterations,
            "prior_weight": self.prior_weight,
            "prior_floor": self.prior_floor,
            "init_points": self.init_points,
            "max_surfels": self.max_surfels,
            "seed": self.seed,
            "progressive": self.progressive,
        });
        let mut trainer = if self.resume {
            let saved: serde_json::Value = std::fs::read_to_string(&ckpt_options)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .with_context(|| {
                    format!(
                        "cannot read the options of the checkpoint to resume: {}",
                        ckpt_options.display()
                    )
                })?;
            if saved != options {
                let diffs: Vec<String> = options
                    .as_object()
                    .expect("object")
                    .iter()
                    .filter(|(k, v)| saved.get(k.as_str()) != Some(v))
                    .map(|(k, v)| {
                        let was = saved
                            .get(k.as_str())
                            .map_or("nothing".to_string(), |w| w.to_string());
                        format!("--{} was {was}, now {v}", k.replace('_', "-"))
                    })
                    .collect();
                bail!(
                    "--resume needs the options the checkpoint was made with ({}): {}",
                    diffs.join("; "),
                    ckpt.display()
                );
            }
            let bytes = std::fs::read(&ckpt).with_context(|| {
                format!("cannot read the checkpoint to resume: {}", ckpt.display())
            })?;
            let state = TrainState::from_bytes(&bytes)
                .map_err(|e| anyhow::anyhow!("{e}: {}", ckpt.display()))?;
            if state.iteration > iterations {
                bail!(
                    "the checkpoint is at iteration {}, past --iterations {}: {}",
                    state.iteration,
                    iterations,
                    ckpt.display()
                );
            }
            if state.view_stack.iter().any(|&v| v as usize >= views.len()) {
                bail!(
                    "the checkpoint was made on a scan with more views: {}",
                    ckpt.display()
                );
            }
            Trainer::resume(state, params)
        } else {
            let (scene, kept) = init_scene(
                &views,
                &InitParams {
                    count: self.init_points,
                    seed: self.seed,
                    ..InitParams::default()
                },
            )?;
            if has_masks {
                eprintln!(
                    "recon dtu: {} initial surfels in the unit sphere's visual hull ({:.1} % of the ball kept by the masks)",
                    scene.len(),
                    100.0 * kept
                );
            } else {
                eprintln!(
                    "recon dtu: {} initial surfels in the unit sphere",
                    scene.len()
                );
            }
            Trainer::new(scene, &views, params)?
        };
        std::fs::create_dir_all(&self.output)
            .with_context(|| format!("cannot create {}", self.output.display()))?;
        let start_it = trainer.state.iteration;
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(iterations as u64)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:25} {pos}/{len} {msg} [{elapsed} < {eta}]")
                .expect("template")
                .progress_chars("=> "),
        );
        bar.set_position(start_it as u64);
        let t_train = Instant::now();
        let mut last = None;
        let mut seconds_forward = 0.0;
        let mut seconds_backward = 0.0;
        let mut seconds_losses = 0.0;
        let mut seconds_update = 0.0;
        for _ in start_it..iterations {
            let now = if trainer.state.iteration < half_until {
                &half
            } else {
                &views
            };
            let info = trainer.step(now)?;
            seconds_forward += info.raster.seconds_project + info.raster.seconds_forward;
            seconds_backward += info.raster.seconds_backward;
            seconds_losses += info.seconds_losses;
            seconds_update += info.seconds_update;
            if info.iteration % 10 == 0 || info.iteration == iterations {
                let done = info.iteration - start_it;
                bar.set_message(format!(
                    "L1 {:.4} SSIM {:.3} dist {:.2e} normal {:.3} prior {:.3} mask {:.3} | {} surfels | {:.3} s/it",
                    info.l1,
                    info.ssim,
                    info.distortion,
                    info.normal,
                    info.prior,
                    info.mask,
                    info.surfels,
                    t_train.elapsed().as_secs_f64() / done as f64
                ));
            }
            bar.set_position(info.iteration as u64);
            if info.iteration.is_multiple_of(self.checkpoint_every.max(1))
                || info.iteration == iterations
            {
                relief_io::write_text(&ckpt_options, &serde_json::to_string_pretty(&options)?)?;
                relief_io::write_bytes(&ckpt, &trainer.state.to_bytes())?;
            }
            last = Some(info);
        }
        bar.finish_and_clear();
        let train_seconds = t_train.elapsed().as_secs_f64();
        let trained = iterations - start_it;
        eprintln!(
            "recon dtu: {trained} iterations in {train_seconds:.1} s ({:.3} s/it), {} surfels",
            train_seconds / trained.max(1) as f64,
            trainer.state.scene.len()
        );
        // Mesh: fuse the median depths of every view, SH degree 0.
        let t_mesh = Instant::now();
        let fused = fuse_views(&mut trainer, &loaded.scan)?;
        let mesh_seconds = t_mesh.elapsed().as_secs_f64();
        let mesh_mm = fused.mesh_unit.mapped(&loaded.scan.mm_from_unit());
        relief_io::write_ply(&self.output.join("mesh.ply"), &mesh_mm)?;
        relief_io::write_splat_ply(
            &self.output.join("point_cloud.ply"),
            &scene_to_cloud(&trainer.state.scene),
        )?;
        crate::dtu_mesh::write_renders(
            &mut trainer,
            &loaded.scan,
            &views,
            &self.output.join("renders"),
        )?;
        // Scored against the scan's own predicted normals whatever the prior was.
        let scored: Vec<TrainView> = match &loaded.scan_priors {
            Some(p) => views
                .iter()
                .zip(p)
                .map(|(v, prior)| TrainView {
                    prior: prior.as_ref().map(crate::surfel_files::prior_values),
                    ..v.clone()
                })
                .collect(),
            None => views.clone(),
        };
        let psnr = training_psnr(&mut trainer, &scored);
        let agreement = has_masks.then(|| mask_agreement(&fused.mesh_unit, &loaded.scan));
        let scores = match score_mesh(&self.data_dir, &loaded, self.scan, &fused.mesh_unit) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("recon dtu: warning: the mesh could not be scored: {e:#}");
                Some(json!({ "error": format!("{e:#}") }))
            }
        };
        let last = last.unwrap_or_default();
        let report = json!({
            "scan": self.scan,
            "folder": loaded.folder.display().to_string(),
            "layout": loaded.layout,
            "views": views.len(),
            "width": cam.width,
            "height": cam.height,
            "resolution": self.resolution.unwrap_or_else(|| default_resolution(cam.width * loaded.scan.downscale)),
            "masks": has_masks,
            "normal_prior": loaded.prior_source,
            "prior_weight": self.prior_weight,
            "prior_floor": self.prior_floor,
            "iterations": iterations,
            "resumed_from": start_it,
            "seed": self.seed,
            "half_resolution_until": half_until,
            "seconds_training": train_seconds,
            "seconds_per_iteration": train_seconds / trained.max(1) as f64,
            "seconds_forward": seconds_forward,
            "seconds_backward": seconds_backward,
            "seconds_losses": seconds_losses,
            "seconds_update": seconds_update,
            "seconds_meshing": mesh_seconds,
            "seconds_total": t0.elapsed().as_secs_f64(),
            "surfels": trainer.state.scene.len(),
            "final_loss": {
                "l1": last.l1, "ssim": last.ssim, "distortion": last.distortion,
                "normal": last.normal, "prior": last.prior, "mask": last.mask, "total": last.total,
            },
            "psnr_training_views": psnr.psnr,
            "normal_agreement_with_scan_prior_deg": psnr.prior_angle_deg,
            "scan_prior": loaded.scan_prior_source,
            "mesh_vertices": mesh_mm.vertex_count(),
            "mesh_triangles": mesh_mm.triangle_count(),
            "mesh_vertices_in_mask": agreement.map(|a| json!({"median": a.median, "worst": a.worst})),
            "dtu": scores,
        });
        relief_io::write_text(
            &self.output.join("report.json"),
            &serde_json::to_string_pretty(&report)?,
        )?;
        println!(
            "{}: {} surfels, mesh {} vertices; PSNR {:.2} dB{}{}",
            self.output.display(),
            trainer.state.scene.len(),
            mesh_mm.vertex_count(),
            psnr.psnr,
            agreement
                .map(|a| format!(
                    "; vertices in mask: median {:.3}, worst {:.3}",
                    a.median, a.worst
                ))
                .unwrap_or_default(),
            scores
                .as_ref()
                .filter(|s| s.get("chamfer").is_some())
                .map(|s| format!(
                    "; DTU accuracy {:.3} mm completeness {:.3} mm chamfer {:.3} mm",
                    s["accuracy"].as_f64().unwrap_or(f64::NAN),
                    s["completeness"].as_f64().unwrap_or(f64::NAN),
                    s["chamfer"].as_f64().unwrap_or(f64::NAN)
                ))
                .unwrap_or_default()
        );
        Ok(())
    }
}
