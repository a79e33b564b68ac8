//! DTU scans (IDR and NeuS layouts) and DTU evaluation files: synthetic
//! scans written and read back, reprojection against the cameras they were
//! built from, downscaling, mask thresholds, and each kind of bad input.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use relief_geom::{
    cross3, mat4_apply_point, mat4_top_rows, normalize3, project_with, Camera, Grid, Intrinsics,
    Mask, Mat4, Rigid3, VoxelMask,
};
use relief_io::{
    read_dtu_eval, read_dtu_scan, read_mat_array, write_dtu_eval, write_dtu_scan_idr, DtuEvalFiles,
    DtuEvalPaths, DtuReadOptions, DtuScan, IoError,
};

const W: usize = 40;
const H: usize = 30;

static N: AtomicU64 = AtomicU64::new(0);

/// A fresh, empty directory under the system temp dir, removed on drop.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(tag: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!(
        "relief-io-dtu-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// DTU-like: scale 203.7 and an offset, as IDR's normalisation makes.
const MM_FROM_UNIT: Mat4 = [
    [203.7, 0.0, 0.0, -18.25],
    [0.0, 203.7, 0.0, 41.5],
    [0.0, 0.0, 203.7, 612.125],
    [0.0, 0.0, 0.0, 1.0],
];

fn intrinsics() -> Intrinsics {
    Intrinsics::new(57.25, 56.5, 19.75, 14.375).unwrap()
}

/// A camera at `centre` looking at the origin, image y toward world +y.
fn look_at(centre: [f64; 3]) -> Rigid3 {
    let z = normalize3([-centre[0], -centre[1], -centre[2]]);
    let x = normalize3(cross3(z, [0.0, -1.0, 0.0]));
    let y = cross3(z, x);
    Rigid3 {
        rotation: [0, 1, 2].map(|i| [x[i], y[i], z[i]]),
        translation: centre,
    }
}

/// `n` cameras on an arc of radius 3 around the unit sphere, slightly above.
fn cameras(n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = -0.8 + 1.6 * i as f64 / (n.max(2) - 1) as f64;
            Camera {
                intrinsics: intrinsics(),
                world_from_camera: look_at([3.0 * a.sin(), -0.7, -3.0 * a.cos()]),
                width: W,
                height: H,
            }
        })
        .collect()
}

/// Images whose values are exact multiples of 1/255 (they survive 8 bits).
fn image(view: usize) -> Grid<[f64; 3]> {
    Grid::from_fn(W, H, |c, r| {
        [
            ((c * 6 + view) % 256) as f64 / 255.0,
            ((r * 8) % 256) as f64 / 255.0,
            ((c * r + 17 * view) % 256) as f64 / 255.0,
        ]
    })
}

fn mask(view: usize) -> Mask {
    Grid::from_fn(W, H, |c, r| {
        let (x, y) = (c as f64 - 19.0 - view as f64, r as f64 - 14.0);
        x * x + y * y < 100.0
    })
}

fn synthetic(n: usize) -> DtuScan {
    DtuScan::from_unit_cameras(
        "scan_synthetic",
        (0..n).map(image).collect(),
        (0..n).map(mask).collect(),
        cameras(n),
        MM_FROM_UNIT,
    )
    .unwrap()
}

/// Points inside the unit sphere, in the unit frame.
fn points() -> Vec<[f64; 3]> {
    (0..40)
        .map(|i| {
            let t = i as f64;
            [
                0.6 * (t * 0.7).sin(),
                0.5 * (t * 1.3).cos(),
                0.6 * (t * 0.37).sin(),
            ]
        })
        .collect()
}

fn ends_with_path(e: &IoError, path: &Path) {
    let msg = e.to_string();
    assert!(msg.ends_with(&path.display().to_string()), "{msg}");
}

/// A synthetic scan of `n` views written at `TMP/scan24`.
fn written(tag: &str, n: usize) -> (Scratch, PathBuf, DtuScan) {
    let tmp = scratch(tag);
    let dir = tmp.0.join("scan24");
    let scan = synthetic(n);
    write_dtu_scan_idr(&dir, &scan).unwrap();
    (tmp, dir, scan)
}

/// Writes float64 arrays into an `.npz` archive with npyz directly.
fn write_npz(path: &Path, arrays: &[(String, Mat4)]) {
    use npyz::WriterBuilder;
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut npz = npyz::npz::NpzWriter::new(file);
    for (name, m) in arrays {
        let mut w = npz
            .array::<f64>(name, Default::default())
            .unwrap()
            .default_dtype()
            .shape(&[4, 4])
            .begin_nd()
            .unwrap();
        w.extend(m.iter().flatten().copied()).unwrap();
        w.finish().unwrap();
    }
}

