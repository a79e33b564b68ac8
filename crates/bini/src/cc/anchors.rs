//! Issue 18: which pieces' depths the normals fix.
//!
//! Parts that meet only at occlusion jumps have relative depths that no
//! normal sees: cc (like every mode) puts them somewhere, and the user
//! should know which. After the refinement the log depth splits into
//! regions as in the piece consensus ([`pieces::regions`], fit [`FIT`]);
//! two regions (then two groups of them, to a fixpoint) are *linked* where
//! at least [`LINK_MIN_EDGES`] of their crossing edges fit within
//! [`LINK_FIT`], counting only edges whose prediction two degrees of normal
//! error cannot move out of that window ([`informative_edges`]: near a
//! silhouette every offset fits). The largest group is the reference, and
//! a group holding depth-prior pixels has its own depth; every other
//! group's depth relative to them is unknown.
//!
//! It is a guide, not a proof (docs/validation.md). Jump edges also fit
//! where the solve put a part at one of its jump heights, and near-contact
//! jumps can hold as many fitting edges as contacts: on the occlusion
//! suite at full size three of the eight scenes of separate parts come out
//! as one piece, while Spot's head in occ13 is called unknown at all five
//! sub-pixel shifts and no touching contact is; two box faces of about 900
//! pixels seen at grazing angles are called unknown though within 1.5 mm.
//! At half size both errors grow (the bunny of occ10 6.6k pixels off but
//! called known at two shifts, 2-6k pixels within 2 mm called unknown).

use rayon::prelude::*;
use relief_geom::UnionFind;

use super::edges::Edges;
use super::pieces;

/// Fit tolerance (log depth) of the regions and of a link's edges.
pub(super) const FIT: f64 = 1e-4;
/// A link needs at least this many fitting crossing edges.
pub(super) const LINK_MIN_EDGES: usize = 32;
/// Window (log depth) of a link's fitting edges.
pub(super) const LINK_FIT: f64 = 3e-4;

/// Normal error (degrees) that a link's edges must tolerate: an edge whose
/// predicted log ratio would move by more than [`LINK_FIT`] under it does
/// not count toward a link ([`informative_edges`]). Measured on the
/// occlusion suite (docs/validation.md): 1 degree let chance fits link
/// Spot's head at three of five sub-pixel shifts and at two of five with 1
/// degree of noise, 2 degrees at none; 3 degrees split more faces off at
/// half size.
pub(super) const NORMAL_ERROR_DEG: f64 = 2.0;

/// Per edge: does its predicted log ratio move by less than [`LINK_FIT`]
/// when its normals turn by [`NORMAL_ERROR_DEG`]? Across an edge of `l`
/// pixels the tangent plane of a normal at angle theta from the view ray
/// predicts a log ratio of about `(l / f) tan theta`, which moves by
/// `(l / f) d theta / cos^2 theta`: near a silhouette (cos theta -> 0) any
/// offset fits within a degree, so such edges say nothing about how two
/// parts meet. (`focal_px`: the focal length in pixels, cos theta taken as
/// the smaller |n_z| of the two unit normals `units`, per unknown.)
pub(super) fn informative_edges(edges: &Edges, units: &[[f64; 3]], focal_px: f64) -> Vec<bool> {
    let delta = NORMAL_ERROR_DEG.to_radians();
    let nz = |i: u32| units[i as usize][2].abs();
    (0..edges.len())
        .into_par_iter()
        .with_min_len(super::PAR_MIN)
        .map(|e| {
            let (dc, dr) = super::edges::FORWARD[edges.dir[e] as usize];
            let len = ((dc * dc + dr * dr) as f64).sqrt();
            let c = nz(edges.a[e]).min(nz(edges.b[e]));
            len * delta < LINK_FIT * focal_px * c * c
        })
        .collect()
}

