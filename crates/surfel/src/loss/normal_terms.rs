//! Per-pixel normal and mask losses: normal consistency (2DGS), a cosine prior
//! on any normal field, and binary cross-entropy on the opacity.
//!
//! * [`normal_consistency`]: `L_n = mean_p (1 − N_p · (A_p N_d,p))`, with `N`
//!   the *unnormalised* rendered normal `Σ_i w_i n_i`, `A` the accumulated
//!   opacity (detached) and `N_d` the depth normal of
//!   [`depth_to_normal`](super::depth_to_normal). 2DGS paper Sec. 4 and
//!   `../shared/reference/2dgs.md` §1.5 (which notes this is not exactly the
//!   paper's `Σ_i ω_i (1 − n_iᵀ N_d)`).
//! * [`normal_prior`]: `mean over valid pixels of (1 − cos(N, N_prior))`,
//!   as in the StableNormal prior of `../shared/reference/2dgs.md` §3.2. It
//!   takes any vector field: the rendered normal, or the depth normal.
//! * [`mask_loss`]: `mean_p −(m ln A + (1 − m) ln(1 − A))`.
//!
//! Normals are unitless camera- or world-frame vectors (the losses only need
//! both arguments in the same frame). Each loss **adds** its gradient to the
//! caller's buffers. Sums are made per block of 4096 pixels and the
//! blocks added in order, so the values do not depend on the thread count.

use rayon::prelude::*;

use crate::loss::wide;
use crate::Real;

/// Pixels per parallel block; the block partition is fixed, so sums are
/// reproducible whatever the thread count.
const BLOCK: usize = 4096;
/// Rendered normals shorter than this (no surfel there) are left out of
/// [`normal_prior`]'s sum (but still counted in its mean).
const MIN_NORMAL_LEN: Real = 1e-6;
/// Added to `|a||b|` in the cosine of [`normal_prior`], so a zero prior
/// gives cosine 0 instead of 0/0; negligible for unit-scale vectors (below
/// the f32 rounding of `|a||b| ≈ 1`).
const COS_EPS: Real = 1e-8;
/// Opacity clamp of [`mask_loss`], keeping `ln A` and `ln(1 − A)` finite.
const ALPHA_CLAMP: Real = 1e-6;

#[inline]
fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Normal consistency `L = mean_p (1 − N_p · (A_p N_d,p))` of the rendered
/// normal `rendered_normal` (unnormalised), the opacity `alpha` (treated as a
/// constant) and the depth normal `depth_normal`; see the
/// [module docs](self).
///
/// **Adds** `∂L/∂N = −A N_d / P` to `grad_rendered` and `∂L/∂N_d = −A N / P`
/// to `grad_depth_normal` (`P` pixels). Returns 0 for empty images.
///
/// # Panics
///
/// If the slices differ in length.
pub fn normal_consistency(
    rendered_normal: &[[Real; 3]],
    alpha: &[Real],
    depth_normal: &[[Real; 3]],
    grad_rendered: &mut [[Real; 3]],
    grad_depth_normal: &mut [[Real; 3]],
) -> Real {
    let n = rendered_normal.len();
    for len in [
        alpha.len(),
        depth_normal.len(),
        grad_rendered.len(),
        grad_depth_normal.len(),
    ] {
        assert_eq!(len, n, "all slices must hold the same number of pixels");
    }
    if n == 0 {
        return 0.0;
    }
    let scale = 1.0 / n as Real;
    let sums: Vec<f64> = grad_rendered
        .par_chunks_mut(BLOCK)
        .zip(grad_depth_normal.par_chunks_mut(BLOCK))
        .enumerate()
        .map(|(b, (g_rend, g_dep))| {
            let base = b * BLOCK;
            let mut sum = 0.0f64;
            for (j, (gr, gd)) in g_rend.iter_mut().zip(g_dep.iter_mut()).enumerate() {
                let i = base + j;
                let (r, d, a) = (rendered_normal[i], depth_normal[i], alpha[i]);
                sum += wide(1.0 - a * dot(r, d));
                let k = a * scale;
                for c in 0..3 {
                    gr[c] -= k * d[c];
                    gd[c] -= k * r[c];
                }
            }
            sum
        })
        .collect();
    (sums.iter().sum::<f64>() / n as f64) as Real
}

