//! Triangle meshes from depth maps: one vertex per valid pixel, two triangles
//! per valid 2x2 block, wound to face the camera, with the triangles across
//! depth discontinuities dropped using BiNI's weight maps.
//!
//! ```
//! use relief_geom::{dot3, DepthMap, Projection};
//! use relief_mesh::{grid_mesh, GridMeshParams};
//!
//! let projection = Projection::Orthographic { pixel_size: 1.0 };
//! let depth = DepthMap::from_fn(4, 3, |col, row| 5.0 + 0.1 * col as f64 - 0.2 * row as f64);
//! let mesh = grid_mesh(&depth, &projection, None, &GridMeshParams::default());
//! assert_eq!((mesh.vertex_count(), mesh.triangle_count()), (12, 12));
//! // Every face looks at the camera (toward -z).
//! for t in 0..mesh.triangle_count() {
//!     assert!(dot3(mesh.face_normal(t), projection.toward_camera(0.0, 0.0)) > 0.0);
//! }
//! ```
//!
//! BiNI (Cao et al., "Bilateral Normal Integration", ECCV 2022) gives each
//! pixel one-sided weights toward its four neighbours; two pixels on either
//! side of a depth jump both put weights near 0 on the edge between them
//! ([`edge_continuity`]). [`grid_mesh`] drops every block with such an edge.

mod edges;
mod grid_mesh;
mod vertex_normals;

pub use edges::{edge_continuity, EdgeContinuity, DEFAULT_MIN_EDGE_WEIGHT};
pub use grid_mesh::{grid_mesh, GridMeshParams};
pub use vertex_normals::area_weighted_normals;
