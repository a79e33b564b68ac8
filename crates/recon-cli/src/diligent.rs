//! `recon diligent`: per object of a DiLiGenT-layout folder and per normal
//! source, normals -> BiNI (perspective, default settings) -> mesh, scored
//! against the ground truth; one table row per object and source plus the
//! mean per source.
//!
//! Metrics (over the object's mask; normal scores over the pixels where the
//! estimate is usable, whose fraction is the `coverage` column):
//! - **N-RMSE**: `sqrt(mean |n - n_gt|²)` of unit normals (the Euclidean
//!   RMSE the StableNormal paper's DiLiGenT table reports);
//! - **MAE**: mean angle between `n` and `n_gt`, degrees (DiLiGenT's
//!   benchmark metric, Shi et al. 2016/2019);
//! - the same two for the normals of the integrated surface (the depth map's
//!   own normals, [`relief_normals::surface_normals`]);
//! - **D-RMSE**: depth RMSE after one global scale `s = median(gt / est)`
//!   (perspective depth from normals is known up to scale), in metres — the
//!   GT depth is in millimetres as DiLiGenT/BiNI ship it;
//! - **MADE**: mean absolute depth error after the same scale, mm (BiNI's
//!   DiLiGenT protocol, [`relief_metrics::bini_made`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use relief_bini::{BiniOutput, BiniParams};
use relief_geom::{DepthMap, Grid, NormalFrame, NormalMap, Projection, TriMesh};
use relief_io::{DiligentObject, Staging};
use relief_metrics::Alignment;
use relief_normals::{LightSet, ViewInput};
use serde::Serialize;
use serde_json::json;

use crate::sources::Source;

/// Files written per object and source (a contract other tools read).
pub const OUTPUT_FILES: [&str; 6] = [
    "normals.npy",
    "normals.png",
    "error.png",
    "depth.npy",
    "mesh.ply",
    "report.json",
];

/// Frames `files:DIR` maps may be stored in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FileFrame {
    /// x right, y up, z toward the viewer (DiLiGenT, StableNormal, Marigold, GeoWizard).
    Opengl,
    /// x right, y down, z forward (relief's camera frame).
    Opencv,
}

impl FileFrame {
    /// The frame conversion it names.
    pub fn frame(self) -> NormalFrame {
        match self {
            FileFrame::Opengl => NormalFrame::OpenGl,
            FileFrame::Opencv => NormalFrame::OpenCv,
        }
    }
}

/// Normals -> BiNI -> mesh on DiLiGenT-layout objects, scored against the ground truth.
#[derive(Args, Debug)]
pub struct DiligentArgs {
    /// One object folder (`bearPNG/`: 001.png..., filenames.txt, light_directions.txt, light_intensities.txt, mask.png, Normal_gt.mat) or a folder of them (DiLiGenT's `pmsData/`).
    pub data: PathBuf,
    /// Normal sources, comma separated: ps (least squares), ps-robust, gt (Normal_gt), files:DIR (maps from DIR/OBJECT/normals.npy|exr|png or DIR/OBJECT.npy|exr|png), stablenormal:MODEL_DIR (YOSO on the mean of the object's images).
    #[arg(long, value_delimiter = ',', default_values_t = [Source::Ps, Source::PsRobust])]
    pub normals: Vec<Source>,
    /// Frame of the maps of a files:DIR source.
    #[arg(long, value_enum, default_value_t = FileFrame::Opengl)]
    pub files_frame: FileFrame,
    /// Output folder: OUT/OBJECT/ with one source, OUT/SOURCE/OBJECT/ with several.
    #[arg(long, short = 'o', default_value = "out/diligent")]
    pub output: PathBuf,
    /// Print one JSON object (rows and means) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Object folder name.
    pub object: String,
    /// Normal source.
    pub source: String,
    /// Fraction of the mask's pixels with a usable (finite, non-zero)
    /// estimated normal; the normal scores are over those pixels.
    pub coverage: f64,
    /// N-RMSE of the estimated normals.
    pub n_rmse: Option<f64>,
    /// Mean angular error of the estimated normals, degrees.
    pub mae_deg: Option<f64>,
    /// N-RMSE of the integrated surface's normals.
    pub surface_n_rmse: Option<f64>,
    /// Mean angular error of the integrated surface's normals, degrees.
    pub surface_mae_deg: Option<f64>,
    /// Depth RMSE after scale alignment, metres.
    pub d_rmse_m: Option<f64>,
    /// Mean absolute depth error after scale alignment, mm.
    pub made_mm: Option<f64>,
    /// Seconds reading the object (shared by its sources).
    pub load_seconds: f64,
    /// Seconds estimating normals.
    pub estimate_seconds: f64,
    /// Seconds integrating.
    pub integrate_seconds: f64,
    /// BiNI iterations.
    pub iterations: usize,
    /// Where the outputs went.
    pub output: PathBuf,
}

