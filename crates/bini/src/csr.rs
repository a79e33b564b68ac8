//! Symmetric sparse matrices in compressed rows: every assembled level of
//! the crate's one multigrid ([`crate::amg`]: the coarse levels of the exact
//! mode, every level of the continuous-components systems) and cc's Jacobi
//! CG systems, with the layout helpers they use. The sweeps and the Galerkin
//! product are in `amg`; cc's CG products (four-accumulator sums) in
//! `cc/graph.rs`.

use std::ops::Range;

/// A symmetric matrix `A` in compressed rows, its diagonal apart: row `i`'s
/// off-diagonal entries are `col[k]`, `val[k]` for `k` in [`Csr::row`]`(i)`,
/// and `val` holds `A`'s own entries (negative couplings `-w_ij` for a
/// weighted graph Laplacian `A = D - W`).
#[derive(Clone, Debug, Default)]
pub(crate) struct Csr {
    /// Row starts: row `i` is `ptr[i]..ptr[i + 1]` (`n + 1` entries).
    pub ptr: Vec<u32>,
    /// Column of each entry, below `n`, never the row's own.
    pub col: Vec<u32>,
    /// `a_ij` of each entry.
    pub val: Vec<f64>,
    /// `a_ii`.
    pub diag: Vec<f64>,
    /// The inverse diagonal the owner's smoother divides by (0 for a row it
    /// leaves alone; `amg` floors small diagonals first).
    pub inv_diag: Vec<f64>,
}

impl Csr {
    /// A matrix from its rows, with `inv_diag = 1 / diag` where the diagonal
    /// is positive and 0 elsewhere.
    pub fn new(ptr: Vec<u32>, col: Vec<u32>, val: Vec<f64>, diag: Vec<f64>) -> Self {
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

    /// `A = diag(d) - sum_pairs w (e_i e_j' + e_j e_i')` from unique pairs
    /// `(i, j)`, `i != j`, with weights `w`: each row's entries in the order
    /// of the pairs that reach it.
    pub fn from_pairs(diag: Vec<f64>, pairs: &[(u32, u32)], weights: &[f64]) -> Self {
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
                val[k] = -w;
                fill[a as usize] += 1;
            }
        }
        Csr::new(ptr, col, val, diag)
    }

    /// The number of unknowns.
    #[inline]
    pub fn n(&self) -> usize {
        self.diag.len()
    }

    /// The entries of row `i`.
    #[inline(always)]
    pub fn row(&self, i: usize) -> Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }

    /// Calls `f(j, a_ij)` for each off-diagonal entry of row `i`, in order.
    #[inline]
    pub fn each_in_row(&self, i: usize, f: &mut dyn FnMut(usize, f64)) {
        for k in self.row(i) {
            f(self.col[k] as usize, self.val[k]);
        }
    }

    /// The layout every unchecked kernel over this matrix relies on: `ptr`
    /// of `n + 1` monotone entries ending at the entry count, columns below
    /// `n`, one inverse diagonal per row.
    ///
    /// # Panics
    /// If any of it fails.
    pub fn assert_layout(&self) {
        let n = self.n();
        assert!(self.ptr.len() == n + 1 && self.ptr[0] == 0);
        assert!(self.ptr.windows(2).all(|p| p[0] <= p[1]));
        assert!(self.col.len() == self.val.len() && self.ptr[n] as usize == self.col.len());
        assert!(self.col.iter().all(|&c| (c as usize) < n));
        assert_eq!(self.inv_diag.len(), n);
    }

    /// `A` as a dense row-major `n x n` matrix (for tests).
    #[cfg(test)]
    pub fn to_dense(&self) -> Vec<f64> {
        let n = self.n();
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            m[i * n + i] += self.diag[i];
            self.each_in_row(i, &mut |j, v| m[i * n + j] += v);
        }
        m
    }
}

/// The members of each aggregate of a piecewise-constant prolongation, in
/// fine order: those of aggregate `c` are `members[start[c]..start[c + 1]]`
/// (unknowns without one, `agg[i] == u32::MAX`, are in none). Returns
/// (start, members).
pub(crate) fn aggregate_members(agg: &[u32], nc: usize) -> (Vec<u32>, Vec<u32>) {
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
    (start, members)
}

/// `P' A P` computed densely, `P` the piecewise-constant prolongation of
/// `agg` (unknowns with `u32::MAX` have no coarse counterpart): the tests'
/// independent check of the Galerkin product.
#[cfg(test)]
pub(crate) fn dense_galerkin(a: &[f64], n: usize, agg: &[u32], nc: usize) -> Vec<f64> {
    let mut c = vec![0.0; nc * nc];
    for i in 0..n {
        for j in 0..n {
            let (ci, cj) = (agg[i], agg[j]);
            if ci != u32::MAX && cj != u32::MAX {
                c[ci as usize * nc + cj as usize] += a[i * n + j];
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_pairs_gives_the_laplacian_and_its_inverse_diagonal() {
        // Path 0 - 1 - 2 (weights 2, 3), an isolated 3 with a zero diagonal.
        let a = Csr::from_pairs(vec![2.0, 5.0, 3.0, 0.0], &[(0, 1), (1, 2)], &[2.0, 3.0]);
        a.assert_layout();
        assert_eq!(a.ptr, vec![0, 1, 3, 4, 4]);
        assert_eq!(a.col, vec![1, 0, 2, 1]);
        assert_eq!(a.val, vec![-2.0, -2.0, -3.0, -3.0]);
        assert_eq!(a.inv_diag, vec![0.5, 0.2, 1.0 / 3.0, 0.0]);
        #[rustfmt::skip]
        let dense = vec![
            2.0, -2.0, 0.0, 0.0,
            -2.0, 5.0, -3.0, 0.0,
            0.0, -3.0, 3.0, 0.0,
            0.0, 0.0, 0.0, 0.0,
        ];
        assert_eq!(a.to_dense(), dense);
    }

    #[test]
    fn aggregate_members_lists_each_aggregate_in_fine_order() {
        let agg = [1, 0, u32::MAX, 1, 2, 0];
        let (start, members) = aggregate_members(&agg, 3);
        assert_eq!(start, vec![0, 2, 4, 5]);
        assert_eq!(members, vec![1, 5, 0, 3, 4]);
    }

    #[test]
    fn dense_galerkin_sums_blocks() {
        let a = Csr::from_pairs(vec![1.0, 2.0, 1.0], &[(0, 1), (1, 2)], &[1.0, 1.0]);
        // {0, 1} and {2}: [[1 + 2 - 2, -1], [-1, 1]].
        let c = dense_galerkin(&a.to_dense(), 3, &[0, 0, 1], 2);
        assert_eq!(c, vec![1.0, -1.0, -1.0, 1.0]);
    }
}
