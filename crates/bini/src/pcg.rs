//! Jacobi-preconditioned conjugate gradients, in three fused passes per
//! iteration, for any [`Operator`] cut into chunks (the BiNI stencil,
//! matrix-free, and the continuous-components graph systems in compressed
//! rows):
//! 1. `q = A p` together with `p'q`;
//! 2. `x += alpha p`, `r -= alpha q` together with `r'r` and `r' D^-1 r`;
//! 3. `p = D^-1 r + beta p`.
//!
//! The unknowns are cut into fixed chunks (by the problem alone); each pass
//! writes only its own chunk and the partial sums are added in chunk order,
//! so the result is bit-identical for any number of threads. With several
//! threads, each owns a contiguous range of chunks for the whole solve and
//! the threads meet at a barrier after every pass: three barriers per CG
//! iteration and no task scheduling inside the loop.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use crate::problem::Problem;
use crate::stencil::{Chunk, Stencil};

/// A symmetric matrix whose unknowns are cut into fixed chunks of
/// consecutive indices (every index a solve touches lies in one chunk).
pub(crate) trait Operator: Sync {
    /// Number of chunks.
    fn chunk_count(&self) -> usize;
    /// Unknowns `a..b` of chunk `c`.
    fn chunk(&self, c: usize) -> (usize, usize);
    /// `y = (A x)` over chunk `c`, `y` being that chunk's slice of the
    /// output; returns `sum x_i y_i` over the chunk.
    fn apply_dot(&self, c: usize, x: &[f64], y: &mut [f64]) -> f64;
}

/// The BiNI stencil over its chunks of row segments.
pub(crate) struct StencilOp<'a> {
    pub problem: &'a Problem,
    pub chunks: &'a [Chunk],
    pub a: &'a Stencil,
}

impl Operator for StencilOp<'_> {
    fn chunk_count(&self) -> usize {
        self.chunks.len()
    }
    fn chunk(&self, c: usize) -> (usize, usize) {
        self.chunks[c].pixels
    }
    #[inline]
    fn apply_dot(&self, c: usize, x: &[f64], y: &mut [f64]) -> f64 {
        let ch = &self.chunks[c];
        self.a.apply_dot(
            &self.problem.segments[ch.segments.0..ch.segments.1],
            x,
            y,
            ch.pixels.0,
        )
    }
}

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

/// A vector written by several threads, each only inside its own chunks
/// between two barriers, and read anywhere only after a barrier.
#[derive(Clone, Copy)]
struct Shared {
    ptr: *mut f64,
    len: usize,
}

// SAFETY: access is coordinated by the barrier discipline documented on the type.
unsafe impl Send for Shared {}
// SAFETY: as above.
unsafe impl Sync for Shared {}

impl Shared {
    fn new(v: &mut [f64]) -> Self {
        Self {
            ptr: v.as_mut_ptr(),
            len: v.len(),
        }
    }

    /// # Safety
    /// No other thread writes `a..b` while the slice lives.
    #[allow(clippy::mut_from_ref)]
    unsafe fn range(&self, a: usize, b: usize) -> &mut [f64] {
        assert!(a <= b && b <= self.len);
        // SAFETY: in bounds (asserted); exclusivity is the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(a), b - a) }
    }

