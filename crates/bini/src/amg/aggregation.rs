//! Aggregation rules: which fine unknowns form each coarse one.
//!
//! One rule per [`Aggregation`]: the exact mode's greedy aggregation along
//! couplings strong relative to the row's largest, and the two rules of the
//! continuous-components systems, pairwise heavy-edge matching (two rounds,
//! aggregates of about four) and standard aggregation over couplings strong
//! relative to the two diagonals. The latter two leave an unknown without a
//! (strong) coupling to the smoother: its aggregate is [`UNSET`].

use super::UNSET;
use crate::csr::Csr;

/// Relative strength below which a coupling is ignored by
/// [`Aggregation::Strength`].
const STRENGTH: f64 = 0.25;

/// How a level's unknowns are grouped into the next level's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Aggregation {
    /// Greedy aggregation along couplings of at least [`STRENGTH`] times the
    /// row's largest; every unknown gets an aggregate (the exact mode's rule).
    Strength,
    /// Two rounds of heavy-edge pairwise matching per level; unknowns without
    /// couplings are left to the smoother.
    Pairwise,
    /// Standard aggregation over the strong couplings
    /// `w_ij >= theta sqrt(d_i d_j)`; unknowns without one are left to the
    /// smoother.
    Strong {
        /// The strength threshold `theta`.
        theta: f64,
    },
}

/// The relative pivot at or below which the dense coarsest solve of the
/// continuous-components systems pins its unknown: their Laplacians carry a
/// gauge ridge of `1e-12` relative on the diagonal (`cc::graph`), whose
/// nearly-null modes (one per connected part) the solve must not invert,
/// or the preconditioner would multiply them by about `1e12` and with them
/// its rounding. A true pivot of a connected Laplacian of at most
/// [`super::COARSEST_MAX`] unknowns is far larger (a path's smallest
/// eigenvalue is about `1e-4` of its diagonal).
const GAUGE_PIN: f64 = 1e-6;

impl Aggregation {
    /// The dense coarsest solve's relative pin ([`GAUGE_PIN`] for the
    /// continuous-components rules, none for the exact mode's).
    pub(super) fn pin(self) -> f64 {
        match self {
            Aggregation::Strength => 0.0,
            Aggregation::Pairwise | Aggregation::Strong { .. } => GAUGE_PIN,
        }
    }

    /// Coarsening stops when a level keeps more than `num / 10` of its
    /// unknowns.
    pub(super) fn stall_tenths(self) -> usize {
        match self {
            Aggregation::Strength => 8,
            Aggregation::Pairwise | Aggregation::Strong { .. } => 9,
        }
    }
}

/// Greedy aggregation along strong couplings; returns the aggregate of each
/// node and the number of aggregates.
pub(super) fn aggregate_strength(
    n: usize,
    row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
) -> (Vec<u32>, usize) {
    let strength_of = |i: usize| {
        let mut m = 0.0f64;
        row(i, &mut |_, v| m = m.max(-v));
        STRENGTH * m
    };
    let mut agg = vec![UNSET; n];
    let mut count = 0u32;
    let mut strong = Vec::with_capacity(8);
    // Pass 1: a node whose strong neighbours are all free roots an aggregate.
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let t = strength_of(i);
        strong.clear();
        let mut free = true;
        row(i, &mut |j, v| {
            if -v >= t && -v > 0.0 {
                strong.push(j);
                if agg[j] != UNSET {
                    free = false;
                }
            }
        });
        if free && !strong.is_empty() {
            agg[i] = count;
            for &j in &strong {
                agg[j] = count;
            }
            count += 1;
        }
    }
    // Pass 2: join the strongest neighbouring aggregate of pass 1, else alone.
    let pass1 = agg.clone();
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let mut best = (0.0f64, UNSET);
        row(i, &mut |j, v| {
            if pass1[j] != UNSET && -v > best.0 {
                best = (-v, pass1[j]);
            }
        });
        if best.1 != UNSET {
            agg[i] = best.1;
        } else {
            agg[i] = count;
            count += 1;
        }
    }
    (agg, count as usize)
}

