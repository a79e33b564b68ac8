//! Reading normal maps (PNG, OpenEXR, NumPy) into camera-frame vectors, and the
//! default validity mask.

use std::path::Path;

use image::DynamicImage;
use relief_geom::{Grid, Mask, NormalFrame, NormalMap};

use crate::error::{extension_lower, extension_raw, read_bytes};
use crate::exr::{channel_list, exr_error, prefix, read_exr_layers, suffix, ExrLayer};
use crate::npy::{npy_error, read_npy_bytes, shape_text};
use crate::png::{layout_name, read_png};
use crate::IoError;

/// The file format a normal map was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalFileFormat {
    /// PNG, 8 or 16 bits per channel, decoded as `v / (2^bits - 1) * 2 - 1`.
    Png,
    /// OpenEXR, raw float vectors.
    Exr,
    /// NumPy `.npy`, raw float vectors.
    Npy,
}

/// A normal map as read from a file, plus what the file said about it.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedNormals {
    /// The vectors in relief's camera frame (OpenCV), after flips and frame
    /// conversion; not renormalised. NaN where the file holds NaN.
    pub normals: NormalMap,
    /// Per-pixel alpha in `0..=1` when the file has an alpha channel.
    pub alpha: Option<Grid<f64>>,
    /// Bits per channel for PNG files (8 or 16), `None` for float formats.
    pub bits: Option<u8>,
    /// The frame the file's vectors were stored in.
    pub source_frame: NormalFrame,
    /// The axes (of the file's frame) that were negated on reading.
    pub flip: [bool; 3],
    /// The file's format.
    pub format: NormalFileFormat,
}

/// Reads a normal map and converts it to the camera frame.
///
/// The format follows the extension (case-insensitive):
/// - `.png`: 8- or 16-bit RGB or RGBA; every channel value `v` is decoded as
///   `v as f64 / (2^bits - 1) as f64 * 2.0 - 1.0`; alpha becomes
///   [`LoadedNormals::alpha`]. Grayscale PNGs are rejected.
/// - `.exr`: float channels `R`, `G`, `B` (optional `A`), or `X`, `Y`, `Z`;
///   channel names match on their last component after a '.', case-insensitively
///   (`N.X`, `normal.x`, ...). Values are taken as raw vectors.
/// - `.npy`: an `H x W x 3` float32 or float64 array (C or Fortran order), raw
///   vectors.
///
/// Each stored vector `v` has component `i` negated where `flip[i]` is set (in
/// the file's frame), then becomes `frame.to_camera(v)`. Vectors are not
/// renormalised; use [`default_mask`] to find usable pixels.
pub fn read_normal_map(
    path: &Path,
    frame: NormalFrame,
    flip: [bool; 3],
) -> Result<LoadedNormals, IoError> {
    let (mut stored, alpha, bits, format) = match extension_lower(path).as_str() {
        "png" => {
            let ((n, a), b) = read_png_normals(path)?;
            (n, a, Some(b), NormalFileFormat::Png)
        }
        "exr" => {
            let (n, a) = read_exr_normals(path)?;
            (n, a, None, NormalFileFormat::Exr)
        }
        "npy" => (read_npy_normals(path)?, None, None, NormalFileFormat::Npy),
        _ => {
            return Err(IoError::Unsupported {
                what: "normal map",
                extension: extension_raw(path),
                expected: ".png, .exr or .npy",
                path: path.to_path_buf(),
            })
        }
    };
    let sign = flip.map(|f| if f { -1.0 } else { 1.0 });
    // In place: a second map of this size would cost a fresh allocation.
    for v in stored.as_mut_slice() {
        *v = frame.to_camera([v[0] * sign[0], v[1] * sign[1], v[2] * sign[2]]);
    }
    Ok(LoadedNormals {
        normals: stored,
        alpha,
        bits,
        source_frame: frame,
        flip,
        format,
    })
}

/// The pixels of a loaded normal map that hold usable normals: every component
/// finite, length within 0.1 of 1, and alpha (if the file had alpha) at least
/// 0.5. Background pixels such as white `(1, 1, 1)` or black `(-1, -1, -1)`
/// (length √3) are outside.
pub fn default_mask(loaded: &LoadedNormals) -> Mask {
    let n = &loaded.normals;
    Grid::from_fn(n.width(), n.height(), |col, row| {
        let v = n.at(col, row);
        let finite = v.iter().all(|c| c.is_finite());
        let unit = (relief_geom::norm3(v) - 1.0).abs() <= 0.1;
        let opaque = loaded
            .alpha
            .as_ref()
            .is_none_or(|a| a.get(col, row).is_some_and(|a| a >= 0.5));
        finite && unit && opaque
    })
}

