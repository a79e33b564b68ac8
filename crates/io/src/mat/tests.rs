//! The MAT-file reader and writer: scipy goldens, round trips, hand-built
//! elements of classes the writer does not produce, and bad files.

use super::read::*;
use super::write::*;
use super::*;
use crate::test_util::temp_dir;

fn sample(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (i as f64 * 0.37).sin() * 10f64.powi(i as i32 % 7 - 3))
        .collect()
}

/// A matrix element of any class and storage type, for files MATLAB
/// writes but [`write_mat_v5`] does not.
fn element_bytes(
    class: u8,
    flags: u32,
    dims: &[i32],
    name: &str,
    parts: &[(u32, &[u8])],
) -> Vec<u8> {
    let mut body = Vec::new();
    let mut f = [0u8; 8];
    f[..4].copy_from_slice(&(class as u32 | flags).to_le_bytes());
    push_element(&mut body, MI_UINT32, &f);
    let d: Vec<u8> = dims.iter().flat_map(|d| d.to_le_bytes()).collect();
    push_element(&mut body, MI_INT32, &d);
    push_element(&mut body, MI_INT8, name.as_bytes());
    for (ty, data) in parts {
        push_element(&mut body, *ty, data);
    }
    let mut out = MI_MATRIX.to_le_bytes().to_vec();
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

fn file_of(elements: &[Vec<u8>]) -> Vec<u8> {
    let mut out = header_bytes();
    for e in elements {
        out.extend_from_slice(e);
    }
    out
}

#[test]
fn reads_scipy_goldens() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    // a = (arange(12) * 1.25 - 7).reshape((2, 3, 2)), in column-major order.
    let expected: Vec<f64> = [0, 6, 2, 8, 4, 10, 1, 7, 3, 9, 5, 11]
        .iter()
        .map(|&i| i as f64 * 1.25 - 7.0)
        .collect();
    for file in ["scipy_v5_compressed.mat", "scipy_v5_plain.mat"] {
        let path = data.join(file);
        let a = read_mat_array(&path, Some("Normal_gt")).unwrap();
        assert_eq!(a.dims, vec![2, 3, 2], "{file}");
        assert_eq!(a.data, expected, "{file}");
        assert_eq!(a.at3(1, 2, 0), 10.0 * 1.25 - 7.0); // a[1, 2, 0]
                                                       // The first numeric array, past the char array `label`.
        assert_eq!(read_mat_array(&path, None).unwrap(), a);
        let i16s = read_mat_array(&path, Some("i16")).unwrap();
        assert_eq!((i16s.dims, i16s.data), (vec![1, 2], vec![-3.0, 7.0]));
    }
}

#[test]
fn header_layout() {
    let h = header_bytes();
    assert_eq!(h.len(), 128);
    assert!(h.starts_with(b"MATLAB 5.0 MAT-file"));
    assert_eq!(&h[124..128], b"\x00\x01IM");
}

