//! Error heat maps: scalar maps side by side on one turbo colour scale from
//! 0, with a labelled colour bar (angular errors in degrees, depth errors in
//! millimetres, ...).

use relief_geom::Grid;

use crate::colour_bar::{with_colour_bar, ColourScale, BACKGROUND, GAP_PX, INK};
use crate::font::{draw_text, GLYPH_ADVANCE, GLYPH_HEIGHT};
use crate::{RgbImage, VizError};

/// A drawn heat map.
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    /// The picture.
    pub image: RgbImage,
    /// The value at the top of the scale.
    pub max: f64,
    /// Rows above the maps: a title band (`font_h + margin + 1` rows with
    /// titles, see [`ColourBarLayout`](crate::ColourBarLayout)) plus the bar's
    /// margin.
    pub maps_row: usize,
}

/// The 99th percentile of the finite values of `panels` (the `len * 99 /
/// 100`-th smallest), or 1 if there are none or it is not positive.
pub fn percentile_99(panels: &[Grid<f64>]) -> f64 {
    let mut all: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.as_slice().iter().copied().filter(|v| v.is_finite()))
        .collect();
    all.sort_by(f64::total_cmp);
    let top = all.get(all.len() * 99 / 100).copied().unwrap_or(1.0);
    if top > 0.0 {
        top
    } else {
        1.0
    }
}

