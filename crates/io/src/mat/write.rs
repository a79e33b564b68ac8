//! Writing level-5 MAT-files: double and logical arrays, plain or in
//! `miCOMPRESSED` elements, one or several variables per file.

use std::io::Write;
use std::path::Path;

use flate2::write::ZlibEncoder;
use flate2::Compression;

use super::*;
use crate::atomic::write_atomic;

/// Appends one data element (full or small format, padded to 8 bytes).
pub(super) fn push_element(out: &mut Vec<u8>, ty: u32, data: &[u8]) {
    if data.len() <= 4 {
        out.extend_from_slice(&(ty | (data.len() as u32) << 16).to_le_bytes());
        out.extend_from_slice(data);
        out.resize(out.len() + 4 - data.len(), 0);
    } else {
        out.extend_from_slice(&ty.to_le_bytes());
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        out.resize(out.len().next_multiple_of(8), 0);
    }
}

/// The 128-byte level-5 header, little-endian.
pub(super) fn header_bytes() -> Vec<u8> {
    let text = format!(
        "MATLAB 5.0 MAT-file, Platform: {}, Created by: relief-io {}",
        std::env::consts::OS,
        env!("CARGO_PKG_VERSION")
    );
    let mut h = text.into_bytes();
    h.truncate(116);
    h.resize(116, b' ');
    h.extend_from_slice(&[0; 8]); // no subsystem data
    h.extend_from_slice(&0x0100u16.to_le_bytes());
    h.extend_from_slice(b"IM");
    h
}

/// The values of one variable for [`write_mat_v5_vars`], in MATLAB's
/// column-major order (see [`MatArray::data`]).
#[derive(Clone, Copy, Debug)]
pub enum MatData<'a> {
    /// A double array (`mxDOUBLE_CLASS`, stored as `miDOUBLE`).
    Double(&'a [f64]),
    /// A logical array, as MATLAB stores one (`mxUINT8_CLASS` with the
    /// logical flag, stored as `miUINT8` 0 / 1); [`read_mat_array`] reads it
    /// as 0.0 / 1.0 and `scipy.io.loadmat` as a bool array.
    Logical(&'a [bool]),
}

impl MatData<'_> {
    fn len(&self) -> usize {
        match self {
            MatData::Double(v) => v.len(),
            MatData::Logical(v) => v.len(),
        }
    }

    /// Bytes per value as stored.
    fn value_size(&self) -> usize {
        match self {
            MatData::Double(_) => 8,
            MatData::Logical(_) => 1,
        }
    }
}

