//! The pixel graph of continuous-components integration: one edge per pair of
//! 8-neighbours in the domain, each carrying the log depth ratio that the two
//! tangent planes predict.
//!
//! # The ratio
//!
//! With `z`-normalised camera rays `r = K^-1 [u, v, 1]` a pixel's 3D point is
//! `z r`, `z` its depth. The tangent plane at pixel `a` is
//! `n_a . (X - z_a r_a) = 0`; it meets the ray `t r_m` through the midpoint of
//! the two pixel centres (`r_m = (r_a + r_b) / 2`, since `K^-1` is affine in
//! `u, v`) at `t = z_a (n_a . r_a) / (n_a . r_m)`. Asking both tangent planes
//! to meet there gives
//!
//! `z_a / z_b = (n_a . r_m)(n_b . r_b) / ((n_a . r_a)(n_b . r_m))`,
//!
//! exact when `a` and `b` lie on one plane (then `n_a = n_b` and both sides
//! describe the same point). The formula is homogeneous of degree 0 in `r_m`
//! and of degree +1 / -1 in `r_a` / `r_b`, so with unit rays it gives the
//! ratio of ray distances instead, and with `z = 1` rays (as here) the ratio of
//! depths along the optical axis.

use rayon::prelude::*;
use relief_geom::{dot3, Intrinsics};

use super::graph::Csr;

/// Forward neighbour offsets (dcol, drow): E, SE, S, SW. An edge is stored
/// once, from its first pixel in row-major order.
pub(crate) const FORWARD: [(isize, isize); 4] = [(1, 0), (1, 1), (0, 1), (-1, 1)];

/// No edge in that direction.
pub(crate) const NO_EDGE: u32 = u32::MAX;

/// The pixel graph.
pub(crate) struct Edges {
    /// First endpoint (unknown index) of each edge.
    pub a: Vec<u32>,
    /// Second endpoint: `a`'s neighbour in direction `dir`.
    pub b: Vec<u32>,
    /// `ln(z_a / z_b)` predicted by the tangent planes.
    pub log_ratio: Vec<f64>,
    /// Both normals within the continuity angle and the ratio within range.
    pub continuous: Vec<bool>,
    /// Ratio outside `[1 / max_ratio, max_ratio]`: kept only as a weak link.
    pub suspect: Vec<bool>,
    /// Direction of each edge from `a`: an index into [`FORWARD`].
    pub dir: Vec<u8>,
    /// Edge per unknown and direction: `dirs[8 p + d]` for `d < 4` is the edge
    /// from `p` in `FORWARD[d]`, for `d >= 4` the edge that reaches `p` from
    /// the opposite side (from `p - FORWARD[d - 4]`).
    pub dirs: Vec<u32>,
}

/// Counts of what the graph builder saw.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct EdgeCounts {
    /// Edges with a non-positive or non-finite ratio (dropped).
    pub invalid: usize,
    /// Edges with a ratio outside the range (kept as weak links).
    pub suspect: usize,
}

