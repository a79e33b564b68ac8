//! How far an integrated surface ended from a depth prior, per prior pixel.
//!
//! A result can miss its prior in two ways that the prior pixel's own depth
//! hides or shows: the surface around it is elsewhere (a part the prior's
//! pixels disagree on, such as two parts joined by a jump the normals do not
//! show, or a noisy prior), or the pixel itself was pulled onto the prior
//! while its neighbours stayed (BiNI's energy pins sparse prior pixels into
//! spikes). Both count here: the surface at a prior pixel is read from its
//! neighbours, not from the pixel itself. Along each of the 8 grid directions
//! two pixels (at steps 1 and 2, and at steps 2 and 3, both in the domain)
//! extrapolate a straight line back to the pixel; of these up to 16
//! predictions the one closest to the prior is the surface. On a plane every
//! prediction is the pixel's depth, also where the domain ends; on a sphere of
//! radius R each is off by `k p^2 / R`, `p` the pixel's footprint, `k` from 1
//! (an axis, steps 1-2) to 6 (a diagonal, steps 2-3). Next to a depth jump (or a
//! prior pixel on the last row of a part, or in a corner) some direction still
//! runs along the pixel's own side, so a jump alone does not read as
//! disagreement: the offset is a lower bound. A spike pinned at one pixel reads
//! at what its flanks extrapolate to: for flanks pulled half and a quarter of
//! the way, a quarter of its height short of the prior. Without any
//! prediction, the pixel's own depth; a pixel with no finite surface at all is
//! left out.
//!
//! ```
//! use relief_bini::prior_agreement;
//! use relief_geom::{Grid, Intrinsics, Mask, Projection};
//! let depth = Grid::filled(16, 12, 1000.0);
//! let mask = Mask::filled(16, 12, true);
//! let mut prior = Grid::filled(16, 12, f64::NAN);
//! prior.set(4, 5, 1000.0); // agrees
//! prior.set(11, 5, 1010.0); // the surface is 1 % nearer
//! let k = Intrinsics { fx: 500.0, fy: 500.0, cx: 8.0, cy: 6.0 };
//! let a = prior_agreement(&depth, &mask, &prior, &Projection::Perspective(k)).unwrap();
//! assert_eq!(a.pixels, 2);
//! assert!((a.max_relative - 0.01 / 1.01).abs() < 1e-12);
//! assert_eq!(a.worst, (11, 5));
//! assert_eq!(a.over(0.002), 1);
//! ```

use relief_geom::{DepthMap, Mask, Projection};

/// The surface's offsets from a depth prior at its pixels (see the module
/// docs for what "the surface at a pixel" is).
#[derive(Clone, Debug, PartialEq)]
pub struct PriorAgreement {
    /// Prior pixels inside the domain with a finite surface around them.
    pub pixels: usize,
    /// Per such pixel `(col, row)` and its relative offset: perspective,
    /// `surface / prior - 1`; orthographic, `(surface - prior) / extent`
    /// with `extent` the result's depth range over the domain (1 if flat).
    pub offsets: Vec<((usize, usize), f64)>,
    /// Median of the absolute relative offsets.
    pub median_relative: f64,
    /// Largest absolute relative offset, and where.
    pub max_relative: f64,
    /// The pixel `(col, row)` of `max_relative`.
    pub worst: (usize, usize),
}

impl PriorAgreement {
    /// How many prior pixels are farther than `tolerance` (relative) from
    /// the surface.
    pub fn over(&self, tolerance: f64) -> usize {
        self.offsets
            .iter()
            .filter(|(_, o)| o.abs() > tolerance)
            .count()
    }
}

