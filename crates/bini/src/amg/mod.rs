//! An algebraic multigrid preconditioner for the BiNI normal equations.
//!
//! The system matrix `A'WA` is a weighted graph Laplacian on the 4-neighbour
//! pixel graph (plus a diagonal from a depth prior). Across a detected depth
//! discontinuity the bilateral weights make the couplings nearly vanish, so
//! fixed geometric 2 x 2 blocks would glue the two sides together on coarse
//! levels and ruin convergence. Instead each level aggregates unknowns along
//! *strong* couplings only (a coupling is strong when it is at least
//! [`STRENGTH`] times the node's largest one), greedily, as in smoothed
//! aggregation AMG; the Galerkin operator `P' A P` of the piecewise-constant
//! prolongation is formed per IRLS step (aggregates follow the weights).
//!
//! The fine level keeps the matrix-free stencil and is smoothed by red-black
//! Gauss-Seidel (red then black before the coarse correction, black then red
//! after); coarse levels are CSR matrices smoothed by forward/backward
//! Gauss-Seidel; the coarsest is solved by a dense semi-definite Cholesky. The
//! W-cycle is therefore symmetric and serves as a CG preconditioner.

mod halves;

use halves::Halves;

use crate::csr::{aggregate_members, Csr};
use crate::par::{self, Raw};
use crate::problem::{Problem, Segment, NONE};
use crate::stencil::{self, Chunk, Stencil};

/// Relative strength below which a coupling is ignored by aggregation.
const STRENGTH: f64 = 0.25;
/// Stop coarsening at this many unknowns (solved densely).
const COARSEST_MAX: usize = 150;
/// Over-correction of the piecewise-constant coarse correction (a standard
/// remedy for plain aggregation, whose coarse spaces are too smooth); chosen by
/// measurement on the BiNI examples (1.0 to 1.9 tried).
pub(crate) const COARSE_SCALE: f64 = 1.6;
const UNSET: u32 = u32::MAX;
/// Relative floor on the diagonals the smoothers and the coarsest solve
/// divide by. The bilateral weights can all but cut a pixel or a region off
/// the rest (couplings of 1e-30 and less); dividing by such a diagonal would
/// put huge, nearly-null-space components into the preconditioned residual,
/// and rounding in `p'Ap` then breaks CG. The preconditioner need not be exact,
/// only SPD and bounded.
const DIAG_FLOOR: f64 = 1e-10;
/// Coarse levels (from the first) that get two cycles (a W-cycle); deeper
/// ones get one. Every level, i.e. a full W-cycle, measured best on
/// Fig5_plant (first 25 IRLS steps: V-cycle 1486 CG iterations in 31 s, W on
/// the first three levels 587 in 12.5 s, full W 441 in 8.8 s; whole run 91 s
/// with W on three levels, 51 s with full W).
const W_LEVELS: usize = usize::MAX;

/// A coarse level: its matrix (inverse diagonal floored by [`DIAG_FLOOR`]),
/// each row holding its lower entries (column < row) first, then its upper
/// ones: `ptr[i]..mid[i]` and `mid[i]..ptr[i + 1]`; and the cycle's vectors.
struct Level {
    a: Csr,
    mid: Vec<u32>,
    /// Aggregate (on the next level) of each unknown; empty on the coarsest.
    agg: Vec<u32>,
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    saved: Vec<f64>,
    saved_b: Vec<f64>,
    /// The two halves of the sweeps on a large level ([`halves`]).
    halves: Option<Halves>,
    /// Run the two halves side by side.
    parallel: bool,
}

pub(crate) struct Amg {
    /// Fixed chunks of the fine level's passes (see [`crate::par`]).
    chunks: Vec<Chunk>,
    /// Run the fine level's passes on rayon's pool.
    parallel: bool,
    /// Fine-level residuals of the red unknowns, before restriction.
    red_residual: Vec<f64>,
    colour: Vec<u8>,
    fine_inv_diag: Vec<f64>,
    /// Aggregate (0-based, level 1) of each fine unknown (guarded index).
    fine_agg: Vec<u32>,
    coarse: Vec<Level>,
    dense: DenseSemidefinite,
    /// Unknowns per level, for reports.
    pub sizes: Vec<usize>,
    /// Coarse-correction scale in use ([`COARSE_SCALE`], or 1 after a breakdown).
    pub scale: f64,
}

