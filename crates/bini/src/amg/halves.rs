//! Two-half (hybrid) Gauss-Seidel sweeps for the large coarse levels.
//!
//! A level of at least [`HALVES_MIN_ROWS`] unknowns is cut into two row halves
//! of about equal entries. Each half is swept in order, reading the other
//! half's values as they were before the sweep: a block-Jacobi step with
//! Gauss-Seidel inside each block. The backward sweep is the forward one's
//! transpose, so the cycle stays a symmetric preconditioner, and since the
//! level's matrix is a weighted Laplacian (`A = D - W`, `W >= 0`),
//! `M + M' - A = D + W_between` stays positive semi-definite, so the smoother
//! does not diverge. The halves are fixed by the matrix, not the thread count: one
//! thread gives the same bits as two. The sweeps fuse the residual as the
//! sequential ones do: contributions across the split are added after both
//! halves have run, from the few rows that have any.

use std::ops::Range;

use super::level::Rows;

/// Levels with at least this many unknowns are swept in two halves.
pub(super) const HALVES_MIN_ROWS: usize = 8192;

pub(super) struct Halves {
    /// Unknowns and entries of the matrix these halves were built from: the
    /// unchecked fast paths rely on `is_boundary` describing that matrix.
    n: usize,
    nnz: usize,
    /// First row of the second half.
    split: usize,
    /// Per row: some entry lies in the other half.
    is_boundary: Vec<bool>,
    /// The rows with `is_boundary`, in order.
    boundary: Vec<u32>,
    /// Per half, the other half's unknowns its rows read.
    halo: [Range<usize>; 2],
    /// Those unknowns' values before a backward sweep.
    old: [Vec<f64>; 2],
}

impl Halves {
    /// The halves of a level of `n` unknowns, or `None` below [`HALVES_MIN_ROWS`].
    pub fn new(m: &Rows<'_>, n: usize) -> Option<Self> {
        if n < HALVES_MIN_ROWS {
            return None;
        }
        let split = m.ptr.partition_point(|&p| p < m.ptr[n] / 2).clamp(1, n - 1);
        let mut is_boundary = vec![false; n];
        let mut boundary = Vec::new();
        let mut reach = [(usize::MAX, 0usize); 2];
        for (i, bi) in is_boundary.iter_mut().enumerate() {
            let h = usize::from(i >= split);
            for k in m.row(i) {
                let j = m.col[k] as usize;
                if (j >= split) != (h == 1) {
                    *bi = true;
                    reach[h] = (reach[h].0.min(j), reach[h].1.max(j + 1));
                }
            }
            if *bi {
                boundary.push(i as u32);
            }
        }
        let halo = reach.map(|(lo, hi)| if lo < hi { lo..hi } else { 0..0 });
        let old = [vec![0.0; halo[0].len()], vec![0.0; halo[1].len()]];
        Some(Self {
            n,
            nnz: m.ptr[n] as usize,
            split,
            is_boundary,
            boundary,
            halo,
            old,
        })
    }

    /// The number of rows that read across the split.
    #[cfg(test)]
    pub fn boundary_rows(&self) -> usize {
        self.boundary.len()
    }

    /// The sweeps' matrix is the one these halves describe (same size and
    /// entry count; only `galerkin` builds either, together).
    fn check(&self, m: &Rows<'_>, x: &[f64], r: &[f64]) {
        let n = self.n;
        assert!(x.len() == n && r.len() == n && m.ptr.len() == n + 1 && m.mid.len() == n);
        assert!(m.ptr[n] as usize == self.nnz && self.is_boundary.len() == n);
        assert!(m.b.len() == n && m.inv.len() == n && m.diag.len() == n);
    }

    /// A forward sweep from `x = 0`, then `r = b - A x` (as
    /// `Csr::forward_from_zero_and_residual`, per half).
    pub fn forward_from_zero_and_residual(
        &self,
        m: &Rows<'_>,
        x: &mut [f64],
        r: &mut [f64],
        parallel: bool,
    ) {
        self.check(m, x, r);
        let (n, s) = (x.len(), self.split);
        let (x0, x1) = x.split_at_mut(s);
        let (r0, r1) = r.split_at_mut(s);
        let first = || forward_half(m, 0..s, x0, r0, &self.is_boundary);
        let second = || forward_half(m, s..n, x1, r1, &self.is_boundary);
        join(parallel, first, second);
        // The couplings across the split: row i's lower entries j < s.
        for &i in &self.boundary {
            let i = i as usize;
            if i < s {
                continue;
            }
            for k in m.lower(i) {
                let j = m.col[k] as usize;
                if j < s {
                    r[i] -= m.val[k] * x[j];
                    r[j] -= m.val[k] * x[i];
                }
            }
        }
    }

