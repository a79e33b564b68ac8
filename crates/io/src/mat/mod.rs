//! MATLAB level-5 MAT-files (written by MATLAB's `save` as `-v6` or `-v7`,
//! and by `scipy.io.savemat`): reading one real numeric array, writing
//! double and logical arrays, one or several per file.
//!
//! The layout follows MathWorks' "MAT-File Format" (level 5): a 128-byte
//! header (116 bytes of text, an 8-byte subsystem offset, version `0x0100`
//! and the endian indicator `IM`), then data elements, each an 8-byte tag
//! (type, byte count) and its data padded to 8 bytes. A tag whose upper 16
//! bits are non-zero is a small data element: type and count packed in 4
//! bytes, up to 4 bytes of data in the other 4. `miCOMPRESSED` elements hold
//! a zlib stream of one `miMATRIX` element and are not padded.

//!
//! [`read`] parses a file into a [`MatArray`]; [`write`] encodes double and
//! logical arrays. Both share the format's constants below.

use std::path::Path;

use crate::IoError;

mod read;
mod write;

pub use read::read_mat_array;
pub(crate) use read::{is_v73, parse_mat};
pub use write::{write_mat_v5, write_mat_v5_vars, MatData};

pub(super) const HEADER_LEN: usize = 128;
/// The HDF5 superblock signature; MATLAB v7.3 files carry it at offset 512
/// (after a 512-byte user block holding the MAT-file header text).
pub(super) const HDF5_SIGNATURE: [u8; 8] = *b"\x89HDF\r\n\x1a\n";
pub(super) const HDF5_USER_BLOCK: usize = 512;

// Data types of the element tags (MAT-File Format, table 1-1).
pub(super) const MI_INT8: u32 = 1;
pub(super) const MI_UINT8: u32 = 2;
pub(super) const MI_INT16: u32 = 3;
pub(super) const MI_UINT16: u32 = 4;
pub(super) const MI_INT32: u32 = 5;
pub(super) const MI_UINT32: u32 = 6;
pub(super) const MI_SINGLE: u32 = 7;
pub(super) const MI_DOUBLE: u32 = 9;
pub(super) const MI_INT64: u32 = 12;
pub(super) const MI_UINT64: u32 = 13;
pub(super) const MI_MATRIX: u32 = 14;
pub(super) const MI_COMPRESSED: u32 = 15;

// Array classes (MAT-File Format, table 1-3).
pub(super) const MX_DOUBLE_CLASS: u8 = 6;
pub(super) const MX_SPARSE_CLASS: u8 = 5;
pub(super) const MX_UINT8_CLASS: u8 = 9;
/// Array-flag bits (of the first flags word).
pub(super) const FLAG_COMPLEX: u32 = 0x0800;
pub(super) const FLAG_LOGICAL: u32 = 0x0200;

/// MATLAB's `namelengthmax`.
pub(super) const MAX_NAME_LEN: usize = 63;

/// A real numeric array read from a MAT-file, converted to f64.
#[derive(Clone, Debug, PartialEq)]
pub struct MatArray {
    /// The variable's name.
    pub name: String,
    /// The dimensions as MATLAB stores them (at least 2: rows, columns, ...).
    pub dims: Vec<usize>,
    /// The values in MATLAB's column-major order: element `(r, c, k)` of an
    /// `R x C x K` array is `data[r + R * (c + C * k)]`.
    pub data: Vec<f64>,
}

impl MatArray {
    /// Dimension `i`, 1 beyond the stored ones (as MATLAB's `size(a, i)`).
    pub fn dim(&self, i: usize) -> usize {
        self.dims.get(i).copied().unwrap_or(1)
    }

    /// Element `(r, c, k)` (zero-based row, column and page) of an array of
    /// at most 3 dimensions, or of the first 3 of more.
    ///
    /// # Panics
    ///
    /// If an index is out of range for its dimension.
    pub fn at3(&self, r: usize, c: usize, k: usize) -> f64 {
        let (rows, cols, pages) = (self.dim(0), self.dim(1), self.dim(2));
        assert!(
            r < rows && c < cols && k < pages,
            "index ({r}, {c}, {k}) out of range for a {rows} x {cols} x {pages} array"
        );
        self.data[r + rows * (c + cols * k)]
    }
}

pub(super) fn mat_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Mat {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}

#[cfg(test)]
mod tests;
