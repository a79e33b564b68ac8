//! DiLiGenT photometric-stereo object folders (Shi et al., "A Benchmark
//! Dataset and Evaluation for Non-Lambertian and Uncalibrated Photometric
//! Stereo", CVPR 2016): reading, writing and finding them. The layout is
//! documented on [`DiligentObject`].

use std::path::{Path, PathBuf};

use image::DynamicImage;
use rayon::prelude::*;
use relief_geom::{DepthMap, Grid, Intrinsics, Mask, NormalFrame, NormalMap};

use crate::error::{file_name, folder_name, read_bytes};
use crate::mat::{is_v73, parse_mat, write_mat_v5};
use crate::png::{layout_name, read_png, write_png_gray8, write_png_rgb16};
use crate::{
    default_mask, read_depth, read_intrinsics, read_mask, read_normal_map, write_npy_f32,
    write_text, IoError,
};

/// Focal length along x (pixels) of the DiLiGenT camera, used when an
/// object has no `K.txt`: `K[0][0]` = 3.772077471010729823e+03 of the
/// `K.txt` that BiNI ships with each DiLiGenT object
/// (`data/Fig7_diligent/*/K.txt`, all eight identical).
pub const DILIGENT_FX: f64 = 3772.07747101073;
/// Focal length along y (pixels) of the DiLiGenT camera: `K[1][1]` =
/// 3.759005431071329895e+03 of BiNI's `Fig7_diligent/*/K.txt`.
pub const DILIGENT_FY: f64 = 3759.00543107133;
/// Principal point column (pixels) of the DiLiGenT camera: `K[0][2]` of
/// BiNI's `Fig7_diligent/*/K.txt`.
pub const DILIGENT_CX: f64 = 305.875;
/// Principal point row (pixels) of the DiLiGenT camera: `K[1][2]` of BiNI's
/// `Fig7_diligent/*/K.txt`.
pub const DILIGENT_CY: f64 = 255.125;

/// The DiLiGenT camera ([`DILIGENT_FX`], [`DILIGENT_FY`], [`DILIGENT_CX`],
/// [`DILIGENT_CY`]), for objects without a `K.txt`.
pub fn diligent_intrinsics() -> Intrinsics {
    Intrinsics {
        fx: DILIGENT_FX,
        fy: DILIGENT_FY,
        cx: DILIGENT_CX,
        cy: DILIGENT_CY,
    }
}

const FILENAMES: &str = "filenames.txt";
const LIGHT_DIRECTIONS: &str = "light_directions.txt";
const LIGHT_INTENSITIES: &str = "light_intensities.txt";
const MASK: &str = "mask.png";
const NORMAL_GT_MAT: &str = "Normal_gt.mat";
const NORMAL_GT_PNG: &str = "Normal_gt.png";
const NORMAL_GT_VAR: &str = "Normal_gt";
const K_TXT: &str = "K.txt";
const DEPTH_NPY: &str = "depth_gt.npy";
const DEPTH_NPZ: &str = "depth_gt.npz";

