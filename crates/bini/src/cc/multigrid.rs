//! Multigrid-preconditioned CG for the graph systems of continuous-components
//! integration: pairwise (heavy-edge) or standard aggregation over the
//! strong couplings, Galerkin coarse levels, a W-cycle with Gauss-Seidel
//! smoothing, on two threads on the large levels (two row halves).

use std::ops::Range;

use rayon::prelude::*;

use super::graph::{row_dot_from, Csr, GraphSystem, VEC_CHUNK};
use crate::csr::aggregate_members;

/// CG preconditioned by [`Multigrid`], as [`super::graph::cg`] otherwise.
pub(crate) fn mg_cg(
    a: &GraphSystem<'_>,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> (usize, bool) {
    mg_cg_strength(a, b, x, tol, max_iter, 0.0)
}

/// [`mg_cg`] whose aggregation joins two unknowns only over a strong
/// coupling, `w_ij >= theta sqrt(d_i d_j)` (`theta = 0`: every coupling).
pub(crate) fn mg_cg_strength(
    a: &GraphSystem<'_>,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    theta: f64,
) -> (usize, bool) {
    let mg = Multigrid::new(a, theta);
    pcg(&mg.levels[0], b, x, tol, max_iter, |r, z| mg.apply(r, z))
}

/// [`mg_cg`] for a system given in compressed rows.
pub(crate) fn mg_cg_csr(
    a: Csr,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> (usize, bool) {
    let mg = Multigrid::from_csr(a, 0.0);
    pcg(&mg.levels[0], b, x, tol, max_iter, |r, z| mg.apply(r, z))
}

/// Preconditioned CG; `precondition(r, z)` writes `z = M^-1 r`. Rows with a
/// zero diagonal are left alone and do not count in `|b|`.
fn pcg(
    a: &Csr,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
    precondition: impl Fn(&[f64], &mut [f64]),
) -> (usize, bool) {
    let n = b.len();
    let parallel = n >= PARALLEL_MG_ROWS;
    let apply = |x: &[f64], y: &mut [f64]| {
        if parallel {
            a.apply_parallel(x, y);
        } else {
            a.apply(x, y);
        }
    };
    let active = |i: usize| a.diag[i] > 0.0;
    let mut r = vec![0.0; n];
    apply(x, &mut r);
    for (i, (ri, &bi)) in r.iter_mut().zip(b).enumerate() {
        *ri = if active(i) { bi - *ri } else { 0.0 };
    }
    let b_norm = (0..n)
        .filter(|&i| active(i))
        .map(|i| b[i] * b[i])
        .sum::<f64>()
        .sqrt();
    let target = tol * b_norm;
    let mut rr = dot(&r, &r);
    if rr.sqrt() <= target || b_norm == 0.0 {
        return (0, true);
    }
    let mut z = vec![0.0; n];
    precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut q = vec![0.0; n];
    let step = |alpha: f64, xs: &mut [f64], rs: &mut [f64], ps: &[f64], qs: &[f64]| {
        let mut rr = 0.0;
        for (((xi, ri), &pi), &qi) in xs.iter_mut().zip(rs.iter_mut()).zip(ps).zip(qs) {
            *xi += alpha * pi;
            *ri -= alpha * qi;
            rr += *ri * *ri;
        }
        rr
    };
    for it in 1..=max_iter {
        apply(&p, &mut q);
        let pq = dot(&p, &q);
        if pq <= 0.0 || !pq.is_finite() {
            return (it, rr.sqrt() <= target);
        }
        let alpha = rz / pq;
        rr = if parallel {
            let parts: Vec<f64> = x
                .par_chunks_mut(VEC_CHUNK)
                .zip(r.par_chunks_mut(VEC_CHUNK))
                .zip(p.par_chunks(VEC_CHUNK).zip(q.par_chunks(VEC_CHUNK)))
                .map(|((xs, rs), (ps, qs))| step(alpha, xs, rs, ps, qs))
                .collect();
            parts.iter().sum()
        } else {
            step(alpha, x, &mut r, &p, &q)
        };
        if rr.sqrt() <= target {
            return (it, true);
        }
        precondition(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        let update = |ps: &mut [f64], zs: &[f64]| {
            for (pi, &zi) in ps.iter_mut().zip(zs) {
                *pi = zi + beta * *pi;
            }
        };
        if parallel {
            p.par_chunks_mut(VEC_CHUNK)
                .zip(z.par_chunks(VEC_CHUNK))
                .for_each(|(ps, zs)| update(ps, zs));
        } else {
            update(&mut p, &z);
        }
    }
    (max_iter, false)
}

/// Multigrid levels from this many unknowns are smoothed in two row halves
/// on two threads, and their residuals and products computed in chunks of
/// [`VEC_CHUNK`] rows; so is the preconditioned CG's vector work on systems
/// this large.
const PARALLEL_MG_ROWS: usize = 8192;

/// The two row halves of a multigrid level for a two-thread Gauss-Seidel
/// sweep: each half is swept in order, reading the other half's values as
/// they were before the sweep (hybrid Gauss-Seidel, a block-Jacobi step
/// with Gauss-Seidel inside each block). The backward sweep is the forward
/// one's transpose, so the cycle stays a symmetric preconditioner; and
/// since `A = D - W` with `W >= 0`, `M + M' - A = D + W_between` stays
/// positive definite, so the smoother converges. Pixel and component
/// numbering follow the image rows, so only rows near the split read across
/// it. The halves are fixed by the matrix, not the thread count: the
/// same result on one thread.
struct Halves {
    /// First row of the second half (half of the entries before it).
    split: usize,
    /// Per row: some column lies in the other half.
    boundary: Vec<bool>,
    /// For each half, the range of the other half's unknowns that its
    /// boundary rows read.
    halo: [Range<usize>; 2],
}

impl Halves {
    fn new(a: &Csr) -> Option<Self> {
        let n = a.n();
        if n < PARALLEL_MG_ROWS {
            return None;
        }
        let half_entries = a.ptr[n] / 2;
        let split = a.ptr.partition_point(|&p| p < half_entries).clamp(1, n - 1);
        let mut boundary = vec![false; n];
        // (lowest, one past the highest) other-half unknown read, per half.
        let mut reach = [(usize::MAX, 0usize); 2];
        let mut first = 0;
        for (i, bi) in boundary.iter_mut().enumerate() {
            if i == split {
                first = 1;
            }
            let own = if first == 0 { 0..split } else { split..n };
            for k in a.row(i) {
                let j = a.col[k] as usize;
                if !own.contains(&j) {
                    *bi = true;
                    let r = &mut reach[first];
                    *r = (r.0.min(j), r.1.max(j + 1));
                }
            }
        }
        let halo = reach.map(|(lo, hi)| if lo < hi { lo..hi } else { 0..0 });
        Some(Halves {
            split,
            boundary,
            halo,
        })
    }

    /// One hybrid Gauss-Seidel sweep of `a x = b`, forward or backward.
    fn gauss_seidel(&self, a: &Csr, b: &[f64], x: &mut [f64], forward: bool) {
        let n = a.n();
        assert_eq!(x.len(), n);
        let halo: [Vec<f64>; 2] = [
            x[self.halo[0].clone()].to_vec(),
            x[self.halo[1].clone()].to_vec(),
        ];
        let (x0, x1) = x.split_at_mut(self.split);
        rayon::join(
            || {
                self.sweep(
                    a,
                    0..self.split,
                    b,
                    x0,
                    &halo[0],
                    self.halo[0].start,
                    forward,
                )
            },
            || {
                self.sweep(
                    a,
                    self.split..n,
                    b,
                    x1,
                    &halo[1],
                    self.halo[1].start,
                    forward,
                )
            },
        );
    }

    /// Sweeps `rows`, whose values are `x`; other unknowns are read from
    /// `halo`, which starts at unknown `halo_start`.
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        a: &Csr,
        rows: Range<usize>,
        b: &[f64],
        x: &mut [f64],
        halo: &[f64],
        halo_start: usize,
        forward: bool,
    ) {
        let (off, len) = (rows.start, rows.len());
        assert_eq!(x.len(), len);
        for t in 0..len {
            let i = if forward { off + t } else { off + len - 1 - t };
            let m = a.inv_diag[i];
            if m == 0.0 {
                continue;
            }
            let r = a.row(i);
            let s = if self.boundary[i] {
                let mut s = 0.0;
                for k in r {
                    let j = a.col[k] as usize;
                    let v = if rows.contains(&j) {
                        x[j - off]
                    } else {
                        halo[j - halo_start]
                    };
                    s += a.val[k] * v;
                }
                s
            } else {
                // Every column of an inner row lies in `rows`.
                row_dot_from(&a.col[r.clone()], &a.val[r], x, off)
            };
            x[i - off] = (b[i] - s) * m;
        }
    }
}

/// `a . b`, in fixed chunks on the thread pool from [`PARALLEL_MG_ROWS`]
/// entries.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    if a.len() < PARALLEL_MG_ROWS {
        return a.iter().zip(b).map(|(x, y)| x * y).sum();
    }
    let parts: Vec<f64> = a
        .par_chunks(VEC_CHUNK)
        .zip(b.par_chunks(VEC_CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// Pairwise-aggregation multigrid for graph Laplacians (plus diagonal), used
/// as a symmetric preconditioner: one V-cycle with a forward Gauss-Seidel
/// sweep before and a backward one after the coarse correction.
pub(crate) struct Multigrid {
    levels: Vec<Csr>,
    /// Per level: its two row halves when it is large enough to be smoothed
    /// on two threads.
    halves: Vec<Option<Halves>>,
    /// Per level with halves: the fine residual before restriction.
    scratch: Vec<std::cell::RefCell<Vec<f64>>>,
    /// Aggregate of each unknown of level `l` in level `l + 1`.
    aggregates: Vec<Vec<u32>>,
    /// Vectors of each coarse level (`work[l]` for level `l + 1`), reused by
    /// every cycle.
    work: std::cell::RefCell<Vec<LevelWork>>,
}

/// A coarse level's right-hand side, solution, and the W-cycle's second
/// visit's residual and correction.
struct LevelWork {
    b: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    d: Vec<f64>,
}

/// Stop coarsening at this many unknowns.
const COARSEST: usize = 32;

impl Multigrid {
    pub fn new(a: &GraphSystem<'_>, theta: f64) -> Self {
        Self::from_csr(Csr::from_pairs(a.diag.to_vec(), a.pairs, a.weights), theta)
    }

    /// The multigrid of a system given in compressed rows.
    pub fn from_csr(fine: Csr, theta: f64) -> Self {
        let mut levels = vec![fine];
        let mut aggregates = Vec::new();
        loop {
            let fine = levels.last().unwrap();
            let n = fine.n();
            if n <= COARSEST {
                break;
            }
            let (agg, coarse) = if theta > 0.0 {
                // Standard aggregation over the strong couplings.
                let (agg, nc) = aggregate_strong(fine, theta);
                if nc == 0 || nc * 10 > n * 9 {
                    break;
                }
                let coarse = galerkin(fine, &agg, nc);
                (agg, coarse)
            } else {
                // Two rounds of pairwise matching: aggregates of about four.
                let (agg1, nc1) = match_pairs(fine);
                let mid = galerkin(fine, &agg1, nc1);
                let (agg2, nc) = match_pairs(&mid);
                let agg: Vec<u32> = agg1
                    .iter()
                    .map(|&c| if c == u32::MAX { c } else { agg2[c as usize] })
                    .collect();
                if nc == 0 || nc * 10 > n * 9 {
                    break;
                }
                let coarse = galerkin(&mid, &agg2, nc);
                (agg, coarse)
            };
            aggregates.push(agg);
            levels.push(coarse);
        }
        let halves: Vec<Option<Halves>> = levels.iter().map(Halves::new).collect();
        let scratch = levels
            .iter()
            .zip(&halves)
            .map(|(a, h)| std::cell::RefCell::new(vec![0.0; if h.is_some() { a.n() } else { 0 }]))
            .collect();
        let work = levels[1..]
            .iter()
            .map(|c| LevelWork {
                b: vec![0.0; c.n()],
                x: vec![0.0; c.n()],
                r: vec![0.0; c.n()],
                d: vec![0.0; c.n()],
            })
            .collect();
        Multigrid {
            levels,
            halves,
            scratch,
            aggregates,
            work: std::cell::RefCell::new(work),
        }
    }

    /// `x = M^-1 r`.
    pub fn apply(&self, r: &[f64], x: &mut [f64]) {
        x.iter_mut().for_each(|v| *v = 0.0);
        self.cycle(0, r, x, &mut self.work.borrow_mut());
    }

    /// One cycle on level `l`; `work[0]` holds level `l + 1`'s vectors.
    fn cycle(&self, l: usize, b: &[f64], x: &mut [f64], work: &mut [LevelWork]) {
        let a = &self.levels[l];
        let halves = self.halves[l].as_ref();
        let smooth = |x: &mut [f64], forward: bool| match halves {
            Some(h) => h.gauss_seidel(a, b, x, forward),
            None => a.gauss_seidel(b, x, forward),
        };
        let Some((next, rest)) = work.split_first_mut() else {
            for _ in 0..8 {
                smooth(x, true);
                smooth(x, false);
            }
            return;
        };
        smooth(x, true);
        let agg = &self.aggregates[l];
        if halves.is_some() {
            // The fine residual on two threads, then summed per aggregate in
            // fine order (the same sums as `restrict_residual`).
            let mut r = self.scratch[l].borrow_mut();
            a.residual_parallel(b, x, &mut r);
            next.b.iter_mut().for_each(|v| *v = 0.0);
            for (&ri, &c) in r.iter().zip(agg) {
                if c != u32::MAX {
                    next.b[c as usize] += ri;
                }
            }
        } else {
            a.restrict_residual(b, x, agg, &mut next.b);
        }
        next.x.iter_mut().for_each(|v| *v = 0.0);
        self.cycle(l + 1, &next.b, &mut next.x, rest);
        if !rest.is_empty() {
            // Second coarse visit (W-cycle) on the coarse residual.
            let coarse = &self.levels[l + 1];
            if self.halves[l + 1].is_some() {
                coarse.residual_parallel(&next.b, &next.x, &mut next.r);
            } else {
                coarse.residual(&next.b, &next.x, &mut next.r);
            }
            next.d.iter_mut().for_each(|v| *v = 0.0);
            self.cycle(l + 1, &next.r, &mut next.d, rest);
            for (x, d) in next.x.iter_mut().zip(&next.d) {
                *x += d;
            }
        }
        let prolong = |xs: &mut [f64], ags: &[u32]| {
            for (xi, &c) in xs.iter_mut().zip(ags) {
                if c != u32::MAX {
                    *xi += next.x[c as usize];
                }
            }
        };
        if halves.is_some() {
            x.par_chunks_mut(VEC_CHUNK)
                .zip(agg.par_chunks(VEC_CHUNK))
                .for_each(|(xs, ags)| prolong(xs, ags));
        } else {
            prolong(x, agg);
        }
        smooth(x, false);
    }
}

/// Heavy-edge pairwise matching; an unknown left without a free neighbour
/// joins its strongest neighbour's aggregate. Returns (aggregate per unknown,
/// count).
fn match_pairs(a: &Csr) -> (Vec<u32>, usize) {
    let n = a.n();
    let mut agg = vec![u32::MAX; n];
    let mut count = 0u32;
    for i in 0..n {
        if agg[i] != u32::MAX || a.row(i).is_empty() {
            // Isolated unknowns are solved exactly by the smoother and have
            // no coarse counterpart.
            continue;
        }
        let mut best = (0.0, usize::MAX);
        for k in a.row(i) {
            let j = a.col[k] as usize;
            if agg[j] == u32::MAX && j != i && -a.val[k] > best.0 {
                best = (-a.val[k], j);
            }
        }
        agg[i] = count;
        if best.1 != usize::MAX {
            agg[best.1] = count;
        }
        count += 1;
    }
    // Singletons with neighbours join the strongest neighbour's aggregate.
    let mut size = vec![0u32; count as usize];
    for &c in agg.iter().filter(|&&c| c != u32::MAX) {
        size[c as usize] += 1;
    }
    for i in 0..n {
        if agg[i] == u32::MAX || size[agg[i] as usize] != 1 {
            continue;
        }
        let mut best = (0.0, u32::MAX);
        for k in a.row(i) {
            if -a.val[k] > best.0 {
                best = (-a.val[k], agg[a.col[k] as usize]);
            }
        }
        if best.1 != u32::MAX {
            size[agg[i] as usize] -= 1;
            agg[i] = best.1;
            size[best.1 as usize] += 1;
        }
    }
    // Renumber densely.
    let mut new = vec![u32::MAX; count as usize];
    let mut nc = 0u32;
    for c in agg.iter_mut().filter(|c| **c != u32::MAX) {
        if new[*c as usize] == u32::MAX {
            new[*c as usize] = nc;
            nc += 1;
        }
        *c = new[*c as usize];
    }
    (agg, nc as usize)
}

/// Standard aggregation (Vanek, Mandel and Brezina 1996) over the strong
/// couplings `w_ij >= theta sqrt(d_i d_j)`: an unknown whose strong
/// neighbours are all free roots an aggregate of itself and them; the
/// unknowns left join the aggregate of their strongest strong neighbour;
/// unknowns without strong couplings are left to the smoother (no coarse
/// counterpart). Returns (aggregate per unknown, count).
fn aggregate_strong(a: &Csr, theta: f64) -> (Vec<u32>, usize) {
    let n = a.n();
    let strong = |i: usize, k: usize| {
        let w = -a.val[k];
        w > 0.0 && w >= theta * (a.diag[i] * a.diag[a.col[k] as usize]).sqrt()
    };
    let mut agg = vec![u32::MAX; n];
    let mut count = 0u32;
    for i in 0..n {
        if agg[i] != u32::MAX {
            continue;
        }
        let mut any = false;
        let mut free = true;
        for k in a.row(i) {
            if strong(i, k) {
                any = true;
                if agg[a.col[k] as usize] != u32::MAX {
                    free = false;
                    break;
                }
            }
        }
        if !any || !free {
            continue;
        }
        agg[i] = count;
        for k in a.row(i) {
            if strong(i, k) {
                agg[a.col[k] as usize] = count;
            }
        }
        count += 1;
    }
    // Join the strongest aggregated strong neighbour (aggregates from the
    // first pass only, so the result does not depend on this pass's order).
    let first = agg.clone();
    for i in 0..n {
        if first[i] != u32::MAX {
            continue;
        }
        let mut best = (0.0, u32::MAX);
        for k in a.row(i) {
            let c = first[a.col[k] as usize];
            if c != u32::MAX && strong(i, k) && -a.val[k] > best.0 {
                best = (-a.val[k], c);
            }
        }
        agg[i] = best.1;
    }
    (agg, count as usize)
}

/// `P' A P` for piecewise-constant `P`, row by coarse row: the fine rows of
/// each aggregate are summed into a dense scatter row (linear in the
/// entries; columns kept ascending, as [`Csr::from_pairs`] gives them, so
/// that the matching breaks ties the same way on every level).
fn galerkin(a: &Csr, agg: &[u32], nc: usize) -> Csr {
    let (start, members) = aggregate_members(agg, nc);
    let rows = |range: Range<usize>| galerkin_rows(a, agg, &members, &start, range, nc);
    if nc < PARALLEL_MG_ROWS / 2 {
        let part = rows(0..nc);
        return Csr::new(part.ptr, part.col, part.val, part.diag);
    }
    // Two halves of the coarse rows (by member count) side by side; each
    // row's entries are the same as in one pass.
    let split = start
        .partition_point(|&s| s < start[nc] / 2)
        .clamp(1, nc - 1);
    let (mut first, second) = rayon::join(|| rows(0..split), || rows(split..nc));
    let shift = first.col.len() as u32;
    first.ptr.extend(second.ptr[1..].iter().map(|&p| p + shift));
    first.col.extend(second.col);
    first.val.extend(second.val);
    first.diag.extend(second.diag);
    Csr::new(first.ptr, first.col, first.val, first.diag)
}

/// Coarse rows of a Galerkin product, `ptr` relative to the first of them.
struct CoarseRows {
    ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
    diag: Vec<f64>,
}

/// Coarse rows `rows` of [`galerkin`]: the fine rows of each aggregate
/// (`members[start[c]..start[c + 1]]`) summed into a dense scatter row.
fn galerkin_rows(
    a: &Csr,
    agg: &[u32],
    members: &[u32],
    start: &[u32],
    rows: Range<usize>,
    nc: usize,
) -> CoarseRows {
    // About half the fine entries survive aggregation by pairs.
    let guess = a.col.len() / 2 * rows.len() / nc.max(1);
    let mut out = CoarseRows {
        ptr: Vec::with_capacity(rows.len() + 1),
        col: Vec::with_capacity(guess),
        val: Vec::with_capacity(guess),
        diag: Vec::with_capacity(rows.len()),
    };
    out.ptr.push(0u32);
    let mut slot = vec![u32::MAX; nc];
    let mut row: Vec<(u32, f64)> = Vec::new();
    for ci in rows {
        let mut d = 0.0;
        row.clear();
        for &i in &members[start[ci] as usize..start[ci + 1] as usize] {
            let i = i as usize;
            d += a.diag[i];
            for k in a.row(i) {
                let cj = agg[a.col[k] as usize];
                let v = a.val[k];
                if cj == u32::MAX {
                    // Left to the smoother (no coarse counterpart).
                    continue;
                }
                if cj as usize == ci {
                    d += v;
                } else if slot[cj as usize] == u32::MAX {
                    slot[cj as usize] = row.len() as u32;
                    row.push((cj, v));
                } else {
                    row[slot[cj as usize] as usize].1 += v;
                }
            }
        }
        row.sort_unstable_by_key(|e| e.0);
        for &(cj, w) in &row {
            slot[cj as usize] = u32::MAX;
            out.col.push(cj);
            out.val.push(w);
        }
        out.ptr.push(out.col.len() as u32);
        // Round-off can leave a tiny negative diagonal on a pure-Laplacian block.
        out.diag.push(d.max(0.0));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::graph::test_support::*;
    use super::super::graph::{add_gauge_ridge, cg};
    use super::*;

    #[test]
    fn multigrid_cg_solves_a_grid_laplacian_with_loose_parts() {
        // A 60 x 50 8-connected grid with random weights, a second small
        // grid, an isolated unknown, and a right-hand side that sums to zero
        // per part (a consistent singular system, as the fill gives).
        let (w, h) = (60u32, 50u32);
        let mut rand = lcg(7);
        let mut pairs = grid8(w, h);
        let n_big = (w * h) as usize;
        for i in 0..9u32 {
            pairs.push((n_big as u32 + i, n_big as u32 + i + 1));
        }
        let n = n_big + 11;
        let weights: Vec<f64> = pairs.iter().map(|_| 0.1 + rand()).collect();
        let mut diag = vec![0.0; n];
        for (&(i, j), &wt) in pairs.iter().zip(&weights) {
            diag[i as usize] += wt;
            diag[j as usize] += wt;
        }
        let mut b: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        for range in [0..n_big, n_big..n_big + 10] {
            let mean = b[range.clone()].iter().sum::<f64>() / range.len() as f64;
            b[range].iter_mut().for_each(|v| *v -= mean);
        }
        b[n - 1] = 0.0;
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &weights,
            diag: &diag,
        };
        let mut x = vec![0.0; n];
        let (iters, ok) = mg_cg(&sys, &b, &mut x, 1e-10, 500);
        assert!(ok, "not converged after {iters}");
        let mut jx = vec![0.0; n];
        let (jacobi_iters, _) = cg(&sys, &b, &mut jx, 1e-10, 20_000);
        println!("multigrid {iters} iterations, Jacobi {jacobi_iters}");
        assert!(
            iters * 5 < jacobi_iters,
            "multigrid {iters} vs Jacobi {jacobi_iters}"
        );
        let rel = relative_residual(&sys, &x, &b);
        assert!(rel <= 1e-9 * 1.0001, "relative residual {rel:.2e}");
    }

    #[test]
    fn strong_aggregation_never_joins_across_a_weak_coupling() {
        // Path 0 - 1 = 2 - 3 - 4 with a coupling 1e-9 between 1 and 2, and 5
        // tied to 4 by 1e-9 only: {0, 1} and {2, 3, 4} aggregate, 5 is left
        // to the smoother.
        let pairs = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)];
        let weights = [1.0, 1e-9, 1.0, 1.0, 1e-9];
        let mut diag = vec![1e-12; 6];
        for (&(i, j), &wt) in pairs.iter().zip(&weights) {
            diag[i as usize] += wt;
            diag[j as usize] += wt;
        }
        let a = Csr::from_pairs(diag, &pairs, &weights);
        let (agg, nc) = aggregate_strong(&a, 0.05);
        assert_eq!(nc, 2, "{agg:?}");
        assert_eq!(agg[0], agg[1]);
        assert_eq!(agg[2], agg[3]);
        assert_eq!(agg[3], agg[4]);
        assert_ne!(agg[1], agg[2]);
        assert_eq!(agg[5], u32::MAX);
    }

    #[test]
    fn strong_multigrid_cg_handles_weights_over_many_orders_of_magnitude() {
        // A 70 x 60 8-connected grid whose weights are log-uniform over
        // 1e-10..10 (as the outlier factor and suspect edges make them), a
        // few exactly 0, plus the gauge ridge: a consistent right-hand side.
        let (w, h) = (70u32, 60u32);
        let mut rand = lcg(11);
        let pairs = grid8(w, h);
        let n = (w * h) as usize;
        let weights: Vec<f64> = pairs
            .iter()
            .map(|_| {
                let u = rand();
                if u < 0.01 {
                    0.0
                } else {
                    10f64.powf(1.0 - 11.0 * rand())
                }
            })
            .collect();
        let mut diag = vec![0.0; n];
        for (&(i, j), &wt) in pairs.iter().zip(&weights) {
            diag[i as usize] += wt;
            diag[j as usize] += wt;
        }
        add_gauge_ridge(&mut diag);
        // b = A x_true: consistent whatever the weak parts.
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &weights,
            diag: &diag,
        };
        let truth: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        let mut b = vec![0.0; n];
        sys.apply(&truth, &mut b);
        let solve = |theta: f64| {
            let mut x = vec![0.0; n];
            let (it, ok) = mg_cg_strength(&sys, &b, &mut x, 1e-8, 5000, theta);
            (it, ok, x)
        };
        let (strong_it, ok, x) = solve(0.05);
        assert!(ok, "not converged after {strong_it}");
        let (pairwise_it, _, _) = solve(0.0);
        let mut jx = vec![0.0; n];
        let (jacobi_it, _) = cg(&sys, &b, &mut jx, 1e-8, 20_000);
        println!("strong {strong_it}, pairwise {pairwise_it}, Jacobi {jacobi_it} iterations");
        assert!(
            strong_it * 2 < pairwise_it && strong_it * 5 < jacobi_it,
            "strong {strong_it}, pairwise {pairwise_it}, Jacobi {jacobi_it}"
        );
        let rel = relative_residual(&sys, &x, &b);
        assert!(rel <= 1e-8 * 1.0001, "relative residual {rel:.2e}");
    }
}

