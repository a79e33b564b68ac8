//! DTU MVS scans (Aanæs et al., "Large-Scale Data for Multiple-View
//! Stereopsis", IJCV 2016) in the two preprocessed layouts that surface
//! reconstruction uses: IDR's (also 2DGS's) and NeuS's. The layout is
//! documented on [`DtuScan`]; the writer is in `dtu_write.rs`, evaluation
//! files are in `dtu_eval.rs`.

use std::path::{Path, PathBuf};

use image::DynamicImage;
use rayon::prelude::*;
use relief_geom::{
    box_downscale_rgb, decompose_projection, majority_downscale, mat34_mul_mat4, mat34_to_mat4,
    mat4_top_rows, world_projection_mat, Camera, Grid, Mask, Mat4,
};

use crate::error::{file_name, folder_name, read_bytes};
use crate::npy::{shape_text, NpzReader};
use crate::png::{layout_name, read_png};
use crate::IoError;

/// Image folders, in the order looked for: IDR's, then NeuS's other name.
pub(crate) const IMAGE_DIRS: [&str; 2] = ["image", "images"];
pub(crate) const MASK_DIR: &str = "mask";
/// Camera files, in the order looked for: IDR's, then NeuS's.
pub(crate) const CAMERA_FILES: [&str; 2] = ["cameras.npz", "cameras_sphere.npz"];
/// The largest difference between two views' scale matrices, relative to
/// the largest entry of the first, that still counts as the same matrix.
const SCALE_MAT_TOLERANCE: f64 = 1e-9;
/// A mask pixel is inside when its first channel exceeds this (8-bit
/// values; DTU's masks are anti-aliased, not strictly 0 / 255).
pub const DTU_MASK_THRESHOLD: u8 = 127;

/// One DTU scan in relief's conventions.
///
/// On disk, a folder (`scanNN/` for IDR and 2DGS, `dtu_scanNN/` for NeuS)
/// of:
/// - `image/000000.png ...` (IDR) or `image/000.png ...` / `images/...`
///   (NeuS): 8-bit RGB, 1600 x 1200 for DTU, read in file-name order;
/// - `mask/000.png ...` (optional): one per image, in file-name order,
///   8-bit RGB (or gray) and anti-aliased: a pixel is inside when its first
///   channel is above [`DTU_MASK_THRESHOLD`] (127);
/// - `cameras.npz` (IDR) or `cameras_sphere.npz` (NeuS), with for each view
///   `i = 0 .. N-1` (N = 49 or 64 for DTU) `world_mat_i`, a 4 x 4 matrix
///   whose first three rows are `P = K [R | t]`, mapping DTU-world points
///   (millimetres) to pixels, and `scale_mat_i`, the 4 x 4 similarity that
///   maps the unit sphere around the object to DTU-world millimetres
///   (`x_mm = scale_mat · x_unit`). Other arrays (`camera_mat_i`, inverses)
///   are ignored.
///
/// DTU's scale matrices are one per scan, repeated for every view; reading
/// checks that they agree to `1e-9` relative. The cameras live in the
/// unit-sphere frame, as IDR, NeuS and 2DGS train: view `i`'s camera is the
/// decomposition of `P_i · scale_mat` (see
/// [`relief_geom::decompose_projection`]), and [`DtuScan::mm_from_unit`]
/// takes points back to millimetres for DTU's evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct DtuScan {
    /// The folder's name, e.g. `scan24`.
    pub name: String,
    /// The image files, in view order (file-name order).
    pub image_paths: Vec<PathBuf>,
    /// The images, RGB in `[0, 1]` (8-bit value / 255), box-filtered by
    /// `downscale`; empty when read without images. At 24 bytes a pixel a
    /// 49-view 1600 x 1200 scan takes 2.3 GB (0.56 GB at `downscale` 2).
    pub images: Vec<Grid<[f64; 3]>>,
    /// The masks, one per view, at the images' (downscaled) size; empty
    /// when the scan has no masks (no `mask/` folder, or the MonoSDF
    /// layout). Callers that need masks (DTU's evaluation culls with them)
    /// must check.
    pub masks: Vec<Mask>,
    /// The cameras in the unit-sphere frame, at the (downscaled) image size.
    pub cameras: Vec<Camera>,
    /// `world_mat_i` as in the file (full resolution, millimetres; a 3 x 4
    /// matrix gets the row `(0, 0, 0, 1)`).
    pub world_mats: Vec<Mat4>,
    /// `scale_mat_i` as in the file.
    pub scale_mats: Vec<Mat4>,
    /// The factor the images, masks and cameras were downscaled by (1: none).
    pub downscale: usize,
}

