//! relief: surfaces from surface normals.
//!
//! A facade over the workspace's library crates: [`geom`] (core types),
//! [`io`] (files), [`synth`] (analytic surfaces), [`metrics`] (scores),
//! [`bini`] (bilateral normal integration), [`mesh`] (meshes from depth),
//! [`normals`] (normal estimators: photometric stereo) and [`viz`]
//! (pictures: colour bars, heat maps, shaded mesh views).
//!
//! ```
//! use relief::{bini, metrics, synth};
//! // Render a sphere cap in perspective, integrate its normals, score the depth.
//! let projection = synth::default_perspective(96, 72);
//! let r = synth::render(&synth::Surface::sphere_default(), 96, 72, &projection);
//! let out = bini::integrate(&r.normals, &r.mask, &projection, &bini::BiniParams::default()).unwrap();
//! let (labels, _) = out.domain.components();
//! let err = metrics::relative_rmse_ls(&out.depth, &r.depth, &labels, metrics::Alignment::Scale).unwrap();
//! assert!(err < 0.05, "relative depth RMSE {err}");
//! ```

pub use relief_bini as bini;
pub use relief_geom as geom;
pub use relief_io as io;
pub use relief_mesh as mesh;
pub use relief_metrics as metrics;
pub use relief_normals as normals;
pub use relief_synth as synth;
pub use relief_viz as viz;
