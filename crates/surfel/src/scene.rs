//! The surfel scene in structure-of-arrays form, its gradient, and the
//! quaternion algebra the projection needs.

use crate::Real;

/// Spherical-harmonic coefficients per surfel: `sh[k][channel]`, 16
/// coefficients (degree 3) of RGB.
pub type Sh = [[Real; 3]; SH_COEFFS];

/// Coefficients of a degree-3 spherical-harmonic colour.
pub const SH_COEFFS: usize = 16;

/// The highest spherical-harmonic degree (as 2DGS).
pub const MAX_SH_DEGREE: usize = 3;

/// A scene of 2D Gaussian surfels, stored as raw (pre-activation)
/// parameters, as 2DGS optimises them. Surfel `k`'s disk is
/// `P(u, v) = p + s_u t_u u + s_v t_v v`, with `(t_u, t_v, t_w)` the columns
/// of the rotation of `rotations[k]` and intensity `exp(-(u² + v²) / 2)`;
/// its normal is `t_w`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfelScene {
    /// Centres `p`, scene units.
    pub positions: Vec<[Real; 3]>,
    /// `ln s_u`, `ln s_v` (scales in scene units).
    pub log_scales: Vec<[Real; 2]>,
    /// Rotation quaternions `(w, x, y, z)`, not necessarily unit (normalised
    /// when used).
    pub rotations: Vec<[Real; 4]>,
    /// `logit(o)` of the opacity `o`.
    pub opacity_logits: Vec<Real>,
    /// Colour as spherical harmonics: `rgb = max(0, Σ sh_k Y_k(dir) + 0.5)`
    /// with `dir` from the camera centre to `p`.
    pub sh: Vec<Sh>,
}

impl SurfelScene {
    /// The number of surfels.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the scene has no surfels.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Appends one surfel.
    pub fn push(
        &mut self,
        position: [Real; 3],
        log_scale: [Real; 2],
        rotation: [Real; 4],
        opacity_logit: Real,
        sh: Sh,
    ) {
        self.positions.push(position);
        self.log_scales.push(log_scale);
        self.rotations.push(rotation);
        self.opacity_logits.push(opacity_logit);
        self.sh.push(sh);
    }

    /// Keeps the surfels for which `keep[k]` is true, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        retain_by(&mut self.positions, keep);
        retain_by(&mut self.log_scales, keep);
        retain_by(&mut self.rotations, keep);
        retain_by(&mut self.opacity_logits, keep);
        retain_by(&mut self.sh, keep);
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.positions.iter().flatten().all(|v| v.is_finite())
            && self.log_scales.iter().flatten().all(|v| v.is_finite())
            && self.rotations.iter().flatten().all(|v| v.is_finite())
            && self.opacity_logits.iter().all(|v| v.is_finite())
            && self.sh.iter().flatten().flatten().all(|v| v.is_finite())
    }

    /// Surfel `k`'s opacity `sigmoid(logit)`.
    pub fn opacity(&self, k: usize) -> Real {
        sigmoid(self.opacity_logits[k])
    }

    /// Surfel `k`'s unit normal `t_w` (the third column of its rotation).
    pub fn normal(&self, k: usize) -> [Real; 3] {
        let r = quat_to_mat(self.rotations[k]);
        [r[0][2], r[1][2], r[2][2]]
    }
}

/// Keeps `v[k]` where `keep[k]`.
pub(crate) fn retain_by<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        let r = keep[k];
        k += 1;
        r
    });
}

/// The gradient of a loss with respect to every raw parameter of a
/// [`SurfelScene`], with the same layout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneGrad {
    /// d/d position.
    pub positions: Vec<[Real; 3]>,
    /// d/d ln scale.
    pub log_scales: Vec<[Real; 2]>,
    /// d/d quaternion (of the stored, unnormalised quaternion).
    pub rotations: Vec<[Real; 4]>,
    /// d/d opacity logit.
    pub opacity_logits: Vec<Real>,
    /// d/d SH coefficient.
    pub sh: Vec<Sh>,
}

impl SceneGrad {
    /// A zero gradient for `n` surfels.
    pub fn zeros(n: usize) -> Self {
        let mut g = Self::default();
        g.reset(n);
        g
    }

