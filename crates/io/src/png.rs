//! PNG decoding with clear errors, and generic 8/16-bit PNG writers.

use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageError, ImageFormat};
use relief_geom::Grid;

use crate::atomic::write_atomic;
use crate::error::{no_panic, read_bytes};
use crate::IoError;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

fn png_error(path: &Path, problem: String) -> IoError {
    IoError::Png {
        problem,
        path: path.to_path_buf(),
    }
}

/// Describes an `image` decoding failure.
fn describe(e: &ImageError) -> String {
    match e {
        ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "PNG is truncated or corrupt (unexpected end of file)".to_string()
        }
        ImageError::Limits(l) => format!("PNG is too large to decode ({l})"),
        ImageError::Unsupported(u) => format!("PNG uses an unsupported feature ({u})"),
        other => {
            let text = other.to_string();
            let lower = text.to_ascii_lowercase();
            if lower.contains("eof") || lower.contains("end of file") {
                format!("PNG is truncated or corrupt (unexpected end of file; {text})")
            } else {
                format!("PNG is truncated or corrupt ({text})")
            }
        }
    }
}

/// Reads and decodes a PNG file (8- and 16-bit samples kept as they are).
pub(crate) fn read_png(path: &Path) -> Result<DynamicImage, IoError> {
    let bytes = read_bytes(path)?;
    if bytes.len() < 8 || bytes[..8] != PNG_SIGNATURE {
        return Err(png_error(
            path,
            "PNG signature missing (the file is not a PNG image)".to_string(),
        ));
    }
    no_panic(
        || {
            image::load_from_memory_with_format(&bytes, ImageFormat::Png)
                .map_err(|e| png_error(path, describe(&e)))
        },
        |msg| {
            png_error(
                path,
                format!("PNG is truncated or corrupt (decoder failed: {msg})"),
            )
        },
    )
}

/// A short name of a decoded image's layout, for error messages.
pub(crate) fn layout_name(img: &DynamicImage) -> String {
    let c = img.color();
    let kind = match (c.channel_count(), c.has_alpha()) {
        (1, _) => "grayscale",
        (2, _) => "grayscale with alpha",
        (3, _) => "RGB",
        (4, _) => "RGBA",
        _ => "unknown",
    };
    let bits = c.bits_per_pixel() / c.channel_count().max(1) as u16;
    format!("{kind}, {bits}-bit")
}

fn check_len(
    path: &Path,
    width: usize,
    height: usize,
    channels: usize,
    len: usize,
) -> Result<(u32, u32), IoError> {
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(IoError::bad_input(
            path,
            format!("image of {width} x {height} is too large for PNG"),
        ));
    };
    if width == 0 || height == 0 {
        return Err(IoError::bad_input(
            path,
            format!("image of {width} x {height} has no pixels"),
        ));
    }
    let expected = width * height * channels;
    if len != expected {
        return Err(IoError::bad_input(
            path,
            format!("image of {width} x {height} x {channels} needs {expected} samples, got {len}"),
        ));
    }
    Ok((w, h))
}

fn encode(
    path: &Path,
    bytes: &[u8],
    w: u32,
    h: u32,
    color: ExtendedColorType,
) -> Result<(), IoError> {
    write_atomic(path, |writer| {
        // Fast deflate with adaptive filtering: these are previews and
        // samples, written on every run; a few per cent larger files.
        PngEncoder::new_with_quality(writer, CompressionType::Fast, FilterType::Adaptive)
            .write_image(bytes, w, h, color)
            .map_err(|e| match e {
                ImageError::IoError(io) => io,
                other => std::io::Error::other(other.to_string()),
            })
    })
}

fn u16_to_ne_bytes(samples: &[u16]) -> Vec<u8> {
    samples.iter().flat_map(|v| v.to_ne_bytes()).collect()
}

/// Writes an 8-bit RGB PNG atomically; `rgb` holds `width * height * 3`
/// samples, row-major, `[r, g, b]` per pixel.
pub fn write_png_rgb8(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(), IoError> {
    let (w, h) = check_len(path, width, height, 3, rgb.len())?;
    encode(path, rgb, w, h, ExtendedColorType::Rgb8)
}

/// Writes an 8-bit RGB picture (a grid of `[r, g, b]`, such as relief-viz
/// draws) as a PNG atomically.
pub fn write_rgb_png(path: &Path, image: &Grid<[u8; 3]>) -> Result<(), IoError> {
    let rgb: Vec<u8> = image.as_slice().iter().flatten().copied().collect();
    write_png_rgb8(path, image.width(), image.height(), &rgb)
}

/// Writes an 8-bit grayscale PNG atomically; `gray` holds `width * height`
/// samples, row-major.
pub fn write_png_gray8(
    path: &Path,
    width: usize,
    height: usize,
    gray: &[u8],
) -> Result<(), IoError> {
    let (w, h) = check_len(path, width, height, 1, gray.len())?;
    encode(path, gray, w, h, ExtendedColorType::L8)
}

/// Writes a 16-bit RGB PNG atomically; `rgb` holds `width * height * 3`
/// samples, row-major, `[r, g, b]` per pixel.
pub fn write_png_rgb16(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u16],
) -> Result<(), IoError> {
    let (w, h) = check_len(path, width, height, 3, rgb.len())?;
    encode(path, &u16_to_ne_bytes(rgb), w, h, ExtendedColorType::Rgb16)
}

/// Writes a 16-bit grayscale PNG atomically; `gray` holds `width * height`
/// samples, row-major.
pub fn write_png_gray16(
    path: &Path,
    width: usize,
    height: usize,
    gray: &[u16],
) -> Result<(), IoError> {
    let (w, h) = check_len(path, width, height, 1, gray.len())?;
    encode(path, &u16_to_ne_bytes(gray), w, h, ExtendedColorType::L16)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn gray16_round_trip() {
        let dir = temp_dir("png-gray16");
        let path = dir.join("g.png");
        let data = [0u16, 1, 256, 65535, 4660, 43981];
        write_png_gray16(&path, 3, 2, &data).unwrap();
        match read_png(&path).unwrap() {
            DynamicImage::ImageLuma16(img) => assert_eq!(img.into_raw(), data.to_vec()),
            other => panic!("unexpected layout {}", layout_name(&other)),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rgb_picture_round_trip() {
        let dir = temp_dir("png-rgb-grid");
        let path = dir.join("p.png");
        let img = Grid::from_fn(3, 2, |c, r| [c as u8, r as u8, 200]);
        write_rgb_png(&path, &img).unwrap();
        match read_png(&path).unwrap() {
            DynamicImage::ImageRgb8(back) => {
                assert_eq!((back.width(), back.height()), (3, 2));
                assert_eq!(back.get_pixel(2, 1).0, [2, 1, 200]);
                assert_eq!(back.get_pixel(0, 0).0, [0, 0, 200]);
            }
            other => panic!("unexpected layout {}", layout_name(&other)),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wrong_length_errors() {
        let dir = temp_dir("png-len");
        let path = dir.join("x.png");
        let err = write_png_rgb8(&path, 2, 2, &[0; 11]).unwrap_err();
        assert!(
            err.to_string().contains("needs 12 samples, got 11"),
            "{err}"
        );
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn not_a_png_errors() {
        let dir = temp_dir("png-sig");
        let path = dir.join("fake.png");
        std::fs::write(&path, b"hello, this is text").unwrap();
        let err = read_png(&path).unwrap_err();
        assert!(
            err.to_string().starts_with("PNG signature missing"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
