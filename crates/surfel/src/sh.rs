//! Real spherical harmonics up to degree 3, the colour model of 3DGS and
//! 2DGS: `rgb = max(0, Σ_k sh_k Y_k(d) + 0.5)` for the unit view direction
//! `d` from the camera centre to the surfel.

use crate::scene::{Sh, SH_COEFFS};
use crate::Real;

const C0: Real = 0.282_094_8; // 1 / (2 sqrt(pi))
const C1: Real = 0.488_602_5; // sqrt(3 / (4 pi))
const C2: [Real; 5] = [
    1.092_548_4,
    -1.092_548_4,
    0.315_391_57,
    -1.092_548_4,
    0.546_274_2,
];
const C3: [Real; 7] = [
    -0.590_043_6,
    2.890_611_4,
    -0.457_045_8,
    0.373_176_33,
    -0.457_045_8,
    1.445_305_7,
    -0.590_043_6,
];

/// The number of coefficients of degree `degree` (1, 4, 9, 16).
pub fn coeffs_of_degree(degree: usize) -> usize {
    (degree + 1) * (degree + 1)
}

/// The basis `Y_k(d)` for `k < coeffs_of_degree(degree)` (the rest 0), and
/// its gradient with respect to the (unit) direction `d`.
#[inline]
pub fn basis(d: [Real; 3], degree: usize) -> ([Real; SH_COEFFS], [[Real; 3]; SH_COEFFS]) {
    let [x, y, z] = d;
    let mut b = [0.0; SH_COEFFS];
    let mut g = [[0.0; 3]; SH_COEFFS];
    b[0] = C0;
    if degree >= 1 {
        b[1] = -C1 * y;
        g[1] = [0.0, -C1, 0.0];
        b[2] = C1 * z;
        g[2] = [0.0, 0.0, C1];
        b[3] = -C1 * x;
        g[3] = [-C1, 0.0, 0.0];
    }
    if degree >= 2 {
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let a = C2;
        b[4] = a[0] * x * y;
        g[4] = [a[0] * y, a[0] * x, 0.0];
        b[5] = a[1] * y * z;
        g[5] = [0.0, a[1] * z, a[1] * y];
        b[6] = a[2] * (2.0 * zz - xx - yy);
        g[6] = [-2.0 * a[2] * x, -2.0 * a[2] * y, 4.0 * a[2] * z];
        b[7] = a[3] * x * z;
        g[7] = [a[3] * z, 0.0, a[3] * x];
        b[8] = a[4] * (xx - yy);
        g[8] = [2.0 * a[4] * x, -2.0 * a[4] * y, 0.0];
        if degree >= 3 {
            let a = C3;
            b[9] = a[0] * y * (3.0 * xx - yy);
            g[9] = [6.0 * a[0] * x * y, a[0] * (3.0 * xx - 3.0 * yy), 0.0];
            b[10] = a[1] * x * y * z;
            g[10] = [a[1] * y * z, a[1] * x * z, a[1] * x * y];
            b[11] = a[2] * y * (4.0 * zz - xx - yy);
            g[11] = [
                -2.0 * a[2] * x * y,
                a[2] * (4.0 * zz - xx - 3.0 * yy),
                8.0 * a[2] * y * z,
            ];
            b[12] = a[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy);
            g[12] = [
                -6.0 * a[3] * x * z,
                -6.0 * a[3] * y * z,
                a[3] * (6.0 * zz - 3.0 * xx - 3.0 * yy),
            ];
            b[13] = a[4] * x * (4.0 * zz - xx - yy);
            g[13] = [
                a[4] * (4.0 * zz - 3.0 * xx - yy),
                -2.0 * a[4] * x * y,
                8.0 * a[4] * x * z,
            ];
            b[14] = a[5] * z * (xx - yy);
            g[14] = [2.0 * a[5] * x * z, -2.0 * a[5] * y * z, a[5] * (xx - yy)];
            b[15] = a[6] * x * (xx - 3.0 * yy);
            g[15] = [a[6] * (3.0 * xx - 3.0 * yy), -6.0 * a[6] * x * y, 0.0];
        }
    }
    (b, g)
}

/// The colour before the clamp, `Σ_k sh_k Y_k + 0.5`, per channel.
#[inline]
pub fn eval(sh: &Sh, b: &[Real; SH_COEFFS], degree: usize) -> [Real; 3] {
    let mut c = [0.5; 3];
    for k in 0..coeffs_of_degree(degree) {
        for ch in 0..3 {
            c[ch] += sh[k][ch] * b[k];
        }
    }
    c
}

/// RGB to the DC coefficient that gives it (`(rgb - 0.5) / Y_0`).
pub fn rgb_to_dc(rgb: Real) -> Real {
    (rgb - 0.5) / C0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_gradient_matches_finite_differences() {
        let d: [Real; 3] = [0.36, -0.48, 0.8];
        let (_, g) = basis(d, 3);
        let h: Real = if std::mem::size_of::<Real>() == 4 {
            1e-2
        } else {
            1e-6
        };
        for k in 0..SH_COEFFS {
            for i in 0..3 {
                let mut a = d;
                let mut b = d;
                a[i] += h;
                b[i] -= h;
                let fd = (basis(a, 3).0[k] - basis(b, 3).0[k]) / (2.0 * h);
                assert!(
                    (fd - g[k][i]).abs() < 2e-3,
                    "Y_{k} d/d{i}: fd {fd}, analytic {}",
                    g[k][i]
                );
            }
        }
    }

    #[test]
    fn degree_zero_is_the_dc_colour() {
        let mut sh = [[0.0; 3]; SH_COEFFS];
        sh[0] = [rgb_to_dc(0.2), rgb_to_dc(0.5), rgb_to_dc(0.9)];
        sh[5] = [1.0; 3]; // ignored at degree 0
        let (b, _) = basis([0.0, 0.6, 0.8], 0);
        let c = eval(&sh, &b, 0);
        for (got, want) in c.iter().zip([0.2, 0.5, 0.9]) {
            assert!((got - want).abs() < 1e-6);
        }
    }

    #[test]
    fn basis_is_orthonormal_on_the_sphere() {
        // Monte-Carlo-free check: a Fibonacci sphere quadrature of Y_j Y_k.
        let n = 20000;
        let mut gram = [[0.0f64; SH_COEFFS]; SH_COEFFS];
        for i in 0..n {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = i as f64 * 2.399_963_229_728_653;
            let d = [(r * phi.cos()) as Real, (r * phi.sin()) as Real, z as Real];
            let (b, _) = basis(d, 3);
            for j in 0..SH_COEFFS {
                for k in 0..SH_COEFFS {
                    gram[j][k] += b[j] as f64 * b[k] as f64 * 4.0 * std::f64::consts::PI / n as f64;
                }
            }
        }
        for j in 0..SH_COEFFS {
            for k in 0..SH_COEFFS {
                let want = if j == k { 1.0 } else { 0.0 };
                assert!(
                    (gram[j][k] - want).abs() < 2e-3,
                    "<Y_{j}, Y_{k}> = {}",
                    gram[j][k]
                );
            }
        }
    }
}