impl Amg {
    pub fn new(p: &Problem, width: usize, parallel: bool) -> Self {
        let colour = p
            .segments
            .iter()
            .map(|s| {
                let px = p.pixel[s.start as usize - 1] as usize;
                ((px % width + px / width) % 2) as u8
            })
            .collect();
        let n = p.n;
        Self {
            chunks: stencil::make_chunks(&p.segments),
            parallel,
            red_residual: vec![0.0; n + 2],
            colour,
            fine_inv_diag: vec![0.0; n + 2],
            fine_agg: vec![UNSET; n + 2],
            coarse: Vec::new(),
            dense: DenseSemidefinite::new(0),
            sizes: Vec::new(),
            scale: COARSE_SCALE,
        }
    }

    /// Rebuilds the hierarchy for the current fine stencil.
    pub fn refill(&mut self, p: &Problem, a: &Stencil) {
        let n = p.n;
        let floor = DIAG_FLOOR * a.diag[1..=n].iter().fold(0.0f64, |m, &d| m.max(d));
        for i in 1..=n {
            self.fine_inv_diag[i] = 1.0 / a.diag[i].max(floor).max(f64::MIN_POSITIVE);
        }
        self.sizes = vec![n];
        // Keep the previous step's buffers (same sizes, roughly) to refill.
        let mut spare: Vec<Level> = std::mem::take(&mut self.coarse);
        spare.reverse();
        // Fine-level neighbours with their (negated, positive) couplings.
        let neighbours = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            for (j, c) in [
                (p.right[i], a.right[i]),
                (p.left[i], a.right[i - 1]),
                (p.down[i], a.down[i]),
                (
                    p.up[i],
                    if p.up[i] == NONE {
                        0.0
                    } else {
                        a.down[p.up[i] as usize]
                    },
                ),
            ] {
                if j != NONE {
                    f(j as usize - 1, c);
                }
            }
        };
        if n <= COARSEST_MAX {
            self.fine_agg.fill(UNSET);
            self.dense = DenseSemidefinite::new(n);
            let diag: Vec<f64> = a.diag[1..=n].to_vec();
            self.dense
                .factor_from(n, &diag, |i, f| neighbours(i + 1, f));
            return;
        }
        let diag0: Vec<f64> = a.diag[1..=n].to_vec();
        let (agg, nc) = aggregate(n, |i, f| neighbours(i + 1, f));
        self.fine_agg[1..=n].copy_from_slice(&agg);
        let mut level = galerkin(
            n,
            &diag0,
            &agg,
            nc,
            |i, f| neighbours(i + 1, f),
            spare.pop(),
        );
        loop {
            let n = level.n();
            self.sizes.push(n);
            if n <= COARSEST_MAX {
                break;
            }
            let (agg, nc) = aggregate(n, |i, f| level.a.each_in_row(i, f));
            if nc * 10 > n * 8 {
                break;
            }
            let next = galerkin(
                n,
                &level.a.diag,
                &agg,
                nc,
                |i, f| level.a.each_in_row(i, f),
                spare.pop(),
            );
            level.agg = agg;
            level.parallel = self.parallel;
            self.coarse.push(level);
            level = next;
        }
        let mut dense = DenseSemidefinite::new(level.n());
        dense.factor_from(level.n(), &level.a.diag, |i, f| level.a.each_in_row(i, f));
        self.dense = dense;
        level.parallel = self.parallel;
        self.coarse.push(level);
    }

    /// `z = M^-1 r`: one cycle from zero, one red-black sweep before and after
    /// the coarse correction on the fine level (measured on Fig5_plant: 2 and
    /// 3 sweeps cut CG iterations by 7 % and 10 % but cost more time). The fine level exploits red-black
    /// structure: after the forward sweep (red, then black) the black
    /// residuals are zero, so only red residuals are restricted; the backward
    /// sweep (black, then red) overwrites every black value before reading
    /// it, so the coarse correction is added to red unknowns only. Both are
    /// exact rewrites of the plain cycle, not approximations. The fine-level
    /// passes run over fixed chunks ([`crate::par`]); the coarse levels run on
    /// the calling thread. Returns `r'z`.
    pub fn apply(&mut self, p: &Problem, a: &Stencil, r: &[f64], z: &mut [f64]) -> f64 {
        let n = p.n;
        if self.coarse.is_empty() {
            self.dense.solve(&r[1..=n], &mut z[1..=n]);
            return (1..=n).map(|i| r[i] * z[i]).sum();
        }
        let (segs, colour, inv) = (&p.segments, &self.colour, &self.fine_inv_diag);
        let (chunks, parallel) = (&self.chunks, self.parallel);
        assert!(r.len() == n + 2 && z.len() == n + 2 && inv.len() == n + 2);
        let zs = Raw::new(z);
        // Forward sweep from zero: red = D^-1 b (its neighbours are zero), then black.
        each_red(chunks, parallel, segs, colour, |i| {
            // SAFETY: i <= n lies in this chunk, which alone touches it.
            unsafe { zs.set(i, r[i] * inv[i]) };
        });
        half_sweep(chunks, parallel, segs, colour, 1, a, inv, r, zs);
        let res = Raw::new(&mut self.red_residual);
        par::each(chunks, parallel, |c| {
            red_residual(
                &segs[c.segments.0..c.segments.1],
                &colour[c.segments.0..c.segments.1],
                a,
                r,
                zs,
                res,
            )
        });
        let cb = &mut self.coarse[0].b;
        cb.fill(0.0);
        let agg = &self.fine_agg;
        for (s, &c0) in segs.iter().zip(colour) {
            let first = usize::from(c0 != 0);
            for i in (s.start as usize + first..s.end as usize).step_by(2) {
                cb[agg[i] as usize] += self.red_residual[i];
            }
        }
        solve_coarse(&mut self.coarse, &self.dense, 0, self.scale);
        let (e, scale) = (&self.coarse[0].x, self.scale);
        each_red(chunks, parallel, segs, colour, |i| {
            // SAFETY: i lies in this chunk, which alone touches it.
            unsafe { zs.set(i, zs.get(i) + scale * e[agg[i] as usize]) };
        });
        half_sweep(chunks, parallel, segs, colour, 1, a, inv, r, zs);
        half_sweep(chunks, parallel, segs, colour, 0, a, inv, r, zs);
        par::sum(chunks, parallel, |c| {
            // SAFETY: z is only read during this pass.
            let zc = &unsafe { zs.all() }[c.pixels.0..c.pixels.1];
            r[c.pixels.0..c.pixels.1]
                .iter()
                .zip(zc.iter())
                .map(|(ri, zi)| ri * zi)
                .sum()
        })
    }
}

