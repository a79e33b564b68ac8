//! Triangle meshes as glTF 2.0 (Khronos glTF 2.0 specification): written as
//! binary glTF (`.glb`, one mesh, one primitive) through the typed JSON of
//! `gltf-json`; read from `.glb` or `.gltf` (external or base64 `data:`
//! buffers) through the `gltf` crate, every triangle primitive of the scene
//! with its nodes' transforms.

mod read;
mod write;

pub use read::read_gltf;
pub use write::write_glb;

use std::path::Path;

use crate::IoError;

fn gltf_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Gltf {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}
