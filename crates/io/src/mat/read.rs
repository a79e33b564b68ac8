//! Reading level-5 MAT-files: the header, data elements (small, full and
//! `miCOMPRESSED`), one real numeric array converted to f64.

use std::io::Read;
use std::path::Path;

use flate2::read::ZlibDecoder;

use super::*;
use crate::error::read_bytes;

/// Reads one real numeric array from a level-5 MAT-file (MATLAB `-v6` or
/// `-v7`, compressed or not, little-endian).
///
/// With `name = None` the first numeric array is returned (char, cell,
/// struct and other arrays are skipped); with `Some(name)` the variable of
/// that name, and an error listing the variables present if there is none.
/// The classes double, single, int8 ... uint64 and logical are converted to
/// f64 whatever type the data is stored as.
///
/// Errors: a MATLAB v7.3 (HDF5) file (MATLAB's `save(..., '-v7')` re-saves
/// it readably), a big-endian or v4 file, a truncated or corrupt file, a
/// complex or sparse array.
pub fn read_mat_array(path: &Path, name: Option<&str>) -> Result<MatArray, IoError> {
    let bytes = read_bytes(path)?;
    parse_mat(&bytes, name, path)
}

/// Whether the bytes are a MATLAB v7.3 (HDF5) file.
pub(crate) fn is_v73(bytes: &[u8]) -> bool {
    bytes.starts_with(b"MATLAB 7.3")
        || bytes.starts_with(&HDF5_SIGNATURE)
        || bytes.get(HDF5_USER_BLOCK..HDF5_USER_BLOCK + 8) == Some(&HDF5_SIGNATURE[..])
}

fn check_header(bytes: &[u8], path: &Path) -> Result<(), IoError> {
    if is_v73(bytes) {
        return Err(mat_error(
            path,
            "MAT-file is MATLAB v7.3 (HDF5), which relief does not read; re-save it in MATLAB \
             with save(..., '-v7'), or give the normals as Normal_gt.png",
        ));
    }
    if bytes.len() < HEADER_LEN {
        return Err(mat_error(
            path,
            format!(
                "MAT-file is truncated ({} bytes, shorter than the {HEADER_LEN}-byte header)",
                bytes.len()
            ),
        ));
    }
    match &bytes[126..128] {
        b"IM" => {}
        b"MI" => {
            return Err(mat_error(
                path,
                "MAT-file is big-endian, which relief does not read; re-save it on a \
                 little-endian machine",
            ))
        }
        _ => {
            return Err(mat_error(
                path,
                "MAT-file header missing (not a MATLAB level-5 file; v4 files are not supported)",
            ))
        }
    }
    let version = u16::from_le_bytes([bytes[124], bytes[125]]);
    if version != 0x0100 {
        return Err(mat_error(
            path,
            format!("MAT-file has version 0x{version:04x}; a level-5 file has 0x0100"),
        ));
    }
    Ok(())
}

/// One data element: its type, data, and where the next element starts.
struct Element<'a> {
    ty: u32,
    data: &'a [u8],
    next: usize,
}

/// Reads the element whose tag starts at `pos` in `buf`. `base` is the
/// offset of `buf` in the file, for messages. Padding after the data is
/// skipped (except for compressed elements) even if the buffer ends first.
fn element<'a>(
    buf: &'a [u8],
    pos: usize,
    base: usize,
    path: &Path,
) -> Result<Element<'a>, IoError> {
    let truncated = |what: String| mat_error(path, format!("MAT-file is truncated ({what})"));
    let tag = buf.get(pos..pos + 8).ok_or_else(|| {
        truncated(format!(
            "a data element at byte {} needs an 8-byte tag, {} bytes left",
            base + pos,
            buf.len().saturating_sub(pos)
        ))
    })?;
    let word = u32::from_le_bytes([tag[0], tag[1], tag[2], tag[3]]);
    if word >> 16 != 0 {
        // Small data element: count in the upper 16 bits, data in bytes 4..8.
        let (ty, count) = (word & 0xffff, (word >> 16) as usize);
        if count > 4 {
            return Err(mat_error(
                path,
                format!(
                    "MAT-file is corrupt (small data element at byte {} claims {count} bytes)",
                    base + pos
                ),
            ));
        }
        return Ok(Element {
            ty,
            data: &buf[pos + 4..pos + 4 + count],
            next: pos + 8,
        });
    }
    let count = u32::from_le_bytes([tag[4], tag[5], tag[6], tag[7]]) as usize;
    let start = pos + 8;
    let data = buf.get(start..start + count).ok_or_else(|| {
        truncated(format!(
            "a data element at byte {} needs {count} bytes, {} left",
            base + pos,
            buf.len() - start
        ))
    })?;
    let end = start + count;
    let next = if word == MI_COMPRESSED {
        end
    } else {
        end.next_multiple_of(8).min(buf.len().max(end))
    };
    Ok(Element {
        ty: word,
        data,
        next,
    })
}