/// A level's matrix and right-hand side, borrowed for a sweep.
struct Rows<'a> {
    ptr: &'a [u32],
    mid: &'a [u32],
    col: &'a [u32],
    val: &'a [f64],
    b: &'a [f64],
    inv: &'a [f64],
    diag: &'a [f64],
}

impl<'a> Rows<'a> {
    fn of(a: &'a Csr, mid: &'a [u32], b: &'a [f64]) -> Self {
        Rows {
            ptr: &a.ptr,
            mid,
            col: &a.col,
            val: &a.val,
            b,
            inv: &a.inv_diag,
            diag: &a.diag,
        }
    }

    /// Row `i`'s lower entries (columns below `i`).
    #[inline]
    fn lower(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.mid[i] as usize
    }

    /// Row `i`'s entries.
    #[inline]
    fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }
}

impl Level {
    /// The number of unknowns.
    fn n(&self) -> usize {
        self.a.n()
    }

    /// A forward sweep from zero and its residual: in two halves on a large
    /// level, else in order.
    fn forward(&mut self) {
        match self.halves.take() {
            Some(h) => {
                let parallel = self.parallel;
                let (_, m, x, r) = self.rows();
                h.forward_from_zero_and_residual(&m, x, r, parallel);
                self.halves = Some(h);
            }
            None => self.forward_from_zero_and_residual(),
        }
    }

