//! Calibrated photometric stereo: per pixel, the Lambertian model
//! `I_k = rho * (n . l_k) * e_k` (light `k` with unit direction `l_k` toward
//! the light and per-channel intensity `e_k`) solved by least squares for
//! `g = rho * n` (Woodham, "Photometric method for determining surface
//! orientation from multiple images", Opt. Eng. 1980).
//!
//! Each observation is first divided by its light's intensity, channel by
//! channel, and the channels averaged. The robust variant
//! ([`PsParams::robust`]) is a two-pass trimmed least squares:
//! 1. drop the darkest [`PsParams::trim_dark`] and the brightest
//!    [`PsParams::trim_bright`] fractions of a pixel's observations (attached
//!    and cast shadows are darkest, specular highlights brightest) and solve;
//! 2. with that normal, keep the observations the Lambertian model predicts lit
//!    (`n . l > shadow_cos`), drop the brightest fraction again, and solve.

use rayon::prelude::*;
use relief_geom::nalgebra::Vector3;
use relief_geom::{dot3, Grid, Mask, NormalMap};

use crate::NormalsError;

/// A calibrated light set, in the camera frame (x right, y down, z forward;
/// directions point from the surface toward the light, so lights on the
/// camera's side have `z < 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct LightSet {
    /// Unit directions toward each light.
    pub directions: Vec<[f64; 3]>,
    /// Per-channel (RGB) intensity of each light.
    pub intensities: Vec<[f64; 3]>,
}

impl LightSet {
    /// Lights of unit intensity in every channel.
    pub fn white(directions: Vec<[f64; 3]>) -> Self {
        let intensities = vec![[1.0; 3]; directions.len()];
        Self {
            directions,
            intensities,
        }
    }
}

/// Parameters of [`photometric_stereo`].
#[derive(Clone, Debug, PartialEq)]
pub struct PsParams {
    /// Use the robust two-pass trimmed least squares.
    pub robust: bool,
    /// Fraction of darkest observations dropped in the first robust pass.
    pub trim_dark: f64,
    /// Fraction of brightest observations dropped in both robust passes.
    pub trim_bright: f64,
    /// Second robust pass: observations with predicted `n . l` at or below
    /// this count as shadowed.
    pub shadow_cos: f64,
}

impl Default for PsParams {
    fn default() -> Self {
        Self {
            robust: false,
            trim_dark: 0.25,
            trim_bright: 0.1,
            shadow_cos: 0.05,
        }
    }
}

/// Result of [`photometric_stereo`].
#[derive(Clone, Debug)]
pub struct PsOutput {
    /// Unit normals facing the camera; NaN outside the mask or where the
    /// system is singular.
    pub normals: NormalMap,
    /// Albedo `|g|` (in units of the intensity-normalised observations).
    pub albedo: Grid<f64>,
    /// RMS of `v_k - g . l_k` over the observations used.
    pub residual: Grid<f64>,
}

/// Estimates normals and albedo from `images` lit by `lights`, inside `mask`.
/// Parallel over rows.
pub fn photometric_stereo(
    images: &[Grid<[f64; 3]>],
    lights: &LightSet,
    mask: &Mask,
    params: &PsParams,
) -> Result<PsOutput, NormalsError> {
    let k = images.len();
    if k < 3 {
        return Err(NormalsError::TooFewImages(k));
    }
    if lights.directions.len() != k || lights.intensities.len() != k {
        return Err(NormalsError::LightCount {
            images: k,
            lights: lights.directions.len(),
            intensities: lights.intensities.len(),
        });
    }
    for (i, img) in images.iter().enumerate() {
        if img.size() != mask.size() {
            return Err(NormalsError::SizeMismatch {
                index: i,
                got: img.size(),
                expected: mask.size(),
            });
        }
    }
    for (i, (d, e)) in lights
        .directions
        .iter()
        .zip(&lights.intensities)
        .enumerate()
    {
        let len = dot3(*d, *d).sqrt();
        if !(len.is_finite() && len > 0.0 && e.iter().all(|v| v.is_finite() && *v > 0.0)) {
            return Err(NormalsError::BadLight(i));
        }
    }
    let dirs: Vec<[f64; 3]> = lights
        .directions
        .iter()
        .map(|d| {
            let l = dot3(*d, *d).sqrt();
            [d[0] / l, d[1] / l, d[2] / l]
        })
        .collect();
    let (w, h) = mask.size();
    let mut normals = Grid::filled(w, h, [f64::NAN; 3]);
    let mut albedo = Grid::filled(w, h, f64::NAN);
    let mut residual = Grid::filled(w, h, f64::NAN);
    normals
        .as_mut_slice()
        .par_chunks_mut(w)
        .zip(albedo.as_mut_slice().par_chunks_mut(w))
        .zip(residual.as_mut_slice().par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, ((nr, ar), rr))| {
            let mut obs: Vec<(f64, usize)> = Vec::with_capacity(k);
            for col in 0..w {
                if !mask.at(col, row) {
                    continue;
                }
                obs.clear();
                for (j, img) in images.iter().enumerate() {
                    let v = img.at(col, row);
                    let e = lights.intensities[j];
                    let x = (v[0] / e[0] + v[1] / e[1] + v[2] / e[2]) / 3.0;
                    if x.is_finite() {
                        obs.push((x, j));
                    }
                }
                if let Some((n, rho, res)) = solve_pixel(&mut obs, &dirs, params) {
                    nr[col] = n;
                    ar[col] = rho;
                    rr[col] = res;
                }
            }
        });
    Ok(PsOutput {
        normals,
        albedo,
        residual,
    })
}

