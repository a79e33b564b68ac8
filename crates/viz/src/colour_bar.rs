//! Linear colour scales on the turbo map and the labelled colour bar drawn
//! beside a picture.

use relief_geom::Grid;

use crate::font::{draw_text, text_width, GLYPH_HEIGHT};
use crate::{turbo, RgbImage};

/// Colour of the canvas around the maps and the bar.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Colour of undefined (NaN or infinite) values.
pub const UNDEFINED: [u8; 3] = [0, 0, 0];
/// Colour of the labels.
pub const INK: [u8; 3] = [0, 0, 0];
/// Space between the picture and the bar (and between heat-map panels),
/// pixels.
pub const GAP_PX: usize = 4;

/// Values `lo..=hi` mapped linearly onto the turbo colour map: `lo` dark
/// blue and `hi` dark red, or the other way round when `reversed`. Values
/// outside are clamped; NaN and infinite values are [`UNDEFINED`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourScale {
    /// The value at the low end.
    pub lo: f64,
    /// The value at the high end.
    pub hi: f64,
    /// `lo` red and `hi` blue (depth: near warm, far cool).
    pub reversed: bool,
}

impl ColourScale {
    /// Where `v` falls on the scale, `0..=1` (clamped; 0.5 everywhere when
    /// `hi <= lo`).
    pub fn position(&self, v: f64) -> f64 {
        if self.hi > self.lo {
            ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
        } else {
            0.5
        }
    }

    /// The colour of `v`.
    pub fn colour(&self, v: f64) -> [u8; 3] {
        if !v.is_finite() {
            return UNDEFINED;
        }
        let t = self.position(v);
        turbo(if self.reversed { 1.0 - t } else { t })
    }

    /// The image of `map` on this scale.
    pub fn paint(&self, map: &Grid<f64>) -> RgbImage {
        map.map(|&v| self.colour(v))
    }
}

/// A tick label for `v` on a scale spanning `span`: three significant digits
/// of the span (`2 - floor(log10(span))` decimals, 0 to 6), trailing zeros
/// dropped: `7.5`, `15`, `0.0123`, `1500`.
pub fn tick_label(v: f64, span: f64) -> String {
    let span = if span.is_finite() && span > 0.0 {
        span
    } else if v != 0.0 && v.is_finite() {
        v.abs()
    } else {
        1.0
    };
    let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    let mut s = format!("{v:.decimals$}");
    if s.contains('.') {
        s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    }
    if s == "-0" {
        s = "0".to_string();
    }
    s
}

/// Where the parts of a picture with a colour bar go.
///
/// For content `w x h` (the maps): the font is drawn at `font_scale = 2`
/// image pixels per font pixel when `h >= 200`, else 1; `margin = font_h / 2
/// + 1` with `font_h = 5 font_scale`. The content sits at `(0, margin)`; the
/// bar, `6 font_scale` wide, [`GAP_PX`] `* 2` to its right, spans rows
/// `margin .. height - margin`; the labels start 2 px right of the bar.
/// `width = w + 2 GAP_PX + bar_width + 2 + label_width` (the widest label)
/// and `height = max(h, 3 font_h) + 2 margin`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ColourBarLayout {
    /// Image pixels per font pixel.
    pub font_scale: usize,
    /// Rows above and below the content and the bar.
    pub margin: usize,
    /// First column of the bar.
    pub bar_col: usize,
    /// Width of the bar, pixels.
    pub bar_width: usize,
    /// Rows of the bar (from row `margin`).
    pub bar_rows: usize,
    /// First column of the labels.
    pub label_col: usize,
    /// Width of the whole picture.
    pub width: usize,
    /// Height of the whole picture.
    pub height: usize,
}

impl ColourBarLayout {
    /// The layout for content `width x height` and the widest label
    /// `label_chars` characters long.
    pub fn new(width: usize, height: usize, label_chars: usize) -> Self {
        let font_scale = if height >= 200 { 2 } else { 1 };
        let font_h = GLYPH_HEIGHT * font_scale;
        let margin = font_h / 2 + 1;
        let bar_width = 6 * font_scale;
        let bar_col = width + 2 * GAP_PX;
        let label_col = bar_col + bar_width + 2;
        let label_width = text_width(&"0".repeat(label_chars), font_scale);
        let bar_rows = height.max(3 * font_h);
        Self {
            font_scale,
            margin,
            bar_col,
            bar_width,
            bar_rows,
            label_col,
            width: label_col + label_width,
            height: bar_rows + 2 * margin,
        }
    }

    /// The value the bar shows at bar row `r` (0 = top = `hi`, last =
    /// `lo`).
    pub fn bar_value(&self, scale: &ColourScale, r: usize) -> f64 {
        let t = 1.0 - r as f64 / (self.bar_rows - 1).max(1) as f64;
        scale.lo + t * (scale.hi - scale.lo)
    }
}

/// The labels of the bar of `scale`, top to bottom: `hi` followed by
/// `unit`, the middle, `lo` (see [`tick_label`]).
pub fn bar_labels(scale: &ColourScale, unit: &str) -> [String; 3] {
    let span = scale.hi - scale.lo;
    [
        format!("{}{unit}", tick_label(scale.hi, span)),
        tick_label(0.5 * (scale.lo + scale.hi), span),
        tick_label(scale.lo, span),
    ]
}

/// The layout of [`with_colour_bar`] for content `width x height`.
pub fn bar_layout(width: usize, height: usize, scale: &ColourScale, unit: &str) -> ColourBarLayout {
    let chars = bar_labels(scale, unit)
        .iter()
        .map(|l| l.chars().count())
        .max()
        .unwrap_or(0);
    ColourBarLayout::new(width, height, chars)
}

