//! Laws of the point-set scores (`chamfer`) and the DTU protocol's scores on a
//! small sphere. Its timing at DTU scale (1 M mesh vertices against 2 M GT
//! points) is `recon bench dtu`.

mod common;

use relief_geom::{TriMesh, VoxelMask};
use relief_metrics::{chamfer, dtu_evaluate, sample_mesh_uniform, DtuParams};

use common::{patch, sphere};

/// The unit square in the z = 0 plane, two triangles.
fn unit_square() -> TriMesh {
    patch([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1.0, 1)
}

/// `n` uniform points on the unit square, lifted to height `z`.
fn plane_points(n: usize, seed: u64, z: f64) -> Vec<[f64; 3]> {
    sample_mesh_uniform(&unit_square(), n, seed)
        .into_iter()
        .map(|p| [p[0], p[1], z])
        .collect()
}

#[test]
fn a_set_against_itself_scores_zero() {
    let a = plane_points(5000, 1, 0.0);
    let s = chamfer(&a, &a, 1e-9, None).unwrap();
    assert_eq!((s.accuracy, s.completeness, s.chamfer), (0.0, 0.0, 0.0));
    assert_eq!((s.precision, s.recall, s.fscore), (1.0, 1.0, 1.0));
    assert_eq!((s.pred_points, s.gt_points), (5000, 5000));
}

#[test]
fn accuracy_and_completeness_swap_with_the_sets() {
    let a = plane_points(3000, 2, 0.0);
    let b: Vec<[f64; 3]> = plane_points(2000, 3, 0.0)
        .into_iter()
        .map(|p| [p[0] * 1.3, p[1], 0.1 * p[0]])
        .collect();
    let ab = chamfer(&a, &b, 0.02, Some(0.5)).unwrap();
    let ba = chamfer(&b, &a, 0.02, Some(0.5)).unwrap();
    assert_eq!(ab.accuracy, ba.completeness);
    assert_eq!(ab.completeness, ba.accuracy);
    assert_eq!(ab.chamfer, ba.chamfer);
    assert_eq!((ab.precision, ab.recall), (ba.recall, ba.precision));
    assert_eq!(ab.fscore, ba.fscore);
    assert!(ab.accuracy != ab.completeness);
}

#[test]
fn outliers_raise_accuracy_and_do_not_raise_completeness() {
    let gt = plane_points(4000, 4, 0.0);
    let pred = plane_points(3000, 5, 0.01);
    let base = chamfer(&pred, &gt, 0.05, None).unwrap();
    let mut noisy = pred.clone();
    noisy.extend((0..50).map(|i| [0.5, 0.5, 3.0 + i as f64]));
    // One outlier near the ground truth too: completeness may only drop.
    noisy.push([0.3, 0.3, 0.0]);
    let worse = chamfer(&noisy, &gt, 0.05, None).unwrap();
    assert!(worse.accuracy > base.accuracy, "{worse:?} {base:?}");
    assert!(worse.completeness <= base.completeness);
    assert!(worse.precision < base.precision);
    assert!(worse.recall >= base.recall);
}

#[test]
fn the_cap_is_honoured() {
    let gt = plane_points(2000, 6, 0.0);
    let pred = plane_points(1000, 7, 0.02);
    let cap = 1.0;
    let base = chamfer(&pred, &gt, 0.05, Some(cap)).unwrap();
    let mut with_outlier = pred.clone();
    with_outlier.push([0.5, 0.5, 100.0]);
    let s = chamfer(&with_outlier, &gt, 0.05, Some(cap)).unwrap();
    let expected = (base.accuracy * 1000.0 + cap) / 1001.0;
    assert!(
        (s.accuracy - expected).abs() < 1e-12,
        "{} vs {expected}",
        s.accuracy
    );
    assert_eq!(s.completeness, base.completeness);
    // Without the cap the outlier counts in full (distance 100).
    let uncapped = chamfer(&with_outlier, &gt, 0.05, None).unwrap();
    let expected = (base.accuracy * 1000.0 + 100.0) / 1001.0;
    assert!((uncapped.accuracy - expected).abs() < 1e-9);
}

#[test]
fn a_shifted_plane_scores_the_shift() {
    // Two independent dense samplings of the unit square, one lifted by d
    // along the normal: every distance is sqrt(d² + a small lateral gap²).
    let d = 0.05;
    let gt = plane_points(200_000, 8, 0.0);
    let pred = plane_points(150_000, 9, d);
    let s = chamfer(&pred, &gt, 1.0, None).unwrap();
    assert!((s.accuracy / d - 1.0).abs() < 0.03, "{s:?}");
    assert!((s.completeness / d - 1.0).abs() < 0.03, "{s:?}");
    assert!(s.accuracy >= d && s.completeness >= d);
    // F-score 1 at a large threshold, 0 below the shift.
    assert_eq!((s.precision, s.recall, s.fscore), (1.0, 1.0, 1.0));
    let tight = chamfer(&pred, &gt, 0.5 * d, None).unwrap();
    assert_eq!(
        (tight.precision, tight.recall, tight.fscore),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(tight.threshold, 0.5 * d);
}

/// The DTU protocol on a sphere of the full-scale run's shape at a fifth of
/// its size (radius 30 mm, 200 x 200 vertices: the same 0.5-0.9 mm edges;
/// 100k ground-truth points: about the same 0.35 mm spacing; the plane and
/// the unobservable bottom scaled alike), so the scores obey the same bounds
/// in CI: the distances are the gaps between ground-truth samples (a few
/// tenths of a mm) plus the facets' sagitta (below 0.004 mm here).
#[test]
fn dtu_protocol_on_a_small_sphere() {
    let centre = [0.0, 0.0, 700.0];
    let radius = 30.0;
    let mesh = sphere(centre, radius, 200, 200);
    let gt = sample_mesh_uniform(&sphere(centre, radius, 300, 300), 100_000, 17);
    let n = 40;
    let origin = centre.map(|c| c - 40.0);
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for _ in 0..n * n {
            data.push(origin[2] + 2.0 * k as f64 > centre[2] - 20.0);
        }
    }
    let observable = VoxelMask::new([n; 3], origin, 2.0, data).unwrap();
    let plane = [0.0, 0.0, 1.0, -(centre[2] - 26.0)];
    let s = dtu_evaluate(&mesh, &gt, &observable, plane, &DtuParams::default()).unwrap();
    println!(
        "small sphere: accuracy {:.4} mm, completeness {:.4} mm, F {:.4}, {} predicted / {} GT points evaluated",
        s.accuracy_mm, s.completeness_mm, s.fscore, s.pred_points_evaluated, s.gt_points_evaluated
    );
    assert!(
        s.pred_points_evaluated > 1000 && s.gt_points_evaluated > 1000,
        "{s:?}"
    );
    assert!(s.accuracy_mm < 0.2 && s.completeness_mm < 0.3, "{s:?}");
}
