//! Jacobi-preconditioned conjugate gradients on the stencil, matrix-free, in
//! three fused passes per iteration:
//! 1. `q = A p` together with `p'q`;
//! 2. `x += alpha p`, `r -= alpha q` together with `r'r` and `r' D^-1 r`;
//! 3. `p = D^-1 r + beta p`.
//!
//! Each pass runs over a fixed partition of the unknowns into chunks (in
//! parallel when asked); partial sums are added in chunk order, so the result
//! is the same for any number of threads.

use rayon::prelude::*;

use crate::problem::Problem;
use crate::stencil::{Chunk, Stencil};

/// Outcome of one inner solve.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct CgInfo {
    pub iterations: usize,
    pub converged: bool,
}

/// Buffers reused across solves (guarded layout).
pub(crate) struct CgWork {
    r: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

impl CgWork {
    pub fn new(n: usize) -> Self {
        Self {
            r: vec![0.0; n + 2],
            p: vec![0.0; n + 2],
            q: vec![0.0; n + 2],
        }
    }
}

/// The reference preconditioner: `1 / max(diag, 1e-5)` (guard entries 0).
pub(crate) fn jacobi_inverse(diag: &[f64], out: &mut [f64]) {
    let n = diag.len() - 2;
    out[0] = 0.0;
    out[n + 1] = 0.0;
    for i in 1..=n {
        out[i] = 1.0 / diag[i].max(1e-5);
    }
}

/// Splits a guarded vector into the mutable per-chunk slices.
fn split<'a>(mut v: &'a mut [f64], chunks: &[Chunk]) -> Vec<&'a mut [f64]> {
    let mut out = Vec::with_capacity(chunks.len());
    let mut at = 0;
    for c in chunks {
        let (_, rest) = v.split_at_mut(c.pixels.0 - at);
        let (mine, rest) = rest.split_at_mut(c.pixels.1 - c.pixels.0);
        out.push(mine);
        v = rest;
        at = c.pixels.1;
    }
    out
}

fn run<T: Send, R: Send>(
    chunks: &[Chunk],
    items: Vec<T>,
    parallel: bool,
    f: impl Fn(&Chunk, T) -> R + Sync + Send,
) -> Vec<R> {
    if parallel {
        chunks
            .par_iter()
            .zip(items.into_par_iter())
            .map(|(c, t)| f(c, t))
            .collect()
    } else {
        chunks.iter().zip(items).map(|(c, t)| f(c, t)).collect()
    }
}

/// Solves `A x = rhs` from the warm start in `x`, stopping when
/// `||rhs - A x||_2 <= tol * ||rhs||_2` or after `max_iter` iterations.
pub(crate) fn solve(
    problem: &Problem,
    chunks: &[Chunk],
    a: &Stencil,
    inv_diag: &[f64],
    rhs: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    parallel: bool,
    work: &mut CgWork,
) -> CgInfo {
    let segs = &problem.segments;
    let CgWork { r, p, q } = work;
    let rhs_norm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
    if rhs_norm == 0.0 {
        x.fill(0.0);
        return CgInfo {
            iterations: 0,
            converged: true,
        };
    }
    let threshold = tol * rhs_norm;

    // r = rhs - A x; p = D^-1 r.
    {
        let xs: &[f64] = x;
        run(chunks, split(q, chunks), parallel, |c, qs| {
            a.apply_dot(&segs[c.segments.0..c.segments.1], xs, qs, c.pixels.0)
        });
    }
    let sums = {
        let (qs, ps) = (&*q, split(p, chunks));
        let items: Vec<_> = split(r, chunks).into_iter().zip(ps).collect();
        run(chunks, items, parallel, |c, (rs, ps)| {
            let mut rr = 0.0;
            let mut rz = 0.0;
            let base = c.pixels.0;
            for j in 0..rs.len() {
                let i = base + j;
                let v = rhs[i] - qs[i];
                rs[j] = v;
                let z = inv_diag[i] * v;
                ps[j] = z;
                rr += v * v;
                rz += v * z;
            }
            (rr, rz)
        })
    };
    let (mut rr, mut rz) = sum_pairs(&sums);
    if rr.sqrt() <= threshold {
        return CgInfo {
            iterations: 0,
            converged: true,
        };
    }

    for it in 1..=max_iter {
        // Pass 1: q = A p, p'q.
        let pq: f64 = {
            let ps: &[f64] = p;
            run(chunks, split(q, chunks), parallel, |c, qs| {
                a.apply_dot(&segs[c.segments.0..c.segments.1], ps, qs, c.pixels.0)
            })
            .iter()
            .sum()
        };
        let alpha = rz / pq;
        // Pass 2: x += alpha p, r -= alpha q, r'r, r'D^-1 r.
        let sums = {
            let (ps, qs) = (&*p, &*q);
            let items: Vec<_> = split(x, chunks)
                .into_iter()
                .zip(split(r, chunks))
                .collect();
            run(chunks, items, parallel, |c, (xs, rs)| {
                let base = c.pixels.0;
                let (mut rr, mut rz) = (0.0, 0.0);
                let pc = &ps[base..base + xs.len()];
                let qc = &qs[base..base + xs.len()];
                let dc = &inv_diag[base..base + xs.len()];
                for j in 0..xs.len() {
                    xs[j] += alpha * pc[j];
                    let v = rs[j] - alpha * qc[j];
                    rs[j] = v;
                    rr += v * v;
                    rz += v * dc[j] * v;
                }
                (rr, rz)
            })
        };
        let (rr_new, rz_new) = sum_pairs(&sums);
        rr = rr_new;
        if rr.sqrt() <= threshold {
            return CgInfo {
                iterations: it,
                converged: true,
            };
        }
        let beta = rz_new / rz;
        rz = rz_new;
        // Pass 3: p = D^-1 r + beta p.
        {
            let rs: &[f64] = r;
            run(chunks, split(p, chunks), parallel, |c, ps| {
                let base = c.pixels.0;
                let rc = &rs[base..base + ps.len()];
                let dc = &inv_diag[base..base + ps.len()];
                for j in 0..ps.len() {
                    ps[j] = dc[j] * rc[j] + beta * ps[j];
                }
            });
        }
    }
    let _ = rr;
    CgInfo {
        iterations: max_iter,
        converged: false,
    }
}

fn sum_pairs(v: &[(f64, f64)]) -> (f64, f64) {
    v.iter().fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d))
}