impl DtuScan {
    /// A scan with cameras in the unit-sphere frame and one scale matrix
    /// `mm_from_unit`, with `world_mats` derived by
    /// [`world_projection_mat`](relief_geom::world_projection_mat) (ready
    /// for [`write_dtu_scan_idr`](crate::write_dtu_scan_idr)); `image_paths`
    /// is empty, `downscale` 1. `None` if `mm_from_unit` is not invertible.
    pub fn from_unit_cameras(
        name: &str,
        images: Vec<Grid<[f64; 3]>>,
        masks: Vec<Mask>,
        cameras: Vec<Camera>,
        mm_from_unit: Mat4,
    ) -> Option<DtuScan> {
        let world_mats = cameras
            .iter()
            .map(|c| world_projection_mat(c, &mm_from_unit))
            .collect::<Option<Vec<_>>>()?;
        Some(DtuScan {
            name: name.to_string(),
            image_paths: Vec::new(),
            images,
            masks,
            scale_mats: vec![mm_from_unit; cameras.len()],
            cameras,
            world_mats,
            downscale: 1,
        })
    }

    /// The scan's scale matrix (view 0's; all views share it): unit-sphere
    /// points to DTU-world millimetres, `x_mm = mm_from_unit · x_unit`.
    ///
    /// # Panics
    ///
    /// If the scan has no views ([`read_dtu_scan`] never returns one).
    pub fn mm_from_unit(&self) -> Mat4 {
        self.scale_mats[0]
    }
}

/// How [`read_dtu_scan`] reads a scan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DtuReadOptions {
    /// Downscale factor `f` (1: full size). `f = 2` gives the 800 x 600
    /// images 2DGS trains DTU at. Images are box-filtered (each output pixel
    /// the mean of an `f x f` block; trailing rows and columns that do not
    /// fill a block are dropped); a mask pixel is inside when a strict
    /// majority of its block is (ties are outside); cameras follow
    /// [`Camera::downscaled`], so block centres keep their rays.
    pub downscale: usize,
    /// Whether to decode the images (else `images` is empty and only the
    /// PNG headers are read, for the sizes).
    pub load_images: bool,
}

impl Default for DtuReadOptions {
    fn default() -> Self {
        Self {
            downscale: 1,
            load_images: true,
        }
    }
}

pub(crate) fn dtu_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Dtu {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}

pub(crate) fn size_text((w, h): (usize, usize)) -> String {
    format!("{w} x {h}")
}

/// The `.png` files (any case, not hidden) of a folder, sorted by name.
pub(crate) fn list_pngs(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::read(dir, e))?;
    let mut found = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| IoError::read(dir, e))?.path();
        let name = file_name(&path);
        if !name.starts_with('.') && name.to_ascii_lowercase().ends_with(".png") && path.is_file() {
            found.push(path);
        }
    }
    found.sort();
    Ok(found)
}

/// An 8-bit RGB (or RGBA, alpha dropped) image as values in `[0, 1]`.
pub(crate) fn read_image8(path: &Path) -> Result<Grid<[f64; 3]>, IoError> {
    let img = read_png(path)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let to_unit = |p: &[u8]| [0, 1, 2].map(|c| p[c] as f64 / 255.0);
    let data: Vec<[f64; 3]> = match &img {
        DynamicImage::ImageRgb8(b) => b.pixels().map(|p| to_unit(&p.0)).collect(),
        DynamicImage::ImageRgba8(b) => b.pixels().map(|p| to_unit(&p.0)).collect(),
        other => {
            return Err(dtu_error(
                path,
                format!(
                    "DTU image is {}; the IDR and NeuS layouts use 8-bit RGB",
                    layout_name(other)
                ),
            ))
        }
    };
    Ok(Grid::from_vec(w, h, data).expect("decoder size"))
}

/// A mask: inside where the first channel is above [`DTU_MASK_THRESHOLD`]
/// (16-bit files: above 32767).
fn read_dtu_mask(path: &Path) -> Result<Mask, IoError> {
    let img = read_png(path)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let t8 = DTU_MASK_THRESHOLD;
    let t16 = u16::from(t8) << 8 | 0xff;
    let inside: Vec<bool> = match &img {
        DynamicImage::ImageLuma8(b) => b.pixels().map(|p| p[0] > t8).collect(),
        DynamicImage::ImageLumaA8(b) => b.pixels().map(|p| p[0] > t8).collect(),
        DynamicImage::ImageRgb8(b) => b.pixels().map(|p| p[0] > t8).collect(),
        DynamicImage::ImageRgba8(b) => b.pixels().map(|p| p[0] > t8).collect(),
        DynamicImage::ImageLuma16(b) => b.pixels().map(|p| p[0] > t16).collect(),
        DynamicImage::ImageLumaA16(b) => b.pixels().map(|p| p[0] > t16).collect(),
        DynamicImage::ImageRgb16(b) => b.pixels().map(|p| p[0] > t16).collect(),
        DynamicImage::ImageRgba16(b) => b.pixels().map(|p| p[0] > t16).collect(),
        other => {
            return Err(dtu_error(
                path,
                format!(
                    "DTU mask is {}; a mask needs gray or RGB(A)",
                    layout_name(other)
                ),
            ))
        }
    };
    Ok(Grid::from_vec(w, h, inside).expect("decoder size"))
}