/// The bytes of one `miMATRIX` element, tag included.
fn matrix_element(name: &str, dims: &[usize], data: MatData<'_>) -> Vec<u8> {
    let (class_flags, data_ty, raw): (u32, u32, Vec<u8>) = match data {
        MatData::Double(v) => (
            MX_DOUBLE_CLASS as u32,
            MI_DOUBLE,
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ),
        MatData::Logical(v) => (
            MX_UINT8_CLASS as u32 | FLAG_LOGICAL,
            MI_UINT8,
            v.iter().map(|&b| b as u8).collect(),
        ),
    };
    let mut body = Vec::with_capacity(64 + name.len() + 4 * dims.len() + raw.len());
    let mut flags = [0u8; 8];
    flags[..4].copy_from_slice(&class_flags.to_le_bytes());
    push_element(&mut body, MI_UINT32, &flags);
    let dims_bytes: Vec<u8> = dims
        .iter()
        .flat_map(|&d| (d as i32).to_le_bytes())
        .collect();
    // Dimensions always in the full format, as MATLAB writes them.
    body.extend_from_slice(&MI_INT32.to_le_bytes());
    body.extend_from_slice(&(dims_bytes.len() as u32).to_le_bytes());
    body.extend_from_slice(&dims_bytes);
    body.resize(body.len().next_multiple_of(8), 0);
    push_element(&mut body, MI_INT8, name.as_bytes());
    if raw.len() <= 4 && !raw.is_empty() {
        push_element(&mut body, data_ty, &raw);
    } else {
        body.extend_from_slice(&data_ty.to_le_bytes());
        body.extend_from_slice(&(raw.len() as u32).to_le_bytes());
        body.extend_from_slice(&raw);
        body.resize(body.len().next_multiple_of(8), 0);
    }
    let mut out = Vec::with_capacity(8 + body.len());
    out.extend_from_slice(&MI_MATRIX.to_le_bytes());
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Writes one double array `name` of dimensions `dims` as a level-5
/// MAT-file (little-endian), readable by MATLAB's `load` and
/// `scipy.io.loadmat`; `compress` wraps it in a zlib `miCOMPRESSED` element
/// (MATLAB's `-v7`), else it is stored plain (`-v6`). Atomic.
///
/// `data_col_major` holds the values in MATLAB's column-major order (see
/// [`MatArray::data`]); `dims` with fewer than 2 entries are padded with 1s.
/// Errors: a name that is not a MATLAB identifier (a letter, then letters,
/// digits or `_`, at most 63), dimensions whose product is not the data's
/// length, or a variable over the format's 4 GiB.
pub fn write_mat_v5(
    path: &Path,
    name: &str,
    dims: &[usize],
    data_col_major: &[f64],
    compress: bool,
) -> Result<(), IoError> {
    write_mat_v5_vars(
        path,
        &[(name, dims, MatData::Double(data_col_major))],
        compress,
    )
}

/// Writes several variables `(name, dims, data)` into one level-5 MAT-file,
/// in the order given, as MATLAB's `save(f, 'a', 'b', ...)` does (DTU's
/// `ObsMask` files hold `ObsMask`, `BB` and `Res`). Each variable is checked
/// and encoded as in [`write_mat_v5`] (with `compress`, each in its own
/// `miCOMPRESSED` element); a name given twice is an error. Atomic.
pub fn write_mat_v5_vars(
    path: &Path,
    vars: &[(&str, &[usize], MatData<'_>)],
    compress: bool,
) -> Result<(), IoError> {
    let mut payload = Vec::new();
    for (i, &(name, dims, data)) in vars.iter().enumerate() {
        let valid_name = name.len() <= MAX_NAME_LEN
            && name.starts_with(|c: char| c.is_ascii_alphabetic())
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid_name {
            return Err(IoError::bad_input(
                path,
                format!(
                    "MAT-file variable name {name:?} is not a MATLAB name (a letter, then \
                     letters, digits or _, at most {MAX_NAME_LEN})"
                ),
            ));
        }
        if vars[..i].iter().any(|v| v.0 == name) {
            return Err(IoError::bad_input(
                path,
                format!("MAT-file variable {name} is given twice"),
            ));
        }
        let mut dims = dims.to_vec();
        while dims.len() < 2 {
            dims.push(1);
        }
        let count = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
        if count != Some(data.len()) {
            return Err(IoError::bad_input(
                path,
                format!(
                    "MAT-file array of dimensions {dims:?} needs their product of values, got {}",
                    data.len()
                ),
            ));
        }
        let too_large = dims.iter().any(|&d| d > i32::MAX as usize)
            || data.len() > (u32::MAX as usize - 1024 - 4 * dims.len()) / data.value_size();
        if too_large {
            return Err(IoError::bad_input(
                path,
                format!("MAT-file array of dimensions {dims:?} is too large for a level-5 file"),
            ));
        }
        let element = matrix_element(name, &dims, data);
        if compress {
            let mut encoder = ZlibEncoder::new(Vec::new(), Compression::default());
            let compressed = encoder
                .write_all(&element)
                .and_then(|()| encoder.finish())
                .map_err(|error| IoError::Write {
                    path: path.to_path_buf(),
                    error,
                })?;
            payload.extend_from_slice(&MI_COMPRESSED.to_le_bytes());
            payload.extend_from_slice(&(compressed.len() as u32).to_le_bytes());
            payload.extend_from_slice(&compressed);
        } else {
            payload.extend_from_slice(&element);
        }
    }
    let header = header_bytes();
    write_atomic(path, |w| {
        w.write_all(&header)?;
        w.write_all(&payload)
    })
}
