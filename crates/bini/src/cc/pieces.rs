//! Issue 18: the piece consensus, after the scale IRLS.
//!
//! The Boruvka merges freeze the relative offsets of parts that meet at
//! occlusion jumps as well as at a few visible contacts, and which offset
//! they freeze can hang on rounding (the suite's bunny on a box: 0.2 or 3.4
//! mm). Once the IRLS is done, the log depth splits into *pieces* whose
//! inside edges fit: regions grow from the initial continuous components
//! across pairs where nine tenths, then three quarters, then half of the
//! crossing edges whose normals differ by at most [`JOIN_ANGLE_DEG`] fit
//! within `fit` ([`SHARES`]): smooth patches join, and a crease, contact or
//! jump stays a boundary between pieces even where cc's depth happens to
//! fit some of its edges. Between two big pieces the edges that
//! really join them (contacts, creases) agree on one offset and the jump
//! edges scatter with the jump height. So each big pair's densest
//! [`WINDOW`] of residuals is a guess of its offset error; where that window
//! holds [`DOMINANCE`] times the edges that fit now, the pair moves by it,
//! along a maximum spanning forest of the pairs (strongest first), each tree
//! rooted at its largest piece. With a depth prior, two pieces that both
//! hold prior pixels are never moved against each other, and trees are
//! rooted at prior-holding pieces first (the prior then places them:
//! `anchors::move_to_prior`).
//!
//! On real DiLiGenT normals the step moves one object (pot1: 0.439 -> 0.395
//! mm MADE) and leaves seven bit for bit; on the occlusion suite it takes the
//! bunny on a box from 3.43 to 0.25 mm and the touching scenes' mean from
//! 1.29 to 0.51 (BiNI 0.64). At half resolution or with 3 degrees of normal
//! noise it can move a piece by a false window (docs/validation.md).

use rayon::prelude::*;
use relief_geom::{dot3, normalize3, NormalMap, UnionFind};

use super::edges::Edges;

/// Width (log depth) of the window of a pair's residuals.
pub(super) const WINDOW: f64 = 3e-4;
/// Pairs with fewer crossing edges are left as they are.
pub(super) const MIN_EDGES: usize = 32;
/// Pieces with fewer pixels are left as they are.
pub(super) const MIN_PIXELS: usize = 256;
/// The fitting shares at which regions join, in order.
pub(super) const SHARES: [f64; 3] = [0.9, 0.75, 0.5];
/// The densest window must hold this many times the edges that fit now.
pub(super) const DOMINANCE: f64 = 2.0;
/// Regions join across edges whose normals differ by at most this (degrees).
pub(super) const JOIN_ANGLE_DEG: f64 = 45.0;

/// Per edge: are its two normals within [`JOIN_ANGLE_DEG`]? (`units`:
/// [`unit_normals`].)
pub(super) fn gentle_edges(edges: &Edges, units: &[[f64; 3]]) -> Vec<bool> {
    let cos_join = JOIN_ANGLE_DEG.to_radians().cos();
    (0..edges.len())
        .into_par_iter()
        .with_min_len(super::PAR_MIN)
        .map(|e| dot3(units[edges.a[e] as usize], units[edges.b[e] as usize]) >= cos_join)
        .collect()
}

/// Each unknown's unit normal (`pixels`: the grid index of each unknown).
pub(super) fn unit_normals(pixels: &[u32], normals: &NormalMap) -> Vec<[f64; 3]> {
    pixels
        .par_iter()
        .with_min_len(super::PAR_MIN)
        .map(|&g| normalize3(normals.as_slice()[g as usize]))
        .collect()
}

/// The crossing edges of `edges` between different `label[comp0[pixel]]`,
/// grouped by (lower, higher) label: (key, edge) sorted by key then edge.
pub(super) fn group(
    edges: &Edges,
    comp0: &[u32],
    label: &mut impl FnMut(u32) -> u32,
    ids: &[u32],
) -> Vec<(u64, u32)> {
    let mut keyed: Vec<(u64, u32)> = ids
        .iter()
        .filter_map(|&e| {
            let ra = label(comp0[edges.a[e as usize] as usize]);
            let rb = label(comp0[edges.b[e as usize] as usize]);
            (ra != rb).then(|| ((u64::from(ra.min(rb)) << 32) | u64::from(ra.max(rb)), e))
        })
        .collect();
    keyed.par_sort_unstable();
    keyed
}

/// Per edge, `u_a - u_b` minus the edge's predicted log ratio; NaN for
/// suspect edges.
pub(super) fn residuals(edges: &Edges, u: &[f64]) -> Vec<f64> {
    (0..edges.len())
        .into_par_iter()
        .with_min_len(super::PAR_MIN)
        .map(|e| {
            if edges.suspect[e] {
                f64::NAN
            } else {
                u[edges.a[e] as usize] - u[edges.b[e] as usize] - edges.log_ratio[e]
            }
        })
        .collect()
}

