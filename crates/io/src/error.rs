//! The crate's error type.

use std::path::{Path, PathBuf};

/// Everything that can go wrong reading or writing relief's files.
///
/// Every message names the problem first and the file's path last, e.g.
/// `PNG is truncated or corrupt (unexpected end of file): data/normals.png`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file could not be opened or read.
    #[error("cannot read file ({error}): {}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
    },
    /// The file could not be written (or its temporary file renamed into place).
    #[error("cannot write file ({error}): {}", .path.display())]
    Write {
        /// The file that was to be written.
        path: PathBuf,
        /// What the operating system or the encoder said.
        error: std::io::Error,
    },
    /// The file's extension names a format that this reader does not handle.
    #[error("unsupported {what} file type {extension:?} (expected {expected}): {}", .path.display())]
    Unsupported {
        /// What was to be read, e.g. `"normal map"`.
        what: &'static str,
        /// The file's extension as written (empty if none).
        extension: String,
        /// The accepted extensions, e.g. `".png, .exr or .npy"`.
        expected: &'static str,
        /// The file.
        path: PathBuf,
    },
    /// A photo (PNG or JPEG) cannot be decoded.
    #[error("{problem}: {}", .path.display())]
    Image {
        /// The problem, starting with "PNG" or "JPEG".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A PNG file is corrupt or has a layout that cannot be used.
    #[error("{problem}: {}", .path.display())]
    Png {
        /// The problem, starting with "PNG".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// An OpenEXR file is corrupt or lacks the channels needed.
    #[error("{problem}: {}", .path.display())]
    Exr {
        /// The problem, starting with "EXR".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A NumPy `.npy` / `.npz` file is corrupt or has the wrong shape or dtype.
    #[error("{problem}: {}", .path.display())]
    Npy {
        /// The problem, starting with "NumPy".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A PLY file is corrupt, truncated or lacks vertex positions.
    #[error("{problem}: {}", .path.display())]
    Ply {
        /// The problem, starting with "PLY".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A glTF file is corrupt, truncated, refers to missing buffers or holds
    /// no triangles.
    #[error("{problem}: {}", .path.display())]
    Gltf {
        /// The problem, starting with "glTF".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A depth-points text file (`col row depth` per line) has a line that
    /// cannot be used.
    #[error("{problem}: {}", .path.display())]
    DepthPoints {
        /// The problem, starting with the file's name and line.
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// An intrinsics text file does not hold a usable 3 x 3 camera matrix.
    #[error("{problem}: {}", .path.display())]
    Intrinsics {
        /// The problem, starting with the file's name.
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A mask's size differs from the normal map's.
    #[error(
        "mask is {width} x {height} but the normal map is {expected_width} x {expected_height}: {}",
        .path.display()
    )]
    MaskSize {
        /// Width of the mask file.
        width: usize,
        /// Height of the mask file.
        height: usize,
        /// Width of the normal map.
        expected_width: usize,
        /// Height of the normal map.
        expected_height: usize,
        /// The mask file.
        path: PathBuf,
    },
    /// A MATLAB MAT-file is corrupt, of an unsupported version (v7.3 / HDF5,
    /// v4, big-endian) or lacks the array asked for.
    #[error("{problem}: {}", .path.display())]
    Mat {
        /// The problem, starting with "MAT-file".
        problem: String,
        /// The file.
        path: PathBuf,
    },
    /// A DiLiGenT object folder is inconsistent: light files that do not
    /// match the image list, images that are not 16-bit or differ in size,
    /// a missing mask, and the like.
    #[error("{problem}: {}", .path.display())]
    Diligent {
        /// The problem.
        problem: String,
        /// The file (or folder) at fault.
        path: PathBuf,
    },
    /// A DTU scan folder (IDR, NeuS or MonoSDF layout) or DTU evaluation
    /// file is inconsistent or incomplete: a missing folder, file or camera
    /// array, counts or sizes that disagree, a camera that is not a pinhole.
    #[error("{problem}: {}", .path.display())]
    Dtu {
        /// The problem, starting with "DTU".
        problem: String,
        /// The file (or folder) at fault.
        path: PathBuf,
    },
    /// A folder of per-view files (one per view, named by view index, such
    /// as predicted normal maps) is incomplete or inconsistent, or one of
    /// its maps cannot be fitted to its view's image.
    #[error("{problem}: {}", .path.display())]
    ViewFiles {
        /// The problem.
        problem: String,
        /// The file (or folder) at fault.
        path: PathBuf,
    },
    /// The data handed to a writer cannot be written (e.g. sizes that disagree).
    #[error("cannot write, {problem}: {}", .path.display())]
    BadInput {
        /// The problem.
        problem: String,
        /// The file that was to be written.
        path: PathBuf,
    },
}

impl IoError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Read { path, .. }
            | IoError::Write { path, .. }
            | IoError::Unsupported { path, .. }
            | IoError::Png { path, .. }
            | IoError::Image { path, .. }
            | IoError::Exr { path, .. }
            | IoError::Npy { path, .. }
            | IoError::Ply { path, .. }
            | IoError::Gltf { path, .. }
            | IoError::DepthPoints { path, .. }
            | IoError::Intrinsics { path, .. }
            | IoError::MaskSize { path, .. }
            | IoError::Mat { path, .. }
            | IoError::Diligent { path, .. }
            | IoError::Dtu { path, .. }
            | IoError::ViewFiles { path, .. }
            | IoError::BadInput { path, .. } => path,
        }
    }

    pub(crate) fn read(path: &Path, error: std::io::Error) -> Self {
        IoError::Read {
            path: path.to_path_buf(),
            error,
        }
    }

    pub(crate) fn bad_input(path: &Path, problem: impl Into<String>) -> Self {
        IoError::BadInput {
            problem: problem.into(),
            path: path.to_path_buf(),
        }
    }
}

/// Reads a whole file, mapping failures to [`IoError::Read`].
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::read(path, e))
}

/// The file's extension in lower case (empty if none).
pub(crate) fn extension_lower(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// The file's extension as written (empty if none).
pub(crate) fn extension_raw(path: &Path) -> String {
    path.extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default()
}

/// The last component of `path` for messages (the whole path if it has none).
pub(crate) fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// The folder's own name, also for paths such as `.` or `obj/..`.
pub(crate) fn folder_name(dir: &Path) -> String {
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    name(dir)
        .filter(|n| n != "." && n != "..")
        .or_else(|| dir.canonicalize().ok().and_then(|p| name(&p)))
        .unwrap_or_default()
}

/// Runs a third-party decoder, turning a panic inside it into an error so that
/// bad input never brings the caller down.
pub(crate) fn no_panic<T>(
    decode: impl FnOnce() -> Result<T, IoError>,
    on_panic: impl FnOnce(String) -> IoError,
) -> Result<T, IoError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "decoder failed".to_string());
            Err(on_panic(message))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn folder_names() {
        assert_eq!(folder_name(Path::new("/data/pmsData/bearPNG")), "bearPNG");
        let dir = temp_dir("diligent-name");
        std::fs::create_dir(dir.join("catPNG")).unwrap();
        let expected = dir.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(folder_name(&dir.join("catPNG/..")), expected);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
