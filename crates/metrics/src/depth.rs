//! Depth errors after aligning the estimate to the ground truth per group.

use crate::stats::{median_in_place, nanmean, nanmedian};
use relief_geom::{DepthMap, Grid};
use std::collections::BTreeMap;

/// How an estimated depth map is aligned to the ground truth before it is
/// compared (per group of pixels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Alignment {
    /// Compared as is.
    None,
    /// An additive offset (orthographic depth is known up to one).
    #[default]
    Offset,
    /// A multiplicative scale (perspective depth is known up to one).
    Scale,
}

/// The alignment found for one group of pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroupAlignment {
    /// The group's label.
    pub label: u32,
    /// Number of pixels of the group compared.
    pub count: usize,
    /// The offset ([`Alignment::Offset`]), the scale ([`Alignment::Scale`]) or
    /// 0 ([`Alignment::None`]).
    pub offset_or_scale: f64,
}

/// Depth errors after alignment (see [`depth_error`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DepthErrorStats {
    /// Number of pixels compared, all groups together.
    pub count: usize,
    /// Mean absolute depth error `mean |aligned - gt|` over all compared pixels.
    pub made: f64,
    /// Root mean square depth error `sqrt(mean (aligned - gt)²)`.
    pub rmse: f64,
    /// The groups compared, by increasing label.
    pub groups: Vec<GroupAlignment>,
}

/// Pairs `(est, gt)` of pixels finite in both, per group label.
fn grouped_pairs(
    est: &DepthMap,
    gt: &DepthMap,
    groups: &Grid<Option<u32>>,
) -> BTreeMap<u32, Vec<(f64, f64)>> {
    assert_eq!(est.size(), gt.size(), "depth maps differ in size");
    assert_eq!(
        est.size(),
        groups.size(),
        "group map differs in size from the depth maps"
    );
    let mut out: BTreeMap<u32, Vec<(f64, f64)>> = BTreeMap::new();
    for ((&e, &g), &label) in est
        .as_slice()
        .iter()
        .zip(gt.as_slice())
        .zip(groups.as_slice())
    {
        if let Some(label) = label {
            if e.is_finite() && g.is_finite() {
                out.entry(label).or_default().push((e, g));
            }
        }
    }
    out
}

/// Applies the alignment parameter `v` of `alignment` to `est`.
#[inline]
fn apply(alignment: Alignment, v: f64, est: f64) -> f64 {
    match alignment {
        Alignment::None => est,
        Alignment::Offset => est + v,
        Alignment::Scale => v * est,
    }
}

/// The robust alignment of one group: `median(gt - est)` or
/// `nanmedian(gt / est)`.
fn median_alignment(alignment: Alignment, pairs: &[(f64, f64)]) -> f64 {
    match alignment {
        Alignment::None => 0.0,
        Alignment::Offset => {
            let mut d: Vec<f64> = pairs.iter().map(|(e, g)| g - e).collect();
            median_in_place(&mut d).unwrap_or(0.0)
        }
        Alignment::Scale => {
            let r: Vec<f64> = pairs.iter().map(|(e, g)| g / e).collect();
            nanmedian(&r).unwrap_or(f64::NAN)
        }
    }
}

/// The least-squares alignment of one group: `mean(gt - est)` or
/// `Σ est·gt / Σ est²` (1 if every estimate is 0).
fn least_squares_alignment(alignment: Alignment, pairs: &[(f64, f64)]) -> f64 {
    match alignment {
        Alignment::None => 0.0,
        Alignment::Offset => pairs.iter().map(|(e, g)| g - e).sum::<f64>() / pairs.len() as f64,
        Alignment::Scale => {
            let eg: f64 = pairs.iter().map(|(e, g)| e * g).sum();
            let ee: f64 = pairs.iter().map(|(e, _)| e * e).sum();
            if ee > 0.0 {
                eg / ee
            } else {
                1.0
            }
        }
    }
}

