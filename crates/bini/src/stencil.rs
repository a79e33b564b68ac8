//! The normal-equation matrix `A'WA (+ lambda1 M)` as a symmetric 5-point
//! stencil on the unknowns: three values per pixel (diagonal, coupling to the
//! right neighbour, coupling to the down neighbour); the left and up couplings
//! are read from the neighbour. Refilled per IRLS step; the pattern never
//! changes.

use rayon::prelude::*;

use crate::problem::{Problem, Segment, NONE, PASS_CHUNK};

/// Pixels per work chunk of the parallel passes. The chunk partition is fixed
/// by the problem alone, so results do not depend on the thread count.
const CHUNK_PIXELS: usize = 8192;

/// Stencil values of the current system (guarded layout, length n + 2).
pub(crate) struct Stencil {
    pub diag: Vec<f64>,
    pub right: Vec<f64>,
    pub down: Vec<f64>,
}

/// A contiguous range of segments and the unknowns they cover.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk {
    pub segments: (usize, usize),
    pub pixels: (usize, usize),
}

impl Stencil {
    pub fn zeros(n: usize) -> Self {
        Self {
            diag: vec![0.0; n + 2],
            right: vec![0.0; n + 2],
            down: vec![0.0; n + 2],
        }
    }

    /// Fills `A'WA + lambda1 * prior_mask` and `rhs = A'Wb + lambda1 * prior`.
    /// `prior` holds the prior value per unknown (NaN: none) and lambda1.
    ///
    /// Each pixel gathers the eight equations that involve it (its own four
    /// and the one of each neighbour that points at it) in the order a
    /// raster-order scatter would add them, so the sums are bit-identical to
    /// the straightforward assembly, in parallel over fixed chunks.
    pub fn assemble(
        &mut self,
        p: &Problem,
        w_u: &[f64],
        w_v: &[f64],
        prior: Option<(&[f64], f64)>,
        rhs: &mut [f64],
    ) {
        let n = p.n;
        let cs = PASS_CHUNK;
        self.diag[1..=n]
            .par_chunks_mut(cs)
            .zip(self.right[1..=n].par_chunks_mut(cs))
            .zip(self.down[1..=n].par_chunks_mut(cs))
            .zip(rhs[1..=n].par_chunks_mut(cs))
            .enumerate()
            .for_each(|(c, (((dg, rt), dn), bb))| {
                let base = 1 + c * cs;
                for j in 0..dg.len() {
                    let i = base + j;
                    let (mut d, mut b) = (0.0, 0.0);
                    let (u, dw, l, r) = (p.up[i], p.down[i], p.left[i], p.right[i]);
                    // Rows of earlier pixels pointing here: up's "down", left's "right".
                    if u != NONE {
                        let u = u as usize;
                        let (w, s) = (1.0 - w_u[u], p.nz_v[u]);
                        d += w * s * s;
                        b -= w * s * p.b_v[u];
                    }
                    if l != NONE {
                        let l = l as usize;
                        let (w, s) = (w_v[l], p.nz_h[l]);
                        d += w * s * s;
                        b += w * s * p.b_h[l];
                    }
                    // Own rows: up, down, right, left.
                    let (sv, sh) = (p.nz_v[i], p.nz_h[i]);
                    let (bv, bh) = (p.b_v[i], p.b_h[i]);
                    let mut right = 0.0;
                    let mut down = 0.0;
                    if u != NONE {
                        let w = w_u[i];
                        d += w * sv * sv;
                        b -= w * sv * bv;
                    }
                    if dw != NONE {
                        let w = 1.0 - w_u[i];
                        let c = w * sv * sv;
                        d += c;
                        down -= c;
                        b += w * sv * bv;
                    }
                    if r != NONE {
                        let w = w_v[i];
                        let c = w * sh * sh;
                        d += c;
                        right -= c;
                        b -= w * sh * bh;
                    }
                    if l != NONE {
                        let w = 1.0 - w_v[i];
                        d += w * sh * sh;
                        b += w * sh * bh;
                    }
                    // Rows of later pixels pointing here: right's "left", down's "up".
                    if r != NONE {
                        let r = r as usize;
                        let (w, s) = (1.0 - w_v[r], p.nz_h[r]);
                        let c = w * s * s;
                        d += c;
                        right -= c;
                        b -= w * s * p.b_h[r];
                    }
                    if dw != NONE {
                        let dw = dw as usize;
                        let (w, s) = (w_u[dw], p.nz_v[dw]);
                        let c = w * s * s;
                        d += c;
                        down -= c;
                        b += w * s * p.b_v[dw];
                    }
                    if let Some((values, lambda)) = prior {
                        if values[i].is_finite() {
                            d += lambda;
                            b += lambda * values[i];
                        }
                    }
                    dg[j] = d;
                    rt[j] = right;
                    dn[j] = down;
                    bb[j] = b;
                }
            });
    }

