//! The direct inner solve ([`Solver::Direct`](crate::Solver::Direct)): each
//! IRLS system factorised by faer's sparse Cholesky (`L L'`), with the
//! fill-reducing ordering and the symbolic analysis done once (the stencil's
//! pattern never changes) and one numeric factorisation per IRLS step. It is
//! the oracle the iterative solvers are checked against, and the baseline
//! that keeps the exact mode's multigrid CG measured (`bini bench`).
//!
//! # The free constants
//!
//! Without a prior, `A'WA` is singular: each connected piece of the system's
//! graph leaves its constant free, and Cholesky needs a positive-definite
//! matrix. Per IRLS step the solver therefore finds the pieces of the graph
//! of couplings that are not negligible (`|a_ij| > EDGE_RTOL * max(a_ii,
//! a_jj)`; a weaker coupling is dropped, which changes the solution by about
//! that relative amount) and, in every piece without a prior pixel, fixes its
//! first unknown at its current value (the warm start's constant, as a CG
//! started there keeps it). What remains is positive definite; a system that
//! is not (a bug, or a negative prior weight) is reported as
//! [`BiniError::NotPositiveDefinite`].

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use crate::pcg::CgInfo;
use crate::problem::{GridGraph, NONE};
use crate::stencil::Stencil;
use crate::BiniError;

/// Couplings at most this fraction of the larger of their two diagonal
/// entries are dropped before the factorisation. Cholesky resolves a piece
/// held by a coupling `c` to a relative accuracy of about `eps * a_ii / c`,
/// so 1e-10 keeps that at 1e-6 or better while the dropped couplings change
/// the solution by 1e-10 relative at most.
pub(crate) const EDGE_RTOL: f64 = 1e-10;

pub(crate) struct DirectSolver {
    n: usize,
    symbolic: SymbolicCholesky<u32>,
    /// Upper triangle of the matrix, column-compressed: column `k` (unknown
    /// `k + 1`) holds its up neighbour, its left neighbour, then itself.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
    /// The Cholesky factor's values.
    factor: Vec<f64>,
    scratch: MemBuffer,
    par: Par,
    /// Per-step work: right-hand side, union-find parents.
    b: Vec<f64>,
    parent: Vec<u32>,
    /// Unknowns fixed at the last solve (guarded indices), for the tests.
    pub(crate) pinned: Vec<usize>,
}

impl DirectSolver {
    /// Symbolic analysis (AMD ordering, supernodal structure) of the
    /// stencil's pattern on `graph`. `threads > 1`: factorise on rayon's pool.
    pub fn new(graph: &GridGraph, threads: usize) -> Result<Self, BiniError> {
        let n = graph.n;
        if n == 0 {
            return Err(BiniError::EmptyMask);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(3 * n);
        col_ptr.push(0u32);
        for i in 1..=n {
            if graph.up[i] != NONE {
                row_idx.push(graph.up[i] - 1);
            }
            if graph.left[i] != NONE {
                row_idx.push((i - 2) as u32);
            }
            row_idx.push((i - 1) as u32);
            col_ptr.push(row_idx.len() as u32);
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| BiniError::DirectSolverFailed(format!("symbolic analysis: {e:?}")))?;
        let par = if threads > 1 {
            Par::rayon(threads)
        } else {
            Par::Seq
        };
        let scratch = MemBuffer::try_new(
            symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default())
                .or(symbolic.solve_in_place_scratch::<f64>(1, par)),
        )
        .map_err(|e| BiniError::DirectSolverFailed(format!("workspace: {e:?}")))?;
        let factor = vec![0.0; symbolic.len_val()];
        let values = vec![0.0; row_idx.len()];
        Ok(Self {
            n,
            symbolic,
            col_ptr,
            row_idx,
            values,
            factor,
            scratch,
            par,
            b: vec![0.0; n],
            parent: vec![0; n + 2],
            pinned: Vec::new(),
        })
    }