/// The surface `depth` (over `domain`) against the finite prior depths of
/// `prior` (NaN = no prior; in perspective also <= 0); `None` where no prior pixel has
/// a finite surface around it. Sizes must match (it panics otherwise; the
/// integrators check them first).
pub fn prior_agreement(
    depth: &DepthMap,
    domain: &Mask,
    prior: &DepthMap,
    projection: &Projection,
) -> Option<PriorAgreement> {
    assert_eq!(depth.size(), prior.size(), "depth and prior sizes");
    assert_eq!(depth.size(), domain.size(), "depth and domain sizes");
    let (w, h) = depth.size();
    let inside = |c: usize, r: usize| domain.at(c, r) && depth.at(c, r).is_finite();
    let extent = match projection {
        Projection::Perspective(_) => 1.0,
        Projection::Orthographic { .. } => {
            let (lo, hi) = (0..h)
                .flat_map(|r| (0..w).map(move |c| (c, r)))
                .filter(|&(c, r)| inside(c, r))
                .map(|(c, r)| depth.at(c, r))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| {
                    (lo.min(z), hi.max(z))
                });
            // A flat result (range below 1e-9 of its depths): absolute units.
            let scale = 1.0 + lo.abs().max(hi.abs());
            if hi - lo > 1e-9 * scale {
                hi - lo
            } else {
                1.0
            }
        }
    };
    // The straight-line predictions of the depth at `(col, row)` from the
    // pixels at steps `a` and `b` along each grid direction.
    let predictions = |out: &mut Vec<f64>, col: usize, row: usize| {
        let at = |dc: i64, dr: i64| {
            let (cc, rr) = (col as i64 + dc, row as i64 + dr);
            if cc < 0 || rr < 0 || cc >= w as i64 || rr >= h as i64 {
                return None;
            }
            let (cc, rr) = (cc as usize, rr as usize);
            inside(cc, rr).then(|| depth.at(cc, rr))
        };
        for (dc, dr) in DIRECTIONS {
            for (a, b) in [(1i64, 2i64), (2, 3)] {
                if let (Some(za), Some(zb)) = (at(a * dc, a * dr), at(b * dc, b * dr)) {
                    out.push(za + (za - zb) * a as f64 / (b - a) as f64);
                }
            }
        }
    };
    let mut offsets = Vec::new();
    let mut ring = Vec::with_capacity(16);
    for r in 0..h {
        for c in 0..w {
            let p = prior.at(c, r);
            if !p.is_finite() || !domain.at(c, r) {
                continue;
            }
            if matches!(projection, Projection::Perspective(_)) && p <= 0.0 {
                continue;
            }
            ring.clear();
            predictions(&mut ring, c, r);
            if ring.is_empty() {
                ring.push(depth.at(c, r));
            }
            let surface = ring
                .iter()
                .copied()
                .min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()))
                .expect("one prediction or the pixel");
            if !surface.is_finite() {
                continue;
            }
            let offset = match projection {
                Projection::Perspective(_) => surface / p - 1.0,
                Projection::Orthographic { .. } => (surface - p) / extent,
            };
            offsets.push(((c, r), offset));
        }
    }
    if offsets.is_empty() {
        return None;
    }
    let mut abs: Vec<f64> = offsets.iter().map(|(_, o)| o.abs()).collect();
    let median_relative = median(&mut abs);
    let (worst, max_relative) =
        offsets
            .iter()
            .map(|&(at, o)| (at, o.abs()))
            .fold(
                ((0, 0), -1.0),
                |best, x| if x.1 > best.1 { x } else { best },
            );
    Some(PriorAgreement {
        pixels: offsets.len(),
        offsets,
        median_relative,
        max_relative,
        worst,
    })
}