    /// A backward sweep; with `residual`, then `r = b - A x` (as
    /// `Csr::backward_and_residual`, per half).
    pub fn backward(
        &mut self,
        m: &Rows<'_>,
        x: &mut [f64],
        r: &mut [f64],
        residual: bool,
        parallel: bool,
    ) {
        self.check(m, x, r);
        let (n, s) = (x.len(), self.split);
        for h in 0..2 {
            self.old[h].copy_from_slice(&x[self.halo[h].clone()]);
        }
        let (x0, x1) = x.split_at_mut(s);
        let (r0, r1) = r.split_at_mut(s);
        let this = &*self;
        let first = || {
            let halo = (&this.old[0][..], this.halo[0].start);
            backward_half(m, 0..s, x0, r0, halo, &this.is_boundary, residual)
        };
        let second = || {
            let halo = (&this.old[1][..], this.halo[1].start);
            backward_half(m, s..n, x1, r1, halo, &this.is_boundary, residual)
        };
        join(parallel, first, second);
        if residual {
            // Each half read the other's old values: subtract their change.
            for &i in &self.boundary {
                let i = i as usize;
                let h = usize::from(i >= s);
                let (old, start) = (&self.old[h], self.halo[h].start);
                for k in m.row(i) {
                    let j = m.col[k] as usize;
                    if (j >= s) != (h == 1) {
                        r[i] -= m.val[k] * (x[j] - old[j - start]);
                    }
                }
            }
        }
    }
}

fn join(parallel: bool, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
    if parallel {
        rayon::join(a, b);
    } else {
        a();
        b();
    }
}

/// `sum_k val[k] x[col[k] - off]` over `ks`.
///
/// # Safety
/// `ks` lies within `col`/`val`, and every `col[k]` of it is in
/// `off..off + x.len()`.
#[inline(always)]
unsafe fn own_dot(m: &Rows<'_>, ks: Range<usize>, x: &[f64], off: usize) -> f64 {
    let mut v = 0.0;
    for k in ks {
        // SAFETY: the caller's promise.
        unsafe {
            let j = *m.col.get_unchecked(k) as usize - off;
            v += *m.val.get_unchecked(k) * *x.get_unchecked(j);
        }
    }
    v
}

/// `r[col[k] - off] -= val[k] s` over `ks`.
///
/// # Safety
/// As [`own_dot`], with `r` for `x`.
#[inline(always)]
unsafe fn own_scatter(m: &Rows<'_>, ks: Range<usize>, r: &mut [f64], off: usize, s: f64) {
    for k in ks {
        // SAFETY: the caller's promise.
        unsafe {
            let j = *m.col.get_unchecked(k) as usize - off;
            *r.get_unchecked_mut(j) -= *m.val.get_unchecked(k) * s;
        }
    }
}

/// The forward sweep from zero over `rows` (values `x`, residuals `r`, both
/// starting at `rows.start`); entries in the other half count as zero and are
/// neither read nor scattered into.
fn forward_half(
    m: &Rows<'_>,
    rows: Range<usize>,
    x: &mut [f64],
    r: &mut [f64],
    is_boundary: &[bool],
) {
    let off = rows.start;
    assert!(x.len() == rows.len() && r.len() == rows.len());
    for i in rows {
        let (k0, k1) = (m.ptr[i] as usize, m.mid[i] as usize);
        // Lower entries are below i; in the second half they may lie in the first.
        let cross = is_boundary[i] && off > 0;
        if !is_boundary[i] {
            // SAFETY: every entry of a row that is not a boundary row lies in
            // its own half (`Halves::new`, built from this matrix), i.e. in
            // `off..off + x.len()`; `k0..k1` lies within col/val (`galerkin`).
            unsafe {
                let v = *m.b.get_unchecked(i) - own_dot(m, k0..k1, x, off);
                let xi = v * *m.inv.get_unchecked(i);
                *x.get_unchecked_mut(i - off) = xi;
                *r.get_unchecked_mut(i - off) = v - *m.diag.get_unchecked(i) * xi;
                own_scatter(m, k0..k1, r, off, xi);
            }
            continue;
        }
        let mut v = m.b[i];
        for k in k0..k1 {
            let j = m.col[k] as usize;
            if !cross || j >= off {
                v -= m.val[k] * x[j - off];
            }
        }
        let xi = v * m.inv[i];
        x[i - off] = xi;
        r[i - off] = v - m.diag[i] * xi;
        for k in k0..k1 {
            let j = m.col[k] as usize;
            if !cross || j >= off {
                r[j - off] -= m.val[k] * xi;
            }
        }
    }
}