/// Cosine prior `L = (1/V) Σ_{valid p} (1 − cos(N_p, N_prior,p))` over the
/// `V` pixels where `valid` is true, with
/// `cos(a, b) = a·b / (|a||b| + 1e-8)`.
///
/// Works for any vector field in place of `rendered_normal` (unnormalised
/// rendered normals, or the depth normal of
/// [`depth_to_normal`](super::depth_to_normal)). Valid pixels with
/// `|rendered_normal| < 1e-6` add 0 to the sum but still count in `V`.
///
/// `alpha` does not enter the value: the cosine is invariant to scaling its
/// first argument, so the alpha-normalised normal `N/A` gives the same loss;
/// it is taken (and its length checked) to match [`normal_consistency`].
///
/// **Adds** the exact `∂L/∂N` to `grad_rendered`:
/// `−(1/V)(b/D − (a·b) |b| a / (|a| D²))` with `D = |a||b| + 1e-8`. Returns 0,
/// and adds nothing, if no pixel is valid.
///
/// # Panics
///
/// If the slices differ in length.
pub fn normal_prior(
    rendered_normal: &[[Real; 3]],
    alpha: &[Real],
    prior: &[[Real; 3]],
    valid: &[bool],
    grad_rendered: &mut [[Real; 3]],
) -> Real {
    let n = rendered_normal.len();
    for len in [alpha.len(), prior.len(), valid.len(), grad_rendered.len()] {
        assert_eq!(len, n, "all slices must hold the same number of pixels");
    }
    let count = valid.iter().filter(|&&v| v).count();
    if count == 0 {
        return 0.0;
    }
    let scale = 1.0 / count as Real;
    let sums: Vec<f64> = grad_rendered
        .par_chunks_mut(BLOCK)
        .enumerate()
        .map(|(b, g_rend)| {
            let base = b * BLOCK;
            let mut sum = 0.0f64;
            for (j, g) in g_rend.iter_mut().enumerate() {
                let i = base + j;
                if !valid[i] {
                    continue;
                }
                let (a, p) = (rendered_normal[i], prior[i]);
                let len_a = dot(a, a).sqrt();
                if len_a < MIN_NORMAL_LEN {
                    continue;
                }
                let len_p = dot(p, p).sqrt();
                let denom = len_a * len_p + COS_EPS;
                let ab = dot(a, p);
                let cos = ab / denom;
                sum += wide(1.0 - cos);
                // ∂cos/∂a = b/D − (a·b)/D² · |b| a/|a|.
                let k_a = cos * len_p / (denom * len_a);
                for c in 0..3 {
                    g[c] -= scale * (p[c] / denom - k_a * a[c]);
                }
            }
            sum
        })
        .collect();
    (sums.iter().sum::<f64>() / count as f64) as Real
}

