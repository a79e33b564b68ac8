//! Pictures of relief's maps and meshes, drawn in memory as
//! [`RgbImage`]s (8-bit sRGB, `Grid<[u8; 3]>`); relief-io writes them
//! (`write_rgb_png`). Pure computation: no file is read or written here.
//!
//! - [`turbo`]: Google's turbo colour map; [`ColourScale`]: values mapped
//!   linearly onto it.
//! - [`with_colour_bar`]: a picture with a labelled colour bar to its right
//!   (top, middle and bottom values, the unit after the top one), drawn with
//!   a small bitmap font ([`draw_text`]); [`ColourBarLayout`] says where
//!   everything goes.
//! - [`heatmap`]: error maps side by side on one scale from 0, with a bar
//!   and optional panel titles; [`depth_picture`]: a depth map, near warm
//!   and far cool, with a bar.
//! - [`shaded_views`]: a mesh Lambert-shaded and lit from the camera, seen
//!   by the camera and from 45° to its right ([`lambert_view`]).
//!
//! ```
//! use relief_geom::Grid;
//! use relief_viz::{heatmap, turbo};
//!
//! let errors = Grid::from_fn(40, 30, |c, _| c as f64 / 4.0);
//! let hm = heatmap(&[errors], &["bini"], "°", Some(10.0)).unwrap();
//! assert_eq!(hm.max, 10.0);
//! // Column 0 holds zeros: the bottom of the scale.
//! assert_eq!(hm.image.at(0, hm.maps_row), turbo(0.0));
//! ```

mod colormap;
mod colour_bar;
mod depth;
mod error;
mod font;
mod heatmap;
mod shaded;

/// An 8-bit sRGB picture.
pub type RgbImage = relief_geom::Grid<[u8; 3]>;

pub use colormap::turbo;
pub use colour_bar::{
    bar_labels, bar_layout, tick_label, with_colour_bar, ColourBarLayout, ColourScale, BACKGROUND,
    GAP_PX, INK, UNDEFINED,
};
pub use depth::{depth_picture, depth_scale};
pub use error::VizError;
pub use font::{draw_text, glyph, text_width, GLYPH_ADVANCE, GLYPH_HEIGHT, GLYPH_WIDTH};
pub use heatmap::{heatmap, percentile_99, Heatmap};
pub use shaded::{gray, lambert_view, shaded_views, ShadedViewsParams};
