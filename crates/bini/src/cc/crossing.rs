//! The edges between components, as the scale IRLS reads them.
//!
//! Between two merges the per-pixel fill `f` and the component labels are
//! fixed, and a pixel's log depth is `u_i = f_i + s_{comp(i)}`. So everything
//! an iteration reads per crossing edge (its endpoints' `f` and components,
//! the far-side edges that its bilateral weight compares with, the scales of
//! BiNI's equations) is gathered once per merge into one record per edge, and
//! the iterations stream those records, reading only the small vector of
//! scales at random. The arithmetic is the per-pixel formula's, operation for
//! operation, so the results are bit-identical to evaluating on `u`.

use super::edges::{Edges, NO_EDGE};
use super::{outlier_factor, sigmoid, PAR_MIN, SUSPECT_WEIGHT};
use rayon::prelude::*;
use relief_geom::UnionFind;

/// One endpoint's far-side edge (the edge on the other side of that
/// endpoint, along the same line), for the bilateral weight.
#[derive(Clone, Copy, Debug)]
struct Side {
    /// The endpoint's squared equation scale.
    scale2: f64,
    /// `f` at the far-side edge's two ends.
    f: [f64; 2],
    /// Their components; `u32::MAX` in the first: no far-side edge.
    comp: [u32; 2],
}

/// One crossing edge `a -> b`.
#[derive(Clone, Copy, Debug)]
pub(super) struct CrossEdge {
    fa: f64,
    fb: f64,
    log_ratio: f64,
    /// `log_ratio - f_a + f_b`: the edge's target for `s_a - s_b`.
    pub target: f64,
    /// 1, or the suspect edges' weight.
    base: f64,
    /// Components of `a` and `b`.
    pub ca: u32,
    pub cb: u32,
    /// The edge's index in [`Edges`].
    pub edge: u32,
    side: [Side; 2],
}

impl CrossEdge {
    /// `u_a - u_b` with `u = f + s[comp]`.
    #[inline]
    fn diff(&self, s: &[f64]) -> f64 {
        (self.fa + s[self.ca as usize]) - (self.fb + s[self.cb as usize])
    }

    /// The log-depth residual `u_a - u_b - log_ratio`.
    #[inline]
    pub fn residual(&self, s: &[f64]) -> f64 {
        self.diff(s) - self.log_ratio
    }

    /// The IRLS weight: the base weight alone (`uniform`), or times BiNI's
    /// bilateral weight and the soft outlier factor of the residual.
    ///
    /// The bilateral weight comes from log-depth differences (BiNI weighs by
    /// the differences of the current depth, not by residuals): the sum of
    /// the two endpoints' one-sided weights, each
    /// `sigmoid(k s^2 (d_opposite^2 - d^2))` with `d` the log-depth
    /// difference along the edge and `d_opposite` along the edge on the far
    /// side of that endpoint (0.5 when there is none); `s` is the pixel's
    /// focal length times facing cosine, the scale of BiNI's perspective
    /// equations.
    #[inline]
    pub fn weight(&self, s: &[f64], k: f64, uniform: bool) -> f64 {
        if uniform {
            return self.base;
        }
        let de = self.diff(s);
        let r = de - self.log_ratio;
        let side = |sd: &Side| {
            if sd.comp[0] == u32::MAX {
                0.5
            } else {
                let dopp = (sd.f[0] + s[sd.comp[0] as usize]) - (sd.f[1] + s[sd.comp[1] as usize]);
                sigmoid(sd.scale2 * (dopp * dopp - de * de), k)
            }
        };
        let bilateral = side(&self.side[0]) + side(&self.side[1]);
        self.base * bilateral * outlier_factor(r)
    }
}

/// Edges whose endpoints lie in different components.
pub(super) fn crossing_edges(edges: &Edges, comp: &[u32]) -> Vec<u32> {
    (0..edges.len() as u32)
        .filter(|&e| comp[edges.a[e as usize] as usize] != comp[edges.b[e as usize] as usize])
        .collect()
}