/// Regions of initial components ([`regions`]).
pub(super) struct Regions {
    /// The region of each initial component.
    pub region: Vec<u32>,
    /// How many.
    pub count: usize,
    /// The edges that cross between regions.
    pub crossing: Vec<u32>,
}

/// The regions that grow from the `n0` initial components `comp0` across
/// pairs where the [`SHARES`] of the crossing `gentle` edges fit within
/// `fit` (`resid`: [`residuals`]).
pub(super) fn regions(
    edges: &Edges,
    comp0: &[u32],
    n0: usize,
    resid: &[f64],
    fit: f64,
    gentle: &[bool],
) -> Regions {
    // Rounds at decreasing fitting shares, each repeated until nothing
    // joins, so that a small component at a silhouette joins its own
    // surface (where nearly all its edges fit) before a chance fit glues it
    // to the surface behind.
    let mut uf = UnionFind::new(n0);
    let mut crossing: Vec<u32> = (0..edges.len() as u32)
        .filter(|&e| comp0[edges.a[e as usize] as usize] != comp0[edges.b[e as usize] as usize])
        .collect();
    for share in SHARES {
        loop {
            let keyed = group(edges, comp0, &mut |c| uf.find(c), &crossing);
            crossing = keyed.iter().map(|&(_, e)| e).collect();
            let mut joins = Vec::new();
            for run in keyed.chunk_by(|x, y| x.0 == y.0) {
                let fits = run
                    .iter()
                    .filter(|&&(_, e)| gentle[e as usize] && resid[e as usize].abs() < fit)
                    .count();
                let n = run.iter().filter(|&&(_, e)| gentle[e as usize]).count();
                if fits >= 1 && fits as f64 >= share * n as f64 {
                    joins.push(run[0].0);
                }
            }
            if joins.is_empty() {
                break;
            }
            for key in joins {
                uf.union((key >> 32) as u32, key as u32);
            }
        }
    }
    let (region, count) = uf.labels();
    Regions {
        region,
        count,
        crossing,
    }
}