    /// Sets the gradient to zero for `n` surfels, reusing the storage.
    pub fn reset(&mut self, n: usize) {
        fn fill<T: Copy>(v: &mut Vec<T>, n: usize, z: T) {
            v.clear();
            v.resize(n, z);
        }
        fill(&mut self.positions, n, [0.0; 3]);
        fill(&mut self.log_scales, n, [0.0; 2]);
        fill(&mut self.rotations, n, [0.0; 4]);
        fill(&mut self.opacity_logits, n, 0.0);
        fill(&mut self.sh, n, [[0.0; 3]; SH_COEFFS]);
    }
}

/// The logistic function.
#[inline]
pub fn sigmoid(x: Real) -> Real {
    1.0 / (1.0 + (-x).exp())
}

/// The inverse of [`sigmoid`].
#[inline]
pub fn logit(p: Real) -> Real {
    (p / (1.0 - p)).ln()
}

/// The rotation matrix (rows) of the quaternion `(w, x, y, z)` after
/// normalising it.
#[inline]
pub fn quat_to_mat(q: [Real; 4]) -> [[Real; 3]; 3] {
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

/// The gradient with respect to the stored quaternion `q` of a loss whose
/// gradient with respect to `quat_to_mat(q)` is `d_r` (rows).
pub fn quat_to_mat_backward(q: [Real; 4], d_r: &[[Real; 3]; 3]) -> [Real; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    let g = d_r;
    // dR/dw, dR/dx, dR/dy, dR/dz of the matrix in quat_to_mat at unit q.
    let dw =
        2.0 * (-z * g[0][1] + y * g[0][2] + z * g[1][0] - x * g[1][2] - y * g[2][0] + x * g[2][1]);
    let dx = 2.0
        * (y * g[0][1] + z * g[0][2] + y * g[1][0] - 2.0 * x * g[1][1] - w * g[1][2]
            + z * g[2][0]
            + w * g[2][1]
            - 2.0 * x * g[2][2]);
    let dy = 2.0
        * (-2.0 * y * g[0][0] + x * g[0][1] + w * g[0][2] + x * g[1][0] + z * g[1][2]
            - w * g[2][0]
            + z * g[2][1]
            - 2.0 * y * g[2][2]);
    let dz = 2.0
        * (-2.0 * z * g[0][0] - w * g[0][1] + x * g[0][2] + w * g[1][0] - 2.0 * z * g[1][1]
            + y * g[1][2]
            + x * g[2][0]
            + y * g[2][1]);
    let dn = [dw, dx, dy, dz];
    // Through the normalisation q / |q|.
    let qn = [w, x, y, z];
    let dot: Real = (0..4).map(|i| qn[i] * dn[i]).sum();
    [0, 1, 2, 3].map(|i| (dn[i] - qn[i] * dot) / n)
}

#[cfg(test)]
#[allow(clippy::unnecessary_cast)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_gives_a_rotation() {
        let r = quat_to_mat([0.3, -0.5, 0.7, 0.2]);
        for i in 0..3 {
            for j in 0..3 {
                let d: Real = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-5, "R R^T [{i}][{j}] = {d}");
            }
        }
        // The identity quaternion.
        let i = quat_to_mat([2.0, 0.0, 0.0, 0.0]);
        assert_eq!(i, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }

    #[test]
    fn quaternion_backward_matches_finite_differences() {
        let q: [Real; 4] = [0.4, -0.3, 0.8, 0.25];
        let g: [[Real; 3]; 3] = [[0.3, -1.0, 0.5], [0.2, 0.7, -0.4], [-0.6, 0.1, 0.9]];
        let loss = |q: [Real; 4]| -> f64 {
            let r = quat_to_mat(q);
            (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .map(|(i, j)| r[i][j] as f64 * g[i][j] as f64)
                .sum()
        };
        let d = quat_to_mat_backward(q, &g);
        let h: Real = if std::mem::size_of::<Real>() == 4 {
            1e-2
        } else {
            1e-6
        };
        for i in 0..4 {
            let mut a = q;
            let mut b = q;
            a[i] += h;
            b[i] -= h;
            let fd = (loss(a) - loss(b)) / (2.0 * h as f64);
            let tol = if std::mem::size_of::<Real>() == 4 {
                3e-3
            } else {
                1e-8
            };
            assert!(
                (fd - d[i] as f64).abs() < tol,
                "component {i}: fd {fd}, analytic {}",
                d[i]
            );
        }
    }
}