/// Stored vectors and optional alpha.
type Decoded = (Grid<[f64; 3]>, Option<Grid<f64>>);

fn read_png_normals(path: &Path) -> Result<(Decoded, u8), IoError> {
    let img = read_png(path)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let d8 = |v: u8| v as f64 / 255.0 * 2.0 - 1.0;
    let d16 = |v: u16| v as f64 / 65535.0 * 2.0 - 1.0;
    let grid = |data: Vec<[f64; 3]>| Grid::from_vec(w, h, data).expect("decoder size");
    let alpha = |data: Vec<f64>| Grid::from_vec(w, h, data).expect("decoder size");
    Ok(match img {
        DynamicImage::ImageRgb8(b) => {
            let v = b.pixels().map(|p| p.0.map(d8)).collect();
            ((grid(v), None), 8)
        }
        DynamicImage::ImageRgba8(b) => {
            let v = b.pixels().map(|p| [d8(p[0]), d8(p[1]), d8(p[2])]).collect();
            let a = b.pixels().map(|p| p[3] as f64 / 255.0).collect();
            ((grid(v), Some(alpha(a))), 8)
        }
        DynamicImage::ImageRgb16(b) => {
            let v = b.pixels().map(|p| p.0.map(d16)).collect();
            ((grid(v), None), 16)
        }
        DynamicImage::ImageRgba16(b) => {
            let v = b
                .pixels()
                .map(|p| [d16(p[0]), d16(p[1]), d16(p[2])])
                .collect();
            let a = b.pixels().map(|p| p[3] as f64 / 65535.0).collect();
            ((grid(v), Some(alpha(a))), 16)
        }
        other => {
            return Err(IoError::Png {
                problem: format!(
                    "PNG is {}; a normal map needs RGB or RGBA (8 or 16 bits)",
                    layout_name(&other)
                ),
                path: path.to_path_buf(),
            })
        }
    })
}

/// Finds R, G, B (or X, Y, Z) and optional A channels in an EXR's layers.
fn pick_normal_channels(layers: &[ExrLayer]) -> Option<(usize, [usize; 3], Option<usize>)> {
    for (li, layer) in layers.iter().enumerate() {
        // Groups of channels sharing a prefix, most likely normals first.
        let mut prefixes: Vec<&str> = Vec::new();
        for c in &layer.channels {
            let p = prefix(&c.name);
            if !prefixes.contains(&p) {
                prefixes.push(p);
            }
        }
        let rank = |p: &str| match p.to_ascii_lowercase().as_str() {
            "" => 0,
            "n" | "normal" | "normals" => 1,
            _ => 2,
        };
        prefixes.sort_by_key(|p| rank(p));
        for p in prefixes {
            let find = |s: &str| {
                layer
                    .channels
                    .iter()
                    .position(|c| prefix(&c.name) == p && suffix(&c.name).eq_ignore_ascii_case(s))
            };
            for set in [["R", "G", "B"], ["X", "Y", "Z"]] {
                if let [Some(a), Some(b), Some(c)] = set.map(find) {
                    return Some((li, [a, b, c], find("A")));
                }
            }
        }
    }
    None
}

fn read_exr_normals(path: &Path) -> Result<Decoded, IoError> {
    let layers = read_exr_layers(path)?;
    let Some((li, idx, alpha_idx)) = pick_normal_channels(&layers) else {
        return Err(exr_error(
            path,
            format!(
                "{}; a normal map needs R, G, B or X, Y, Z",
                channel_list(&layers)
            ),
        ));
    };
    let layer = &layers[li];
    let chans = idx.map(|i| &layer.channels[i]);
    if let Some(c) = chans.iter().find(|c| !c.is_float) {
        return Err(exr_error(
            path,
            format!(
                "EXR channel {} holds unsigned integers; a normal map needs half or float channels",
                c.name
            ),
        ));
    }
    let (w, h) = (layer.width, layer.height);
    let data = (0..w * h)
        .map(|i| [chans[0].values[i], chans[1].values[i], chans[2].values[i]])
        .collect();
    let normals = Grid::from_vec(w, h, data).expect("decoder size");
    let alpha = alpha_idx
        .map(|a| Grid::from_vec(w, h, layer.channels[a].values.clone()).expect("decoder size"));
    Ok((normals, alpha))
}