#[test]
fn camera_round_trip_reprojects_to_1e6_px() {
    let (_tmp, dir, scan) = written("round-trip", 5);
    assert!(dir.join("image/000004.png").is_file() && dir.join("mask/004.png").is_file());
    let back = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap();
    assert_eq!(back.name, "scan24");
    assert_eq!(back.cameras.len(), 5);
    assert_eq!(back.downscale, 1);
    assert_eq!(back.mm_from_unit(), MM_FROM_UNIT);
    assert_eq!(back.images, scan.images);
    assert_eq!(back.masks, scan.masks);
    assert_eq!(back.image_paths[2], dir.join("image/000002.png"));
    for (i, (got, want)) in back.cameras.iter().zip(&scan.cameras).enumerate() {
        assert_eq!((got.width, got.height), (W, H));
        let (k, k0) = (got.intrinsics, want.intrinsics);
        for (a, b) in [(k.fx, k0.fx), (k.fy, k0.fy), (k.cx, k0.cx), (k.cy, k0.cy)] {
            assert!(
                (a - b).abs() < 1e-9 * b.abs().max(1.0),
                "view {i}: {k:?} {k0:?}"
            );
        }
        for p in points() {
            let (a, da) = got.project(p).unwrap();
            let (b, db) = want.project(p).unwrap();
            assert!(
                (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
                "view {i}: {a:?} {b:?}"
            );
            assert!((da - db).abs() < 1e-9);
            // The file's world_mat projects the millimetre point to the same pixel.
            let mm = mat4_apply_point(&MM_FROM_UNIT, p);
            let c = project_with(&mat4_top_rows(&back.world_mats[i]), mm).unwrap();
            assert!((c[0] - b[0]).abs() < 1e-6 && (c[1] - b[1]).abs() < 1e-6);
        }
    }
    // Reading without images gives the same cameras and masks.
    let bare = read_dtu_scan(
        &dir,
        &DtuReadOptions {
            load_images: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(bare.images.is_empty());
    assert_eq!((bare.cameras, bare.masks), (back.cameras, back.masks));
}

#[test]
fn downscale_two_keeps_reprojection_consistent() {
    let (_tmp, dir, _) = written("downscale", 3);
    let full = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap();
    let half = read_dtu_scan(
        &dir,
        &DtuReadOptions {
            downscale: 2,
            load_images: true,
        },
    )
    .unwrap();
    assert_eq!(half.downscale, 2);
    for i in 0..3 {
        let (f, h) = (&full.cameras[i], &half.cameras[i]);
        assert_eq!((h.width, h.height), (W / 2, H / 2));
        assert_eq!(half.images[i].size(), (W / 2, H / 2));
        assert_eq!(half.masks[i].size(), (W / 2, H / 2));
        // Pixel (2c + 0.5, 2r + 0.5) at full size is pixel (c, r) at half size.
        for (c, r) in [(0.0, 0.0), (7.0, 3.0), (19.0, 14.0), (12.5, 9.25)] {
            let p = f.unproject(2.0 * c + 0.5, 2.0 * r + 0.5, 3.1);
            let ([c2, r2], _) = h.project(p).unwrap();
            assert!((c2 - c).abs() < 1e-9 && (r2 - r).abs() < 1e-9, "{c2} {r2}");
        }
        // Box filter and strict-majority masks.
        for (c, r) in [(0, 0), (5, 4), (19, 14), (11, 7)] {
            let block = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(dx, dy)| (2 * c + dx, 2 * r + dy));
            let mean = [0, 1, 2].map(|k| {
                block
                    .iter()
                    .map(|&(x, y)| full.images[i].at(x, y)[k])
                    .sum::<f64>()
                    / 4.0
            });
            let got = half.images[i].at(c, r);
            assert!((0..3).all(|k| (got[k] - mean[k]).abs() < 1e-12));
            let inside = block
                .iter()
                .filter(|&&(x, y)| full.masks[i].at(x, y))
                .count();
            assert_eq!(half.masks[i].at(c, r), inside >= 3, "({c}, {r}): {inside}");
        }
    }
    let e = read_dtu_scan(
        &dir,
        &DtuReadOptions {
            downscale: 0,
            load_images: true,
        },
    )
    .unwrap_err();
    assert!(e
        .to_string()
        .starts_with("DTU downscale factor must be at least 1"));
}

#[test]
fn masks_threshold_at_127_in_the_first_channel() {
    let (_tmp, dir, _) = written("threshold", 2);
    // Anti-aliased RGB: first channel 127 is outside, 128 inside; the other
    // channels do not count.
    let mut rgb = vec![0u8; W * H * 3];
    for (i, px) in rgb.chunks_exact_mut(3).enumerate() {
        px.copy_from_slice(match i % 4 {
            0 => &[127, 255, 255],
            1 => &[128, 0, 0],
            2 => &[255, 10, 10],
            _ => &[0, 200, 200],
        });
    }
    image::RgbImage::from_raw(W as u32, H as u32, rgb)
        .unwrap()
        .save(dir.join("mask/001.png"))
        .unwrap();
    let scan = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap();
    let m = scan.masks[1].as_slice();
    for (i, &inside) in m.iter().enumerate() {
        assert_eq!(inside, matches!(i % 4, 1 | 2), "pixel {i}");
    }
}

#[test]
fn neus_layout_reads_like_idr() {
    let (_tmp, dir, _) = written("neus", 3);
    let idr = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap();
    let neus = dir.with_file_name("dtu_scan24");
    std::fs::create_dir_all(neus.join("images")).unwrap();
    std::fs::create_dir_all(neus.join("mask")).unwrap();
    for i in 0..3 {
        std::fs::copy(
            dir.join(format!("image/{i:06}.png")),
            neus.join(format!("images/{i:03}.png")),
        )
        .unwrap();
        std::fs::copy(
            dir.join(format!("mask/{i:03}.png")),
            neus.join(format!("mask/{i:03}.png")),
        )
        .unwrap();
    }
    std::fs::copy(dir.join("cameras.npz"), neus.join("cameras_sphere.npz")).unwrap();
    let back = read_dtu_scan(&neus, &DtuReadOptions::default()).unwrap();
    assert_eq!(back.name, "dtu_scan24");
    assert_eq!(
        (&back.cameras, &back.images, &back.masks),
        (&idr.cameras, &idr.images, &idr.masks)
    );
}

#[test]
fn missing_camera_key_names_the_key_and_file() {
    let (_tmp, dir, scan) = written("missing-key", 9);
    let path = dir.join("cameras.npz");
    let arrays: Vec<(String, Mat4)> = (0..9)
        .flat_map(|i| {
            let mut v = vec![(format!("world_mat_{i}"), scan.world_mats[i])];
            if i != 7 {
                v.push((format!("scale_mat_{i}"), MM_FROM_UNIT));
            }
            v
        })
        .collect();
    write_npz(&path, &arrays);
    let e = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("DTU cameras file has no array scale_mat_7, needed for view 7 of the 9"),
        "{msg}"
    );
    ends_with_path(&e, &path);
    // Scale matrices that differ between views.
    let mut arrays = arrays;
    arrays.push(("scale_mat_7".to_string(), {
        let mut m = MM_FROM_UNIT;
        m[0][3] += 0.5;
        m
    }));
    write_npz(&path, &arrays);
    let e = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("DTU scale_mat_7 differs from scale_mat_0"),
        "{e}"
    );
    // A skewed camera: row 0 of P plus 0.01 times row 1 (skew 0.01 fy).
    let mut arrays: Vec<(String, Mat4)> = (0..9)
        .flat_map(|i| {
            [
                (format!("world_mat_{i}"), scan.world_mats[i]),
                (format!("scale_mat_{i}"), MM_FROM_UNIT),
            ]
        })
        .collect();
    let p = &mut arrays[2 * 4].1;
    p[0] = [0, 1, 2, 3].map(|c| p[0][c] + 0.01 * p[1][c]);
    write_npz(&path, &arrays);
    let e = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("DTU camera 4 (world_mat_4 · scale_mat_4) is unusable: invalid projection")
            && msg.contains("no skew"),
        "{msg}"
    );
    ends_with_path(&e, &path);
}

