//! Coarsening: greedy aggregation along strong couplings, the Galerkin
//! product `P' A P` of the piecewise-constant prolongation, and the
//! hierarchy of coarse levels down to the dense one.

use super::dense::DenseSemidefinite;
use super::halves::Halves;
use super::level::{Level, Rows};
use super::{COARSEST_MAX, DIAG_FLOOR, UNSET};
use crate::csr::{aggregate_members, Csr};

/// Relative strength below which a coupling is ignored by aggregation.
const STRENGTH: f64 = 0.25;

/// The coarse levels from `level` down (each aggregated from the one above
/// until [`COARSEST_MAX`] unknowns, or until aggregation stalls), the last
/// one factored densely; `sizes` gets each level's size, `spare` lends
/// the previous hierarchy's buffers, finest first from the back.
pub(super) fn coarse_levels(
    mut level: Level,
    parallel: bool,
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
        let (agg, nc) = aggregate(n, |i, f| level.a.each_in_row(i, f));
        if nc * 10 > n * 8 {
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
        level.agg = agg;
        level.parallel = parallel;
        coarse.push(level);
        level = next;
    }
    let mut dense = DenseSemidefinite::new(level.n());
    dense.factor_from(level.n(), &level.a.diag, |i, f| level.a.each_in_row(i, f));
    level.parallel = parallel;
    coarse.push(level);
    (coarse, dense)
}

/// Greedy aggregation along strong couplings; returns the aggregate of each
/// node and the number of aggregates.
pub(super) fn aggregate(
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

/// `P' A P` for piecewise-constant `P` given by `agg`.
pub(super) fn galerkin(
    n: usize,
    diag: &[f64],
    agg: &[u32],
    nc: usize,
    row: impl Fn(usize, &mut dyn FnMut(usize, f64)),
    reuse: Option<Level>,
) -> Level {
    let Level {
        a:
            Csr {
                mut ptr,
                mut col,
                mut val,
                diag: mut cdiag,
                mut inv_diag,
            },
        mut mid,
        mut x,
        mut b,
        mut r,
        mut saved,
        mut saved_b,
        ..
    } = reuse.unwrap_or_else(Level::empty);
    ptr.clear();
    mid.clear();
    col.clear();
    val.clear();
    cdiag.clear();
    cdiag.resize(nc, 0.0);
    for v in [&mut x, &mut b, &mut r, &mut saved, &mut saved_b] {
        v.clear();
        v.resize(nc, 0.0);
    }
    // Every unknown has an aggregate.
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
                if bj == big {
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
        let mut lo = row_start;
        for k in row_start..row_end {
            if (col[k] as usize) < big {
                col[lo..=k].rotate_right(1);
                val[lo..=k].rotate_right(1);
                lo += 1;
            }
        }
        mid.push(u32::try_from(lo).expect("entries fit u32"));
        ptr.push(u32::try_from(row_end).expect("entries fit u32"));
    }
    let floor = DIAG_FLOOR * cdiag.iter().fold(0.0f64, |m, &d| m.max(d));
    inv_diag.clear();
    inv_diag.extend(
        cdiag
            .iter()
            .map(|&d| 1.0 / d.max(floor).max(f64::MIN_POSITIVE)),
    );
    let a = Csr {
        ptr,
        col,
        val,
        diag: cdiag,
        inv_diag,
    };
    // The layout the unchecked sweeps rely on (`Level::rows`).
    a.assert_layout();
    assert!((0..nc).all(|i| a.ptr[i] <= mid[i] && mid[i] <= a.ptr[i + 1]));
    let mut level = Level {
        a,
        mid,
        agg: Vec::new(),
        x,
        b,
        r,
        saved,
        saved_b,
        halves: None,
        parallel: false,
    };
    let rows = Rows::of(&level.a, &level.mid, &level.b);
    level.halves = Halves::new(&rows, nc);
    level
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
    fn aggregation_follows_strong_couplings_from_the_roots_side() {
        // Path 0 = 1 - 2 = 3 = 4: the coupling 1-2 is below STRENGTH times
        // both ends' largest, so {0, 1} and {2, 3, 4} stay apart.
        let edges = [(0, 1, 1.0), (1, 2, 0.2), (2, 3, 1.0), (3, 4, 1.0)];
        let level = laplacian_level(5, &edges, |_| 0.0);
        let (agg, nc) = aggregate(5, |i, f| level.a.each_in_row(i, f));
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
        let (agg, nc) = aggregate(4, |i, f| level.a.each_in_row(i, f));
        assert_eq!((agg, nc), (vec![0, 0, 1, 1], 2));
    }

    #[test]
    fn the_hierarchy_shrinks_to_a_dense_bottom() {
        let (w, h) = (60, 50);
        let mut rand = lcg(5);
        let edges = grid_edges(w, h, || 0.5 + rand());
        let first = laplacian_level(w * h, &edges, |_| 1e-6);
        let mut sizes = Vec::new();
        let (levels, _dense) = coarse_levels(first, false, &mut Vec::new(), &mut sizes);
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
