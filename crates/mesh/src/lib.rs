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
//!
//! Surfaces from many posed depth maps: [`TsdfVolume`] fuses them into a
//! sparse truncated signed distance volume (as Open3D's `ScalableTSDFVolume`;
//! [`TsdfParams::default`] is 2DGS's DTU setting) and meshes its zero level by
//! marching cubes, which [`marching_cubes`] also runs on any sampled field.
//! [`largest_component`] drops floating pieces, and [`manifold_report`] says
//! whether a mesh is closed, manifold and consistently oriented.
//!
//! ```
//! use relief_mesh::{largest_component, manifold_report, marching_cubes};
//! // Two balls of radii 0.3 and 0.1 on a 24^3 grid; keep the larger.
//! let h = 1.0 / 23.0;
//! let ball = |p: [f64; 3], c: f64, r: f64| ((p[0] - c).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - r;
//! let mesh = marching_cubes([24; 3], [-0.5; 3], h, |i, j, k| {
//!     let p = [i, j, k].map(|v| -0.5 + h * v as f64);
//!     Some(ball(p, -0.15, 0.3).min(ball(p, 0.35, 0.1)) as f32)
//! }, 0.0).unwrap();
//! let big = largest_component(&mesh);
//! assert!(big.triangle_count() < mesh.triangle_count());
//! assert!(big.positions.iter().all(|p| p[0] < 0.2));
//! let report = manifold_report(&big);
//! assert!(report.is_closed() && report.is_manifold() && report.is_oriented());
//! assert_eq!(report.euler_characteristic(), 2);
//! ```

mod components;
mod edges;
mod error;
mod grid_mesh;
mod marching_cubes;
mod mc_tables;
mod tsdf;

pub use components::{
    connected_components, largest_component, largest_component_with_map, manifold_report,
    ManifoldReport,
};
pub use edges::{edge_continuity, EdgeContinuity, DEFAULT_MIN_EDGE_WEIGHT};
pub use error::MeshError;
pub use grid_mesh::{grid_mesh, GridMeshParams};
pub use marching_cubes::{marching_cubes, sphere_by_marching_cubes};
pub use relief_geom::area_weighted_normals;
pub use tsdf::{
    ColouredMesh, TsdfInfo, TsdfParams, TsdfVolume, Voxel, BLOCK_SIZE, DEFAULT_DEPTH_MAX,
    DEFAULT_TRUNCATION, DEFAULT_VOXEL_SIZE, MAX_TRUNCATION_VOXELS,
};
