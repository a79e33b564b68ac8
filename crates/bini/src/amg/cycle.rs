//! The W-cycle over the coarse levels, from zero, with the dense solve at
//! the bottom.

use super::dense::DenseSemidefinite;
use super::level::Level;
use super::UNSET;

/// Coarse levels (from the first) that get two cycles (a W-cycle); deeper
/// ones get one. Every level, i.e. a full W-cycle, measured best on
/// Fig5_plant (first 25 IRLS steps: V-cycle 1486 CG iterations in 31 s, W on
/// the first three levels 587 in 12.5 s, full W 441 in 8.8 s; whole run 91 s
/// with W on three levels, 51 s with full W).
const W_LEVELS: usize = usize::MAX;

/// Cycles on `levels[0..]` from zero: two (the second on the residual of the
/// first, a W-cycle) on the first [`W_LEVELS`] coarse levels, one below.
pub(super) fn solve_coarse(
    levels: &mut [Level],
    dense: &DenseSemidefinite,
    depth: usize,
    scale: f64,
) {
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

/// One cycle on `levels[0..]` (coarser ones through `solve_coarse`), from
/// zero, right-hand side in `levels[0].b`; with `residual`, also leaves
/// `b - A x` in `levels[0].r`. Unknowns of a partial level without an
/// aggregate get no coarse correction.
pub(super) fn cycle(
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
    if head.partial {
        for (&c, &r) in head.agg.iter().zip(&head.r) {
            if c != UNSET {
                next.b[c as usize] += r;
            }
        }
    } else {
        for i in 0..head.n() {
            next.b[head.agg[i] as usize] += head.r[i];
        }
    }
    solve_coarse(tail, dense, depth + 1, scale);
    let next = &tail[0];
    if head.partial {
        for (x, &c) in head.x.iter_mut().zip(&head.agg) {
            if c != UNSET {
                *x += scale * next.x[c as usize];
            }
        }
    } else {
        for i in 0..head.n() {
            head.x[i] += scale * next.x[head.agg[i] as usize];
        }
    }
    head.backward(residual);
}

#[cfg(test)]
mod tests {
    use super::super::aggregation::Aggregation;
    use super::super::coarsen::coarse_levels;
    use super::super::coarsen::test_support::*;
    use super::super::COARSE_SCALE;
    use super::*;

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// A 64 x 64 Poisson problem (unit 4-neighbour couplings, a ridge of
    /// 1e-4 on the diagonal), its hierarchy, and a right-hand side.
    fn poisson() -> (Vec<Level>, DenseSemidefinite, Vec<f64>) {
        let (w, h) = (64, 64);
        let first = laplacian_level(w * h, &grid_edges(w, h, || 1.0), |_| 1e-4);
        let (levels, dense) = coarse_levels(
            first,
            false,
            Aggregation::Strength,
            &mut Vec::new(),
            &mut Vec::new(),
        );
        assert!(levels.len() >= 3, "{} levels", levels.len());
        let mut rand = lcg(9);
        let b = (0..w * h).map(|_| rand() - 0.5).collect();
        (levels, dense, b)
    }

    /// `z = M^-1 r`: the cycle from zero at coarse-correction `scale`.
    fn precondition(
        levels: &mut [Level],
        dense: &DenseSemidefinite,
        scale: f64,
        r: &[f64],
    ) -> Vec<f64> {
        levels[0].b.copy_from_slice(r);
        solve_coarse(levels, dense, 0, scale);
        levels[0].x.clone()
    }

    #[test]
    fn each_cycle_cuts_a_poisson_residual_by_a_factor() {
        // The cycle as a stationary iteration x += M^-1 (b - A x), at
        // coarse scale 1 (the over-correction is for CG). Measured: 0.17 on
        // the first cycle, then 0.55 rising to 0.70 (plain aggregation's
        // coarse spaces are too smooth; the CG below hides it).
        let (mut levels, dense, b) = poisson();
        let mut x = vec![0.0; b.len()];
        let mut prev = norm(&b);
        for cycle in 0..12 {
            let ax = apply(&levels[0], &x);
            let r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
            let now = norm(&r);
            if cycle > 0 {
                assert!(now <= 0.75 * prev, "cycle {cycle}: {prev:.3e} -> {now:.3e}");
            }
            prev = now;
            let z = precondition(&mut levels, &dense, 1.0, &r);
            x.iter_mut().zip(&z).for_each(|(x, z)| *x += z);
        }
        assert!(prev <= 5e-3 * norm(&b), "{prev:.3e}");
    }

    #[test]
    fn the_cycle_is_symmetric_and_positive() {
        let (mut levels, dense, b) = poisson();
        let mut rand = lcg(21);
        let c: Vec<f64> = (0..b.len()).map(|_| rand() - 0.5).collect();
        let zb = precondition(&mut levels, &dense, COARSE_SCALE, &b);
        let zc = precondition(&mut levels, &dense, COARSE_SCALE, &c);
        let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        let (left, right) = (dot(&zb, &c), dot(&b, &zc));
        assert!(
            (left - right).abs() <= 1e-10 * left.abs().max(right.abs()),
            "{left} vs {right}"
        );
        assert!(dot(&zb, &b) > 0.0 && dot(&zc, &c) > 0.0);
    }

    #[test]
    fn preconditioned_cg_solves_a_poisson_system_to_tolerance() {
        // Textbook PCG with the W-cycle at the over-correction in use.
        let (mut levels, dense, b) = poisson();
        let tol = 1e-10 * norm(&b);
        let n = b.len();
        let mut x = vec![0.0; n];
        let mut r = b.clone();
        let mut z = precondition(&mut levels, &dense, COARSE_SCALE, &r);
        let mut p = z.clone();
        let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        let mut rz = dot(&r, &z);
        let mut iterations = 0;
        while norm(&r) > tol {
            iterations += 1;
            assert!(iterations <= 30, "not converged in 30 iterations");
            let q = apply(&levels[0], &p);
            let alpha = rz / dot(&p, &q);
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
            }
            z = precondition(&mut levels, &dense, COARSE_SCALE, &r);
            let rz_new = dot(&r, &z);
            for i in 0..n {
                p[i] = z[i] + rz_new / rz * p[i];
            }
            rz = rz_new;
        }
        // The true residual, not the recurrence's.
        let ax = apply(&levels[0], &x);
        let true_res: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
        assert!(norm(&true_res) <= 2.0 * tol, "{:.3e}", norm(&true_res));
        println!("{iterations} PCG iterations");
    }
}
