//! Reading and writing relief's files: normal maps (PNG, OpenEXR, NumPy),
//! masks, intrinsics, depth maps ([`read_depth`]; a few prior pixels as
//! `col row depth` text lines: [`read_depth_points`]), preview images and
//! meshes (PLY, OBJ, glTF: [`read_mesh`] picks the reader by extension).
//!
//! This crate is pure file I/O; all computation lives elsewhere. Normals are
//! converted on reading to relief's camera frame (OpenCV: x right, y down,
//! z forward, normals toward the camera); every writer is atomic (a temporary
//! file in the target's directory, then a rename).
//!
//! It also reads and writes DiLiGenT photometric-stereo object folders
//! ([`read_diligent_object`], [`write_diligent_object`],
//! [`find_diligent_objects`]) and MATLAB level-5 MAT-files
//! ([`read_mat_array`], [`write_mat_v5`], [`write_mat_v5_vars`]).
//!
//! DTU scans in the IDR and NeuS layouts ([`read_dtu_scan`],
//! [`write_dtu_scan_idr`], [`DtuScan`]: cameras decomposed from
//! `cameras.npz` into the unit-sphere frame) and DTU's evaluation files
//! ([`read_dtu_eval`], [`write_dtu_eval`]: ground-truth points,
//! observability mask, ground plane). MonoSDF's DTU layout
//! ([`read_monosdf_scan`], [`is_monosdf_scan`]: square crops with
//! monocular normal predictions), per-view predicted normal maps
//! ([`read_view_normal_maps`], resized on reading by
//! [`relief_geom::resize_normal_map`]) and 2DGS / 3DGS splat
//! clouds ([`read_splat_ply`], [`write_splat_ply`], [`SplatCloud`]).
//!
//! ```
//! use relief_geom::{Grid, Mask, NormalFrame};
//! use relief_io::{default_mask, read_normal_map, write_normal_map_png16};
//!
//! let dir = std::env::temp_dir().join(format!("relief-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let path = dir.join("normals.png");
//!
//! // A 4 x 3 map facing the camera (camera frame: -z), written as 16-bit PNG
//! // in the OpenGL encoding and read back.
//! let normals = Grid::filled(4, 3, [0.0, 0.0, -1.0]);
//! write_normal_map_png16(&path, &normals, &Mask::filled(4, 3, true))?;
//! let loaded = read_normal_map(&path, NormalFrame::OpenGl, [false; 3])?;
//! assert_eq!(loaded.bits, Some(16));
//! assert!((loaded.normals.at(2, 1)[2] + 1.0).abs() < 1e-4);
//! assert_eq!(default_mask(&loaded).count(), 12);
//!
//! // Errors name the problem first and the file last.
//! let err = read_normal_map(&dir.join("missing.png"), NormalFrame::OpenGl, [false; 3]);
//! assert!(err.unwrap_err().to_string().ends_with("missing.png"));
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod atomic;
mod depth;
mod depth_points;
mod diligent;
mod dtu;
mod dtu_eval;
mod dtu_write;
mod error;
mod exr;
mod gltf_files;
mod intrinsics;
mod mask;
mod mat;
mod mesh_files;
mod monosdf;
mod normal_files;
mod normals;
mod npy;
mod photo;
mod ply_format;
mod png;
mod preview;
mod prior_normals;
mod splat_ply;
mod staging;

pub use atomic::{write_atomic, write_bytes, write_text};
pub use depth::read_depth;
pub use depth_points::read_depth_points;
pub use diligent::{
    diligent_intrinsics, find_diligent_objects, read_diligent_object, write_diligent_object,
    DiligentObject, DILIGENT_CX, DILIGENT_CY, DILIGENT_FX, DILIGENT_FY,
};
pub use dtu::{read_dtu_scan, DtuReadOptions, DtuScan, DTU_MASK_THRESHOLD};
pub use dtu_eval::{read_dtu_eval, write_dtu_eval, DtuEvalFiles, DtuEvalPaths};
pub use dtu_write::write_dtu_scan_idr;
pub use error::IoError;
pub use exr::{write_depth_exr, write_normals_exr};
pub use gltf_files::{read_gltf, write_glb};
pub use intrinsics::read_intrinsics;
pub use mask::read_mask;
pub use mat::{read_mat_array, write_mat_v5, write_mat_v5_vars, MatArray, MatData};
pub use mesh_files::read_obj;
pub use mesh_files::{read_mesh, read_ply, write_obj, write_ply};
pub use monosdf::{
    is_monosdf_scan, read_monosdf_scan, MONOSDF_CAPTURE_HEIGHT, MONOSDF_CAPTURE_WIDTH,
    MONOSDF_NORMAL_LENGTH_RANGE,
};
pub use normal_files::{NormalFiles, VIEW_FOLDER_NAMES};
pub use normals::{default_mask, read_normal_map, LoadedNormals, NormalFileFormat};
pub use npy::{
    read_npy_array_f32, write_npy_array_f32, write_npy_f32, write_npy_normals_f32,
    write_npy_normals_in_frame,
};
pub use photo::{read_photo, Photo, PHOTO_EXTENSIONS};
pub use png::{write_png_gray16, write_png_gray8, write_png_rgb16, write_png_rgb8, write_rgb_png};
pub use preview::{write_normal_map_png16, write_normals_png, write_weights_png};
pub use prior_normals::{read_view_normal_maps, MAX_ASPECT_DIFFERENCE, VIEW_NORMAL_EXTENSIONS};
pub use splat_ply::{read_splat_ply, write_splat_ply, SplatCloud, SPLAT_REST_COUNTS};
pub use staging::Staging;

#[cfg(test)]
mod test_util {
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicU64, Ordering};

    static N: AtomicU64 = AtomicU64::new(0);

    /// A fresh, empty directory under the system temp dir.
    pub fn temp_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "relief-io-test-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }
}
