//! `bini integrate`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use relief_bini::{BiniOutput, BiniParams, DepthPrior};
use relief_geom::{DepthMap, Mask, NormalFrame, NormalMap, Projection, TriMesh};

use crate::outputs::Outputs;
use crate::report;

/// Frame of the vectors stored in the normal-map file.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FrameArg {
    /// x right, y up, z toward the viewer (DiLiGenT, BiNI data, StableNormal, Marigold).
    Opengl,
    /// x right, y down, z forward (normals facing the camera have z < 0).
    Opencv,
}

/// Integration method.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum MethodArg {
    /// Bilateral normal integration (Cao et al. 2022).
    Bini,
    /// Continuous components (Milano et al. 2026): one scale per smooth component; needs --intrinsics. Also writes pieces.png and warns about pieces whose depth the normals do not fix (parts that meet the rest only at depth jumps); a guide, one-sided: a jump that looks like a continuation (parallel faces side by side) is not named.
    Cc,
    /// Poisson integration: equal weights (k = 0), one exact solve.
    Poisson,
    /// Frankot-Chellappa: Fourier solve on the full rectangle (orthographic).
    Fc,
    /// DCT Poisson: cosine-transform solve on the full rectangle (orthographic).
    Dct,
}

/// Inner solver of each IRLS step.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SolverArg {
    /// The authors' inner solve (Jacobi PCG, warm start, rtol 1e-3): reproduces their results.
    Reference,
    /// Each IRLS system solved to a relative residual of 1e-6 (CG preconditioned by algebraic multigrid); IRLS stops when the energy's relative change over 10 steps is below 10 x --tol, or at 300 steps. It takes BiNI's energy lower than the reference's inexact steps do, which is not a better surface where parts meet only at depth jumps no normal sees: their relative depths are unknown to every mode (anchor them with --depth-prior: --method cc needs one to three prior pixels per part, this mode with --lambda1 1e6 ten to thirty, on relief's occlusion suite).
    Exact,
    /// Each IRLS system solved directly by sparse Cholesky (faer: ordering and symbolic analysis once, a numeric factorisation per step), with the exact mode's stop rule and cap: the oracle of the exact mode, slower and larger on big masks.
    Direct,
}

/// Whether a `--depth-prior` path names a text file of pixels (`.csv`,
/// `.txt`) rather than a depth map.
fn is_points_file(path: &Path) -> bool {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .is_some_and(|e| e == "csv" || e == "txt")
}

/// A depth prior on fewer than this fraction of the mask is sparse (see
/// [`IntegrateArgs::warnings`]).
const SPARSE_PRIOR_FRACTION: f64 = 0.01;

/// (finite prior pixels inside the mask, mask pixels); in perspective only
/// positive depths count (the integrators take their logarithm and skip the
/// others).
pub fn prior_coverage(prior: &DepthMap, mask: &Mask, projection: &Projection) -> (usize, usize) {
    let perspective = matches!(projection, Projection::Perspective(_));
    let pixels = prior
        .as_slice()
        .iter()
        .zip(mask.as_slice())
        .filter(|(d, &m)| m && d.is_finite() && (!perspective || **d > 0.0))
        .count();
    (pixels, mask.count())
}

