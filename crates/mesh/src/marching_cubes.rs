//! Marching cubes (Lorensen and Cline, SIGGRAPH 1987) on a dense sample grid,
//! and the per-cube code the sparse TSDF volume shares.
//!
//! A sample is *inside* when its value is below the iso level and *outside*
//! otherwise. Each cube whose eight corners are known and not all on one side
//! gets the triangles of its case ([`crate::mc_tables`]); the vertex on an
//! edge is interpolated linearly between the edge's corners and shared by
//! every cube around that edge. Triangles face from inside to outside: for a
//! signed distance that is negative inside a solid, normals point out of it.

use crate::mc_tables::{CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS, TRIANGLES};
use crate::MeshError;
use relief_geom::area_weighted_normals;
use relief_geom::TriMesh;

/// No vertex yet on an edge.
pub(crate) const NO_VERTEX: u32 = u32::MAX;

/// The case index of a cube with corner values `v` (bit `c` set when corner
/// `c` is inside, `v[c] < iso`).
#[inline]
pub(crate) fn cube_case(v: &[f32; 8], iso: f32) -> usize {
    let mut case = 0;
    for (c, &value) in v.iter().enumerate() {
        if value < iso {
            case |= 1 << c;
        }
    }
    case
}

/// Pushes the triangles of `case` onto `out`; `vertex(e)` returns the index
/// of the vertex on cube edge `e` (creating it when needed).
#[inline]
pub(crate) fn polygonise(
    case: usize,
    mut vertex: impl FnMut(usize) -> u32,
    out: &mut Vec<[u32; 3]>,
) {
    let table = &TRIANGLES[case];
    let mut i = 0;
    while table[i] >= 0 {
        out.push([
            vertex(table[i] as usize),
            vertex(table[i + 1] as usize),
            vertex(table[i + 2] as usize),
        ]);
        i += 3;
    }
}

/// Where the iso level crosses the edge from a sample of value `lower` to one
/// of value `upper`, as a fraction of the edge from `lower` (in 0..=1; the
/// values must straddle `iso`).
#[inline]
pub(crate) fn crossing(lower: f32, upper: f32, iso: f32) -> f64 {
    let (a, b, iso) = (f64::from(lower), f64::from(upper), f64::from(iso));
    ((iso - a) / (b - a)).clamp(0.0, 1.0)
}

/// The offset `(dx, dy, dz)` of cube edge `e`'s lower corner and its axis.
#[inline]
pub(crate) fn edge_origin(e: usize) -> ([usize; 3], usize) {
    (CORNER_OFFSETS[EDGE_CORNERS[e][0]], EDGE_AXIS[e])
}

/// The unit axis vector an edge vertex falls back to as its normal (when its
/// triangles have no area): along `axis`, from the inside corner toward the
/// outside one. `lower_inside` says whether the edge's lower corner is inside.
#[inline]
pub(crate) fn axis_normal(axis: usize, lower_inside: bool) -> [f64; 3] {
    let mut n = [0.0; 3];
    n[axis] = if lower_inside { 1.0 } else { -1.0 };
    n
}

/// Packs an edge vertex's fallback normal (see [`axis_normal`]) in a byte.
#[inline]
pub(crate) fn pack_axis(axis: usize, lower_inside: bool) -> u8 {
    (axis as u8) << 1 | u8::from(lower_inside)
}

/// Unpacks [`pack_axis`].
#[inline]
pub(crate) fn unpack_axis(code: u8) -> [f64; 3] {
    axis_normal(usize::from(code >> 1), code & 1 == 1)
}

/// Vertex normals of a marching-cubes mesh: area-weighted face normals, and
/// for a vertex whose triangles have no area, its edge's axis (`fallback`
/// packed by [`pack_axis`]).
pub(crate) fn mc_normals(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    fallback: &[u8],
) -> Vec<[f64; 3]> {
    area_weighted_normals(positions, triangles, |i| unpack_axis(fallback[i]))
}