/// The records of the edges `crossing`, for fill `f`, labels `comp` and
/// squared equation scales `scale2` (per pixel).
pub(super) fn gather(
    edges: &Edges,
    crossing: &[u32],
    f: &[f64],
    comp: &[u32],
    scale2: &[f64],
) -> Vec<CrossEdge> {
    let side = |p: usize, opposite: u32| {
        if opposite == NO_EDGE {
            Side {
                scale2: scale2[p],
                f: [0.0; 2],
                comp: [u32::MAX; 2],
            }
        } else {
            let o = opposite as usize;
            let (oa, ob) = (edges.a[o] as usize, edges.b[o] as usize);
            Side {
                scale2: scale2[p],
                f: [f[oa], f[ob]],
                comp: [comp[oa], comp[ob]],
            }
        }
    };
    crossing
        .par_iter()
        .with_min_len(PAR_MIN)
        .map(|&e| {
            let e = e as usize;
            let (a, b) = (edges.a[e] as usize, edges.b[e] as usize);
            let d = edges.dir[e] as usize;
            CrossEdge {
                fa: f[a],
                fb: f[b],
                log_ratio: edges.log_ratio[e],
                target: edges.log_ratio[e] - f[a] + f[b],
                base: if edges.suspect[e] {
                    SUSPECT_WEIGHT
                } else {
                    1.0
                },
                ca: comp[a],
                cb: comp[b],
                edge: e as u32,
                side: [
                    side(a, edges.dirs[8 * a + 4 + d]),
                    side(b, edges.dirs[8 * b + d]),
                ],
            }
        })
        .collect()
}

/// Each component's Boruvka pick: the index of its crossing edge with the
/// smallest |residual| (suspect edges and edges that disagree with their
/// pair's consensus, `agree < 0.5`, last; the first in record order on
/// ties), `u32::MAX` where none crosses.
pub(super) fn picks(cross: &[CrossEdge], agree: &[f64], s: &[f64], n_comp: usize) -> Vec<u32> {
    let mut best = vec![(f64::INFINITY, u32::MAX); n_comp];
    for (j, x) in cross.iter().enumerate() {
        let r = x.residual(s).abs();
        let r = if x.base != 1.0 { r + 1e3 } else { r };
        let r = if agree[j] < 0.5 { r + 1e2 } else { r };
        for c in [x.ca, x.cb] {
            let slot = &mut best[c as usize];
            if r < slot.0 {
                *slot = (r, j as u32);
            }
        }
    }
    best.into_iter().map(|(_, j)| j).collect()
}

/// Boruvka step: each component picks its crossing edge ([`picks`]) and
/// components merge along the picks. Returns the new label of every old
/// component and the new count.
pub(super) fn boruvka(
    cross: &[CrossEdge],
    agree: &[f64],
    s: &[f64],
    n_comp: usize,
) -> (Vec<u32>, usize) {
    let mut cuf = UnionFind::new(n_comp);
    for j in picks(cross, agree, s, n_comp) {
        if j != u32::MAX {
            let x = &cross[j as usize];
            cuf.union(x.ca, x.cb);
        }
    }
    cuf.labels()
}

/// Per crossing edge, how well its target agrees with the consensus of its
/// component pair: 1 when `width` is 0, when the pair has fewer than
/// `min_edges` edges, or when it is not contested (fewer than the fraction
/// `contested` of its edges lie more than `3 width` from the consensus).
///
/// The targets of one pair's edges are each a guess of the pair's relative
/// log scale. Where two parts touch along a visible crease and also meet at
/// occlusion jumps, the crease edges agree with each other to a small
/// fraction of the jumps' spread, while the jump edges scatter with the jump
/// height. The consensus is the median of the targets inside the densest
/// window of width `2 width`; an edge's agreement is
/// `1 / (1 + (d / width)^2)^2`, `d` its target's distance from the consensus
/// (0.92 at `d = width / 5`, 0.25 at `width`, 5e-4 at `6.7 width`).
pub(super) fn consensus(
    cross: &[CrossEdge],
    pairs: &Pairs,
    width: f64,
    min_edges: usize,
    contested: f64,
) -> Vec<f64> {
    let mut agree = vec![1.0; cross.len()];
    if width <= 0.0 || cross.is_empty() {
        return agree;
    }
    let n_pairs = pairs.ends.len();
    let mut start = vec![0u32; n_pairs + 1];
    for &p in &pairs.of_edge {
        start[p as usize + 1] += 1;
    }
    for p in 0..n_pairs {
        start[p + 1] += start[p];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; cross.len()];
    for (j, &p) in pairs.of_edge.iter().enumerate() {
        order[next[p as usize] as usize] = j as u32;
        next[p as usize] += 1;
    }
    // Oriented targets (s_lo - s_hi) per pair, and each pair's consensus.
    let oriented = |j: usize| {
        let x = &cross[j];
        if x.ca < x.cb {
            x.target
        } else {
            -x.target
        }
    };
    let centre: Vec<f64> = (0..n_pairs)
        .into_par_iter()
        .with_min_len(64)
        .map(|p| {
            let ids = &order[start[p] as usize..start[p + 1] as usize];
            if ids.len() < min_edges {
                return f64::NAN;
            }
            let mut t: Vec<f64> = ids.iter().map(|&j| oriented(j as usize)).collect();
            t.sort_unstable_by(f64::total_cmp);
            let (mut best, mut lo_best, mut lo) = (0usize, 0usize, 0usize);
            for hi in 0..t.len() {
                while t[hi] - t[lo] > 2.0 * width {
                    lo += 1;
                }
                if hi + 1 - lo > best {
                    best = hi + 1 - lo;
                    lo_best = lo;
                }
            }
            let window = &t[lo_best..lo_best + best];
            let m = window.len();
            let c = if m % 2 == 1 {
                window[m / 2]
            } else {
                0.5 * (window[m / 2 - 1] + window[m / 2])
            };
            let outside = t.iter().filter(|&&x| (x - c).abs() > 3.0 * width).count();
            if (outside as f64) < contested * t.len() as f64 {
                f64::NAN
            } else {
                c
            }
        })
        .collect();
    agree
        .par_iter_mut()
        .with_min_len(PAR_MIN)
        .enumerate()
        .for_each(|(j, a)| {
            let c = centre[pairs.of_edge[j] as usize];
            if c.is_finite() {
                let d = (oriented(j) - c) / width;
                let q = 1.0 + d * d;
                *a = 1.0 / (q * q);
            }
        });
    agree
}

