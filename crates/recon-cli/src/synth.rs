//! `recon synth diligent`: DiLiGenT-style photometric-stereo objects made
//! from meshes (OBJ, PLY, glTF) or analytic surfaces, written in the DiLiGenT layout with
//! ground-truth normals and depth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use relief_geom::Projection;
use relief_io::DiligentObject;
use relief_synth::{
    diligent_camera_downscaled, diligent_light_intensities, diligent_lights, fit_to_view,
    render_photometric, Albedo, PhotometricParams, PhotometricRender, PhotometricScene, Shading,
    Surface, CAMERA_FROM_Y_UP, DILIGENT_OBJECT_DEPTH_MM, PERSPECTIVE_REFERENCE_DEPTH,
};

use crate::synth_suite::{suite_jobs, write_suite_extras, SuiteArg, SuiteExtras};

/// Synthetic data sets.
#[derive(Subcommand, Debug)]
pub enum SynthCommand {
    /// DiLiGenT-layout photometric-stereo objects (16-bit images, light files, mask, Normal_gt.mat, K.txt, depth_gt.npy).
    Diligent(SynthDiligentArgs),
    /// A DTU-style multi-view scan in the IDR layout, with GT depth and normals, degraded "predicted" normals and DTU-equivalent evaluation files.
    Dtu(crate::synth_dtu::SynthDtuArgs),
}

impl SynthCommand {
    /// Writes the data set.
    pub fn run(self) -> Result<()> {
        match self {
            SynthCommand::Diligent(a) => a.run(),
            SynthCommand::Dtu(a) => a.run(),
        }
    }
}

/// Analytic surfaces `recon synth diligent --surface` renders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SurfaceArg {
    /// A sphere cap.
    Sphere,
    /// Gaussian bumps.
    Bumps,
    /// A tilted plane.
    Plane,
}

/// Options of `recon synth diligent`.
#[derive(Args, Debug)]
pub struct SynthDiligentArgs {
    /// Output folder; one `<name>PNG/` object folder is written per mesh and surface.
    #[arg(long, short = 'o')]
    pub output: PathBuf,
    /// Meshes to render, .obj, .ply, .glb or .gltf (y up, like the Stanford bunny, Spot and glTF files), each fitted to the view at 1500 mm.
    #[arg(long)]
    pub mesh: Vec<PathBuf>,
    /// Analytic surfaces to render.
    #[arg(long, value_enum)]
    pub surface: Vec<SurfaceArg>,
    /// A fixed suite of scenes: `occlusion` writes thirteen multi-part scenes (bunny, Spot, spheres, a bowl, boxes at 1450-1650 mm): eight whose parts occlude each other inside one mask (occ01-occ08) and five whose parts touch along creases (occ09-occ13), each with `normal_map.png` (BiNI layout, for `bini compare`), `parts.png` (part index + 1 per pixel) and `scene.json` besides the DiLiGenT files.
    #[arg(long, value_enum)]
    pub suite: Option<SuiteArg>,
    /// Only the suite's scenes whose names contain one of these (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// The Stanford bunny OBJ, for the suite's scenes that use it.
    #[arg(
        long,
        default_value = "../shared/data/stanford-bunny/stanford-bunny.obj"
    )]
    pub bunny: PathBuf,
    /// Keenan Crane's Spot OBJ, for the suite's scenes that use it.
    #[arg(
        long,
        default_value = "../shared/data/keenan-spot/spot_triangulated.obj"
    )]
    pub spot: PathBuf,
    /// Image size divisor: 1 is DiLiGenT's 612 x 512, 4 gives 153 x 128 (intrinsics scaled to match).
    #[arg(long, default_value_t = 1)]
    pub downscale: usize,
    /// Number of lights (a grid like DiLiGenT's).
    #[arg(long, default_value_t = 96)]
    pub lights: usize,
    /// Blinn-Phong specular strength (0: Lambertian).
    #[arg(long, default_value_t = 0.0)]
    pub specular: f64,
    /// Specular exponent.
    #[arg(long, default_value_t = 40.0)]
    pub specular_exponent: f64,
    /// Gaussian sensor noise, in units of the 16-bit full scale.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// No cast shadows (attached shadows remain).
    #[arg(long)]
    pub no_cast_shadows: bool,
    /// Fraction of the smaller image side a mesh spans.
    #[arg(long, default_value_t = 0.8)]
    pub fill: f64,
    /// Ground-truth normals of meshes: each pixel's triangle's own normal instead of interpolated vertex normals.
    #[arg(long)]
    pub flat: bool,
    /// Seed of the noise and the light intensities.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replace object folders that already exist in the output folder.
    #[arg(long)]
    pub force: bool,
}

