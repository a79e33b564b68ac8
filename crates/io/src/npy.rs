//! NumPy `.npy` / `.npz` arrays: reading float arrays, writing float32 arrays.

use std::io::Read;
use std::path::Path;

use npyz::{DType, NpyFile, Order, TypeChar};
use relief_geom::{Grid, NormalMap};

use crate::atomic::write_atomic;
use crate::error::no_panic;
use crate::IoError;

/// A float array read from a NumPy file, converted to f64 in C order.
#[derive(Debug)]
pub(crate) struct FloatArray {
    /// The shape as stored.
    pub shape: Vec<usize>,
    /// The values, C (row-major) order.
    pub data: Vec<f64>,
}

pub(crate) fn npy_error(path: &Path, problem: String) -> IoError {
    IoError::Npy {
        problem,
        path: path.to_path_buf(),
    }
}

/// `(512, 612, 3)`-style text of a shape.
pub(crate) fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Converts Fortran-order data to C order.
fn fortran_to_c(shape: &[usize], data: Vec<f64>) -> Vec<f64> {
    if shape.len() < 2 {
        return data;
    }
    if shape.len() == 2 {
        return transpose_2d(shape[0], shape[1], &data);
    }
    let n = data.len();
    let mut out = vec![0.0; n];
    let mut index = vec![0usize; shape.len()];
    // Fortran strides: first axis fastest.
    let mut strides = vec![1usize; shape.len()];
    for k in 1..shape.len() {
        strides[k] = strides[k - 1] * shape[k - 1];
    }
    for slot in out.iter_mut() {
        let src: usize = index.iter().zip(&strides).map(|(i, s)| i * s).sum();
        *slot = data[src];
        // Advance the C-order multi-index: last axis fastest.
        for k in (0..shape.len()).rev() {
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

/// C order of a `rows x cols` array stored in Fortran order (column by
/// column), in 32 x 32 blocks so that both sides stay in cache.
fn transpose_2d(rows: usize, cols: usize, data: &[f64]) -> Vec<f64> {
    const B: usize = 32;
    let mut out = vec![0.0; rows * cols];
    for r0 in (0..rows).step_by(B) {
        for c0 in (0..cols).step_by(B) {
            for c in c0..(c0 + B).min(cols) {
                let column = &data[c * rows..(c + 1) * rows];
                for r in r0..(r0 + B).min(rows) {
                    out[r * cols + c] = column[r];
                }
            }
        }
    }
    out
}

/// Reads one float32/float64 array from an opened `.npy` stream. `available`
/// is the number of data bytes present, when known, to reject truncated files
/// before allocating.
fn read_float_array<R: Read>(
    npy: NpyFile<R>,
    available: Option<usize>,
    what: &str,
    path: &Path,
) -> Result<FloatArray, IoError> {
    let header = npy.header().clone();
    let shape: Vec<usize> = header
        .shape()
        .iter()
        .map(|&d| usize::try_from(d).unwrap_or(usize::MAX))
        .collect();
    let dtype_text = match header.dtype() {
        DType::Plain(t) => t.to_string(),
        other => other.descr(),
    };
    let size = match header.dtype() {
        DType::Plain(t) if t.type_char() == TypeChar::Float && matches!(t.size_field(), 4 | 8) => {
            t.size_field() as usize
        }
        _ => {
            return Err(npy_error(
                path,
                format!(
                    "NumPy {what} has dtype {dtype_text} (shape {}); it must be float32 or float64",
                    shape_text(&shape)
                ),
            ))
        }
    };
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|n| n.checked_mul(size).is_some())
        .ok_or_else(|| {
            npy_error(
                path,
                format!(
                    "NumPy {what} has an impossible shape {}",
                    shape_text(&shape)
                ),
            )
        })?;
    if let Some(bytes) = available {
        if bytes < count * size {
            return Err(npy_error(
                path,
                format!(
                    "NumPy file is truncated ({what} of shape {} needs {} bytes of data, found {bytes})",
                    shape_text(&shape),
                    count * size
                ),
            ));
        }
    }
    let truncated = |e: std::io::Error| {
        npy_error(
            path,
            format!(
                "NumPy file is truncated or corrupt ({what} of shape {}: {e})",
                shape_text(&shape)
            ),
        )
    };
    let data: Vec<f64> = if size == 4 {
        let v: Vec<f32> = npy.into_vec().map_err(truncated)?;
        v.into_iter().map(f64::from).collect()
    } else {
        npy.into_vec().map_err(truncated)?
    };
    if data.len() != count {
        return Err(npy_error(
            path,
            format!(
                "NumPy file is truncated ({what} of shape {} holds {} values)",
                shape_text(&shape),
                data.len()
            ),
        ));
    }
    let data = match header.order() {
        Order::C => data,
        Order::Fortran => fortran_to_c(&shape, data),
    };
    Ok(FloatArray { shape, data })
}

/// Reads a float32 or float64 `.npy` array of any shape: its shape and its
/// values in C order (as f32).
pub fn read_npy_array_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>), IoError> {
    let bytes = crate::error::read_bytes(path)?;
    let a = read_npy_bytes(&bytes, path)?;
    Ok((a.shape, a.data.into_iter().map(|v| v as f32).collect()))
}

/// Writes a float32 `.npy` array of any shape (values in C order). Atomic.
pub fn write_npy_array_f32(path: &Path, shape: &[usize], values: &[f32]) -> Result<(), IoError> {
    if shape.iter().product::<usize>() != values.len() {
        return Err(IoError::bad_input(
            path,
            format!("{} values for shape {}", values.len(), shape_text(shape)),
        ));
    }
    write_npy_f32_values(path, shape, values.iter().map(|&v| f64::from(v)))
}

/// Reads a float32/float64 array from the bytes of a `.npy` file.
pub(crate) fn read_npy_bytes(bytes: &[u8], path: &Path) -> Result<FloatArray, IoError> {
    read_npy_array(bytes, None, path)
}

/// [`read_npy_bytes`]; `in_archive` names the array of a `.npz` archive whose
/// bytes these are, for the errors.
fn read_npy_array(
    bytes: &[u8],
    in_archive: Option<&str>,
    path: &Path,
) -> Result<FloatArray, IoError> {
    let what = in_archive.map_or("array".to_string(), |name| format!("array {name}"));
    no_panic(
        || {
            let npy = NpyFile::new(bytes).map_err(|e| {
                let problem = match in_archive {
                    None => format!("NumPy header is missing or corrupt ({e})"),
                    Some(name) => {
                        format!("NumPy archive array {name} has a missing or corrupt header ({e})")
                    }
                };
                npy_error(path, problem)
            })?;
            let header = npy.header().clone();
            let rest: &[u8] = npy.into_inner();
            let available = rest.len();
            read_float_array(
                NpyFile::with_header(header, rest),
                Some(available),
                &what,
                path,
            )
        },
        |msg| {
            let problem = match in_archive {
                None => format!("NumPy file is corrupt (decoder failed: {msg})"),
                Some(name) => {
                    format!("NumPy archive array {name} is corrupt (decoder failed: {msg})")
                }
            };
            npy_error(path, problem)
        },
    )
}

/// Reads an array from the bytes of a `.npz` archive: the first of `preferred`
/// present, else the only array. Returns the array's name too.
pub(crate) fn read_npz_bytes(
    bytes: Vec<u8>,
    preferred: &[&str],
    path: &Path,
) -> Result<(String, FloatArray), IoError> {
    let mut npz = NpzReader::new(bytes, path)?;
    let names = npz.names();
    let chosen = preferred
        .iter()
        .find(|p| names.iter().any(|n| n == *p))
        .map(|p| p.to_string())
        .or_else(|| (names.len() == 1).then(|| names[0].clone()));
    let Some(name) = chosen else {
        let wanted = preferred.join(" or ");
        return Err(npy_error(
            path,
            format!(
                "NumPy archive has no array named {wanted} and holds {} arrays ({})",
                names.len(),
                names.join(", ")
            ),
        ));
    };
    let array = npz
        .read(&name)?
        .ok_or_else(|| npy_error(path, format!("NumPy archive array {name} is missing")))?;
    Ok((name, array))
}

/// An opened `.npz` archive whose float arrays are read by name (the
/// cameras of a DTU scan: `world_mat_0`, `scale_mat_0`, ...).
pub(crate) struct NpzReader {
    archive: npyz::npz::NpzArchive<std::io::Cursor<Vec<u8>>>,
    names: Vec<String>,
    path: std::path::PathBuf,
}

impl NpzReader {
    /// Opens the archive held in `bytes` (the contents of `path`).
    pub(crate) fn new(bytes: Vec<u8>, path: &Path) -> Result<Self, IoError> {
        no_panic(
            || {
                let archive =
                    npyz::npz::NpzArchive::new(std::io::Cursor::new(bytes)).map_err(|e| {
                        npy_error(
                            path,
                            format!("NumPy archive (.npz) is truncated or corrupt ({e})"),
                        )
                    })?;
                let mut names: Vec<String> = archive.array_names().map(str::to_string).collect();
                names.sort();
                Ok(Self {
                    archive,
                    names,
                    path: path.to_path_buf(),
                })
            },
            |msg| {
                npy_error(
                    path,
                    format!("NumPy archive is corrupt (decoder failed: {msg})"),
                )
            },
        )
    }

    /// The names of the arrays in the archive, sorted.
    pub(crate) fn names(&self) -> &[String] {
        &self.names
    }

    /// The float32/float64 array `name` as f64 in C order, or `None` if the
    /// archive has no such array.
    pub(crate) fn read(&mut self, name: &str) -> Result<Option<FloatArray>, IoError> {
        if !self.names.iter().any(|n| n == name) {
            return Ok(None);
        }
        let path = self.path.clone();
        let archive = &mut self.archive;
        let corrupt = |e: &dyn std::fmt::Display| {
            npy_error(
                &path,
                format!("NumPy archive array {name} is truncated or corrupt ({e})"),
            )
        };
        // The whole entry in one read, then parsed from memory: npyz reads
        // element by element, which through the inflating, checksumming
        // entry reader cost several times the inflate itself.
        let bytes = no_panic(
            || {
                let file = npyz::npz::file_name_from_array_name(name);
                let mut entry = archive
                    .zip_archive()
                    .by_name(&file)
                    .map_err(|e| corrupt(&e))?;
                // The capacity is only a hint: a corrupt size field cannot make it
                // reserve more than 64 MiB up front.
                let mut bytes = Vec::with_capacity(entry.size().min(1 << 26) as usize);
                entry.read_to_end(&mut bytes).map_err(|e| corrupt(&e))?;
                Ok(bytes)
            },
            |msg| corrupt(&format!("decoder failed: {msg}")),
        )?;
        read_npy_array(&bytes, Some(name), &path).map(Some)
    }
}

/// Writes float64 arrays `(name, shape, C-order values)` as an uncompressed
/// `.npz` archive, as `numpy.savez` does (readable by `numpy.load`).
/// Atomic: the archive is built in memory, then written.
pub(crate) fn write_npz_f64(
    path: &Path,
    arrays: &[(String, Vec<usize>, Vec<f64>)],
) -> Result<(), IoError> {
    use npyz::WriterBuilder;
    for (name, shape, data) in arrays {
        if shape.iter().product::<usize>() != data.len() {
            return Err(IoError::bad_input(
                path,
                format!(
                    "NumPy array {name} of shape {} needs {} values, got {}",
                    shape_text(shape),
                    shape.iter().product::<usize>(),
                    data.len()
                ),
            ));
        }
    }
    let write_err = |error| IoError::Write {
        path: path.to_path_buf(),
        error,
    };
    let mut npz = npyz::npz::NpzWriter::new(std::io::Cursor::new(Vec::new()));
    let options = npyz::zip::write::FileOptions::default()
        .compression_method(npyz::zip::CompressionMethod::Stored);
    for (name, shape, data) in arrays {
        let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
        let mut writer = npz
            .array::<f64>(name, options)
            .and_then(|b| b.default_dtype().shape(&shape).begin_nd())
            .map_err(write_err)?;
        writer.extend(data.iter().copied()).map_err(write_err)?;
        writer.finish().map_err(write_err)?;
    }
    let bytes = npz
        .zip_writer()
        .finish()
        .map_err(|e| write_err(std::io::Error::other(e.to_string())))?
        .into_inner();
    crate::atomic::write_bytes(path, &bytes)
}

/// Writes float32 `.npy` through npyz (little-endian `<f4`, C order). Atomic.
fn write_npy_f32_values(
    path: &Path,
    shape: &[usize],
    values: impl Iterator<Item = f64>,
) -> Result<(), IoError> {
    use npyz::WriterBuilder;
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    write_atomic(path, |w| {
        let mut writer = npyz::WriteOptions::<f32>::new()
            .default_dtype()
            .shape(&shape)
            .writer(w)
            .begin_nd()?;
        writer.extend(values.map(|v| v as f32))?;
        writer.finish()
    })
}

/// Writes a grid as an `H x W` little-endian float32 `.npy` array (C order, NaN
/// kept), readable by `numpy.load`. Atomic.
pub fn write_npy_f32(path: &Path, grid: &Grid<f64>) -> Result<(), IoError> {
    write_npy_f32_values(
        path,
        &[grid.height(), grid.width()],
        grid.as_slice().iter().copied(),
    )
}

/// Writes a normal map as an `H x W x 3` little-endian float32 `.npy` array
/// (camera-frame components as in memory, C order, NaN kept). Atomic.
pub fn write_npy_normals_f32(path: &Path, normals: &NormalMap) -> Result<(), IoError> {
    write_npy_f32_values(
        path,
        &[normals.height(), normals.width(), 3],
        normals.as_slice().iter().flat_map(|n| n.iter().copied()),
    )
}

/// Writes a normal map as an `H x W x 3` little-endian float32 `.npy` array
/// in the file frame `frame` (e.g. [`relief_geom::NormalFrame::OpenGl`], DiLiGenT's x
/// right / y up / z toward the camera), with zeros outside `mask` and where
/// a normal is not finite (DiLiGenT's convention for `Normal_gt`). Atomic.
pub fn write_npy_normals_in_frame(
    path: &Path,
    normals: &NormalMap,
    mask: &relief_geom::Mask,
    frame: relief_geom::NormalFrame,
) -> Result<(), IoError> {
    if normals.size() != mask.size() {
        return Err(IoError::bad_input(
            path,
            format!(
                "normal map is {} x {} but the mask is {} x {}",
                normals.width(),
                normals.height(),
                mask.width(),
                mask.height()
            ),
        ));
    }
    write_npy_f32_values(
        path,
        &[normals.height(), normals.width(), 3],
        normals
            .as_slice()
            .iter()
            .zip(mask.as_slice())
            .flat_map(|(n, &inside)| {
                let v = frame.from_camera(*n);
                if inside && v.iter().all(|c| c.is_finite()) {
                    v
                } else {
                    [0.0; 3]
                }
            }),
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::test_util::temp_dir;
    use std::io::Write;

    #[test]
    fn damaged_npz_entries_are_errors_that_name_the_array() {
        let dir = temp_dir("npz_damage");
        // One data bit flipped: the entry is read to its end, so the zip
        // checksum catches it.
        let path = dir.join("flip.npz");
        let values = vec![1.0, 2.0, 3.0, 4.0];
        write_npz_f64(&path, &[("depth".into(), vec![2, 2], values)]).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        let at = bytes
            .windows(8)
            .position(|w| w == 1.0f64.to_le_bytes())
            .unwrap();
        bytes[at] ^= 0x01;
        std::fs::write(&path, &bytes).unwrap();
        let e = crate::read_depth(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("NumPy archive array depth is truncated or corrupt")
                && e.contains("checksum"),
            "{e}"
        );
        // An entry that is not a .npy file.
        let path = dir.join("garbage.npz");
        let mut zip = npyz::zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        zip.start_file("depth.npy", npyz::zip::write::FileOptions::default())
            .unwrap();
        zip.write_all(b"not a NumPy array").unwrap();
        std::fs::write(&path, zip.finish().unwrap().into_inner()).unwrap();
        let e = crate::read_depth(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("NumPy archive array depth has a missing or corrupt header"),
            "{e}"
        );
        assert!(e.ends_with("garbage.npz"), "{e}");
    }

    #[test]
    fn fortran_order_comes_back_in_c_order() {
        // 70 x 45 (blocks of 32 with ragged edges): element (r, c) stored at
        // c * 70 + r. The 2-D block transpose equals the general path, which
        // [70, 45, 1] takes with the same memory layout.
        let (rows, cols) = (70, 45);
        let fortran: Vec<f64> = (0..rows * cols)
            .map(|i| ((i % rows) * 1000 + i / rows) as f64)
            .collect();
        let c = fortran_to_c(&[rows, cols], fortran.clone());
        for r in 0..rows {
            for col in 0..cols {
                assert_eq!(c[r * cols + col], (r * 1000 + col) as f64);
            }
        }
        assert_eq!(fortran_to_c(&[rows, cols, 1], fortran), c);
        // Through a file, as NumPy writes np.asfortranarray.
        let dir = temp_dir("npy_fortran");
        let path = dir.join("f.npy");
        let data: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(&path, npy_bytes("<f8", true, &[2, 3], &data)).unwrap();
        let a = read_npy_bytes(&std::fs::read(&path).unwrap(), &path).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    /// Bytes of a `.npy` file with a given descr, order and shape and raw data:
    /// the header written by npyz (`write_header_only`), then `data` as is,
    /// so that a test can store dtypes and orders relief never writes.
    pub(crate) fn npy_bytes(descr: &str, fortran: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
        use npyz::WriterBuilder;
        let type_str: npyz::TypeStr = descr.parse().unwrap();
        let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
        let order = if fortran { Order::Fortran } else { Order::C };
        let mut out = npyz::WriteOptions::new_header_only()
            .dtype(DType::Plain(type_str))
            .shape(&shape)
            .order(order)
            .writer(Vec::new())
            .write_header_only()
            .unwrap();
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn written_headers_are_aligned_little_endian_f4_c_order() {
        let dir = temp_dir("npy-header");
        let path = dir.join("h.npy");
        write_npy_array_f32(&path, &[5, 7, 3], &[0.5; 105]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        let len = match bytes[6] {
            1 => u16::from_le_bytes([bytes[8], bytes[9]]) as usize + 10,
            _ => u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize + 12,
        };
        assert_eq!(len % 64, 0, "numpy aligns the data to 64 bytes");
        let text = String::from_utf8_lossy(&bytes[..len]);
        assert!(text.contains("'descr': '<f4'"), "{text}");
        assert!(text.contains("'fortran_order': False"), "{text}");
        // npyz writes the tuple with a trailing comma, `(5, 7, 3, )`, which
        // NumPy's literal parser reads as (5, 7, 3).
        assert!(text.contains("'shape': (5, 7, 3, )"), "{text}");
        assert_eq!(bytes.len(), len + 105 * 4);
        assert_eq!(&bytes[len..len + 4], &0.5f32.to_le_bytes());
    }

    #[test]
    fn write_then_read_f32_grid() {
        let dir = temp_dir("npy-write");
        let path = dir.join("d.npy");
        let g = Grid::from_vec(3, 2, vec![1.0, f64::NAN, -2.5, 0.1, 1e10, 7.0]).unwrap();
        write_npy_f32(&path, &g).unwrap();
        let a = read_npy_bytes(&std::fs::read(&path).unwrap(), &path).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        for (x, y) in a.data.iter().zip(g.as_slice()) {
            assert!((x.is_nan() && y.is_nan()) || *x == (*y as f32) as f64);
        }
        let n = Grid::filled(2, 1, [0.5, -0.25, 1.0]);
        write_npy_normals_f32(&path, &n).unwrap();
        let a = read_npy_bytes(&std::fs::read(&path).unwrap(), &path).unwrap();
        assert_eq!(a.shape, vec![1, 2, 3]);
        assert_eq!(a.data, vec![0.5, -0.25, 1.0, 0.5, -0.25, 1.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn fortran_order_is_transposed() {
        // C-order array [[1, 2, 3], [4, 5, 6]] stored in Fortran order.
        let vals: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let bytes = npy_bytes("<f8", true, &[2, 3], &vals);
        let a = read_npy_bytes(&bytes, Path::new("f.npy")).unwrap();
        assert_eq!(a.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn truncated_and_wrong_dtype_error() {
        let p = Path::new("bad.npy");
        let bytes = npy_bytes("<f4", false, &[100, 100], &[0; 16]);
        let err = read_npy_bytes(&bytes, p).unwrap_err().to_string();
        assert!(err.starts_with("NumPy file is truncated"), "{err}");
        assert!(err.ends_with("bad.npy"));
        let bytes = npy_bytes("<i4", false, &[1, 1], &[0; 4]);
        let err = read_npy_bytes(&bytes, p).unwrap_err().to_string();
        assert!(
            err.contains("dtype <i4") && err.contains("float32 or float64"),
            "{err}"
        );
        let err = read_npy_bytes(b"\x93NUMPY garbage", p)
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("NumPy header"), "{err}");
    }
}