/// The backward sweep over `rows`, reading the other half from `halo`
/// (values and first unknown); with `residual`, `r` gets each row's residual
/// except the other half's change, scattered within the half.
fn backward_half(
    m: &Rows<'_>,
    rows: Range<usize>,
    x: &mut [f64],
    r: &mut [f64],
    halo: (&[f64], usize),
    is_boundary: &[bool],
    residual: bool,
) {
    let (off, end) = (rows.start, rows.end);
    assert!(x.len() == rows.len() && r.len() == rows.len());
    let own = |j: usize| j >= off && j < end;
    for i in rows.rev() {
        let (k0, k1) = (m.ptr[i] as usize, m.ptr[i + 1] as usize);
        let cross = is_boundary[i];
        if !cross {
            // SAFETY: as in `forward_half`: all of this row's entries lie in
            // its own half.
            unsafe {
                let v = *m.b.get_unchecked(i) - own_dot(m, k0..k1, x, off);
                let xi = v * *m.inv.get_unchecked(i);
                if residual {
                    let delta = xi - *x.get_unchecked(i - off);
                    *r.get_unchecked_mut(i - off) = v - *m.diag.get_unchecked(i) * xi;
                    own_scatter(m, *m.mid.get_unchecked(i) as usize..k1, r, off, delta);
                }
                *x.get_unchecked_mut(i - off) = xi;
            }
            continue;
        }
        let mut v = m.b[i];
        for k in k0..k1 {
            let j = m.col[k] as usize;
            let xj = if !cross || own(j) {
                x[j - off]
            } else {
                halo.0[j - halo.1]
            };
            v -= m.val[k] * xj;
        }
        let xi = v * m.inv[i];
        if residual {
            let delta = xi - x[i - off];
            r[i - off] = v - m.diag[i] * xi;
            for k in m.mid[i] as usize..k1 {
                let j = m.col[k] as usize;
                if !cross || own(j) {
                    r[j - off] -= m.val[k] * delta;
                }
            }
        }
        x[i - off] = xi;
    }
}

#[cfg(test)]
mod tests {
    use super::super::coarsen::galerkin;
    use super::super::level::Level;
    use super::HALVES_MIN_ROWS;