/// The file a `files:DIR` source reads for `object`.
fn source_file(dir: &Path, object: &str, frame: NormalFrame) -> Result<PathBuf> {
    let files = relief_io::NormalFiles {
        dir: dir.to_path_buf(),
        frame,
        flips: [false; 3],
    };
    Ok(files.path_for(object)?)
}

impl DiligentArgs {
    /// Runs every object and source, prints the table.
    pub fn run(self) -> Result<()> {
        let (rows, means) = self.execute()?;
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&json!({ "rows": rows, "means": means }))?
            );
        } else {
            print_table(&rows, &means);
        }
        Ok(())
    }

    /// Runs every object and source; returns the rows and the per-source means.
    pub fn execute(&self) -> Result<(Vec<Row>, Vec<Row>)> {
        for s in &self.normals {
            if let Source::Files(d) = s {
                if !d.is_dir() {
                    bail!("normal source files:DIR is not a folder: {}", d.display());
                }
            }
        }
        let sources = unique(&self.normals);
        let labels = labels(&sources);
        let objects = relief_io::find_diligent_objects(&self.data)?;
        let bar = if self.quiet || self.json {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new((objects.len() * sources.len()) as u64);
            b.set_style(
                ProgressStyle::with_template("{spinner} {pos}/{len} [{bar:30}] {msg} ({elapsed})")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            b
        };
        let frame = self.files_frame.frame();
        let mut rows = Vec::new();
        for dir in &objects {
            bar.set_message(format!("reading {}", dir.display()));
            let t = Instant::now();
            let object = relief_io::read_diligent_object(dir)?;
            let load_seconds = t.elapsed().as_secs_f64();
            for (source, label) in sources.iter().zip(&labels) {
                bar.set_message(format!("{} / {source}", object.name));
                let out = if sources.len() == 1 {
                    self.output.join(&object.name)
                } else {
                    self.output.join(label).join(&object.name)
                };
                let mut row = run_one(&object, dir, source, frame, &out, load_seconds)
                    .with_context(|| format!("{} with normals {source}", dir.display()))?;
                row.source.clone_from(label);
                if row.coverage < MIN_COVERAGE {
                    bar.suspend(|| {
                        eprintln!(
                            "recon: warning: normals {source} cover only {:.1} % of the mask of {}; the scores are over the covered pixels",
                            100.0 * row.coverage,
                            object.name
                        )
                    });
                }
                rows.push(row);
                bar.inc(1);
            }
        }
        bar.finish_and_clear();
        let means = labels.iter().map(|l| mean_row(&rows, l)).collect();
        Ok((rows, means))
    }
}

/// Below this fraction of the mask with a usable normal, a warning says the
/// scores cover only part of the object.
pub const MIN_COVERAGE: f64 = 0.99;

/// `sources` without repeats, in their first order.
fn unique(sources: &[Source]) -> Vec<Source> {
    let mut out: Vec<Source> = Vec::new();
    for s in sources {
        if !out.contains(s) {
            out.push(s.clone());
        }
    }
    out
}

/// One distinct name per source for tables and output folders: `ps`,
/// `ps-robust`, `gt`, and `files-NAME` (NAME the folder's name, numbered
/// when two folders share it).
fn labels(sources: &[Source]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for s in sources {
        let base = match s {
            Source::Files(dir) => format!(
                "files-{}",
                dir.file_name()
                    .map_or("dir".into(), |n| n.to_string_lossy().into_owned())
            ),
            other => other.label(),
        };
        let mut label = base.clone();
        let mut k = 2;
        while out.contains(&label) {
            label = format!("{base}-{k}");
            k += 1;
        }
        out.push(label);
    }
    out
}

/// What one object and source produce before they are written.
struct Solved {
    normals: NormalMap,
    integrated: BiniOutput,
    surface: NormalMap,
    mesh: TriMesh,
    row: Row,
}