impl Edges {
    /// Builds the graph over `pixels` (row-major grid indices of the domain,
    /// ascending) with `index[grid] = unknown or u32::MAX`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        width: usize,
        height: usize,
        pixels: &[u32],
        index: &[u32],
        normals: &[[f64; 3]],
        k: &Intrinsics,
        cos_continuity: f64,
        max_ratio: f64,
    ) -> (Self, EdgeCounts) {
        let n = pixels.len();
        let log_max = max_ratio.ln();
        let ray = |g: usize| {
            let (col, row) = ((g % width) as f64, (g / width) as f64);
            [(col - k.cx) / k.fx, (row - k.cy) / k.fy, 1.0]
        };
        // The edges from the unknowns `range`, in the order of one pass.
        let build = |range: std::ops::Range<usize>| {
            let cap = 4 * range.len();
            let mut e = Edges {
                a: Vec::with_capacity(cap),
                b: Vec::with_capacity(cap),
                log_ratio: Vec::with_capacity(cap),
                continuous: Vec::with_capacity(cap),
                suspect: Vec::with_capacity(cap),
                dir: Vec::with_capacity(cap),
                dirs: Vec::new(),
            };
            let mut counts = EdgeCounts::default();
            for ia in range {
                let ga = pixels[ia] as usize;
                let (col, row) = ((ga % width) as isize, (ga / width) as isize);
                let (na, ra) = (normals[ia], ray(ga));
                for (d, &(dc, dr)) in FORWARD.iter().enumerate() {
                    let (c2, r2) = (col + dc, row + dr);
                    if c2 < 0 || c2 >= width as isize || r2 >= height as isize {
                        continue;
                    }
                    let gb = r2 as usize * width + c2 as usize;
                    let ib = index[gb];
                    if ib == u32::MAX {
                        continue;
                    }
                    let nb = normals[ib as usize];
                    let rb = ray(gb);
                    let rm = [(ra[0] + rb[0]) * 0.5, (ra[1] + rb[1]) * 0.5, 1.0];
                    let ratio = (dot3(na, rm) * dot3(nb, rb)) / (dot3(na, ra) * dot3(nb, rm));
                    if !(ratio.is_finite() && ratio > 0.0) {
                        counts.invalid += 1;
                        continue;
                    }
                    let lw = ratio.ln();
                    let suspect = lw.abs() > log_max;
                    counts.suspect += suspect as usize;
                    e.a.push(ia as u32);
                    e.b.push(ib);
                    e.log_ratio.push(lw);
                    e.continuous
                        .push(!suspect && dot3(na, nb) >= cos_continuity);
                    e.suspect.push(suspect);
                    e.dir.push(d as u8);
                }
            }
            (e, counts)
        };
        // Two halves of the unknowns side by side, joined in order: the same
        // edge list as one pass.
        let ((mut e, c0), (rest, c1)) = rayon::join(|| build(0..n / 2), || build(n / 2..n));
        e.a.extend(rest.a);
        e.b.extend(rest.b);
        e.log_ratio.extend(rest.log_ratio);
        e.continuous.extend(rest.continuous);
        e.suspect.extend(rest.suspect);
        e.dir.extend(rest.dir);
        e.dirs = vec![NO_EDGE; 8 * n];
        for id in 0..e.a.len() {
            let d = e.dir[id] as usize;
            e.dirs[8 * e.a[id] as usize + d] = id as u32;
            e.dirs[8 * e.b[id] as usize + 4 + d] = id as u32;
        }
        let counts = EdgeCounts {
            invalid: c0.invalid + c1.invalid,
            suspect: c0.suspect + c1.suspect,
        };
        (e, counts)
    }

    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// The normal equations of `sum_e W_e (u_a - u_b - log_ratio_e)^2` over
    /// the `n` pixel unknowns, for the edges that `weight(e)` gives a weight
    /// (`None`: left out).
    #[cfg(test)]
    pub fn pixel_system(&self, n: usize, weight: impl Fn(usize) -> Option<f64>) -> PixelSystem {
        let mut sys = PixelSystem {
            ends: Vec::new(),
            weights: Vec::new(),
            diag: vec![0.0; n],
            rhs: vec![0.0; n],
        };
        for e in 0..self.len() {
            let Some(w) = weight(e) else { continue };
            let (a, b) = (self.a[e], self.b[e]);
            sys.ends.push((a, b));
            sys.weights.push(w);
            sys.diag[a as usize] += w;
            sys.diag[b as usize] += w;
            sys.rhs[a as usize] += w * self.log_ratio[e];
            sys.rhs[b as usize] -= w * self.log_ratio[e];
        }
        sys
    }
}

