//! Coarsening: the Galerkin product `P' A P` of the piecewise-constant
//! prolongation of an [`Aggregation`], and the hierarchy of coarse levels
//! down to the dense one.

use super::aggregation::{aggregate_strength, aggregate_strong, match_pairs, Aggregation};
use super::dense::DenseSemidefinite;
use super::halves::Halves;
use super::level::{Level, Rows};
use super::{COARSEST_MAX, DIAG_FLOOR, UNSET};
use crate::csr::{aggregate_members, Csr};

/// The coarse levels from `level` down (each aggregated from the one above
/// by `aggregation` until [`COARSEST_MAX`] unknowns, or until aggregation
/// stalls), the last one factored densely; `sizes` gets each level's size,
/// `spare` lends the previous hierarchy's buffers, finest first from the
/// back. A level none of whose unknowns is aggregated (every one left to the
/// smoother) is followed by an empty one.
pub(super) fn coarse_levels(
    mut level: Level,
    parallel: bool,
    aggregation: Aggregation,
    spare: &mut Vec<Level>,
    sizes: &mut Vec<usize>,
) -> (Vec<Level>, DenseSemidefinite) {
    let mut coarse = Vec::new();
    loop {
        let n = level.n();
        sizes.push(n);
        if n <= COARSEST_MAX {
            break;
        }
        let (agg, nc) = match aggregation {
            Aggregation::Strength => aggregate_strength(n, |i, f| level.a.each_in_row(i, f)),
            Aggregation::Strong { theta } => aggregate_strong(&level.a, theta),
            Aggregation::Pairwise => {
                // Two rounds of matching: aggregates of about four.
                let (agg1, nc1) = match_pairs(&level.a);
                let mut between = Csr::default();
                galerkin_matrix(&mut between, &mut Vec::new(), &level.a, &agg1, nc1);
                let (agg2, nc) = match_pairs(&between);
                let agg = agg1
                    .iter()
                    .map(|&c| if c == UNSET { c } else { agg2[c as usize] })
                    .collect();
                (agg, nc)
            }
        };
        if nc * 10 > n * aggregation.stall_tenths() {
            break;
        }
        let next = galerkin(
            n,
            &level.a.diag,
            &agg,
            nc,
            |i, f| level.a.each_in_row(i, f),
            spare.pop(),
        );
        level.partial = agg.contains(&UNSET);
        level.agg = agg;
        level.parallel = parallel;
        coarse.push(level);
        level = next;
    }
    let mut dense = DenseSemidefinite::new(level.n());
    let row = |i: usize, f: &mut dyn FnMut(usize, f64)| level.a.each_in_row(i, f);
    dense.factor_from(level.n(), &level.a.diag, row, aggregation.pin());
    level.parallel = parallel;
    coarse.push(level);
    (coarse, dense)
}

/// `P' A P` of a level's matrix `a` into `out` and `mid` (see
/// [`galerkin`]), for the first round of pairwise matching.
fn galerkin_matrix(out: &mut Csr, mid: &mut Vec<u32>, a: &Csr, agg: &[u32], nc: usize) {
    let row = |i: usize, f: &mut dyn FnMut(usize, f64)| a.each_in_row(i, f);
    galerkin_into::<true>(out, mid, a.n(), &a.diag, agg, nc, row);
}

/// `P' A P` for piecewise-constant `P` given by `agg` (unknowns with
/// [`UNSET`] have no coarse counterpart), as a level with the inverse
/// diagonal floored by [`DIAG_FLOOR`] and its two halves when large.
pub(super) fn galerkin(
    n: usize,
    diag: &[f64],
    agg: &[u32],
    nc: usize,
    row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
    reuse: Option<Level>,
) -> Level {
    let mut level = reuse.unwrap_or_else(Level::empty);
    let (a, mid) = (&mut level.a, &mut level.mid);
    if agg.contains(&UNSET) {
        galerkin_into::<true>(a, mid, n, diag, agg, nc, row);
    } else {
        galerkin_into::<false>(a, mid, n, diag, agg, nc, row);
    }
    zeroed_vectors(&mut level, nc);
    level.agg.clear();
    level.partial = false;
    level.parallel = false;
    let rows = Rows::of(&level.a, &level.mid, &level.b);
    level.halves = Halves::new(&rows, nc);
    level
}