/// The records after a merge that moved every pixel's fill to
/// `f + s[comp]` and relabelled components by `relabel`: the edges that
/// still cross, in the same order, updated the way [`gather`] would compute
/// them from the new fill and labels (the same operations, so the same
/// bits), without touching the per-pixel tables.
pub(super) fn after_merge(cross: &[CrossEdge], s: &[f64], relabel: &[u32]) -> Vec<CrossEdge> {
    let side = |sd: &Side| {
        if sd.comp[0] == u32::MAX {
            *sd
        } else {
            let (c0, c1) = (sd.comp[0] as usize, sd.comp[1] as usize);
            Side {
                scale2: sd.scale2,
                f: [sd.f[0] + s[c0], sd.f[1] + s[c1]],
                comp: [relabel[c0], relabel[c1]],
            }
        }
    };
    cross
        .par_iter()
        .with_min_len(PAR_MIN)
        .filter(|x| relabel[x.ca as usize] != relabel[x.cb as usize])
        .map(|x| {
            let fa = x.fa + s[x.ca as usize];
            let fb = x.fb + s[x.cb as usize];
            CrossEdge {
                fa,
                fb,
                log_ratio: x.log_ratio,
                target: x.log_ratio - fa + fb,
                base: x.base,
                ca: relabel[x.ca as usize],
                cb: relabel[x.cb as usize],
                edge: x.edge,
                side: [side(&x.side[0]), side(&x.side[1])],
            }
        })
        .collect()
}

/// The distinct component pairs of the crossing edges.
pub(super) struct Pairs {
    pub ends: Vec<(u32, u32)>,
    pub weights: Vec<f64>,
    pub of_edge: Vec<u32>,
}