/// One DiLiGenT object, in relief's conventions.
///
/// On disk (DiLiGenT's `pmsData/<obj>PNG/`, Shi et al., CVPR 2016) an object
/// is a folder of:
/// - `001.png` ... `096.png`: 16-bit RGB images, linear;
/// - `filenames.txt`: one image file name per line, in light order;
/// - `light_directions.txt`: one `x y z` per line (x right, y up, z toward
///   the camera), pointing from the object toward the light;
/// - `light_intensities.txt`: one `r g b` per line, each channel's intensity;
/// - `mask.png`: 8-bit, non-zero inside (gray or RGB);
/// - `Normal_gt.mat` (MATLAB level 5, variable `Normal_gt`, `H x W x 3`
///   double, x right / y up / z toward the camera, zeros outside the object)
///   or `Normal_gt.png` (8- or 16-bit, OpenGL encoding `(n + 1) / 2`);
/// - optionally `K.txt` (the 3 x 3 camera matrix) and, relief's addition for
///   synthetic data, `depth_gt.npy` / `depth_gt.npz` (key `depth_gt`, as the
///   BiNI data ships it).
#[derive(Clone, Debug, PartialEq)]
pub struct DiligentObject {
    /// The folder's name, e.g. `bearPNG`.
    pub name: String,
    /// The image file names, as listed in `filenames.txt`.
    pub filenames: Vec<String>,
    /// The images, in `filenames` order: raw 16-bit value / 65535, linear,
    /// not divided by the light intensities.
    pub images: Vec<Grid<[f64; 3]>>,
    /// Unit directions toward each light in the camera frame (x right,
    /// y down, z forward): the file's `(x, y, z)` becomes `(x, -y, -z)`.
    pub light_directions: Vec<[f64; 3]>,
    /// Each light's per-channel (RGB) intensity, as in the file.
    pub light_intensities: Vec<[f64; 3]>,
    /// The object's pixels.
    pub mask: Mask,
    /// The ground-truth normals in the camera frame; NaN outside the mask and
    /// where the ground truth is zero (or, from `Normal_gt.png`, not a unit
    /// vector by [`default_mask`]'s rule).
    pub normals_gt: Option<NormalMap>,
    /// The ground-truth depth (millimetres for DiLiGenT), NaN where unknown.
    pub depth_gt: Option<DepthMap>,
    /// The camera: from `K.txt`, else [`diligent_intrinsics`].
    pub intrinsics: Intrinsics,
    /// Whether `intrinsics` came from the folder's `K.txt`.
    pub intrinsics_from_file: bool,
}

fn diligent_error(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Diligent {
        problem: problem.into(),
        path: path.to_path_buf(),
    }
}

fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|_| {
        diligent_error(
            path,
            format!("{} is not a text file (invalid UTF-8)", file_name(path)),
        )
    })
}

/// The non-blank lines of `filenames.txt`, trimmed.
fn read_filenames(path: &Path) -> Result<Vec<String>, IoError> {
    let names: Vec<String> = read_text(path)?
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect();
    if names.is_empty() {
        return Err(diligent_error(path, "filenames.txt lists no images"));
    }
    Ok(names)
}

/// Three numbers per non-blank line (separated by whitespace or commas),
/// with their 1-based line numbers.
fn read_triples(path: &Path, what: &str) -> Result<Vec<(usize, [f64; 3])>, IoError> {
    let name = file_name(path);
    let mut out = Vec::new();
    for (i, line) in read_text(path)?.lines().enumerate() {
        let tokens: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .collect();
        if tokens.is_empty() {
            continue;
        }
        let line_no = i + 1;
        if tokens.len() != 3 {
            return Err(diligent_error(
                path,
                format!(
                    "{name} line {line_no} holds {} values; a {what} needs 3",
                    tokens.len()
                ),
            ));
        }
        let mut v = [0.0; 3];
        for (slot, token) in v.iter_mut().zip(&tokens) {
            *slot = token
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    diligent_error(
                        path,
                        format!(
                            "{name} line {line_no} holds {token:?}, which is not a finite number"
                        ),
                    )
                })?;
        }
        out.push((line_no, v));
    }
    Ok(out)
}

/// Unit camera-frame directions toward the lights.
fn read_light_directions(path: &Path) -> Result<Vec<[f64; 3]>, IoError> {
    let raw = read_triples(path, "light direction")?;
    raw.iter()
        .map(|&(line_no, v)| {
            let len = relief_geom::norm3(v);
            if len == 0.0 {
                return Err(diligent_error(
                    path,
                    format!(
                        "{} line {line_no} is the zero vector; a light direction needs a length",
                        file_name(path)
                    ),
                ));
            }
            let unit = v.map(|c| c / len);
            Ok(NormalFrame::OpenGl.to_camera(unit))
        })
        .collect()
}

