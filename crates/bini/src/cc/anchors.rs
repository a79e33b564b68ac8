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
//! silhouette every offset fits), unless as many of those edges say that
//! each side is in front of the other ([`both_in_front`]: at an occlusion
//! the occluded side is the farther one all along, so edges beyond every
//! crease on both sides mean the solve put a part at a chance offset among
//! its jump heights). The largest group is the reference, and a group
//! holding depth-prior pixels has its own depth; every other group's depth
//! relative to them is unknown.
//!
//! It is a guide, not a proof (docs/validation.md). Where a jump looks like
//! a continuation (parallel faces, occ08) nothing in the normals tells it,
//! and near-contact jumps can hold as many fitting edges as contacts: on
//! the occlusion suite at full size occ07's parts and occ08's boxes come
//! out partly or wholly as one piece, while Spot's head in occ13 is called
//! unknown at all five sub-pixel shifts and no touching contact is; two box
//! faces of about 900 pixels seen at grazing angles are called unknown
//! though within 1.5 mm. At half size both errors grow (the bunny of occ10
//! 6.6k pixels off but called known at two shifts, 2-6k pixels within 2 mm
//! called unknown); with 3 degrees of noise the order test calls more
//! touching pieces unknown.

use rayon::prelude::*;
use relief_geom::{dot3, UnionFind};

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
    crease_range: &CreaseRange,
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
        crease_range,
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
    crease_range: &CreaseRange,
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
            if inside >= LINK_MIN_EDGES
                && !both_in_front(
                    edges,
                    u,
                    &run_lo(run, &mut |c| uf.find(region[c as usize]), comp0, edges),
                    run,
                    informative,
                    crease_range,
                )
            {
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

/// Per edge: the log ratio `ln(z_a / z_b)` with the crease at `a` and
/// with it at `b` (each tangent plane carried to the other pixel), in
/// either order: the ratios a continuous surface can show across the edge.
pub(super) type CreaseRange<'a> = dyn Fn(usize) -> (f64, f64) + Sync + 'a;

/// The crease range of `edges`' edge `e` from the unit normals `units` and
/// the `z = 1` rays of its pixels.
pub(super) fn crease_range(
    edges: &Edges,
    e: usize,
    units: &[[f64; 3]],
    ray: &dyn Fn(u32) -> [f64; 3],
) -> (f64, f64) {
    let (a, b) = (edges.a[e] as usize, edges.b[e] as usize);
    let (ra, rb) = (ray(a as u32), ray(b as u32));
    let (na, nb) = (units[a], units[b]);
    let at_a = (dot3(nb, rb) / dot3(nb, ra)).ln();
    let at_b = (dot3(na, rb) / dot3(na, ra)).ln();
    (at_a.min(at_b), at_a.max(at_b))
}

/// Per unknown of a run of crossing edges: whether `a` is on the run's
/// lower side.
fn run_lo(
    run: &[(u64, u32)],
    label: &mut dyn FnMut(u32) -> u32,
    comp0: &[u32],
    edges: &Edges,
) -> Vec<bool> {
    let lo = (run[0].0 >> 32) as u32;
    run.iter()
        .map(|&(_, e)| label(comp0[edges.a[e as usize] as usize]) == lo)
        .collect()
}

/// Do at least [`LINK_MIN_EDGES`] of the run's informative edges say that
/// the lower side is in front, and as many that the higher side is? An
/// edge says so where `u` puts its far pixel beyond what any crease between
/// the two pixel centres allows (`crease_range`), by more than
/// [`LINK_FIT`]. At an occlusion the occluded side is always the farther
/// one, so at the true offsets every such edge of a pair says the same; at
/// a chance offset among the jump heights (the solve puts a part where
/// some of its jump edges fit) some say one side, some the other.
fn both_in_front(
    edges: &Edges,
    u: &[f64],
    a_lo: &[bool],
    run: &[(u64, u32)],
    informative: &[bool],
    crease_range: &CreaseRange,
) -> bool {
    let (mut lo_behind, mut hi_behind) = (0usize, 0usize);
    for (&(_, e), &a_is_lo) in run.iter().zip(a_lo) {
        let e = e as usize;
        if !informative[e] || edges.suspect[e] {
            continue;
        }
        let x = u[edges.a[e] as usize] - u[edges.b[e] as usize];
        let (min, max) = crease_range(e);
        // x = ln(z_a / z_b) above the range: a is farther than a crease
        // allows.
        let a_behind = if x > max + LINK_FIT {
            true
        } else if x < min - LINK_FIT {
            false
        } else {
            continue;
        };
        if a_behind == a_is_lo {
            lo_behind += 1;
        } else {
            hi_behind += 1;
        }
    }
    lo_behind.min(hi_behind) >= LINK_MIN_EDGES
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cc::edges::{test_graph, test_roof};
    use crate::cc::initial_components;
    use relief_geom::{dot3, normalize3, Intrinsics};

    /// The groups of `test_roof(23.5, jump)`'s true log depth.
    fn roof_groups(jump: f64) -> (Vec<u32>, Vec<Group>) {
        let (edges, pixels, u, _) = test_roof(23.5, jump);
        let (comp0, n0) = initial_components(&edges, u.len());
        assert_eq!(n0, 2, "one component per plane");
        let all = vec![true; edges.len()];
        groups(
            &edges,
            &comp0,
            n0,
            &all,
            &u,
            &all,
            &|_| (f64::NEG_INFINITY, f64::INFINITY),
            &|_| false,
            &pixels,
            48,
        )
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
        let moved = move_to_prior(
            &edges,
            &comp0,
            n0,
            &all,
            &mut u,
            &all,
            &|_| (f64::NEG_INFINITY, f64::INFINITY),
            &prior,
            &pixels,
            48,
        );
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

    /// The graph, true log depth, side per unknown and crease range per edge.
    type TwoPlanes = (Edges, Vec<f64>, Vec<bool>, Vec<(f64, f64)>);

    /// Two planes on a 48 x 96 grid at f = 3000 px: `n1` left of column 24
    /// and `n2` right of it, or (`crease`) whichever is nearer (they meet
    /// along their intersection line). Returns the graph, the true log
    /// depth, whether each unknown is on the right plane, and each edge's
    /// crease range.
    fn two_planes(crease: bool, right_depth: f64) -> TwoPlanes {
        let (w, h) = (48, 96);
        let k = Intrinsics {
            fx: 3000.0,
            fy: 3000.0,
            cx: 23.5,
            cy: 47.5,
        };
        let ray = |g: usize| {
            [
                ((g % w) as f64 - k.cx) / k.fx,
                ((g / w) as f64 - k.cy) / k.fy,
                1.0,
            ]
        };
        let n1 = normalize3([0.1, 0.05, -1.0]);
        let n2 = normalize3([-0.1, -0.05, -1.0]);
        let z = |n: [f64; 3], depth: f64, g: usize| dot3(n, [0.0, 0.0, depth]) / dot3(n, ray(g));
        let right = |g: usize| {
            if crease {
                z(n2, right_depth, g) < z(n1, 100.0, g)
            } else {
                g % w >= 24
            }
        };
        let normal = |g: usize| if right(g) { n2 } else { n1 };
        let (edges, pixels) = test_graph(w, h, &k, |_| false, normal);
        let u: Vec<f64> = pixels
            .iter()
            .map(|&g| {
                let g = g as usize;
                if right(g) {
                    z(n2, right_depth, g).ln()
                } else {
                    z(n1, 100.0, g).ln()
                }
            })
            .collect();
        let side: Vec<bool> = pixels.iter().map(|&g| right(g as usize)).collect();
        let units: Vec<[f64; 3]> = pixels.iter().map(|&g| normal(g as usize)).collect();
        let ray_of = |i: u32| ray(pixels[i as usize] as usize);
        let ranges = (0..edges.len())
            .map(|e| crease_range(&edges, e, &units, &ray_of))
            .collect();
        (edges, u, side, ranges)
    }

    #[test]
    fn a_crease_between_pixel_centres_lies_in_the_crease_range() {
        let (edges, u, side, ranges) = two_planes(true, 100.0);
        let mut crossing = 0;
        for e in 0..edges.len() {
            let (a, b) = (edges.a[e] as usize, edges.b[e] as usize);
            let x = u[a] - u[b];
            let (min, max) = ranges[e];
            if side[a] == side[b] {
                // On one plane both ends of the range are the exact ratio.
                assert!(
                    (min - x).abs() < 1e-12 && (max - x).abs() < 1e-12,
                    "edge {e}"
                );
            } else {
                crossing += 1;
                assert!(
                    x >= min - 1e-12 && x <= max + 1e-12,
                    "edge {e}: {x} not in {min}..{max}"
                );
                assert!(max - min > 1e-5, "a crease edge's range is wide");
            }
        }
        assert!(crossing > 96, "{crossing} crossing edges");
    }

    /// The groups of `u` with every edge gentle and informative, the given
    /// crease ranges, no prior (the 48-column grid of [`two_planes`]).
    fn groups_of(edges: &Edges, u: &[f64], range: &CreaseRange) -> Vec<Group> {
        let (comp0, n0) = initial_components(edges, u.len());
        let all = vec![true; edges.len()];
        let pixels: Vec<u32> = (0..u.len() as u32).collect();
        groups(
            edges,
            &comp0,
            n0,
            &all,
            u,
            &all,
            range,
            &|_| false,
            &pixels,
            48,
        )
        .1
    }

    #[test]
    fn a_part_at_a_chance_offset_among_its_jump_heights_is_not_linked() {
        // The right plane 5 % nearer, seen beside the left one: its jump
        // height changes by about 3e-3 in log depth down the boundary.
        // Put it where the median crossing edge fits: some 50 edges fit
        // within 3e-4, and on either side of them about 100 edges say that
        // one side, then the other, is in front.
        let (edges, mut u, side, ranges) = two_planes(false, 95.0);
        let mut r: Vec<f64> = (0..edges.len())
            .filter(|&e| side[edges.a[e] as usize] != side[edges.b[e] as usize])
            .map(|e| {
                let (a, b) = (edges.a[e] as usize, edges.b[e] as usize);
                let toward_right = if side[b] { 1.0 } else { -1.0 };
                toward_right * (u[a] - u[b] - edges.log_ratio[e])
            })
            .collect();
        r.sort_by(f64::total_cmp);
        let c = r[r.len() / 2];
        let fits = r.iter().filter(|v| (*v - c).abs() < LINK_FIT).count();
        assert!(
            fits >= LINK_MIN_EDGES,
            "{fits} edges fit at the chance offset"
        );
        for (ui, &s) in u.iter_mut().zip(&side) {
            if s {
                *ui += c;
            }
        }
        assert_eq!(
            initial_components(&edges, u.len()).1,
            2,
            "one component per plane"
        );
        let range = |e: usize| ranges[e];
        let split = groups_of(&edges, &u, &range);
        assert_eq!(split.len(), 2, "linked at a chance offset");
        assert!(!split[1].known);
        // Without the occlusion-order test the chance fits link them.
        let open = |_: usize| (f64::NEG_INFINITY, f64::INFINITY);
        let linked = groups_of(&edges, &u, &open);
        assert_eq!(
            linked.len(),
            1,
            "the fixture's chance fits are a link by count"
        );
        // A true crease is linked at its offset.
        let (edges, u, _, ranges) = two_planes(true, 100.0);
        let range = |e: usize| ranges[e];
        let one = groups_of(&edges, &u, &range);
        assert_eq!(one.len(), 1, "a crease split");
    }
}
