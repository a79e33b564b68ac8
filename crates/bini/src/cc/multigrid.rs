//! Multigrid-preconditioned CG for the graph systems of continuous-components
//! integration, over the crate's one multigrid ([`AssembledAmg`]): pairwise
//! (heavy-edge) aggregation or standard aggregation over the strong
//! couplings; the CG's products and vector work in fixed chunks on two
//! threads on large systems.

use rayon::prelude::*;

use super::graph::{Csr, GraphSystem, VEC_CHUNK};
use crate::amg::{Aggregation, AssembledAmg};

/// CG preconditioned by [`AssembledAmg`] (pairwise aggregation), as
/// [`super::graph::cg`] otherwise.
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
    let aggregation = if theta > 0.0 {
        Aggregation::Strong { theta }
    } else {
        Aggregation::Pairwise
    };
    let csr = Csr::from_pairs(a.diag.to_vec(), a.pairs, a.weights);
    let mut mg = AssembledAmg::new(csr, aggregation);
    pcg(&mut mg, b, x, tol, max_iter)
}

/// [`mg_cg`] for a system given in compressed rows.
pub(crate) fn mg_cg_csr(
    a: Csr,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> (usize, bool) {
    let mut mg = AssembledAmg::new(a, Aggregation::Pairwise);
    pcg(&mut mg, b, x, tol, max_iter)
}

/// CG on the finest matrix of `mg`, preconditioned by `mg`. Rows with a zero
/// diagonal are left alone and do not count in `|b|`.
fn pcg(
    mg: &mut AssembledAmg,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> (usize, bool) {
    let n = b.len();
    let parallel = n >= PARALLEL_MG_ROWS;
    let apply = |a: &Csr, x: &[f64], y: &mut [f64]| {
        if parallel {
            a.apply_parallel(x, y);
        } else {
            a.apply(x, y);
        }
    };
    let mut r = vec![0.0; n];
    let a = mg.matrix();
    apply(a, x, &mut r);
    let active = |i: usize| a.diag[i] > 0.0;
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
    mg.apply(&r, &mut z);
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
        apply(mg.matrix(), &p, &mut q);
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
        mg.apply(&r, &mut z);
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

/// Systems from this many unknowns get their CG's products and vector work
/// in chunks of [`VEC_CHUNK`] rows on the thread pool.
const PARALLEL_MG_ROWS: usize = 8192;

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
    fn two_half_multigrid_is_symmetric_and_the_same_on_one_and_two_threads() {
        // One connected 130 x 90 grid: the halves share a border.
        let (pairs, weights, diag) = random_grid(130, 90, 11);
        let sys = GraphSystem {
            pairs: &pairs,
            weights: &weights,
            diag: &diag,
        };
        let n = diag.len();
        let csr = Csr::from_pairs(diag.clone(), &pairs, &weights);
        let mut mg = AssembledAmg::new(csr, Aggregation::Pairwise);
        let boundary = mg.fine_boundary_rows().expect("the finest level is split");
        assert!(boundary < 2 * 131 + 4, "{boundary} boundary rows");
        let mut rand = lcg(13);
        let r1: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        let r2: Vec<f64> = (0..n).map(|_| rand() - 0.5).collect();
        let mut apply = |r: &[f64]| {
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
}
