//! A coarse level of the multigrid: its matrix with each row's lower
//! entries first, the cycle's vectors, and the Gauss-Seidel sweeps with
//! their fused residuals (sequential or in two halves, [`super::halves`]).

use super::halves::Halves;
use crate::csr::Csr;

/// A coarse level: its matrix (inverse diagonal floored by [`DIAG_FLOOR`]),
/// each row holding its lower entries (column < row) first, then its upper
/// ones: `ptr[i]..mid[i]` and `mid[i]..ptr[i + 1]`; and the cycle's vectors.
pub(super) struct Level {
    pub(super) a: Csr,
    pub(super) mid: Vec<u32>,
    /// Aggregate (on the next level) of each unknown; empty on the coarsest.
    pub(super) agg: Vec<u32>,
    /// Some unknowns have no aggregate (`agg[i] == UNSET`: left to the
    /// smoother).
    pub(super) partial: bool,
    pub(super) x: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) r: Vec<f64>,
    pub(super) saved: Vec<f64>,
    pub(super) saved_b: Vec<f64>,
    /// The two halves of the sweeps on a large level ([`halves`]).
    pub(super) halves: Option<Halves>,
    /// Run the two halves side by side.
    pub(super) parallel: bool,
}

/// A level's matrix and right-hand side, borrowed for a sweep.
pub(super) struct Rows<'a> {
    pub(super) ptr: &'a [u32],
    pub(super) mid: &'a [u32],
    pub(super) col: &'a [u32],
    pub(super) val: &'a [f64],
    pub(super) b: &'a [f64],
    pub(super) inv: &'a [f64],
    pub(super) diag: &'a [f64],
}

impl<'a> Rows<'a> {
    pub(super) fn of(a: &'a Csr, mid: &'a [u32], b: &'a [f64]) -> Self {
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
    pub(super) fn lower(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.mid[i] as usize
    }

    /// Row `i`'s entries.
    #[inline]
    pub(super) fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }
}

impl Level {
    /// The number of unknowns.
    pub(super) fn n(&self) -> usize {
        self.a.n()
    }

    /// A forward sweep from zero and its residual: in two halves on a large
    /// level, else in order.
    pub(super) fn forward(&mut self) {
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
    pub(super) fn backward(&mut self, residual: bool) {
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

    pub(super) fn empty() -> Self {
        Self {
            a: Csr::default(),
            mid: Vec::new(),
            agg: Vec::new(),
            partial: false,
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