fn read_light_intensities(path: &Path) -> Result<Vec<[f64; 3]>, IoError> {
    let raw = read_triples(path, "light intensity")?;
    if let Some((line_no, v)) = raw.iter().find(|(_, v)| v.iter().any(|&c| c <= 0.0)) {
        return Err(diligent_error(
            path,
            format!(
                "{} line {line_no} is {v:?}; light intensities must be positive",
                file_name(path)
            ),
        ));
    }
    Ok(raw.into_iter().map(|(_, v)| v).collect())
}

/// Decodes one 16-bit RGB image to values in `0..=1`.
fn read_image16(path: &Path) -> Result<Grid<[f64; 3]>, IoError> {
    match read_png(path)? {
        DynamicImage::ImageRgb16(buf) => {
            let (w, h) = (buf.width() as usize, buf.height() as usize);
            let data = buf
                .pixels()
                .map(|p| p.0.map(|v| v as f64 / 65535.0))
                .collect();
            Ok(Grid::from_vec(w, h, data).expect("decoder size"))
        }
        other => Err(diligent_error(
            path,
            format!(
                "image is {}; DiLiGenT images are 16-bit RGB",
                layout_name(&other)
            ),
        )),
    }
}

fn count_mismatch(path: &Path, lines: usize, images: usize) -> IoError {
    diligent_error(
        path,
        format!(
            "{} has {lines} lines but {FILENAMES} lists {images} images",
            file_name(path)
        ),
    )
}

fn size_text((w, h): (usize, usize)) -> String {
    format!("{w} x {h}")
}

/// Reads a DiLiGenT object folder (the layout of [`DiligentObject`]).
///
/// Images are decoded in parallel. The checks, each an error naming the
/// file: `filenames.txt`, both light files and `mask.png` must exist; the
/// light files need one line of 3 finite numbers per image, directions
/// non-zero (they are normalised), intensities positive; every image must be
/// 16-bit RGB and of one size, which the mask and any ground truth share; a
/// MATLAB v7.3 (HDF5) `Normal_gt.mat` is refused unless a `Normal_gt.png`
/// is there too, which is then read instead. Nothing is written.
pub fn read_diligent_object(dir: &Path) -> Result<DiligentObject, IoError> {
    let filenames = read_filenames(&dir.join(FILENAMES))?;
    let n = filenames.len();
    let directions_path = dir.join(LIGHT_DIRECTIONS);
    let light_directions = read_light_directions(&directions_path)?;
    if light_directions.len() != n {
        return Err(count_mismatch(&directions_path, light_directions.len(), n));
    }
    let intensities_path = dir.join(LIGHT_INTENSITIES);
    let light_intensities = read_light_intensities(&intensities_path)?;
    if light_intensities.len() != n {
        return Err(count_mismatch(
            &intensities_path,
            light_intensities.len(),
            n,
        ));
    }
    let mask_path = dir.join(MASK);
    if !mask_path.is_file() {
        return Err(diligent_error(
            &mask_path,
            "DiLiGenT mask is missing (an object folder needs mask.png)",
        ));
    }
    let mask = read_mask(&mask_path, None)?;

    let decoded: Vec<Result<Grid<[f64; 3]>, IoError>> = filenames
        .par_iter()
        .map(|f| read_image16(&dir.join(f)))
        .collect();
    let mut images = Vec::with_capacity(n);
    for (result, f) in decoded.into_iter().zip(&filenames) {
        let image = result?;
        if let Some(first) = images.first().map(Grid::size) {
            if image.size() != first {
                return Err(diligent_error(
                    &dir.join(f),
                    format!(
                        "image is {} but {} is {}; DiLiGenT images share one size",
                        size_text(image.size()),
                        filenames[0],
                        size_text(first)
                    ),
                ));
            }
        }
        images.push(image);
    }
    let size = images[0].size();
    if mask.size() != size {
        return Err(diligent_error(
            &mask_path,
            format!(
                "mask is {} but the images are {}",
                size_text(mask.size()),
                size_text(size)
            ),
        ));
    }

    let normals_gt = read_normals_gt(dir, &mask)?;
    let depth_gt = read_depth_gt(dir, size)?;
    let k_path = dir.join(K_TXT);
    let (intrinsics, intrinsics_from_file) = if k_path.is_file() {
        (read_intrinsics(&k_path)?, true)
    } else {
        (diligent_intrinsics(), false)
    };
    Ok(DiligentObject {
        name: folder_name(dir),
        filenames,
        images,
        light_directions,
        light_intensities,
        mask,
        normals_gt,
        depth_gt,
        intrinsics,
        intrinsics_from_file,
    })
}