/// A scan's decoded images and their common full-resolution size.
pub(crate) type ScanImages = (Vec<Grid<[f64; 3]>>, (usize, usize));

/// The images of a scan (box-downscaled by `f`, or only their sizes when
/// `load_images` is false, then the list is empty), read in parallel, and
/// their common full-resolution size; an error names an image of another
/// size.
pub(crate) fn read_scan_images(
    image_paths: &[PathBuf],
    f: usize,
    load_images: bool,
) -> Result<ScanImages, IoError> {
    let n = image_paths.len();
    type Decoded = Result<((usize, usize), Option<Grid<[f64; 3]>>), IoError>;
    let decoded: Vec<Decoded> = image_paths
        .par_iter()
        .map(|p| {
            if load_images {
                let img = read_image8(p)?;
                let size = img.size();
                Ok((
                    size,
                    Some(if f > 1 {
                        box_downscale_rgb(&img, f)
                    } else {
                        img
                    }),
                ))
            } else {
                Ok((png_size(p)?, None))
            }
        })
        .collect();
    let mut images = Vec::with_capacity(if load_images { n } else { 0 });
    let mut size = (0, 0);
    for (i, result) in decoded.into_iter().enumerate() {
        let (s, img) = result?;
        if i == 0 {
            size = s;
        } else if s != size {
            return Err(dtu_error(
                &image_paths[i],
                format!(
                    "DTU image is {} but {} is {}; a scan's images share one size",
                    size_text(s),
                    file_name(&image_paths[0]),
                    size_text(size)
                ),
            ));
        }
        images.extend(img);
    }
    Ok((images, size))
}

/// The size of a PNG from its header.
pub(crate) fn png_size(path: &Path) -> Result<(usize, usize), IoError> {
    let reader = image::ImageReader::open(path).map_err(|e| IoError::read(path, e))?;
    let (w, h) = reader
        .with_guessed_format()
        .map_err(|e| IoError::read(path, e))?
        .into_dimensions()
        .map_err(|e| IoError::Png {
            problem: format!("PNG header is truncated or corrupt ({e})"),
            path: path.to_path_buf(),
        })?;
    Ok((w as usize, h as usize))
}

/// `world_mat_i` and `scale_mat_i` for `i` in `0..n`.
pub(crate) fn read_cameras(path: &Path, n: usize) -> Result<(Vec<Mat4>, Vec<Mat4>), IoError> {
    let mut npz = NpzReader::new(read_bytes(path)?, path)?;
    let mut world_mats = Vec::with_capacity(n);
    let mut scale_mats = Vec::with_capacity(n);
    for i in 0..n {
        for (key, out) in [
            (format!("world_mat_{i}"), &mut world_mats),
            (format!("scale_mat_{i}"), &mut scale_mats),
        ] {
            let Some(a) = npz.read(&key)? else {
                let names = npz.names();
                let shown: Vec<&str> = names.iter().take(4).map(String::as_str).collect();
                let more = if names.len() > 4 { ", ..." } else { "" };
                return Err(dtu_error(
                    path,
                    format!(
                        "DTU cameras file has no array {key}, needed for view {i} of the {n} \
                         images (it holds {} arrays: {}{more})",
                        names.len(),
                        shown.join(", ")
                    ),
                ));
            };
            let is_world = key.starts_with("world");
            let m: Mat4 = match (a.shape.as_slice(), is_world) {
                ([4, 4], _) => [0, 1, 2, 3].map(|r| [0, 1, 2, 3].map(|c| a.data[4 * r + c])),
                ([3, 4], true) => {
                    let p = [0, 1, 2].map(|r| [0, 1, 2, 3].map(|c| a.data[4 * r + c]));
                    mat34_to_mat4(&p)
                }
                (shape, _) => {
                    return Err(dtu_error(
                        path,
                        format!(
                            "DTU camera array {key} has shape {}; it must be (4, 4){}",
                            shape_text(shape),
                            if is_world { " or (3, 4)" } else { "" }
                        ),
                    ))
                }
            };
            out.push(m);
        }
    }
    let first = scale_mats[0];
    let scale = first.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    for (i, m) in scale_mats.iter().enumerate().skip(1) {
        let diff = (0..16).fold(0.0f64, |a, k| {
            a.max((m[k / 4][k % 4] - first[k / 4][k % 4]).abs())
        });
        if diff.is_nan() || diff > SCALE_MAT_TOLERANCE * scale {
            return Err(dtu_error(
                path,
                format!(
                    "DTU scale_mat_{i} differs from scale_mat_0 by {:e} relative; DTU's scale \
                     matrices are one per scan (all views alike to {SCALE_MAT_TOLERANCE:e})",
                    diff / scale
                ),
            ));
        }
    }
    Ok((world_mats, scale_mats))
}