#[cfg(test)]
mod two_thread_tests {
    use super::super::graph::add_gauge_ridge;
    use super::super::graph::test_support::*;
    use super::*;

    /// A `w x h` 8-connected grid (row-major) with random weights in
    /// [0.1, 1.1) and a small ridge: (pairs, weights, diag).
    fn random_grid(w: u32, h: u32, seed: u64) -> (Vec<(u32, u32)>, Vec<f64>, Vec<f64>) {
        let mut rand = lcg(seed);
        let pairs = grid8(w, h);
        let weights: Vec<f64> = pairs.iter().map(|_| 0.1 + rand()).collect();
        let mut diag = vec![0.0; (w * h) as usize];
        for (&(i, j), &wt) in pairs.iter().zip(&weights) {
            diag[i as usize] += wt;
            diag[j as usize] += wt;
        }
        add_gauge_ridge(&mut diag);
        (pairs, weights, diag)
    }

    fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    #[test]
    fn two_half_sweeps_match_gauss_seidel_when_no_row_crosses_the_split() {
        // Two identical, unconnected 100 x 50 grids: the split falls between
        // them, no row reads across it, and the hybrid sweep is plain
        // Gauss-Seidel, bit for bit.
        let (p0, w0, d0) = random_grid(100, 50, 3);
        let n0 = d0.len() as u32;
        let mut pairs = p0.clone();
        pairs.extend(p0.iter().map(|&(i, j)| (i + n0, j + n0)));
        let weights = [w0.clone(), w0].concat();
        let diag = [d0.clone(), d0].concat();
        let a = Csr::from_pairs(diag, &pairs, &weights);
        let halves = Halves::new(&a).expect("large enough for two halves");
        assert_eq!(halves.split, n0 as usize);
        assert!(!halves.boundary.iter().any(|&b| b));
        let mut rand = lcg(5);
        let b: Vec<f64> = (0..a.n()).map(|_| rand() - 0.5).collect();
        for forward in [true, false] {
            let mut x_seq = vec![0.1; a.n()];
            let mut x_half = x_seq.clone();
            a.gauss_seidel(&b, &mut x_seq, forward);
            on_threads(2, || halves.gauss_seidel(&a, &b, &mut x_half, forward));
            assert_eq!(x_seq, x_half);
        }
    }