/// The 8 grid directions `(dcol, drow)`.
const DIRECTIONS: [(i64, i64); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// The median of `v` (the mean of the two middle values for an even count);
/// reorders `v`.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use relief_geom::{Grid, Intrinsics};

    fn camera() -> Projection {
        Projection::Perspective(Intrinsics {
            fx: 400.0,
            fy: 400.0,
            cx: 20.0,
            cy: 15.0,
        })
    }

    #[test]
    fn a_slanted_plane_agrees_with_a_prior_taken_from_it_to_rounding() {
        // z = 900 + 3 col + 2 row: every line prediction is the centre's depth.
        let depth = Grid::from_fn(40, 30, |c, r| 900.0 + 3.0 * c as f64 + 2.0 * r as f64);
        let mask = Mask::filled(40, 30, true);
        let mut prior = Grid::filled(40, 30, f64::NAN);
        for &(c, r) in &[(10, 10), (25, 7), (0, 0), (39, 29), (1, 15), (20, 28)] {
            prior.set(c, r, depth.at(c, r));
        }
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        assert_eq!(a.pixels, 6);
        // Also next to the domain's edges and at its corners.
        for &((c, r), o) in &a.offsets {
            assert!(o.abs() <= 1e-12, "({c}, {r}): {o}");
        }
    }

    #[test]
    fn on_a_curved_surface_the_closest_line_is_off_by_the_axis_curvature_term() {
        // z = 1000 + (dx^2 + dy^2) / (2 R) around (20, 15), R = 50 px: every
        // line prediction falls short; the closest, an axis at steps 1-2,
        // by 1 / R.
        let r = 50.0;
        let depth = Grid::from_fn(40, 30, |c, row| {
            let (x, y) = (c as f64 - 20.0, row as f64 - 15.0);
            1000.0 + (x * x + y * y) / (2.0 * r)
        });
        let mask = Mask::filled(40, 30, true);
        let mut prior = Grid::filled(40, 30, f64::NAN);
        prior.set(20, 15, 1000.0);
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        let want = (1000.0 - 1.0 / r) / 1000.0 - 1.0;
        assert!((a.offsets[0].1 - want).abs() < 1e-12, "{:?}", a.offsets);
    }

    #[test]
    fn a_pinned_spike_does_not_count_as_agreement() {
        // The result pulled the prior pixel onto a prior 2 % nearer, its 8
        // neighbours half and the next ring a quarter of the way; the surface
        // around them stayed. It reads at what the flanks extrapolate to:
        // 2 * 990 - 995 (steps 1, 2) or 3 * 995 - 2 * 1000 (steps 2, 3).
        let mut depth = Grid::filled(40, 30, 1000.0);
        for r in 8..=12 {
            for c in 8..=12 {
                depth.set(c, r, 995.0);
            }
        }
        for r in 9..=11 {
            for c in 9..=11 {
                depth.set(c, r, 990.0);
            }
        }
        depth.set(10, 10, 980.0);
        let mask = Mask::filled(40, 30, true);
        let mut prior = Grid::filled(40, 30, f64::NAN);
        prior.set(10, 10, 980.0);
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        assert!((a.max_relative - (985.0 / 980.0 - 1.0)).abs() < 1e-12);
        assert_eq!((a.over(0.002), a.over(0.01)), (1, 0));
    }

    #[test]
    fn a_depth_jump_next_to_a_prior_pixel_is_not_disagreement_a_part_off_its_prior_is() {
        // Two planes, the right one 10 % farther from column 12 on; prior
        // pixels two columns left of the jump (right) and on the far part
        // (5 % off); a corner between two jumps (right).
        let mut depth = Grid::from_fn(40, 30, |c, _| if c < 12 { 1000.0 } else { 1100.0 });
        for r in 20..30 {
            for c in 0..12 {
                depth.set(c, r, 1200.0);
            }
        }
        let mask = Mask::filled(40, 30, true);
        let mut prior = Grid::filled(40, 30, f64::NAN);
        prior.set(10, 10, 1000.0);
        prior.set(10, 18, 1000.0);
        prior.set(25, 10, 1100.0 / 1.05);
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        let at = |c, r| a.offsets.iter().find(|(p, _)| *p == (c, r)).unwrap().1;
        assert!(at(10, 10).abs() < 1e-12, "{}", at(10, 10));
        assert!(at(10, 18).abs() < 1e-12, "{}", at(10, 18));
        assert!((at(25, 10) - 0.05).abs() < 1e-12, "{}", at(25, 10));
        assert_eq!((a.over(0.002), a.worst), (1, (25, 10)));
    }

    #[test]
    fn pixels_outside_the_domain_or_without_a_surface_are_left_out() {
        let depth = Grid::filled(12, 12, 500.0);
        let mut mask = Mask::filled(12, 12, false);
        mask.set(6, 6, true);
        let mut prior = Grid::filled(12, 12, f64::NAN);
        prior.set(2, 2, 400.0); // outside the domain
        assert_eq!(prior_agreement(&depth, &mask, &prior, &camera()), None);
        prior.set(6, 6, 500.0); // alone: its own depth is its surface
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        assert_eq!((a.pixels, a.max_relative), (1, 0.0));
    }

    #[test]
    fn a_prior_pixel_without_a_finite_surface_around_it_is_left_out() {
        // A domain pixel whose result is NaN, alone (no finite neighbour).
        let mut depth = Grid::filled(9, 9, f64::NAN);
        depth.set(0, 0, 800.0);
        let mask = Mask::filled(9, 9, true);
        let mut prior = Grid::filled(9, 9, f64::NAN);
        prior.set(6, 6, 800.0);
        assert_eq!(prior_agreement(&depth, &mask, &prior, &camera()), None);
        prior.set(0, 0, 808.0);
        let a = prior_agreement(&depth, &mask, &prior, &camera()).unwrap();
        assert_eq!((a.pixels, a.worst), (1, (0, 0)));
        assert!((a.max_relative - 0.01 / 1.01).abs() < 1e-12);
    }

    #[test]
    fn orthographic_offsets_are_relative_to_the_depth_extent() {
        // Depth 0..=9 along the columns; a prior 0.9 off at column 5.
        let depth = Grid::from_fn(10, 10, |c, _| c as f64);
        let mask = Mask::filled(10, 10, true);
        let mut prior = Grid::filled(10, 10, f64::NAN);
        prior.set(5, 5, 5.9);
        let a = prior_agreement(&depth, &mask, &prior, &Projection::default()).unwrap();
        assert!((a.offsets[0].1 + 0.1).abs() < 1e-12, "{:?}", a.offsets);
    }
}
