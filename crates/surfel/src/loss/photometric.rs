//! The photometric loss of 2DGS (and 3DGS): `(1 − λ)·L1 + λ·(1 − SSIM)`, with
//! its exact gradient, and PSNR.
//!
//! Colours are unitless in `[0, 1]` (the SSIM constants assume a dynamic range
//! of 1). `L1` is the mean of `|r − t|` over all pixels and the three channels.
//! `SSIM` (Wang et al., IEEE TIP 2004) is the mean over all pixels and
//! channels of the per-channel SSIM map
//!
//! ```text
//! ssim = (2 μx μy + C1)(2 σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2))
//! ```
//!
//! with `μx = G∗x`, `σx² = G∗x² − μx²`, `σxy = G∗(xy) − μx μy`, where `G` is
//! the 11×11 Gaussian window (σ = 1.5 px, sum 1) applied with 5 px of zero
//! padding, like `torch.nn.functional.conv2d(x, window, padding=5)` in the
//! 3DGS/2DGS `ssim`. `x` is the rendered image and `y` the target. The 2DGS
//! default is `λ = 0.2` (`../shared/reference/2dgs.md` §1.5, 2DGS paper
//! Sec. 4).
//!
//! The gradient is exact: the per-pixel partials of the SSIM map with respect
//! to `μx`, `G∗x²` and `G∗(xy)` are backpropagated through the convolution,
//! whose adjoint is the same convolution with the same zero padding because
//! the window is symmetric.

use rayon::prelude::*;

use crate::loss::wide;
use crate::Real;

/// Half-width of the SSIM window, pixels (an 11×11 window).
const RADIUS: usize = 5;
/// Width of the SSIM window, pixels.
const WINDOW: usize = 2 * RADIUS + 1;
/// Standard deviation of the Gaussian SSIM window, pixels (Wang et al. 2004;
/// 3DGS/2DGS `utils/loss_utils.py`).
const SIGMA_PX: f64 = 1.5;
/// `(K1·L)²` with `K1 = 0.01` and dynamic range `L = 1` (Wang et al. 2004).
const C1: Real = 0.01 * 0.01;
/// `(K2·L)²` with `K2 = 0.03` and dynamic range `L = 1` (Wang et al. 2004).
const C2: Real = 0.03 * 0.03;

/// Number of window sums per pixel: `x, y, x², y², xy` for each of 3 channels.
const MOMENTS: usize = 15;
/// Number of SSIM partials per pixel: `∂/∂μx, ∂/∂(G∗x²), ∂/∂(G∗xy)` per channel.
const PARTIALS: usize = 9;

/// The value of [`photometric_loss`] and its two terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotometricValue {
    /// Mean absolute difference over all pixels and channels.
    pub l1: Real,
    /// Mean SSIM over all pixels and channels (1 for identical images).
    pub ssim: Real,
    /// `(1 − λ)·l1 + λ·(1 − ssim)`.
    pub total: Real,
}

/// The photometric loss `(1 − λ)·L1 + λ·(1 − SSIM)` of `rendered` against
/// `target` (both `width * height` RGB pixels, row-major) with
/// `λ = lambda_dssim`; see the [module docs](self) for the exact definition.
///
/// `grad` is **overwritten** with `∂ total / ∂ rendered`. The `L1` part of the
/// gradient is `sign(r − t)/(3N)`, 0 where `r = t`. Empty images give
/// `l1 = 0`, `ssim = 1`, `total = 0`.
///
/// Cost: two separable 11-tap blurs of 15 values per pixel forward and one of
/// 9 values backward, parallel over rows; the sums are made per row and the
/// rows added in order, so the result does not depend on the thread count.
/// This allocates two buffers of 15 values per pixel; a training loop should
/// call [`photometric_loss_with`] with a kept [`PhotometricScratch`] instead
/// (the same result, without the page faults of fresh buffers).
///
/// # Panics
///
/// If `rendered`, `target` or `grad` does not hold `width * height` pixels.
pub fn photometric_loss(
    rendered: &[[Real; 3]],
    target: &[[Real; 3]],
    width: usize,
    height: usize,
    lambda_dssim: Real,
    grad: &mut [[Real; 3]],
) -> PhotometricValue {
    let mut scratch = PhotometricScratch::default();
    photometric_loss_with(
        &mut scratch,
        rendered,
        target,
        width,
        height,
        lambda_dssim,
        grad,
    )
}