/// The size in bytes of a numeric storage type.
fn type_size(ty: u32) -> Option<usize> {
    match ty {
        MI_INT8 | MI_UINT8 => Some(1),
        MI_INT16 | MI_UINT16 => Some(2),
        MI_INT32 | MI_UINT32 | MI_SINGLE => Some(4),
        MI_DOUBLE | MI_INT64 | MI_UINT64 => Some(8),
        _ => None,
    }
}

/// Converts `count` stored values of type `ty` to f64.
fn to_f64(ty: u32, data: &[u8], count: usize) -> Vec<f64> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            data.chunks_exact($n)
                .take(count)
                .map(|c| <$t>::from_le_bytes(c.try_into().expect("chunk size")) as f64)
                .collect()
        };
    }
    match ty {
        MI_INT8 => conv!(i8, 1),
        MI_UINT8 => conv!(u8, 1),
        MI_INT16 => conv!(i16, 2),
        MI_UINT16 => conv!(u16, 2),
        MI_INT32 => conv!(i32, 4),
        MI_UINT32 => conv!(u32, 4),
        MI_SINGLE => conv!(f32, 4),
        MI_DOUBLE => conv!(f64, 8),
        MI_INT64 => conv!(i64, 8),
        MI_UINT64 => conv!(u64, 8),
        _ => unreachable!("checked by type_size"),
    }
}

fn class_name(class: u8, logical: bool) -> &'static str {
    match class {
        _ if logical => "logical",
        1 => "cell",
        2 => "struct",
        3 => "object",
        4 => "char",
        5 => "sparse",
        6 => "double",
        7 => "single",
        8 => "int8",
        9 => "uint8",
        10 => "int16",
        11 => "uint16",
        12 => "int32",
        13 => "uint32",
        14 => "int64",
        15 => "uint64",
        16 => "function handle",
        17 => "opaque",
        _ => "unknown class",
    }
}

/// The header of one `miMATRIX` element, and where its data starts.
struct Matrix<'a> {
    class: u8,
    flags: u32,
    dims: Vec<usize>,
    name: String,
    /// The matrix body (after its tag) and the offset of the real part.
    body: &'a [u8],
    rest: usize,
    base: usize,
}

impl Matrix<'_> {
    fn is_numeric(&self) -> bool {
        (MX_DOUBLE_CLASS..=15).contains(&self.class)
    }

    fn describe(&self) -> String {
        let dims: Vec<String> = self.dims.iter().map(|d| d.to_string()).collect();
        let kind = class_name(self.class, self.flags & FLAG_LOGICAL != 0);
        let complex = if self.flags & FLAG_COMPLEX != 0 {
            "complex "
        } else {
            ""
        };
        if dims.is_empty() {
            format!("{} ({complex}{kind})", self.name)
        } else {
            format!("{} ({complex}{kind} {})", self.name, dims.join("x"))
        }
    }
}

/// Parses the array flags, dimensions and name of a matrix body.
fn matrix_header<'a>(body: &'a [u8], base: usize, path: &Path) -> Result<Matrix<'a>, IoError> {
    let flags_el = element(body, 0, base, path)?;
    if flags_el.ty != MI_UINT32 || flags_el.data.len() < 8 {
        return Err(mat_error(
            path,
            format!("MAT-file is corrupt (array flags missing in the variable at byte {base})"),
        ));
    }
    let f = flags_el.data;
    let flags = u32::from_le_bytes([f[0], f[1], f[2], f[3]]);
    let class = (flags & 0xff) as u8;
    let mut m = Matrix {
        class,
        flags,
        dims: Vec::new(),
        name: String::new(),
        body,
        rest: flags_el.next,
        base,
    };
    if !(1..=15).contains(&class) {
        // Function handles and opaque objects (strings, tables) have another
        // layout; they are only listed, unnamed.
        m.name = "?".to_string();
        return Ok(m);
    }
    let dims_el = element(body, m.rest, base, path)?;
    if dims_el.ty != MI_INT32 || dims_el.data.len() % 4 != 0 {
        return Err(mat_error(
            path,
            format!("MAT-file is corrupt (dimensions missing in the variable at byte {base})"),
        ));
    }
    for c in dims_el.data.chunks_exact(4) {
        let d = i32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let d = usize::try_from(d).map_err(|_| {
            mat_error(
                path,
                format!(
                    "MAT-file is corrupt (negative dimension {d} in the variable at byte {base})"
                ),
            )
        })?;
        m.dims.push(d);
    }
    let name_el = element(body, dims_el.next, base, path)?;
    if name_el.ty != MI_INT8 && name_el.ty != MI_UINT8 {
        return Err(mat_error(
            path,
            format!("MAT-file is corrupt (array name missing in the variable at byte {base})"),
        ));
    }
    m.name = String::from_utf8_lossy(name_el.data).into_owned();
    m.rest = name_el.next;
    Ok(m)
}