fn read_npy_normals(path: &Path) -> Result<Grid<[f64; 3]>, IoError> {
    let bytes = read_bytes(path)?;
    let array = read_npy_bytes(&bytes, path)?;
    let &[h, w, 3] = array.shape.as_slice() else {
        return Err(npy_error(
            path,
            format!(
                "NumPy array has shape {}; a normal map needs H x W x 3",
                shape_text(&array.shape)
            ),
        ));
    };
    let data = array
        .data
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Ok(Grid::from_vec(w, h, data).expect("shape checked"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exr::tests::write_exr_channels;
    use crate::npy::tests::npy_bytes;
    use crate::test_util::temp_dir;
    use image::{ImageBuffer, Rgb, Rgba};

    const NO_FLIP: [bool; 3] = [false; 3];

    #[test]
    fn png8_exact_decode() {
        let dir = temp_dir("normals-png8");
        let path = dir.join("n.PNG");
        let raw: Vec<u8> = (0..=255u8).flat_map(|v| [v, 255 - v, v / 2]).collect();
        ImageBuffer::<Rgb<u8>, _>::from_raw(16, 16, raw.clone())
            .unwrap()
            .save_with_format(&path, image::ImageFormat::Png)
            .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(
            (l.bits, l.format, l.alpha.is_none()),
            (Some(8), NormalFileFormat::Png, true)
        );
        for (i, n) in l.normals.as_slice().iter().enumerate() {
            for k in 0..3 {
                assert_eq!(n[k], raw[3 * i + k] as f64 / 255.0 * 2.0 - 1.0);
            }
        }
        // RGBA: alpha in 0..1.
        let raw = vec![255u8, 128, 0, 255, 0, 0, 0, 0];
        ImageBuffer::<Rgba<u8>, _>::from_raw(2, 1, raw)
            .unwrap()
            .save(&path)
            .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(l.alpha.unwrap().as_slice(), &[1.0, 0.0]);
        assert_eq!(l.normals.at(0, 0), [1.0, 128.0 / 255.0 * 2.0 - 1.0, -1.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn png16_exact_decode_and_alpha() {
        let dir = temp_dir("normals-png16");
        let path = dir.join("n.png");
        let raw: Vec<u16> = vec![
            0, 1, 32767, 32768, 65534, 65535, 12345, 54321, 7, 1000, 2000, 3000,
        ];
        ImageBuffer::<Rgba<u16>, _>::from_raw(3, 1, raw.clone())
            .unwrap()
            .save(&path)
            .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(l.bits, Some(16));
        let alpha = l.alpha.as_ref().unwrap();
        for i in 0..3 {
            let n = l.normals.at(i, 0);
            for k in 0..3 {
                assert_eq!(n[k], raw[4 * i + k] as f64 / 65535.0 * 2.0 - 1.0);
            }
            assert_eq!(alpha.at(i, 0), raw[4 * i + 3] as f64 / 65535.0);
        }
        ImageBuffer::<Rgb<u16>, _>::from_raw(
            2,
            2,
            (0..12u16).map(|v| v * 5000).collect::<Vec<_>>(),
        )
        .unwrap()
        .save(&path)
        .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(
            (l.bits, l.normals.at(1, 1)[2]),
            (Some(16), 55000.0 / 65535.0 * 2.0 - 1.0)
        );
        // Grayscale is rejected.
        image::GrayImage::new(2, 2).save(&path).unwrap();
        let e = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("PNG is grayscale, 8-bit; a normal map needs RGB or RGBA"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn frames_and_flips() {
        let dir = temp_dir("normals-frame");
        let path = dir.join("n.npy");
        let vals: Vec<u8> = [0.0f64, 1.0, 0.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(&path, npy_bytes("<f8", false, &[1, 1, 3], &vals)).unwrap();
        let read = |frame, flip| {
            read_normal_map(&path, frame, flip)
                .unwrap()
                .normals
                .at(0, 0)
        };
        assert_eq!(read(NormalFrame::OpenGl, NO_FLIP), [0.0, -1.0, -0.0]);
        assert_eq!(read(NormalFrame::OpenCv, NO_FLIP), [0.0, 1.0, 0.0]);
        assert_eq!(
            read(NormalFrame::OpenGl, [false, true, false]),
            [0.0, 1.0, -0.0]
        );
        let l = read_normal_map(&path, NormalFrame::OpenGl, [false, true, false]).unwrap();
        assert_eq!(
            (l.flip, l.source_frame, l.bits),
            ([false, true, false], NormalFrame::OpenGl, None)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn npy_f32_f64_and_wrong_shape() {
        let dir = temp_dir("normals-npy");
        let path = dir.join("n.npy");
        let v = [0.6, 0.0, 0.8, f64::NAN, 1.0, 0.0];
        let f32s: Vec<u8> = v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect();
        std::fs::write(&path, npy_bytes("<f4", false, &[1, 2, 3], &f32s)).unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(l.normals.at(0, 0), [0.6f32 as f64, 0.0, 0.8f32 as f64]);
        assert!(l.normals.at(1, 0)[0].is_nan());
        assert_eq!(default_mask(&l).as_slice(), &[true, false]);
        let f64s: Vec<u8> = v.iter().flat_map(|&x| x.to_be_bytes()).collect();
        std::fs::write(&path, npy_bytes(">f8", false, &[2, 1, 3], &f64s)).unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!((l.normals.width(), l.normals.height()), (1, 2));
        assert_eq!(l.normals.at(0, 0), [0.6, 0.0, 0.8]);
        std::fs::write(&path, npy_bytes("<f4", false, &[2, 3], &f32s)).unwrap();
        let e = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "NumPy array has shape (2, 3); a normal map needs H x W x 3: {}",
                path.display()
            )
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn exr_rgb_xyz_and_two_channels() {
        let dir = temp_dir("normals-exr");
        let path = dir.join("n.exr");
        let (x, y, z) = (vec![0.6f32, 0.0], vec![0.0f32, -0.6], vec![0.8f32, 0.8]);
        write_exr_channels(
            &path,
            2,
            1,
            &[
                ("R", x.clone()),
                ("G", y.clone()),
                ("B", z.clone()),
                ("A", vec![1.0, 0.25]),
            ],
        );
        let l = read_normal_map(&path, NormalFrame::OpenCv, NO_FLIP).unwrap();
        assert_eq!(l.format, NormalFileFormat::Exr);
        assert_eq!(l.normals.at(1, 0), [0.0, -0.6f32 as f64, 0.8f32 as f64]);
        assert_eq!(default_mask(&l).as_slice(), &[true, false]);
        for names in [
            ["X", "Y", "Z"],
            ["N.X", "N.Y", "N.Z"],
            ["normal.x", "normal.y", "normal.z"],
        ] {
            write_exr_channels(
                &path,
                2,
                1,
                &[
                    (names[0], x.clone()),
                    (names[1], y.clone()),
                    (names[2], z.clone()),
                    ("P.X", vec![9.0; 2]),
                ],
            );
            let l = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP).unwrap();
            assert_eq!(
                l.normals.at(0, 0),
                [0.6f32 as f64, -0.0, -(0.8f32 as f64)],
                "{names:?}"
            );
            assert!(l.alpha.is_none());
        }
        write_exr_channels(&path, 2, 1, &[("U", x.clone()), ("V", y.clone())]);
        let e = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "EXR has 2 channels (U, V); a normal map needs R, G, B or X, Y, Z: {}",
                path.display()
            )
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncated_png_errors_with_path() {
        let dir = temp_dir("normals-trunc");
        let path = dir.join("normals.png");
        let raw: Vec<u16> = (0..64 * 64 * 3)
            .map(|i| (i * 7919 % 65536) as u16)
            .collect();
        ImageBuffer::<Rgb<u16>, _>::from_raw(64, 64, raw)
            .unwrap()
            .save(&path)
            .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("PNG is truncated or corrupt"), "{e}");
        assert!(e.ends_with(&path.display().to_string()), "{e}");
        let e = crate::read_mask(&path, None).unwrap_err().to_string();
        assert!(e.starts_with("PNG is truncated or corrupt"), "{e}");
        let e = read_normal_map(&dir.join("n.tif"), NormalFrame::OpenGl, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "unsupported normal map file type \".tif\" (expected .png, .exr or .npy)"
            ),
            "{e}"
        );
        let e = read_normal_map(&dir.join("none.exr"), NormalFrame::OpenGl, NO_FLIP)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("cannot read file ("), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn default_mask_excludes_background() {
        let dir = temp_dir("normals-mask");
        let path = dir.join("n.png");
        // White (1, 1, 1), black (-1, -1, -1), a facing normal, and a half-transparent one.
        let raw = vec![
            255u8, 255, 255, 255, 0, 0, 0, 255, 128, 128, 255, 255, 128, 128, 255, 100,
        ];
        ImageBuffer::<Rgba<u8>, _>::from_raw(4, 1, raw)
            .unwrap()
            .save(&path)
            .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP).unwrap();
        assert_eq!(default_mask(&l).as_slice(), &[false, false, true, false]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn png16_writer_round_trip() {
        let dir = temp_dir("normals-png16-write");
        let path = dir.join("n.png");
        let n = Grid::from_vec(2, 1, vec![[0.6, -0.8, 0.0], [0.0, 0.0, -1.0]]).unwrap();
        crate::write_normal_map_png16(&path, &n, &Mask::from_vec(2, 1, vec![true, false]).unwrap())
            .unwrap();
        let l = read_normal_map(&path, NormalFrame::OpenGl, NO_FLIP).unwrap();
        let back = l.normals.at(0, 0);
        for k in 0..3 {
            assert!((back[k] - n.at(0, 0)[k]).abs() <= 1.0 / 65535.0, "{back:?}");
        }
        assert_eq!(l.normals.at(1, 0), [-1.0, 1.0, 1.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