    /// A backward sweep, with its residual when `residual`: in two halves on
    /// a large level, else in order.
    fn backward(&mut self, residual: bool) {
        match self.halves.take() {
            Some(mut h) => {
                let parallel = self.parallel;
                let (_, m, x, r) = self.rows();
                h.backward(&m, x, r, residual, parallel);
                self.halves = Some(h);
            }
            None if residual => self.backward_and_residual(),
            None => self.gauss_seidel(true),
        }
    }

    /// The matrix, `x` and `r`, with the lengths the unchecked sweeps rely on
    /// asserted (the row layout is asserted by `galerkin`, which alone builds
    /// it).
    fn rows(&mut self) -> (usize, Rows<'_>, &mut [f64], &mut [f64]) {
        let n = self.n();
        let rows = Rows::of(&self.a, &self.mid, &self.b);
        let (ptr, mid) = (rows.ptr, rows.mid);
        assert!(ptr.len() == n + 1 && mid.len() == n && rows.b.len() == n && rows.inv.len() == n);
        assert!(self.x.len() == n && self.r.len() == n && rows.diag.len() == n);
        assert!(rows.col.len() == rows.val.len() && ptr[n] as usize == rows.col.len());
        // The rest of the layout (column indices below n, monotone row
        // ranges) is checked once where `galerkin` builds the level.
        (n, rows, &mut self.x, &mut self.r)
    }

    fn empty() -> Self {
        Self {
            a: Csr::default(),
            mid: Vec::new(),
            agg: Vec::new(),
            x: Vec::new(),
            b: Vec::new(),
            r: Vec::new(),
            saved: Vec::new(),
            saved_b: Vec::new(),
            halves: None,
            parallel: false,
        }
    }

    /// A forward Gauss-Seidel sweep from `x = 0`, then `r = b - A x`, in one
    /// pass over the lower entries only: from zero, row `i`'s sweep reads only
    /// its lower entries, and its residual then lacks only the upper part,
    /// `sum_(j > i) a_ij x_j`, which rows `j > i` scatter into it through their
    /// (symmetric) lower entries once `x_j` is known.
    fn forward_from_zero_and_residual(&mut self) {
        let (n, m, x, r) = self.rows();
        let (ptr, mid, col, val) = (m.ptr, m.mid, m.col, m.val);
        let (b, inv, diag) = (m.b, m.inv, m.diag);
        for i in 0..n {
            // SAFETY: i < n, the row's lower range lies within col/val and
            // every column index is < n (asserted by `rows`).
            unsafe {
                let (k0, k1) = (
                    *ptr.get_unchecked(i) as usize,
                    *mid.get_unchecked(i) as usize,
                );
                let v = *b.get_unchecked(i) - row_dot(col, val, k0, k1, x);
                let xi = v * *inv.get_unchecked(i);
                *x.get_unchecked_mut(i) = xi;
                *r.get_unchecked_mut(i) = v - *diag.get_unchecked(i) * xi;
                for k in k0..k1 {
                    *r.get_unchecked_mut(*col.get_unchecked(k) as usize) -=
                        *val.get_unchecked(k) * xi;
                }
            }
        }
    }

