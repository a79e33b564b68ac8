//! Photographs for learned normal estimators: PNG (8 or 16 bit, gray, RGB,
//! RGBA) and JPEG, decoded to sRGB values in [0, 1].

use std::path::Path;

use image::ImageFormat;
use relief_geom::{Grid, Mask};

use crate::error::{extension_lower, no_panic, read_bytes};
use crate::IoError;

/// The photo file extensions [`read_photo`] reads (lower case).
pub const PHOTO_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// A decoded photograph.
#[derive(Clone, Debug, PartialEq)]
pub struct Photo {
    /// sRGB values in [0, 1]; an RGBA image is composited on white (as
    /// StableNormal does).
    pub rgb: Grid<[f32; 3]>,
    /// Where alpha is above one half: `Some` only for images with alpha.
    pub alpha_mask: Option<Mask>,
}

fn photo_error(path: &Path, problem: String) -> IoError {
    IoError::Image {
        problem,
        path: path.to_path_buf(),
    }
}

/// Reads a PNG or JPEG photograph.
pub fn read_photo(path: &Path) -> Result<Photo, IoError> {
    let ext = extension_lower(path);
    let format = match ext.as_str() {
        "png" => ImageFormat::Png,
        "jpg" | "jpeg" => ImageFormat::Jpeg,
        _ => {
            return Err(IoError::Unsupported {
                what: "photo",
                extension: crate::error::extension_raw(path),
                expected: ".png, .jpg or .jpeg",
                path: path.to_path_buf(),
            })
        }
    };
    let bytes = read_bytes(path)?;
    let kind = if format == ImageFormat::Png {
        "PNG"
    } else {
        "JPEG"
    };
    let img = no_panic(
        || {
            image::load_from_memory_with_format(&bytes, format).map_err(|e| {
                photo_error(
                    path,
                    format!("{kind} cannot be decoded ({e}); is it truncated?"),
                )
            })
        },
        |msg| {
            photo_error(
                path,
                format!("{kind} cannot be decoded (decoder failed: {msg})"),
            )
        },
    )?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(photo_error(path, format!("{kind} has no pixels")));
    }
    let has_alpha = img.color().has_alpha();
    let rgba = img.to_rgba32f();
    let mut rgb = Vec::with_capacity(w * h);
    let mut alpha = Vec::with_capacity(w * h);
    for p in rgba.pixels() {
        let [r, g, b, a] = p.0;
        let a = a.clamp(0.0, 1.0);
        // Composited on white.
        rgb.push([r * a + (1.0 - a), g * a + (1.0 - a), b * a + (1.0 - a)]);
        alpha.push(a > 0.5);
    }
    Ok(Photo {
        rgb: Grid::from_vec(w, h, rgb).expect("decoder size"),
        alpha_mask: has_alpha.then(|| Grid::from_vec(w, h, alpha).expect("decoder size")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn png_rgba_is_composited_on_white_and_gives_a_mask() {
        let dir = temp_dir("photo");
        let path = dir.join("p.png");
        let px: Vec<u8> = vec![255, 0, 0, 255, 0, 0, 255, 0];
        image::save_buffer(&path, &px, 2, 1, image::ExtendedColorType::Rgba8).unwrap();
        let photo = read_photo(&path).unwrap();
        assert_eq!(photo.rgb.as_slice(), &[[1.0, 0.0, 0.0], [1.0, 1.0, 1.0]]);
        assert_eq!(photo.alpha_mask.unwrap().as_slice(), &[true, false]);
    }

    #[test]
    fn jpeg_reads_and_truncated_jpeg_is_one_clear_error() {
        let dir = temp_dir("photo");
        let path = dir.join("p.jpg");
        let px: Vec<u8> = (0..16 * 8 * 3).map(|i| (i % 251) as u8).collect();
        image::save_buffer(&path, &px, 16, 8, image::ExtendedColorType::Rgb8).unwrap();
        let photo = read_photo(&path).unwrap();
        assert_eq!(photo.rgb.size(), (16, 8));
        assert!(photo.alpha_mask.is_none());
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.jpg");
        std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
        let e = read_photo(&cut).unwrap_err().to_string();
        assert!(e.contains("cut.jpg") && e.contains("JPEG"), "{e}");
        let e = read_photo(&dir.join("p.gif")).unwrap_err().to_string();
        assert!(e.contains(".png, .jpg or .jpeg"), "{e}");
    }
}