#[test]
fn a_scan_without_masks_reads_with_empty_masks() {
    let (_tmp, dir, scan) = written("no-masks", 4);
    let with = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap();
    std::fs::remove_dir_all(dir.join("mask")).unwrap();
    for downscale in [1, 2] {
        let opts = DtuReadOptions {
            downscale,
            ..Default::default()
        };
        let without = read_dtu_scan(&dir, &opts).unwrap();
        assert!(without.masks.is_empty());
        assert_eq!(without.cameras.len(), 4);
        if downscale == 1 {
            assert_eq!(
                (&without.cameras, &without.images),
                (&with.cameras, &with.images)
            );
        }
    }
    // Written without masks, a scan has no mask folder and reads back so.
    let mut bare = scan.clone();
    bare.masks.clear();
    let tmp = scratch("no-masks-write");
    let out = tmp.0.join("scan24");
    write_dtu_scan_idr(&out, &bare).unwrap();
    assert!(!out.join("mask").exists());
    let back = read_dtu_scan(&out, &DtuReadOptions::default()).unwrap();
    assert!(back.masks.is_empty());
    assert_eq!(back.images, scan.images);
}

#[test]
fn bad_folders_error_clearly() {
    let opts = DtuReadOptions::default();
    // Fewer masks than images: both counts named.
    let (_tmp, dir, _) = written("few-masks", 5);
    std::fs::remove_file(dir.join("mask/003.png")).unwrap();
    let e = read_dtu_scan(&dir, &opts).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("DTU mask folder holds 4 PNG files but") && msg.contains("holds 5 images"),
        "{msg}"
    );
    ends_with_path(&e, &dir.join("mask"));
    // No mask folder: the scan reads, without masks (see
    // `a_scan_without_masks_reads_with_empty_masks`).
    std::fs::remove_dir_all(dir.join("mask")).unwrap();
    assert!(read_dtu_scan(&dir, &opts).unwrap().masks.is_empty());
    // No cameras file.
    let (_tmp, dir, _) = written("no-cameras", 2);
    std::fs::remove_file(dir.join("cameras.npz")).unwrap();
    let e = read_dtu_scan(&dir, &opts).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("DTU scan has no cameras.npz (IDR) or cameras_sphere.npz"),
        "{e}"
    );
    // No image folder.
    let empty = scratch("empty");
    let e = read_dtu_scan(&empty.0, &opts).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("DTU scan has no image/ or images/"),
        "{e}"
    );
    ends_with_path(&e, &empty.0);
}