/// Integrate a normal map into depth (NPY, EXR), a mesh (PLY, OBJ), pictures and a JSON report.
#[derive(Args, Clone, Debug)]
pub struct IntegrateArgs {
    /// Normal map: PNG (8/16-bit RGB(A), decoded v/(2^bits-1)*2-1), OpenEXR (RGB or X/Y/Z channels) or .npy (H x W x 3).
    pub normals: PathBuf,
    /// Mask PNG (non-zero = inside). Default: pixels whose normal is unit length within 10 % (and alpha >= 0.5).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Intrinsics K.txt (3 x 3, OpenCV convention): perspective integration. Without it: orthographic.
    #[arg(long, short = 'K')]
    pub intrinsics: Option<PathBuf>,
    /// Pixel spacing of the orthographic projection, in depth units.
    #[arg(long, default_value_t = 1.0)]
    pub pixel_size: f64,
    /// Frame of the stored normals.
    #[arg(long, value_enum, default_value_t = FrameArg::Opengl)]
    pub normal_frame: FrameArg,
    /// Negate stored axes before conversion, e.g. `--flip y` or `--flip x,z`.
    #[arg(long, value_delimiter = ',', value_parser = ["x", "y", "z"])]
    pub flip: Vec<String>,
    /// Integration method (all write the same outputs).
    #[arg(long, value_enum, default_value_t = MethodArg::Bini)]
    pub method: MethodArg,
    /// Sigmoid sharpness of the bilateral weights (0: equal weights, Poisson-like).
    #[arg(long, default_value_t = relief_bini::DEFAULT_K)]
    pub k: f64,
    /// Stop when the relative energy change is below this.
    #[arg(long, default_value_t = relief_bini::DEFAULT_TOL)]
    pub tol: f64,
    /// Maximum IRLS iterations [default: 150 (reference solver), 300 (exact, direct)].
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// Stop when the energy's relative change over this many IRLS steps is below that many times --tol [default: 1 (reference solver, the authors' rule), 10 (exact, direct)].
    #[arg(long)]
    pub stop_window: Option<usize>,
    /// Inner solver.
    #[arg(long, value_enum, default_value_t = SolverArg::Reference)]
    pub solver: SolverArg,
    /// Depth prior pulling the result toward known depths: a depth map (npy/npz/exr, NaN = no prior) or a few pixels in a text file (.csv/.txt, one `col row depth` per line, e.g. at report.json's cc.pieces.unknown[].sample).
    #[arg(long)]
    pub depth_prior: Option<PathBuf>,
    /// Weight of the depth prior: BiNI's lambda1 (default 1e-4, the authors': in perspective it is small against the equations' weights, of about (focal length x n_z)^2, so only a dense prior acts; 1e6 with --solver exact for sparse anchors) or, for cc, the weight of each prior pixel's log-depth residual against edge weights of about 1 (default 1).
    #[arg(long, visible_alias = "prior-weight")]
    pub lambda1: Option<f64>,
    /// Warn where the surface around a prior pixel ends farther than this from the prior (percent of the prior's depth; orthographic: of the result's depth range). The surface is read from the pixel's neighbours, so a pixel pinned as a spike counts as missed; report.json prior.agreement has the offsets.
    #[arg(long, default_value_t = 0.2)]
    pub prior_tolerance_percent: f64,
    /// Exclude pixels whose normal faces the camera less than this cosine (default: keep all, as the reference).
    #[arg(long)]
    pub min_facing_cos: Option<f64>,
    /// Ground-truth depth (npy/npz/exr) to score against.
    #[arg(long)]
    pub gt_depth: Option<PathBuf>,
    /// Ground-truth normal map (same formats and frame as the input) to score against.
    #[arg(long)]
    pub gt_normals: Option<PathBuf>,
    /// Output folder.
    #[arg(long, short = 'o', default_value = "out")]
    pub output: PathBuf,
    /// Also write OUT/mesh.glb (binary glTF 2.0, y up: positions turned from the camera frame by a half turn about x).
    #[arg(long)]
    pub gltf: bool,
    /// Also write OUT/mesh.obj.
    #[arg(long)]
    pub obj: bool,
    /// Keep mesh triangles across detected depth discontinuities.
    #[arg(long)]
    pub keep_discontinuities: bool,
    /// Worker threads of the inner solve (0: automatic; the exact solver only tells 1 from more, and then uses all cores). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Print the report JSON on stdout instead of the summary line.
    #[arg(long)]
    pub json: bool,
}

/// Everything read from disk.
pub struct Inputs {
    pub normals: NormalMap,
    pub mask: Mask,
    pub projection: Projection,
    pub gt_depth: Option<DepthMap>,
    pub gt_normals: Option<NormalMap>,
    pub prior: Option<DepthMap>,
    pub read_seconds: f64,
}