/// Least squares `g` over the observations `used`; returns `(n, rho, rms)`.
fn fit(obs: &[(f64, usize)], dirs: &[[f64; 3]]) -> Option<([f64; 3], f64, f64)> {
    if obs.len() < 3 {
        return None;
    }
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    for &(v, j) in obs {
        let l = dirs[j];
        for r in 0..3 {
            b[r] += v * l[r];
            for c in 0..3 {
                a[r][c] += l[r] * l[c];
            }
        }
    }
    let g = solve3(a, b)?;
    let rho = dot3(g, g).sqrt();
    if !(rho.is_finite() && rho > 0.0) {
        return None;
    }
    let n = [g[0] / rho, g[1] / rho, g[2] / rho];
    let ss: f64 = obs
        .iter()
        .map(|&(v, j)| (v - dot3(g, dirs[j])).powi(2))
        .sum();
    Some((n, rho, (ss / obs.len() as f64).sqrt()))
}

fn solve_pixel(
    obs: &mut [(f64, usize)],
    dirs: &[[f64; 3]],
    p: &PsParams,
) -> Option<([f64; 3], f64, f64)> {
    if !p.robust {
        return fit(obs, dirs);
    }
    obs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let k = obs.len();
    let dark = ((p.trim_dark * k as f64) as usize).min(k);
    let bright = ((p.trim_bright * k as f64) as usize).min(k - dark);
    let (n, _, _) = fit(&obs[dark..k - bright], dirs)?;
    // Second pass: the lit observations by the first normal, highlights trimmed.
    let lit: Vec<(f64, usize)> = obs
        .iter()
        .copied()
        .filter(|&(_, j)| dot3(n, dirs[j]) > p.shadow_cos)
        .collect();
    let bright = (p.trim_bright * lit.len() as f64) as usize;
    fit(&lit[..lit.len() - bright], dirs).or(fit(&obs[dark..k - bright.min(k - dark)], dirs))
}

/// Solves the symmetric positive semi-definite 3 x 3 system `a x = b` (the
/// normal equations `Σ l lᵀ g = Σ v l`) by nalgebra's Cholesky
/// factorisation; `None` where it is singular: not positive definite, or
/// `det a = Π L_ii²` at most `1e-12 (trace a)³`.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let a = relief_geom::to_matrix3(&a);
    let scale = a.trace();
    let chol = a.cholesky()?;
    let det = chol.l_dirty().diagonal().product().powi(2);
    // Singular (or NaN) systems: too few independent lights at this pixel.
    if det.is_nan() || det <= 1e-12 * scale.powi(3) {
        return None;
    }
    Some(chol.solve(&Vector3::from(b)).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_system_solves_and_refuses_singular_sets() {
        // Normal equations of the lights x, y, z and (1, 1, 1)/sqrt(3):
        // a = I + J/3, b = a g for g = (0.2, -0.5, 0.7).
        let s = 1.0 / 3.0;
        let a = [[1.0 + s, s, s], [s, 1.0 + s, s], [s, s, 1.0 + s]];
        let g = [0.2, -0.5, 0.7];
        let b = [0, 1, 2].map(|i| dot3(a[i], g));
        let x = solve3(a, b).unwrap();
        assert!((0..3).all(|i| (x[i] - g[i]).abs() < 1e-15), "{x:?}");
        // Two lights span a plane only: singular.
        let l = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let mut a2 = [[0.0; 3]; 3];
        for d in l {
            for r in 0..3 {
                for c in 0..3 {
                    a2[r][c] += d[r] * d[c];
                }
            }
        }
        assert!(solve3(a2, [1.0, 1.0, 0.0]).is_none());
        // Nearly coplanar lights (det 1e-14 of trace³ 8): singular too.
        a2[2][2] = 1e-14;
        assert!(solve3(a2, [1.0, 1.0, 0.0]).is_none());
        a2[2][2] = 1e-3;
        assert!(solve3(a2, [1.0, 1.0, 0.0]).is_some());
        assert!(solve3([[f64::NAN; 3]; 3], [1.0; 3]).is_none());
    }
}