    /// A w x h grid Laplacian with couplings spread over six orders of
    /// magnitude plus a small diagonal, as a level built by `galerkin` (one
    /// aggregate per node), and a deterministic pseudo-random vector.
    fn grid_level(w: usize, h: usize) -> (Level, impl Fn(usize) -> f64) {
        let hash = |i: usize| {
            let mut z = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5851_f42d;
            z ^= z >> 29;
            z = z.wrapping_mul(0xbf58_476d_1ce4_e5b9);
            ((z >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let weight = move |a: usize, b: usize| 10f64.powf(-6.0 * hash(a.min(b) * 7 + a.max(b)));
        let n = w * h;
        let row = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            let (x, y) = (i % w, i / w);
            for (ok, j) in [
                (x + 1 < w, i + 1),
                (x > 0, i.wrapping_sub(1)),
                (y + 1 < h, i + w),
                (y > 0, i.wrapping_sub(w)),
            ] {
                if ok {
                    f(j, -weight(i, j));
                }
            }
        };
        let diag: Vec<f64> = (0..n)
            .map(|i| {
                let mut d = 1e-3;
                row(i, &mut |_, v| d -= v);
                d
            })
            .collect();
        let agg: Vec<u32> = (0..n as u32).collect();
        (galerkin(n, &diag, &agg, n, row, None), hash)
    }

    fn residual(level: &Level) -> Vec<f64> {
        (0..level.n())
            .map(|i| {
                let mut v = level.b[i] - level.a.diag[i] * level.x[i];
                level.a.each_in_row(i, &mut |j, a| v -= a * level.x[j]);
                v
            })
            .collect()
    }

    fn assert_close(a: &[f64], b: &[f64], what: &str) {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            worst <= 1e-12 * scale,
            "{what}: off by {worst:e} of {scale:e}"
        );
    }

    /// The fused residuals of the two-half sweeps are `b - A x`, on one thread
    /// and on two with the same bits.
    #[test]
    fn two_half_sweeps_leave_the_true_residual_on_one_and_two_threads() {
        let (mut level, hash) = grid_level(120, 90);
        assert!(level.n() >= HALVES_MIN_ROWS && level.halves.is_some());
        let b: Vec<f64> = (0..level.n()).map(|i| hash(i + 1) - 0.5).collect();
        let x0: Vec<f64> = (0..level.n()).map(|i| hash(i + 99_999) - 0.5).collect();
        let mut runs = Vec::new();
        for parallel in [false, true] {
            level.parallel = parallel;
            level.b.copy_from_slice(&b);
            level.forward();
            assert_close(&level.r, &residual(&level), "forward from zero");
            let after_forward = (level.x.clone(), level.r.clone());
            level.x.copy_from_slice(&x0);
            level.backward(true);
            assert_close(&level.r, &residual(&level), "backward");
            runs.push((after_forward, level.x.clone(), level.r.clone()));
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (one, two) = (&runs[0], &runs[1]);
        assert_eq!(bits(&one.0 .0), bits(&two.0 .0));
        assert_eq!(bits(&one.0 .1), bits(&two.0 .1));
        assert_eq!(bits(&one.1), bits(&two.1));
        assert_eq!(bits(&one.2), bits(&two.2));
    }

    /// Two identical, unconnected 100 x 50 grids: the split falls between
    /// them, no row reads across it, and the two-half sweeps are the
    /// sequential ones, bit for bit, on one thread and on two.
    #[test]
    fn two_half_sweeps_are_gauss_seidel_when_no_row_crosses_the_split() {
        use super::super::coarsen::test_support::{grid_edges, laplacian_level, lcg};
        let (w, h) = (100, 50);
        let mut rand = lcg(3);
        let one = grid_edges(w, h, || 0.1 + rand());
        let n0 = w * h;
        let mut edges = one.clone();
        edges.extend(one.iter().map(|&(i, j, c)| (i + n0, j + n0, c)));
        let extra = |i: usize| 1e-3 * (1 + i % n0) as f64;
        let mut split = laplacian_level(2 * n0, &edges, extra);
        let mut seq = laplacian_level(2 * n0, &edges, extra);
        let halves = split.halves.as_ref().expect("large enough for two halves");
        assert_eq!((halves.split, halves.boundary.len()), (n0, 0));
        seq.halves = None;
        let mut rand = lcg(5);
        let b: Vec<f64> = (0..2 * n0).map(|_| rand() - 0.5).collect();
        let x0: Vec<f64> = (0..2 * n0).map(|_| rand() - 0.5).collect();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let run = |level: &mut Level| {
            level.b.copy_from_slice(&b);
            level.forward();
            let after_forward = (bits(&level.x), bits(&level.r));
            level.x.copy_from_slice(&x0);
            level.backward(true);
            (after_forward, bits(&level.x), bits(&level.r))
        };
        let want = run(&mut seq);
        split.parallel = true;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        assert!(pool.install(|| run(&mut split)) == want);
    }

    /// `|v'F u - u'B v|` relative, for the forward (F) and backward (B)
    /// sweeps from zero of `level`.
    pub(super) fn transpose_gap(level: &mut Level, u: &[f64], v: &[f64]) -> f64 {
        level.b.copy_from_slice(u);
        level.forward();
        let fu = level.x.clone();
        level.b.copy_from_slice(v);
        level.x.fill(0.0);
        level.backward(false);
        let bv = level.x.clone();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (left, right) = (dot(v, &fu), dot(u, &bv));
        (left - right).abs() / left.abs().max(right.abs()).max(f64::MIN_POSITIVE)
    }

    /// The backward two-half sweep from zero is the transpose of the forward
    /// one, so the cycle stays a symmetric preconditioner: `v'F u = u'B v`.
    #[test]
    fn the_backward_two_half_sweep_is_the_forward_ones_transpose() {
        let (mut level, hash) = grid_level(120, 90);
        let n = level.n();
        let u: Vec<f64> = (0..n).map(|i| hash(i + 7) - 0.5).collect();
        let v: Vec<f64> = (0..n).map(|i| hash(i + 50_007) - 0.5).collect();
        let gap = transpose_gap(&mut level, &u, &v);
        assert!(gap <= 1e-10, "v'Fu and u'Bv differ by {gap:e} relative");
    }
}

/// Harder layouts for the two-half sweeps: long-range couplings (thousands of
/// boundary rows), empty rows, floored diagonals, splits at 1 and n - 1, no
/// entries at all, every row a boundary row. Each is checked against a
/// separately written block-Jacobi / Gauss-Seidel, row by row for the
/// residual, for the same bits on one thread and two, and for `v'Fu = u'Bv`.
#[cfg(test)]
mod layout_tests {
    use super::super::coarsen::galerkin;
    use super::super::level::Level;

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
        }
        fn idx(&mut self, n: usize) -> usize {
            ((self.next() * n as f64) as usize).min(n - 1)
        }
    }

