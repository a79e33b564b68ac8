//! The coarsest level's solve: a dense Cholesky that tolerates a
//! semi-definite matrix.

use super::DIAG_FLOOR;

/// Dense Cholesky of a positive semi-definite matrix: pivots that vanish
/// (one per connected component of a Laplacian) pin their unknown to zero,
/// which gives one particular solution of a consistent singular system.
pub(super) struct DenseSemidefinite {
    n: usize,
    l: Vec<f64>,
    pinned: Vec<bool>,
}

impl DenseSemidefinite {
    pub(super) fn new(n: usize) -> Self {
        Self {
            n,
            l: vec![0.0; n * n],
            pinned: vec![false; n],
        }
    }

    /// Factors the matrix of diagonal `diag` and off-diagonal rows `row`. A
    /// pivot at most [`DIAG_FLOOR`] times the largest diagonal entry, or at
    /// most `pin` times its own row's, pins its unknown (`pin = 0`: the first
    /// rule alone).
    pub(super) fn factor_from(
        &mut self,
        n: usize,
        diag: &[f64],
        row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
        pin: f64,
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
            if d <= eps || d <= pin * diag[j] {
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
    pub(super) fn solve(&self, b: &[f64], x: &mut [f64]) {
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

#[cfg(test)]
mod tests {
    use super::DenseSemidefinite;

    /// Factors the dense symmetric `m` (row-major `n x n`).
    fn factor(m: &[f64], n: usize) -> DenseSemidefinite {
        let diag: Vec<f64> = (0..n).map(|i| m[i * n + i]).collect();
        let mut d = DenseSemidefinite::new(n);
        d.factor_from(
            n,
            &diag,
            |i, f| {
                for j in (0..n).filter(|&j| j != i) {
                    f(j, m[i * n + j]);
                }
            },
            0.0,
        );
        d
    }

    fn residual(m: &[f64], n: usize, x: &[f64], b: &[f64]) -> f64 {
        (0..n)
            .map(|i| (b[i] - (0..n).map(|j| m[i * n + j] * x[j]).sum::<f64>()).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn solves_a_definite_system() {
        #[rustfmt::skip]
        let m = [
            4.0, -1.0, 0.0, -1.0,
            -1.0, 4.0, -1.0, 0.0,
            0.0, -1.0, 4.0, -1.0,
            -1.0, 0.0, -1.0, 4.0,
        ];
        let truth = [1.0, -2.0, 0.5, 3.0];
        let b: Vec<f64> = (0..4)
            .map(|i| (0..4).map(|j| m[i * 4 + j] * truth[j]).sum())
            .collect();
        let d = factor(&m, 4);
        assert!(!d.pinned.iter().any(|&p| p));
        let mut x = [0.0; 4];
        d.solve(&b, &mut x);
        for (xi, ti) in x.iter().zip(truth) {
            assert!((xi - ti).abs() < 1e-14, "{x:?}");
        }
    }

    #[test]
    fn pins_one_unknown_per_component_of_a_singular_laplacian() {
        // Two paths, 0-1-2 and 3-4: a Laplacian with a two-dimensional null
        // space; a right-hand side summing to zero on each is consistent.
        let n = 5;
        let mut m = vec![0.0; n * n];
        for (i, j, w) in [(0, 1, 1.0), (1, 2, 2.0), (3, 4, 0.5)] {
            m[i * n + j] -= w;
            m[j * n + i] -= w;
            m[i * n + i] += w;
            m[j * n + j] += w;
        }
        let b = [1.0, -3.0, 2.0, 0.25, -0.25];
        let d = factor(&m, n);
        assert_eq!(d.pinned.iter().filter(|&&p| p).count(), 2);
        let mut x = [0.0; 5];
        d.solve(&b, &mut x);
        assert!(residual(&m, n, &x, &b) < 1e-14, "{x:?}");
    }
}
