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
//! rooted at its largest piece. With a depth prior, no piece that holds
//! prior pixels moves (the prior places it: `anchors::move_to_prior`): they
//! enter the forest as one tree, so each piece without prior pixels takes
//! its offset from its strongest chain of links to any of them, a link's
//! strength then counting only the informative edges at its offset
//! (`anchors::informative_edges`). Before (2026-12-25) a tree could reach
//! a second prior-holding piece through one without and move it off its
//! prior by a chance window (occ07 with 30 prior pixels per part: 10.2 mm,
//! now 4.0).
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
/// values (their pieces stay), `informative` which edges count toward a
/// link's strength when some do. Returns the piece pairs moved.
pub(super) fn piece_consensus(
    edges: &Edges,
    comp0: &[u32],
    regions: &Regions,
    resid: &[f64],
    u: &mut [f64],
    has_prior: &dyn Fn(usize) -> bool,
    informative: &[bool],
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
    let with_prior = anchored.iter().any(|&a| a);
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
        // Residuals oriented lo -> hi, suspect edges left out, each with
        // whether it is informative.
        v.clear();
        v.extend(run.iter().filter_map(|&(_, e)| {
            let e = e as usize;
            let r = resid[e];
            let lo_first = region[comp0[edges.a[e] as usize] as usize] == lo;
            r.is_finite()
                .then_some((if lo_first { r } else { -r }, informative[e]))
        }));
        if v.is_empty() {
            continue;
        }
        v.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let (mut best, mut first, mut start) = (0usize, 0usize, 0usize);
        for end in 0..v.len() {
            while v[end].0 - v[start].0 > WINDOW {
                start += 1;
            }
            if end + 1 - start > best {
                best = end + 1 - start;
                first = start;
            }
        }
        let mode = 0.5 * (v[first + (best - 1) / 2].0 + v[first + best / 2].0);
        let now = v.iter().filter(|r| r.0.abs() < 0.5 * WINDOW).count();
        // A link's strength in the forest: its edges at the offset it keeps;
        // with a prior only the informative ones (which prior-holding piece
        // a piece hangs on should not be decided by chance fits near
        // silhouettes).
        let strength = |from: f64, to: f64| {
            v.iter()
                .filter(|r| (r.1 || !with_prior) && r.0 >= from && r.0 <= to)
                .count() as f64
        };
        if (best as f64) < DOMINANCE * now.max(1) as f64 {
            // The current offset holds about as many: it stays.
            let w = strength(-0.5 * WINDOW, 0.5 * WINDOW);
            pairs.push((0.0, w, lo, hi));
        } else {
            moved += 1;
            // Residuals become r + s_lo - s_hi: the mode goes to 0.
            let w = strength(v[first].0, v[first + best - 1].0);
            pairs.push((-mode, w, lo, hi));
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
    // Pieces with prior pixels are one tree from the start: the prior places
    // each of them, and a piece without takes its offset from its strongest
    // link to any of them.
    let anchored_ids: Vec<u32> = (0..n_region as u32)
        .filter(|&r| anchored[r as usize])
        .collect();
    for w in anchored_ids.windows(2) {
        forest.union(w[0], w[1]);
    }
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
    // Pieces with prior pixels stay where they are (the prior places each
    // of them), also where a tree reaches one through pieces without.
    let mut shift: Vec<f64> = (0..n_region)
        .map(|r| if anchored[r] { 0.0 } else { f64::NAN })
        .collect();
    let mut seen = vec![false; n_region];
    for root in roots {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        shift[root] = 0.0;
        let mut stack = vec![root];
        while let Some(i) = stack.pop() {
            for &(j, t) in &adj[i] {
                if !seen[j] {
                    seen[j] = true;
                    if !anchored[j] {
                        // t is the target of s_i - s_j.
                        shift[j] = shift[i] - t;
                    }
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
        piece_consensus(
            edges,
            comp0,
            &regs,
            &resid,
            u,
            &|_| false,
            &vec![true; edges.len()],
        )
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

    /// Three planes side by side that meet at two creases (left `A`,
    /// middle `X`, right `B`: 0, 1, 2 per unknown), each its own continuous
    /// component, and the true log depth.
    fn three_planes() -> (Edges, Vec<u8>, Vec<f64>) {
        use crate::cc::edges::test_graph;
        use relief_geom::{dot3, Intrinsics};
        let (w, h) = (72, 24);
        let k = Intrinsics {
            fx: 600.0,
            fy: 600.0,
            cx: 35.3,
            cy: 11.5,
        };
        let ray = |g: usize| {
            [
                ((g % w) as f64 - k.cx) / k.fx,
                ((g / w) as f64 - k.cy) / k.fy,
                1.0,
            ]
        };
        // The middle plane sits 0.5 nearer: it shows between x = -/+1.67,
        // about 10 px either side of the centre.
        let planes = [
            (normalize3([0.3, 0.1, -1.0]), [0.0, 0.0, 100.0]),
            (normalize3([0.0, 0.1, -1.0]), [0.0, 0.0, 99.5]),
            (normalize3([-0.3, 0.1, -1.0]), [0.0, 0.0, 100.0]),
        ];
        let depth = |p: usize, g: usize| dot3(planes[p].0, planes[p].1) / dot3(planes[p].0, ray(g));
        let side = |g: usize| {
            (0..3)
                .min_by(|&a, &b| depth(a, g).total_cmp(&depth(b, g)))
                .unwrap()
        };
        let (edges, pixels) = test_graph(w, h, &k, |_| false, |g| planes[side(g)].0);
        let sides: Vec<u8> = pixels.iter().map(|&g| side(g as usize) as u8).collect();
        let u = pixels
            .iter()
            .map(|&g| depth(side(g as usize), g as usize).ln())
            .collect();
        (edges, sides, u)
    }

    #[test]
    fn no_piece_that_holds_prior_pixels_moves_not_even_through_one_without() {
        // A and B hold prior pixels; X sits 5e-3 too far and B 1e-2: no
        // crease fits. The middle piece goes back to one of them; before
        // (2026-12-25) the tree from A moved B along with it, off its prior.
        let (edges, sides, truth) = three_planes();
        let (comp0, n0) = initial_components(&edges, truth.len());
        assert_eq!(n0, 3, "one component per plane");
        let start: Vec<f64> = truth
            .iter()
            .zip(&sides)
            .map(|(t, &s)| t + [0.0, 5e-3, 1e-2][s as usize])
            .collect();
        let first = |side: u8| sides.iter().position(|&s| s == side).unwrap();
        let prior = [first(0), first(2)];
        let mut u = start.clone();
        let resid = residuals(&edges, &u);
        let regs = regions(&edges, &comp0, n0, &resid, 1e-4, &vec![true; edges.len()]);
        let informative = vec![true; edges.len()];
        let moved = piece_consensus(
            &edges,
            &comp0,
            &regs,
            &resid,
            &mut u,
            &|i| prior.contains(&i),
            &informative,
        );
        assert!(moved >= 1, "the middle piece moves");
        for (i, (&a, &b)) in u.iter().zip(&start).enumerate() {
            if sides[i] != 1 {
                assert_eq!(a.to_bits(), b.to_bits(), "a prior-holding piece moved");
            }
        }
        let off = |i: usize| u[i] - truth[i];
        let x = off(first(1));
        assert!(
            (x - off(first(0))).abs() < WINDOW || (x - off(first(2))).abs() < WINDOW,
            "the middle piece fits one neighbour: offset {x:.2e}"
        );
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
