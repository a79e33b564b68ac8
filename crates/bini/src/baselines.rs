//! The classical baselines every normal-integration paper reports:
//! Poisson integration (equal weights, the k = 0 limit of BiNI) and the two
//! spectral solves on the full image rectangle, orthographic only:
//!
//! - **Frankot-Chellappa** (Frankot and Chellappa, "A method for enforcing
//!   integrability in shape from shading algorithms", PAMI 1988): the surface
//!   whose Fourier-domain gradients are closest to the measured ones, with
//!   periodic boundaries: `Z(u, v) = (-i wu P - i wv Q) / (wu^2 + wv^2)`.
//! - **DCT Poisson** (Simchony, Chellappa and Shao, PAMI 1990): the least-
//!   squares surface of the forward differences on the rectangle, with the
//!   gradient averaged onto each edge, solved by the cosine transform that
//!   diagonalises the Neumann Laplacian.
//!
//! Both read the gradients `dz/dcol = -s n_x / n_z`, `dz/drow = -s n_y / n_z`
//! (camera-frame normals, `s` the pixel size) and treat pixels outside the
//! mask as flat (zero gradient): the usual caveat, since a spectral solve has
//! no notion of a domain. Depth outside the mask is NaN; each result has mean
//! depth 0 over the mask (its free offset).

use rustdct::DctPlanner;
use rustfft::{num_complex::Complex, FftPlanner};

use relief_geom::{Grid, Mask, NormalMap, Projection};

use crate::BiniError;

/// Gradients of the depth along columns and rows (zero outside the mask or
/// where the normal is unusable).
fn gradients(normals: &NormalMap, mask: &Mask, pixel_size: f64) -> (Vec<f64>, Vec<f64>) {
    let n = normals.len();
    let (mut p, mut q) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let v = normals.as_slice()[i];
        if mask.as_slice()[i] && v.iter().all(|c| c.is_finite()) && v[2] < 0.0 {
            p[i] = -pixel_size * v[0] / v[2];
            q[i] = -pixel_size * v[1] / v[2];
        }
    }
    (p, q)
}

fn orthographic(projection: &Projection, method: &'static str) -> Result<f64, BiniError> {
    match projection {
        Projection::Orthographic { pixel_size } => Ok(*pixel_size),
        Projection::Perspective(_) => Err(BiniError::NeedsOrthographic(method)),
    }
}

/// Depth on the mask with mean 0, NaN elsewhere.
fn finish(z: &[f64], mask: &Mask) -> Grid<f64> {
    let (w, h) = mask.size();
    let (mut s, mut c) = (0.0, 0usize);
    for (i, &m) in mask.as_slice().iter().enumerate() {
        if m {
            s += z[i];
            c += 1;
        }
    }
    let mean = if c > 0 { s / c as f64 } else { 0.0 };
    Grid::from_fn(w, h, |col, row| {
        let i = row * w + col;
        if mask.as_slice()[i] {
            z[i] - mean
        } else {
            f64::NAN
        }
    })
}

/// Frankot-Chellappa integration (periodic boundaries, orthographic).
pub fn frankot_chellappa(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
) -> Result<Grid<f64>, BiniError> {
    let s = orthographic(projection, "Frankot-Chellappa")?;
    let (w, h) = normals.size();
    let (p, q) = gradients(normals, mask, s);
    let mut planner = FftPlanner::<f64>::new();
    let mut pc: Vec<Complex<f64>> = p.iter().map(|&v| Complex::new(v, 0.0)).collect();
    let mut qc: Vec<Complex<f64>> = q.iter().map(|&v| Complex::new(v, 0.0)).collect();
    fft2(&mut planner, &mut pc, w, h, false);
    fft2(&mut planner, &mut qc, w, h, false);
    let freq = |k: usize, n: usize| {
        let k = if k <= n / 2 {
            k as f64
        } else {
            k as f64 - n as f64
        };
        2.0 * std::f64::consts::PI * k / n as f64
    };
    let mut z = vec![Complex::new(0.0, 0.0); w * h];
    for row in 0..h {
        let wv = freq(row, h);
        for col in 0..w {
            let wu = freq(col, w);
            let d = wu * wu + wv * wv;
            if d > 0.0 {
                let i = row * w + col;
                // z_hat = (-i wu P - i wv Q) / d
                z[i] = (pc[i] * Complex::new(0.0, -wu) + qc[i] * Complex::new(0.0, -wv)) / d;
            }
        }
    }
    fft2(&mut planner, &mut z, w, h, true);
    let scale = 1.0 / (w * h) as f64;
    let zr: Vec<f64> = z.iter().map(|c| c.re * scale).collect();
    Ok(finish(&zr, mask))
}

