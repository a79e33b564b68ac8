//! Times relief's small linear algebra on nalgebra against the hand-written
//! routines it replaced (and, for the surfel quaternion that stays by hand,
//! the other way round), checks that each pair agrees, and prints
//! nanoseconds per call. The record behind ARCHITECTURE.md's nalgebra entry.
//!
//! `cargo run --release --example linalg_timing`

use std::hint::black_box;
use std::time::Instant;

use relief::geom::nalgebra::{Matrix3, Quaternion, SymmetricEigen, UnitQuaternion, Vector3};
use relief::geom::{self, Mat4, Rigid3, SplitMix64};

/// Median over 7 runs of the nanoseconds per call of `f` over `inputs`.
fn time_ns<T, R>(inputs: &[T], f: impl Fn(&T) -> R) -> f64 {
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let t0 = Instant::now();
            for x in inputs {
                black_box(f(black_box(x)));
            }
            t0.elapsed().as_secs_f64() * 1e9 / inputs.len() as f64
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[3]
}

fn report(name: &str, hand_ns: f64, nalgebra_ns: f64) {
    println!(
        "{name:<34} hand {hand_ns:7.1} ns  nalgebra {nalgebra_ns:7.1} ns  ratio {:.2}",
        nalgebra_ns / hand_ns
    );
}

/// The cyclic Jacobi eigen solver `normals/src/from_points.rs` had.
fn jacobi_eigen3(a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut m = [
        [a[0][0], a[0][1], a[0][2]],
        [a[0][1], a[1][1], a[1][2]],
        [a[0][2], a[1][2], a[2][2]],
    ];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        let diag = m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2];
        if off <= f64::EPSILON * f64::EPSILON * 1e-4 * (diag + off) || off.is_nan() {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = m[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * apq);
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            m[p][p] -= t * apq;
            m[q][q] += t * apq;
            m[p][q] = 0.0;
            m[q][p] = 0.0;
            let r = 3 - p - q;
            let (arp, arq) = (m[r][p], m[r][q]);
            m[r][p] = c * arp - s * arq;
            m[p][r] = m[r][p];
            m[r][q] = s * arp + c * arq;
            m[q][r] = m[r][q];
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| m[i][i].total_cmp(&m[j][j]));
    (
        order.map(|i| m[i][i]),
        order.map(|i| [v[0][i], v[1][i], v[2][i]]),
    )
}

/// Cramer's rule, as `normals/src/photometric.rs` had it.
fn cramer3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let d = geom::mat3_det(&a);
    if d.abs() <= 1e-12 * (a[0][0] + a[1][1] + a[2][2]).powi(3) {
        return None;
    }
    Some([0, 1, 2].map(|c| {
        let mut m = a;
        (0..3).for_each(|r| m[r][c] = b[r]);
        geom::mat3_det(&m) / d
    }))
}

/// The Cholesky solve `normals/src/photometric.rs` now uses.
fn cholesky3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let a = geom::to_matrix3(&a);
    let scale = a.trace();
    let chol = a.cholesky()?;
    let det = chol.l_dirty().diagonal().product().powi(2);
    if det <= 1e-12 * scale.powi(3) {
        return None;
    }
    Some(chol.solve(&Vector3::from(b)).into())
}

/// `Rigid3::apply` as it was written by hand.
fn hand_apply(t: &Rigid3, p: [f64; 3]) -> [f64; 3] {
    let m = &t.rotation;
    [0, 1, 2].map(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + t.translation[i])
}

/// `surfel::scene::quat_to_mat` (kept by hand), in f32.
fn hand_quat_to_mat(q: [f32; 4]) -> [[f32; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn nalgebra_quat_to_mat(q: [f32; 4]) -> [[f32; 3]; 3] {
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix();
    [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]])
}

/// The Gauss-Jordan inverse `geom::mat4_inverse` had (singularity test
/// left out).
fn gauss_jordan4(m: &Mat4) -> Mat4 {
    let mut a = *m;
    let mut inv = geom::IDENTITY_MAT4;
    for col in 0..4 {
        let pivot = (col..4)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let d = a[col][col];
        for k in 0..4 {
            a[col][k] /= d;
            inv[col][k] /= d;
        }
        for row in 0..4 {
            if row != col {
                let f = a[row][col];
                for k in 0..4 {
                    a[row][k] -= f * a[col][k];
                    inv[row][k] -= f * inv[col][k];
                }
            }
        }
    }
    inv
}