/// Heavy-edge pairwise matching; an unknown left without a free neighbour
/// joins its strongest neighbour's aggregate. Returns (aggregate per unknown,
/// count).
pub(super) fn match_pairs(a: &Csr) -> (Vec<u32>, usize) {
    let n = a.n();
    let mut agg = vec![UNSET; n];
    let mut count = 0u32;
    for i in 0..n {
        if agg[i] != UNSET || a.row(i).is_empty() {
            // Isolated unknowns are solved exactly by the smoother and have
            // no coarse counterpart.
            continue;
        }
        let mut best = (0.0, usize::MAX);
        for k in a.row(i) {
            let j = a.col[k] as usize;
            if agg[j] == UNSET && j != i && -a.val[k] > best.0 {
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
    for &c in agg.iter().filter(|&&c| c != UNSET) {
        size[c as usize] += 1;
    }
    for i in 0..n {
        if agg[i] == UNSET || size[agg[i] as usize] != 1 {
            continue;
        }
        let mut best = (0.0, UNSET);
        for k in a.row(i) {
            if -a.val[k] > best.0 {
                best = (-a.val[k], agg[a.col[k] as usize]);
            }
        }
        if best.1 != UNSET {
            size[agg[i] as usize] -= 1;
            agg[i] = best.1;
            size[best.1 as usize] += 1;
        }
    }
    // Renumber densely.
    let mut new = vec![UNSET; count as usize];
    let mut nc = 0u32;
    for c in agg.iter_mut().filter(|c| **c != UNSET) {
        if new[*c as usize] == UNSET {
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
pub(super) fn aggregate_strong(a: &Csr, theta: f64) -> (Vec<u32>, usize) {
    let n = a.n();
    let strong = |i: usize, k: usize| {
        let w = -a.val[k];
        w > 0.0 && w >= theta * (a.diag[i] * a.diag[a.col[k] as usize]).sqrt()
    };
    let mut agg = vec![UNSET; n];
    let mut count = 0u32;
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let mut any = false;
        let mut free = true;
        for k in a.row(i) {
            if strong(i, k) {
                any = true;
                if agg[a.col[k] as usize] != UNSET {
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
        if first[i] != UNSET {
            continue;
        }
        let mut best = (0.0, UNSET);
        for k in a.row(i) {
            let c = first[a.col[k] as usize];
            if c != UNSET && strong(i, k) && -a.val[k] > best.0 {
                best = (-a.val[k], c);
            }
        }
        agg[i] = best.1;
    }
    (agg, count as usize)
}

#[cfg(test)]
mod tests {
    use super::super::coarsen::test_support::laplacian_level;
    use super::*;

    #[test]
    fn aggregation_follows_strong_couplings_from_the_roots_side() {
        // Path 0 = 1 - 2 = 3 = 4: the coupling 1-2 is below STRENGTH times
        // both ends' largest, so {0, 1} and {2, 3, 4} stay apart.
        let edges = [(0, 1, 1.0), (1, 2, 0.2), (2, 3, 1.0), (3, 4, 1.0)];
        let level = laplacian_level(5, &edges, |_| 0.0);
        let (agg, nc) = aggregate_strength(5, |i, f| level.a.each_in_row(i, f));
        assert_eq!(nc, 2, "{agg:?}");
        assert_eq!(agg[0], agg[1]);
        assert_eq!((agg[2], agg[3]), (agg[3], agg[4]));
        assert_ne!(agg[1], agg[2]);
        // Strength is the root's view: on the path 0 = 1 = 2 - 3 (1e-3), 2
        // cannot root an aggregate (its strong neighbour 1 is taken), but
        // 3's only coupling is strong relative to 3's largest, so 3 roots
        // one and takes 2 although 2-3 is weak from 2's side.
        let edges = [(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1e-3)];
        let level = laplacian_level(4, &edges, |_| 0.0);
        let (agg, nc) = aggregate_strength(4, |i, f| level.a.each_in_row(i, f));
        assert_eq!((agg, nc), (vec![0, 0, 1, 1], 2));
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
        assert_eq!(agg[5], UNSET);
    }

    #[test]
    fn pairwise_matching_pairs_heavy_edges_and_leaves_isolated_unknowns() {
        // Path 0 - 1 = 2 - 3 (weights 1, 5, 1) and an isolated 4: 0 takes its
        // only neighbour 1, 2 then takes 3; 4 has no coarse counterpart.
        let a = Csr::from_pairs(
            vec![1.0, 6.0, 6.0, 1.0, 0.0],
            &[(0, 1), (1, 2), (2, 3)],
            &[1.0, 5.0, 1.0],
        );
        assert_eq!(match_pairs(&a), (vec![0, 0, 1, 1, UNSET], 2));
        // A star: 0 pairs with its heaviest neighbour 2; 1 and 3, left
        // alone, join the aggregate of their only neighbour.
        let a = Csr::from_pairs(
            vec![6.0, 1.0, 3.0, 2.0],
            &[(0, 1), (0, 2), (0, 3)],
            &[1.0, 3.0, 2.0],
        );
        assert_eq!(match_pairs(&a), (vec![0, 0, 0, 0], 1));
    }
}