/// Working buffers of [`photometric_loss_with`], kept between calls (they grow
/// to 2 × 15 values per pixel of the largest image seen).
#[derive(Clone, Debug, Default)]
pub struct PhotometricScratch {
    moments: Vec<Real>,
    other: Vec<Real>,
}

/// [`photometric_loss`] with caller-kept working buffers: bit-identical
/// results, no allocation once `scratch` has grown to the image size.
///
/// # Panics
///
/// If `rendered`, `target` or `grad` does not hold `width * height` pixels.
pub fn photometric_loss_with(
    scratch: &mut PhotometricScratch,
    rendered: &[[Real; 3]],
    target: &[[Real; 3]],
    width: usize,
    height: usize,
    lambda_dssim: Real,
    grad: &mut [[Real; 3]],
) -> PhotometricValue {
    let n = width * height;
    assert_eq!(
        rendered.len(),
        n,
        "rendered must hold width * height pixels"
    );
    assert_eq!(target.len(), n, "target must hold width * height pixels");
    assert_eq!(grad.len(), n, "grad must hold width * height pixels");
    if n == 0 {
        return PhotometricValue {
            l1: 0.0,
            ssim: 1.0,
            total: 0.0,
        };
    }
    let window = gaussian_window();

    // Two flat buffers of 15 values per pixel serve all stages: `buf` holds
    // the moments, then (its first 9n values) the scratch of the backward
    // blur; `other` holds the forward blur's scratch, then the partials.
    // Every stage writes its output in full before reading it.
    let PhotometricScratch {
        moments: buf,
        other,
    } = scratch;
    buf.resize(n * MOMENTS, 0.0);
    other.resize(n * MOMENTS, 0.0);
    let (buf, other) = (&mut buf[..n * MOMENTS], &mut other[..n * MOMENTS]);

    // Window sums of x, y, x², y², xy for each channel.
    buf.par_chunks_mut(width * MOMENTS)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, m) in row.chunks_exact_mut(MOMENTS).enumerate() {
                let (r, t) = (&rendered[y * width + x], &target[y * width + x]);
                for c in 0..3 {
                    let (x, y) = (r[c], t[c]);
                    m[5 * c..5 * c + 5].copy_from_slice(&[x, y, x * x, y * y, x * y]);
                }
            }
        });
    blur::<MOMENTS>(buf, other, width, height, &window);
    let moments = &*buf;

    // The SSIM map, its partials and the L1 sum, one row at a time.
    let partials = &mut other[..n * PARTIALS];
    let row_sums: Vec<(f64, f64)> = partials
        .par_chunks_mut(width * PARTIALS)
        .enumerate()
        .map(|(y, prow)| {
            let base = y * width;
            let mut ssim_sum = 0.0f64;
            let mut l1_sum = 0.0f64;
            for (x, p) in prow.chunks_exact_mut(PARTIALS).enumerate() {
                let i = base + x;
                let m = &moments[i * MOMENTS..(i + 1) * MOMENTS];
                for c in 0..3 {
                    let (s, d_mu, d_xx, d_xy) = ssim_and_partials(&m[5 * c..5 * c + 5]);
                    p[3 * c..3 * c + 3].copy_from_slice(&[d_mu, d_xx, d_xy]);
                    ssim_sum += wide(s);
                    l1_sum += wide((rendered[i][c] - target[i][c]).abs());
                }
            }
            (ssim_sum, l1_sum)
        })
        .collect();
    let (mut ssim_sum, mut l1_sum) = (0.0f64, 0.0f64);
    for (s, l) in row_sums {
        ssim_sum += s;
        l1_sum += l;
    }
    let count = 3.0 * n as f64;
    let ssim = ssim_sum / count;
    let l1 = l1_sum / count;
    let lambda = wide(lambda_dssim);
    let total = (1.0 - lambda) * l1 + lambda * (1.0 - ssim);

    // Backward: the adjoint of the zero-padded symmetric blur is the same blur.
    blur::<PARTIALS>(partials, &mut buf[..n * PARTIALS], width, height, &window);
    let partials = &*partials;
    let k_l1 = ((1.0 - lambda) / count) as Real;
    let k_ssim = (-lambda / count) as Real;
    grad.par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, grow)| {
            let base = y * width;
            for (x, g) in grow.iter_mut().enumerate() {
                let i = base + x;
                let (r, t) = (&rendered[i], &target[i]);
                let p = &partials[i * PARTIALS..(i + 1) * PARTIALS];
                for c in 0..3 {
                    let diff = r[c] - t[c];
                    let sign = if diff > 0.0 {
                        1.0
                    } else if diff < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
                    let d_ssim = p[3 * c] + 2.0 * r[c] * p[3 * c + 1] + t[c] * p[3 * c + 2];
                    g[c] = k_l1 * sign + k_ssim * d_ssim;
                }
            }
        });

    PhotometricValue {
        l1: l1 as Real,
        ssim: ssim as Real,
        total: total as Real,
    }
}