fn main() {
    const N: usize = 200_000;
    let mut rng = SplitMix64::new(3);
    let mut u = move || rng.next_u64() as f64 / 2f64.powi(64) - 0.5;
    println!(
        "{N} random inputs each, one thread of {} cores, median of 7 runs",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );

    // PCA covariances of 16 points near a plane (from_points.rs).
    let covariances: Vec<[[f64; 3]; 3]> = (0..N)
        .map(|_| {
            let mut c = [[0.0; 3]; 3];
            let tilt = [u(), u(), 1.0];
            for _ in 0..16 {
                let (x, y) = (u(), u());
                let d = [x, y, 0.01 * u() + tilt[0] * x + tilt[1] * y];
                (0..3).for_each(|r| (0..3).for_each(|s| c[r][s] += d[r] * d[s]));
            }
            c
        })
        .collect();
    for c in &covariances[..1000] {
        let (a, va) = jacobi_eigen3(*c);
        let (b, vb) = relief::normals::symmetric_eigen3(*c);
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-13));
        assert!((1.0 - geom::dot3(va[0], vb[0]).abs()) < 1e-12);
    }
    report(
        "symmetric 3x3 eigen (PCA normal)",
        time_ns(&covariances, |c| jacobi_eigen3(*c)),
        time_ns(&covariances, |c| relief::normals::symmetric_eigen3(*c)),
    );
    let eigen_only = time_ns(&covariances, |c| {
        SymmetricEigen::try_new(Matrix3::from_fn(|i, j| c[i][j]), f64::EPSILON, 1000)
    });
    println!("  of which SymmetricEigen::try_new alone {eigen_only:.1} ns");

    // Photometric normal equations of 12 lights.
    let systems: Vec<([[f64; 3]; 3], [f64; 3])> = (0..N)
        .map(|_| {
            let mut a = [[0.0; 3]; 3];
            let mut b = [0.0; 3];
            for _ in 0..12 {
                let l = geom::normalize3([u(), u(), -1.0]);
                let v = u() + 0.6;
                (0..3).for_each(|r| {
                    b[r] += v * l[r];
                    (0..3).for_each(|s| a[r][s] += l[r] * l[s]);
                });
            }
            (a, b)
        })
        .collect();
    for (a, b) in &systems[..1000] {
        let (x, y) = (cramer3(*a, *b).unwrap(), cholesky3(*a, *b).unwrap());
        assert!((0..3).all(|i| (x[i] - y[i]).abs() < 1e-12 * (1.0 + x[i].abs())));
    }
    report(
        "3x3 light system (Cramer/Cholesky)",
        time_ns(&systems, |(a, b)| cramer3(*a, *b)),
        time_ns(&systems, |(a, b)| cholesky3(*a, *b)),
    );

    // Rigid transforms of points (TSDF, culling, rendering).
    let pose = Rigid3 {
        rotation: geom::rotation_about([0.3, 1.0, -0.2], 0.8),
        translation: [10.0, -4.0, 600.0],
    };
    let points: Vec<[f64; 3]> = (0..N).map(|_| [u(), u(), u()]).collect();
    for p in &points[..1000] {
        let (a, b) = (hand_apply(&pose, *p), pose.apply(*p));
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12));
    }
    report(
        "Rigid3::apply",
        time_ns(&points, |p| hand_apply(&pose, *p)),
        time_ns(&points, |p| pose.apply(*p)),
    );

    // 4 x 4 inverses (DTU scale matrices, once per scan).
    let mats: Vec<Mat4> = (0..N / 10)
        .map(|_| {
            let mut m = [[0.0; 4]; 4];
            m.iter_mut().enumerate().for_each(|(i, r)| {
                r.iter_mut()
                    .enumerate()
                    .for_each(|(j, v)| *v = u() + if i == j { 2.0 } else { 0.0 })
            });
            m
        })
        .collect();
    report(
        "4x4 inverse (Gauss-Jordan/LU)",
        time_ns(&mats, gauss_jordan4),
        time_ns(&mats, geom::mat4_inverse),
    );

    // Surfel rotations: one per splat per view, f32 (kept by hand).
    let quats: Vec<[f32; 4]> = (0..N)
        .map(|_| [u() as f32, u() as f32, u() as f32, u() as f32])
        .collect();
    for q in &quats[..1000] {
        let (a, b) = (hand_quat_to_mat(*q), nalgebra_quat_to_mat(*q));
        assert!((0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < 1e-5)));
    }
    report(
        "quaternion to matrix, f32 (surfel)",
        time_ns(&quats, |q| hand_quat_to_mat(*q)),
        time_ns(&quats, |q| nalgebra_quat_to_mat(*q)),
    );
}
