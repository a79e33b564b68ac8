//! The output folder contract of `bini integrate`, written all-or-nothing
//! through [`relief_io::Staging`]: a failure leaves OUT as it was.

use std::path::{Path, PathBuf};

use anyhow::Result;
use relief_bini::BiniOutput;
use relief_geom::{Projection, TriMesh};
use relief_io::Staging;

use crate::integrate::Inputs;

/// Files written into OUT (the contract other tools read).
pub const OUTPUT_FILES: [&str; 9] = [
    "depth.npy",
    "depth.exr",
    "mesh.ply",
    "weights_horizontal.png",
    "weights_vertical.png",
    "normals.png",
    "depth.png",
    "mesh.png",
    "report.json",
];
/// Written with `--obj`.
pub const OBJ_FILE: &str = "mesh.obj";
/// Written with `--gltf`.
pub const GLB_FILE: &str = "mesh.glb";
/// Written with `--method cc`: each pixel's piece (16-bit gray, 0 outside
/// the domain, `report.json`'s `cc.pieces` labels; which pieces' depths the
/// normals fix).
pub const PIECES_FILE: &str = "pieces.png";

/// The staged outputs of one `bini integrate` run.
pub struct Outputs {
    staging: Staging,
}

impl Outputs {
    /// Checks that OUT can take the outputs without overwriting an input.
    pub fn plan(out: &Path, inputs: &[&Path], obj: bool, gltf: bool, pieces: bool) -> Result<Self> {
        let mut names = OUTPUT_FILES.to_vec();
        if pieces {
            names.push(PIECES_FILE);
        }
        if obj {
            names.push(OBJ_FILE);
        }
        if gltf {
            names.push(GLB_FILE);
        }
        Ok(Self {
            staging: Staging::plan(out, inputs, &names)?,
        })
    }

    /// Reserves the staged paths of the depth maps, mesh and pictures, so
    /// that they can be written side by side.
    pub fn files(&mut self, obj: bool, gltf: bool, pieces: bool) -> Result<Files> {
        let s = &mut self.staging;
        Ok(Files {
            depth_npy: s.path("depth.npy")?,
            depth_exr: s.path("depth.exr")?,
            depth_png: s.path("depth.png")?,
            mesh_png: s.path("mesh.png")?,
            ply: s.path("mesh.ply")?,
            obj: obj.then(|| s.path(OBJ_FILE)).transpose()?,
            glb: gltf.then(|| s.path(GLB_FILE)).transpose()?,
            weights_horizontal: s.path("weights_horizontal.png")?,
            weights_vertical: s.path("weights_vertical.png")?,
            normals: s.path("normals.png")?,
            pieces: pieces.then(|| s.path(PIECES_FILE)).transpose()?,
        })
    }

    /// Writes the report into the staging folder.
    pub fn write_report(&mut self, report: &serde_json::Value) -> Result<()> {
        let text = serde_json::to_string_pretty(report)? + "\n";
        relief_io::write_text(&self.staging.path("report.json")?, &text)?;
        Ok(())
    }

    /// Moves every staged file into OUT; a `mesh.obj`, `mesh.glb` or
    /// `pieces.png` of an earlier run with `--obj`, `--gltf` or `--method cc`
    /// would no longer match and is removed.
    pub fn commit(self) -> Result<()> {
        self.staging.commit(&[OBJ_FILE, GLB_FILE, PIECES_FILE])?;
        Ok(())
    }
}

/// The staged paths of one run's files (all but the report).
pub struct Files {
    depth_npy: PathBuf,
    depth_exr: PathBuf,
    depth_png: PathBuf,
    mesh_png: PathBuf,
    ply: PathBuf,
    obj: Option<PathBuf>,
    glb: Option<PathBuf>,
    weights_horizontal: PathBuf,
    weights_vertical: PathBuf,
    normals: PathBuf,
    pieces: Option<PathBuf>,
}

impl Files {
    /// Writes the depth maps and the pictures, in two groups side by side.
    pub fn write_maps(&self, inputs: &Inputs, out: &BiniOutput) -> Result<()> {
        let depth = &out.depth;
        let (maps, pictures) = rayon::join(
            || -> Result<()> {
                relief_io::write_npy_f32(&self.depth_npy, depth)?;
                relief_io::write_depth_exr(&self.depth_exr, depth)?;
                let unit = depth_unit(&inputs.projection);
                relief_io::write_rgb_png(&self.depth_png, &relief_viz::depth_picture(depth, unit))?;
                Ok(())
            },
            || -> Result<()> {
                let domain = &out.domain;
                relief_io::write_weights_png(
                    &self.weights_horizontal,
                    &out.weights_horizontal,
                    domain,
                )?;
                relief_io::write_weights_png(
                    &self.weights_vertical,
                    &out.weights_vertical,
                    domain,
                )?;
                relief_io::write_normals_png(&self.normals, &inputs.normals, &inputs.mask)?;
                if let (Some(path), Some(pieces)) = (&self.pieces, &out.pieces) {
                    let (w, h) = pieces.label.size();
                    let gray: Vec<u16> = pieces
                        .label
                        .as_slice()
                        .iter()
                        .map(|&l| l.min(u32::from(u16::MAX)) as u16)
                        .collect();
                    relief_io::write_png_gray16(path, w, h, &gray)?;
                }
                Ok(())
            },
        );
        maps.and(pictures)
    }

    /// Writes the mesh: PLY, and OBJ and glTF where asked for.
    pub fn write_mesh(&self, mesh: &TriMesh) -> Result<()> {
        relief_io::write_ply(&self.ply, mesh)?;
        if let Some(p) = &self.obj {
            relief_io::write_obj(p, mesh)?;
        }
        if let Some(p) = &self.glb {
            relief_io::write_glb(p, mesh)?;
        }
        Ok(())
    }

    /// Writes `mesh.png`: the mesh Lambert-shaded, lit from the camera, in
    /// the camera's `width x height` view and turned 45° about the vertical
    /// axis through its centroid (relief_viz::shaded_views), side by side.
    pub fn write_mesh_picture(
        &self,
        mesh: &TriMesh,
        projection: &Projection,
        (width, height): (usize, usize),
    ) -> Result<()> {
        let picture = relief_viz::shaded_views(
            mesh,
            projection,
            width,
            height,
            &relief_viz::ShadedViewsParams::default(),
        )?;
        relief_io::write_rgb_png(&self.mesh_png, &picture)?;
        Ok(())
    }
}

/// The unit on the depth picture's colour bar: `px` for an orthographic
/// projection of pixel size 1 (depth in pixel spacings), else none (the
/// length unit of the input, which bini does not know).
pub fn depth_unit(projection: &Projection) -> &'static str {
    match projection {
        Projection::Orthographic { pixel_size } if *pixel_size == 1.0 => "px",
        _ => "",
    }
}