    /// A backward Gauss-Seidel sweep, then `r = b - A x`, in one pass: row
    /// `i`'s residual is its sweep's numerator minus `d_i x_i`, less the
    /// change `delta_j` of its lower neighbours, which rows `j < i` (swept
    /// after it) scatter into it through their upper entries.
    fn backward_and_residual(&mut self) {
        let (n, m, x, r) = self.rows();
        let (ptr, mid, col, val) = (m.ptr, m.mid, m.col, m.val);
        let (b, inv, diag) = (m.b, m.inv, m.diag);
        for i in (0..n).rev() {
            // SAFETY: i < n, the row's ranges lie within col/val and every
            // column index is < n (asserted by `rows`).
            unsafe {
                let (k0, k1) = (
                    *ptr.get_unchecked(i) as usize,
                    *ptr.get_unchecked(i + 1) as usize,
                );
                let v = *b.get_unchecked(i) - row_dot(col, val, k0, k1, x);
                let xi = v * *inv.get_unchecked(i);
                let delta = xi - *x.get_unchecked(i);
                *x.get_unchecked_mut(i) = xi;
                *r.get_unchecked_mut(i) = v - *diag.get_unchecked(i) * xi;
                for k in *mid.get_unchecked(i) as usize..k1 {
                    *r.get_unchecked_mut(*col.get_unchecked(k) as usize) -=
                        *val.get_unchecked(k) * delta;
                }
            }
        }
    }

    fn gauss_seidel(&mut self, backward: bool) {
        let n = self.n();
        let (ptr, col, val, b, inv, x) = (
            &self.a.ptr,
            &self.a.col,
            &self.a.val,
            &self.b,
            &self.a.inv_diag,
            &mut self.x,
        );
        assert!(ptr.len() == n + 1 && b.len() == n && inv.len() == n && x.len() == n);
        assert!(col.len() == val.len() && ptr[n] as usize == col.len());
        let step = |i: usize, x: &mut [f64]| {
            // SAFETY: i < n, ptr is monotone up to col.len(), and every column
            // index is < n (asserted above and, for the layout, by `galerkin`).
            unsafe {
                let mut v = *b.get_unchecked(i);
                for k in *ptr.get_unchecked(i) as usize..*ptr.get_unchecked(i + 1) as usize {
                    v -= *val.get_unchecked(k) * *x.get_unchecked(*col.get_unchecked(k) as usize);
                }
                *x.get_unchecked_mut(i) = v * *inv.get_unchecked(i);
            }
        };
        if backward {
            for i in (0..n).rev() {
                step(i, x);
            }
        } else {
            for i in 0..n {
                step(i, x);
            }
        }
    }
}

/// `sum_k val[k] x[col[k]]` over `k0..k1`.
///
/// # Safety
/// `k0..k1` lies within `col` and `val`, and every `col[k]` is below `x.len()`.
#[inline(always)]
unsafe fn row_dot(col: &[u32], val: &[f64], k0: usize, k1: usize, x: &[f64]) -> f64 {
    let mut v = 0.0;
    for k in k0..k1 {
        // SAFETY: the caller's promise.
        unsafe { v += *val.get_unchecked(k) * *x.get_unchecked(*col.get_unchecked(k) as usize) };
    }
    v
}

/// Cycles on `levels[0..]` from zero: two (the second on the residual of the
/// first, a W-cycle) on the first [`W_LEVELS`] coarse levels, one below.
fn solve_coarse(levels: &mut [Level], dense: &DenseSemidefinite, depth: usize, scale: f64) {
    let w = depth < W_LEVELS && levels.len() > 1;
    cycle(levels, dense, depth, scale, w);
    if w {
        let head = &mut levels[0];
        head.saved.copy_from_slice(&head.x);
        head.saved_b.copy_from_slice(&head.b);
        std::mem::swap(&mut head.b, &mut head.r);
        cycle(levels, dense, depth, scale, false);
        let head = &mut levels[0];
        for i in 0..head.n() {
            head.x[i] += head.saved[i];
        }
        head.b.copy_from_slice(&head.saved_b);
    }
}

/// One cycle on coarse levels `levels[0..]` (coarser ones through `solve_coarse`),
/// from zero, right-hand side in `levels[0].b`; with `residual`, also leaves
/// `b - A x` in `levels[0].r`.
fn cycle(
    levels: &mut [Level],
    dense: &DenseSemidefinite,
    depth: usize,
    scale: f64,
    residual: bool,
) {
    let (head, tail) = levels.split_first_mut().expect("a level");
    if tail.is_empty() {
        dense.solve(&head.b, &mut head.x);
        return;
    }
    head.forward();
    let next = &mut tail[0];
    next.b.fill(0.0);
    for i in 0..head.n() {
        next.b[head.agg[i] as usize] += head.r[i];
    }
    solve_coarse(tail, dense, depth + 1, scale);
    let next = &tail[0];
    for i in 0..head.n() {
        head.x[i] += scale * next.x[head.agg[i] as usize];
    }
    head.backward(residual);
}

