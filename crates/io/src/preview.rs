//! Preview images: normal maps and weights as PNG files (pictures drawn by
//! relief-viz are written with [`write_rgb_png`](crate::write_rgb_png)).

use std::path::Path;

use relief_geom::{Grid, Mask, NormalFrame, NormalMap};

use crate::png::{write_png_gray8, write_png_rgb16, write_png_rgb8};
use crate::IoError;

fn check_mask<T>(path: &Path, what: &str, grid: &Grid<T>, mask: &Mask) -> Result<(), IoError> {
    if grid.size() != mask.size() {
        return Err(IoError::bad_input(
            path,
            format!(
                "{what} is {} x {} but the mask is {} x {}",
                grid.width(),
                grid.height(),
                mask.width(),
                mask.height()
            ),
        ));
    }
    Ok(())
}

/// Encodes a camera-frame normal in the OpenGL frame as `round((n + 1) / 2 * max)`
/// per channel, or `None` for a non-finite normal.
fn encode_normal(n: [f64; 3], max: f64) -> Option<[f64; 3]> {
    let g = NormalFrame::OpenGl.from_camera(n);
    g.iter()
        .all(|c| c.is_finite())
        .then(|| g.map(|c| ((c + 1.0) / 2.0 * max).round().clamp(0.0, max)))
}

/// Writes an 8-bit RGB preview of a camera-frame normal map in the usual
/// OpenGL colour encoding, `round((n_gl + 1) / 2 * 255)`; pixels outside the
/// mask (or with non-finite normals) are black. Atomic.
pub fn write_normals_png(path: &Path, normals: &NormalMap, mask: &Mask) -> Result<(), IoError> {
    check_mask(path, "normal map", normals, mask)?;
    let mut rgb = Vec::with_capacity(normals.len() * 3);
    for (n, &inside) in normals.as_slice().iter().zip(mask.as_slice()) {
        let c = if inside {
            encode_normal(*n, 255.0)
        } else {
            None
        };
        rgb.extend(c.unwrap_or([0.0; 3]).map(|v| v as u8));
    }
    write_png_rgb8(path, normals.width(), normals.height(), &rgb)
}

/// Writes a camera-frame normal map as a 16-bit RGB PNG in the OpenGL
/// encoding `round((n_gl + 1) / 2 * 65535)`, `(0, 0, 0)` outside the mask (or
/// for non-finite normals). Read back with
/// [`read_normal_map`](crate::read_normal_map) and [`NormalFrame::OpenGl`].
/// Atomic.
pub fn write_normal_map_png16(
    path: &Path,
    normals: &NormalMap,
    mask: &Mask,
) -> Result<(), IoError> {
    check_mask(path, "normal map", normals, mask)?;
    let mut rgb = Vec::with_capacity(normals.len() * 3);
    for (n, &inside) in normals.as_slice().iter().zip(mask.as_slice()) {
        let c = if inside {
            encode_normal(*n, 65535.0)
        } else {
            None
        };
        rgb.extend(c.unwrap_or([0.0; 3]).map(|v| v as u16));
    }
    write_png_rgb16(path, normals.width(), normals.height(), &rgb)
}

/// Writes an 8-bit grayscale image of per-pixel weights in `0..=1` (clamped;
/// `round(w * 255)`); pixels outside the mask and NaN weights are 0. Atomic.
pub fn write_weights_png(path: &Path, weights: &Grid<f64>, mask: &Mask) -> Result<(), IoError> {
    check_mask(path, "weight map", weights, mask)?;
    let gray: Vec<u8> = weights
        .as_slice()
        .iter()
        .zip(mask.as_slice())
        .map(|(&w, &inside)| {
            if inside && !w.is_nan() {
                (w.clamp(0.0, 1.0) * 255.0).round() as u8
            } else {
                0
            }
        })
        .collect();
    write_png_gray8(path, weights.width(), weights.height(), &gray)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn normals_preview_encoding() {
        let dir = temp_dir("preview-normals");
        let path = dir.join("n.png");
        let n = Grid::from_vec(
            3,
            1,
            vec![[0.0, 0.0, -1.0], [0.6, -0.8, 0.0], [0.0, 0.0, -1.0]],
        )
        .unwrap();
        let mask = Mask::from_vec(3, 1, vec![true, true, false]).unwrap();
        write_normals_png(&path, &n, &mask).unwrap();
        let img = image::open(&path).unwrap().into_rgb8();
        // (0, 0, -1) camera = (0, 0, 1) OpenGL; (0.6, -0.8, 0) camera = (0.6, 0.8, 0) OpenGL.
        assert_eq!(img.get_pixel(0, 0).0, [128, 128, 255]);
        assert_eq!(img.get_pixel(1, 0).0, [204, 230, 128]);
        assert_eq!(img.get_pixel(2, 0).0, [0, 0, 0]);
        let bad = Mask::filled(2, 1, true);
        assert!(write_normals_png(&path, &n, &bad).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn weight_preview() {
        let dir = temp_dir("preview-weights");
        let path = dir.join("w.png");
        let w = Grid::from_vec(4, 1, vec![0.0, 0.5, 2.0, 1.0]).unwrap();
        let m = Mask::from_vec(4, 1, vec![true, true, true, false]).unwrap();
        write_weights_png(&path, &w, &m).unwrap();
        let img = image::open(&path).unwrap().into_luma8();
        assert_eq!(img.into_raw(), vec![0, 128, 255, 0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
