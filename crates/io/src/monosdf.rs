//! DTU scans in MonoSDF's preprocessed layout (Yu et al., "MonoSDF:
//! Exploring Monocular Geometric Cues for Neural Implicit Surface
//! Reconstruction", NeurIPS 2022): square centre crops of DTU's images with
//! monocular normal predictions (Omnidata) per view.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use relief_geom::{box_downscale_normals, unit_or_nan, NormalMap, Rigid3};
use relief_geom::{decompose_projection, mat34_mul_mat4, mat4_top_rows, Camera, Grid, Intrinsics};

use crate::dtu::{
    dtu_error, read_cameras, size_text, DtuReadOptions, DtuScan, CAMERA_FILES, IMAGE_DIRS,
};
use crate::error::{file_name, folder_name, read_bytes};
use crate::npy::{read_npy_bytes, shape_text};
use crate::IoError;

/// Width of the DTU capture that MonoSDF's `world_mat_i` describe, pixels.
pub const MONOSDF_CAPTURE_WIDTH: usize = 1600;
/// Height of the DTU capture that MonoSDF's `world_mat_i` describe, pixels:
/// also the side of the square centre crop the images are resized from.
pub const MONOSDF_CAPTURE_HEIGHT: usize = 1200;
/// Decoded normals (`2 v - 1`) whose length lies outside this range are
/// not predictions (NaN); Omnidata's lie within about 0.54 to 1.27 on DTU
/// scan 24.
pub const MONOSDF_NORMAL_LENGTH_RANGE: [f64; 2] = [0.5, 1.5];

const RGB_SUFFIX: &str = "_rgb.png";
const NORMAL_SUFFIX: &str = "_normal.npy";

/// Whether `dir` looks like a MonoSDF DTU scan: it holds `000000_rgb.png`
/// and `cameras.npz`, and no `image/` or `images/` folder (which would make
/// it an IDR or NeuS scan, read by [`read_dtu_scan`](crate::read_dtu_scan)).
pub fn is_monosdf_scan(dir: &Path) -> bool {
    dir.join(format!("000000{RGB_SUFFIX}")).is_file()
        && dir.join(CAMERA_FILES[0]).is_file()
        && !IMAGE_DIRS.iter().any(|d| dir.join(d).is_dir())
}

/// The `NNNNNN_rgb.png` files of `dir` in view order, with their digit
/// stems; indices `0..n` without gaps or repeats.
fn rgb_files(dir: &Path) -> Result<Vec<(String, PathBuf)>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::read(dir, e))?;
    let mut indexed = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| IoError::read(dir, e))?.path();
        let name = file_name(&path);
        let Some(stem) = name.strip_suffix(RGB_SUFFIX) else {
            continue;
        };
        let Ok(index) = stem.parse::<usize>() else {
            return Err(dtu_error(
                &path,
                "MonoSDF image is not named by a view index (000000_rgb.png, 000001_rgb.png, ...)",
            ));
        };
        indexed.push((index, stem.to_string(), path));
    }
    indexed.sort();
    for k in 0..indexed.len() {
        let (index, _, path) = &indexed[k];
        if *index != k {
            return Err(dtu_error(
                path,
                format!(
                    "MonoSDF images are not numbered 0..{} without gaps or repeats (view {k} \
                     expected, found {index})",
                    indexed.len()
                ),
            ));
        }
    }
    Ok(indexed.into_iter().map(|(_, s, p)| (s, p)).collect())
}

/// The intrinsics of a MonoSDF image `side x side` pixels, from those of
/// the 1600 x 1200 capture: the centre crop to columns 200 .. 1399, then a
/// resize by `s = side / 1200`. With pixel centres at integer coordinates a
/// capture pixel `u` lands at `s (u - 200 + 0.5) - 0.5`.
fn crop_intrinsics(k: &Intrinsics, side: usize) -> Intrinsics {
    let s = side as f64 / MONOSDF_CAPTURE_HEIGHT as f64;
    let offset = (MONOSDF_CAPTURE_WIDTH - MONOSDF_CAPTURE_HEIGHT) as f64 / 2.0;
    Intrinsics {
        fx: s * k.fx,
        fy: s * k.fy,
        cx: s * (k.cx - offset + 0.5) - 0.5,
        cy: s * (k.cy + 0.5) - 0.5,
    }
}