fn run_one(
    object: &DiligentObject,
    dir: &Path,
    source: &Source,
    frame: NormalFrame,
    out: &Path,
    load_seconds: f64,
) -> Result<Row> {
    // Outputs never overwrite inputs: the normal files a source reads, the
    // object's own files.
    let mut inputs: Vec<PathBuf> = OUTPUT_FILES.iter().map(|f| dir.join(f)).collect();
    if let Source::Files(files_dir) = source {
        inputs.push(source_file(files_dir, &object.name, frame)?);
    }
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let mut staging = Staging::plan(out, &input_refs, &OUTPUT_FILES)?;
    let r = estimate_and_integrate(object, source, frame, out, load_seconds)?;
    let mask = &object.mask;
    relief_io::write_npy_normals_in_frame(
        &staging.path("normals.npy")?,
        &r.normals,
        mask,
        NormalFrame::OpenGl,
    )?;
    relief_io::write_normals_png(&staging.path("normals.png")?, &r.normals, mask)?;
    if let Some(gt) = &object.normals_gt {
        let err = relief_metrics::angular_error_map(&r.normals, gt, mask);
        let picture = relief_viz::heatmap(&[err], &[], "°", None)?;
        relief_io::write_rgb_png(&staging.path("error.png")?, &picture.image)?;
    }
    relief_io::write_npy_f32(&staging.path("depth.npy")?, &r.integrated.depth)?;
    relief_io::write_ply(&staging.path("mesh.ply")?, &r.mesh)?;
    let report = json!({
        "object": object.name,
        "source": source.to_string(),
        "images": object.images.len(),
        "size": [mask.width(), mask.height()],
        "pixels": mask.count(),
        "intrinsics": {
            "fx": object.intrinsics.fx, "fy": object.intrinsics.fy,
            "cx": object.intrinsics.cx, "cy": object.intrinsics.cy,
            "from_file": object.intrinsics_from_file,
        },
        "metrics": &r.row,
        "bini": {
            "iterations": r.integrated.info.iterations,
            "converged": r.integrated.info.converged,
            "energy": r.integrated.info.energy(),
            "excluded_pixels": {
                "non_finite": r.integrated.info.excluded.non_finite,
                "zero": r.integrated.info.excluded.zero,
                "grazing": r.integrated.info.excluded.grazing,
                "isolated": r.integrated.info.excluded.isolated,
            },
        },
        "surface_normals_valid": r.surface.as_slice().iter().filter(|n| n[0].is_finite()).count(),
        "mesh": { "vertices": r.mesh.vertex_count(), "triangles": r.mesh.triangle_count() },
    });
    relief_io::write_text(
        &staging.path("report.json")?,
        &(serde_json::to_string_pretty(&report)? + "\n"),
    )?;
    // error.png exists only where GT normals do; an old one would mislead.
    staging.commit(&["error.png"])?;
    Ok(r.row)
}

/// What an estimator needs of a DiLiGenT object besides the object itself:
/// its perspective projection and its light set.
pub struct ObjectView {
    /// The object's camera.
    pub projection: Projection,
    /// Its calibrated lights.
    pub lights: LightSet,
}

impl ObjectView {
    /// The projection and lights of `object`.
    pub fn of(object: &DiligentObject) -> Self {
        Self {
            projection: Projection::Perspective(object.intrinsics),
            lights: LightSet {
                directions: object.light_directions.clone(),
                intensities: object.light_intensities.clone(),
            },
        }
    }

    /// The estimator input for `object` (images and lights, no depth).
    pub fn input<'a>(&'a self, object: &'a DiligentObject) -> ViewInput<'a> {
        ViewInput {
            name: &object.name,
            mask: &object.mask,
            projection: &self.projection,
            images: &object.images,
            lights: Some(&self.lights),
            depth: None,
        }
    }
}

fn estimate_and_integrate(
    object: &DiligentObject,
    source: &Source,
    frame: NormalFrame,
    out: &Path,
    load_seconds: f64,
) -> Result<Solved> {
    let ov = ObjectView::of(object);
    let projection = ov.projection;
    let view = ov.input(object);
    let estimator = source.estimator(object, frame)?;
    let t = Instant::now();
    let normals = estimator.estimate(&view)?;
    let estimate_seconds = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let integrated =
        relief_bini::integrate(&normals, &object.mask, &projection, &BiniParams::default())?;
    let integrate_seconds = t.elapsed().as_secs_f64();
    let surface = relief_normals::surface_normals(&integrated.depth, &projection);
    let mesh = relief_mesh::grid_mesh(
        &integrated.depth,
        &projection,
        Some((&integrated.weights_vertical, &integrated.weights_horizontal)),
        &relief_mesh::GridMeshParams::default(),
    );

    let mask = &object.mask;
    let (n_rmse, mae_deg, surface_n_rmse, surface_mae_deg) = match &object.normals_gt {
        Some(gt) => {
            let a = relief_metrics::angular_error(&normals, gt, mask);
            let b = relief_metrics::angular_error(&surface, gt, mask);
            (
                a.as_ref().map(|s| s.n_rmse),
                a.as_ref().map(|s| s.mean_deg),
                b.as_ref().map(|s| s.n_rmse),
                b.as_ref().map(|s| s.mean_deg),
            )
        }
        None => (None, None, None, None),
    };
    let (d_rmse_m, made_mm) = match &object.depth_gt {
        Some(gt) => depth_scores(&integrated.depth, gt),
        None => (None, None),
    };
    let covered = normals
        .as_slice()
        .iter()
        .zip(mask.as_slice())
        .filter(|(n, &m)| m && n.iter().all(|v| v.is_finite()) && n.iter().any(|v| *v != 0.0))
        .count();
    let coverage = covered as f64 / mask.count().max(1) as f64;
    Ok(Solved {
        row: Row {
            object: object.name.clone(),
            source: source.label(),
            coverage,
            n_rmse,
            mae_deg,
            surface_n_rmse,
            surface_mae_deg,
            d_rmse_m,
            made_mm,
            load_seconds,
            estimate_seconds,
            integrate_seconds,
            iterations: integrated.info.iterations,
            output: out.to_path_buf(),
        },
        normals,
        integrated,
        surface,
        mesh,
    })
}

