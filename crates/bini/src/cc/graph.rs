//! Graph helpers for continuous-components integration: union-find, and CG
//! on a weighted graph Laplacian, Jacobi- or multigrid-preconditioned.

use crate::pcg::{self, CgWork, Operator};

/// Disjoint sets with path halving and union by size.
pub(crate) struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = self.parent[x as usize];
        }
        x
    }

    /// Joins the sets of `a` and `b`; true when they were different.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        true
    }

    /// Dense labels `0..count` per element, in order of first appearance.
    pub fn labels(&mut self) -> (Vec<u32>, usize) {
        let n = self.parent.len();
        let mut root_label = vec![u32::MAX; n];
        let mut labels = vec![0u32; n];
        let mut count = 0u32;
        for i in 0..n {
            let r = self.find(i as u32) as usize;
            if root_label[r] == u32::MAX {
                root_label[r] = count;
                count += 1;
            }
            labels[i] = root_label[r];
        }
        (labels, count as usize)
    }
}

/// A symmetric matrix `A = diag - sum_pairs w (e_i e_j' + e_j e_i')`: a
/// weighted graph Laplacian plus whatever the caller adds on the diagonal.
pub(crate) struct GraphSystem<'a> {
    pub pairs: &'a [(u32, u32)],
    pub weights: &'a [f64],
    pub diag: &'a [f64],
}

impl GraphSystem<'_> {
    /// `y = A x` (the tests' independent check of the solvers).
    #[cfg(test)]
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for ((yi, &d), &xi) in y.iter_mut().zip(self.diag).zip(x) {
            *yi = d * xi;
        }
        for (&(i, j), &w) in self.pairs.iter().zip(self.weights) {
            let (i, j) = (i as usize, j as usize);
            y[i] -= w * x[j];
            y[j] -= w * x[i];
        }
    }
}

/// Scales a system's diagonal by `1 + 1e-12`: the tiny ridge that every cc
/// solve adds so that each connected part of a Laplacian keeps a determined
/// gauge.
pub(crate) fn add_gauge_ridge(diag: &mut [f64]) {
    for d in diag {
        *d *= 1.0 + 1e-12;
    }
}

/// Jacobi-preconditioned CG for `A x = b` from the given `x`, until
/// `|b - A x| <= tol |b|` or `max_iter`, on the fused, chunked engine of
/// [`crate::pcg`] over the system in compressed rows (two threads from
/// [`PARALLEL_ROWS`] unknowns; the result is the same for any thread count).
/// Rows with a zero diagonal (isolated unknowns, whose right-hand side is
/// zero) are left alone. A singular but consistent system (a Laplacian
/// whose right-hand side sums to zero per connected part) converges as well.
/// Returns (iterations, converged).
pub(crate) fn cg(
    a: &GraphSystem<'_>,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> (usize, bool) {
    let n = b.len();
    let inv: Vec<f64> = a
        .diag
        .iter()
        .map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 })
        .collect();
    let op = CsrOp::new(Csr::from_pairs(a.diag.to_vec(), a.pairs, a.weights));
    let threads = if n >= PARALLEL_ROWS {
        std::thread::available_parallelism().map_or(1, |v| v.get().min(2))
    } else {
        1
    };
    let mut work = CgWork::new(n);
    let info = pcg::solve(&op, &inv, b, x, tol, max_iter, threads, &mut work);
    (info.iterations, info.converged)
}

/// Rows per chunk of the compressed-row CG (the unit of its fixed-order sums).
const CHUNK_ROWS: usize = 1024;
/// Systems from this many unknowns are solved on two threads.
pub(crate) const PARALLEL_ROWS: usize = 1024;

/// A [`Csr`] cut into chunks of `rows` rows for [`pcg::solve`].
struct CsrOp {
    csr: Csr,
    rows: usize,
    /// The column indices as `u16` when every one fits (systems of up to
    /// 65,536 unknowns): the CG streams the whole matrix every iteration,
    /// and 10 bytes per entry instead of 12 is that much less traffic. The
    /// same products in the same order, so the same bits.
    col16: Option<Vec<u16>>,
}