/// Depth errors of `est` against `gt` after aligning each group separately.
///
/// Per label of `groups`, over the pixels finite in both maps: with
/// [`Alignment::Offset`] `o = median(gt - est)` and `aligned = est + o`; with
/// [`Alignment::Scale`] `s = median(gt / est)` (numpy's `nanmedian`: NaN
/// ratios ignored, the mean of the two middle values for an even count; BiNI's
/// DiLiGenT protocol) and `aligned = s * est`; with [`Alignment::None`]
/// `aligned = est`. MADE and RMSE are then taken over all compared pixels of
/// all groups. `None` if no pixel is compared.
///
/// # Panics
/// If the three grids are not of one size.
pub fn depth_error(
    est: &DepthMap,
    gt: &DepthMap,
    groups: &Grid<Option<u32>>,
    alignment: Alignment,
) -> Option<DepthErrorStats> {
    let pairs = grouped_pairs(est, gt, groups);
    let (mut abs, mut sq, mut count) = (0.0, 0.0, 0usize);
    let mut out = Vec::with_capacity(pairs.len());
    for (label, p) in &pairs {
        let v = median_alignment(alignment, p);
        for &(e, g) in p {
            let r = apply(alignment, v, e) - g;
            abs += r.abs();
            sq += r * r;
        }
        count += p.len();
        out.push(GroupAlignment {
            label: *label,
            count: p.len(),
            offset_or_scale: v,
        });
    }
    (count > 0).then(|| DepthErrorStats {
        count,
        made: abs / count as f64,
        rmse: (sq / count as f64).sqrt(),
        groups: out,
    })
}

/// The per-pixel error behind `stats` (from [`depth_error`] on the same
/// maps, groups and alignment): `|aligned - gt|`, each pixel's estimate
/// aligned by its group's offset or scale; NaN where the pixel has no group,
/// its group is not in `stats`, or either depth is not finite.
///
/// # Panics
/// If the three grids are not of one size.
pub fn depth_error_map(
    est: &DepthMap,
    gt: &DepthMap,
    groups: &Grid<Option<u32>>,
    alignment: Alignment,
    stats: &DepthErrorStats,
) -> Grid<f64> {
    assert_eq!(est.size(), gt.size(), "depth maps differ in size");
    assert_eq!(
        est.size(),
        groups.size(),
        "group map differs in size from the depth maps"
    );
    Grid::from_fn(est.width(), est.height(), |c, r| {
        let (e, g) = (est.at(c, r), gt.at(c, r));
        let Some(label) = groups.at(c, r) else {
            return f64::NAN;
        };
        let Some(group) = stats.groups.iter().find(|gr| gr.label == label) else {
            return f64::NAN;
        };
        if !(e.is_finite() && g.is_finite()) {
            return f64::NAN;
        }
        (apply(alignment, group.offset_or_scale, e) - g).abs()
    })
}

/// The mean absolute depth error exactly as BiNI's evaluation computes it
/// (Cao et al., ECCV 2022, DiLiGenT protocol): over the pixels finite in both
/// maps, one global scale `s = nanmedian(gt / est)`, then
/// `MADE = nanmean(|s * est - gt|)`. `None` if no pixel is compared.
///
/// # Panics
/// If the maps differ in size.
pub fn bini_made(est: &DepthMap, gt: &DepthMap) -> Option<f64> {
    assert_eq!(est.size(), gt.size(), "depth maps differ in size");
    let pairs: Vec<(f64, f64)> = est
        .as_slice()
        .iter()
        .zip(gt.as_slice())
        .filter(|(e, g)| e.is_finite() && g.is_finite())
        .map(|(&e, &g)| (e, g))
        .collect();
    let ratios: Vec<f64> = pairs.iter().map(|(e, g)| g / e).collect();
    let s = nanmedian(&ratios)?;
    nanmean(pairs.iter().map(|(e, g)| (s * e - g).abs()))
}