#[test]
fn round_trip_3d_compressed_and_plain() {
    let dir = temp_dir("mat-round-trip");
    let data = sample(2 * 3 * 4);
    for compress in [false, true] {
        let path = dir.join(format!("a{compress}.mat"));
        write_mat_v5(&path, "Normal_gt", &[2, 3, 4], &data, compress).unwrap();
        let a = read_mat_array(&path, Some("Normal_gt")).unwrap();
        assert_eq!(a.name, "Normal_gt");
        assert_eq!(a.dims, vec![2, 3, 4]);
        assert_eq!(a.data, data);
        assert_eq!(a.at3(1, 2, 3), data[1 + 2 * (2 + 3 * 3)]);
        assert_eq!(read_mat_array(&path, None).unwrap(), a);
        // A short name goes in a small data element.
        write_mat_v5(&path, "n", &[5], &data[..5], compress).unwrap();
        let a = read_mat_array(&path, None).unwrap();
        assert_eq!((a.name.as_str(), a.dims.as_slice()), ("n", &[5, 1][..]));
        assert_eq!(a.at3(4, 0, 0), data[4]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn several_variables_and_logicals_round_trip() {
    let dir = temp_dir("mat-vars");
    let flags: Vec<bool> = (0..24).map(|i| i % 5 == 1).collect();
    let bb = [-1.5, 2.0, 0.25, 3.0, 7.0, 9.5];
    for compress in [false, true] {
        let path = dir.join(format!("v{compress}.mat"));
        write_mat_v5_vars(
            &path,
            &[
                ("ObsMask", &[2, 3, 4], MatData::Logical(&flags)),
                ("BB", &[2, 3], MatData::Double(&bb)),
                ("Res", &[1, 1], MatData::Double(&[0.5])),
                ("tiny", &[1, 3], MatData::Logical(&[true, false, true])),
            ],
            compress,
        )
        .unwrap();
        let m = read_mat_array(&path, Some("ObsMask")).unwrap();
        assert_eq!(m.dims, vec![2, 3, 4]);
        let expected: Vec<f64> = flags.iter().map(|&b| b as u8 as f64).collect();
        assert_eq!(m.data, expected);
        let bytes = std::fs::read(&path).unwrap();
        let e = parse_mat(&bytes, Some("nope"), &path)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ObsMask (logical 2x3x4), BB (double 2x3)"),
            "{e}"
        );
        assert_eq!(read_mat_array(&path, Some("BB")).unwrap().data, bb.to_vec());
        assert_eq!(read_mat_array(&path, Some("Res")).unwrap().data, vec![0.5]);
        let t = read_mat_array(&path, Some("tiny")).unwrap();
        assert_eq!(t.data, vec![1.0, 0.0, 1.0]);
        // The first numeric array is the first variable.
        assert_eq!(read_mat_array(&path, None).unwrap().name, "ObsMask");
    }
    // One variable: the same bytes as write_mat_v5.
    let (a, b) = (dir.join("a.mat"), dir.join("b.mat"));
    write_mat_v5(&a, "BB", &[2, 3], &bb, true).unwrap();
    write_mat_v5_vars(&b, &[("BB", &[2, 3], MatData::Double(&bb))], true).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let e = write_mat_v5_vars(
        &b,
        &[
            ("x", &[1], MatData::Double(&[1.0])),
            ("x", &[1], MatData::Double(&[2.0])),
        ],
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("variable x is given twice"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writer_rejects_bad_input() {
    let dir = temp_dir("mat-bad-write");
    let path = dir.join("x.mat");
    let e = write_mat_v5(&path, "2x", &[1, 1], &[0.0], false).unwrap_err();
    assert!(e.to_string().contains("not a MATLAB name"), "{e}");
    let e = write_mat_v5(&path, "x", &[2, 2], &[0.0; 3], true).unwrap_err();
    assert!(e.to_string().contains("got 3"), "{e}");
    assert!(!path.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn classes_storage_types_and_names() {
    let p = Path::new("t.mat");
    let text: Vec<u8> = "hi".encode_utf16().flat_map(|c| c.to_le_bytes()).collect();
    let chars = element_bytes(4, 0, &[1, 2], "label", &[(16, &text)]);
    // A double array stored as uint8, as MATLAB does for small integers.
    let small = element_bytes(
        MX_DOUBLE_CLASS,
        0,
        &[1, 3],
        "counts",
        &[(MI_UINT8, &[1, 2, 250])],
    );
    let i16s: Vec<u8> = [-3i16, 7].iter().flat_map(|v| v.to_le_bytes()).collect();
    let ints = element_bytes(10, 0, &[2, 1], "offsets", &[(MI_INT16, &i16s)]);
    let bytes = file_of(&[chars, small, ints]);
    let a = parse_mat(&bytes, None, p).unwrap();
    assert_eq!(
        (a.name.as_str(), a.data.as_slice()),
        ("counts", &[1.0, 2.0, 250.0][..])
    );
    let a = parse_mat(&bytes, Some("offsets"), p).unwrap();
    assert_eq!(a.data, vec![-3.0, 7.0]);
    let e = parse_mat(&bytes, Some("Normal_gt"), p)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "MAT-file has no variable named Normal_gt (it holds label (char 1x2), counts (double \
         1x3), offsets (int16 2x1)): t.mat"
    );
    let e = parse_mat(&bytes, Some("label"), p).unwrap_err().to_string();
    assert!(
        e.contains("label (char 1x2) is not a full numeric array"),
        "{e}"
    );
    let e = parse_mat(&file_of(&[]), None, p).unwrap_err().to_string();
    assert!(
        e.contains("holds no numeric array (it holds no variables)"),
        "{e}"
    );
}

#[test]
fn complex_and_short_data_error() {
    let p = Path::new("c.mat");
    let re = 1.0f64.to_le_bytes();
    let c = element_bytes(
        MX_DOUBLE_CLASS,
        FLAG_COMPLEX,
        &[1, 1],
        "z",
        &[(MI_DOUBLE, &re), (MI_DOUBLE, &re)],
    );
    let e = parse_mat(&file_of(&[c]), None, p).unwrap_err().to_string();
    assert!(e.starts_with("MAT-file variable z is complex"), "{e}");
    let short = element_bytes(MX_DOUBLE_CLASS, 0, &[2, 2], "s", &[(MI_DOUBLE, &re)]);
    let e = parse_mat(&file_of(&[short]), None, p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("holds 8 bytes of data, needs 32"), "{e}");
}

#[test]
fn truncated_files_error_never_panic() {
    let dir = temp_dir("mat-truncated");
    let data = sample(3 * 4 * 2);
    for compress in [false, true] {
        let path = dir.join("t.mat");
        write_mat_v5(&path, "Normal_gt", &[3, 4, 2], &data, compress).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        for len in 0..bytes.len() {
            let r = parse_mat(&bytes[..len], Some("Normal_gt"), &path);
            let e = r.expect_err("a truncated file must not parse").to_string();
            assert!(e.starts_with("MAT-file"), "{len}: {e}");
            assert!(e.ends_with("t.mat"), "{e}");
        }
        let e = parse_mat(&bytes[..200], None, &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
        // Corrupt compressed data.
        let mut bad = bytes.clone();
        for b in &mut bad[140..150] {
            *b ^= 0x5a;
        }
        assert!(parse_mat(&bad, None, &path).is_err());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn v73_big_endian_and_other_files_error() {
    let p = Path::new("Normal_gt.mat");
    let mut v73 = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 .".to_vec();
    v73.resize(116, b' ');
    v73.extend_from_slice(&[0; 8]);
    v73.extend_from_slice(&[0x00, 0x02, b'I', b'M']);
    v73.resize(512, 0);
    v73.extend_from_slice(&HDF5_SIGNATURE);
    v73.resize(1024, 0);
    let expect_v73 = |bytes: &[u8]| {
        let e = parse_mat(bytes, Some("Normal_gt"), p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("MAT-file is MATLAB v7.3 (HDF5)"), "{e}");
        assert!(
            e.contains("save(..., '-v7')") && e.contains("Normal_gt.png"),
            "{e}"
        );
    };
    expect_v73(&v73);
    // The HDF5 signature alone, whatever the text says.
    let mut sig_only = header_bytes();
    sig_only.resize(512, 0);
    sig_only.extend_from_slice(&HDF5_SIGNATURE);
    expect_v73(&sig_only);
    expect_v73(&v73[..40]);
    let mut be = header_bytes();
    be[126..128].copy_from_slice(b"MI");
    let e = parse_mat(&be, None, p).unwrap_err().to_string();
    assert!(e.starts_with("MAT-file is big-endian"), "{e}");
    let e = parse_mat(&[b'x'; 300], None, p).unwrap_err().to_string();
    assert!(e.starts_with("MAT-file header missing"), "{e}");
}
