//! Losses on rendered images, each with its gradient.
//!
//! Every loss takes images as row-major slices (`width * height` pixels, pixel
//! `(x, y)` at index `y * width + x`) and returns its value; gradients are
//! written into caller-owned buffers. The photometric loss *overwrites* its
//! gradient buffer (it is the first term of the total loss); every other loss
//! *adds* to its buffers, so the terms of the total loss can share them.
//!
//! * [`photometric`]: `(1 − λ)·L1 + λ·(1 − SSIM)` on RGB in `[0, 1]`
//!   ([`photometric_loss`], or [`photometric_loss_with`] and a kept
//!   [`PhotometricScratch`] in a loop), and [`psnr`].
//! * [`depth_normal`]: the normal of the surface seen in a depth map, from
//!   central differences of the unprojected points, and its backward pass.
//! * [`normal_terms`]: the normal-consistency loss, a cosine prior on any
//!   normal field, and the binary cross-entropy mask loss.
//!
//! Sources: the 2DGS paper (Huang et al., SIGGRAPH 2024) Sec. 4, and the facts
//! collected in `../shared/reference/2dgs.md` §1.5 (photometric and normal
//! consistency) and §3.2 (normal prior).
//!
//! All reductions are summed per row (or per fixed block of pixels) and the
//! partial sums are added in order, so the results do not depend on the number
//! of rayon threads.

pub mod depth_normal;
pub mod normal_terms;
pub mod photometric;

pub use depth_normal::{depth_to_normal, depth_to_normal_backward};
pub use normal_terms::{mask_loss, normal_consistency, normal_prior};
pub use photometric::{
    photometric_loss, photometric_loss_with, psnr, PhotometricScratch, PhotometricValue,
};

/// `v` widened to `f64` for accumulating sums (the identity with the `f64`
/// feature).
#[inline]
#[allow(clippy::useless_conversion)]
pub(crate) fn wide(v: crate::Real) -> f64 {
    f64::from(v)
}

/// A small deterministic generator for the tests of this module (the
/// SplitMix64 steps; this crate does not depend on `relief-geom`).
#[cfg(test)]
pub(crate) mod test_rng {
    use crate::Real;

    /// SplitMix64 state.
    pub(crate) struct TestRng(u64);

    impl TestRng {
        /// A generator seeded with `seed`.
        pub(crate) fn new(seed: u64) -> Self {
            Self(seed)
        }

        /// The next 64 random bits.
        pub(crate) fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in `[lo, hi)`.
        pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> Real {
            let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            (lo + (hi - lo) * u) as Real
        }

        /// Uniform in `0..n`.
        pub(crate) fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n as u64) as usize
        }
    }
}