/// D-RMSE (metres) and MADE (mm) after one global median scale.
fn depth_scores(est: &DepthMap, gt_mm: &DepthMap) -> (Option<f64>, Option<f64>) {
    if est.size() != gt_mm.size() {
        return (None, None);
    }
    let groups = Grid::filled(est.width(), est.height(), Some(0u32));
    let stats = relief_metrics::depth_error(est, gt_mm, &groups, Alignment::Scale);
    (
        stats.map(|s| s.rmse / 1000.0),
        relief_metrics::bini_made(est, gt_mm),
    )
}

/// The mean over the rows of `source` (metrics over the rows that have them).
fn mean_row(rows: &[Row], source: &str) -> Row {
    let rs: Vec<&Row> = rows.iter().filter(|r| r.source == source).collect();
    let mean = |f: &dyn Fn(&Row) -> Option<f64>| {
        let v: Vec<f64> = rs.iter().filter_map(|r| f(r)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let sum = |f: &dyn Fn(&Row) -> f64| rs.iter().map(|r| f(r)).sum::<f64>();
    Row {
        object: "mean".into(),
        source: source.into(),
        coverage: if rs.is_empty() {
            0.0
        } else {
            rs.iter().map(|r| r.coverage).sum::<f64>() / rs.len() as f64
        },
        n_rmse: mean(&|r| r.n_rmse),
        mae_deg: mean(&|r| r.mae_deg),
        surface_n_rmse: mean(&|r| r.surface_n_rmse),
        surface_mae_deg: mean(&|r| r.surface_mae_deg),
        d_rmse_m: mean(&|r| r.d_rmse_m),
        made_mm: mean(&|r| r.made_mm),
        load_seconds: sum(&|r| r.load_seconds),
        estimate_seconds: sum(&|r| r.estimate_seconds),
        integrate_seconds: sum(&|r| r.integrate_seconds),
        iterations: rs.iter().map(|r| r.iterations).sum(),
        output: PathBuf::new(),
    }
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

fn print_table(rows: &[Row], means: &[Row]) {
    let ow = rows
        .iter()
        .map(|r| r.object.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let sw = rows
        .iter()
        .map(|r| r.source.len())
        .max()
        .unwrap_or(6)
        .max(6);
    println!(
        "{:<ow$} {:<sw$} {:>6} {:>7} {:>8} {:>8} {:>9} {:>9} {:>8} {:>7} {:>7}",
        "object",
        "source",
        "cover",
        "N-RMSE",
        "MAE°",
        "surf-N",
        "surf-MAE°",
        "D-RMSE m",
        "MADE mm",
        "est s",
        "int s"
    );
    for r in rows.iter().chain(means) {
        println!(
            "{:<ow$} {:<sw$} {:>5.1}% {:>7} {:>8} {:>8} {:>9} {:>9} {:>8} {:>7.2} {:>7.2}",
            r.object,
            r.source,
            100.0 * r.coverage,
            cell(r.n_rmse, 3),
            cell(r.mae_deg, 2),
            cell(r.surface_n_rmse, 3),
            cell(r.surface_mae_deg, 2),
            cell(r.d_rmse_m, 5),
            cell(r.made_mm, 3),
            r.estimate_seconds,
            r.integrate_seconds,
        );
    }
    println!("cover: mask pixels with a usable estimated normal (the scores are over those); N-RMSE: RMS |n - n_gt| of unit normals; MAE: mean angular error; surf: normals of the integrated depth; D-RMSE, MADE: after one median scale (BiNI protocol)");
}