impl Edges {
    /// The normal equations of `sum_e W_e (u_a - u_b - log_ratio_e)^2` in
    /// compressed rows, for the rows `rows` (unknowns, ascending), with
    /// `column(j)` the row of unknown `j` and `W_e = weight(e)` (`None`:
    /// left out; it must be `None` for every edge from a row to an unknown
    /// outside `rows`): the matrix (`A = diag - W`, `val` holding `-W`) and the
    /// right-hand side.
    /// Each row is gathered on its own, in parallel, in the order a scatter
    /// over the edges would add to it (first the edges that reach it, by
    /// their first pixel, then its own, by direction), so the values and the
    /// column order are `Csr::from_pairs`'s over the test-only `Edges::pixel_system`'s
    /// pairs, bit for bit. `extra(i)` (row `i`) is added to its diagonal and
    /// right-hand side after the edges (a prior: `(lambda, lambda p)`);
    /// `finish(d)` maps each diagonal entry last (the gauge ridge).
    pub(super) fn pixel_csr(
        &self,
        rows: &[u32],
        column: impl Fn(u32) -> u32 + Sync,
        weight: impl Fn(usize) -> Option<f64> + Sync,
        extra: impl Fn(usize) -> (f64, f64) + Sync,
        finish: impl Fn(f64) -> f64 + Sync,
    ) -> (Csr, Vec<f64>) {
        // Row order of the eight slots: reaching edges NW, N, NE, W (by
        // their first pixel), then own edges E, SE, S, SW.
        const SLOTS: [usize; 8] = [5, 6, 7, 4, 0, 1, 2, 3];
        let n = rows.len();
        let weight = &weight;
        let entries = |p: usize| {
            SLOTS.iter().filter_map(move |&d| {
                let e = self.dirs[8 * p + d];
                (e != NO_EDGE)
                    .then(|| weight(e as usize).map(|w| (d, e as usize, w)))
                    .flatten()
            })
        };
        let mut count = vec![0u32; n + 1];
        count[1..]
            .par_iter_mut()
            .with_min_len(4096)
            .zip(rows)
            .for_each(|(c, &p)| *c = entries(p as usize).count() as u32);
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let ptr = count;
        let m = ptr[n] as usize;
        let mut col = vec![0u32; m];
        let mut val = vec![0.0; m];
        let mut diag = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        // Rows in chunks: each chunk owns its slice of the entries.
        const CHUNK: usize = 4096;
        let mut col_parts = Vec::new();
        let mut val_parts = Vec::new();
        {
            let (mut c_rest, mut v_rest) = (&mut col[..], &mut val[..]);
            for start in (0..n).step_by(CHUNK) {
                let end = (start + CHUNK).min(n);
                let len = (ptr[end] - ptr[start]) as usize;
                let (c, cr) = c_rest.split_at_mut(len);
                let (v, vr) = v_rest.split_at_mut(len);
                col_parts.push(c);
                val_parts.push(v);
                (c_rest, v_rest) = (cr, vr);
            }
        }
        diag.par_chunks_mut(CHUNK)
            .zip(rhs.par_chunks_mut(CHUNK))
            .zip(col_parts.into_par_iter().zip(val_parts))
            .enumerate()
            .for_each(|(chunk, ((dc, rc), (cc, vc)))| {
                let mut k = 0;
                for (li, (d, r)) in dc.iter_mut().zip(rc.iter_mut()).enumerate() {
                    let i = chunk * CHUNK + li;
                    let (mut dsum, mut rsum) = (0.0, 0.0);
                    for (slot, e, w) in entries(rows[i] as usize) {
                        // Its own edge (the row is `a`), or one that reaches it.
                        let own = slot < 4;
                        cc[k] = column(if own { self.b[e] } else { self.a[e] });
                        vc[k] = -w;
                        k += 1;
                        dsum += w;
                        if own {
                            rsum += w * self.log_ratio[e];
                        } else {
                            rsum -= w * self.log_ratio[e];
                        }
                    }
                    let (ed, er) = extra(i);
                    *d = finish(dsum + ed);
                    *r = rsum + er;
                }
            });
        (Csr::new(ptr, col, val, diag), rhs)
    }
}

/// A weighted least-squares system over pixels, from [`Edges::pixel_system`]
/// (the tests' reference for [`Edges::pixel_csr`]):
/// a graph Laplacian (`ends`, `weights`, `diag`) and its right-hand side.
#[cfg(test)]
pub(crate) struct PixelSystem {
    pub ends: Vec<(u32, u32)>,
    pub weights: Vec<f64>,
    pub diag: Vec<f64>,
    pub rhs: Vec<f64>,
}