/// `Normal_gt.mat`, else `Normal_gt.png`, else `None`.
fn read_normals_gt(dir: &Path, mask: &Mask) -> Result<Option<NormalMap>, IoError> {
    let (w, h) = mask.size();
    let mat_path = dir.join(NORMAL_GT_MAT);
    let png_path = dir.join(NORMAL_GT_PNG);
    if mat_path.is_file() {
        let bytes = read_bytes(&mat_path)?;
        if !(is_v73(&bytes) && png_path.is_file()) {
            let a = parse_mat(&bytes, Some(NORMAL_GT_VAR), &mat_path)?;
            if a.dims != [h, w, 3] {
                let dims: Vec<String> = a.dims.iter().map(|d| d.to_string()).collect();
                return Err(diligent_error(
                    &mat_path,
                    format!(
                        "{NORMAL_GT_VAR} is {} but the images are {h} x {w} x 3 (rows x columns)",
                        dims.join(" x ")
                    ),
                ));
            }
            let normals = Grid::from_fn(w, h, |col, row| {
                let v = [0, 1, 2].map(|k| a.at3(row, col, k));
                let usable = mask.at(col, row)
                    && v.iter().all(|c| c.is_finite())
                    && v.iter().any(|&c| c != 0.0);
                if usable {
                    NormalFrame::OpenGl.to_camera(v)
                } else {
                    [f64::NAN; 3]
                }
            });
            return Ok(Some(normals));
        }
    }
    if !png_path.is_file() {
        return Ok(None);
    }
    let loaded = read_normal_map(&png_path, NormalFrame::OpenGl, [false; 3])?;
    if loaded.normals.size() != (w, h) {
        return Err(diligent_error(
            &png_path,
            format!(
                "normal map is {} but the images are {}",
                size_text(loaded.normals.size()),
                size_text((w, h))
            ),
        ));
    }
    let usable = default_mask(&loaded);
    let normals = Grid::from_fn(w, h, |col, row| {
        if mask.at(col, row) && usable.at(col, row) {
            loaded.normals.at(col, row)
        } else {
            [f64::NAN; 3]
        }
    });
    Ok(Some(normals))
}

/// `depth_gt.npy`, else `depth_gt.npz`, else `None`.
fn read_depth_gt(dir: &Path, size: (usize, usize)) -> Result<Option<DepthMap>, IoError> {
    let Some(path) = [DEPTH_NPY, DEPTH_NPZ]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
    else {
        return Ok(None);
    };
    let depth = read_depth(&path)?;
    if depth.size() != size {
        return Err(diligent_error(
            &path,
            format!(
                "depth map is {} but the images are {}",
                size_text(depth.size()),
                size_text(size)
            ),
        ));
    }
    Ok(Some(depth))
}

/// The DiLiGenT object folders at `dir`: `dir` itself if it holds
/// `filenames.txt`, else its immediate subfolders that do, sorted by name.
/// An error if there are none.
pub fn find_diligent_objects(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    if dir.join(FILENAMES).is_file() {
        return Ok(vec![dir.to_path_buf()]);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::read(dir, e))?;
    let mut found = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| IoError::read(dir, e))?.path();
        if path.is_dir() && path.join(FILENAMES).is_file() {
            found.push(path);
        }
    }
    if found.is_empty() {
        return Err(diligent_error(
            dir,
            "no DiLiGenT object found (no filenames.txt in the folder or its subfolders)",
        ));
    }
    found.sort();
    Ok(found)
}