    /// Solves `a x = rhs` exactly (up to the free constants, see the module
    /// docs), overwriting `x` (guarded layout). `has_prior(i)`: unknown `i`
    /// carries a prior term, so its piece needs no fixed unknown.
    pub fn solve(
        &mut self,
        graph: &GridGraph,
        a: &Stencil,
        rhs: &[f64],
        x: &mut [f64],
        has_prior: &dyn Fn(usize) -> bool,
    ) -> Result<CgInfo, BiniError> {
        let n = self.n;
        assert!(rhs.len() == n + 2 && x.len() == n + 2 && graph.n == n);
        let live = |c: f64, i: usize, j: usize| c.abs() > EDGE_RTOL * a.diag[i].max(a.diag[j]);

        // Pieces of the graph of live couplings (union-find, by lowest index).
        let parent = &mut self.parent;
        for (i, p) in parent.iter_mut().enumerate() {
            *p = i as u32;
        }
        fn find(parent: &mut [u32], mut i: usize) -> usize {
            while parent[i] as usize != i {
                let g = parent[parent[i] as usize];
                parent[i] = g;
                i = g as usize;
            }
            i
        }
        for i in 1..=n {
            for (j, c) in [
                (graph.up[i], a.down.get(graph.up[i] as usize)),
                (graph.left[i], a.right.get(i - 1)),
            ] {
                if j == NONE || !live(*c.expect("neighbour in range"), i, j as usize) {
                    continue;
                }
                let (ri, rj) = (find(parent, i), find(parent, j as usize));
                if ri != rj {
                    let (lo, hi) = (ri.min(rj), ri.max(rj));
                    parent[hi] = lo as u32;
                }
            }
        }
        // A piece's root is its lowest unknown; it is fixed unless some
        // unknown of the piece has a prior.
        let mut needs_pin = vec![false; n + 2];
        for i in 1..=n {
            let r = find(parent, i);
            if r == i {
                needs_pin[i] = true;
            }
        }
        for i in 1..=n {
            if has_prior(i) {
                let r = find(parent, i);
                needs_pin[r] = false;
            }
        }
        self.pinned.clear();
        self.pinned.extend((1..=n).filter(|&i| needs_pin[i]));

        // Values and right-hand side, with the fixed unknowns moved over.
        let b = &mut self.b;
        b.copy_from_slice(&rhs[1..=n]);
        let mut v = 0;
        for i in 1..=n {
            for (j, c) in [
                (graph.up[i], a.down.get(graph.up[i] as usize)),
                (graph.left[i], a.right.get(i - 1)),
            ] {
                if j == NONE {
                    continue;
                }
                let (j, c) = (j as usize, *c.expect("neighbour in range"));
                let value = if live(c, i, j) { c } else { 0.0 };
                // A fixed unknown's couplings move to its neighbour's side.
                self.values[v] = match (needs_pin[i], needs_pin[j]) {
                    (false, false) => value,
                    (false, true) => {
                        b[i - 1] -= value * x[j];
                        0.0
                    }
                    (true, false) => {
                        b[j - 1] -= value * x[i];
                        0.0
                    }
                    (true, true) => 0.0,
                };
                v += 1;
            }
            if needs_pin[i] {
                // Its row is `d x_i = d x_i(current)`; the fixed unknowns' rows
                // are written after every coupling has been moved, below.
                self.values[v] = if a.diag[i] > 0.0 { a.diag[i] } else { 1.0 };
            } else {
                self.values[v] = a.diag[i];
            }
            v += 1;
        }
        debug_assert_eq!(v, self.values.len());
        for &i in &self.pinned {
            let diag = self.values[self.col_ptr[i] as usize - 1];
            b[i - 1] = diag * x[i];
        }

        let pattern =
            SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let matrix = SparseColMatRef::new(pattern, &self.values);
        let llt = self
            .symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.factor,
                matrix,
                Side::Upper,
                LltRegularization::default(),
                self.par,
                MemStack::new(&mut self.scratch),
                Default::default(),
            )
            .map_err(|e| BiniError::NotPositiveDefinite(format!("{e:?}")))?;
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, 1),
            self.par,
            MemStack::new(&mut self.scratch),
        );
        x[1..=n].copy_from_slice(b);
        Ok(CgInfo {
            iterations: 0,
            converged: x[1..=n].iter().all(|v| v.is_finite()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-row graph of `n` unknowns.
    fn row(n: usize) -> GridGraph {
        GridGraph::new(n, 1, &vec![true; n])
    }

    /// The 1-D Laplacian with unit couplings, plus `shift` on the diagonal.
    fn laplacian(n: usize, shift: f64) -> Stencil {
        let mut s = Stencil::zeros(n);
        for i in 1..=n {
            let degree = (i > 1) as usize + (i < n) as usize;
            s.diag[i] = degree as f64 + shift;
            if i < n {
                s.right[i] = -1.0;
            }
        }
        s
    }

    fn residual(a: &Stencil, n: usize, x: &[f64], b: &[f64]) -> f64 {
        (1..=n)
            .map(|i| {
                let mut y = a.diag[i] * x[i];
                if i > 1 {
                    y += a.right[i - 1] * x[i - 1];
                }
                if i < n {
                    y += a.right[i] * x[i + 1];
                }
                (b[i] - y).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_positive_definite_system_is_solved_to_round_off() {
        let n = 50;
        let g = row(n);
        let a = laplacian(n, 0.1);
        let mut rhs = vec![0.0; n + 2];
        for (i, r) in rhs.iter_mut().enumerate().take(n + 1).skip(1) {
            *r = (i as f64 * 0.37).sin();
        }
        let mut x = vec![0.0; n + 2];
        let mut s = DirectSolver::new(&g, 1).unwrap();
        // Every unknown has a "prior" (the diagonal shift): nothing is fixed.
        let info = s.solve(&g, &a, &rhs, &mut x, &|_| true).unwrap();
        assert!(info.converged);
        assert!(s.pinned.is_empty());
        let r = residual(&a, n, &x, &rhs);
        assert!(r < 1e-12, "residual {r:e}");
    }

    #[test]
    fn a_singular_laplacian_keeps_one_unknown_per_piece_at_its_value() {
        // Two pieces: the coupling between unknowns 3 and 4 is zero.
        let n = 6;
        let g = row(n);
        let mut a = laplacian(n, 0.0);
        a.right[3] = 0.0;
        a.diag[3] -= 1.0;
        a.diag[4] -= 1.0;
        // A consistent right-hand side: A times a known vector.
        let truth = [0.0, 1.0, 3.0, 2.0, -5.0, -4.0, -1.5, 0.0];
        let mut rhs = vec![0.0; n + 2];
        for i in 1..=n {
            rhs[i] = a.diag[i] * truth[i];
            if i > 1 {
                rhs[i] += a.right[i - 1] * truth[i - 1];
            }
            if i < n {
                rhs[i] += a.right[i] * truth[i + 1];
            }
        }
        let mut x = vec![0.0; n + 2];
        x[1] = 7.0;
        x[4] = -2.0;
        let mut s = DirectSolver::new(&g, 1).unwrap();
        s.solve(&g, &a, &rhs, &mut x, &|_| false).unwrap();
        assert_eq!(s.pinned, vec![1, 4]);
        assert_eq!((x[1], x[4]), (7.0, -2.0));
        // Each piece is the truth shifted by its own constant.
        for i in 1..=n {
            let anchor = if i <= 3 { 1 } else { 4 };
            let expected = truth[i] - truth[anchor] + x[anchor];
            assert!(
                (x[i] - expected).abs() < 1e-12,
                "{i}: {} vs {expected}",
                x[i]
            );
        }
        assert!(residual(&a, n, &x, &rhs) < 1e-12);
    }

    #[test]
    fn an_indefinite_system_is_a_clear_error() {
        let n = 2;
        let g = row(n);
        let mut a = Stencil::zeros(n);
        // [[1, -2], [-2, 1]]: eigenvalues 3 and -1.
        a.diag[1] = 1.0;
        a.diag[2] = 1.0;
        a.right[1] = -2.0;
        let mut x = vec![0.0; n + 2];
        let mut s = DirectSolver::new(&g, 1).unwrap();
        let err = s
            .solve(&g, &a, &[0.0, 1.0, 1.0, 0.0], &mut x, &|_| true)
            .unwrap_err();
        assert!(matches!(err, BiniError::NotPositiveDefinite(_)), "{err:?}");
        assert!(err.to_string().contains("not positive definite"), "{err}");
    }

    #[test]
    fn an_empty_graph_is_refused() {
        let g = GridGraph::new(3, 1, &[false; 3]);
        assert!(matches!(
            DirectSolver::new(&g, 1),
            Err(BiniError::EmptyMask)
        ));
    }
}
