//! Small scenes for the surfel tests.
#![allow(dead_code, clippy::unnecessary_cast)]

use relief_surfel::scene::{logit, SH_COEFFS};
use relief_surfel::{Pinhole, Real, SurfelScene, View};

/// Whether the crate was built with f64 arithmetic.
pub const F64: bool = std::mem::size_of::<Real>() == 8;

/// A deterministic generator in [0, 1).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> Real {
        (a + (b - a) * self.next()) as Real
    }
}

/// A camera at the origin looking down +z, `w x h` pixels.
pub fn front_view(w: usize, h: usize, f: Real) -> View {
    View {
        intrinsics: Pinhole {
            fx: f,
            fy: f * 1.1,
            cx: (w as Real - 1.0) / 2.0 + 0.3,
            cy: (h as Real - 1.0) / 2.0 - 0.2,
        },
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0, 0.0, 0.0],
        width: w,
        height: h,
    }
}

/// A rotated camera: `camera_from_world` = rotation about y by `angle`, then
/// a shift, so that the world origin sits at depth `dist`.
pub fn turned_view(w: usize, h: usize, f: Real, angle: Real, dist: Real) -> View {
    let (s, c) = angle.sin_cos();
    let mut v = front_view(w, h, f);
    v.rotation = [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]];
    v.translation = [0.05, -0.03, dist];
    v
}

/// The quaternion turning +z toward `n` (unit), with a twist about it.
pub fn quat_facing(n: [f64; 3], twist: f64) -> [Real; 4] {
    // Rotation taking z to n: axis z × n, angle acos(n_z).
    let axis = [-n[1], n[0], 0.0];
    let s = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
    let q1 = if s < 1e-12 {
        [1.0, 0.0, 0.0, 0.0]
    } else {
        let a = n[2].clamp(-1.0, 1.0).acos() / 2.0;
        [a.cos(), a.sin() * axis[0] / s, a.sin() * axis[1] / s, 0.0]
    };
    // Twist about z first: q = q1 * qz.
    let (tw, tz) = ((twist / 2.0).cos(), (twist / 2.0).sin());
    let qz = [tw, 0.0, 0.0, tz];
    let m = |a: [f64; 4], b: [f64; 4]| {
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    };
    m(q1, qz).map(|v| v as Real)
}

/// `n` surfels in front of the front view's camera around depth 3, tilted
/// up to `max_tilt` radians, opacities 0.3-0.9, random degree-3 colours;
/// one nearly edge-on and one tiny, so that the low-pass branch is used.
pub fn small_scene(n: usize, seed: u64) -> SurfelScene {
    let mut rng = Lcg(seed);
    let mut scene = SurfelScene::default();
    for k in 0..n {
        let p = [
            rng.range(-0.5, 0.5),
            rng.range(-0.4, 0.4),
            rng.range(2.6, 3.4),
        ];
        let tilt = if k == 1 { 1.45 } else { rng.next() * 1.0 };
        let az = rng.next() * std::f64::consts::TAU;
        let nrm = [tilt.sin() * az.cos(), tilt.sin() * az.sin(), -tilt.cos()];
        let q = quat_facing(nrm, rng.next() * 3.0);
        let scale = if k == 2 {
            [0.01, 0.015]
        } else {
            [rng.range(0.12, 0.3), rng.range(0.12, 0.3)]
        };
        let mut sh = [[0.0; 3]; SH_COEFFS];
        for (c, coeff) in sh.iter_mut().enumerate() {
            for ch in coeff.iter_mut() {
                *ch = if c == 0 {
                    rng.range(-0.8, 1.2)
                } else {
                    rng.range(-0.15, 0.15)
                };
            }
        }
        scene.push(
            p,
            scale.map(|s: Real| s.ln()),
            q,
            logit(rng.range(0.3, 0.9)),
            sh,
        );
    }
    scene
}