    #[test]
    fn two_half_multigrid_is_symmetric_and_the_same_on_one_and_two_threads() {
        // One connected 130 x 90 grid: the halves share a border.
        let (pairs, weights, diag) = random_grid(130, 90, 11);
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &weights,
            diag: &diag,
        };
        let n = diag.len();
        let mg = Multigrid::new(&sys, 0.0);
        let halves = mg.halves[0].as_ref().expect("the finest level is split");
        assert!(halves.boundary.iter().filter(|&&b| b).count() < 2 * 131 + 4);
        let mut rand = lcg(13);
        let r1: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        let r2: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        let apply = |r: &[f64]| {
            let mut z = vec![0.0; n];
            mg.apply(r, &mut z);
            z
        };
        let (z1, z2) = (apply(&r1), apply(&r2));
        // <M^-1 r1, r2> = <r1, M^-1 r2>: the backward sweeps are the forward
        // ones' transposes.
        let (a, b) = (dot(&z1, &r2), dot(&r1, &z2));
        assert!((a - b).abs() <= 1e-12 * a.abs().max(b.abs()), "{a} vs {b}");
        // Positive definite on these two vectors.
        assert!(dot(&z1, &r1) > 0.0 && dot(&z2, &r2) > 0.0);
        // CG with it: the same bits on one and on two threads, and solved.
        let mean = r1.iter().sum::<f64>() / n as f64;
        let rhs: Vec<f64> = r1.iter().map(|v| v - mean).collect();
        let solve = || {
            let mut x = vec![0.0; n];
            let (iters, ok) = mg_cg(&sys, &rhs, &mut x, 1e-10, 500);
            (x, iters, ok)
        };
        let (x1, it1, ok1) = on_threads(1, solve);
        let (x2, it2, ok2) = on_threads(2, solve);
        assert!(ok1 && ok2);
        assert!(it1 <= 40, "{it1} iterations");
        assert_eq!(it1, it2);
        assert_eq!(x1, x2);
        let rel = relative_residual(&sys, &x2, &rhs);
        assert!(rel <= 1e-10 * 1.0001, "relative residual {rel:.2e}");
    }

    #[test]
    fn galerkin_in_two_halves_equals_one_pass() {
        let (pairs, weights, diag) = random_grid(150, 120, 17);
        let a = Csr::from_pairs(diag, &pairs, &weights);
        let (agg, nc) = match_pairs(&a);
        assert!(nc >= PARALLEL_MG_ROWS / 2, "{nc} coarse rows: not split");
        let split = on_threads(2, || galerkin(&a, &agg, nc));
        // One pass over every coarse row.
        let (start, members) = aggregate_members(&agg, nc);
        let one = galerkin_rows(&a, &agg, &members, &start, 0..nc, nc);
        assert_eq!(split.ptr, one.ptr);
        assert_eq!(split.col, one.col);
        assert_eq!(split.val, one.val);
        assert_eq!(split.diag, one.diag);
    }
}