/// Binary cross-entropy `L = mean_p −(m ln A + (1 − m) ln(1 − A))` of the
/// opacity `alpha` against `mask` (`m = 1` where true), with `A` clamped to
/// `[1e-6, 1 − 1e-6]`.
///
/// **Adds** `∂L/∂A = (−m/A + (1 − m)/(1 − A)) / P` to `grad_alpha`, 0 where the
/// clamp is active (`A` outside the interval). Returns 0 for empty images.
///
/// # Panics
///
/// If the slices differ in length.
pub fn mask_loss(alpha: &[Real], mask: &[bool], grad_alpha: &mut [Real]) -> Real {
    let n = alpha.len();
    assert_eq!(mask.len(), n, "mask must hold as many pixels as alpha");
    assert_eq!(
        grad_alpha.len(),
        n,
        "grad_alpha must hold as many pixels as alpha"
    );
    if n == 0 {
        return 0.0;
    }
    let scale = 1.0 / n as Real;
    let (lo, hi) = (ALPHA_CLAMP, 1.0 - ALPHA_CLAMP);
    let sums: Vec<f64> = grad_alpha
        .par_chunks_mut(BLOCK)
        .enumerate()
        .map(|(b, g_alpha)| {
            let base = b * BLOCK;
            let mut sum = 0.0f64;
            for (j, g) in g_alpha.iter_mut().enumerate() {
                let i = base + j;
                let a = alpha[i];
                let clamped = a.clamp(lo, hi);
                let inside = a >= lo && a <= hi;
                if mask[i] {
                    sum -= wide(clamped.ln());
                    if inside {
                        *g -= scale / a;
                    }
                } else {
                    sum -= wide((1.0 - clamped).ln());
                    if inside {
                        *g += scale / (1.0 - a);
                    }
                }
            }
            sum
        })
        .collect();
    (sums.iter().sum::<f64>() / n as f64) as Real
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::test_rng::TestRng;

    fn random_vectors(rng: &mut TestRng, n: usize, lo: f64, hi: f64) -> Vec<[Real; 3]> {
        (0..n)
            .map(|_| {
                [
                    rng.uniform(lo, hi),
                    rng.uniform(lo, hi),
                    rng.uniform(lo, hi),
                ]
            })
            .collect()
    }

    /// (step, relative, absolute) tolerances of the FD checks. The losses are
    /// means over ~50 pixels of O(1) terms; f32 rounds the returned value
    /// (ulp ~6e-8 at 1), which after dividing by 2h = 2e-2 is ~3e-6
    /// absolute, against gradient entries ~1/P ~ 2e-2; truncation is
    /// O(h²) ~ 1e-4 relative for these smooth terms.
    fn tolerances() -> (Real, Real, Real) {
        if cfg!(feature = "f64") {
            (1e-5, 1e-6, 1e-10)
        } else {
            (1e-2, 1e-2, 2e-5)
        }
    }

    fn assert_close(fd: Real, an: Real, rel: Real, abs: Real, what: &str) {
        assert!(
            (fd - an).abs() <= abs + rel * an.abs(),
            "{what}: fd {fd} analytic {an}"
        );
    }

    #[test]
    fn consistency_closed_forms() {
        let r = vec![[0.0, 0.6, -0.8]; 10];
        let mut g1 = vec![[0.0; 3]; 10];
        let mut g2 = vec![[0.0; 3]; 10];
        let l = normal_consistency(&r, &[1.0; 10], &r, &mut g1, &mut g2);
        assert!(l.abs() < 1e-6);
        let l = normal_consistency(&r, &[0.5; 10], &r, &mut g1, &mut g2);
        assert!((l - 0.5).abs() < 1e-6);
        // Added: twice −A N / P with A = 1, then 0.5.
        assert!((g2[3][1] - (-(1.0 + 0.5) * 0.6 / 10.0)).abs() < 1e-6);
        let empty: [[Real; 3]; 0] = [];
        assert_eq!(
            normal_consistency(&empty, &[], &empty, &mut [], &mut []),
            0.0
        );
    }

    #[test]
    fn consistency_matches_central_differences() {
        let n = 50;
        let mut rng = TestRng::new(11);
        let r = random_vectors(&mut rng, n, -1.0, 1.0);
        let d = random_vectors(&mut rng, n, -1.0, 1.0);
        let alpha: Vec<Real> = (0..n).map(|_| rng.uniform(0.0, 1.0)).collect();
        let mut gr = vec![[0.25; 3]; n];
        let mut gd = vec![[-0.25; 3]; n];
        normal_consistency(&r, &alpha, &d, &mut gr, &mut gd);
        let value = |r: &[[Real; 3]], d: &[[Real; 3]]| {
            normal_consistency(r, &alpha, d, &mut vec![[0.0; 3]; n], &mut vec![[0.0; 3]; n])
        };
        let (h, rel, abs) = tolerances();
        for _ in 0..20 {
            let (i, c) = (rng.below(n), rng.below(3));
            for which in 0..2 {
                let (mut p, mut m) = if which == 0 {
                    (r.clone(), r.clone())
                } else {
                    (d.clone(), d.clone())
                };
                p[i][c] += h;
                m[i][c] -= h;
                let fd = if which == 0 {
                    (value(&p, &d) - value(&m, &d)) / (2.0 * h)
                } else {
                    (value(&r, &p) - value(&r, &m)) / (2.0 * h)
                };
                let an = if which == 0 {
                    gr[i][c] - 0.25
                } else {
                    gd[i][c] + 0.25
                };
                assert_close(fd, an, rel, abs, "consistency");
            }
        }
    }

    #[test]
    fn prior_closed_forms() {
        let prior = vec![[0.0, 0.0, -1.0]; 4];
        let valid = [true; 4];
        let alpha = [1.0; 4];
        // Parallel (any positive scale): 0, stationary.
        let r = vec![[0.0, 0.0, -0.3]; 4];
        let mut g = vec![[0.0; 3]; 4];
        let l = normal_prior(&r, &alpha, &prior, &valid, &mut g);
        assert!(l.abs() < 1e-6, "{l}");
        assert!(g.iter().flatten().all(|v| v.abs() < 1e-5), "{g:?}");
        // Anti-parallel: 2. Perpendicular: 1.
        let r = vec![[0.0, 0.0, 2.0]; 4];
        assert!((normal_prior(&r, &alpha, &prior, &valid, &mut g) - 2.0).abs() < 1e-6);
        let r = vec![[1.0, 0.0, 0.0]; 4];
        assert!((normal_prior(&r, &alpha, &prior, &valid, &mut g) - 1.0).abs() < 1e-6);
        // Zero rendered normals count in the mean but add nothing; invalid
        // pixels are left out entirely.
        let r = vec![[1.0, 0.0, 0.0], [0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 5.0]];
        let valid = [true, true, false, false];
        let mut g = vec![[0.0; 3]; 4];
        let l = normal_prior(&r, &alpha, &prior, &valid, &mut g);
        assert!((l - 0.5).abs() < 1e-6, "{l}");
        assert_eq!(g[1], [0.0; 3]);
        assert_eq!(g[2], [0.0; 3]);
        assert_eq!(g[3], [0.0; 3]);
        // No valid pixel: 0 and nothing added.
        let mut g = vec![[7.0; 3]; 4];
        assert_eq!(normal_prior(&r, &alpha, &prior, &[false; 4], &mut g), 0.0);
        assert!(g.iter().flatten().all(|&v| v == 7.0));
    }

    #[test]
    fn prior_matches_central_differences() {
        let n = 60;
        let mut rng = TestRng::new(12);
        // Unnormalised rendered normals (lengths ~0.2–1.7) and unit-ish priors,
        // a few invalid pixels and one zero prior (cos = 0, gradient 0).
        let r = random_vectors(&mut rng, n, -1.0, 1.0);
        let mut prior = random_vectors(&mut rng, n, -1.0, 1.0);
        prior[3] = [0.0; 3];
        let valid: Vec<bool> = (0..n).map(|i| !i.is_multiple_of(7)).collect();
        let alpha = vec![0.7; n];
        let mut g = vec![[0.1; 3]; n];
        normal_prior(&r, &alpha, &prior, &valid, &mut g);
        let value =
            |r: &[[Real; 3]]| normal_prior(r, &alpha, &prior, &valid, &mut vec![[0.0; 3]; n]);
        let (h, rel, abs) = tolerances();
        for i in 0..n {
            let len = dot(r[i], r[i]).sqrt();
            if len < 10.0 * h {
                continue;
            }
            for c in 0..3 {
                let mut p = r.clone();
                p[i][c] += h;
                let mut m = r.clone();
                m[i][c] -= h;
                let fd = (value(&p) - value(&m)) / (2.0 * h);
                // The cosine's curvature scales as 1/|a|²: scale the
                // truncation tolerance with it.
                let rel_i = rel / (len * len).min(1.0);
                assert_close(fd, g[i][c] - 0.1, rel_i, abs, "prior");
            }
        }
        assert_eq!(g[0], [0.1; 3]); // invalid
        assert_eq!(g[3], [0.1; 3]); // zero prior
    }

    #[test]
    fn prior_accepts_the_depth_normal_field() {
        // The depth normal of a fronto-parallel plane (zero at the border)
        // against the matching prior: loss 0 inside, border pixels count.
        let (w, h) = (6, 5);
        let k = crate::Pinhole {
            fx: 5.0,
            fy: 5.0,
            cx: 2.5,
            cy: 2.0,
        };
        let mut nd = vec![[0.0; 3]; w * h];
        crate::loss::depth_to_normal(&vec![1.0; w * h], w, h, &k, &mut nd);
        let prior = vec![[0.0, 0.0, -1.0]; w * h];
        let mut g = vec![[0.0; 3]; w * h];
        let l = normal_prior(&nd, &vec![1.0; w * h], &prior, &vec![true; w * h], &mut g);
        assert!(l.abs() < 1e-5, "{l}");
        let flipped: Vec<[Real; 3]> = prior.iter().map(|p| p.map(|c| -c)).collect();
        let l = normal_prior(&nd, &vec![1.0; w * h], &flipped, &vec![true; w * h], &mut g);
        let interior = ((w - 2) * (h - 2)) as Real;
        assert!((l - 2.0 * interior / (w * h) as Real).abs() < 1e-5, "{l}");
    }

    #[test]
    fn mask_closed_forms() {
        let mut g = vec![0.0; 2];
        let l = mask_loss(&[0.5, 0.5], &[true, false], &mut g);
        assert!((l - std::f64::consts::LN_2 as Real).abs() < 1e-6);
        assert!((g[0] + 1.0).abs() < 1e-6 && (g[1] - 1.0).abs() < 1e-6);
        // Clamped: finite value, no gradient.
        let mut g = vec![3.0; 2];
        let l = mask_loss(&[0.0, 1.0], &[true, false], &mut g);
        assert!((l + ALPHA_CLAMP.ln()).abs() < 1e-3 * ALPHA_CLAMP.ln().abs());
        assert_eq!(g, [3.0, 3.0]);
        let l = mask_loss(&[1.0, 0.0], &[true, false], &mut g);
        assert!(l.abs() < 1e-5, "{l}");
        assert_eq!(g, [3.0, 3.0]);
    }

    #[test]
    fn mask_matches_central_differences() {
        let n = 40;
        let mut rng = TestRng::new(13);
        let alpha: Vec<Real> = (0..n).map(|_| rng.uniform(0.05, 0.95)).collect();
        let mask: Vec<bool> = (0..n).map(|_| rng.below(2) == 1).collect();
        let mut g = vec![0.0; n];
        mask_loss(&alpha, &mask, &mut g);
        let (h, rel, abs) = tolerances();
        for i in 0..n {
            let mut p = alpha.clone();
            p[i] += h;
            let mut m = alpha.clone();
            m[i] -= h;
            let fd = (mask_loss(&p, &mask, &mut vec![0.0; n])
                - mask_loss(&m, &mask, &mut vec![0.0; n]))
                / (2.0 * h);
            // Truncation h²/(3a²) relative, up to ~1.5e-2 at a = 0.05 in f32.
            let a_min = alpha[i].min(1.0 - alpha[i]);
            let rel_i = rel.max(h * h / (a_min * a_min));
            assert_close(fd, g[i], rel_i, abs, "mask");
        }
    }

    #[test]
    fn sums_do_not_depend_on_the_thread_count() {
        let n = 3 * BLOCK + 17;
        let mut rng = TestRng::new(14);
        let r = random_vectors(&mut rng, n, -1.0, 1.0);
        let d = random_vectors(&mut rng, n, -1.0, 1.0);
        let alpha: Vec<Real> = (0..n).map(|_| rng.uniform(0.0, 1.0)).collect();
        let valid: Vec<bool> = (0..n).map(|i| !i.is_multiple_of(3)).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut gr = vec![[0.0; 3]; n];
                let mut gd = vec![[0.0; 3]; n];
                let mut ga = vec![0.0; n];
                let a = normal_consistency(&r, &alpha, &d, &mut gr, &mut gd);
                let b = normal_prior(&r, &alpha, &d, &valid, &mut gr);
                let c = mask_loss(&alpha, &valid, &mut ga);
                ([a, b, c], gr, gd, ga)
            })
        };
        assert_eq!(run(1), run(4));
    }
}
