//! Depth maps as pictures.

use relief_geom::DepthMap;

use crate::colour_bar::{with_colour_bar, ColourScale};
use crate::RgbImage;

/// The `p`-th quantile (`0..=1`) of sorted values, interpolated linearly.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (sorted[j] - sorted[i]) * (pos - i as f64)
}

/// The colour scale of [`depth_picture`]: the 1st to 99th percentile of the
/// finite depths (linearly interpolated), reversed so that near is warm
/// (red) and far cool (blue); `0..0` if no depth is finite.
pub fn depth_scale(depth: &DepthMap) -> ColourScale {
    let mut finite: Vec<f64> = depth
        .as_slice()
        .iter()
        .copied()
        .filter(|d| d.is_finite())
        .collect();
    finite.sort_by(f64::total_cmp);
    let (lo, hi) = if finite.is_empty() {
        (0.0, 0.0)
    } else {
        (quantile(&finite, 0.01), quantile(&finite, 0.99))
    };
    ColourScale {
        lo,
        hi,
        reversed: true,
    }
}

/// A picture of `depth` on [`depth_scale`] (NaN and infinite depths black),
/// with a colour bar to its right labelled with the far end (top, followed
/// by `unit`), the middle and the near end (bottom); sizes as in
/// [`ColourBarLayout`](crate::ColourBarLayout), the map at `(0, margin)`.
pub fn depth_picture(depth: &DepthMap, unit: &str) -> RgbImage {
    let scale = depth_scale(depth);
    with_colour_bar(&scale.paint(depth), &scale, unit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour_bar::{bar_labels, bar_layout};
    use crate::{turbo, ColourBarLayout};
    use relief_geom::Grid;

    #[test]
    fn near_is_warm_far_is_cool_and_the_bar_is_labelled() {
        let d = Grid::from_fn(
            10,
            10,
            |c, r| if c == 0 { f64::NAN } else { (c + r) as f64 },
        );
        let s = depth_scale(&d);
        // 90 finite depths 1..=18; the 1st and 99th percentiles.
        let mut v: Vec<f64> = (1..10)
            .flat_map(|c| (0..10).map(move |r| (c + r) as f64))
            .collect();
        v.sort_by(f64::total_cmp);
        assert!((s.lo - quantile(&v, 0.01)).abs() < 1e-12);
        assert!((s.hi - quantile(&v, 0.99)).abs() < 1e-12);
        assert!(s.lo > 1.0 && s.lo < 2.0 && s.hi > 17.0 && s.hi < 18.0);
        let img = depth_picture(&d, "mm");
        assert_eq!(bar_labels(&s, "mm"), ["17.1mm", "9.5", "1.9"]);
        let layout = ColourBarLayout::new(10, 10, 6);
        assert_eq!(bar_layout(10, 10, &s, "mm"), layout);
        let m = layout.margin;
        assert_eq!(img.size(), (layout.width, layout.height));
        assert_eq!(img.at(0, m + 3), [0, 0, 0]);
        let near = img.at(1, m);
        let far = img.at(9, m + 9);
        assert_eq!(near, turbo(1.0));
        assert_eq!(far, turbo(0.0));
        assert!(near[0] > near[2] && far[2] > far[0], "{near:?} {far:?}");
        // Top of the bar is the far end's colour.
        assert_eq!(img.at(layout.bar_col, m), far);
        let ink = (0..layout.height)
            .flat_map(|r| (layout.label_col..layout.width).map(move |c| (c, r)))
            .filter(|&(c, r)| img.at(c, r) == crate::colour_bar::INK)
            .count();
        assert!(ink > 20, "{ink}");
    }

    #[test]
    fn no_finite_depth_draws_black() {
        let d = Grid::filled(4, 4, f64::NAN);
        let img = depth_picture(&d, "");
        assert_eq!(
            img.at(2, ColourBarLayout::new(4, 4, 1).margin + 1),
            [0, 0, 0]
        );
    }
}