    /// `y = A x` over the unknowns of `segs`, written to `y[first..]` where
    /// `first` is the first unknown of `segs`; returns `sum x_i y_i`.
    #[inline]
    pub fn apply_dot(&self, segs: &[Segment], x: &[f64], y: &mut [f64], first: usize) -> f64 {
        let mut dot = 0.0;
        for s in segs {
            let (a, b) = (s.start as usize, s.end as usize);
            let yo = &mut y[a - first..b - first];
            dot += match (s.up_offset, s.down_offset) {
                (0, 0) => self.run::<false, false>(a, b, 0, 0, x, yo),
                (ou, 0) => self.run::<true, false>(a, b, ou as usize, 0, x, yo),
                (0, od) => self.run::<false, true>(a, b, 0, od as usize, x, yo),
                (ou, od) => self.run::<true, true>(a, b, ou as usize, od as usize, x, yo),
            };
        }
        dot
    }

    #[inline(always)]
    fn run<const UP: bool, const DOWN: bool>(
        &self,
        a: usize,
        b: usize,
        ou: usize,
        od: usize,
        x: &[f64],
        y: &mut [f64],
    ) -> f64 {
        let len = b - a;
        let diag = &self.diag[a..b];
        let right = &self.right[a..b];
        let left = &self.right[a - 1..b - 1];
        let xc = &x[a..b];
        let xr = &x[a + 1..b + 1];
        let xl = &x[a - 1..b - 1];
        let (down, xd) = if DOWN {
            (&self.down[a..b], &x[a + od..b + od])
        } else {
            (&self.down[a..b], &x[a..b])
        };
        let (up, xu) = if UP {
            (&self.down[a - ou..b - ou], &x[a - ou..b - ou])
        } else {
            (&self.down[a..b], &x[a..b])
        };
        let y = &mut y[..len];
        // Four independent accumulators break the floating-point add chain
        // (the order is fixed, so results stay deterministic).
        let mut acc = [0.0f64; 4];
        let mut j = 0;
        while j + 4 <= len {
            for l in 0..4 {
                let t = j + l;
                let mut v = diag[t] * xc[t] + right[t] * xr[t] + left[t] * xl[t];
                if DOWN {
                    v += down[t] * xd[t];
                }
                if UP {
                    v += up[t] * xu[t];
                }
                y[t] = v;
                acc[l] += xc[t] * v;
            }
            j += 4;
        }
        for t in j..len {
            let mut v = diag[t] * xc[t] + right[t] * xr[t] + left[t] * xl[t];
            if DOWN {
                v += down[t] * xd[t];
            }
            if UP {
                v += up[t] * xu[t];
            }
            y[t] = v;
            acc[0] += xc[t] * v;
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }
}

/// Splits the segments into chunks of about [`CHUNK_PIXELS`] unknowns.
pub(crate) fn make_chunks(segments: &[Segment]) -> Vec<Chunk> {
    let mut chunks = Vec::new();
    let mut s0 = 0;
    let mut count = 0;
    for (k, s) in segments.iter().enumerate() {
        count += (s.end - s.start) as usize;
        if count >= CHUNK_PIXELS || k + 1 == segments.len() {
            chunks.push(Chunk {
                segments: (s0, k + 1),
                pixels: (segments[s0].start as usize, s.end as usize),
            });
            s0 = k + 1;
            count = 0;
        }
    }
    chunks
}