impl Pairs {
    /// The pairs in order of (smaller, larger) component: a counting sort by
    /// the smaller one, then a sort by the larger one inside each bucket.
    pub fn new(cross: &[CrossEdge], n_comp: usize) -> Self {
        let keys: Vec<(u32, u32)> = cross
            .iter()
            .map(|x| (x.ca.min(x.cb), x.ca.max(x.cb)))
            .collect();
        let mut start = vec![0u32; n_comp + 1];
        for &(lo, _) in &keys {
            start[lo as usize + 1] += 1;
        }
        for c in 0..n_comp {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut order = vec![0u32; keys.len()];
        for (j, &(lo, _)) in keys.iter().enumerate() {
            order[next[lo as usize] as usize] = j as u32;
            next[lo as usize] += 1;
        }
        for c in 0..n_comp {
            let bucket = &mut order[start[c] as usize..start[c + 1] as usize];
            if bucket.len() > 1 {
                bucket.sort_unstable_by_key(|&j| keys[j as usize].1);
            }
        }
        let mut ends = Vec::new();
        let mut of_edge = vec![0u32; keys.len()];
        for &j in &order {
            let kj = keys[j as usize];
            if ends.last() != Some(&kj) {
                ends.push(kj);
            }
            of_edge[j as usize] = (ends.len() - 1) as u32;
        }
        let weights = vec![0.0; ends.len()];
        Self {
            ends,
            weights,
            of_edge,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::edges::test_graph;
    use super::*;
    use relief_geom::Intrinsics;

    /// A 7 x 6 grid of varied normals, cut into components by columns, with
    /// a varied fill, scales and equation scales.
    fn setup() -> (Edges, Vec<u32>, usize, Vec<f64>, Vec<f64>, Vec<f64>) {
        let k = Intrinsics {
            fx: 40.0,
            fy: 45.0,
            cx: 3.1,
            cy: 2.4,
        };
        let (w, h) = (7, 6);
        let (edges, _) = test_graph(
            w,
            h,
            &k,
            |_| false,
            |i| [0.1 * (i % 5) as f64 - 0.2, 0.07 * (i % 3) as f64, -1.0],
        );
        let comp: Vec<u32> = (0..w * h).map(|i| ((i % w) / 2) as u32).collect();
        let n_comp = 4;
        let f: Vec<f64> = (0..w * h).map(|i| 0.013 * i as f64 - 0.2).collect();
        let s: Vec<f64> = (0..n_comp).map(|c| 0.3 - 0.11 * c as f64).collect();
        let scale2: Vec<f64> = (0..w * h).map(|i| 900.0 + 7.0 * i as f64).collect();
        (edges, comp, n_comp, f, s, scale2)
    }

    #[test]
    fn records_give_the_per_pixel_formulas_bit_for_bit() {
        let (edges, comp, _, f, s, scale2) = setup();
        let crossing = crossing_edges(&edges, &comp);
        assert!(!crossing.is_empty());
        let cross = gather(&edges, &crossing, &f, &comp, &scale2);
        let u: Vec<f64> = f
            .iter()
            .zip(&comp)
            .map(|(fi, &c)| fi + s[c as usize])
            .collect();
        let diff = |e: usize| u[edges.a[e] as usize] - u[edges.b[e] as usize];
        for (x, &e) in cross.iter().zip(&crossing) {
            let e = e as usize;
            let (a, b) = (edges.a[e] as usize, edges.b[e] as usize);
            assert_ne!(comp[a], comp[b]);
            let r = diff(e) - edges.log_ratio[e];
            assert_eq!(x.residual(&s).to_bits(), r.to_bits());
            assert_eq!(
                x.target.to_bits(),
                (edges.log_ratio[e] - f[a] + f[b]).to_bits()
            );
            // The bilateral weight straight from u and the edge tables.
            let d = edges.dir[e] as usize;
            let de = diff(e);
            let side = |p: usize, opposite: u32| {
                if opposite == NO_EDGE {
                    0.5
                } else {
                    let dopp = diff(opposite as usize);
                    sigmoid(scale2[p] * (dopp * dopp - de * de), 2.0)
                }
            };
            let bilateral = side(a, edges.dirs[8 * a + 4 + d]) + side(b, edges.dirs[8 * b + d]);
            let base = if edges.suspect[e] {
                SUSPECT_WEIGHT
            } else {
                1.0
            };
            let want = base * bilateral * outlier_factor(r);
            assert_eq!(x.weight(&s, 2.0, false).to_bits(), want.to_bits());
            assert_eq!(x.weight(&s, 2.0, true), base);
        }
    }

    #[test]
    fn pairs_are_sorted_distinct_and_map_every_edge() {
        let (edges, comp, n_comp, f, _, scale2) = setup();
        let crossing = crossing_edges(&edges, &comp);
        let cross = gather(&edges, &crossing, &f, &comp, &scale2);
        let pairs = Pairs::new(&cross, n_comp);
        // Columns 0-1, 2-3, 4-5, 6: neighbouring components only.
        assert_eq!(pairs.ends, vec![(0, 1), (1, 2), (2, 3)]);
        assert_eq!(pairs.weights, vec![0.0; 3]);
        for (x, &p) in cross.iter().zip(&pairs.of_edge) {
            assert_eq!(pairs.ends[p as usize], (x.ca.min(x.cb), x.ca.max(x.cb)));
        }
    }

    #[test]
    fn a_merge_updates_the_records_as_a_fresh_gather_would() {
        let (edges, comp, n_comp, f, s, scale2) = setup();
        let cross = gather(&edges, &crossing_edges(&edges, &comp), &f, &comp, &scale2);
        let (relabel, count) = boruvka(&cross, &vec![1.0; cross.len()], &s, n_comp);
        // Four components in a row: every one picks a neighbour, so the
        // count at least halves.
        assert!(count <= n_comp / 2 && count >= 1, "{count}");
        let merged = after_merge(&cross, &s, &relabel);
        let f2: Vec<f64> = f
            .iter()
            .zip(&comp)
            .map(|(fi, &c)| fi + s[c as usize])
            .collect();
        let comp2: Vec<u32> = comp.iter().map(|&c| relabel[c as usize]).collect();
        let fresh = gather(
            &edges,
            &crossing_edges(&edges, &comp2),
            &f2,
            &comp2,
            &scale2,
        );
        assert_eq!(merged.len(), fresh.len());
        // Debug prints every field, f64s exactly (shortest round trip).
        assert_eq!(format!("{merged:?}"), format!("{fresh:?}"));
    }
}