/// Greedy aggregation along strong couplings; returns the aggregate of each
/// node and the number of aggregates.
fn aggregate(n: usize, row: impl Fn(usize, &mut dyn FnMut(usize, f64))) -> (Vec<u32>, usize) {
    let strength_of = |i: usize| {
        let mut m = 0.0f64;
        row(i, &mut |_, v| m = m.max(-v));
        STRENGTH * m
    };
    let mut agg = vec![UNSET; n];
    let mut count = 0u32;
    let mut strong = Vec::with_capacity(8);
    // Pass 1: a node whose strong neighbours are all free roots an aggregate.
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let t = strength_of(i);
        strong.clear();
        let mut free = true;
        row(i, &mut |j, v| {
            if -v >= t && -v > 0.0 {
                strong.push(j);
                if agg[j] != UNSET {
                    free = false;
                }
            }
        });
        if free && !strong.is_empty() {
            agg[i] = count;
            for &j in &strong {
                agg[j] = count;
            }
            count += 1;
        }
    }
    // Pass 2: join the strongest neighbouring aggregate of pass 1, else alone.
    let pass1 = agg.clone();
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let mut best = (0.0f64, UNSET);
        row(i, &mut |j, v| {
            if pass1[j] != UNSET && -v > best.0 {
                best = (-v, pass1[j]);
            }
        });
        if best.1 != UNSET {
            agg[i] = best.1;
        } else {
            agg[i] = count;
            count += 1;
        }
    }
    (agg, count as usize)
}

/// `P' A P` for piecewise-constant `P` given by `agg`.
fn galerkin(
    n: usize,
    diag: &[f64],
    agg: &[u32],
    nc: usize,
    row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
    reuse: Option<Level>,
) -> Level {
    let Level {
        a:
            Csr {
                mut ptr,
                mut col,
                mut val,
                diag: mut cdiag,
                mut inv_diag,
            },
        mut mid,
        mut x,
        mut b,
        mut r,
        mut saved,
        mut saved_b,
        ..
    } = reuse.unwrap_or_else(Level::empty);
    ptr.clear();
    mid.clear();
    col.clear();
    val.clear();
    cdiag.clear();
    cdiag.resize(nc, 0.0);
    for v in [&mut x, &mut b, &mut r, &mut saved, &mut saved_b] {
        v.clear();
        v.resize(nc, 0.0);
    }
    // Every unknown has an aggregate.
    assert_eq!(agg.len(), n);
    let (start, members) = aggregate_members(agg, nc);
    ptr.push(0);
    let mut pos = vec![usize::MAX; nc];
    for big in 0..nc {
        let row_start = col.len();
        for &i in &members[start[big] as usize..start[big + 1] as usize] {
            let i = i as usize;
            cdiag[big] += diag[i];
            row(i, &mut |j, v| {
                let bj = agg[j] as usize;
                if bj == big {
                    cdiag[big] += v;
                } else if pos[bj] == usize::MAX || pos[bj] < row_start {
                    pos[bj] = col.len();
                    col.push(bj as u32);
                    val.push(v);
                } else {
                    val[pos[bj]] += v;
                }
            });
        }
        // Lower entries first (a stable partition keeps the sums' order).
        let row_end = col.len();
        let mut lo = row_start;
        for k in row_start..row_end {
            if (col[k] as usize) < big {
                col[lo..=k].rotate_right(1);
                val[lo..=k].rotate_right(1);
                lo += 1;
            }
        }
        mid.push(u32::try_from(lo).expect("entries fit u32"));
        ptr.push(u32::try_from(row_end).expect("entries fit u32"));
    }
    let floor = DIAG_FLOOR * cdiag.iter().fold(0.0f64, |m, &d| m.max(d));
    inv_diag.clear();
    inv_diag.extend(
        cdiag
            .iter()
            .map(|&d| 1.0 / d.max(floor).max(f64::MIN_POSITIVE)),
    );
    let a = Csr {
        ptr,
        col,
        val,
        diag: cdiag,
        inv_diag,
    };
    // The layout the unchecked sweeps rely on (`Level::rows`).
    a.assert_layout();
    assert!((0..nc).all(|i| a.ptr[i] <= mid[i] && mid[i] <= a.ptr[i + 1]));
    let mut level = Level {
        a,
        mid,
        agg: Vec::new(),
        x,
        b,
        r,
        saved,
        saved_b,
        halves: None,
        parallel: false,
    };
    let rows = Rows::of(&level.a, &level.mid, &level.b);
    level.halves = Halves::new(&rows, nc);
    level
}