/// With a depth prior: moves each group that holds prior pixels, rigidly
/// in log depth, by the median of its prior residuals where that exceeds
/// [`LINK_FIT`] (the group's shape is what its fitting edges say; one
/// prior pixel then places a whole piece that the scale IRLS left hanging
/// on its jump edges). `prior_log`: per unknown the prior's log depth or
/// NaN. Groups without prior pixels move with the largest group that has
/// some. Returns the groups with prior pixels moved.
#[allow(clippy::too_many_arguments)]
pub(super) fn move_to_prior(
    edges: &Edges,
    comp0: &[u32],
    n0: usize,
    gentle: &[bool],
    u: &mut [f64],
    informative: &[bool],
    prior_log: &[f64],
    pixels: &[u32],
    width: usize,
) -> usize {
    let has_prior = |i: usize| prior_log[i].is_finite();
    let (label, groups) = groups(
        edges,
        comp0,
        n0,
        gentle,
        u,
        informative,
        &has_prior,
        pixels,
        width,
    );
    let mut resid: Vec<Vec<f64>> = vec![Vec::new(); groups.len()];
    for (i, &l) in label.iter().enumerate() {
        if has_prior(i) {
            resid[l as usize].push(prior_log[i] - u[i]);
        }
    }
    let mut shift: Vec<Option<f64>> = resid
        .into_iter()
        .map(|mut v| {
            if v.is_empty() {
                return None;
            }
            v.sort_unstable_by(f64::total_cmp);
            let m = 0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2]);
            Some(if m.abs() > LINK_FIT { m } else { 0.0 })
        })
        .collect();
    // Groups without prior pixels keep their place relative to the largest
    // group with some (groups are sorted by size).
    let follow = shift.iter().flatten().next().copied().unwrap_or(0.0);
    for s in shift.iter_mut() {
        s.get_or_insert(follow);
    }
    let shift: Vec<f64> = shift.into_iter().map(|s| s.unwrap_or(follow)).collect();
    for (ui, &l) in u.iter_mut().zip(&label) {
        *ui += shift[l as usize];
    }
    (0..groups.len())
        .filter(|&g| groups[g].prior_pixels > 0 && shift[g] != 0.0)
        .count()
}

/// One group of linked regions.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Group {
    /// Unknowns in it.
    pub pixels: usize,
    /// Of them, with a depth-prior value.
    pub prior_pixels: usize,
    /// Its depth is fixed: the reference group, or one with prior pixels.
    pub known: bool,
    /// In the group's largest initial component, the unknown nearest to
    /// that component's centroid (on the grid).
    pub sample: u32,
}

