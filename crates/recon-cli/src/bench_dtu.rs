//! `recon bench dtu`: on a DTU-style synthetic scene of a given size, the
//! seconds of TSDF fusion, marching cubes and the DTU protocol; then the
//! protocol alone at the size the field evaluates (a 1-million-vertex mesh
//! against 2 million GT points), against the reference timings recorded for
//! this machine kind.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use relief_geom::{TriMesh, VoxelMask};
use relief_mesh::{sphere_by_marching_cubes, TsdfParams, TsdfVolume};
use relief_metrics::DtuParams;
use relief_synth::{render_dtu_scene, DtuSceneParams};

use crate::eval_dtu::evaluate;
use crate::synth_dtu::eval_files;

/// Reference timings on this machine kind, from the project's issue on DTU
/// evaluation: the Python DTU script that 2DGS and NeuS use, and Open3D 0.18.
const PYTHON_DTU_SECONDS: f64 = 167.0;
const OPEN3D_FUSION_SECONDS: f64 = 1.9;
const OPEN3D_EXTRACT_SECONDS: f64 = 0.5;

/// Options of `recon bench dtu`.
#[derive(Args, Debug)]
pub struct BenchDtuArgs {
    /// The object (.obj, .ply, .glb or .gltf); without it a sphere.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Image width of the scene.
    #[arg(long, default_value_t = 400)]
    pub width: usize,
    /// Image height of the scene.
    #[arg(long, default_value_t = 300)]
    pub height: usize,
    /// Views of the scene.
    #[arg(long, default_value_t = 49)]
    pub views: usize,
    /// Vertices of the mesh of the at-scale protocol run (0: skip it).
    #[arg(long, default_value_t = 1_000_000)]
    pub eval_vertices: usize,
    /// GT points of the at-scale protocol run.
    #[arg(long, default_value_t = 2_000_000)]
    pub gt_points: usize,
}

impl BenchDtuArgs {
    /// Runs the benchmark and prints the timings.
    pub fn run(self) -> Result<()> {
        println!(
            "recon bench dtu: {} threads; reference timings on this machine kind: Python DTU script {PYTHON_DTU_SECONDS} s (1 M vertices vs 2 M points), Open3D 0.18 ScalableTSDFVolume {OPEN3D_FUSION_SECONDS} s fusion + {OPEN3D_EXTRACT_SECONDS} s extraction (49 x 400 x 300)",
            rayon::current_num_threads()
        );
        let mesh = match &self.mesh {
            Some(p) => relief_io::read_mesh(p)?,
            None => sphere_by_marching_cubes(1.0, 48)?,
        };
        let t = Instant::now();
        let scene = render_dtu_scene(
            &mesh,
            &DtuSceneParams {
                width: self.width,
                height: self.height,
                views: self.views,
                ..DtuSceneParams::default()
            },
        );
        println!(
            "scene: {} views of {} x {}, {} GT points, rendered in {:.2} s",
            self.views,
            self.width,
            self.height,
            scene.gt_points.len() + scene.gt_ground_points.len(),
            t.elapsed().as_secs_f64()
        );
        // Fusion in the unit-sphere frame with 2DGS's DTU settings.
        let cameras = scene.cameras_unit();
        let mut volume = TsdfVolume::new(&TsdfParams::default())?;
        let t = Instant::now();
        for (i, camera) in cameras.iter().enumerate() {
            volume.integrate(&scene.depth_unit(i), camera, None)?;
        }
        let fusion = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let fused = relief_mesh::largest_component(&volume.extract_mesh());
        let extract = t.elapsed().as_secs_f64();
        let info = volume.info();
        println!(
            "fusion: {fusion:.2} s ({:.1}x Open3D), marching cubes + largest component: {extract:.2} s ({:.1}x Open3D); {} blocks, {:.0} MB, {} vertices, {} triangles",
            OPEN3D_FUSION_SECONDS / fusion,
            OPEN3D_EXTRACT_SECONDS / extract,
            info.blocks,
            info.memory_bytes as f64 / 1e6,
            fused.vertex_count(),
            fused.triangle_count()
        );
        let t = Instant::now();
        let (scores, _) = evaluate(
            &fused,
            &cameras,
            &scene.masks,
            &scene.mm_from_unit,
            &eval_files(&scene),
            &DtuParams::default(),
        )?;
        println!(
            "evaluation: {:.2} s (culling and protocol); {} mesh points and {} GT points evaluated; accuracy {:.3} mm, completeness {:.3} mm, chamfer {:.3} mm",
            t.elapsed().as_secs_f64(),
            scores.pred_points_evaluated,
            scores.gt_points_evaluated,
            scores.accuracy_mm,
            scores.completeness_mm,
            scores.chamfer_mm
        );
        if self.eval_vertices > 0 {
            at_scale(self.eval_vertices, self.gt_points)?;
        }
        Ok(())
    }
}

/// The DTU protocol on a sphere of radius 150 mm with about `vertices`
/// vertices against `gt_points` points on a sphere 0.5 mm larger.
fn at_scale(vertices: usize, gt_points: usize) -> Result<()> {
    let r = 150.0;
    // Vertices grow with the square of the grid size: scale a small trial.
    let sphere = |n: usize| sphere_by_marching_cubes(r, n);
    let trial = 64;
    let v0 = sphere(trial)?.vertex_count().max(1);
    let n = ((trial as f64) * (vertices as f64 / v0 as f64).sqrt()).round() as usize;
    let t = Instant::now();
    let mesh = sphere(n.max(8))?;
    let build = t.elapsed().as_secs_f64();
    let gt_mesh = TriMesh {
        positions: mesh
            .positions
            .iter()
            .map(|p| p.map(|v| v * (r + 0.5) / r))
            .collect(),
        normals: Vec::new(),
        triangles: mesh.triangles.clone(),
    };
    let gt = relief_metrics::sample_mesh_uniform(&gt_mesh, gt_points, 7);
    let res = 10.0;
    let dims = [((2.4 * r) / res) as usize + 1; 3];
    let observable = VoxelMask::new(
        dims,
        [-1.2 * r; 3],
        res,
        vec![true; dims[0] * dims[1] * dims[2]],
    )?;
    let t = Instant::now();
    let s = relief_metrics::dtu_evaluate(
        &mesh,
        &gt,
        &observable,
        [0.0, 0.0, 1.0, 1.2 * r],
        &DtuParams::default(),
    )?;
    let total = t.elapsed().as_secs_f64();
    println!(
        "protocol at scale: {} vertices ({:.1} s to build), {} GT points: sampling {:.2} s, thinning {:.2} s, selection {:.2} s, accuracy NN {:.2} s, completeness NN {:.2} s, total {:.2} s ({:.0}x the Python script); {} samples, {} after thinning; accuracy {:.3} mm (expected 0.5)",
        mesh.vertex_count(),
        build,
        gt.len(),
        s.seconds.sampling,
        s.seconds.thinning,
        s.seconds.selection,
        s.seconds.accuracy_nn,
        s.seconds.completeness_nn,
        total,
        PYTHON_DTU_SECONDS / total,
        s.pred_points_sampled,
        s.pred_points_thinned,
        s.accuracy_mm
    );
    Ok(())
}