/// Sets the level's work vectors to `n` zeros.
fn zeroed_vectors(level: &mut Level, n: usize) {
    for v in [
        &mut level.x,
        &mut level.b,
        &mut level.r,
        &mut level.saved,
        &mut level.saved_b,
    ] {
        v.clear();
        v.resize(n, 0.0);
    }
}

/// The level of an assembled matrix: each row's entries reordered lower
/// first (a stable partition), the inverse diagonal floored as in
/// [`galerkin`].
pub(super) fn level_of(mut a: Csr) -> Level {
    let n = a.n();
    let mut mid = Vec::with_capacity(n);
    for i in 0..n {
        let r = a.row(i);
        mid.push(lower_first(&mut a.col, &mut a.val, r.start, r.end, i));
    }
    floor_inverse_diagonal(&a.diag, &mut a.inv_diag);
    check_layout(&a, &mid);
    let mut level = Level::empty();
    level.a = a;
    level.mid = mid;
    zeroed_vectors(&mut level, n);
    let rows = Rows::of(&level.a, &level.mid, &level.b);
    level.halves = Halves::new(&rows, n);
    level
}

/// Moves the entries of row `i` (`row_start..row_end`) with columns below
/// `i` to its front, keeping the order within each part; returns where the
/// upper ones start.
#[inline]
fn lower_first(
    col: &mut [u32],
    val: &mut [f64],
    row_start: usize,
    row_end: usize,
    i: usize,
) -> u32 {
    let mut lo = row_start;
    for k in row_start..row_end {
        if (col[k] as usize) < i {
            col[lo..=k].rotate_right(1);
            val[lo..=k].rotate_right(1);
            lo += 1;
        }
    }
    u32::try_from(lo).expect("entries fit u32")
}

/// `inv = 1 / max(d, DIAG_FLOOR max d)` per diagonal entry.
fn floor_inverse_diagonal(diag: &[f64], inv: &mut Vec<f64>) {
    let floor = DIAG_FLOOR * diag.iter().fold(0.0f64, |m, &d| m.max(d));
    inv.clear();
    inv.extend(
        diag.iter()
            .map(|&d| 1.0 / d.max(floor).max(f64::MIN_POSITIVE)),
    );
}

/// The layout the unchecked sweeps rely on (`Level::rows`).
fn check_layout(a: &Csr, mid: &[u32]) {
    a.assert_layout();
    let n = a.n();
    assert!(mid.len() == n && (0..n).all(|i| a.ptr[i] <= mid[i] && mid[i] <= a.ptr[i + 1]));
}

/// The matrix of [`galerkin`] into `out` and `mid` (buffers reused);
/// `PARTIAL`: some unknowns have no aggregate.
fn galerkin_into<const PARTIAL: bool>(
    out: &mut Csr,
    mid: &mut Vec<u32>,
    n: usize,
    diag: &[f64],
    agg: &[u32],
    nc: usize,
    row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
) {
    let Csr {
        ptr,
        col,
        val,
        diag: cdiag,
        inv_diag,
    } = out;
    ptr.clear();
    mid.clear();
    col.clear();
    val.clear();
    cdiag.clear();
    cdiag.resize(nc, 0.0);
    assert_eq!(agg.len(), n);
    let (start, members) = aggregate_members(agg, nc);
    ptr.push(0);
    let mut pos = vec![usize::MAX; nc];
    for big in 0..nc {
        let row_start = col.len();
        for &i in &members[start[big] as usize..start[big + 1] as usize] {
            let i = i as usize;
            cdiag[big] += diag[i];
            row(i, &mut |j, v| {
                let bj = agg[j] as usize;
                if PARTIAL && bj == UNSET as usize {
                    // Left to the smoother (no coarse counterpart).
                } else if bj == big {
                    cdiag[big] += v;
                } else if pos[bj] == usize::MAX || pos[bj] < row_start {
                    pos[bj] = col.len();
                    col.push(bj as u32);
                    val.push(v);
                } else {
                    val[pos[bj]] += v;
                }
            });
        }
        // Lower entries first (a stable partition keeps the sums' order).
        let row_end = col.len();
        mid.push(lower_first(col, val, row_start, row_end, big));
        ptr.push(u32::try_from(row_end).expect("entries fit u32"));
    }
    floor_inverse_diagonal(cdiag, inv_diag);
    check_layout(out, mid);
}