/// The iso-surface of a sampled field by marching cubes.
///
/// Sample `(i, j, k)` (for `i < dims[0]`, `j < dims[1]`, `k < dims[2]`) lies
/// at `origin + voxel_size * (i, j, k)` and has value `value(i, j, k)`, or
/// `None` where unknown; cubes touching an unknown sample are skipped. A
/// sample is inside when its value is below `iso`. The mesh:
///
/// - has one vertex per grid edge the surface crosses, linearly interpolated
///   and shared by the (up to four) cubes around the edge, so a field whose
///   iso-surface closes inside the grid (every boundary sample outside) gives
///   a closed, consistently oriented mesh;
/// - is wound so that face normals point from inside to outside, toward
///   higher values (out of a solid whose signed distance is negative inside);
/// - has unit area-weighted vertex normals.
///
/// Each sample is evaluated once, one z layer at a time (two layers of values
/// and edge vertices are kept), so memory grows with `dims[0] * dims[1]` plus
/// the mesh.
///
/// ```
/// use relief_mesh::marching_cubes;
/// // A sphere of radius 0.3 sampled on 32^3 points over [-0.5, 0.5]^3.
/// let h = 1.0 / 31.0;
/// let mesh = marching_cubes([32; 3], [-0.5; 3], h, |i, j, k| {
///     let p = [i, j, k].map(|v| -0.5 + h * v as f64);
///     Some(((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.3) as f32)
/// }, 0.0).unwrap();
/// assert!(mesh.triangle_count() > 1000);
/// for p in &mesh.positions {
///     let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
///     assert!((r - 0.3).abs() < 0.5 * h);
/// }
/// ```
///
/// # Errors
/// [`MeshError::InvalidParams`] if `voxel_size` is not positive and finite,
/// `origin` or `iso` is not finite, or the mesh would have more than
/// `u32::MAX` vertices.
pub fn marching_cubes(
    dims: [usize; 3],
    origin: [f64; 3],
    voxel_size: f64,
    value: impl Fn(usize, usize, usize) -> Option<f32>,
    iso: f32,
) -> Result<TriMesh, MeshError> {
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(MeshError::InvalidParams(format!(
            "voxel size must be positive and finite, got {voxel_size}"
        )));
    }
    if origin.iter().any(|v| !v.is_finite()) || !iso.is_finite() {
        return Err(MeshError::InvalidParams(format!(
            "origin and iso level must be finite, got {origin:?} and {iso}"
        )));
    }
    let [nx, ny, nz] = dims;
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut fallback: Vec<u8> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    if nx < 2 || ny < 2 || nz < 2 {
        return Ok(TriMesh::default());
    }
    let layer = nx * ny;
    let eval = |k: usize| -> Vec<Option<f32>> {
        let mut v = Vec::with_capacity(layer);
        for j in 0..ny {
            for i in 0..nx {
                v.push(value(i, j, k));
            }
        }
        v
    };
    // values[l] and the x/y edge vertices of layer k + l; z edges between.
    let mut values = [eval(0), Vec::new()];
    let mut x_edges = [vec![NO_VERTEX; layer], vec![NO_VERTEX; layer]];
    let mut y_edges = [vec![NO_VERTEX; layer], vec![NO_VERTEX; layer]];
    let mut z_edges = vec![NO_VERTEX; layer];
    let mut too_many = false;
    for k in 0..nz - 1 {
        values[1] = eval(k + 1);
        x_edges[1].fill(NO_VERTEX);
        y_edges[1].fill(NO_VERTEX);
        z_edges.fill(NO_VERTEX);
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let mut v = [0f32; 8];
                let mut known = true;
                for (c, o) in CORNER_OFFSETS.iter().enumerate() {
                    match values[o[2]][i + o[0] + nx * (j + o[1])] {
                        Some(x) if x.is_finite() => v[c] = x,
                        _ => {
                            known = false;
                            break;
                        }
                    }
                }
                if !known {
                    continue;
                }
                let case = cube_case(&v, iso);
                if case == 0 || case == 255 {
                    continue;
                }
                let vertex = |e: usize| -> u32 {
                    let (o, axis) = edge_origin(e);
                    let cell = i + o[0] + nx * (j + o[1]);
                    let slot = match axis {
                        0 => &mut x_edges[o[2]][cell],
                        1 => &mut y_edges[o[2]][cell],
                        _ => &mut z_edges[cell],
                    };
                    if *slot == NO_VERTEX {
                        let [a, b] = EDGE_CORNERS[e];
                        let t = crossing(v[a], v[b], iso);
                        let g = [i + o[0], j + o[1], k + o[2]];
                        let mut p = [0.0; 3];
                        for d in 0..3 {
                            let s = g[d] as f64 + if d == axis { t } else { 0.0 };
                            p[d] = origin[d] + voxel_size * s;
                        }
                        match u32::try_from(positions.len()) {
                            Ok(n) if n < NO_VERTEX => *slot = n,
                            _ => {
                                too_many = true;
                                return 0;
                            }
                        }
                        positions.push(p);
                        fallback.push(pack_axis(axis, v[a] < iso));
                    }
                    *slot
                };
                polygonise(case, vertex, &mut triangles);
            }
        }
        if too_many {
            return Err(MeshError::InvalidParams(
                "the mesh would have more than u32::MAX vertices".into(),
            ));
        }
        values.swap(0, 1);
        x_edges.swap(0, 1);
        y_edges.swap(0, 1);
    }
    let normals = mc_normals(&positions, &triangles, &fallback);
    Ok(TriMesh {
        positions,
        normals,
        triangles,
    })
}