/// A 48 x 24 roof for the tests of the piece steps: two planes through one
/// 3D line, principal point (`cx`, 11.5), f = 600 px, mirror normals, so
/// the crease runs down the column x = `cx` (23.5: on the midpoints
/// between columns 23 and 24, where the tangent planes' ratio is exact);
/// each pixel has the normal of the plane it shows, and the right plane's
/// depth is multiplied by `jump` (1: the planes touch). Returns the graph,
/// the grid index of each unknown, the true log depth and whether each
/// unknown lies on the right plane.
#[cfg(test)]
pub(super) fn test_roof(cx: f64, jump: f64) -> (Edges, Vec<u32>, Vec<f64>, Vec<bool>) {
    use relief_geom::{dot3, normalize3};
    let (w, h) = (48, 24);
    let k = Intrinsics {
        fx: 600.0,
        fy: 600.0,
        cx,
        cy: 11.5,
    };
    let ray = |g: usize| {
        [
            ((g % w) as f64 - k.cx) / k.fx,
            ((g / w) as f64 - k.cy) / k.fy,
            1.0,
        ]
    };
    let n1 = normalize3([0.3, 0.1, -1.0]);
    let n2 = normalize3([-0.3, 0.1, -1.0]);
    let p0 = [0.0, 0.0, 100.0];
    let z = |n: [f64; 3], g: usize| dot3(n, p0) / dot3(n, ray(g));
    let right = |g: usize| z(n2, g) < z(n1, g);
    let (edges, pixels) = test_graph(w, h, &k, |_| false, |g| if right(g) { n2 } else { n1 });
    let u = pixels
        .iter()
        .map(|&g| {
            let g = g as usize;
            if right(g) {
                (z(n2, g) * jump).ln()
            } else {
                z(n1, g).ln()
            }
        })
        .collect();
    let side = pixels.iter().map(|&g| right(g as usize)).collect();
    (edges, pixels, u, side)
}