/// Checks that an object can be written as a folder that
/// [`read_diligent_object`] reads back.
fn check_writable(dir: &Path, obj: &DiligentObject) -> Result<(), IoError> {
    let n = obj.filenames.len();
    let bad = |file: &str, problem: String| Err(IoError::bad_input(&dir.join(file), problem));
    if n == 0 {
        return bad(FILENAMES, "the object has no images".to_string());
    }
    for (what, file, len) in [
        ("images", FILENAMES, obj.images.len()),
        (
            "light directions",
            LIGHT_DIRECTIONS,
            obj.light_directions.len(),
        ),
        (
            "light intensities",
            LIGHT_INTENSITIES,
            obj.light_intensities.len(),
        ),
    ] {
        if len != n {
            return bad(
                file,
                format!("the object has {len} {what} for {n} file names"),
            );
        }
    }
    for (i, f) in obj.filenames.iter().enumerate() {
        let plain = !f.is_empty()
            && f.trim() == f
            && !f.contains(['/', '\\', '\n', '\r'])
            && f.to_ascii_lowercase().ends_with(".png")
            && f != MASK
            && f != NORMAL_GT_PNG
            && !obj.filenames[..i].contains(f);
        if !plain {
            return bad(
                FILENAMES,
                format!("image file name {f:?} is not a unique plain .png name in the folder"),
            );
        }
    }
    let size = obj.mask.size();
    if size.0 == 0 || size.1 == 0 {
        return bad(MASK, format!("the mask is {} (no pixels)", size_text(size)));
    }
    if let Some((f, img)) = obj
        .filenames
        .iter()
        .zip(&obj.images)
        .find(|(_, img)| img.size() != size)
    {
        return bad(
            f,
            format!(
                "image is {} but the mask is {}",
                size_text(img.size()),
                size_text(size)
            ),
        );
    }
    if let Some(i) = obj
        .light_directions
        .iter()
        .position(|v| !v.iter().all(|c| c.is_finite()) || relief_geom::norm3(*v) == 0.0)
    {
        return bad(
            LIGHT_DIRECTIONS,
            format!("light direction {} is {:?}", i + 1, obj.light_directions[i]),
        );
    }
    if let Some(i) = obj
        .light_intensities
        .iter()
        .position(|v| !v.iter().all(|&c| c.is_finite() && c > 0.0))
    {
        return bad(
            LIGHT_INTENSITIES,
            format!(
                "light intensity {} is {:?}; intensities must be positive",
                i + 1,
                obj.light_intensities[i]
            ),
        );
    }
    if let Some(normals) = &obj.normals_gt {
        if normals.size() != size {
            return bad(
                NORMAL_GT_MAT,
                format!(
                    "normals are {} but the mask is {}",
                    size_text(normals.size()),
                    size_text(size)
                ),
            );
        }
    }
    if let Some(depth) = &obj.depth_gt {
        if depth.size() != size {
            return bad(
                DEPTH_NPY,
                format!(
                    "depth is {} but the mask is {}",
                    size_text(depth.size()),
                    size_text(size)
                ),
            );
        }
    }
    Ok(())
}

/// The file frame's text of three numbers per line (shortest round-trip
/// decimal form).
fn triples_text(values: impl Iterator<Item = [f64; 3]>) -> String {
    values
        .map(|v| format!("{} {} {}\n", v[0], v[1], v[2]))
        .collect()
}