/// Draws `panels` (all of one size) side by side, [`GAP_PX`] apart on a white
/// canvas, on one turbo colour scale from 0 (dark blue) to `max` (dark red;
/// values above are clamped), NaN black, followed by a vertical colour bar
/// labelled `0`, `max / 2` and `max` plus `unit` (see
/// [`with_colour_bar`]). With `max = None` the scale tops at
/// [`percentile_99`] of the finite values; a given `max` that is not
/// positive and finite becomes 1.
///
/// `titles`, when not empty, has one title per panel, drawn in a band above
/// it and cut to the panel's width.
///
/// # Errors
/// [`VizError::NoPanels`], [`VizError::SizeMismatch`] or
/// [`VizError::TitleCount`].
pub fn heatmap(
    panels: &[Grid<f64>],
    titles: &[&str],
    unit: &str,
    max: Option<f64>,
) -> Result<Heatmap, VizError> {
    let Some(first) = panels.first() else {
        return Err(VizError::NoPanels);
    };
    let (w, h) = first.size();
    if let Some(p) = panels.iter().find(|p| p.size() != (w, h)) {
        return Err(VizError::SizeMismatch(w, h, p.width(), p.height()));
    }
    if !titles.is_empty() && titles.len() != panels.len() {
        return Err(VizError::TitleCount {
            titles: titles.len(),
            panels: panels.len(),
        });
    }
    let top = max.unwrap_or_else(|| percentile_99(panels));
    let top = if top.is_finite() && top > 0.0 {
        top
    } else {
        1.0
    };
    let scale = ColourScale {
        lo: 0.0,
        hi: top,
        reversed: false,
    };
    let panels_w = panels.len() * w + (panels.len() - 1) * GAP_PX;
    let mut maps = RgbImage::filled(panels_w, h, BACKGROUND);
    for (k, p) in panels.iter().enumerate() {
        for r in 0..h {
            for c in 0..w {
                maps.set(k * (w + GAP_PX) + c, r, scale.colour(p.at(c, r)));
            }
        }
    }
    let barred = with_colour_bar(&maps, &scale, unit);
    let layout = crate::ColourBarLayout::new(panels_w, h, 0);
    if titles.is_empty() {
        return Ok(Heatmap {
            image: barred,
            max: top,
            maps_row: layout.margin,
        });
    }
    let font_scale = layout.font_scale;
    let band = GLYPH_HEIGHT * font_scale + layout.margin + 1;
    let (bw, bh) = barred.size();
    let mut image = RgbImage::filled(bw, bh + band, BACKGROUND);
    for r in 0..bh {
        for c in 0..bw {
            image.set(c, band + r, barred.at(c, r));
        }
    }
    let fit = (w / font_scale + 1) / GLYPH_ADVANCE;
    for (k, title) in titles.iter().enumerate() {
        let cut: String = title.chars().take(fit).collect();
        draw_text(
            &mut image,
            k * (w + GAP_PX),
            layout.margin,
            &cut,
            font_scale,
            INK,
        );
    }
    Ok(Heatmap {
        image,
        max: top,
        maps_row: band + layout.margin,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{turbo, ColourBarLayout};

    #[test]
    fn panels_bar_and_labels() {
        let a = Grid::from_fn(20, 10, |c, _| c as f64);
        let mut b = a.clone();
        b.set(0, 0, f64::NAN);
        let hm = heatmap(&[a, b], &[], "°", Some(10.0)).unwrap();
        assert_eq!(hm.max, 10.0);
        let img = &hm.image;
        let m = hm.maps_row;
        // Widest label "10°": 3 characters; panels 20 + 4 + 20 wide.
        let layout = ColourBarLayout::new(44, 10, 3);
        assert_eq!(img.size(), (layout.width, layout.height));
        assert_eq!(m, 3);
        // Panel 1 pixel (0, 0) is value 0: turbo(0); panel 2's NaN is black.
        assert_eq!(img.at(0, m), turbo(0.0));
        assert_eq!(img.at(24, m), [0, 0, 0]);
        assert_eq!(img.at(5, m), turbo(0.5));
        // Values above the maximum are clamped to its colour.
        assert_eq!(img.at(15, m), turbo(1.0));
        // The gap between the panels is background.
        assert_eq!(img.at(21, m), BACKGROUND);
        // The bar: top is the maximum's colour, bottom zero's.
        let bar_x = 20 * 2 + 4 + 8;
        assert_eq!(layout.bar_col, bar_x);
        assert_eq!(img.at(bar_x, m), turbo(1.0));
        assert_eq!(img.at(bar_x, img.height() - 1 - m), turbo(0.0));
        // Labels are drawn in black to the right of the bar.
        let black = (layout.label_col..img.width())
            .flat_map(|x| (0..img.height()).map(move |y| (x, y)))
            .filter(|&(x, y)| img.at(x, y) == INK)
            .count();
        assert!(black > 20, "{black} label pixels");
    }

    #[test]
    fn titles_go_above_their_panels() {
        let a = Grid::from_fn(30, 12, |c, r| (c * r) as f64);
        let plain = heatmap(std::slice::from_ref(&a), &[], "mm", None).unwrap();
        let titled = heatmap(&[a.clone(), a], &["bini", "poisson"], "mm", None).unwrap();
        assert_eq!(titled.max, plain.max);
        let band = titled.maps_row - plain.maps_row;
        assert_eq!(band, 5 + 3 + 1);
        assert_eq!(titled.image.height(), plain.image.height() + band);
        // Ink above each panel, none above the gap.
        for x0 in [0, 34] {
            let ink = (0..band)
                .flat_map(|r| (x0..x0 + 30).map(move |c| (c, r)))
                .filter(|&(c, r)| titled.image.at(c, r) == INK)
                .count();
            assert!(ink > 10, "{ink} title pixels over the panel at {x0}");
        }
        // The maps themselves are unchanged by the band.
        assert_eq!(
            titled.image.at(7, titled.maps_row + 5),
            plain.image.at(7, plain.maps_row + 5)
        );
    }

    #[test]
    fn automatic_maximum_is_the_99th_percentile() {
        let a = Grid::from_fn(100, 1, |c, _| (c + 1) as f64);
        assert_eq!(percentile_99(std::slice::from_ref(&a)), 100.0);
        let b = Grid::from_fn(200, 1, |c, _| (c + 1) as f64);
        assert_eq!(percentile_99(&[b]), 199.0);
        assert_eq!(percentile_99(&[Grid::filled(3, 3, f64::NAN)]), 1.0);
        assert_eq!(percentile_99(&[Grid::filled(3, 3, 0.0)]), 1.0);
    }

    #[test]
    fn bad_input() {
        assert_eq!(heatmap(&[], &[], "mm", None), Err(VizError::NoPanels));
        let a = Grid::filled(3, 3, 1.0);
        let b = Grid::filled(4, 3, 1.0);
        assert_eq!(
            heatmap(&[a.clone(), b], &[], "mm", None),
            Err(VizError::SizeMismatch(3, 3, 4, 3))
        );
        assert_eq!(
            heatmap(&[a], &["x", "y"], "mm", None),
            Err(VizError::TitleCount {
                titles: 2,
                panels: 1
            })
        );
    }
}