/// `content` with a colour bar of `scale` to its right, labelled with the
/// values at its top (`hi`, followed by `unit`), middle and bottom (`lo`);
/// see [`ColourBarLayout`] for where everything goes. The bar's top row is
/// `scale.colour(hi)` and its bottom row `scale.colour(lo)`.
pub fn with_colour_bar(content: &RgbImage, scale: &ColourScale, unit: &str) -> RgbImage {
    let (w, h) = content.size();
    let labels = bar_labels(scale, unit);
    let layout = bar_layout(w, h, scale, unit);
    let mut image = RgbImage::filled(layout.width, layout.height, BACKGROUND);
    for r in 0..h {
        for c in 0..w {
            image.set(c, layout.margin + r, content.at(c, r));
        }
    }
    for r in 0..layout.bar_rows {
        let colour = scale.colour(layout.bar_value(scale, r));
        for c in 0..layout.bar_width {
            image.set(layout.bar_col + c, layout.margin + r, colour);
        }
    }
    let font_h = GLYPH_HEIGHT * layout.font_scale;
    let bottom = layout.margin + layout.bar_rows - 1;
    let rows = [
        layout.margin - font_h / 2,
        layout.margin + layout.bar_rows / 2 - font_h / 2,
        bottom - font_h / 2,
    ];
    for (text, row) in labels.iter().zip(rows) {
        draw_text(
            &mut image,
            layout.label_col,
            row,
            text,
            layout.font_scale,
            INK,
        );
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels() {
        assert_eq!(tick_label(7.5, 15.0), "7.5");
        assert_eq!(tick_label(15.0, 15.0), "15");
        assert_eq!(tick_label(0.0123, 0.05), "0.0123");
        assert_eq!(tick_label(1500.0, 400.0), "1500");
        assert_eq!(tick_label(2.875, 0.7), "2.875");
        assert_eq!(tick_label(-0.0001, 10.0), "0");
        assert_eq!(tick_label(3.0, 0.0), "3");
    }

    #[test]
    fn scale_colours() {
        let s = ColourScale {
            lo: 2.0,
            hi: 4.0,
            reversed: false,
        };
        assert_eq!(s.colour(2.0), turbo(0.0));
        assert_eq!(s.colour(3.0), turbo(0.5));
        assert_eq!(s.colour(9.0), turbo(1.0));
        assert_eq!(s.colour(f64::NAN), UNDEFINED);
        let r = ColourScale {
            reversed: true,
            ..s
        };
        assert_eq!(r.colour(2.0), turbo(1.0));
        assert_eq!(r.colour(4.0), turbo(0.0));
    }

    /// The bar's colours follow the colour map monotonically from top (`hi`)
    /// to bottom (`lo`), the labels are drawn, the size is the layout's.
    #[test]
    fn bar_follows_the_scale_and_is_labelled() {
        for (h, reversed) in [(30, false), (240, true)] {
            let content = RgbImage::filled(50, h, [10, 200, 10]);
            let scale = ColourScale {
                lo: 1.5,
                hi: 3.5,
                reversed,
            };
            let img = with_colour_bar(&content, &scale, "mm");
            assert_eq!(bar_labels(&scale, "mm"), ["3.5mm", "2.5", "1.5"]);
            let layout = ColourBarLayout::new(50, h, 5);
            assert_eq!(bar_layout(50, h, &scale, "mm"), layout);
            assert_eq!(img.size(), (layout.width, layout.height));
            assert_eq!(layout.font_scale, if h >= 200 { 2 } else { 1 });
            assert_eq!(img.at(0, layout.margin), [10, 200, 10]);
            assert_eq!(img.at(49, layout.margin + h - 1), [10, 200, 10]);
            assert_eq!(img.at(0, 0), BACKGROUND);
            // Each bar row is the colour of a value that falls monotonically
            // down the bar: its turbo position (found by nearest colour on a
            // fine sampling) never moves the wrong way.
            let mut last = f64::INFINITY;
            for r in 0..layout.bar_rows {
                let c = img.at(layout.bar_col + 1, layout.margin + r);
                let v = layout.bar_value(&scale, r);
                assert_eq!(c, scale.colour(v), "row {r}");
                let t = nearest_turbo_position(c);
                let value_pos = if reversed { 1.0 - t } else { t };
                assert!(
                    value_pos <= last + 1.0 / 255.0,
                    "row {r}: {value_pos} after {last}"
                );
                last = value_pos;
            }
            assert_eq!(img.at(layout.bar_col, layout.margin), scale.colour(3.5));
            assert_eq!(
                img.at(layout.bar_col, layout.margin + layout.bar_rows - 1),
                scale.colour(1.5)
            );
            // Ink in the label column, near the top, middle and bottom.
            let ink_rows: Vec<usize> = (0..layout.height)
                .filter(|&r| (layout.label_col..layout.width).any(|c| img.at(c, r) == INK))
                .collect();
            assert!(ink_rows.len() >= 3 * 4 * layout.font_scale, "{ink_rows:?}");
            let third = layout.height / 3;
            assert!(ink_rows.iter().any(|&r| r < third));
            assert!(ink_rows.iter().any(|&r| (third..2 * third).contains(&r)));
            assert!(ink_rows.iter().any(|&r| r >= 2 * third));
        }
    }

    /// The position in `0..=1` whose turbo colour is nearest to `c`.
    fn nearest_turbo_position(c: [u8; 3]) -> f64 {
        let d = |t: f64| {
            let p = turbo(t);
            (0..3)
                .map(|k| (p[k] as f64 - c[k] as f64).powi(2))
                .sum::<f64>()
        };
        (0..=2550)
            .map(|i| i as f64 / 2550.0)
            .min_by(|&a, &b| d(a).total_cmp(&d(b)))
            .unwrap()
    }
}
