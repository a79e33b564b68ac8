//! Predicted normal maps for the views of a multi-view scan (priors from a
//! monocular model such as Omnidata or StableNormal), one file per view,
//! and resizing normal maps to a view's image size.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use relief_geom::{resize_normal_map, unit_or_nan, NormalFrame, NormalMap};

use crate::error::{extension_lower, file_name};
use crate::normals::{default_mask, read_normal_map};
use crate::IoError;

/// The file types [`read_view_normal_maps`] reads (those of
/// [`read_normal_map`]).
pub const VIEW_NORMAL_EXTENSIONS: [&str; 3] = ["npy", "exr", "png"];

/// The largest relative difference between a normal map's aspect ratio and
/// its view's that [`read_view_normal_maps`] resizes across (1 %); beyond
/// it the map is not an image of that view (e.g. a 4:3 map for a square
/// crop) and resizing would distort it.
pub const MAX_ASPECT_DIFFERENCE: f64 = 0.01;

fn view_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::ViewFiles {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}

/// The files of `dir` with one of `extensions` (any case, not hidden), in
/// view order: every stem must be a view index (`000.npy`, `7.png`,
/// `000012.exr`), sorted by its number, and the indices must be `0..n`
/// without gaps or repeats, so that files are never paired with the wrong
/// view by a text sort (the rule of `recon`'s per-view folders).
pub(crate) fn indexed_view_files(
    dir: &Path,
    extensions: &[&str],
    what: &str,
) -> Result<Vec<PathBuf>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::read(dir, e))?;
    let mut indexed = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| IoError::read(dir, e))?.path();
        if file_name(&path).starts_with('.')
            || !extensions.contains(&extension_lower(&path).as_str())
        {
            continue;
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Ok(index) = stem.parse::<usize>() else {
            return Err(view_error(
                &path,
                format!("{what} must be named by view index (000.png, 7.exr, 000012.npy, ...)"),
            ));
        };
        indexed.push((index, path));
    }
    indexed.sort();
    for k in 0..indexed.len() {
        let (index, path) = &indexed[k];
        if k > 0 && indexed[k - 1].0 == *index {
            return Err(view_error(
                path,
                format!(
                    "two {what} for view {index} ({} and {})",
                    file_name(&indexed[k - 1].1),
                    file_name(path)
                ),
            ));
        }
        if *index != k {
            return Err(view_error(
                path,
                format!(
                    "{what} are not numbered 0..{} without gaps (view {k} expected, found {index})",
                    indexed.len()
                ),
            ));
        }
    }
    Ok(indexed.into_iter().map(|(_, p)| p).collect())
}

