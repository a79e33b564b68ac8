//! NumPy files written by NumPy itself (`tests/data/numpy_*`, provenance in
//! `tests/data/README.md`) read through relief's public readers, and
//! relief's `.npy` writer compared with NumPy's bytes for the same array.

use std::path::{Path, PathBuf};

use relief_io::{read_depth, read_npy_array_f32, write_npy_array_f32};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The data section of a `.npy` file (after its version 1 or 2 header).
fn data_section(bytes: &[u8]) -> &[u8] {
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header_end = match bytes[6] {
        1 => 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize,
        _ => 12 + u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
    };
    &bytes[header_end..]
}

/// `(arange(18, float32) * 0.25 - 2).reshape(2, 3, 3)` with `[1, 2, 0]` NaN.
fn golden_f4() -> Vec<f32> {
    let mut v: Vec<f32> = (0..18).map(|i| i as f32 * 0.25 - 2.0).collect();
    v[9 + 6] = f32::NAN;
    v
}

#[test]
fn reads_numpy_float32_c_order() {
    let (shape, values) = read_npy_array_f32(&data("numpy_f4_c.npy")).unwrap();
    assert_eq!(shape, vec![2, 3, 3]);
    let want = golden_f4();
    assert_eq!(values.len(), want.len());
    for (i, (got, want)) in values.iter().zip(&want).enumerate() {
        // Exact: 0.25 steps are representable, and NaN stays NaN.
        assert!(
            (got.is_nan() && want.is_nan()) || got == want,
            "{i}: {got} vs {want}"
        );
    }
}

#[test]
fn reads_numpy_fortran_and_big_endian_float64() {
    // np.asfortranarray((arange(12) * 1.5 - 4).reshape(3, 4)): read back in
    // C order, element (r, c) = (4 r + c) * 1.5 - 4.
    let (shape, values) = read_npy_array_f32(&data("numpy_f8_fortran.npy")).unwrap();
    assert_eq!(shape, vec![3, 4]);
    let want: Vec<f32> = (0..12).map(|i| i as f32 * 1.5 - 4.0).collect();
    assert_eq!(values, want);
    // (arange(4, dtype='>f8') + 0.5).reshape(2, 2).
    let (shape, values) = read_npy_array_f32(&data("numpy_f8_big.npy")).unwrap();
    assert_eq!(shape, vec![2, 2]);
    assert_eq!(values, vec![0.5, 1.5, 2.5, 3.5]);
}

#[test]
fn reads_numpy_savez_compressed_depth() {
    // savez_compressed(depth=(arange(6, float32) * 0.5 + 1).reshape(2, 3)).
    let depth = read_depth(&data("numpy_depth_compressed.npz")).unwrap();
    assert_eq!((depth.width(), depth.height()), (3, 2));
    let want: Vec<f64> = (0..6).map(|i| i as f64 * 0.5 + 1.0).collect();
    assert_eq!(depth.as_slice(), want.as_slice());
}

#[test]
fn written_npy_holds_numpys_bytes_and_reads_back() {
    let dir = std::env::temp_dir().join(format!("relief-io-numpy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ours.npy");
    write_npy_array_f32(&path, &[2, 3, 3], &golden_f4()).unwrap();
    let ours = std::fs::read(&path).unwrap();
    let numpys = std::fs::read(data("numpy_f4_c.npy")).unwrap();
    // The headers differ in spacing only (npyz writes `(2, 3, 3, )`); the
    // data, little-endian float32 in C order, are byte for byte NumPy's.
    assert_eq!(data_section(&ours), data_section(&numpys));
    let header_len = ours.len() - data_section(&ours).len();
    assert_eq!(header_len % 64, 0, "NumPy aligns the data to 64 bytes");
    let (shape, values) = read_npy_array_f32(&path).unwrap();
    assert_eq!(shape, vec![2, 3, 3]);
    assert_eq!(values.len(), 18);
    assert!(values[15].is_nan() && values[0] == -2.0 && values[17] == 2.25);
    std::fs::remove_dir_all(&dir).unwrap();
}