/// 2-D FFT in place (rows, then columns); unnormalised.
fn fft2(
    planner: &mut FftPlanner<f64>,
    data: &mut [Complex<f64>],
    w: usize,
    h: usize,
    inverse: bool,
) {
    let row_fft = if inverse {
        planner.plan_fft_inverse(w)
    } else {
        planner.plan_fft_forward(w)
    };
    for r in data.chunks_exact_mut(w) {
        row_fft.process(r);
    }
    let col_fft = if inverse {
        planner.plan_fft_inverse(h)
    } else {
        planner.plan_fft_forward(h)
    };
    for_each_column(data, w, h, |col| col_fft.process(col));
}

/// DCT Poisson integration (Neumann boundaries on the rectangle, orthographic).
pub fn dct_poisson(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
) -> Result<Grid<f64>, BiniError> {
    let s = orthographic(projection, "DCT Poisson")?;
    let (w, h) = normals.size();
    let (p, q) = gradients(normals, mask, s);
    // f = D' g with g the edge gradients (average of the two pixels' values).
    let mut f = vec![0.0; w * h];
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            if col + 1 < w {
                let g = 0.5 * (p[i] + p[i + 1]);
                f[i] -= g;
                f[i + 1] += g;
            }
            if row + 1 < h {
                let g = 0.5 * (q[i] + q[i + w]);
                f[i] -= g;
                f[i + w] += g;
            }
        }
    }
    let mut planner = DctPlanner::<f64>::new();
    dct2_2d(&mut planner, &mut f, w, h, false);
    let pi = std::f64::consts::PI;
    for row in 0..h {
        let lv = 2.0 - 2.0 * (pi * row as f64 / h as f64).cos();
        for col in 0..w {
            let lu = 2.0 - 2.0 * (pi * col as f64 / w as f64).cos();
            let i = row * w + col;
            // L z = f with L = D'D (positive semi-definite) and eigenvalues lu + lv.
            f[i] = if lu + lv > 0.0 { f[i] / (lu + lv) } else { 0.0 };
        }
    }
    dct2_2d(&mut planner, &mut f, w, h, true);
    Ok(finish(&f, mask))
}

/// 2-D DCT-II (forward) or its inverse (a scaled DCT-III), separable.
fn dct2_2d(planner: &mut DctPlanner<f64>, data: &mut [f64], w: usize, h: usize, inverse: bool) {
    // rustdct's DCT-III (which already halves the DC term) undoes its DCT-II
    // up to a factor n / 2 (checked by the round-trip test below).
    let along = |planner: &mut DctPlanner<f64>, line: &mut [f64]| {
        let n = line.len();
        if inverse {
            planner.plan_dct3(n).process_dct3(line);
            for v in line.iter_mut() {
                *v *= 2.0 / n as f64;
            }
        } else {
            planner.plan_dct2(n).process_dct2(line);
        }
    };
    for r in data.chunks_exact_mut(w) {
        along(planner, r);
    }
    for_each_column(data, w, h, |col| along(planner, col));
}

/// Applies `f` to every column of a row-major `w x h` array (through a copy).
fn for_each_column<T: Copy + Default>(
    data: &mut [T],
    w: usize,
    h: usize,
    mut f: impl FnMut(&mut [T]),
) {
    let mut col = vec![T::default(); h];
    for c in 0..w {
        for r in 0..h {
            col[r] = data[r * w + c];
        }
        f(&mut col);
        for r in 0..h {
            data[r * w + c] = col[r];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dct_round_trip() {
        let (w, h) = (7, 5);
        let orig: Vec<f64> = (0..w * h).map(|i| ((i * 37) % 11) as f64 - 3.0).collect();
        let mut v = orig.clone();
        let mut planner = DctPlanner::new();
        dct2_2d(&mut planner, &mut v, w, h, false);
        dct2_2d(&mut planner, &mut v, w, h, true);
        for (a, b) in v.iter().zip(&orig) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }
}
