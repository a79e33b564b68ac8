//! The project's deterministic pseudo-random numbers: SplitMix64 (Steele, Lea
//! and Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014;
//! the constants of Java's `SplittableRandom` and of Vigna's reference
//! `splitmix64.c`), with uniform doubles and Box-Muller Gaussians.
//!
//! Everything that draws random numbers in relief (synthetic noise and
//! lights, mesh sampling, test data) uses this generator, so results are
//! reproducible across platforms and thread counts: streams are keyed by
//! hashing (seed, a, b) with [`stream_key`], or read at random positions
//! with [`SplitMix64::at`], never shared between threads.

/// SplitMix64's output function: a bijective 64-bit mixer (also a good hash
/// finaliser for integer keys).
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A seed for the stream of `(seed, a, b)`, e.g. (seed, light, pixel): one
/// independent stream per key, whatever order threads draw them in.
#[inline]
pub fn stream_key(seed: u64, a: u64, b: u64) -> u64 {
    mix64(mix64(mix64(seed) ^ a) ^ b.wrapping_mul(SplitMix64::GAMMA))
}

/// The SplitMix64 generator: the state advances by [`SplitMix64::GAMMA`] per
/// value, and each value is [`mix64`] of the state.
///
/// ```
/// use relief_geom::SplitMix64;
/// let mut r = SplitMix64::new(1234567);
/// // The reference implementation's first outputs.
/// assert_eq!(r.next_u64(), 6457827717110365317);
/// assert_eq!(r.next_u64(), 3203168211198807973);
/// // Random access: value 1 of the same stream.
/// assert_eq!(SplitMix64::at(1234567, 1).next_u64(), 3203168211198807973);
/// ```
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// SplitMix64's increment, the odd integer nearest `2^64 / φ`.
    pub const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

    /// A generator starting from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The generator seeded with `seed` after `k` values, in O(1): its next
    /// value is value `k` (from 0) of that stream, so values drawn in
    /// parallel match a sequential draw.
    pub fn at(seed: u64, k: u64) -> Self {
        Self {
            state: seed.wrapping_add(k.wrapping_mul(Self::GAMMA)),
        }
    }

    /// The generator's state: `SplitMix64::new(r.state())` continues `r`'s
    /// stream exactly (for checkpoints).
    pub fn state(&self) -> u64 {
        self.state
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(Self::GAMMA);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`: the top 53 bits of the next value.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Two independent standard normal values (Box-Muller, from two uniform
    /// values).
    #[inline]
    pub fn normal_pair(&mut self) -> (f64, f64) {
        // 1 - u is in (0, 1]: the logarithm is finite.
        let r = (-2.0 * (1.0 - self.next_f64()).ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * self.next_f64()).sin_cos();
        (r * c, r * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values() {
        // SplitMix64 from seed 1234567: the first outputs of the reference
        // implementation (https://prng.di.unimi.it/splitmix64.c).
        let mut r = SplitMix64::new(1234567);
        assert_eq!(r.next_u64(), 6457827717110365317);
        assert_eq!(r.next_u64(), 3203168211198807973);
        assert_eq!(SplitMix64::at(1234567, 0).next_u64(), 6457827717110365317);
        assert_eq!(SplitMix64::at(1234567, 1).next_u64(), 3203168211198807973);
    }

    #[test]
    fn random_access_matches_the_sequence() {
        let mut r = SplitMix64::new(u64::MAX - 3);
        for k in 0..100 {
            assert_eq!(SplitMix64::at(u64::MAX - 3, k).next_u64(), r.next_u64());
        }
    }

    #[test]
    fn gaussians_have_unit_variance() {
        let mut r = SplitMix64::new(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n / 2 {
            let (a, b) = r.normal_pair();
            s += a + b;
            s2 += a * a + b * b;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032
        // for the variance.
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.015,
            "{mean} {var}"
        );
        let u: f64 = (0..1000).map(|_| r.next_f64()).fold(0.0, f64::max);
        assert!(u < 1.0);
        assert_ne!(stream_key(1, 2, 3), stream_key(1, 3, 2));
    }
}