/// Moves `u` (log depth per unknown) by one offset per piece; `comp0` are
/// the initial continuous components, `regions` the [`regions`] of `u`'s
/// residuals `resid`, `has_prior` says which unknowns hold depth-prior
/// values. Returns the piece pairs moved.
pub(super) fn piece_consensus(
    edges: &Edges,
    comp0: &[u32],
    regions: &Regions,
    resid: &[f64],
    u: &mut [f64],
    has_prior: &dyn Fn(usize) -> bool,
) -> usize {
    let (region, n_region, crossing) = (&regions.region, regions.count, &regions.crossing);
    let mut size = vec![0usize; n_region];
    let mut anchored = vec![false; n_region];
    for (i, &c) in comp0.iter().enumerate() {
        size[region[c as usize] as usize] += 1;
        anchored[region[c as usize] as usize] |= has_prior(i);
    }
    // Big pairs: (target for s_lo - s_hi, weight, lo, hi).
    let keyed = group(edges, comp0, &mut |c| region[c as usize], crossing);
    let mut pairs: Vec<(f64, f64, u32, u32)> = Vec::new();
    let mut moved = 0;
    let mut v = Vec::new();
    for run in keyed.chunk_by(|x, y| x.0 == y.0) {
        let (lo, hi) = ((run[0].0 >> 32) as u32, run[0].0 as u32);
        if run.len() < MIN_EDGES
            || size[lo as usize] < MIN_PIXELS
            || size[hi as usize] < MIN_PIXELS
            || (anchored[lo as usize] && anchored[hi as usize])
        {
            // Too small, or both placed by the depth prior.
            continue;
        }
        // Residuals oriented lo -> hi, suspect edges left out.
        v.clear();
        v.extend(run.iter().filter_map(|&(_, e)| {
            let e = e as usize;
            let r = resid[e];
            let lo_first = region[comp0[edges.a[e] as usize] as usize] == lo;
            r.is_finite().then_some(if lo_first { r } else { -r })
        }));
        if v.is_empty() {
            continue;
        }
        v.sort_unstable_by(f64::total_cmp);
        let (mut best, mut first, mut start) = (0usize, 0usize, 0usize);
        for end in 0..v.len() {
            while v[end] - v[start] > WINDOW {
                start += 1;
            }
            if end + 1 - start > best {
                best = end + 1 - start;
                first = start;
            }
        }
        let mode = 0.5 * (v[first + (best - 1) / 2] + v[first + best / 2]);
        let now = v.iter().filter(|r| r.abs() < 0.5 * WINDOW).count();
        if (best as f64) < DOMINANCE * now.max(1) as f64 {
            // The current offset holds about as many: it stays.
            pairs.push((0.0, now as f64, lo, hi));
        } else {
            moved += 1;
            // Residuals become r + s_lo - s_hi: the mode goes to 0.
            pairs.push((-mode, best as f64, lo, hi));
        }
    }
    if moved == 0 {
        return 0;
    }
    // A maximum spanning forest: each piece takes its offset from its
    // strongest link, and a loop of weak links cannot pull apart two big
    // pieces that a strong pair holds.
    pairs.sort_by(|x, y| y.1.total_cmp(&x.1).then((x.2, x.3).cmp(&(y.2, y.3))));
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_region];
    let mut forest = UnionFind::new(n_region);
    for &(t, _, a, b) in &pairs {
        if forest.union(a, b) {
            adj[a as usize].push((b as usize, t));
            adj[b as usize].push((a as usize, -t));
        }
    }
    let mut roots: Vec<usize> = (0..n_region).filter(|&r| !adj[r].is_empty()).collect();
    // Pieces with prior pixels first: a tree takes its place from the prior.
    roots.sort_by(|&x, &y| {
        (anchored[y], size[y])
            .cmp(&(anchored[x], size[x]))
            .then(x.cmp(&y))
    });
    let mut shift = vec![f64::NAN; n_region];
    for root in roots {
        if shift[root].is_finite() {
            continue;
        }
        shift[root] = 0.0;
        let mut stack = vec![root];
        while let Some(i) = stack.pop() {
            for &(j, t) in &adj[i] {
                if !shift[j].is_finite() {
                    // t is the target of s_i - s_j.
                    shift[j] = shift[i] - t;
                    stack.push(j);
                }
            }
        }
    }
    u.par_iter_mut()
        .with_min_len(super::PAR_MIN)
        .zip(comp0.par_iter())
        .for_each(|(ui, &c)| {
            let s = shift[region[c as usize] as usize];
            if s.is_finite() {
                *ui += s;
            }
        });
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cc::edges::test_roof;
    use crate::cc::initial_components;

    /// The piece consensus at fit 1e-4, every edge gentle, no prior.
    fn consensus(edges: &Edges, comp0: &[u32], n0: usize, u: &mut [f64]) -> usize {
        let resid = residuals(edges, u);
        let regs = regions(edges, comp0, n0, &resid, 1e-4, &vec![true; edges.len()]);
        piece_consensus(edges, comp0, &regs, &resid, u, &|_| false)
    }

    /// The relative log offset of the right plane after the piece
    /// consensus, started 5e-3 (0.5 %) too far: no crease edge fits.
    fn moved_back(cx: f64) -> f64 {
        let (edges, _, truth, right) = test_roof(cx, 1.0);
        let (comp0, n0) = initial_components(&edges, truth.len());
        assert_eq!(n0, 2, "one component per plane");
        let mut u: Vec<f64> = truth
            .iter()
            .zip(&right)
            .map(|(t, &r)| t + if r { 5e-3 } else { 0.0 })
            .collect();
        assert_eq!(consensus(&edges, &comp0, n0, &mut u), 1);
        let off: Vec<(f64, bool)> = u
            .iter()
            .zip(&truth)
            .map(|(a, b)| a - b)
            .zip(right)
            .collect();
        let first = |side: bool| off.iter().find(|o| o.1 == side).unwrap().0;
        let (l, r) = (first(false), first(true));
        let rigid = off
            .iter()
            .all(|&(o, side)| (o - if side { r } else { l }).abs() < 1e-12);
        assert!(rigid, "pieces move rigidly");
        r - l
    }

    #[test]
    fn a_piece_that_sits_off_its_crease_moves_back() {
        let rel = moved_back(23.5);
        assert!(rel.abs() < 1e-9, "crease on the midpoints: error {rel:.2e}");
        // 0.2 px off the midpoints the crease edges share a bias of about
        // 2e-4, and the piece follows them there (the midpoint rule's limit,
        // the suite's occ12): within the window, not back at 5e-3.
        let rel = moved_back(23.7);
        assert!(rel.abs() < WINDOW, "crease 0.2 px off: error {rel:.2e}");
    }

    #[test]
    fn pieces_that_already_fit_are_left_bit_for_bit() {
        let (edges, _, truth, _) = test_roof(23.5, 1.0);
        let (comp0, n0) = initial_components(&edges, truth.len());
        let mut u = truth.clone();
        assert_eq!(consensus(&edges, &comp0, n0, &mut u), 0);
        assert!(u
            .iter()
            .zip(&truth)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
