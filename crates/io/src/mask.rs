//! Reading binary masks from PNG files.

use std::path::Path;

use image::DynamicImage;
use relief_geom::{Grid, Mask};

use crate::error::{extension_lower, extension_raw};
use crate::png::{layout_name, read_png};
use crate::IoError;

/// Reads a mask PNG (8- or 16-bit gray, gray-alpha, RGB or RGBA): a pixel is
/// inside iff any colour channel is non-zero (alpha is ignored).
///
/// With `expected = Some((width, height))` (the normal map's size) a mask of
/// another size is an [`IoError::MaskSize`] error.
pub fn read_mask(path: &Path, expected: Option<(usize, usize)>) -> Result<Mask, IoError> {
    if extension_lower(path) != "png" {
        return Err(IoError::Unsupported {
            what: "mask",
            extension: extension_raw(path),
            expected: ".png",
            path: path.to_path_buf(),
        });
    }
    let img = read_png(path)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if let Some((ew, eh)) = expected {
        if (w, h) != (ew, eh) {
            return Err(IoError::MaskSize {
                width: w,
                height: h,
                expected_width: ew,
                expected_height: eh,
                path: path.to_path_buf(),
            });
        }
    }
    let inside: Vec<bool> = match &img {
        DynamicImage::ImageLuma8(b) => b.pixels().map(|p| p[0] != 0).collect(),
        DynamicImage::ImageLumaA8(b) => b.pixels().map(|p| p[0] != 0).collect(),
        DynamicImage::ImageRgb8(b) => b.pixels().map(|p| p.0.iter().any(|&c| c != 0)).collect(),
        DynamicImage::ImageRgba8(b) => b
            .pixels()
            .map(|p| p.0[..3].iter().any(|&c| c != 0))
            .collect(),
        DynamicImage::ImageLuma16(b) => b.pixels().map(|p| p[0] != 0).collect(),
        DynamicImage::ImageLumaA16(b) => b.pixels().map(|p| p[0] != 0).collect(),
        DynamicImage::ImageRgb16(b) => b.pixels().map(|p| p.0.iter().any(|&c| c != 0)).collect(),
        DynamicImage::ImageRgba16(b) => b
            .pixels()
            .map(|p| p.0[..3].iter().any(|&c| c != 0))
            .collect(),
        other => {
            return Err(IoError::Png {
                problem: format!(
                    "PNG is {}; a mask needs gray, gray-alpha, RGB or RGBA",
                    layout_name(other)
                ),
                path: path.to_path_buf(),
            })
        }
    };
    Ok(Grid::from_vec(w, h, inside).expect("decoder size"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn gray_and_rgba_masks() {
        let dir = temp_dir("mask");
        let path = dir.join("m.png");
        image::GrayImage::from_raw(3, 1, vec![0, 1, 255])
            .unwrap()
            .save(&path)
            .unwrap();
        let m = read_mask(&path, Some((3, 1))).unwrap();
        assert_eq!(m.as_slice(), &[false, true, true]);
        // Alpha is ignored: transparent red is inside, opaque black outside.
        image::RgbaImage::from_raw(2, 1, vec![255, 0, 0, 0, 0, 0, 0, 255])
            .unwrap()
            .save(&path)
            .unwrap();
        let m = read_mask(&path, None).unwrap();
        assert_eq!(m.as_slice(), &[true, false]);
        image::ImageBuffer::<image::LumaA<u16>, _>::from_raw(2, 1, vec![0u16, 65535, 7, 0])
            .unwrap()
            .save(&path)
            .unwrap();
        assert_eq!(read_mask(&path, None).unwrap().as_slice(), &[false, true]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wrong_size_errors() {
        let dir = temp_dir("mask-size");
        let path = dir.join("mask.png");
        image::GrayImage::new(640, 480).save(&path).unwrap();
        let err = read_mask(&path, Some((612, 512))).unwrap_err();
        assert!(matches!(
            err,
            IoError::MaskSize {
                width: 640,
                height: 480,
                ..
            }
        ));
        assert_eq!(
            err.to_string(),
            format!(
                "mask is 640 x 480 but the normal map is 612 x 512: {}",
                path.display()
            )
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