/// Peak signal-to-noise ratio in dB, `10·log10(1 / MSE)` with peak 1 and the
/// MSE over all pixels and the three channels; `+∞` when the images are equal
/// (or empty).
///
/// # Panics
///
/// If the two images have different lengths.
pub fn psnr(rendered: &[[Real; 3]], target: &[[Real; 3]]) -> Real {
    assert_eq!(rendered.len(), target.len(), "images differ in size");
    let mut sum = 0.0f64;
    for (r, t) in rendered.iter().zip(target) {
        for c in 0..3 {
            let d = wide(r[c] - t[c]);
            sum += d * d;
        }
    }
    if sum == 0.0 {
        return Real::INFINITY;
    }
    let mse = sum / (3.0 * rendered.len() as f64);
    (-10.0 * mse.log10()) as Real
}

/// The SSIM of one pixel and channel from its window sums
/// `[μx, μy, G∗x², G∗y², G∗xy]`, and its partials with respect to `μx`,
/// `G∗x²` and `G∗xy`.
#[inline]
fn ssim_and_partials(m: &[Real]) -> (Real, Real, Real, Real) {
    let (mx, my, exx, eyy, exy) = (m[0], m[1], m[2], m[3], m[4]);
    let var_x = exx - mx * mx;
    let var_y = eyy - my * my;
    let cov = exy - mx * my;
    let a1 = 2.0 * mx * my + C1;
    let a2 = 2.0 * cov + C2;
    let b1 = mx * mx + my * my + C1;
    let b2 = var_x + var_y + C2;
    let inv = 1.0 / (b1 * b2);
    let s = a1 * a2 * inv;
    let ds_da1 = a2 * inv;
    let ds_da2 = a1 * inv;
    let ds_db1 = -s / b1;
    let ds_db2 = -s / b2;
    // ∂a1/∂μx = 2μy, ∂a2/∂μx = −2μy, ∂b1/∂μx = 2μx, ∂b2/∂μx = −2μx;
    // ∂b2/∂(G∗x²) = 1; ∂a2/∂(G∗xy) = 2.
    let d_mu = 2.0 * my * (ds_da1 - ds_da2) + 2.0 * mx * (ds_db1 - ds_db2);
    (s, d_mu, ds_db2, 2.0 * ds_da2)
}

/// The 1-D Gaussian window, σ = [`SIGMA_PX`], normalised to sum 1 (computed in
/// f64, then rounded).
fn gaussian_window() -> [Real; WINDOW] {
    let mut g = [0.0f64; WINDOW];
    for (k, gk) in g.iter_mut().enumerate() {
        let d = k as f64 - RADIUS as f64;
        *gk = (-(d * d) / (2.0 * SIGMA_PX * SIGMA_PX)).exp();
    }
    let sum: f64 = g.iter().sum();
    g.map(|v| (v / sum) as Real)
}