/// A closed sphere mesh of `radius` about the origin: [`marching_cubes`] of
/// its distance field `|p| - radius` on a `samples`³ grid spanning 1.2 radii
/// each way (voxel `2.4 radius / (samples - 1)`). Closed, outward, with
/// unit vertex normals; vertices lie within half a voxel of the sphere.
///
/// # Errors
/// [`MeshError::InvalidParams`] if `radius` is not positive and finite or
/// `samples < 2`.
pub fn sphere_by_marching_cubes(radius: f64, samples: usize) -> Result<TriMesh, MeshError> {
    if !(radius.is_finite() && radius > 0.0) || samples < 2 {
        return Err(MeshError::InvalidParams(format!(
            "sphere of radius {radius} on {samples} samples per axis"
        )));
    }
    let h = 2.4 * radius / (samples - 1) as f64;
    let o = -1.2 * radius;
    marching_cubes(
        [samples; 3],
        [o; 3],
        h,
        |i, j, k| {
            let p = [i, j, k].map(|v| o + h * v as f64);
            Some(((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - radius) as f32)
        },
        0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifold_report;
    use relief_geom::{cross3, dot3, norm3, SplitMix64};

    /// Signed volume enclosed by a closed mesh (positive for outward faces).
    fn signed_volume(m: &TriMesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                dot3(a, cross3(b, c)) / 6.0
            })
            .sum()
    }

    /// A cube grid of `n` samples per axis over `[-half, half]^3`, sampling `f`.
    fn grid(n: usize, half: f64, f: impl Fn([f64; 3]) -> f64) -> TriMesh {
        let h = 2.0 * half / (n - 1) as f64;
        marching_cubes(
            [n; 3],
            [-half; 3],
            h,
            |i, j, k| Some(f([i, j, k].map(|v| -half + h * v as f64)) as f32),
            0.0,
        )
        .unwrap()
    }

    fn assert_closed_oriented(m: &TriMesh, euler: i64) {
        let r = manifold_report(m);
        assert!(r.is_closed() && r.is_manifold() && r.is_oriented(), "{r:?}");
        assert_eq!(r.euler_characteristic(), euler, "{r:?}");
    }

    #[test]
    fn marching_cubes_sphere_is_closed_and_on_its_radius() {
        let (r, n) = (150.0, 48);
        let m = sphere_by_marching_cubes(r, n).unwrap();
        assert_closed_oriented(&m, 2);
        let h = 2.4 * r / (n - 1) as f64;
        let worst = m
            .positions
            .iter()
            .map(|&p| (norm3(p) - r).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.5 * h, "{worst} vs voxel {h}");
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!((signed_volume(&m) / exact - 1.0).abs() < 0.02);
        assert!(sphere_by_marching_cubes(1.0, 1).is_err());
        assert!(sphere_by_marching_cubes(0.0, 8).is_err());
        assert!(sphere_by_marching_cubes(f64::NAN, 8).is_err());
    }

    #[test]
    fn sphere_is_closed_outward_and_accurate() {
        let r = 0.3;
        let n = 64;
        let h = 1.0 / (n - 1) as f64;
        let m = grid(n, 0.5, |p| norm3(p) - r);
        assert_closed_oriented(&m, 2);
        assert_eq!(m.normals.len(), m.vertex_count());
        let v = signed_volume(&m);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!((v / exact - 1.0).abs() < 0.01, "volume {v} vs {exact}");
        let max_err = m
            .positions
            .iter()
            .map(|p| (norm3(*p) - r).abs())
            .fold(0.0, f64::max);
        // Linear interpolation of |p| - r across a chord: error ~ h^2 / (8 r).
        assert!(
            max_err < 0.5 * h && max_err < h * h / r,
            "max error {max_err}"
        );
        // Vertex normals point outward, along the radius.
        for (p, nrm) in m.positions.iter().zip(&m.normals) {
            assert!(dot3(*p, *nrm) / norm3(*p) > 0.99);
        }
    }

    #[test]
    fn plane_vertices_lie_on_the_plane() {
        // The tilted plane n.p = 0.01 (unit n). f32 rounding of the samples
        // costs at most 2^-24 |value| ~ 1e-10 in position here.
        let n = relief_geom::normalize3([0.3, -0.5, 0.8]);
        let m = grid(40, 0.1, |p| dot3(n, p) - 0.01);
        assert!(m.triangle_count() > 1000);
        for p in &m.positions {
            assert!((dot3(n, *p) - 0.01).abs() < 1e-9);
        }
        // Faces point up the gradient (along n).
        for t in 0..m.triangle_count() {
            assert!(dot3(m.face_normal(t), n) > 0.0);
        }
        let r = manifold_report(&m);
        assert!(r.is_manifold() && r.is_oriented() && r.boundary_edges > 0);
    }

    #[test]
    fn torus_has_genus_one() {
        // Major radius 0.3, minor 0.1, around z.
        let m = grid(64, 0.5, |p| {
            let q = (p[0] * p[0] + p[1] * p[1]).sqrt() - 0.3;
            (q * q + p[2] * p[2]).sqrt() - 0.1
        });
        assert_closed_oriented(&m, 0);
        let exact = 2.0 * std::f64::consts::PI.powi(2) * 0.3 * 0.1 * 0.1;
        assert!((signed_volume(&m) / exact - 1.0).abs() < 0.02);
    }

    #[test]
    fn two_blobs_are_two_spheres() {
        // Two balls of radius 0.2 almost touching: their union's SDF.
        let m = grid(64, 0.5, |p| {
            let a = norm3([p[0] - 0.21, p[1], p[2]]) - 0.2;
            let b = norm3([p[0] + 0.21, p[1], p[2]]) - 0.2;
            a.min(b)
        });
        assert_closed_oriented(&m, 4);
        assert_eq!(crate::connected_components(&m).1, 2);
    }

    /// Random values everywhere, boundary samples outside: the zero set is
    /// closed inside the grid, full of ambiguous faces, and the mesh must be
    /// closed and consistently oriented, enclosing positive volume.
    #[test]
    fn random_field_is_watertight() {
        let mut rng = SplitMix64::new(SplitMix64::GAMMA);
        let mut next = move || rng.next_f64();
        let fields = (0..24).map(|i| (8 + i % 4 * 4, 0.2 + 0.025 * i as f64));
        for (n, bias) in fields.chain([(24usize, 0.5)]) {
            let values: Vec<f32> = (0..n * n * n).map(|_| (next() - bias) as f32).collect();
            let m = marching_cubes(
                [n; 3],
                [0.0; 3],
                1.0,
                |i, j, k| {
                    let edge = [i, j, k].iter().any(|&v| v == 0 || v == n - 1);
                    Some(if edge {
                        1.0
                    } else {
                        values[i + n * (j + n * k)]
                    })
                },
                0.0,
            )
            .unwrap();
            let r = manifold_report(&m);
            assert!(m.triangle_count() > 50);
            assert!(r.is_closed() && r.is_manifold() && r.is_oriented(), "{r:?}");
            assert!(signed_volume(&m) > 0.0);
        }
    }

    #[test]
    fn unknown_samples_skip_their_cubes() {
        let all = grid(16, 0.5, |p| norm3(p) - 0.3);
        let h = 1.0 / 15.0;
        let holed = marching_cubes(
            [16; 3],
            [-0.5; 3],
            h,
            |i, j, k| {
                let p = [i, j, k].map(|v| -0.5 + h * v as f64);
                (p[2] < 0.2).then(|| (norm3(p) - 0.3) as f32)
            },
            0.0,
        )
        .unwrap();
        assert!(holed.triangle_count() < all.triangle_count());
        assert!(holed.positions.iter().all(|p| p[2] < 0.2));
        let r = manifold_report(&holed);
        assert!(r.boundary_edges > 0 && r.is_manifold() && r.is_oriented());
    }

    #[test]
    fn rejects_bad_parameters() {
        let f = |_: usize, _: usize, _: usize| Some(1.0f32);
        assert!(marching_cubes([2; 3], [0.0; 3], 0.0, f, 0.0).is_err());
        assert!(marching_cubes([2; 3], [0.0; 3], f64::NAN, f, 0.0).is_err());
        assert!(marching_cubes([2; 3], [f64::NAN; 3], 1.0, f, 0.0).is_err());
        assert!(marching_cubes([2; 3], [0.0; 3], 1.0, f, f32::NAN).is_err());
        let empty = marching_cubes([1, 5, 5], [0.0; 3], 1.0, f, 0.0).unwrap();
        assert_eq!(empty.triangle_count(), 0);
    }
}