/// The worst relative RMSE over groups after a least-squares alignment.
///
/// Per label of `groups`, over the pixels finite in both maps, the estimate is
/// aligned by the least-squares offset `mean(gt - est)` ([`Alignment::Offset`])
/// or scale `Σ est·gt / Σ est²` ([`Alignment::Scale`]), or not at all
/// ([`Alignment::None`]); the group's RMSE is divided by the range
/// `max(gt) - min(gt)` of the group's compared pixels (a group with zero range
/// scores 0 if its RMSE is 0, else infinity). Returns the maximum over groups,
/// or `None` if no pixel is compared. Integrator tests use it as "within 1e-3
/// of the depth range".
///
/// # Panics
/// If the three grids are not of one size.
pub fn relative_rmse_ls(
    est: &DepthMap,
    gt: &DepthMap,
    groups: &Grid<Option<u32>>,
    alignment: Alignment,
) -> Option<f64> {
    let pairs = grouped_pairs(est, gt, groups);
    let mut worst: Option<f64> = None;
    for p in pairs.values() {
        let v = least_squares_alignment(alignment, p);
        let sq: f64 = p
            .iter()
            .map(|&(e, g)| (apply(alignment, v, e) - g).powi(2))
            .sum();
        let rmse = (sq / p.len() as f64).sqrt();
        let (lo, hi) = p
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, g)| {
                (lo.min(g), hi.max(g))
            });
        let range = hi - lo;
        let rel = if range > 0.0 {
            rmse / range
        } else if rmse == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        worst = Some(worst.map_or(rel, |w: f64| w.max(rel)));
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(w: usize, h: usize, v: Vec<f64>) -> DepthMap {
        Grid::from_vec(w, h, v).unwrap()
    }

    fn one_group(w: usize, h: usize) -> Grid<Option<u32>> {
        Grid::filled(w, h, Some(0))
    }

    fn gt() -> DepthMap {
        DepthMap::from_fn(6, 5, |c, r| 2.0 + 0.1 * c as f64 + 0.05 * (r * r) as f64)
    }

    #[test]
    fn error_map_is_the_aligned_difference_behind_the_stats() {
        let g = gt();
        // Two groups: left half scaled by 2, right half by 3, one pixel off.
        let groups = Grid::from_fn(6, 5, |c, r| match (c, r) {
            (0, 0) => None,
            (c, _) if c < 3 => Some(0),
            _ => Some(1),
        });
        let mut est = Grid::from_fn(6, 5, |c, r| g.at(c, r) / if c < 3 { 2.0 } else { 3.0 });
        est.set(4, 2, est.at(4, 2) + 0.1);
        est.set(1, 1, f64::NAN);
        for alignment in [Alignment::Scale, Alignment::Offset] {
            let s = depth_error(&est, &g, &groups, alignment).unwrap();
            let map = depth_error_map(&est, &g, &groups, alignment, &s);
            assert!(map.at(0, 0).is_nan() && map.at(1, 1).is_nan());
            let finite: Vec<f64> = map
                .as_slice()
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            assert_eq!(finite.len(), s.count);
            let made = finite.iter().sum::<f64>() / finite.len() as f64;
            let rmse = (finite.iter().map(|v| v * v).sum::<f64>() / finite.len() as f64).sqrt();
            assert!((made - s.made).abs() < 1e-12, "{made} vs {}", s.made);
            assert!((rmse - s.rmse).abs() < 1e-12);
        }
        // With the scale alignment, the medians recover 2 and 3: zero error
        // except at the pixel moved, whose error is 3 * 0.1.
        let s = depth_error(&est, &g, &groups, Alignment::Scale).unwrap();
        let map = depth_error_map(&est, &g, &groups, Alignment::Scale, &s);
        assert!((map.at(4, 2) - 0.3).abs() < 1e-12, "{}", map.at(4, 2));
        assert!(map.at(5, 4).abs() < 1e-12 && map.at(2, 3).abs() < 1e-12);
        // A group missing from the stats draws NaN.
        let only_left = DepthErrorStats {
            groups: s.groups[..1].to_vec(),
            ..s.clone()
        };
        let map = depth_error_map(&est, &g, &groups, Alignment::Scale, &only_left);
        assert!(map.at(5, 4).is_nan() && map.at(2, 3).abs() < 1e-12);
    }

    #[test]
    fn identical_is_zero() {
        let g = gt();
        for a in [Alignment::None, Alignment::Offset, Alignment::Scale] {
            let s = depth_error(&g, &g, &one_group(6, 5), a).unwrap();
            assert_eq!((s.count, s.made, s.rmse), (30, 0.0, 0.0));
            assert_eq!(relative_rmse_ls(&g, &g, &one_group(6, 5), a), Some(0.0));
        }
        assert_eq!(bini_made(&g, &g), Some(0.0));
    }

    #[test]
    fn known_offset_and_scale_are_removed() {
        let g = gt();
        let groups = one_group(6, 5);
        let shifted = g.map(|d| d - 7.25);
        let s = depth_error(&shifted, &g, &groups, Alignment::Offset).unwrap();
        assert!((s.groups[0].offset_or_scale - 7.25).abs() < 1e-12);
        assert!(s.made < 1e-12 && s.rmse < 1e-12);
        assert!(relative_rmse_ls(&shifted, &g, &groups, Alignment::Offset).unwrap() < 1e-12);
        let scaled = g.map(|d| d / 4.0);
        let s = depth_error(&scaled, &g, &groups, Alignment::Scale).unwrap();
        assert!((s.groups[0].offset_or_scale - 4.0).abs() < 1e-12);
        assert!(s.made < 1e-12 && s.rmse < 1e-12);
        assert!(relative_rmse_ls(&scaled, &g, &groups, Alignment::Scale).unwrap() < 1e-12);
        assert!(bini_made(&scaled, &g).unwrap() < 1e-12);
        // Unaligned: the offset itself.
        let s = depth_error(&shifted, &g, &groups, Alignment::None).unwrap();
        assert!((s.made - 7.25).abs() < 1e-12 && (s.rmse - 7.25).abs() < 1e-12);
    }

    #[test]
    fn groups_are_aligned_separately() {
        let g = gt();
        let groups = Grid::from_fn(6, 5, |c, r| {
            if r == 4 {
                None
            } else {
                Some(u32::from(c >= 3) * 5)
            }
        });
        // Different offsets per group; the unlabelled row is wildly off.
        let est = DepthMap::from_fn(6, 5, |c, r| {
            g.at(c, r)
                + if r == 4 {
                    100.0
                } else if c >= 3 {
                    -1.0
                } else {
                    2.0
                }
        });
        let s = depth_error(&est, &g, &groups, Alignment::Offset).unwrap();
        assert_eq!(s.count, 24);
        assert_eq!(s.groups.len(), 2);
        assert_eq!((s.groups[0].label, s.groups[0].count), (0, 12));
        assert_eq!((s.groups[1].label, s.groups[1].count), (5, 12));
        assert!((s.groups[0].offset_or_scale + 2.0).abs() < 1e-12);
        assert!((s.groups[1].offset_or_scale - 1.0).abs() < 1e-12);
        assert!(s.made < 1e-12);
    }

    #[test]
    fn median_uses_numpy_convention_for_even_counts() {
        // gt - est = [0, 1, 3, 10]: median 2 (numpy), not 1 or 3.
        let g = grid(4, 1, vec![10.0, 11.0, 13.0, 20.0]);
        let e = DepthMap::filled(4, 1, 10.0);
        let s = depth_error(&e, &g, &one_group(4, 1), Alignment::Offset).unwrap();
        assert_eq!(s.groups[0].offset_or_scale, 2.0);
        // Residuals est + 2 - gt: [2, 1, -1, -8].
        assert!((s.made - 3.0).abs() < 1e-15);
        assert!((s.rmse - (70.0f64 / 4.0).sqrt()).abs() < 1e-15);
        // Ratios gt/est = [1, 2, 4, 8] (est = 1): scale 3.
        let g = grid(4, 1, vec![1.0, 2.0, 4.0, 8.0]);
        let e = DepthMap::filled(4, 1, 1.0);
        let s = depth_error(&e, &g, &one_group(4, 1), Alignment::Scale).unwrap();
        assert_eq!(s.groups[0].offset_or_scale, 3.0);
        // BiNI: |3 - 1| + |3 - 2| + |3 - 4| + |3 - 8| = 9, mean 2.25.
        assert_eq!(bini_made(&e, &g), Some(2.25));
    }

    #[test]
    fn non_finite_pixels_are_skipped() {
        let g = grid(3, 1, vec![1.0, f64::NAN, 3.0]);
        let e = grid(3, 1, vec![1.0, 2.0, f64::INFINITY]);
        let s = depth_error(&e, &g, &one_group(3, 1), Alignment::None).unwrap();
        assert_eq!((s.count, s.made), (1, 0.0));
        assert_eq!(bini_made(&e, &g), Some(0.0));
        let nan = DepthMap::filled(3, 1, f64::NAN);
        assert!(depth_error(&nan, &g, &one_group(3, 1), Alignment::Scale).is_none());
        assert!(bini_made(&nan, &g).is_none());
        assert!(relative_rmse_ls(&nan, &g, &one_group(3, 1), Alignment::Scale).is_none());
    }

    #[test]
    fn relative_rmse_takes_the_worst_group() {
        // Group 0: gt 0..=3 (range 3), residual ±0.3 after the LS offset: 0.1.
        // Group 1: gt 10, 30 (range 20), residual ±1: 0.05.
        let g = grid(6, 1, vec![0.0, 1.0, 2.0, 3.0, 10.0, 30.0]);
        let e = grid(6, 1, vec![5.3, 5.7, 7.3, 7.7, 16.0, 34.0]);
        let groups = Grid::from_vec(6, 1, [0, 0, 0, 0, 1, 1].map(Some).to_vec()).unwrap();
        let r = relative_rmse_ls(&e, &g, &groups, Alignment::Offset).unwrap();
        assert!((r - 0.1).abs() < 1e-12, "{r}");
        // A pure scale is removed by the least-squares scale.
        let r_scale = relative_rmse_ls(&g.map(|d| 2.0 * d), &g, &groups, Alignment::Scale).unwrap();
        assert!(r_scale < 1e-15);
    }
}