#[test]
fn mismatched_sizes_error() {
    let opts = DtuReadOptions::default();
    let (_tmp, dir, _) = written("sizes", 3);
    let odd = dir.join("image/000002.png");
    image::RgbImage::new(W as u32 + 2, H as u32)
        .save(&odd)
        .unwrap();
    for load_images in [true, false] {
        let e = read_dtu_scan(
            &dir,
            &DtuReadOptions {
                load_images,
                ..opts
            },
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "DTU image is 42 x 30 but 000000.png is 40 x 30; a scan's images share one size: {}",
                odd.display()
            )
        );
    }
    let (_tmp, dir, _) = written("mask-size", 3);
    let odd = dir.join("mask/001.png");
    image::GrayImage::new(W as u32, H as u32 - 1)
        .save(&odd)
        .unwrap();
    let e = read_dtu_scan(&dir, &opts).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("DTU mask is 40 x 29 but the images are 40 x 30"),
        "{e}"
    );
    ends_with_path(&e, &odd);
    // A 16-bit image is not the layout's 8-bit RGB.
    let (_tmp, dir, _) = written("bits", 2);
    let deep = dir.join("image/000001.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::new(W as u32, H as u32)
        .save(&deep)
        .unwrap();
    let e = read_dtu_scan(&dir, &opts).unwrap_err();
    assert!(e.to_string().contains("8-bit RGB"), "{e}");
}

#[test]
fn truncated_cameras_npz_errors() {
    let (_tmp, dir, _) = written("truncated", 3);
    let path = dir.join("cameras.npz");
    let bytes = std::fs::read(&path).unwrap();
    for len in [0, 30, bytes.len() / 2, bytes.len() - 10] {
        std::fs::write(&path, &bytes[..len]).unwrap();
        let e = read_dtu_scan(&dir, &DtuReadOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("NumPy archive"), "{len}: {msg}");
        assert!(msg.contains("truncated or corrupt"), "{len}: {msg}");
        ends_with_path(&e, &path);
    }
}