/// Writes `obj` as a DiLiGenT object folder at `dir` (created if needed),
/// every file atomically; the folder as a whole is not, and files already
/// there that the object does not name are left as they are.
///
/// Written: the images as 16-bit RGB PNGs (`round(v * 65535)` clamped to
/// `0..=65535`, NaN as 0) under their `filenames`, `filenames.txt`, the two
/// light files in the file frame (x right, y up, z toward the camera),
/// `mask.png` (8-bit, 0 / 255), `Normal_gt.mat` (compressed level-5, file
/// frame, zeros outside the mask and where NaN) if `normals_gt` is set,
/// `K.txt` if `intrinsics_from_file`, and `depth_gt.npy` (float32) if
/// `depth_gt` is set. An object that [`read_diligent_object`] could not read
/// back (counts or sizes that disagree, zero light directions, non-positive
/// intensities, file names that are not plain unique `.png` names) is an
/// error before anything is written.
pub fn write_diligent_object(dir: &Path, obj: &DiligentObject) -> Result<(), IoError> {
    check_writable(dir, obj)?;
    std::fs::create_dir_all(dir).map_err(|error| IoError::Write {
        path: dir.to_path_buf(),
        error,
    })?;
    let (w, h) = obj.mask.size();
    let written: Vec<Result<(), IoError>> = obj
        .filenames
        .par_iter()
        .zip(&obj.images)
        .map(|(f, img)| {
            let samples: Vec<u16> = img
                .as_slice()
                .iter()
                .flat_map(|p| p.map(|v| (v * 65535.0).round().clamp(0.0, 65535.0) as u16))
                .collect();
            write_png_rgb16(&dir.join(f), w, h, &samples)
        })
        .collect();
    written.into_iter().collect::<Result<(), IoError>>()?;

    let mut names = obj.filenames.join("\n");
    names.push('\n');
    write_text(&dir.join(FILENAMES), &names)?;
    let to_file = |v: &[f64; 3]| NormalFrame::OpenGl.from_camera(*v);
    write_text(
        &dir.join(LIGHT_DIRECTIONS),
        &triples_text(obj.light_directions.iter().map(to_file)),
    )?;
    write_text(
        &dir.join(LIGHT_INTENSITIES),
        &triples_text(obj.light_intensities.iter().copied()),
    )?;
    let mask: Vec<u8> = obj
        .mask
        .as_slice()
        .iter()
        .map(|&m| if m { 255 } else { 0 })
        .collect();
    write_png_gray8(&dir.join(MASK), w, h, &mask)?;
    if let Some(normals) = &obj.normals_gt {
        // H x W x 3, column-major: (row, col, k) at row + h * (col + w * k).
        let mut data = vec![0.0; w * h * 3];
        for row in 0..h {
            for col in 0..w {
                let n = normals.at(col, row);
                if obj.mask.at(col, row) && n.iter().all(|c| c.is_finite()) {
                    let f = to_file(&n);
                    for k in 0..3 {
                        data[row + h * (col + w * k)] = f[k];
                    }
                }
            }
        }
        write_mat_v5(
            &dir.join(NORMAL_GT_MAT),
            NORMAL_GT_VAR,
            &[h, w, 3],
            &data,
            true,
        )?;
    }
    if obj.intrinsics_from_file {
        let k = &obj.intrinsics;
        write_text(
            &dir.join(K_TXT),
            &format!("{} 0 {}\n0 {} {}\n0 0 1\n", k.fx, k.cx, k.fy, k.cy),
        )?;
    }
    if let Some(depth) = &obj.depth_gt {
        write_npy_f32(&dir.join(DEPTH_NPY), depth)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn light_lines() {
        let dir = temp_dir("diligent-lights");
        let path = dir.join(LIGHT_DIRECTIONS);
        std::fs::write(&path, "0 0 2\n\n 3e-1, -4e-1 0\n").unwrap();
        let l = read_light_directions(&path).unwrap();
        assert_eq!(l, vec![[0.0, -0.0, -1.0], [0.6, 0.8, -0.0]]);
        std::fs::write(&path, "0 0 1\n0 1\n").unwrap();
        let e = read_light_directions(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("light_directions.txt line 2 holds 2 values"),
            "{e}"
        );
        std::fs::write(&path, "0 0 1\n0 nan 1\n").unwrap();
        let e = read_light_directions(&path).unwrap_err().to_string();
        assert!(e.contains("line 2 holds \"nan\""), "{e}");
        let path = dir.join(LIGHT_INTENSITIES);
        std::fs::write(&path, "1 1 1\n1 0 1\n").unwrap();
        let e = read_light_intensities(&path).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("positive"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