impl CsrOp {
    fn new(csr: Csr) -> Self {
        let col16 = (csr.n() <= 1 << 16).then(|| csr.col.iter().map(|&c| c as u16).collect());
        Self {
            csr,
            rows: CHUNK_ROWS,
            col16,
        }
    }
}

impl Operator for CsrOp {
    fn chunk_count(&self) -> usize {
        self.csr.n().div_ceil(self.rows)
    }
    fn chunk(&self, c: usize) -> (usize, usize) {
        (c * self.rows, ((c + 1) * self.rows).min(self.csr.n()))
    }
    #[inline]
    fn apply_dot(&self, c: usize, x: &[f64], y: &mut [f64]) -> f64 {
        let (a, b) = self.chunk(c);
        let m = &self.csr;
        assert!(x.len() >= m.n());
        let mut dot = 0.0;
        match &self.col16 {
            Some(col16) => {
                for (i, yi) in (a..b).zip(y.iter_mut()) {
                    let r = m.row(i);
                    let s = m.diag[i] * x[i] - row_dot(&col16[r.clone()], &m.val[r], x);
                    *yi = s;
                    dot += x[i] * s;
                }
            }
            None => {
                for (i, yi) in (a..b).zip(y.iter_mut()) {
                    let s = m.diag[i] * x[i] - m.row_dot(i, x);
                    *yi = s;
                    dot += x[i] * s;
                }
            }
        }
        dot
    }
}

/// CG preconditioned by [`Multigrid`], as [`cg`] otherwise.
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
    let active = |i: usize| a.diag[i] > 0.0;
    let mut r = vec![0.0; n];
    a.apply(x, &mut r);
    for (i, (ri, &bi)) in r.iter_mut().zip(b).enumerate() {
        *ri = if active(i) { bi - *ri } else { 0.0 };
    }
    let b_norm = (0..n)
        .filter(|&i| active(i))
        .map(|i| b[i] * b[i])
        .sum::<f64>()
        .sqrt();
    let target = tol * b_norm;
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    if rr.sqrt() <= target || b_norm == 0.0 {
        return (0, true);
    }
    let mut z = vec![0.0; n];
    precondition(&r, &mut z);
    let mut p = z.clone();
    let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
    let mut q = vec![0.0; n];
    for it in 1..=max_iter {
        a.apply(&p, &mut q);
        let pq: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
        if pq <= 0.0 || !pq.is_finite() {
            return (it, rr.sqrt() <= target);
        }
        let alpha = rz / pq;
        rr = 0.0;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
            rr += r[i] * r[i];
        }
        if rr.sqrt() <= target {
            return (it, true);
        }
        precondition(&r, &mut z);
        let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    (max_iter, false)
}

/// A symmetric matrix `A = diag(d) - W` in compressed rows: `W` holds the
/// (positive) edge weights, both triangles.
struct Csr {
    ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
    diag: Vec<f64>,
    /// `1 / diag`, 0 where the diagonal is not positive (rows the smoother
    /// leaves alone).
    inv_diag: Vec<f64>,
}