/// Blurs every component of `buf` (`K` values per pixel, flat) in place with
/// the separable window and zero padding; `scratch` (same length) holds the
/// horizontal pass. Each output is a sum over the taps in ascending order, so
/// the result does not depend on the thread count.
fn blur<const K: usize>(
    buf: &mut [Real],
    scratch: &mut [Real],
    width: usize,
    height: usize,
    window: &[Real; WINDOW],
) {
    debug_assert_eq!(buf.len(), width * height * K);
    debug_assert_eq!(scratch.len(), buf.len());
    let stride = width * K;
    // Horizontal pass: buf -> scratch. For each tap, one shifted axpy over the
    // row (flat, so it vectorises).
    scratch
        .par_chunks_mut(stride)
        .zip(buf.par_chunks(stride))
        .for_each(|(d, s)| {
            d.fill(0.0);
            for (k, &gk) in window.iter().enumerate() {
                // Output x reads input x + k − RADIUS, where that is inside.
                let x_lo = RADIUS.saturating_sub(k);
                let x_hi = width.min((width + RADIUS).saturating_sub(k));
                if x_lo >= x_hi {
                    continue;
                }
                let s_lo = x_lo + k - RADIUS;
                let src = &s[s_lo * K..(s_lo + x_hi - x_lo) * K];
                axpy(&mut d[x_lo * K..x_hi * K], src, gk);
            }
        });
    // Vertical pass: scratch -> buf, one axpy of a whole row per tap.
    let src: &[Real] = scratch;
    buf.par_chunks_mut(stride).enumerate().for_each(|(y, d)| {
        let lo = RADIUS.saturating_sub(y);
        let hi = WINDOW.min(height + RADIUS - y);
        d.fill(0.0);
        for k in lo..hi {
            let yy = y + k - RADIUS;
            axpy(d, &src[yy * stride..(yy + 1) * stride], window[k]);
        }
    });
}