    /// Level from an undirected edge list (i, j, w>0): a_ij = -w.
    fn level_from(n: usize, edges: &[(usize, usize, f64)], extra: &dyn Fn(usize) -> f64) -> Level {
        let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for &(i, j, w) in edges {
            if i != j {
                adj[i].push((j, -w));
                adj[j].push((i, -w));
            }
        }
        let diag: Vec<f64> = (0..n)
            .map(|i| extra(i) + adj[i].iter().map(|e| -e.1).sum::<f64>())
            .collect();
        let agg: Vec<u32> = (0..n as u32).collect();
        let row = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            for &(j, v) in &adj[i] {
                f(j, v)
            }
        };
        galerkin(n, &diag, &agg, n, row, None)
    }

    fn check_rows(level: &Level, what: &str) {
        let mut worst = 0.0f64;
        for i in 0..level.n() {
            let mut v = level.b[i] - level.a.diag[i] * level.x[i];
            let mut scale = level.b[i].abs() + (level.a.diag[i] * level.x[i]).abs();
            level.a.each_in_row(i, &mut |j, a| {
                v -= a * level.x[j];
                scale += (a * level.x[j]).abs();
            });
            let e = (level.r[i] - v).abs() / scale.max(1e-300);
            worst = worst.max(e);
        }
        assert!(worst < 1e-12, "{what}: worst row error {worst:e}");
    }

    fn reference_forward(level: &Level, s: usize) -> Vec<f64> {
        let n = level.n();
        let mut x = vec![0.0; n];
        for i in 0..n {
            let mut v = level.b[i];
            for k in level.a.ptr[i] as usize..level.mid[i] as usize {
                let j = level.a.col[k] as usize;
                if (j >= s) == (i >= s) {
                    v -= level.a.val[k] * x[j];
                }
            }
            x[i] = v * level.a.inv_diag[i];
        }
        x
    }

    fn reference_backward(level: &Level, s: usize, x0: &[f64]) -> Vec<f64> {
        let n = level.n();
        let mut x = x0.to_vec();
        for i in (0..n).rev() {
            let mut v = level.b[i];
            for k in level.a.row(i) {
                let j = level.a.col[k] as usize;
                v -= level.a.val[k] * if (j >= s) == (i >= s) { x[j] } else { x0[j] };
            }
            x[i] = v * level.a.inv_diag[i];
        }
        x
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        let w = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1e-300))
            .fold(0.0f64, f64::max);
        w < 1e-9
    }

    fn exercise(mut level: Level, name: &str, rng: &mut Lcg) {
        let n = level.n();
        let s = level.halves.as_ref().expect("halves").split;
        let nb = level.halves.as_ref().unwrap().boundary.len();
        let floored = (0..n)
            .filter(|&i| level.a.inv_diag[i] * level.a.diag[i] != 1.0)
            .count();
        println!(
            "{name}: n {n}, split {s}, {nb} boundary rows, {floored} rows where inv_diag * diag != 1"
        );
        let b: Vec<f64> = (0..n).map(|_| rng.next() - 0.5).collect();
        let x0: Vec<f64> = (0..n).map(|_| rng.next() - 0.5).collect();
        let mut bits = Vec::new();
        for parallel in [false, true] {
            level.parallel = parallel;
            level.b.copy_from_slice(&b);
            level.x.fill(f64::NAN); // forward must not read old x
            level.r.fill(f64::NAN);
            level.forward();
            let xr = reference_forward(&level, s);
            assert!(
                close(&level.x, &xr),
                "{name}: forward x against the block sweep"
            );
            check_rows(&level, &format!("{name} forward p={parallel}"));
            let fwd = (level.x.clone(), level.r.clone());
            level.x.copy_from_slice(&x0);
            level.r.fill(f64::NAN);
            level.backward(true);
            let xr = reference_backward(&level, s, &x0);
            assert!(close(&level.x, &xr), "{name}: backward x");
            check_rows(&level, &format!("{name} backward p={parallel}"));
            level.x.copy_from_slice(&x0);
            level.backward(false);
            assert!(close(&level.x, &xr), "{name}: backward(false) x");
            bits.push((fwd, xr));
        }
        let eq = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            eq(&bits[0].0 .0, &bits[1].0 .0)
                && eq(&bits[0].0 .1, &bits[1].0 .1)
                && eq(&bits[0].1, &bits[1].1)
        );
        // transpose
        let u: Vec<f64> = (0..n).map(|_| rng.next() - 0.5).collect();
        let v: Vec<f64> = (0..n).map(|_| rng.next() - 0.5).collect();
        let gap = super::tests::transpose_gap(&mut level, &u, &v);
        assert!(
            gap < 1e-10,
            "{name}: v'Fu and u'Bv differ by {gap:e} relative"
        );
    }

    fn random_edges(n: usize, long: usize, rng: &mut Lcg) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 0..n - 1 {
            if i % 97 != 5 {
                e.push((i, i + 1, 10f64.powf(-6.0 * rng.next())));
            }
        }
        for _ in 0..long {
            let (i, j) = (rng.idx(n), rng.idx(n));
            e.push((i, j, 10f64.powf(-6.0 * rng.next())));
        }
        e
    }

    #[test]
    fn long_range_couplings_empty_rows_and_floored_diagonals() {
        let mut rng = Lcg(12345);
        let n = 10_000;
        let mut e = random_edges(n, 3000, &mut rng);
        // isolate some nodes (empty rows), cut some off with 1e-30 couplings (floored diag)
        let isolated: Vec<bool> = (0..n).map(|i| i % 501 == 3).collect();
        let tiny: Vec<bool> = (0..n).map(|i| i % 333 == 7).collect();
        e.retain(|&(i, j, _)| !isolated[i] && !isolated[j] && !tiny[i] && !tiny[j]);
        for i in 0..n {
            if tiny[i] {
                e.push((i, (i + 5000) % n, 1e-30));
                e.push((i, (i + 1) % n, 1e-31));
            }
        }
        let level = level_from(n, &e, &|i| if isolated[i] { 0.0 } else { 1e-9 });
        exercise(level, "random", &mut rng);
    }

    #[test]
    fn splits_at_the_ends_no_entries_and_all_boundary_rows() {
        let mut rng = Lcg(777);
        let n = 9000;
        let star0: Vec<_> = (1..n).map(|j| (0, j, 1.0 + rng.next())).collect();
        exercise(level_from(n, &star0, &|_| 1e-3), "star0", &mut rng);
        let starn: Vec<_> = (0..n - 1).map(|j| (n - 1, j, 1.0 + rng.next())).collect();
        exercise(level_from(n, &starn, &|_| 1e-3), "starN", &mut rng);
        exercise(level_from(n, &[], &|i| (i % 3) as f64), "empty", &mut rng);
        let bip: Vec<_> = (0..n / 2)
            .flat_map(|i| [(i, i + n / 2, 1.0), (i, n - 1 - i, 0.5)])
            .collect();
        exercise(level_from(n, &bip, &|_| 0.0), "bipartite", &mut rng);
    }
}
