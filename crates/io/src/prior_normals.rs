//! Predicted normal maps for the views of a multi-view scan (priors from a
//! monocular model such as Omnidata or StableNormal), one file per view,
//! and resizing normal maps to a view's image size.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use relief_geom::{norm3, Grid, NormalFrame, NormalMap};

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

/// Below this length a resized or averaged vector has no direction (NaN).
const MIN_LENGTH: f64 = 1e-6;

fn view_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::ViewFiles {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}

/// `v` scaled to unit length, or NaN when it is not finite or (nearly) zero.
pub(crate) fn unit_or_nan(v: [f64; 3]) -> [f64; 3] {
    let n = norm3(v);
    if n.is_finite() && n > MIN_LENGTH {
        v.map(|c| c / n)
    } else {
        [f64::NAN; 3]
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
/// size than `width x height` is then resized by [`resize_normal_map`]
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

/// Resizes a normal map to `width x height` by bilinear interpolation of
/// the vectors, then renormalises.
///
/// Pixel centres are aligned (output pixel `c` samples input column
/// `(c + 0.5) · w_in / width - 0.5`, clamped to the map), so a map resized
/// to its own size is only renormalised. An output pixel is NaN where any
/// input pixel it interpolates with a non-zero weight is NaN (or not
/// finite), and where the interpolated vector is (nearly) zero; priors are
/// never invented at the edge of a masked region. Downsizing by more than 2
/// skips input pixels (bilinear, not an area filter); an empty input map
/// gives an all-NaN output.
pub fn resize_normal_map(map: &NormalMap, width: usize, height: usize) -> NormalMap {
    let (w, h) = map.size();
    if w == 0 || h == 0 {
        return Grid::filled(width, height, [f64::NAN; 3]);
    }
    // Source coordinate, lower tap, upper tap and the upper tap's weight.
    let taps = |n_in: usize, n_out: usize, i: usize| {
        let s = ((i as f64 + 0.5) * n_in as f64 / n_out as f64 - 0.5).clamp(0.0, (n_in - 1) as f64);
        let lo = s.floor() as usize;
        (lo, (lo + 1).min(n_in - 1), s - lo as f64)
    };
    let cols: Vec<_> = (0..width).map(|c| taps(w, width, c)).collect();
    let rows: Vec<_> = (0..height).map(|r| taps(h, height, r)).collect();
    Grid::from_fn(width, height, |c, r| {
        let (x0, x1, tx) = cols[c];
        let (y0, y1, ty) = rows[r];
        let mut sum = [0.0; 3];
        for (x, y, weight) in [
            (x0, y0, (1.0 - tx) * (1.0 - ty)),
            (x1, y0, tx * (1.0 - ty)),
            (x0, y1, (1.0 - tx) * ty),
            (x1, y1, tx * ty),
        ] {
            if weight == 0.0 {
                continue;
            }
            let v = map.at(x, y);
            if !v.iter().all(|c| c.is_finite()) {
                return [f64::NAN; 3];
            }
            for k in 0..3 {
                sum[k] += weight * v[k];
            }
        }
        unit_or_nan(sum)
    })
}

/// A normal map box-filtered by `f` (each output pixel the mean of an
/// `f x f` block, trailing rows and columns dropped, as the DTU images are),
/// renormalised; NaN where any pixel of the block is not finite.
pub(crate) fn box_downscale_normals(map: &NormalMap, f: usize) -> NormalMap {
    if f <= 1 {
        return map.clone();
    }
    Grid::from_fn(map.width() / f, map.height() / f, |c, r| {
        let mut sum = [0.0; 3];
        for y in f * r..f * r + f {
            for x in f * c..f * c + f {
                let v = map.at(x, y);
                if !v.iter().all(|c| c.is_finite()) {
                    return [f64::NAN; 3];
                }
                for k in 0..3 {
                    sum[k] += v[k];
                }
            }
        }
        unit_or_nan(sum)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::tests::npy_bytes;
    use crate::test_util::temp_dir;
    use crate::{write_npy_normals_f32, write_png_rgb16, write_png_rgb8};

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
    fn resize_same_size_upsample_and_nan() {
        let m = field(8, 6);
        let same = resize_normal_map(&m, 8, 6);
        for (a, b) in same.as_slice().iter().zip(m.as_slice()) {
            assert!(close(*a, *b, 1e-15));
        }
        // Doubling: every output pixel lies between its neighbours, unit length.
        let big = resize_normal_map(&m, 16, 12);
        for v in big.as_slice() {
            assert!((norm3(*v) - 1.0).abs() < 1e-12);
        }
        // Pixel-centre alignment: output (1, 1) samples input (0.25, 0.25).
        let want = unit_or_nan(
            [
                (0, 0, 0.5625),
                (1, 0, 0.1875),
                (0, 1, 0.1875),
                (1, 1, 0.0625),
            ]
            .iter()
            .fold([0.0; 3], |s, &(x, y, wt)| {
                let v = m.at(x, y);
                [s[0] + wt * v[0], s[1] + wt * v[1], s[2] + wt * v[2]]
            }),
        );
        assert!(close(big.at(1, 1), want, 1e-12));
        // Corners clamp to the corner pixel.
        assert!(close(big.at(0, 0), m.at(0, 0), 1e-12));
        // A NaN pixel blanks the outputs that interpolate it, no others.
        let mut holed = m.clone();
        holed.set(3, 2, [f64::NAN; 3]);
        let out = resize_normal_map(&holed, 16, 12);
        for r in 0..12 {
            for c in 0..16 {
                let near = (5..=8).contains(&c) && (3..=6).contains(&r);
                assert_eq!(is_nan(out.at(c, r)), near, "({c}, {r})");
            }
        }
        // Opposite vectors cancel: NaN, not an arbitrary direction.
        let flip = Grid::from_fn(2, 1, |c, _| [0.0, 0.0, if c == 0 { 1.0 } else { -1.0 }]);
        assert!(is_nan(resize_normal_map(&flip, 1, 1).at(0, 0)));
        let empty: NormalMap = Grid::filled(0, 0, [0.0; 3]);
        assert!(is_nan(resize_normal_map(&empty, 2, 2).at(1, 1)));
    }

    #[test]
    fn box_downscale_means_blocks_and_keeps_nan() {
        let mut m = field(6, 4);
        let half = box_downscale_normals(&m, 2);
        assert_eq!(half.size(), (3, 2));
        let sum = [(2, 2), (3, 2), (2, 3), (3, 3)]
            .iter()
            .fold([0.0; 3], |s, &(x, y)| {
                let v = m.at(x, y);
                [s[0] + v[0], s[1] + v[1], s[2] + v[2]]
            });
        assert!(close(half.at(1, 1), unit_or_nan(sum), 1e-15));
        m.set(5, 0, [f64::NAN; 3]);
        let half = box_downscale_normals(&m, 2);
        assert!(is_nan(half.at(2, 0)) && !is_nan(half.at(2, 1)) && !is_nan(half.at(1, 0)));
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