impl IntegrateArgs {
    pub fn run(self) -> Result<()> {
        let report = self.execute()?;
        for w in report["warnings"].as_array().into_iter().flatten() {
            eprintln!("bini: warning: {}", w.as_str().unwrap_or_default());
        }
        if self.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            println!("{}", report::summary_line(&report));
        }
        Ok(())
    }

    fn frame(&self) -> (NormalFrame, [bool; 3]) {
        let frame = match self.normal_frame {
            FrameArg::Opengl => NormalFrame::OpenGl,
            FrameArg::Opencv => NormalFrame::OpenCv,
        };
        let mut flip = [false; 3];
        for f in &self.flip {
            flip[match f.as_str() {
                "x" => 0,
                "y" => 1,
                _ => 2,
            }] = true;
        }
        (frame, flip)
    }

    pub fn read_inputs(&self) -> Result<Inputs> {
        let t0 = Instant::now();
        let (frame, flip) = self.frame();
        // Decode the normal map while the other files are read.
        let (loaded, others) = rayon::join(
            || relief_io::read_normal_map(&self.normals, frame, flip),
            || {
                let gt_normals = self
                    .gt_normals
                    .as_deref()
                    .map(|p| relief_io::read_normal_map(p, frame, flip))
                    .transpose();
                let gt_depth = self
                    .gt_depth
                    .as_deref()
                    .map(relief_io::read_depth)
                    .transpose();
                let prior = self
                    .depth_prior
                    .as_deref()
                    .filter(|p| !is_points_file(p))
                    .map(relief_io::read_depth)
                    .transpose();
                (gt_normals, gt_depth, prior)
            },
        );
        let loaded = loaded?;
        let (gt_loaded, gt_depth_raw, prior_raw) = others;
        let (gt_loaded, gt_depth_raw, prior_raw) = (gt_loaded?, gt_depth_raw?, prior_raw?);
        let size = loaded.normals.size();
        let mask = match &self.mask {
            Some(m) => relief_io::read_mask(m, Some(size))?,
            None => relief_io::default_mask(&loaded),
        };
        let projection = match &self.intrinsics {
            Some(k) => Projection::Perspective(relief_io::read_intrinsics(k)?),
            None => {
                if !(self.pixel_size.is_finite() && self.pixel_size > 0.0) {
                    bail!("--pixel-size must be positive, got {}", self.pixel_size);
                }
                Projection::Orthographic {
                    pixel_size: self.pixel_size,
                }
            }
        };
        let sized =
            |d: Option<DepthMap>, p: Option<&Path>, what: &str| -> Result<Option<DepthMap>> {
                match (d, p) {
                    (Some(d), Some(p)) if d.size() != size => bail!(
                        "{what} is {} x {} but the normal map is {} x {}: {}",
                        d.width(),
                        d.height(),
                        size.0,
                        size.1,
                        p.display()
                    ),
                    (d, _) => Ok(d),
                }
            };
        let gt_depth = sized(gt_depth_raw, self.gt_depth.as_deref(), "GT depth")?;
        let prior = match self.depth_prior.as_deref() {
            Some(p) if is_points_file(p) => Some(relief_io::read_depth_points(p, size.0, size.1)?),
            p => sized(prior_raw, p, "depth prior")?,
        };
        let gt_normals = match (gt_loaded, &self.gt_normals) {
            (Some(g), Some(p)) => {
                if g.normals.size() != size {
                    bail!(
                        "GT normal map is {} x {} but the normal map is {} x {}: {}",
                        g.normals.width(),
                        g.normals.height(),
                        size.0,
                        size.1,
                        p.display()
                    );
                }
                Some(g.normals)
            }
            _ => None,
        };
        Ok(Inputs {
            normals: loaded.normals,
            mask,
            projection,
            gt_depth,
            gt_normals,
            prior,
            read_seconds: t0.elapsed().as_secs_f64(),
        })
    }

    pub fn params(&self) -> BiniParams {
        let base = match self.solver {
            SolverArg::Reference => BiniParams::default(),
            SolverArg::Exact => BiniParams::exact(),
            SolverArg::Direct => BiniParams::direct(),
        };
        BiniParams {
            k: self.k,
            tol: self.tol,
            max_iter: self.max_iter.unwrap_or(base.max_iter),
            stop_window: self.stop_window.unwrap_or(base.stop_window),
            min_facing_cos: self.min_facing_cos,
            threads: self.threads,
            ..base
        }
    }

    fn input_paths(&self) -> Vec<&Path> {
        [
            Some(self.normals.as_path()),
            self.mask.as_deref(),
            self.intrinsics.as_deref(),
            self.depth_prior.as_deref(),
            self.gt_depth.as_deref(),
            self.gt_normals.as_deref(),
        ]
        .into_iter()
        .flatten()
        .collect()
    }

    /// Reads, integrates, meshes, scores and writes; returns the report.
    pub fn execute(&self) -> Result<serde_json::Value> {
        let t_start = Instant::now();
        if !(self.prior_tolerance_percent.is_finite() && self.prior_tolerance_percent >= 0.0) {
            anyhow::bail!(
                "--prior-tolerance-percent must be finite and >= 0, got {}",
                self.prior_tolerance_percent
            );
        }
        let inputs = self.read_inputs()?;
        let pieces = matches!(self.method, MethodArg::Cc);
        let mut staging = Outputs::plan(
            &self.output,
            &self.input_paths(),
            self.obj,
            self.gltf,
            pieces,
        )?;
        let mut params = self.params();
        if let Some(prior) = &inputs.prior {
            params.prior = Some(DepthPrior {
                depth: prior.clone(),
                weight: self.lambda1.unwrap_or(match self.method {
                    MethodArg::Cc => relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
                    _ => relief_bini::DEFAULT_PRIOR_WEIGHT,
                }),
            });
        }

        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new(params.max_iter as u64);
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} IRLS {pos:>3}/{len} [{bar:30}] {msg} ({elapsed})",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        };
        let method = match self.method {
            MethodArg::Bini => relief_bini::Method::Bini,
            MethodArg::Cc => relief_bini::Method::Cc,
            MethodArg::Poisson => relief_bini::Method::Poisson,
            MethodArg::Fc => relief_bini::Method::FrankotChellappa,
            MethodArg::Dct => relief_bini::Method::Dct,
        };
        let out = relief_bini::integrate_method(
            method,
            &inputs.normals,
            &inputs.mask,
            &inputs.projection,
            &params,
            &mut |p| {
                bar.set_position(p.iteration as u64);
                bar.set_message(format!(
                    "energy {:.6e}, change {:.2e}, cg {}",
                    p.energy, p.relative_change, p.cg_iterations
                ));
            },
        )
        .map_err(|e| self.explain(e))?;
        bar.finish_and_clear();

        // Mesh (then its files and its picture), scores and the other files are independent:
        // all three run side by side. Each phase's seconds are its own; they
        // overlap, and `total` is the wall time.
        let files = staging.files(self.obj, self.gltf, pieces)?;
        let (meshed, (scored, written)) = rayon::join(
            || {
                let t = Instant::now();
                let mesh = self.mesh(&out, &inputs.projection);
                let mesh_seconds = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let written = files.write_mesh(&mesh).map(|()| t.elapsed().as_secs_f64());
                let t = Instant::now();
                let pictured = files
                    .write_mesh_picture(&mesh, &inputs.projection, out.depth.size())
                    .map(|()| t.elapsed().as_secs_f64());
                (mesh, mesh_seconds, written, pictured)
            },
            || {
                rayon::join(
                    || {
                        let t = Instant::now();
                        let metrics = report::metrics(&inputs, &out);
                        (metrics, t.elapsed().as_secs_f64())
                    },
                    || {
                        let t = Instant::now();
                        files
                            .write_maps(&inputs, &out)
                            .map(|()| t.elapsed().as_secs_f64())
                    },
                )
            },
        );
        let (mesh, mesh_seconds, mesh_written, render_seconds) = meshed;
        let render_seconds = render_seconds?;
        let (metrics, metrics_seconds) = scored;
        let write_seconds = written? + mesh_written?;
        // The spectral methods do not take a prior (a warning says so).
        let agreement = inputs
            .prior
            .as_ref()
            .filter(|_| !self.ignores_prior())
            .and_then(|prior| {
                relief_bini::prior_agreement(&out.depth, &out.domain, prior, &inputs.projection)
            });
        let mut report = report::build(self, &inputs, &out, &mesh, &params);
        if let (Some(a), Some(_)) = (&agreement, report.get("prior")) {
            report["prior"]["agreement"] = report::agreement_json(a, self.tolerance());
        }
        report["metrics"] = metrics;
        report["warnings"] = self.warnings(&inputs, &out, agreement.as_ref()).into();
        report::set_seconds(
            &mut report,
            &out,
            inputs.read_seconds,
            mesh_seconds,
            render_seconds,
            metrics_seconds,
            write_seconds,
            t_start.elapsed().as_secs_f64(),
        );
        report["peak_memory_mib"] = peak_memory_mib().map_or(serde_json::Value::Null, Into::into);
        staging.write_report(&report)?;
        staging.commit()?;
        Ok(report)
    }

    /// What the user should know about this run's input and settings, one
    /// sentence each (also in `report.json`).
    fn warnings(
        &self,
        inputs: &Inputs,
        result: &relief_bini::BiniOutput,
        agreement: Option<&relief_bini::PriorAgreement>,
    ) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(pieces) = &result.pieces {
            let unknown: Vec<_> = pieces.unknown(report::PIECE_MIN_PIXELS).collect();
            if !unknown.is_empty() {
                let pixels: usize = unknown.iter().map(|(_, p)| p.pixels).sum();
                let labels: Vec<String> =
                    unknown.iter().take(8).map(|(l, _)| l.to_string()).collect();
                let more = if unknown.len() > 8 { ", ..." } else { "" };
                let reference = if pieces.pieces.iter().any(|p| p.prior_pixels > 0) {
                    "the depth prior"
                } else {
                    "piece 1 (the largest)"
                };
                out.push(format!(
                    "{} piece(s) of {pixels} pixels ({:.1} % of the domain; pieces.png labels {}{more}) \
                     meet the rest only at depth jumps or at edges that do not fit: their depths \
                     relative to {reference} are not fixed by the normals; one --depth-prior \
                     pixel in each (report.json cc.pieces.unknown[].sample) places it (a .csv \
                     file of col,row,depth lines will do)",
                    unknown.len(),
                    100.0 * pixels as f64 / result.info.pixels.max(1) as f64,
                    labels.join(", "),
                ));
            }
        }
        if let (Some(prior), MethodArg::Bini) = (&inputs.prior, self.method) {
            let (pixels, mask) = prior_coverage(prior, &inputs.mask, &inputs.projection);
            if pixels > 0 && (pixels as f64) < SPARSE_PRIOR_FRACTION * mask as f64 {
                out.push(format!(
                    "the depth prior covers {pixels} of {mask} mask pixels: in BiNI's energy \
                     a sparse prior pins those pixels rather than moving the parts they lie on \
                     (on relief's occlusion suite it needs 10-30 pixels per part with \
                     --solver exact --lambda1 1e6 and makes the reference mode worse); \
                     --method cc with the same prior needs one to three pixels per part"
                ));
            }
        }
        if let (Some(_), true) = (&inputs.prior, self.ignores_prior()) {
            out.push(format!(
                "--method {} does not take a depth prior: --depth-prior is ignored",
                self.method_name()
            ));
        } else if let Some(prior) = &inputs.prior {
            // A map's values outside the mask are no request (a sensor's
            // depth map covers the whole image); a file of pixels names each.
            let from_points = self.depth_prior.as_deref().is_some_and(is_points_file);
            let given = prior
                .as_slice()
                .iter()
                .zip(inputs.mask.as_slice())
                .filter(|(d, &m)| d.is_finite() && (m || from_points))
                .count();
            let used = agreement.map_or(0, |a| a.pixels);
            if given == 0 {
                out.push(
                    "the depth prior holds no finite value inside the mask: it has no effect"
                        .to_string(),
                );
            } else if used < given {
                out.push(format!(
                    "{} of {given} depth-prior pixels are not used: they lie outside the \
                     integrated domain (the mask, less excluded pixels){}",
                    given - used,
                    match inputs.projection {
                        Projection::Perspective(_) => " or are not positive",
                        Projection::Orthographic { .. } => "",
                    }
                ));
            }
        }
        if let Some(a) = agreement {
            let over = a.over(self.tolerance());
            if over > 0 {
                let why = match self.method {
                    MethodArg::Cc => {
                        "a noisy prior there, or parts that meet at a depth jump the normals \
                         do not show (parallel faces: cc puts both sides into one continuous \
                         component and cannot move half of one; --solver exact with --lambda1 \
                         1e6 and 10-30 prior pixels per part can), or a piece of the map \
                         (pieces.png) that holds parts its prior pixels place apart"
                    }
                    _ => {
                        "a noisy prior there, a depth jump the normals do not show, a prior \
                         weight too small to act (--lambda1: the default 1e-4 is small against \
                         BiNI's equation weights in perspective), or prior pixels pinned as \
                         spikes instead of the parts moving (a sparse prior in BiNI's energy; \
                         --method cc moves whole parts)"
                    }
                };
                out.push(format!(
                    "the surface ends more than {} % from the depth prior around {over} of \
                     {} prior pixels (worst {:.2} % at column {}, row {}; report.json \
                     prior.agreement): {why}",
                    self.prior_tolerance_percent,
                    a.pixels,
                    100.0 * a.max_relative,
                    a.worst.0,
                    a.worst.1,
                ));
            }
        }
        out
    }

    /// Frankot-Chellappa and the DCT solve take no depth prior.
    fn ignores_prior(&self) -> bool {
        matches!(self.method, MethodArg::Fc | MethodArg::Dct)
    }

    /// `--method fc` or `dct`'s name.
    fn method_name(&self) -> &'static str {
        match self.method {
            MethodArg::Bini => "bini",
            MethodArg::Cc => "cc",
            MethodArg::Poisson => "poisson",
            MethodArg::Fc => "fc",
            MethodArg::Dct => "dct",
        }
    }

    /// `--prior-tolerance-percent` as a fraction.
    fn tolerance(&self) -> f64 {
        0.01 * self.prior_tolerance_percent
    }

    /// One line naming the problem and, last, the file it comes from.
    fn explain(&self, e: relief_bini::BiniError) -> anyhow::Error {
        use relief_bini::BiniError as E;
        let normals = self.normals.display();
        match (&e, &self.mask) {
            (E::EmptyMask | E::OnlyIsolatedPixels(_), Some(mask)) => {
                anyhow::anyhow!("{e}: {}", mask.display())
            }
            (E::EmptyMask | E::OnlyIsolatedPixels(_), None) => {
                anyhow::anyhow!("{e} (mask taken from the unit-length normals): {normals}")
            }
            (E::NoValidNormals { .. }, _) => anyhow::anyhow!("{e}: {normals}"),
            (E::NeedsOrthographic(_), _) => match &self.intrinsics {
                Some(k) => anyhow::anyhow!("{e}: {}", k.display()),
                None => anyhow::anyhow!("{e}"),
            },
            _ => anyhow::anyhow!("{e}"),
        }
    }

    fn mesh(&self, out: &BiniOutput, projection: &Projection) -> TriMesh {
        let params = relief_mesh::GridMeshParams {
            drop_discontinuities: !self.keep_discontinuities,
            ..relief_mesh::GridMeshParams::default()
        };
        relief_mesh::grid_mesh(
            &out.depth,
            projection,
            Some((&out.weights_vertical, &out.weights_horizontal)),
            &params,
        )
    }
}

/// Peak resident memory of this process (Linux `VmHWM`), MiB.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
