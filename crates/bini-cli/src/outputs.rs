//! The output folder contract of `bini integrate`, written all-or-nothing:
//! every file goes to a staging folder inside OUT first and is renamed into
//! place only when all of them were written. A failure leaves OUT as it was.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use relief_bini::BiniOutput;
use relief_geom::TriMesh;

use crate::integrate::Inputs;

/// Files written into OUT (the contract other tools read).
pub const OUTPUT_FILES: [&str; 8] = [
    "depth.npy",
    "depth.exr",
    "mesh.ply",
    "weights_horizontal.png",
    "weights_vertical.png",
    "normals.png",
    "depth.png",
    "report.json",
];
/// Written with `--obj`.
pub const OBJ_FILE: &str = "mesh.obj";

/// A planned, not yet committed, set of outputs.
pub struct Staging {
    out: PathBuf,
    stage: PathBuf,
    created_out: bool,
    written: Vec<&'static str>,
    committed: bool,
}

impl Staging {
    /// Checks that OUT can take the outputs without overwriting an input.
    pub fn plan(out: &Path, inputs: &[&Path], obj: bool) -> Result<Self> {
        if out.exists() && !out.is_dir() {
            bail!("output path exists and is not a folder: {}", out.display());
        }
        let names = OUTPUT_FILES.iter().chain(obj.then_some(&OBJ_FILE));
        for name in names {
            let target = out.join(name);
            if let Ok(t) = target.canonicalize() {
                for input in inputs {
                    if input.canonicalize().is_ok_and(|i| i == t) {
                        bail!(
                            "refusing to overwrite an input with an output; choose another -o: {}",
                            target.display()
                        );
                    }
                }
            }
        }
        Ok(Self {
            out: out.to_path_buf(),
            stage: out.join(format!(".bini-partial-{}", std::process::id())),
            created_out: false,
            written: Vec::new(),
            committed: false,
        })
    }

    fn begin(&mut self) -> Result<()> {
        if !self.out.exists() {
            std::fs::create_dir_all(&self.out)
                .with_context(|| format!("cannot create output folder {}", self.out.display()))?;
            self.created_out = true;
        }
        std::fs::create_dir_all(&self.stage)
            .with_context(|| format!("cannot create {}", self.stage.display()))?;
        Ok(())
    }

    fn path(&mut self, name: &'static str) -> PathBuf {
        self.written.push(name);
        self.stage.join(name)
    }

    /// Writes depth, mesh and pictures into the staging folder.
    pub fn write_all(
        &mut self,
        inputs: &Inputs,
        out: &BiniOutput,
        mesh: &TriMesh,
        obj: bool,
    ) -> Result<()> {
        self.begin()?;
        let depth = &out.depth;
        relief_io::write_npy_f32(&self.path("depth.npy"), depth)?;
        relief_io::write_depth_exr(&self.path("depth.exr"), depth)?;
        relief_io::write_ply(&self.path("mesh.ply"), mesh)?;
        if obj {
            relief_io::write_obj(&self.path(OBJ_FILE), mesh)?;
        }
        relief_io::write_weights_png(
            &self.path("weights_horizontal.png"),
            &out.weights_horizontal,
            &out.domain,
        )?;
        relief_io::write_weights_png(
            &self.path("weights_vertical.png"),
            &out.weights_vertical,
            &out.domain,
        )?;
        relief_io::write_normals_png(&self.path("normals.png"), &inputs.normals, &inputs.mask)?;
        relief_io::write_depth_png(&self.path("depth.png"), depth)?;
        Ok(())
    }

    /// Writes the report into the staging folder.
    pub fn write_report(&mut self, report: &serde_json::Value) -> Result<()> {
        let text = serde_json::to_string_pretty(report)? + "\n";
        relief_io::write_text(&self.path("report.json"), &text)?;
        Ok(())
    }

    /// Moves every staged file into OUT.
    pub fn commit(mut self) -> Result<()> {
        for name in &self.written {
            let (from, to) = (self.stage.join(name), self.out.join(name));
            std::fs::rename(&from, &to)
                .with_context(|| format!("cannot move output into place: {}", to.display()))?;
        }
        self.committed = true;
        let _ = std::fs::remove_dir(&self.stage);
        // A mesh.obj from an earlier run with --obj would no longer match.
        if !self.written.contains(&OBJ_FILE) {
            let stale = self.out.join(OBJ_FILE);
            if stale.is_file() {
                std::fs::remove_file(&stale)
                    .with_context(|| format!("cannot remove stale output {}", stale.display()))?;
            }
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.stage);
            if self.created_out {
                let _ = std::fs::remove_dir(&self.out);
            }
        }
    }
}