/// Runs `f` on every red unknown ((col + row) % 2 == 0), chunk by chunk.
fn each_red(
    chunks: &[Chunk],
    parallel: bool,
    segs: &[Segment],
    colour: &[u8],
    f: impl Fn(usize) + Sync + Send,
) {
    par::each(chunks, parallel, |c| {
        for (s, &c0) in segs[c.segments.0..c.segments.1]
            .iter()
            .zip(&colour[c.segments.0..c.segments.1])
        {
            let first = usize::from(c0 != 0);
            for i in (s.start as usize + first..s.end as usize).step_by(2) {
                f(i);
            }
        }
    });
}

/// One half-sweep of red-black Gauss-Seidel on the fine stencil: every
/// unknown of colour `c` ((col + row) % 2) is solved for from its neighbours,
/// which all have the other colour (so the chunks are independent).
#[allow(clippy::too_many_arguments)]
fn half_sweep(
    chunks: &[Chunk],
    parallel: bool,
    segs: &[Segment],
    colour: &[u8],
    c: u8,
    a: &Stencil,
    inv_diag: &[f64],
    b: &[f64],
    x: Raw,
) {
    par::each(chunks, parallel, |ch| {
        for (s, &c0) in segs[ch.segments.0..ch.segments.1]
            .iter()
            .zip(&colour[ch.segments.0..ch.segments.1])
        {
            let first = usize::from(c0 != c);
            match (s.up_offset, s.down_offset) {
                (0, 0) => gs_run::<false, false>(s, first, a, inv_diag, b, x),
                (_, 0) => gs_run::<true, false>(s, first, a, inv_diag, b, x),
                (0, _) => gs_run::<false, true>(s, first, a, inv_diag, b, x),
                _ => gs_run::<true, true>(s, first, a, inv_diag, b, x),
            }
        }
    });
}

/// The residual `b - A x` of every red unknown of `segs`, into `res`
/// (read-only `x` during the pass; each chunk writes its own red entries).
fn red_residual(segs: &[Segment], colour: &[u8], a: &Stencil, b: &[f64], x: Raw, res: Raw) {
    for (s, &c0) in segs.iter().zip(colour) {
        let first = usize::from(c0 != 0);
        let (ou, od) = (s.up_offset as usize, s.down_offset as usize);
        let (lo, hi) = (s.start as usize, s.end as usize);
        assert!(lo >= 1 && hi < x.len() && hi - 1 + od < x.len() && lo >= ou);
        assert!(hi <= a.diag.len() && hi <= b.len() && hi <= res.len());
        for i in (lo + first..hi).step_by(2) {
            // SAFETY: indices in bounds (asserted); x is not written during
            // this pass and res[i] belongs to this chunk.
            unsafe {
                let mut v = b[i]
                    - a.diag[i] * x.get(i)
                    - a.right[i] * x.get(i + 1)
                    - a.right[i - 1] * x.get(i - 1);
                if od != 0 {
                    v -= a.down[i] * x.get(i + od);
                }
                if ou != 0 {
                    v -= a.down[i - ou] * x.get(i - ou);
                }
                res.set(i, v);
            }
        }
    }
}