/// Reads one predicted normal map per view from `dir`, in the camera frame
/// at `width x height`, for a scan of `views` views.
///
/// The files are those of `dir` with a type [`read_normal_map`] reads
/// (`.npy` H x W x 3, `.exr`, 8- or 16-bit `.png`; see
/// [`VIEW_NORMAL_EXTENSIONS`]), named by view index (`000.npy`, `7.png`,
/// `000012.exr`: the stem parses as an integer), sorted by that number and
/// numbered `0..views` without gaps; hidden files and other types are
/// ignored. Each is read by `read_normal_map(path, frame, [false; 3])`, so
/// its vectors are converted from `frame` to relief's camera frame (OpenCV:
/// x right, y down, z forward).
///
/// `read_normal_map` does not renormalise or judge lengths; here a pixel
/// carries a prior only where [`default_mask`] keeps it: every component
/// finite, length within 0.1 of 1 (in `[0.9, 1.1]`) as decoded, and alpha
/// (for files with alpha) at least 0.5. Such vectors are normalised; every
/// other pixel is NaN (no prior), so 8-bit quantisation is corrected but
/// backgrounds (black, white, zero) never become normals. A map of another
/// size than `width x height` is then resized by [`resize_normal_map`](relief_geom::resize_normal_map)
/// (bilinear, renormalised, NaN where a neighbour is NaN), provided its
/// aspect ratio is within [`MAX_ASPECT_DIFFERENCE`] (1 %) of the view's.
///
/// Files are read in parallel. Errors ([`IoError::ViewFiles`] unless a
/// file's own reader fails; the path last): a folder that cannot be listed,
/// a file not named by a view index, two files for one view, gaps, a count
/// other than `views`, an unreadable map (its reader's error), an aspect
/// ratio off by more than 1 %, and a zero `width` or `height`.
pub fn read_view_normal_maps(
    dir: &Path,
    views: usize,
    frame: NormalFrame,
    width: usize,
    height: usize,
) -> Result<Vec<NormalMap>, IoError> {
    if width == 0 || height == 0 {
        return Err(view_error(
            dir,
            format!("prior normal maps cannot be fitted to a {width} x {height} view (no pixels)"),
        ));
    }
    let files = indexed_view_files(dir, &VIEW_NORMAL_EXTENSIONS, "prior normal maps")?;
    if files.len() != views {
        return Err(view_error(
            dir,
            format!(
                "folder holds {} prior normal maps ({}) but the scan has {views} views",
                files.len(),
                VIEW_NORMAL_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
            ),
        ));
    }
    files
        .par_iter()
        .map(|path| {
            let loaded = read_normal_map(path, frame, [false; 3])?;
            let usable = default_mask(&loaded);
            let mut map = loaded.normals;
            for (v, &ok) in map.as_mut_slice().iter_mut().zip(usable.as_slice()) {
                *v = if ok { unit_or_nan(*v) } else { [f64::NAN; 3] };
            }
            let (w, h) = map.size();
            if (w, h) == (width, height) {
                return Ok(map);
            }
            let aspect = w as f64 / h as f64;
            let view_aspect = width as f64 / height as f64;
            if (aspect / view_aspect - 1.0).abs() > MAX_ASPECT_DIFFERENCE {
                return Err(view_error(
                    path,
                    format!(
                        "prior normal map is {w} x {h} (aspect {aspect:.4}) but the view is \
                         {width} x {height} ({view_aspect:.4}); resizing would distort it by more \
                         than {:.0} %",
                        100.0 * MAX_ASPECT_DIFFERENCE
                    ),
                ));
            }
            Ok(resize_normal_map(&map, width, height))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::tests::npy_bytes;
    use crate::test_util::temp_dir;
    use crate::{write_npy_normals_f32, write_png_rgb16, write_png_rgb8};
    use relief_geom::{norm3, Grid};

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
    }

    fn is_nan(v: [f64; 3]) -> bool {
        v.iter().all(|c| c.is_nan())
    }

    /// A smooth field of unit normals facing the camera (-z).
    fn field(w: usize, h: usize) -> NormalMap {
        Grid::from_fn(w, h, |c, r| {
            let (x, y) = (c as f64 / w as f64 - 0.5, r as f64 / h as f64 - 0.5);
            unit_or_nan([0.6 * x, -0.4 * y, -1.0])
        })
    }

    #[test]
    fn reads_views_in_index_order_converts_and_resizes() {
        let dir = temp_dir("prior-normals");
        // View 0: float32 npy at the view size, camera frame (OpenCV here).
        let m0 = field(8, 6);
        write_npy_normals_f32(&dir.join("000.npy"), &m0).unwrap();
        // View 1: 16-bit PNG at half size, OpenGL encoding of (0.6, 0, 0.8)
        // (OpenCV: (0.6, 0, -0.8)), with one black background pixel.
        let enc = |v: f64| ((v + 1.0) / 2.0 * 65535.0).round() as u16;
        let mut px: Vec<u16> = (0..12)
            .flat_map(|_| [enc(0.6), enc(0.0), enc(0.8)])
            .collect();
        px[..3].copy_from_slice(&[0, 0, 0]);
        write_png_rgb16(&dir.join("1.png"), 4, 3, &px).unwrap();
        // View 2: 8-bit PNG, 10 x 6 (aspect 1.667 vs 1.333): refused later.
        write_png_rgb8(&dir.join("000002.png"), 10, 6, &[128; 180]).unwrap();
        // Ignored: other types and hidden files.
        std::fs::write(dir.join("notes.txt"), b"x").unwrap();
        std::fs::write(dir.join(".003.npy"), b"x").unwrap();

        let err = read_view_normal_maps(&dir, 3, NormalFrame::OpenCv, 8, 6).unwrap_err();
        let bad = dir.join("000002.png");
        let msg = err.to_string();
        assert!(
            msg.starts_with("prior normal map is 10 x 6 (aspect 1.6667) but the view is 8 x 6")
                && msg.ends_with(&bad.display().to_string()),
            "{msg}"
        );
        std::fs::remove_file(&bad).unwrap();
        // 8-bit, 8 x 6: (128, 128, 255) decodes to about (0, 0, 1), length
        // within 0.1 of 1; (128, 128, 128) to about 0, no prior.
        let mut px8 = [128u8; 144];
        for p in px8.chunks_mut(3).skip(1) {
            p[2] = 255;
        }
        write_png_rgb8(&bad, 8, 6, &px8).unwrap();

        let maps = read_view_normal_maps(&dir, 3, NormalFrame::OpenCv, 8, 6).unwrap();
        assert_eq!(maps.len(), 3);
        for (a, b) in maps[0].as_slice().iter().zip(m0.as_slice()) {
            assert!(close(*a, *b, 1e-6));
        }
        // Upsampled 2x: the black pixel blanks its neighbourhood, the rest is
        // the constant vector.
        let m1 = &maps[1];
        assert_eq!(m1.size(), (8, 6));
        assert!(is_nan(m1.at(0, 0)) && is_nan(m1.at(1, 1)));
        assert!(close(m1.at(7, 5), [0.6, 0.0, 0.8], 1e-4));
        let gl = read_view_normal_maps(&dir, 3, NormalFrame::OpenGl, 8, 6).unwrap();
        assert!(close(gl[1].at(7, 5), [0.6, -0.0, -0.8], 1e-4));
        assert!(close(gl[1].at(4, 3), [0.6, 0.0, -0.8], 1e-4));
        // 8-bit: pixel 0 (length ~0.01) has no prior; the others are unit.
        let m2 = &maps[2];
        assert!(is_nan(m2.at(0, 0)));
        assert!(close(m2.at(1, 0), [0.0, 0.0, 1.0], 0.005));
        assert!((norm3(m2.at(1, 0)) - 1.0).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn folder_errors_name_the_problem_and_path() {
        let dir = temp_dir("prior-normals-bad");
        let m = field(4, 3);
        for name in ["0.npy", "1.npy", "3.npy"] {
            write_npy_normals_f32(&dir.join(name), &m).unwrap();
        }
        let read = |views| {
            read_view_normal_maps(&dir, views, NormalFrame::OpenCv, 4, 3)
                .unwrap_err()
                .to_string()
        };
        let e = read(3);
        assert!(
            e.starts_with(
                "prior normal maps are not numbered 0..3 without gaps (view 2 expected, found 3)"
            ) && e.ends_with("3.npy"),
            "{e}"
        );
        std::fs::rename(dir.join("3.npy"), dir.join("2.npy")).unwrap();
        let e = read(49);
        assert!(
            e.starts_with(
                "folder holds 3 prior normal maps (.npy, .exr, .png) but the scan has 49 views"
            ) && e.ends_with(&dir.display().to_string()),
            "{e}"
        );
        write_npy_normals_f32(&dir.join("0002.npy"), &m).unwrap();
        let e = read(3);
        assert!(e.starts_with("two prior normal maps for view 2 ("), "{e}");
        std::fs::remove_file(dir.join("0002.npy")).unwrap();
        std::fs::write(dir.join("view3.png"), b"x").unwrap();
        let e = read(4);
        assert!(
            e.starts_with("prior normal maps must be named by view index")
                && e.ends_with("view3.png"),
            "{e}"
        );
        std::fs::remove_file(dir.join("view3.png")).unwrap();
        // An unreadable map: its reader's error, with its path.
        std::fs::write(
            dir.join("2.npy"),
            npy_bytes("<f4", false, &[3, 4], &[0u8; 48]),
        )
        .unwrap();
        let e = read(3);
        assert!(e.contains("needs H x W x 3") && e.ends_with("2.npy"), "{e}");
        let e = read_view_normal_maps(&dir, 3, NormalFrame::OpenCv, 0, 3).unwrap_err();
        assert!(e.to_string().contains("0 x 3 view (no pixels)"), "{e}");
        let gone = dir.join("gone");
        let e = read_view_normal_maps(&gone, 3, NormalFrame::OpenCv, 4, 3).unwrap_err();
        assert!(e.to_string().starts_with("cannot read file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