    /// # Safety
    /// No thread writes anywhere in the vector while the slice lives.
    unsafe fn all(&self) -> &[f64] {
        // SAFETY: the caller promises no concurrent writes.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

/// A barrier that spins briefly, then yields (so it degrades gracefully when
/// the machine is oversubscribed).
struct SpinBarrier {
    arrived: AtomicUsize,
    generation: AtomicUsize,
    threads: usize,
}

impl SpinBarrier {
    fn new(threads: usize) -> Self {
        Self {
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            threads,
        }
    }

    fn wait(&self) {
        if self.threads == 1 {
            return;
        }
        let gen = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
        } else {
            let mut spins = 0u32;
            while self.generation.load(Ordering::Acquire) == gen {
                if spins < 2_000 {
                    std::hint::spin_loop();
                    spins += 1;
                } else {
                    std::thread::yield_now();
                }
            }
        }
    }
}

/// Per-chunk partial sums (two per chunk), stored as f64 bits.
struct Partials(Vec<[AtomicU64; 2]>);

impl Partials {
    fn new(n: usize) -> Self {
        Self(
            (0..n)
                .map(|_| [AtomicU64::new(0), AtomicU64::new(0)])
                .collect(),
        )
    }
    fn set(&self, c: usize, a: f64, b: f64) {
        self.0[c][0].store(a.to_bits(), Ordering::Relaxed);
        self.0[c][1].store(b.to_bits(), Ordering::Relaxed);
    }
    /// Sums in chunk order (the same on every thread).
    fn sum(&self) -> (f64, f64) {
        self.0.iter().fold((0.0, 0.0), |(a, b), p| {
            (
                a + f64::from_bits(p[0].load(Ordering::Relaxed)),
                b + f64::from_bits(p[1].load(Ordering::Relaxed)),
            )
        })
    }
}

/// Everything a worker needs.
struct Ctx<'a, O> {
    op: &'a O,
    inv_diag: &'a [f64],
    rhs: &'a [f64],
    x: Shared,
    r: Shared,
    p: Shared,
    q: Shared,
    partials: Partials,
    barrier: SpinBarrier,
    threshold: f64,
    max_iter: usize,
}

/// Solves `A x = rhs` from the warm start in `x` with the preconditioner
/// `diag(inv_diag)`, stopping when `||rhs - A x||_2 <= tol * ||rhs||_2` or
/// after `max_iter` iterations (or when `p'Ap` stops being positive, which
/// only a singular inconsistent system gives). The vectors may be longer
/// than the chunks cover; entries outside every chunk are left alone.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve<O: Operator>(
    op: &O,
    inv_diag: &[f64],
    rhs: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    threads: usize,
    work: &mut CgWork,
) -> CgInfo {
    let n_chunks = op.chunk_count();
    let rhs_norm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
    if rhs_norm == 0.0 {
        x.fill(0.0);
        return CgInfo {
            iterations: 0,
            converged: true,
        };
    }
    let threads = threads.clamp(1, n_chunks.max(1));
    let ctx = Ctx {
        op,
        inv_diag,
        rhs,
        x: Shared::new(x),
        r: Shared::new(&mut work.r),
        p: Shared::new(&mut work.p),
        q: Shared::new(&mut work.q),
        partials: Partials::new(n_chunks),
        barrier: SpinBarrier::new(threads),
        threshold: tol * rhs_norm,
        max_iter,
    };
    // Contiguous chunk ranges of about equal pixel counts.
    let first = if n_chunks > 0 { op.chunk(0).0 } else { 0 };
    let total = if n_chunks > 0 {
        op.chunk(n_chunks - 1).1 - first
    } else {
        0
    };
    let mut ranges = Vec::with_capacity(threads);
    let mut c0 = 0;
    for t in 0..threads {
        let goal = first + total * (t + 1) / threads;
        let mut c1 = c0;
        while c1 < n_chunks && (t + 1 == threads || op.chunk(c1).1 <= goal || c1 == c0) {
            c1 += 1;
        }
        ranges.push((c0, c1));
        c0 = c1;
    }
    if threads == 1 {
        return worker(&ctx, ranges[0]);
    }
    std::thread::scope(|s| {
        for &range in &ranges[1..] {
            let ctx = &ctx;
            s.spawn(move || worker(ctx, range));
        }
        worker(&ctx, ranges[0])
    })
}

