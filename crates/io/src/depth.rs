//! Reading depth maps from NumPy (`.npy`, `.npz`) and OpenEXR files.

use std::path::Path;

use relief_geom::{DepthMap, Grid};

use crate::error::{extension_lower, extension_raw, read_bytes};
use crate::exr::{channel_list, exr_error, read_exr_layers, suffix};
use crate::npy::{npy_error, read_npy_bytes, read_npz_bytes, shape_text, FloatArray};
use crate::IoError;

/// Reads a depth map; values become f64 with NaN kept.
///
/// The format follows the extension (case-insensitive):
/// - `.npy`: an `H x W` (or `H x W x 1`) float32/float64 array;
/// - `.npz`: the array named `depth_gt` if present, else `depth`, else the
///   archive's only array;
/// - `.exr`: channel `Z`, else `Y`, else `R` (names also match on their last
///   component after a '.', case-insensitively), else the only channel.
pub fn read_depth(path: &Path) -> Result<DepthMap, IoError> {
    match extension_lower(path).as_str() {
        "npy" => {
            let bytes = read_bytes(path)?;
            let array = read_npy_bytes(&bytes, path)?;
            depth_from_array(array, "array", path)
        }
        "npz" => {
            let bytes = read_bytes(path)?;
            let (name, array) = read_npz_bytes(bytes, &["depth_gt", "depth"], path)?;
            depth_from_array(array, &format!("array {name}"), path)
        }
        "exr" => read_exr_depth(path),
        _ => Err(IoError::Unsupported {
            what: "depth map",
            extension: extension_raw(path),
            expected: ".npy, .npz or .exr",
            path: path.to_path_buf(),
        }),
    }
}

fn depth_from_array(array: FloatArray, what: &str, path: &Path) -> Result<DepthMap, IoError> {
    let (h, w) = match array.shape.as_slice() {
        &[h, w] | &[h, w, 1] => (h, w),
        other => {
            return Err(npy_error(
                path,
                format!(
                    "NumPy {what} has shape {}; a depth map needs H x W",
                    shape_text(other)
                ),
            ))
        }
    };
    Ok(Grid::from_vec(w, h, array.data).expect("shape checked"))
}

fn read_exr_depth(path: &Path) -> Result<DepthMap, IoError> {
    let layers = read_exr_layers(path)?;
    let all: Vec<(usize, usize)> = layers
        .iter()
        .enumerate()
        .flat_map(|(li, l)| (0..l.channels.len()).map(move |ci| (li, ci)))
        .collect();
    let name_of = |&(li, ci): &(usize, usize)| layers[li].channels[ci].name.as_str();
    let mut chosen = None;
    'search: for wanted in ["Z", "Y", "R"] {
        // An exact name first, then a name whose last component matches.
        for exact in [true, false] {
            if let Some(&found) = all.iter().find(|c| {
                let n = name_of(c);
                if exact {
                    n == wanted
                } else {
                    suffix(n).eq_ignore_ascii_case(wanted)
                }
            }) {
                chosen = Some(found);
                break 'search;
            }
        }
    }
    if chosen.is_none() && all.len() == 1 {
        chosen = Some(all[0]);
    }
    let Some((li, ci)) = chosen else {
        return Err(exr_error(
            path,
            format!(
                "{}; a depth map needs a channel Z, Y or R, or a single channel",
                channel_list(&layers)
            ),
        ));
    };
    let layer = &layers[li];
    Ok(
        Grid::from_vec(layer.width, layer.height, layer.channels[ci].values.clone())
            .expect("decoder size"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exr::tests::write_exr_channels;
    use crate::npy::tests::npy_bytes;
    use crate::test_util::temp_dir;

    #[test]
    fn exr_round_trip_keeps_nan() {
        let dir = temp_dir("depth-exr");
        let path = dir.join("depth.EXR");
        let d = Grid::from_vec(3, 2, vec![1.0, 2.5, f64::NAN, -4.0, 1e-3, 100.0]).unwrap();
        crate::write_depth_exr(&path, &d).unwrap();
        let back = read_depth(&path).unwrap();
        assert_eq!(back.size(), (3, 2));
        for (a, b) in back.as_slice().iter().zip(d.as_slice()) {
            assert!(
                (a.is_nan() && b.is_nan()) || *a == (*b as f32) as f64,
                "{a} {b}"
            );
        }
        // Channel choice: Y over R; a lone channel; several unknown ones error.
        write_exr_channels(&path, 1, 1, &[("R", vec![1.0]), ("Y", vec![2.0])]);
        assert_eq!(read_depth(&path).unwrap().at(0, 0), 2.0);
        write_exr_channels(&path, 1, 1, &[("depth", vec![3.0])]);
        assert_eq!(read_depth(&path).unwrap().at(0, 0), 3.0);
        write_exr_channels(&path, 1, 1, &[("U", vec![3.0]), ("V", vec![3.0])]);
        let e = read_depth(&path).unwrap_err().to_string();
        assert!(e.starts_with("EXR has 2 channels (U, V)"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn npy_shapes() {
        let dir = temp_dir("depth-npy");
        let path = dir.join("d.npy");
        let vals: Vec<u8> = [1.0f32, 2.0, 3.0, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(&path, npy_bytes("<f4", false, &[2, 2, 1], &vals)).unwrap();
        let d = read_depth(&path).unwrap();
        assert_eq!(d.at(1, 0), 2.0);
        assert!(d.at(1, 1).is_nan());
        std::fs::write(&path, npy_bytes("<f4", false, &[4], &vals)).unwrap();
        let e = read_depth(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("NumPy array has shape (4,); a depth map needs H x W"),
            "{e}"
        );
        let e = read_depth(&dir.join("d.tiff")).unwrap_err().to_string();
        assert!(
            e.starts_with("unsupported depth map file type \".tiff\""),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