/// Per unknown its group (groups sorted by size, largest first), and the
/// groups. `comp0`: the `n0` initial components; `gentle`:
/// [`pieces::gentle_edges`] (the regions grow from `u`'s residuals as in
/// the piece consensus); `u`: the log depth; `informative`:
/// [`informative_edges`]; `has_prior`: per unknown, whether
/// the prior holds a value there; `pixels`, `width`: the grid index of
/// each unknown and the grid width (for the samples).
#[allow(clippy::too_many_arguments)]
pub(super) fn groups(
    edges: &Edges,
    comp0: &[u32],
    n0: usize,
    gentle: &[bool],
    u: &[f64],
    informative: &[bool],
    has_prior: &dyn Fn(usize) -> bool,
    pixels: &[u32],
    width: usize,
) -> (Vec<u32>, Vec<Group>) {
    let resid = pieces::residuals(edges, u);
    let regions = pieces::regions(edges, comp0, n0, &resid, FIT, gentle);
    let (region, n_region) = (&regions.region, regions.count);
    let mut uf = UnionFind::new(n_region);
    let mut crossing = regions.crossing;
    loop {
        let keyed = pieces::group(
            edges,
            comp0,
            &mut |c| uf.find(region[c as usize]),
            &crossing,
        );
        crossing = keyed.iter().map(|&(_, e)| e).collect();
        let mut joins = Vec::new();
        for run in keyed.chunk_by(|x, y| x.0 == y.0) {
            let inside = run
                .iter()
                .filter(|&&(_, e)| informative[e as usize] && resid[e as usize].abs() < LINK_FIT)
                .count();
            if inside >= LINK_MIN_EDGES {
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
    let (of_region, n_group) = uf.labels();
    let group_of = |i: usize| of_region[region[comp0[i] as usize] as usize] as usize;
    // Sizes and prior pixels per group; sizes and centroids per initial
    // component.
    let mut acc = vec![(0usize, 0usize); n_group];
    let mut comp_acc = vec![(0usize, 0f64, 0f64); n0];
    for i in 0..u.len() {
        let g = &mut acc[group_of(i)];
        g.0 += 1;
        g.1 += usize::from(has_prior(i));
        let c = &mut comp_acc[comp0[i] as usize];
        let p = pixels[i] as usize;
        c.0 += 1;
        c.1 += (p % width) as f64;
        c.2 += (p / width) as f64;
    }
    let mut order: Vec<usize> = (0..n_group).collect();
    order.sort_by(|&a, &b| acc[b].0.cmp(&acc[a].0).then(a.cmp(&b)));
    let mut rank = vec![0u32; n_group];
    for (r, &g) in order.iter().enumerate() {
        rank[g] = r as u32;
    }
    let any_prior = acc.iter().any(|g| g.1 > 0);
    let mut out: Vec<Group> = order
        .iter()
        .enumerate()
        .map(|(r, &g)| Group {
            pixels: acc[g].0,
            prior_pixels: acc[g].1,
            known: if any_prior { acc[g].1 > 0 } else { r == 0 },
            sample: u32::MAX,
        })
        .collect();
    let label: Vec<u32> = (0..u.len()).map(|i| rank[group_of(i)]).collect();
    // The sample: in the group's largest initial component, the member
    // nearest to that component's centroid (a prior pixel there moves a
    // big component, which its fitting edges keep with its group; a small
    // one at the sample could be pulled away from it).
    let mut big = vec![u32::MAX; n_group];
    for i in 0..u.len() {
        let (l, c) = (label[i] as usize, comp0[i]);
        if big[l] == u32::MAX || comp_acc[c as usize].0 > comp_acc[big[l] as usize].0 {
            big[l] = c;
        }
    }
    let mut best = vec![f64::INFINITY; n_group];
    for (i, &l) in label.iter().enumerate() {
        let c = comp0[i];
        if c != big[l as usize] {
            continue;
        }
        let (n, sx, sy) = comp_acc[c as usize];
        let (cx, cy) = (sx / n as f64, sy / n as f64);
        let p = pixels[i] as usize;
        let d = ((p % width) as f64 - cx).powi(2) + ((p / width) as f64 - cy).powi(2);
        if d < best[l as usize] {
            best[l as usize] = d;
            out[l as usize].sample = i as u32;
        }
    }
    (label, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cc::edges::{test_graph, test_roof};
    use crate::cc::initial_components;
    use relief_geom::{normalize3, Intrinsics};

    /// The groups of `test_roof(23.5, jump)`'s true log depth.
    fn roof_groups(jump: f64) -> (Vec<u32>, Vec<Group>) {
        let (edges, pixels, u, _) = test_roof(23.5, jump);
        let (comp0, n0) = initial_components(&edges, u.len());
        assert_eq!(n0, 2, "one component per plane");
        let all = vec![true; edges.len()];
        groups(&edges, &comp0, n0, &all, &u, &all, &|_| false, &pixels, 48)
    }

    /// The roof with its right plane 5e-3 too far, after `move_to_prior`
    /// with the true log depth at the first pixel of each side in `sides`:
    /// (error of the left plane, of the right), each the same at every pixel.
    fn moved_to_prior(sides: &[bool]) -> (f64, f64) {
        let (edges, pixels, truth, right) = test_roof(23.5, 1.0);
        let (comp0, n0) = initial_components(&edges, truth.len());
        let mut u: Vec<f64> = truth
            .iter()
            .zip(&right)
            .map(|(t, &r)| t + if r { 5e-3 } else { 0.0 })
            .collect();
        let mut prior = vec![f64::NAN; u.len()];
        for &side in sides {
            let i = right.iter().position(|&r| r == side).unwrap();
            prior[i] = truth[i];
        }
        let all = vec![true; edges.len()];
        let moved = move_to_prior(&edges, &comp0, n0, &all, &mut u, &all, &prior, &pixels, 48);
        assert_eq!(moved, 1, "the right plane moves, the left one fits");
        let err: Vec<(f64, bool)> = u
            .iter()
            .zip(&truth)
            .map(|(a, b)| a - b)
            .zip(right)
            .collect();
        let first = |side: bool| err.iter().find(|e| e.1 == side).unwrap().0;
        let (l, r) = (first(false), first(true));
        assert!(
            err.iter()
                .all(|&(e, side)| (e - if side { r } else { l }).abs() < 1e-12),
            "pieces move rigidly"
        );
        (l, r)
    }

    #[test]
    fn one_prior_pixel_places_a_whole_piece() {
        // A prior pixel on each plane: both exact.
        let (l, r) = moved_to_prior(&[false, true]);
        assert!(
            l.abs() < 1e-12 && r.abs() < 1e-12,
            "errors {l:.2e}, {r:.2e}"
        );
        // Only on the right plane: it is exact, and the left one keeps its
        // place relative to it (its depth is unknown).
        let (l, r) = moved_to_prior(&[true]);
        assert!(r.abs() < 1e-12, "right plane error {r:.2e}");
        assert!(
            (l - r + 5e-3).abs() < 1e-12,
            "relative offset {:.2e}",
            l - r
        );
    }

    #[test]
    fn planes_that_meet_at_a_crease_are_one_piece() {
        let (label, groups) = roof_groups(1.0);
        assert_eq!(groups.len(), 1);
        assert!(groups[0].known && label.iter().all(|&l| l == 0));
    }

    #[test]
    fn a_plane_behind_a_jump_is_its_own_piece_of_unknown_depth() {
        // 2 % further: about 2 mm at 100 mm, no crossing edge fits.
        let (label, groups) = roof_groups(1.02);
        assert_eq!(groups.len(), 2);
        assert!(groups[0].known && !groups[1].known);
        assert_eq!(groups[0].pixels + groups[1].pixels, label.len());
        assert_eq!(groups[0].pixels, groups[1].pixels, "24 columns each");
        // The sample lies in its piece, near its centroid (column 35.5).
        let s = groups[1].sample as usize;
        assert_eq!(label[s], 1);
    }

    #[test]
    fn grazing_edges_do_not_count_toward_a_link() {
        // f = 600 px, two degrees: an axis edge needs cos theta > 0.44.
        let (edges, pixels) = test_graph(
            4,
            1,
            &Intrinsics {
                fx: 600.0,
                fy: 600.0,
                cx: 1.5,
                cy: 0.0,
            },
            |_| false,
            |g| {
                if g < 2 {
                    [0.0, 0.0, -1.0]
                } else {
                    normalize3([1.0, 0.0, -0.1])
                }
            },
        );
        let normals = relief_geom::NormalMap::from_vec(
            4,
            1,
            (0..4)
                .map(|g| {
                    if g < 2 {
                        [0.0, 0.0, -1.0]
                    } else {
                        normalize3([1.0, 0.0, -0.1])
                    }
                })
                .collect(),
        )
        .unwrap();
        let units = super::pieces::unit_normals(&pixels, &normals);
        let inf = informative_edges(&edges, &units, 600.0);
        for e in 0..edges.len() {
            let grazing = edges.b[e] >= 2;
            assert_eq!(inf[e], !grazing, "edge {e}");
        }
    }
}