/// The CG loop as run by one thread on chunks `mine.0..mine.1`. Every thread
/// computes the same scalars from the same partial sums, so they agree on
/// when to stop.
fn worker<O: Operator>(ctx: &Ctx<O>, mine: (usize, usize)) -> CgInfo {
    let op = ctx.op;
    let chunks = mine.0..mine.1;
    let (rhs, inv_diag) = (ctx.rhs, ctx.inv_diag);

    // r = rhs - A x; p = D^-1 r.
    for c in chunks.clone() {
        let (a, b) = op.chunk(c);
        // SAFETY: x is only read during this pass; q, r, p are written in own chunks only.
        let (xs, qs, rs, ps) = unsafe {
            (
                ctx.x.all(),
                ctx.q.range(a, b),
                ctx.r.range(a, b),
                ctx.p.range(a, b),
            )
        };
        op.apply_dot(c, xs, qs);
        let (mut rr, mut rz) = (0.0, 0.0);
        for j in 0..qs.len() {
            let v = rhs[a + j] - qs[j];
            rs[j] = v;
            let z = inv_diag[a + j] * v;
            ps[j] = z;
            rr += v * v;
            rz += v * z;
        }
        ctx.partials.set(c, rr, rz);
    }
    ctx.barrier.wait();
    let (rr, mut rz) = ctx.partials.sum();
    if rr.sqrt() <= ctx.threshold {
        return CgInfo {
            iterations: 0,
            converged: true,
        };
    }
    ctx.barrier.wait();

    for it in 1..=ctx.max_iter {
        // Pass 1: q = A p, p'q.
        for c in chunks.clone() {
            let (a, b) = op.chunk(c);
            // SAFETY: p is read-only in this pass; q written in own chunk only.
            let (ps, qs) = unsafe { (ctx.p.all(), ctx.q.range(a, b)) };
            let pq = op.apply_dot(c, ps, qs);
            ctx.partials.set(c, pq, 0.0);
        }
        ctx.barrier.wait();
        let pq = ctx.partials.sum().0;
        if !(pq > 0.0 && pq.is_finite()) {
            return CgInfo {
                iterations: it,
                converged: false,
            };
        }
        let alpha = rz / pq;
        ctx.barrier.wait();
        // Pass 2: x += alpha p, r -= alpha q, r'r, r'D^-1 r.
        for c in chunks.clone() {
            let (a, b) = op.chunk(c);
            // SAFETY: every vector touched here is accessed in own chunk only.
            let (xs, rs, ps, qs) = unsafe {
                (
                    ctx.x.range(a, b),
                    ctx.r.range(a, b),
                    ctx.p.range(a, b),
                    ctx.q.range(a, b),
                )
            };
            let dc = &inv_diag[a..b];
            let (mut rr, mut rz) = ([0.0f64; 4], [0.0f64; 4]);
            let len = xs.len();
            let mut j = 0;
            while j + 4 <= len {
                for l in 0..4 {
                    let t = j + l;
                    xs[t] += alpha * ps[t];
                    let v = rs[t] - alpha * qs[t];
                    rs[t] = v;
                    rr[l] += v * v;
                    rz[l] += v * dc[t] * v;
                }
                j += 4;
            }
            for t in j..len {
                xs[t] += alpha * ps[t];
                let v = rs[t] - alpha * qs[t];
                rs[t] = v;
                rr[0] += v * v;
                rz[0] += v * dc[t] * v;
            }
            ctx.partials.set(c, sum4(rr), sum4(rz));
        }
        ctx.barrier.wait();
        let (rr, rz_new) = ctx.partials.sum();
        if rr.sqrt() <= ctx.threshold {
            return CgInfo {
                iterations: it,
                converged: true,
            };
        }
        let beta = rz_new / rz;
        rz = rz_new;
        // Pass 3: p = D^-1 r + beta p (own chunks); partials are free again
        // only after everyone has read them, which the barrier below ensures
        // before the next pass 1 writes them.
        for c in chunks.clone() {
            let (a, b) = op.chunk(c);
            // SAFETY: own chunk only.
            let (rs, ps) = unsafe { (ctx.r.range(a, b), ctx.p.range(a, b)) };
            let dc = &inv_diag[a..b];
            for j in 0..ps.len() {
                ps[j] = dc[j] * rs[j] + beta * ps[j];
            }
        }
        ctx.barrier.wait();
    }
    CgInfo {
        iterations: ctx.max_iter,
        converged: false,
    }
}

/// `(a0 + a1) + (a2 + a3)`: the fixed combination of four accumulators.
#[inline(always)]
fn sum4(a: [f64; 4]) -> f64 {
    (a[0] + a[1]) + (a[2] + a[3])
}
