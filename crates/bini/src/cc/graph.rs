//! Graph helpers for continuous-components integration: the weighted graph
//! Laplacian in compressed rows, and Jacobi CG on it (the multigrid CG is
//! in [`super::multigrid`]).

use rayon::prelude::*;

pub(crate) use crate::csr::Csr;
use crate::pcg::{self, CgWork, Operator};

/// Rows per task of the two-thread vector work, and the fixed chunk of its
/// sums (the same result on any number of threads).
pub(super) const VEC_CHUNK: usize = 4096;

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
    pub(super) fn apply(&self, x: &[f64], y: &mut [f64]) {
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
        *d = gauge_ridge(*d);
    }
}

/// One diagonal entry with the gauge ridge of [`add_gauge_ridge`].
#[inline]
pub(crate) fn gauge_ridge(d: f64) -> f64 {
    d * (1.0 + 1e-12)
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
                    let s = m.diag[i] * x[i] + row_dot(&col16[r.clone()], &m.val[r], x);
                    *yi = s;
                    dot += x[i] * s;
                }
            }
            None => {
                for (i, yi) in (a..b).zip(y.iter_mut()) {
                    let s = m.diag[i] * x[i] + m.row_dot(i, x);
                    *yi = s;
                    dot += x[i] * s;
                }
            }
        }
        dot
    }
}

/// The continuous-components kernels on the shared matrix type: the
/// products of its CGs over the four-accumulator [`row_dot`] (`val`
/// holds `A`'s entries, `-w` per pair).
impl Csr {
    /// `sum_k val_k x[col_k]` over row `i`; `x` must have at least `n`
    /// entries (every caller asserts it).
    #[inline(always)]
    pub(super) fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let r = self.row(i);
        row_dot(&self.col[r.clone()], &self.val[r], x)
    }

    /// `y = A x`.
    pub(super) fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n());
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = self.diag[i] * x[i] + self.row_dot(i, x);
        }
    }

    /// [`Csr::apply`] in chunks of rows on the thread pool (the same values).
    pub(super) fn apply_parallel(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n());
        y.par_chunks_mut(VEC_CHUNK).enumerate().for_each(|(c, yc)| {
            let start = c * VEC_CHUNK;
            for (k, yi) in yc.iter_mut().enumerate() {
                let i = start + k;
                *yi = self.diag[i] * x[i] + self.row_dot(i, x);
            }
        });
    }
}

/// A column index of a [`Csr`] row, stored as `u32` or `u16`.
pub(super) trait ColumnIndex: Copy {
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
    row_dot_from(cols, vals, x, 0)
}

/// [`row_dot`] over a slice `x` that starts at unknown `offset`: every column
/// index `j` must satisfy `offset <= j < offset + x.len()`.
#[inline(always)]
fn row_dot_from<C: ColumnIndex>(cols: &[C], vals: &[f64], x: &[f64], offset: usize) -> f64 {
    // SAFETY (all gathers below): column indices are in
    // `offset..offset + x.len()` by construction (the callers assert
    // x.len() >= n for offset 0).
    let g = |j: C| unsafe { *x.get_unchecked(j.index() - offset) };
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

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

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
}

/// Helpers shared by the graph and multigrid tests.
#[cfg(test)]
pub(super) mod test_support {
    use super::GraphSystem;

    /// `|A x - b| / |b|`.
    pub(crate) fn relative_residual(sys: &GraphSystem<'_>, x: &[f64], b: &[f64]) -> f64 {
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
    pub(crate) fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The pairs of an 8-connected `w x h` grid, row-major ids.
    pub(crate) fn grid8(w: u32, h: u32) -> Vec<(u32, u32)> {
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
}