#[test]
fn writer_refuses_inconsistent_scans() {
    let tmp = scratch("bad-write");
    let dir = tmp.0.join("scan1");
    let mut scan = synthetic(3);
    scan.masks.pop();
    let e = write_dtu_scan_idr(&dir, &scan).unwrap_err();
    assert!(e.to_string().contains("2 masks for 3 cameras"), "{e}");
    let mut scan = synthetic(3);
    scan.images[1] = Grid::filled(W, H + 1, [0.0; 3]);
    let e = write_dtu_scan_idr(&dir, &scan).unwrap_err();
    assert!(
        e.to_string()
            .contains("image 1 is 40 x 31 but its camera is 40 x 30"),
        "{e}"
    );
    let mut scan = synthetic(3);
    scan.scale_mats[2][1][1] = 1.0;
    let e = write_dtu_scan_idr(&dir, &scan).unwrap_err();
    assert!(e.to_string().contains("scale matrices differ"), "{e}");
    assert!(!dir.exists());
    // A stray PNG that would read back as another view.
    let (_tmp, dir, scan) = written("strays", 2);
    std::fs::copy(dir.join("mask/000.png"), dir.join("mask/extra.png")).unwrap();
    let e = write_dtu_scan_idr(&dir, &scan).unwrap_err();
    assert!(e.to_string().contains("does not name"), "{e}");
    ends_with_path(&e, &dir.join("mask/extra.png"));
}

fn eval_files() -> DtuEvalFiles {
    let dims = [5, 4, 3];
    let data = (0..60).map(|i| (i * 7) % 3 == 0).collect();
    DtuEvalFiles {
        // Values exact in float32 (PLY stores float).
        points: (0..25)
            .map(|i| [i as f64 * 0.5 - 3.25, 100.0 + i as f64 * 0.125, 612.75])
            .collect(),
        observable: VoxelMask::new(dims, [-10.5, 20.0, 300.25], 2.5, data).unwrap(),
        plane: [0.01, -0.25, 0.97, -512.5],
    }
}

#[test]
fn eval_files_round_trip() {
    let tmp = scratch("eval");
    let data_dir = tmp.0.clone();
    let files = eval_files();
    write_dtu_eval(&data_dir, 24, &files).unwrap();
    let paths = DtuEvalPaths::new(&data_dir, 24);
    assert!(paths.all_exist());
    assert!(data_dir.join("Points/stl/stl024_total.ply").is_file());
    assert!(data_dir.join("ObsMask/ObsMask24_10.mat").is_file());
    assert!(data_dir.join("ObsMask/Plane24.mat").is_file());
    assert_eq!(read_dtu_eval(&data_dir, 24).unwrap(), files);
    // The variables as MATLAB and scipy see them.
    let bb = read_mat_array(&paths.obs_mask, Some("BB")).unwrap();
    assert_eq!(bb.dims, vec![2, 3]);
    assert_eq!(
        [bb.at3(0, 0, 0), bb.at3(1, 0, 0), bb.at3(1, 2, 0)],
        [-10.5, -0.5, 305.25]
    );
    let m = read_mat_array(&paths.obs_mask, Some("ObsMask")).unwrap();
    assert_eq!(m.dims, vec![5, 4, 3]);
    assert_eq!(m.at3(3, 0, 0), 1.0); // voxel (3, 0, 0): flag 21 % 3 == 0
    let p = read_mat_array(&paths.plane, Some("P")).unwrap();
    assert_eq!(p.dims, vec![4, 1]);
}

#[test]
fn eval_errors_name_their_file() {
    let tmp = scratch("eval-bad");
    let data_dir = tmp.0.clone();
    write_dtu_eval(&data_dir, 3, &eval_files()).unwrap();
    let paths = DtuEvalPaths::new(&data_dir, 3);
    std::fs::remove_file(&paths.plane).unwrap();
    let e = read_dtu_eval(&data_dir, 3).unwrap_err();
    assert!(
        e.to_string().starts_with("DTU evaluation file is missing"),
        "{e}"
    );
    ends_with_path(&e, &paths.plane);
    let e = read_dtu_eval(&data_dir, 4).unwrap_err();
    ends_with_path(&e, &data_dir.join("Points/stl/stl004_total.ply"));
    // A MATLAB v7.3 (HDF5) ObsMask.
    write_dtu_eval(&data_dir, 3, &eval_files()).unwrap();
    let mut v73 = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 .".to_vec();
    v73.resize(116, b' ');
    v73.extend_from_slice(&[0; 8]);
    v73.extend_from_slice(&[0x00, 0x02, b'I', b'M']);
    v73.resize(512, 0);
    v73.extend_from_slice(b"\x89HDF\r\n\x1a\n");
    v73.resize(2048, 0);
    std::fs::write(&paths.obs_mask, &v73).unwrap();
    let e = read_dtu_eval(&data_dir, 3).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("DTU evaluation MAT-file is MATLAB v7.3 (HDF5)"),
        "{msg}"
    );
    assert!(msg.contains("-v7"), "{msg}");
    ends_with_path(&e, &paths.obs_mask);
}