impl Csr {
    fn new(ptr: Vec<u32>, col: Vec<u32>, val: Vec<f64>, diag: Vec<f64>) -> Self {
        let inv_diag = diag
            .iter()
            .map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 })
            .collect();
        Csr {
            ptr,
            col,
            val,
            diag,
            inv_diag,
        }
    }

    /// From unique pairs `(i, j)`, `i != j`, with weights.
    fn from_pairs(diag: Vec<f64>, pairs: &[(u32, u32)], weights: &[f64]) -> Self {
        let n = diag.len();
        let mut count = vec![0u32; n + 1];
        for &(i, j) in pairs {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let ptr = count.clone();
        let mut fill = count;
        let m = ptr[n] as usize;
        let (mut col, mut val) = (vec![0u32; m], vec![0.0; m]);
        for (&(i, j), &w) in pairs.iter().zip(weights) {
            for (a, b) in [(i, j), (j, i)] {
                let k = fill[a as usize] as usize;
                col[k] = b;
                val[k] = w;
                fill[a as usize] += 1;
            }
        }
        Csr::new(ptr, col, val, diag)
    }

    fn n(&self) -> usize {
        self.diag.len()
    }

    fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }

    /// One Gauss-Seidel sweep, forward or backward.
    fn gauss_seidel(&self, b: &[f64], x: &mut [f64], forward: bool) {
        let n = self.n();
        assert_eq!(x.len(), n);
        for t in 0..n {
            let i = if forward { t } else { n - 1 - t };
            let m = self.inv_diag[i];
            if m == 0.0 {
                continue;
            }
            x[i] = (b[i] + self.row_dot(i, x)) * m;
        }
    }

    /// `bc = P' (b - A x)` for the aggregates `agg`, without storing the
    /// fine residual.
    fn restrict_residual(&self, b: &[f64], x: &[f64], agg: &[u32], bc: &mut [f64]) {
        assert_eq!(x.len(), self.n());
        bc.iter_mut().for_each(|v| *v = 0.0);
        for (i, &c) in agg.iter().enumerate() {
            if c != u32::MAX {
                bc[c as usize] += b[i] - self.diag[i] * x[i] + self.row_dot(i, x);
            }
        }
    }

    /// `sum_k val_k x[col_k]` over row `i`; `x` must have at least `n`
    /// entries (every caller asserts it).
    #[inline(always)]
    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let r = self.row(i);
        row_dot(&self.col[r.clone()], &self.val[r], x)
    }

    /// `y = A x`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n());
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = self.diag[i] * x[i] - self.row_dot(i, x);
        }
    }

    fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        assert_eq!(x.len(), self.n());
        for i in 0..self.n() {
            r[i] = b[i] - self.diag[i] * x[i] + self.row_dot(i, x);
        }
    }
}

/// A column index of a [`Csr`] row, stored as `u32` or `u16`.
trait ColumnIndex: Copy {
    fn index(self) -> usize;
}

impl ColumnIndex for u32 {
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }
}

impl ColumnIndex for u16 {
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }
}