/// A MonoSDF normal file: float32 `(3, H, W)`, values `v` in `[0, 1]`,
/// decoded as `2 v - 1`, normalised, NaN where the decoded length is outside
/// [`MONOSDF_NORMAL_LENGTH_RANGE`] or not finite.
fn read_monosdf_normals(path: &Path, size: (usize, usize)) -> Result<NormalMap, IoError> {
    let array = read_npy_bytes(&read_bytes(path)?, path)?;
    let (w, h) = size;
    if array.shape != [3, h, w] {
        return Err(dtu_error(
            path,
            format!(
                "MonoSDF normal map has shape {}; the layout stores (3, H, W) = (3, {h}, {w}) for \
                 its {} images",
                shape_text(&array.shape),
                size_text(size)
            ),
        ));
    }
    let plane = w * h;
    let [lo, hi] = MONOSDF_NORMAL_LENGTH_RANGE;
    Ok(Grid::from_fn(w, h, |c, r| {
        let i = r * w + c;
        let v = [0, 1, 2].map(|k| 2.0 * array.data[k * plane + i] - 1.0);
        let n = relief_geom::norm3(v);
        if n >= lo && n <= hi {
            unit_or_nan(v)
        } else {
            [f64::NAN; 3]
        }
    }))
}

/// Reads a DTU scan in MonoSDF's layout, with its predicted normals.
///
/// On disk, a folder (MonoSDF's `scanNN/`) of:
/// - `000000_rgb.png ... 000048_rgb.png`: 8-bit RGB, square (384 x 384),
///   in view order by index (numbered `0..n` without gaps);
/// - `cameras.npz`: `world_mat_i` and `scale_mat_i` as in the IDR layout
///   (see [`DtuScan`]), except that `world_mat_i` is the camera of the
///   original 1600 x 1200 DTU capture, not of these images;
/// - `000000_normal.npy ...` (optional per view): Omnidata's predicted
///   normals, float32 `(3, H, W)` at the image size, values `v` in `[0, 1]`
///   encoding the vector `2 v - 1` in the OpenCV camera frame (x right, y
///   down, z forward; facing the camera, so mostly `z < 0`);
/// - no masks (also depth predictions `*_depth.npy`, ignored).
///
/// Cameras: view `i`'s capture camera is the decomposition of
/// `world_mat_i · scale_mat_i` (unit-sphere frame), as in
/// [`read_dtu_scan`](crate::read_dtu_scan). MonoSDF's images are the centre
/// `1200 x 1200` crop of the capture (columns 200 to 1399) resized to
/// `side x side`; with `s = side / 1200` and pixel centres at integer
/// coordinates, `fx' = s fx`, `fy' = s fy`, `cx' = s (cx - 200 + 0.5) -
/// 0.5`, `cy' = s (cy + 0.5) - 0.5` (MonoSDF's own loader omits the
/// half-pixel terms, a 0.34 px difference at 384). This assumes the capture
/// is DTU's 1600 x 1200 ([`MONOSDF_CAPTURE_WIDTH`] x
/// [`MONOSDF_CAPTURE_HEIGHT`]), which the files do not record; a principal
/// point outside that frame is refused. Then `options.downscale` applies as
/// in `read_dtu_scan`: images box-filtered, cameras
/// [`Camera::downscaled`].
///
/// Returns the scan (`name` the folder's name, `masks` empty, `world_mats`
/// and `scale_mats` as in the file) and per view the normal map, `None`
/// where the view has no `_normal.npy`: camera frame, unit vectors, NaN
/// where the decoded length is outside [`MONOSDF_NORMAL_LENGTH_RANGE`] (or
/// not finite), box-filtered by the downscale factor like the images and
/// renormalised (NaN where any pixel of a block is NaN). Normals are read
/// also when `options.load_images` is false.
///
/// Errors ([`IoError::Dtu`], naming the file or folder): a downscale of 0
/// or one that leaves no pixels, no `*_rgb.png` files, indices with gaps,
/// no `cameras.npz` or a camera missing from it (as `read_dtu_scan`),
/// images that are not 8-bit RGB, differ in size or are not square, a
/// principal point outside the 1600 x 1200 capture, and a normal file of
/// another shape than `(3, H, W)` at the image size.
pub fn read_monosdf_scan(
    dir: &Path,
    options: &DtuReadOptions,
) -> Result<(DtuScan, Vec<Option<NormalMap>>), IoError> {
    let f = options.downscale;
    if f == 0 {
        return Err(dtu_error(
            dir,
            "DTU downscale factor must be at least 1, got 0",
        ));
    }
    let files = rgb_files(dir)?;
    let n = files.len();
    if n == 0 {
        return Err(dtu_error(
            dir,
            "MonoSDF scan holds no NNNNNN_rgb.png images",
        ));
    }
    let cameras_path = dir.join(CAMERA_FILES[0]);
    if !cameras_path.is_file() {
        return Err(dtu_error(&cameras_path, "MonoSDF scan has no cameras.npz"));
    }
    let image_paths: Vec<PathBuf> = files.iter().map(|(_, p)| p.clone()).collect();
    let (world_mats, scale_mats) = read_cameras(&cameras_path, n)?;

    let (images, size) = crate::dtu::read_scan_images(&image_paths, f, options.load_images)?;
    if size.0 != size.1 {
        return Err(dtu_error(
            &image_paths[0],
            format!(
                "MonoSDF image is {}; the layout's images are square (the centre {MONOSDF_CAPTURE_HEIGHT} \
                 x {MONOSDF_CAPTURE_HEIGHT} crop of DTU's {MONOSDF_CAPTURE_WIDTH} x \
                 {MONOSDF_CAPTURE_HEIGHT} capture, resized)",
                size_text(size)
            ),
        ));
    }
    if size.0 / f == 0 {
        return Err(dtu_error(
            &image_paths[0],
            format!(
                "DTU downscale factor {f} leaves no pixels of the {} images",
                size_text(size)
            ),
        ));
    }

    let mut cameras = Vec::with_capacity(n);
    for i in 0..n {
        let p_unit = mat34_mul_mat4(&mat4_top_rows(&world_mats[i]), &scale_mats[i]);
        let (k, world_from_camera): (Intrinsics, Rigid3) =
            decompose_projection(&p_unit).map_err(|e| {
                dtu_error(
                    &cameras_path,
                    format!("DTU camera {i} (world_mat_{i} · scale_mat_{i}) is unusable: {e}"),
                )
            })?;
        let inside = |v: f64, n: usize| (0.0..=n as f64).contains(&v);
        if !(inside(k.cx, MONOSDF_CAPTURE_WIDTH) && inside(k.cy, MONOSDF_CAPTURE_HEIGHT)) {
            return Err(dtu_error(
                &cameras_path,
                format!(
                    "MonoSDF camera {i} has its principal point at ({:.1}, {:.1}), outside the \
                     {MONOSDF_CAPTURE_WIDTH} x {MONOSDF_CAPTURE_HEIGHT} DTU capture that the \
                     layout's world_mat_i describe",
                    k.cx, k.cy
                ),
            ));
        }
        cameras.push(
            Camera {
                intrinsics: crop_intrinsics(&k, size.0),
                world_from_camera,
                width: size.0,
                height: size.1,
            }
            .downscaled(f),
        );
    }

    let normals = files
        .par_iter()
        .map(|(stem, _)| {
            let path = dir.join(format!("{stem}{NORMAL_SUFFIX}"));
            if !path.is_file() {
                return Ok(None);
            }
            let map = read_monosdf_normals(&path, size)?;
            Ok(Some(box_downscale_normals(&map, f)))
        })
        .collect::<Result<Vec<_>, IoError>>()?;

    let scan = DtuScan {
        name: folder_name(dir),
        image_paths,
        images,
        masks: Vec::new(),
        cameras,
        world_mats,
        scale_mats,
        downscale: f,
    };
    Ok((scan, normals))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::npy::write_npz_f64;
    use crate::test_util::temp_dir;
    use crate::write_png_rgb8;
    use relief_geom::{compose_projection, mat34_to_mat4, mat4_inverse, rotation_about, Mat4};

    #[test]
    fn crop_formula_maps_capture_pixels() {
        let k = Intrinsics::new(2892.33, 2883.18, 823.21, 619.07).unwrap();
        let c = crop_intrinsics(&k, 384);
        // A capture pixel centre u lands at s (u - 200 + 0.5) - 0.5: the
        // crop's first and last columns span the whole image.
        let s = 0.32;
        let ray = [0.01, -0.02, 1.0];
        let (u, v) = (k.fx * ray[0] + k.cx, k.fy * ray[1] + k.cy);
        let p = c.project(ray);
        assert!((p[0] - (s * (u - 200.0 + 0.5) - 0.5)).abs() < 1e-9);
        assert!((p[1] - (s * (v + 0.5) - 0.5)).abs() < 1e-9);
        // Capture column 199.5 (the crop's left edge) is image column -0.5.
        let left = Intrinsics { cx: 199.5, ..k };
        assert!((crop_intrinsics(&left, 384).cx + 0.5).abs() < 1e-12);
        let right = Intrinsics { cx: 1399.5, ..k };
        assert!((crop_intrinsics(&right, 384).cx - 383.5).abs() < 1e-12);
    }

    /// A synthetic MonoSDF folder: `n` square images of side `side` (or
    /// `width x side`), cameras of a 1600 x 1200 capture, a normal file for
    /// view 0 from `normal_values` (shape (3, side, width)).
    fn synthetic(
        dir: &Path,
        n: usize,
        width: usize,
        side: usize,
        normal_values: Option<&[f32]>,
    ) -> Vec<Camera> {
        let k = Intrinsics::new(2900.0, 2890.0, 810.0, 605.0).unwrap();
        let mm_from_unit: Mat4 = [
            [200.0, 0.0, 0.0, 10.0],
            [0.0, 200.0, 0.0, -20.0],
            [0.0, 0.0, 200.0, 600.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let unit_from_mm = mat4_inverse(&mm_from_unit).unwrap();
        let mut arrays = Vec::new();
        let mut cams = Vec::new();
        for i in 0..n {
            let rotation = rotation_about([0.2, 1.0, 0.1], 0.1 * i as f64);
            let centre = [0.3 * i as f64, 0.1, -2.5];
            let world_from_camera = Rigid3 {
                rotation,
                translation: centre,
            };
            let p_unit = compose_projection(&k, &world_from_camera);
            let world = mat34_to_mat4(&mat34_mul_mat4(&p_unit, &unit_from_mm));
            let flat = |m: &Mat4| m.iter().flatten().copied().collect::<Vec<f64>>();
            arrays.push((format!("world_mat_{i}"), vec![4, 4], flat(&world)));
            arrays.push((format!("scale_mat_{i}"), vec![4, 4], flat(&mm_from_unit)));
            write_png_rgb8(
                &dir.join(format!("{i:06}_rgb.png")),
                width,
                side,
                &vec![(40 * i) as u8; width * side * 3],
            )
            .unwrap();
            cams.push(Camera {
                intrinsics: k,
                world_from_camera,
                width: 1600,
                height: 1200,
            });
        }
        write_npz_f64(&dir.join("cameras.npz"), &arrays).unwrap();
        if let Some(values) = normal_values {
            let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            let shape = [3, side, values.len() / (3 * side)];
            std::fs::write(
                dir.join("000000_normal.npy"),
                crate::npy::tests::npy_bytes("<f4", false, &shape, &bytes),
            )
            .unwrap();
        }
        cams
    }

    #[test]
    fn synthetic_scan_reprojects_through_the_crop() {
        let dir = temp_dir("monosdf");
        let side = 24;
        // View 0's normals: (0.5, 0.5, 0) everywhere (vector (0, 0, -1))
        // except pixel (1, 0): (1, 1, 1) (length sqrt 3, dropped).
        let mut values = vec![0.5f32; 3 * side * side];
        values[2 * side * side..].fill(0.0);
        for k in 0..3 {
            values[k * side * side + 1] = 1.0;
        }
        let capture = synthetic(&dir, 3, side, side, Some(&values));
        assert!(is_monosdf_scan(&dir));
        let (scan, normals) = read_monosdf_scan(&dir, &DtuReadOptions::default()).unwrap();
        assert_eq!(scan.name, file_name(&dir));
        let s = side as f64 / 1200.0;
        for (cam, full) in scan.cameras.iter().zip(&capture) {
            for p in [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [-0.3, 0.2, 0.1]] {
                let (a, _) = cam.project(p).unwrap();
                let (b, _) = full.project(p).unwrap();
                assert!((a[0] - (s * (b[0] - 200.0 + 0.5) - 0.5)).abs() < 1e-6);
                assert!((a[1] - (s * (b[1] + 0.5) - 0.5)).abs() < 1e-6);
            }
        }
        assert_eq!(scan.images[2].at(3, 4), [80.0 / 255.0; 3]);
        let m = normals[0].as_ref().unwrap();
        assert!(normals[1].is_none() && normals[2].is_none());
        assert_eq!(m.at(0, 0), [0.0, 0.0, -1.0]);
        assert!(m.at(1, 0)[0].is_nan());
        // Downscaled by 2: the block holding the dropped pixel is NaN.
        let (_, half) = read_monosdf_scan(
            &dir,
            &DtuReadOptions {
                downscale: 2,
                ..Default::default()
            },
        )
        .unwrap();
        let h = half[0].as_ref().unwrap();
        assert_eq!(h.size(), (12, 12));
        assert!(h.at(0, 0)[0].is_nan());
        assert_eq!(h.at(1, 0), [0.0, 0.0, -1.0]);
        // An IDR image folder makes it another layout.
        std::fs::create_dir(dir.join("image")).unwrap();
        assert!(!is_monosdf_scan(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_folders_error_clearly() {
        let opts = DtuReadOptions::default();
        let ends_with = |e: IoError, path: &Path| {
            let msg = e.to_string();
            assert!(msg.ends_with(&path.display().to_string()), "{msg}");
            msg
        };
        // Not square.
        let dir = temp_dir("monosdf-bad");
        synthetic(&dir, 2, 32, 24, None);
        let msg = ends_with(
            read_monosdf_scan(&dir, &opts).unwrap_err(),
            &dir.join("000000_rgb.png"),
        );
        assert!(msg.starts_with("MonoSDF image is 32 x 24; the layout's images are square"));
        std::fs::remove_dir_all(&dir).unwrap();
        // A normal file of the wrong size.
        let dir = temp_dir("monosdf-bad-normals");
        synthetic(&dir, 2, 16, 16, Some(&[0.5; 3 * 16 * 8]));
        let msg = ends_with(
            read_monosdf_scan(&dir, &opts).unwrap_err(),
            &dir.join("000000_normal.npy"),
        );
        assert!(
            msg.starts_with("MonoSDF normal map has shape (3, 16, 8); the layout stores (3, H, W) = (3, 16, 16)"),
            "{msg}"
        );
        std::fs::remove_file(dir.join("000000_normal.npy")).unwrap();
        // A gap in the numbering.
        std::fs::rename(dir.join("000001_rgb.png"), dir.join("000002_rgb.png")).unwrap();
        let msg = ends_with(
            read_monosdf_scan(&dir, &opts).unwrap_err(),
            &dir.join("000002_rgb.png"),
        );
        assert!(msg.contains("not numbered 0..2 without gaps"), "{msg}");
        std::fs::rename(dir.join("000002_rgb.png"), dir.join("000001_rgb.png")).unwrap();
        // Downscale 0; no cameras.
        let msg = ends_with(
            read_monosdf_scan(
                &dir,
                &DtuReadOptions {
                    downscale: 0,
                    ..opts
                },
            )
            .unwrap_err(),
            &dir,
        );
        assert!(msg.contains("at least 1"), "{msg}");
        std::fs::remove_file(dir.join("cameras.npz")).unwrap();
        assert!(!is_monosdf_scan(&dir));
        let msg = ends_with(
            read_monosdf_scan(&dir, &opts).unwrap_err(),
            &dir.join("cameras.npz"),
        );
        assert!(msg.starts_with("MonoSDF scan has no cameras.npz"), "{msg}");
        // No images at all.
        let empty = temp_dir("monosdf-empty");
        let msg = ends_with(read_monosdf_scan(&empty, &opts).unwrap_err(), &empty);
        assert!(msg.starts_with("MonoSDF scan holds no"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::remove_dir_all(&empty).unwrap();
    }
}