impl SynthDiligentArgs {
    fn run(self) -> Result<()> {
        if self.mesh.is_empty() && self.surface.is_empty() && self.suite.is_none() {
            bail!(
                "nothing to render: give --mesh M.obj, --surface sphere|bumps|plane and/or --suite occlusion"
            );
        }
        if !self.only.is_empty() && self.suite.is_none() {
            bail!("--only selects scenes of a --suite");
        }
        if self.downscale == 0 || self.lights < 3 {
            bail!("--downscale must be at least 1 and --lights at least 3");
        }
        if !(self.fill > 0.0 && self.fill <= 1.0) {
            bail!("--fill must be in (0, 1], got {}", self.fill);
        }
        let (k, w, h) = diligent_camera_downscaled(self.downscale);
        let directions = diligent_lights(self.lights);
        let intensities = diligent_light_intensities(self.lights, self.seed);
        let params = PhotometricParams {
            albedo: Albedo::Uniform([0.8; 3]),
            specular: self.specular,
            specular_exponent: self.specular_exponent,
            cast_shadows: !self.no_cast_shadows,
            noise_sigma: self.noise,
            seed: self.seed,
            ..PhotometricParams::default()
        };
        let mut jobs: Vec<Job> = Vec::new();
        let shading = if self.flat {
            Shading::Flat
        } else {
            Shading::Smooth
        };
        for path in &self.mesh {
            let mesh = relief_io::read_mesh(path)?;
            let pose = fit_to_view(
                &mesh,
                &k,
                w,
                h,
                DILIGENT_OBJECT_DEPTH_MM,
                self.fill,
                CAMERA_FROM_Y_UP,
            );
            let scene = PhotometricScene::from_mesh(&mesh, &pose, &k, w, h, shading);
            if scene.mask.count() == 0 {
                bail!("the mesh covers no pixel: {}", path.display());
            }
            let stem = path
                .file_stem()
                .map_or("mesh".into(), |s| s.to_string_lossy().into_owned());
            jobs.push(Job::new(format!("{stem}PNG"), scene, 1.0));
        }
        for s in &self.surface {
            let surface = match s {
                SurfaceArg::Sphere => Surface::sphere_default(),
                SurfaceArg::Bumps => Surface::bumps_default(),
                SurfaceArg::Plane => Surface::plane_default(),
            };
            let scene = PhotometricScene::from_surface(&surface, w, h, &Projection::Perspective(k));
            // Analytic scenes sit at depth ~3 units; report depth in mm like DiLiGenT.
            let to_mm = DILIGENT_OBJECT_DEPTH_MM / PERSPECTIVE_REFERENCE_DEPTH;
            jobs.push(Job::new(format!("{}PNG", surface.name()), scene, to_mm));
        }
        if let Some(suite) = self.suite {
            jobs.extend(suite_jobs(
                suite,
                &self.only,
                &self.bunny,
                &self.spot,
                &k,
                w,
                h,
                shading,
            )?);
        }
        if !self.force {
            for job in &jobs {
                let existing = self.output.join(&job.name).join("filenames.txt");
                if existing.exists() {
                    bail!(
                        "refusing to replace an existing object (pass --force to overwrite): {}",
                        existing.display()
                    );
                }
            }
        }
        for job in jobs {
            let t = Instant::now();
            let r = render_photometric(&job.scene, &directions, &intensities, &params);
            let object = to_object(&job.name, r, k, job.to_mm);
            let dir = self.output.join(&job.name);
            relief_io::write_diligent_object(&dir, &object)
                .with_context(|| format!("writing {}", dir.display()))?;
            let mut extra = String::new();
            if let Some(suite) = &job.suite {
                extra = write_suite_extras(&dir, suite, &object, self.downscale)?;
            }
            println!(
                "{}: {} x {}, {} lights, {} mask pixels{extra} ({:.1} s)",
                dir.display(),
                w,
                h,
                self.lights,
                object.mask.count(),
                t.elapsed().as_secs_f64()
            );
        }
        Ok(())
    }
}

/// One object folder to render and write.
pub(crate) struct Job {
    /// Folder name (`<name>PNG` or a suite scene's name).
    pub name: String,
    /// What to light.
    pub scene: PhotometricScene,
    /// Factor from the scene's depth unit to mm.
    pub to_mm: f64,
    /// A suite scene's part map and description.
    pub suite: Option<SuiteExtras>,
}

impl Job {
    fn new(name: String, scene: PhotometricScene, to_mm: f64) -> Self {
        Self {
            name,
            scene,
            to_mm,
            suite: None,
        }
    }
}

/// The render as a DiLiGenT object (depth scaled to mm by `to_mm`).
fn to_object(
    name: &str,
    r: PhotometricRender,
    k: relief_geom::Intrinsics,
    to_mm: f64,
) -> DiligentObject {
    let n = r.images.len();
    DiligentObject {
        name: name.to_string(),
        filenames: (1..=n).map(|i| format!("{i:03}.png")).collect(),
        images: r.images,
        light_directions: r.light_directions,
        light_intensities: r.light_intensities,
        mask: r.mask,
        normals_gt: Some(r.normals_gt),
        depth_gt: Some(r.depth_gt.map(|d| d * to_mm)),
        intrinsics: k,
        intrinsics_from_file: true,
    }
}