/// Levels built from edge lists, for the tests of the coarse levels.
#[cfg(test)]
pub(super) mod test_support {
    use super::{galerkin, Level};

    /// The level (identity aggregation through [`galerkin`]) of the graph
    /// Laplacian of `edges` (`(i, j, w)`, `w > 0`, `i != j`, each pair once)
    /// plus `extra(i)` on the diagonal.
    pub fn laplacian_level(
        n: usize,
        edges: &[(usize, usize, f64)],
        extra: impl Fn(usize) -> f64,
    ) -> Level {
        let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for &(i, j, w) in edges {
            adj[i].push((j, -w));
            adj[j].push((i, -w));
        }
        let diag: Vec<f64> = (0..n)
            .map(|i| extra(i) - adj[i].iter().map(|e| e.1).sum::<f64>())
            .collect();
        let agg: Vec<u32> = (0..n as u32).collect();
        let row = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            for &(j, v) in &adj[i] {
                f(j, v)
            }
        };
        galerkin(n, &diag, &agg, n, row, None)
    }

    /// The edges of a `w x h` 4-neighbour grid (row-major), weights from
    /// `weight`.
    pub fn grid_edges(
        w: usize,
        h: usize,
        mut weight: impl FnMut() -> f64,
    ) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if x + 1 < w {
                    e.push((i, i + 1, weight()));
                }
                if y + 1 < h {
                    e.push((i, i + w, weight()));
                }
            }
        }
        e
    }

    /// `A x` for the level's matrix.
    pub fn apply(level: &Level, x: &[f64]) -> Vec<f64> {
        (0..level.n())
            .map(|i| {
                let mut v = level.a.diag[i] * x[i];
                level.a.each_in_row(i, &mut |j, a| v += a * x[j]);
                v
            })
            .collect()
    }

    /// A deterministic uniform generator on [0, 1).
    pub fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;
    use crate::csr::dense_galerkin;

    #[test]
    fn galerkin_equals_p_t_a_p_computed_densely() {
        // A random graph on 14 unknowns (a ring plus chords), a small
        // diagonal, four aggregates of uneven sizes in scrambled order.
        let n = 14;
        let mut rand = lcg(3);
        let mut edges: Vec<(usize, usize, f64)> =
            (0..n).map(|i| (i, (i + 1) % n, 0.1 + rand())).collect();
        edges.extend([(0, 7, 0.5), (2, 11, 2.0), (3, 9, 1e-3), (5, 12, 0.7)]);
        let fine = laplacian_level(n, &edges, |i| 1e-3 * i as f64);
        let agg: Vec<u32> = vec![2, 2, 0, 0, 0, 3, 1, 1, 2, 3, 3, 0, 1, 2];
        let nc = 4;
        let coarse = galerkin(
            n,
            &fine.a.diag,
            &agg,
            nc,
            |i, f| fine.a.each_in_row(i, f),
            None,
        );
        let want = dense_galerkin(&fine.a.to_dense(), n, &agg, nc);
        let got = coarse.a.to_dense();
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-14 * w.abs().max(1.0),
                "entry {k}: {g} vs {w}"
            );
        }
        // Each row's lower entries come first.
        for i in 0..nc {
            for k in coarse.a.row(i) {
                let lower = k < coarse.mid[i] as usize;
                assert_eq!((coarse.a.col[k] as usize) < i, lower, "row {i}");
            }
        }
        // The inverse diagonal is the diagonal's (none is floored here).
        for i in 0..nc {
            assert_eq!(coarse.a.inv_diag[i], 1.0 / coarse.a.diag[i]);
        }
    }

    #[test]
    fn galerkin_skips_unknowns_left_to_the_smoother() {
        // As above, with unknowns 4 and 9 in no aggregate (`UNSET`): their
        // rows and columns drop out of `P' A P`.
        let n = 12;
        let mut rand = lcg(8);
        let mut edges: Vec<(usize, usize, f64)> =
            (0..n).map(|i| (i, (i + 1) % n, 0.1 + rand())).collect();
        edges.extend([(0, 6, 0.5), (4, 10, 2.0), (3, 9, 1e-3)]);
        let fine = laplacian_level(n, &edges, |i| 1e-2 * i as f64);
        let agg: Vec<u32> = vec![1, 1, 0, 0, UNSET, 2, 2, 1, 0, UNSET, 2, 0];
        let coarse = galerkin(
            n,
            &fine.a.diag,
            &agg,
            3,
            |i, f| fine.a.each_in_row(i, f),
            None,
        );
        let want = dense_galerkin(&fine.a.to_dense(), n, &agg, 3);
        for (k, (g, w)) in coarse.a.to_dense().iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-14 * w.abs().max(1.0),
                "entry {k}: {g} vs {w}"
            );
        }
    }

    #[test]
    fn the_level_of_an_assembled_matrix_is_the_matrix_lower_entries_first() {
        // Rows from `from_pairs` list their entries in pair order, upper and
        // lower mixed.
        let pairs = [(2, 0), (0, 3), (1, 2), (3, 1), (2, 3)];
        let weights = [1.0, 2.0, 0.5, 3.0, 1e-30];
        let a = Csr::from_pairs(vec![3.0, 3.5, 1.5, 5.0], &pairs, &weights);
        let dense = a.to_dense();
        let level = level_of(a);
        assert_eq!(level.a.to_dense(), dense);
        for i in 0..4 {
            for k in level.a.row(i) {
                assert_eq!((level.a.col[k] as usize) < i, k < level.mid[i] as usize);
            }
        }
        assert_eq!(level.a.inv_diag, vec![1.0 / 3.0, 1.0 / 3.5, 1.0 / 1.5, 0.2]);
        assert!(level.halves.is_none() && level.b.len() == 4);
    }

    #[test]
    fn pairwise_and_strong_hierarchies_shrink_and_drop_loose_unknowns() {
        // A grid with every fifth unknown cut loose (no couplings): neither
        // cc rule gives those a coarse counterpart, and both shrink each
        // level by more than the stall ratio.
        let (w, h) = (60, 50);
        let mut rand = lcg(6);
        let loose = |i: usize| i % 5 == 2;
        let edges: Vec<_> = grid_edges(w, h, || 0.5 + rand())
            .into_iter()
            .filter(|&(i, j, _)| !loose(i) && !loose(j))
            .collect();
        for aggregation in [Aggregation::Pairwise, Aggregation::Strong { theta: 0.05 }] {
            let first = laplacian_level(w * h, &edges, |_| 1e-6);
            let mut sizes = Vec::new();
            let (levels, _) = coarse_levels(first, false, aggregation, &mut Vec::new(), &mut sizes);
            assert!(sizes.windows(2).all(|s| s[1] * 10 <= s[0] * 9), "{sizes:?}");
            assert!(
                *sizes.last().unwrap() <= COARSEST_MAX,
                "{aggregation:?}: {sizes:?}"
            );
            let fine = &levels[0];
            assert!(fine.partial);
            assert!((0..w * h).all(|i| loose(i) == (fine.agg[i] == UNSET)));
        }
    }

    #[test]
    fn the_hierarchy_shrinks_to_a_dense_bottom() {
        let (w, h) = (60, 50);
        let mut rand = lcg(5);
        let edges = grid_edges(w, h, || 0.5 + rand());
        let first = laplacian_level(w * h, &edges, |_| 1e-6);
        let mut sizes = Vec::new();
        let (levels, _dense) = coarse_levels(
            first,
            false,
            Aggregation::Strength,
            &mut Vec::new(),
            &mut sizes,
        );
        assert_eq!(sizes.len(), levels.len());
        assert_eq!(sizes[0], w * h);
        assert!(sizes.windows(2).all(|s| s[1] * 10 <= s[0] * 8), "{sizes:?}");
        assert!(*sizes.last().unwrap() <= COARSEST_MAX, "{sizes:?}");
        for (l, pair) in levels.windows(2).enumerate() {
            let (fine, coarse) = (&pair[0], &pair[1]);
            assert_eq!(fine.agg.len(), fine.n());
            assert!(
                fine.agg.iter().all(|&c| (c as usize) < coarse.n()),
                "level {l}"
            );
        }
        assert!(levels.last().unwrap().agg.is_empty());
    }
}