/// `sum_k vals_k x[cols_k]` over one row; every column index must be below
/// `x.len()`. Four accumulators break the chain of dependent additions (rows
/// hold about eight entries).
#[inline(always)]
fn row_dot<C: ColumnIndex>(cols: &[C], vals: &[f64], x: &[f64]) -> f64 {
    // SAFETY (all gathers below): column indices are < n <= x.len() by
    // construction (the callers assert x.len() >= n).
    let g = |j: C| unsafe { *x.get_unchecked(j.index()) };
    let mut acc = [0.0f64; 4];
    let mut cc = cols.chunks_exact(4);
    let mut vc = vals.chunks_exact(4);
    for (c4, v4) in (&mut cc).zip(&mut vc) {
        for l in 0..4 {
            acc[l] += v4[l] * g(c4[l]);
        }
    }
    for (&j, &w) in cc.remainder().iter().zip(vc.remainder()) {
        acc[0] += w * g(j);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Pairwise-aggregation multigrid for graph Laplacians (plus diagonal), used
/// as a symmetric preconditioner: one V-cycle with a forward Gauss-Seidel
/// sweep before and a backward one after the coarse correction.
pub(crate) struct Multigrid {
    levels: Vec<Csr>,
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
        let mut levels = vec![Csr::from_pairs(a.diag.to_vec(), a.pairs, a.weights)];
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
        let Some((next, rest)) = work.split_first_mut() else {
            for _ in 0..8 {
                a.gauss_seidel(b, x, true);
                a.gauss_seidel(b, x, false);
            }
            return;
        };
        a.gauss_seidel(b, x, true);
        let agg = &self.aggregates[l];
        a.restrict_residual(b, x, agg, &mut next.b);
        next.x.iter_mut().for_each(|v| *v = 0.0);
        self.cycle(l + 1, &next.b, &mut next.x, rest);
        if !rest.is_empty() {
            // Second coarse visit (W-cycle) on the coarse residual.
            self.levels[l + 1].residual(&next.b, &next.x, &mut next.r);
            next.d.iter_mut().for_each(|v| *v = 0.0);
            self.cycle(l + 1, &next.r, &mut next.d, rest);
            for (x, d) in next.x.iter_mut().zip(&next.d) {
                *x += d;
            }
        }
        for (xi, &c) in x.iter_mut().zip(agg) {
            if c != u32::MAX {
                *xi += next.x[c as usize];
            }
        }
        a.gauss_seidel(b, x, false);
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
            if agg[j] == u32::MAX && j != i && a.val[k] > best.0 {
                best = (a.val[k], j);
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
            if a.val[k] > best.0 {
                best = (a.val[k], agg[a.col[k] as usize]);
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
        a.val[k] > 0.0 && a.val[k] >= theta * (a.diag[i] * a.diag[a.col[k] as usize]).sqrt()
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
            if c != u32::MAX && strong(i, k) && a.val[k] > best.0 {
                best = (a.val[k], c);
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
    // Members of each aggregate, in fine order.
    let mut start = vec![0u32; nc + 1];
    for &c in agg.iter().filter(|&&c| c != u32::MAX) {
        start[c as usize + 1] += 1;
    }
    for c in 0..nc {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut members = vec![0u32; start[nc] as usize];
    for (i, &c) in agg.iter().enumerate() {
        if c != u32::MAX {
            members[next[c as usize] as usize] = i as u32;
            next[c as usize] += 1;
        }
    }
    let mut diag = vec![0.0; nc];
    let mut ptr = Vec::with_capacity(nc + 1);
    ptr.push(0u32);
    let mut col: Vec<u32> = Vec::with_capacity(a.col.len() / 2);
    let mut val: Vec<f64> = Vec::with_capacity(a.col.len() / 2);
    let mut slot = vec![u32::MAX; nc];
    let mut row: Vec<(u32, f64)> = Vec::new();
    for ci in 0..nc {
        let mut d = 0.0;
        row.clear();
        for &i in &members[start[ci] as usize..start[ci + 1] as usize] {
            let i = i as usize;
            d += a.diag[i];
            for k in a.row(i) {
                let cj = agg[a.col[k] as usize];
                let w = a.val[k];
                if cj == u32::MAX {
                    // Left to the smoother (no coarse counterpart).
                    continue;
                }
                if cj as usize == ci {
                    d -= w;
                } else if slot[cj as usize] == u32::MAX {
                    slot[cj as usize] = row.len() as u32;
                    row.push((cj, w));
                } else {
                    row[slot[cj as usize] as usize].1 += w;
                }
            }
        }
        row.sort_unstable_by_key(|e| e.0);
        for &(cj, w) in &row {
            slot[cj as usize] = u32::MAX;
            col.push(cj);
            val.push(w);
        }
        ptr.push(col.len() as u32);
        // Round-off can leave a tiny negative diagonal on a pure-Laplacian block.
        diag[ci] = d.max(0.0);
    }
    Csr::new(ptr, col, val, diag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_find_labels() {
        let mut uf = UnionFind::new(6);
        assert!(uf.union(0, 2));
        assert!(uf.union(4, 2));
        assert!(!uf.union(0, 4));
        assert!(uf.union(1, 5));
        let (labels, count) = uf.labels();
        assert_eq!(count, 3);
        assert_eq!(labels, vec![0, 1, 0, 2, 0, 1]);
    }

    #[test]
    fn cg_solves_a_path_laplacian_up_to_its_gauge() {
        // Path 0-1-2-3 with x_i - x_{i+1} = c_i, least squares; exact solution
        // x = (3, 2, 0, -1) up to a constant for c = (1, 2, 1).
        let pairs = [(0, 1), (1, 2), (2, 3)];
        let w = [1.0; 3];
        let c = [1.0, 2.0, 1.0];
        let mut diag = vec![0.0; 4];
        let mut b = vec![0.0; 4];
        for (&(i, j), &ci) in pairs.iter().zip(&c) {
            diag[i as usize] += 1.0;
            diag[j as usize] += 1.0;
            b[i as usize] += ci;
            b[j as usize] -= ci;
        }
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &w,
            diag: &diag,
        };
        let mut x = vec![0.0; 4];
        let (_, ok) = cg(&sys, &b, &mut x, 1e-12, 100);
        assert!(ok);
        for (&(i, j), &ci) in pairs.iter().zip(&c) {
            assert!((x[i as usize] - x[j as usize] - ci).abs() < 1e-9);
        }
    }

    #[test]
    fn chunked_jacobi_cg_is_the_same_on_one_and_two_threads() {
        // A 100 x 60 4-connected grid Laplacian with varying weights and a
        // small ridge: several chunks, so two threads split the passes.
        let (w, h) = (100u32, 60u32);
        let mut pairs = Vec::new();
        for r in 0..h {
            for c in 0..w {
                let i = r * w + c;
                if c + 1 < w {
                    pairs.push((i, i + 1));
                }
                if r + 1 < h {
                    pairs.push((i, i + w));
                }
            }
        }
        let n = (w * h) as usize;
        let weights: Vec<f64> = (0..pairs.len())
            .map(|k| 0.5 + ((k * 37) % 11) as f64 / 7.0)
            .collect();
        let mut diag = vec![1e-3; n];
        for (&(i, j), &wt) in pairs.iter().zip(&weights) {
            diag[i as usize] += wt;
            diag[j as usize] += wt;
        }
        let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 17) as f64 - 8.0).collect();
        let inv: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
        let op = CsrOp::new(Csr::from_pairs(diag.clone(), &pairs, &weights));
        assert!(op.chunk_count() > 2);
        let solve = |threads| {
            let mut x = vec![0.0; n];
            let info = pcg::solve(
                &op,
                &inv,
                &b,
                &mut x,
                1e-10,
                5000,
                threads,
                &mut CgWork::new(n),
            );
            assert!(info.converged);
            (x, info.iterations)
        };
        let (x1, it1) = solve(1);
        let (x2, it2) = solve(2);
        assert_eq!(it1, it2);
        assert!(x1.iter().zip(&x2).all(|(a, b)| a.to_bits() == b.to_bits()));
        // And it solves the system.
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &weights,
            diag: &diag,
        };
        let rel = relative_residual(&sys, &x1, &b);
        assert!(rel <= 1e-9 * 1.0001, "relative residual {rel:.2e}");
    }

    /// `|A x - b| / |b|`.
    fn relative_residual(sys: &GraphSystem<'_>, x: &[f64], b: &[f64]) -> f64 {
        let mut ax = vec![0.0; x.len()];
        sys.apply(x, &mut ax);
        let res = ax
            .iter()
            .zip(b)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        res / b.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// A deterministic uniform generator on [0, 1).
    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The pairs of an 8-connected `w x h` grid, row-major ids.
    fn grid8(w: u32, h: u32) -> Vec<(u32, u32)> {
        let id = |c: u32, r: u32| r * w + c;
        let mut pairs = Vec::new();
        for r in 0..h {
            for c in 0..w {
                for (dc, dr) in [(1i32, 0i32), (1, 1), (0, 1), (-1, 1)] {
                    let (c2, r2) = (c as i32 + dc, r as i32 + dr);
                    if c2 >= 0 && c2 < w as i32 && r2 < h as i32 {
                        pairs.push((id(c, r), id(c2 as u32, r2 as u32)));
                    }
                }
            }
        }
        pairs
    }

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