/// The graph of a small test grid: `w x h` pixels minus those `hole` drops,
/// with `normal(g)` per grid index (normalised) and continuity cosine 0.999.
/// Returns the graph and the grid index of each unknown.
#[cfg(test)]
pub(super) fn test_graph(
    w: usize,
    h: usize,
    k: &Intrinsics,
    hole: impl Fn(usize) -> bool,
    normal: impl Fn(usize) -> [f64; 3],
) -> (Edges, Vec<u32>) {
    let pixels: Vec<u32> = (0..(w * h) as u32).filter(|&g| !hole(g as usize)).collect();
    let mut index = vec![u32::MAX; w * h];
    for (i, &g) in pixels.iter().enumerate() {
        index[g as usize] = i as u32;
    }
    let normals: Vec<[f64; 3]> = pixels
        .iter()
        .map(|&g| relief_geom::normalize3(normal(g as usize)))
        .collect();
    let (e, _) = Edges::new(w, h, &pixels, &index, &normals, k, 0.999, 1.1);
    (e, pixels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use relief_geom::normalize3;

    #[test]
    fn a_system_within_a_subset_is_the_whole_one_restricted_and_renumbered() {
        // A 7 x 6 grid of a curved normal field; the subset: rows 0-2, the
        // edges with both ends there.
        let k = Intrinsics {
            fx: 40.0,
            fy: 40.0,
            cx: 3.0,
            cy: 2.5,
        };
        let (w, h) = (7, 6);
        let (e, _) = test_graph(
            w,
            h,
            &k,
            |_| false,
            |g| [0.05 * (g % w) as f64, -0.04 * (g / w) as f64, -1.0],
        );
        let inside = |i: u32| (i as usize) < 3 * w;
        let pick = |x: usize| (inside(e.a[x]) && inside(e.b[x])).then_some(0.5 + x as f64);
        let whole = e.pixel_system(w * h, pick);
        // Renumber the subset in reverse, so that the mapping matters.
        let local: Vec<u32> = (0..w * h)
            .map(|i| {
                if i < 3 * w {
                    (3 * w - 1 - i) as u32
                } else {
                    u32::MAX
                }
            })
            .collect();
        let rows: Vec<u32> = (0..3 * w as u32).collect();
        let (sub, rhs) = e.pixel_csr(&rows, |j| local[j as usize], pick, |_| (0.0, 0.0), |d| d);
        // The scatter over the whole grid, in compressed rows; the subset's
        // rows are its first ones.
        let reference = Csr::from_pairs(whole.diag.clone(), &whole.ends, &whole.weights);
        for i in 0..3 * w {
            let got: Vec<(u32, u64)> = sub
                .row(i)
                .map(|k| (sub.col[k], sub.val[k].to_bits()))
                .collect();
            let want: Vec<(u32, u64)> = reference
                .row(i)
                .map(|k| (local[reference.col[k] as usize], reference.val[k].to_bits()))
                .collect();
            assert_eq!(got, want, "row {i}");
            assert_eq!(sub.diag[i].to_bits(), whole.diag[i].to_bits());
            assert_eq!(rhs[i].to_bits(), whole.rhs[i].to_bits());
        }
        assert!(whole.diag[3 * w..].iter().all(|&d| d == 0.0));
    }

    #[test]
    fn pixel_rows_gathered_in_parallel_equal_the_scatter_bit_for_bit() {
        // A 9 x 7 domain with a hole (so some slots are empty), and weights,
        // a prior term and a ridge that all differ per entry.
        let k = Intrinsics {
            fx: 40.0,
            fy: 40.0,
            cx: 4.0,
            cy: 3.0,
        };
        let (w, h) = (9, 7);
        let hole = |g: usize| (3..5).contains(&(g % w)) && (2..4).contains(&(g / w));
        let (e, pixels) = test_graph(w, h, &k, hole, |g| {
            [0.03 * (g % w) as f64, -0.05 * (g / w) as f64, -1.0]
        });
        let n = pixels.len();
        let weights: Vec<f64> = (0..e.len()).map(|x| 0.3 + 0.01 * x as f64).collect();
        let extra = |i: usize| {
            if i.is_multiple_of(3) {
                (0.7, 0.7 * i as f64)
            } else {
                (0.0, 0.0)
            }
        };
        let finish = |d: f64| d * (1.0 + 1e-12);
        let rows: Vec<u32> = (0..n as u32).collect();
        let (a, rhs) = e.pixel_csr(&rows, |j| j, |x| Some(weights[x]), extra, finish);
        let mut sys = e.pixel_system(n, |x| Some(weights[x]));
        for i in 0..n {
            let (ed, er) = extra(i);
            sys.diag[i] += ed;
            sys.rhs[i] += er;
            sys.diag[i] = finish(sys.diag[i]);
        }
        let b = Csr::from_pairs(sys.diag.clone(), &sys.ends, &sys.weights);
        assert_eq!(a.ptr, b.ptr);
        assert_eq!(a.col, b.col);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.val), bits(&b.val));
        assert_eq!(bits(&a.diag), bits(&b.diag));
        assert_eq!(bits(&rhs), bits(&sys.rhs));
    }

    #[test]
    fn ratio_is_exact_on_a_plane() {
        // Plane n . X = c seen by an off-centre camera: z(u, v) = c / (n . r).
        let k = Intrinsics {
            fx: 50.0,
            fy: 60.0,
            cx: 3.3,
            cy: 1.7,
        };
        let n = normalize3([0.3, -0.2, -1.0]);
        let c = -2.0;
        let (w, h) = (6, 5);
        let pixels: Vec<u32> = (0..(w * h) as u32).collect();
        let index = pixels.clone();
        let normals = vec![n; w * h];
        let (e, counts) = Edges::new(w, h, &pixels, &index, &normals, &k, 0.99, 1.1);
        assert_eq!(counts.invalid + counts.suspect, 0);
        // 4-neighbour and diagonal edges: 5*5 + 4*4 + 6*4 + 4*5... count them.
        assert_eq!(e.len(), (w - 1) * h + w * (h - 1) + 2 * (w - 1) * (h - 1));
        let depth = |g: u32| {
            let (col, row) = ((g as usize % w) as f64, (g as usize / w) as f64);
            c / dot3(n, [(col - k.cx) / k.fx, (row - k.cy) / k.fy, 1.0])
        };
        for i in 0..e.len() {
            let truth = (depth(e.a[i]) / depth(e.b[i])).ln();
            assert!(
                (e.log_ratio[i] - truth).abs() < 1e-14,
                "edge {i}: {} vs {truth}",
                e.log_ratio[i]
            );
            assert!(e.continuous[i]);
        }
        // Direction table: pixel 7 = (1, 1) has all eight edges.
        assert!(e.dirs[8 * 7..8 * 8].iter().all(|&d| d != NO_EDGE));
        assert_eq!(e.a[e.dirs[8 * 7] as usize], 7);
        assert_eq!(e.b[e.dirs[8 * 7 + 4] as usize], 7);
    }
}