/// Reads the real part of a numeric matrix.
fn matrix_data(m: &Matrix<'_>, path: &Path) -> Result<MatArray, IoError> {
    let name = &m.name;
    if m.flags & FLAG_COMPLEX != 0 {
        return Err(mat_error(
            path,
            format!("MAT-file variable {name} is complex; relief reads real arrays only"),
        ));
    }
    let count = m
        .dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|n| n.checked_mul(8).is_some())
        .ok_or_else(|| {
            mat_error(
                path,
                format!(
                    "MAT-file variable {name} has impossible dimensions {:?}",
                    m.dims
                ),
            )
        })?;
    let real = element(m.body, m.rest, m.base, path)?;
    let Some(size) = type_size(real.ty) else {
        return Err(mat_error(
            path,
            format!(
                "MAT-file is corrupt (variable {name} stores its data as type {})",
                real.ty
            ),
        ));
    };
    if real.data.len() < count * size {
        return Err(mat_error(
            path,
            format!(
                "MAT-file is truncated or corrupt (variable {name} of {} values holds {} bytes of \
                 data, needs {})",
                count,
                real.data.len(),
                count * size
            ),
        ));
    }
    Ok(MatArray {
        name: name.clone(),
        dims: m.dims.clone(),
        data: to_f64(real.ty, real.data, count),
    })
}

fn decompress(data: &[u8], at: usize, path: &Path) -> Result<Vec<u8>, IoError> {
    let mut out = Vec::new();
    ZlibDecoder::new(data).read_to_end(&mut out).map_err(|e| {
        mat_error(
            path,
            format!(
                "MAT-file is truncated or corrupt (the compressed variable at byte {at} does not \
                 decompress: {e})"
            ),
        )
    })?;
    Ok(out)
}

/// Parses the bytes of a MAT-file.
pub(crate) fn parse_mat(
    bytes: &[u8],
    name: Option<&str>,
    path: &Path,
) -> Result<MatArray, IoError> {
    check_header(bytes, path)?;
    let mut seen: Vec<String> = Vec::new();
    let mut pos = HEADER_LEN;
    while pos < bytes.len() {
        if bytes.len() - pos < 8 && bytes[pos..].iter().all(|&b| b == 0) {
            break; // trailing padding
        }
        let el = element(bytes, pos, 0, path)?;
        let decompressed;
        let (body, base) = match el.ty {
            MI_MATRIX => (el.data, pos + 8),
            MI_COMPRESSED => {
                decompressed = decompress(el.data, pos, path)?;
                let inner = element(&decompressed, 0, 0, path).map_err(|_| {
                    mat_error(
                        path,
                        format!(
                            "MAT-file is truncated or corrupt (the compressed variable at byte \
                             {pos} holds no complete data element)"
                        ),
                    )
                })?;
                if inner.ty != MI_MATRIX {
                    pos = el.next;
                    continue;
                }
                (inner.data, pos)
            }
            _ => {
                pos = el.next;
                continue;
            }
        };
        if !body.is_empty() {
            let m = matrix_header(body, base, path)?;
            let wanted = match name {
                Some(n) => m.name == n,
                None => m.is_numeric(),
            };
            if wanted {
                if m.class == MX_SPARSE_CLASS || !m.is_numeric() {
                    return Err(mat_error(
                        path,
                        format!(
                            "MAT-file variable {} is not a full numeric array",
                            m.describe()
                        ),
                    ));
                }
                return matrix_data(&m, path);
            }
            seen.push(m.describe());
        }
        pos = el.next;
    }
    let holds = if seen.is_empty() {
        "it holds no variables".to_string()
    } else {
        format!("it holds {}", seen.join(", "))
    };
    Err(mat_error(
        path,
        match name {
            Some(n) => format!("MAT-file has no variable named {n} ({holds})"),
            None => format!("MAT-file holds no numeric array ({holds})"),
        },
    ))
}