/// `d += a · s` elementwise.
#[inline]
fn axpy(d: &mut [Real], s: &[Real], a: Real) {
    for (d, s) in d.iter_mut().zip(s) {
        *d += a * s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::test_rng::TestRng;

    /// The deterministic pair of `scripts/ssim_golden.py` (computed in f64,
    /// then rounded to `Real`).
    fn golden_pair(width: usize, height: usize) -> (Vec<[Real; 3]>, Vec<[Real; 3]>) {
        let mut r = Vec::with_capacity(width * height);
        let mut t = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                let (xf, yf) = (x as f64, y as f64);
                let mut rp = [0.0; 3];
                let mut tp = [0.0; 3];
                for c in 0..3 {
                    let cf = c as f64;
                    rp[c] = (0.5
                        + 0.3 * (0.37 * xf + 0.21 * yf + 1.3 * cf).sin()
                        + 0.15 * (0.9 * xf - 0.45 * yf + 0.7 * cf).cos())
                        as Real;
                    tp[c] = (0.5
                        + 0.3 * (0.35 * xf + 0.24 * yf + 1.3 * cf + 0.4).sin()
                        + 0.1 * (1.1 * xf + 0.3 * yf - 0.5 * cf).cos())
                        as Real;
                }
                r.push(rp);
                t.push(tp);
            }
        }
        (r, t)
    }

    fn random_image(rng: &mut TestRng, n: usize) -> Vec<[Real; 3]> {
        (0..n)
            .map(|_| {
                [
                    rng.uniform(0.05, 0.95),
                    rng.uniform(0.05, 0.95),
                    rng.uniform(0.05, 0.95),
                ]
            })
            .collect()
    }

    fn value(r: &[[Real; 3]], t: &[[Real; 3]], w: usize, h: usize, lambda: Real) -> Real {
        let mut g = vec![[0.0; 3]; w * h];
        photometric_loss(r, t, w, h, lambda, &mut g).total
    }

    #[test]
    fn window_is_normalised_and_symmetric() {
        let g = gaussian_window();
        let sum: f64 = g.iter().map(|&v| wide(v)).sum();
        assert!((sum - 1.0).abs() < 1e-6, "sum {sum}");
        for k in 0..WINDOW {
            assert_eq!(g[k], g[WINDOW - 1 - k]);
        }
        assert!(g[RADIUS] > g[RADIUS - 1]);
    }

    #[test]
    fn ssim_of_an_image_with_itself_is_one_and_stationary() {
        let (w, h) = (13, 9);
        let mut rng = TestRng::new(7);
        let img = random_image(&mut rng, w * h);
        let mut grad = vec![[1.0; 3]; w * h];
        let v = photometric_loss(&img, &img, w, h, 1.0, &mut grad);
        assert!((v.ssim - 1.0).abs() < 1e-5, "ssim {}", v.ssim);
        assert_eq!(v.l1, 0.0);
        assert!(v.total.abs() < 1e-5, "total {}", v.total);
        // 1 − SSIM has its minimum there: the gradient vanishes up to rounding
        // (typical entries away from it are ~1e-3, see the FD test).
        let tol: Real = if cfg!(feature = "f64") { 1e-12 } else { 1e-6 };
        for g in &grad {
            for c in 0..3 {
                assert!(g[c].abs() < tol, "grad {g:?}");
            }
        }
    }

    #[test]
    fn ssim_of_a_constant_offset_has_the_closed_form_in_the_interior() {
        // x = a, y = b constant: variances vanish, so ssim = (2ab + C1)/(a² + b² + C1)
        // wherever the window is inside the image; at the border the zero
        // padding scales μ by the same factor for both images.
        let (w, h) = (31, 25);
        let (a, b): (Real, Real) = (0.6, 0.4);
        let r = vec![[a; 3]; w * h];
        let t = vec![[b; 3]; w * h];
        let mut grad = vec![[0.0; 3]; w * h];
        let v = photometric_loss(&r, &t, w, h, 0.0, &mut grad);
        assert!((v.l1 - 0.2).abs() < 1e-6);
        assert!((v.total - v.l1).abs() < 1e-7);
        // The grad for λ = 0 is the L1 part only: sign(r − t)/(3N).
        let expect = 1.0 / (3.0 * (w * h) as Real);
        for g in &grad {
            for c in 0..3 {
                assert!((g[c] - expect).abs() < 1e-9);
            }
        }
        // The interior map value, through the per-pixel formula.
        let m = [a, b, a * a, b * b, a * b];
        let (s, _, _, _) = ssim_and_partials(&m);
        let closed = (2.0 * a * b + C1) / (a * a + b * b + C1);
        assert!((s - closed).abs() < 1e-6, "{s} vs {closed}");
    }

    #[test]
    fn psnr_closed_form() {
        let r = vec![[0.5; 3]; 12];
        let t = vec![[0.6; 3]; 12];
        // MSE 0.01 -> 20 dB.
        assert!((psnr(&r, &t) - 20.0).abs() < 1e-4);
        assert_eq!(psnr(&r, &r), Real::INFINITY);
    }

    /// The golden SSIM of [`golden_pair`] at 32×24.
    ///
    /// Provenance: `python3 scripts/ssim_golden.py` (numpy 2.4.6, scipy 1.17.1;
    /// a direct 2-D `scipy.signal.convolve2d(..., mode="same",
    /// boundary="fill")` with the outer-product 11×11 window, in f64),
    /// printed `ssim = 0.6342722896407449` and `l1 = 0.13518876084260698`.
    #[test]
    fn ssim_matches_the_independent_python_golden() {
        const SSIM_GOLDEN: f64 = 0.634_272_289_640_744_9;
        const L1_GOLDEN: f64 = 0.135_188_760_842_606_98;
        let (w, h) = (32, 24);
        let (r, t) = golden_pair(w, h);
        let mut grad = vec![[0.0; 3]; w * h];
        let v = photometric_loss(&r, &t, w, h, 0.2, &mut grad);
        // f32: the inputs are rounded to f32 and the window sums accumulate in
        // f32 (~1e-7 relative each), far inside 1e-5; f64 differs from the
        // golden only by summation order.
        let tol = if cfg!(feature = "f64") { 1e-12 } else { 1e-5 };
        let rel = |a: Real, b: f64| (wide(a) - b).abs() / b.abs();
        assert!(
            rel(v.ssim, SSIM_GOLDEN) < tol,
            "ssim {} vs {SSIM_GOLDEN}",
            v.ssim
        );
        assert!(rel(v.l1, L1_GOLDEN) < tol, "l1 {} vs {L1_GOLDEN}", v.l1);
        let total = 0.8 * L1_GOLDEN + 0.2 * (1.0 - SSIM_GOLDEN);
        assert!(rel(v.total, total) < tol);
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (w, h) = (13, 9);
        let mut rng = TestRng::new(2024);
        let r = random_image(&mut rng, w * h);
        let t = random_image(&mut rng, w * h);
        // f32: h = 1e-2 keeps the rounding of `total` (ulp ~3e-8 at 0.3,
        // i.e. ~1.5e-6 after dividing by 2h) well below the typical gradient
        // entry (~1e-3, the 1/(3N) scale); the truncation error is O(h²/σ²)
        // with σ ~ 0.25 the local contrast, ~1e-3 relative. Hence relative
        // 2e-2 plus absolute 1e-5 (measured worst: 5.4e-7 absolute, 9e-4
        // relative). f64: h = 1e-5, truncation ~1e-10 relative, rounding
        // ~1e-17/h ~ 1e-12 absolute: relative 1e-6 plus absolute 1e-12
        // (measured worst: 3e-9 relative, 1.5e-12 absolute).
        let (step, rel_tol, abs_tol): (Real, Real, Real) = if cfg!(feature = "f64") {
            (1e-5, 1e-6, 1e-12)
        } else {
            (1e-2, 2e-2, 1e-5)
        };
        for &lambda in &[0.2 as Real, 1.0] {
            let mut grad = vec![[0.0; 3]; w * h];
            photometric_loss(&r, &t, w, h, lambda, &mut grad);
            let mut checked = 0;
            while checked < 20 {
                let i = rng.below(w * h);
                let c = rng.below(3);
                // Stay off the kink of |r − t| (it matters only when λ < 1).
                if (r[i][c] - t[i][c]).abs() < 3.0 * step {
                    continue;
                }
                let mut rp = r.clone();
                rp[i][c] += step;
                let mut rm = r.clone();
                rm[i][c] -= step;
                let fd =
                    (value(&rp, &t, w, h, lambda) - value(&rm, &t, w, h, lambda)) / (2.0 * step);
                let an = grad[i][c];
                assert!(
                    (fd - an).abs() <= abs_tol + rel_tol * an.abs(),
                    "λ {lambda} pixel {i} channel {c}: fd {fd} analytic {an}"
                );
                checked += 1;
            }
        }
    }

    #[test]
    fn result_does_not_depend_on_the_thread_count() {
        let (w, h) = (37, 29);
        let mut rng = TestRng::new(5);
        let r = random_image(&mut rng, w * h);
        let t = random_image(&mut rng, w * h);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut g = vec![[0.0; 3]; w * h];
                let v = photometric_loss(&r, &t, w, h, 0.2, &mut g);
                (v, g)
            })
        };
        let (v1, g1) = run(1);
        let (v4, g4) = run(4);
        assert_eq!(v1, v4);
        assert_eq!(g1, g4);
    }

    #[test]
    fn grad_is_overwritten() {
        let (w, h) = (6, 5);
        let (r, t) = golden_pair(w, h);
        let mut g0 = vec![[0.0; 3]; w * h];
        let mut g1 = vec![[7.0; 3]; w * h];
        photometric_loss(&r, &t, w, h, 0.2, &mut g0);
        photometric_loss(&r, &t, w, h, 0.2, &mut g1);
        assert_eq!(g0, g1);
    }

    #[test]
    fn kept_scratch_gives_identical_results() {
        // A larger image first, so the scratch is reused shrunk.
        let mut scratch = PhotometricScratch::default();
        let (r, t) = golden_pair(20, 15);
        let mut g = vec![[0.0; 3]; 300];
        photometric_loss_with(&mut scratch, &r, &t, 20, 15, 0.2, &mut g);
        let (w, h) = (13, 9);
        let (r, t) = golden_pair(w, h);
        let mut g0 = vec![[0.0; 3]; w * h];
        let mut g1 = vec![[0.0; 3]; w * h];
        let v0 = photometric_loss(&r, &t, w, h, 0.2, &mut g0);
        let v1 = photometric_loss_with(&mut scratch, &r, &t, w, h, 0.2, &mut g1);
        assert_eq!(v0, v1);
        assert_eq!(g0, g1);
    }
}
