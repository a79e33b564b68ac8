//! Preview images: normal maps, depth maps and weights as PNG files.

use std::path::Path;

use relief_geom::{DepthMap, Grid, Mask, NormalFrame, NormalMap};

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

/// Google's turbo colour map (Anton Mikhailov, 2019; Apache-2.0), 256 sRGB
/// entries rounded to 8 bits.
#[rustfmt::skip]
const TURBO: [[u8; 3]; 256] = [
    [48, 18, 59], [50, 21, 67], [51, 24, 74], [52, 27, 81], [53, 30, 88], [54, 33, 95],
    [55, 36, 102], [56, 39, 109], [57, 42, 115], [58, 45, 121], [59, 47, 128], [60, 50, 134],
    [61, 53, 139], [62, 56, 145], [63, 59, 151], [63, 62, 156], [64, 64, 162], [65, 67, 167],
    [65, 70, 172], [66, 73, 177], [66, 75, 181], [67, 78, 186], [68, 81, 191], [68, 84, 195],
    [68, 86, 199], [69, 89, 203], [69, 92, 207], [69, 94, 211], [70, 97, 214], [70, 100, 218],
    [70, 102, 221], [70, 105, 224], [70, 107, 227], [71, 110, 230], [71, 113, 233], [71, 115, 235],
    [71, 118, 238], [71, 120, 240], [71, 123, 242], [70, 125, 244], [70, 128, 246], [70, 130, 248],
    [70, 133, 250], [70, 135, 251], [69, 138, 252], [69, 140, 253], [68, 143, 254], [67, 145, 254],
    [66, 148, 255], [65, 150, 255], [64, 153, 255], [62, 155, 254], [61, 158, 254], [59, 160, 253],
    [58, 163, 252], [56, 165, 251], [55, 168, 250], [53, 171, 248], [51, 173, 247], [49, 175, 245],
    [47, 178, 244], [46, 180, 242], [44, 183, 240], [42, 185, 238], [40, 188, 235], [39, 190, 233],
    [37, 192, 231], [35, 195, 228], [34, 197, 226], [32, 199, 223], [31, 201, 221], [30, 203, 218],
    [28, 205, 216], [27, 208, 213], [26, 210, 210], [26, 212, 208], [25, 213, 205], [24, 215, 202],
    [24, 217, 200], [24, 219, 197], [24, 221, 194], [24, 222, 192], [24, 224, 189], [25, 226, 187],
    [25, 227, 185], [26, 228, 182], [28, 230, 180], [29, 231, 178], [31, 233, 175], [32, 234, 172],
    [34, 235, 170], [37, 236, 167], [39, 238, 164], [42, 239, 161], [44, 240, 158], [47, 241, 155],
    [50, 242, 152], [53, 243, 148], [56, 244, 145], [60, 245, 142], [63, 246, 138], [67, 247, 135],
    [70, 248, 132], [74, 248, 128], [78, 249, 125], [82, 250, 122], [85, 250, 118], [89, 251, 115],
    [93, 252, 111], [97, 252, 108], [101, 253, 105], [105, 253, 102], [109, 254, 98], [113, 254, 95],
    [117, 254, 92], [121, 254, 89], [125, 255, 86], [128, 255, 83], [132, 255, 81], [136, 255, 78],
    [139, 255, 75], [143, 255, 73], [146, 255, 71], [150, 254, 68], [153, 254, 66], [156, 254, 64],
    [159, 253, 63], [161, 253, 61], [164, 252, 60], [167, 252, 58], [169, 251, 57], [172, 251, 56],
    [175, 250, 55], [177, 249, 54], [180, 248, 54], [183, 247, 53], [185, 246, 53], [188, 245, 52],
    [190, 244, 52], [193, 243, 52], [195, 241, 52], [198, 240, 52], [200, 239, 52], [203, 237, 52],
    [205, 236, 52], [208, 234, 52], [210, 233, 53], [212, 231, 53], [215, 229, 53], [217, 228, 54],
    [219, 226, 54], [221, 224, 55], [223, 223, 55], [225, 221, 55], [227, 219, 56], [229, 217, 56],
    [231, 215, 57], [233, 213, 57], [235, 211, 57], [236, 209, 58], [238, 207, 58], [239, 205, 58],
    [241, 203, 58], [242, 201, 58], [244, 199, 58], [245, 197, 58], [246, 195, 58], [247, 193, 58],
    [248, 190, 57], [249, 188, 57], [250, 186, 57], [251, 184, 56], [251, 182, 55], [252, 179, 54],
    [252, 177, 54], [253, 174, 53], [253, 172, 52], [254, 169, 51], [254, 167, 50], [254, 164, 49],
    [254, 161, 48], [254, 158, 47], [254, 155, 45], [254, 153, 44], [254, 150, 43], [254, 147, 42],
    [254, 144, 41], [253, 141, 39], [253, 138, 38], [252, 135, 37], [252, 132, 35], [251, 129, 34],
    [251, 126, 33], [250, 123, 31], [249, 120, 30], [249, 117, 29], [248, 114, 28], [247, 111, 26],
    [246, 108, 25], [245, 105, 24], [244, 102, 23], [243, 99, 21], [242, 96, 20], [241, 93, 19],
    [240, 91, 18], [239, 88, 17], [237, 85, 16], [236, 83, 15], [235, 80, 14], [234, 78, 13],
    [232, 75, 12], [231, 73, 12], [229, 71, 11], [228, 69, 10], [226, 67, 10], [225, 65, 9],
    [223, 63, 8], [221, 61, 8], [220, 59, 7], [218, 57, 7], [216, 55, 6], [214, 53, 6],
    [212, 51, 5], [210, 49, 5], [208, 47, 5], [206, 45, 4], [204, 43, 4], [202, 42, 4],
    [200, 40, 3], [197, 38, 3], [195, 37, 3], [193, 35, 2], [190, 33, 2], [188, 32, 2],
    [185, 30, 2], [183, 29, 2], [180, 27, 1], [178, 26, 1], [175, 24, 1], [172, 23, 1],
    [169, 22, 1], [167, 20, 1], [164, 19, 1], [161, 18, 1], [158, 16, 1], [155, 15, 1],
    [152, 14, 1], [149, 13, 1], [146, 11, 1], [142, 10, 1], [139, 9, 2], [136, 8, 2],
    [133, 7, 2], [129, 6, 2], [126, 5, 2], [122, 4, 3],
];

