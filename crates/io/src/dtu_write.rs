//! Writing a DTU scan in the IDR layout (see [`DtuScan`]), the inverse of
//! [`read_dtu_scan`](crate::read_dtu_scan).

use std::path::Path;

use rayon::prelude::*;
use relief_geom::{mat4_inverse, world_projection_mat, Mat4};

use crate::dtu::{list_pngs, size_text, DtuScan, CAMERA_FILES, IMAGE_DIRS, MASK_DIR};
use crate::error::file_name;
use crate::npy::write_npz_f64;
use crate::png::write_png_rgb8;
use crate::IoError;

/// Checks that a scan can be written in the IDR layout.
fn check_writable(dir: &Path, scan: &DtuScan) -> Result<(), IoError> {
    let n = scan.cameras.len();
    let bad = |problem: String| Err(IoError::bad_input(dir, problem));
    if n == 0 || n > 1000 {
        return bad(format!(
            "DTU scan has {n} cameras; the IDR layout holds 1 to 1000 views (masks 000.png to \
             999.png)"
        ));
    }
    let with_masks = !scan.masks.is_empty();
    for (what, len) in [
        ("images", scan.images.len()),
        ("masks", if with_masks { scan.masks.len() } else { n }),
        ("scale matrices", scan.scale_mats.len()),
    ] {
        if len != n {
            return bad(format!("DTU scan has {len} {what} for {n} cameras"));
        }
    }
    for (i, cam) in scan.cameras.iter().enumerate() {
        let size = (cam.width, cam.height);
        if size.0 == 0 || size.1 == 0 {
            return bad(format!("DTU camera {i} is {} (no pixels)", size_text(size)));
        }
        let mask_size = scan.masks.get(i).map_or(size, |m| m.size());
        for (what, s) in [("image", scan.images[i].size()), ("mask", mask_size)] {
            if s != size {
                return bad(format!(
                    "DTU {what} {i} is {} but its camera is {}",
                    size_text(s),
                    size_text(size)
                ));
            }
        }
    }
    let first = scan.scale_mats[0];
    if scan.scale_mats.iter().any(|m| *m != first) {
        return bad("DTU scale matrices differ between views; a scan has one".to_string());
    }
    if mat4_inverse(&first).is_none() {
        return bad(format!("DTU scale matrix {first:?} is not invertible"));
    }
    Ok(())
}

/// Refuses to write into a folder that holds PNG files the scan does not
/// name: [`read_dtu_scan`](crate::read_dtu_scan) would read them as further
/// views.
fn check_no_strays(dir: &Path, names: &[String]) -> Result<(), IoError> {
    if !dir.is_dir() {
        return Ok(());
    }
    if let Some(stray) = list_pngs(dir)?
        .iter()
        .find(|p| !names.contains(&file_name(p)))
    {
        return Err(IoError::bad_input(
            stray,
            "DTU folder already holds a PNG file that the scan does not name (it would read \
             back as another view; write into an empty folder)",
        ));
    }
    Ok(())
}

/// Writes `scan` as an IDR-layout folder at `dir` (created if needed), every
/// file atomically: `image/000000.png ...` (8-bit RGB, `round(v * 255)`
/// clamped, NaN as 0), `mask/000.png ...` (8-bit RGB, 0 / 255; no `mask/`
/// folder when `scan.masks` is empty) and `cameras.npz` with float64 4 x 4
/// `world_mat_i` and `scale_mat_i`.
///
/// The cameras (unit-sphere frame) and the scale matrix are the source of
/// truth: `world_mat_i` is recomputed by
/// [`world_projection_mat`](relief_geom::world_projection_mat), so
/// `scan.world_mats`, `image_paths`, `name` and `downscale` are not used.
/// Errors before anything is written: no views or more than 1000, counts or
/// sizes that disagree with the cameras (masks: unless there are none),
/// scale matrices that differ between
/// views or are singular, and PNG files already in `image/` or `mask/` that
/// the scan does not name.
pub fn write_dtu_scan_idr(dir: &Path, scan: &DtuScan) -> Result<(), IoError> {
    check_writable(dir, scan)?;
    let n = scan.cameras.len();
    let image_names: Vec<String> = (0..n).map(|i| format!("{i:06}.png")).collect();
    let mask_names: Vec<String> = (0..n).map(|i| format!("{i:03}.png")).collect();
    let image_dir = dir.join(IMAGE_DIRS[0]);
    let mask_dir = dir.join(MASK_DIR);
    let with_masks = !scan.masks.is_empty();
    check_no_strays(&image_dir, &image_names)?;
    // Stray masks would also read back (as a count mismatch), masks or not.
    check_no_strays(&mask_dir, if with_masks { &mask_names } else { &[] })?;
    let dirs: &[&Path] = if with_masks {
        &[&image_dir, &mask_dir]
    } else {
        &[&image_dir]
    };
    for d in dirs {
        std::fs::create_dir_all(d).map_err(|error| IoError::Write {
            path: d.to_path_buf(),
            error,
        })?;
    }
    (0..n).into_par_iter().try_for_each(|i| {
        let img = &scan.images[i];
        let (w, h) = img.size();
        let rgb: Vec<u8> = img
            .as_slice()
            .iter()
            .flat_map(|p| p.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8))
            .collect();
        write_png_rgb8(&image_dir.join(&image_names[i]), w, h, &rgb)?;
        let Some(mask) = scan.masks.get(i) else {
            return Ok(());
        };
        let mask: Vec<u8> = mask
            .as_slice()
            .iter()
            .flat_map(|&m| [if m { 255 } else { 0 }; 3])
            .collect();
        write_png_rgb8(&mask_dir.join(&mask_names[i]), w, h, &mask)
    })?;
    let mm_from_unit = scan.scale_mats[0];
    let mut arrays = Vec::with_capacity(2 * n);
    for (i, cam) in scan.cameras.iter().enumerate() {
        let world = world_projection_mat(cam, &mm_from_unit).expect("checked invertible");
        let flat = |m: &Mat4| m.iter().flatten().copied().collect::<Vec<f64>>();
        arrays.push((format!("world_mat_{i}"), vec![4, 4], flat(&world)));
        arrays.push((format!("scale_mat_{i}"), vec![4, 4], flat(&mm_from_unit)));
    }
    write_npz_f64(&dir.join(CAMERA_FILES[0]), &arrays)
}