#[inline(always)]
fn gs_run<const UP: bool, const DOWN: bool>(
    s: &Segment,
    first: usize,
    a: &Stencil,
    inv_diag: &[f64],
    b: &[f64],
    x: Raw,
) {
    let (lo, hi) = (s.start as usize, s.end as usize);
    let (ou, od) = (s.up_offset as usize, s.down_offset as usize);
    // Bounds checked once per segment; the loop below stays in range.
    assert!(lo >= 1 && hi < x.len() && (!DOWN || hi - 1 + od < x.len()) && (!UP || lo >= ou));
    assert!(hi <= a.diag.len() && hi <= inv_diag.len() && hi <= b.len());
    assert!(a.right.len() == a.diag.len() && a.down.len() == a.diag.len());
    for i in (lo + first..hi).step_by(2) {
        // SAFETY: lo - 1 ..= hi and the offset neighbours are in bounds
        // (asserted). In a half-sweep only this chunk writes i. The
        // neighbours read have the other colour, except the guards lo - 1 and
        // hi at a segment's ends, which may have this colour and lie in
        // another chunk: `Raw` reads them atomically, and their couplings are
        // zero.
        unsafe {
            let mut v = *b.get_unchecked(i)
                - *a.right.get_unchecked(i) * x.get(i + 1)
                - *a.right.get_unchecked(i - 1) * x.get(i - 1);
            if DOWN {
                v -= *a.down.get_unchecked(i) * x.get(i + od);
            }
            if UP {
                v -= *a.down.get_unchecked(i - ou) * x.get(i - ou);
            }
            x.set(i, v * *inv_diag.get_unchecked(i));
        }
    }
}

/// Dense Cholesky of a positive semi-definite matrix: pivots that vanish
/// (one per connected component of a Laplacian) pin their unknown to zero,
/// which gives one particular solution of a consistent singular system.
struct DenseSemidefinite {
    n: usize,
    l: Vec<f64>,
    pinned: Vec<bool>,
}

impl DenseSemidefinite {
    fn new(n: usize) -> Self {
        Self {
            n,
            l: vec![0.0; n * n],
            pinned: vec![false; n],
        }
    }

    fn factor_from(
        &mut self,
        n: usize,
        diag: &[f64],
        row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
    ) {
        debug_assert_eq!(n, self.n);
        let m = &mut self.l;
        m.fill(0.0);
        let mut max_diag = 0.0f64;
        for i in 0..n {
            m[i * n + i] = diag[i];
            max_diag = max_diag.max(diag[i]);
            row(i, &mut |j, v| m[i * n + j] += v);
        }
        let eps = DIAG_FLOOR * max_diag.max(f64::MIN_POSITIVE);
        for j in 0..n {
            let mut d = m[j * n + j];
            for k in 0..j {
                d -= m[j * n + k] * m[j * n + k];
            }
            if d <= eps {
                self.pinned[j] = true;
                for i in j..n {
                    m[i * n + j] = 0.0;
                }
                continue;
            }
            self.pinned[j] = false;
            let d = d.sqrt();
            m[j * n + j] = d;
            for i in j + 1..n {
                let mut s = m[i * n + j];
                for k in 0..j {
                    s -= m[i * n + k] * m[j * n + k];
                }
                m[i * n + j] = s / d;
            }
        }
    }

    /// Solves for `x` (both of length n, 0-based).
    fn solve(&self, b: &[f64], x: &mut [f64]) {
        let (n, m) = (self.n, &self.l);
        for i in 0..n {
            if self.pinned[i] {
                x[i] = 0.0;
                continue;
            }
            let mut s = b[i];
            for k in 0..i {
                s -= m[i * n + k] * x[k];
            }
            x[i] = s / m[i * n + i];
        }
        for i in (0..n).rev() {
            if self.pinned[i] {
                x[i] = 0.0;
                continue;
            }
            let mut s = x[i];
            for k in i + 1..n {
                s -= m[k * n + i] * x[k];
            }
            x[i] = s / m[i * n + i];
        }
    }
}