/// The turbo colour map at `t` in `0..=1` (clamped; NaN counts as 0),
/// interpolated linearly between the 256 entries of Google's table: dark blue
/// at 0, green-yellow in the middle, dark red at 1.
pub fn turbo(t: f64) -> [u8; 3] {
    let x = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 255.0;
    let i = (x.floor() as usize).min(254);
    let f = x - i as f64;
    let (a, b) = (TURBO[i], TURBO[i + 1]);
    [0, 1, 2].map(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8)
}

/// The `p`-th quantile (`0..=1`) of sorted values, interpolated linearly.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (sorted[j] - sorted[i]) * (pos - i as f64)
}

/// Writes an 8-bit RGB preview of a depth map with the [`turbo`] colour map:
/// the 1st..99th percentile of the finite depths spans the map, near (small
/// depth) warm red and far cool blue; NaN and infinite depths are black.
/// Atomic.
pub fn write_depth_png(path: &Path, depth: &DepthMap) -> Result<(), IoError> {
    let mut finite: Vec<f64> = depth
        .as_slice()
        .iter()
        .copied()
        .filter(|d| d.is_finite())
        .collect();
    finite.sort_by(f64::total_cmp);
    let range = (!finite.is_empty()).then(|| (quantile(&finite, 0.01), quantile(&finite, 0.99)));
    let mut rgb = Vec::with_capacity(depth.len() * 3);
    for &d in depth.as_slice() {
        let c = match range {
            Some((lo, hi)) if d.is_finite() => {
                let t = if hi > lo { (d - lo) / (hi - lo) } else { 0.5 };
                turbo(1.0 - t)
            }
            _ => [0, 0, 0],
        };
        rgb.extend_from_slice(&c);
    }
    write_png_rgb8(path, depth.width(), depth.height(), &rgb)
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
    fn turbo_ends() {
        let lo = turbo(0.0);
        let hi = turbo(1.0);
        assert_eq!(lo, [48, 18, 59]);
        assert_eq!(hi, [122, 4, 3]);
        assert_eq!(turbo(2.0), hi);
        assert_eq!(turbo(-3.0), lo);
        assert_eq!(turbo(f64::NAN), lo);
    }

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
    fn depth_and_weight_previews() {
        let dir = temp_dir("preview-depth");
        let path = dir.join("d.png");
        let d = Grid::from_fn(
            10,
            10,
            |c, r| if c == 0 { f64::NAN } else { (c + r) as f64 },
        );
        write_depth_png(&path, &d).unwrap();
        let img = image::open(&path).unwrap().into_rgb8();
        assert_eq!(img.get_pixel(0, 3).0, [0, 0, 0]);
        let near = img.get_pixel(1, 0).0;
        let far = img.get_pixel(9, 9).0;
        assert!(near[0] > near[2] && far[2] > far[0], "{near:?} {far:?}");
        let w = Grid::from_vec(4, 1, vec![0.0, 0.5, 2.0, 1.0]).unwrap();
        let m = Mask::from_vec(4, 1, vec![true, true, true, false]).unwrap();
        write_weights_png(&path, &w, &m).unwrap();
        let img = image::open(&path).unwrap().into_luma8();
        assert_eq!(img.into_raw(), vec![0, 128, 255, 0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