/// Reads a DTU scan folder in the IDR or NeuS layout (see [`DtuScan`]).
///
/// Images and masks are decoded in parallel. A scan without a `mask/`
/// folder reads with empty [`DtuScan::masks`]. Errors, each naming the file
/// or folder at fault: no `image/` or `images/` folder, no PNG in it, a
/// `mask/` folder whose mask count is not the image count (both counts
/// named), no `cameras.npz` or `cameras_sphere.npz`, a truncated or corrupt
/// archive, a missing `world_mat_i` or `scale_mat_i` (the key named), a
/// matrix of the wrong shape, scale matrices that differ between views, a
/// projection that is not a skew-free pinhole camera, images of different
/// sizes or masks of another size, images that are not 8-bit RGB, and a
/// downscale factor of 0 or one that leaves no pixels.
pub fn read_dtu_scan(dir: &Path, opts: &DtuReadOptions) -> Result<DtuScan, IoError> {
    let f = opts.downscale;
    if f == 0 {
        return Err(dtu_error(
            dir,
            "DTU downscale factor must be at least 1, got 0",
        ));
    }
    let Some(image_dir) = IMAGE_DIRS.iter().map(|d| dir.join(d)).find(|p| p.is_dir()) else {
        return Err(dtu_error(
            dir,
            "DTU scan has no image/ or images/ folder (IDR and NeuS layouts)",
        ));
    };
    let mask_dir = dir.join(MASK_DIR);
    let Some(cameras_path) = CAMERA_FILES
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
    else {
        return Err(dtu_error(
            &dir.join(CAMERA_FILES[0]),
            "DTU scan has no cameras.npz (IDR) or cameras_sphere.npz (NeuS)",
        ));
    };
    let image_paths = list_pngs(&image_dir)?;
    let n = image_paths.len();
    if n == 0 {
        return Err(dtu_error(&image_dir, "DTU image folder holds no PNG files"));
    }
    // No mask folder: no masks. A folder must hold one mask per image.
    let mask_paths = if mask_dir.is_dir() {
        list_pngs(&mask_dir)?
    } else {
        Vec::new()
    };
    if mask_dir.is_dir() && mask_paths.len() != n {
        return Err(dtu_error(
            &mask_dir,
            format!(
                "DTU mask folder holds {} PNG files but {}/ holds {n} images; each image needs a \
                 mask",
                mask_paths.len(),
                file_name(&image_dir)
            ),
        ));
    }
    let (world_mats, scale_mats) = read_cameras(&cameras_path, n)?;
    let poses = (0..n)
        .map(|i| {
            let p_unit = mat34_mul_mat4(&mat4_top_rows(&world_mats[i]), &scale_mats[i]);
            decompose_projection(&p_unit).map_err(|e| {
                dtu_error(
                    &cameras_path,
                    format!("DTU camera {i} (world_mat_{i} · scale_mat_{i}) is unusable: {e}"),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;

    let (images, size) = read_scan_images(&image_paths, f, opts.load_images)?;
    if size.0 / f == 0 || size.1 / f == 0 {
        return Err(dtu_error(
            &image_paths[0],
            format!(
                "DTU downscale factor {f} leaves no pixels of the {} images",
                size_text(size)
            ),
        ));
    }
    let masks = mask_paths
        .par_iter()
        .map(|p| {
            let m = read_dtu_mask(p)?;
            if m.size() != size {
                return Err(dtu_error(
                    p,
                    format!(
                        "DTU mask is {} but the images are {}",
                        size_text(m.size()),
                        size_text(size)
                    ),
                ));
            }
            Ok(if f > 1 { majority_downscale(&m, f) } else { m })
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    let cameras = poses
        .into_iter()
        .map(|(intrinsics, world_from_camera)| {
            Camera {
                intrinsics,
                world_from_camera,
                width: size.0,
                height: size.1,
            }
            .downscaled(f)
        })
        .collect();
    Ok(DtuScan {
        name: folder_name(dir),
        image_paths,
        images,
        masks,
        cameras,
        world_mats,
        scale_mats,
        downscale: f,
    })
}
