//! An indexed triangle mesh, and area-weighted vertex normals.

use crate::{cross3, norm3, sub3};

/// An indexed triangle mesh with optional per-vertex normals, counter-clockwise
/// winding seen from the side the normals face.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Unit vertex normals, one per vertex, or empty.
    pub normals: Vec<[f64; 3]>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The (unnormalised) face normal `(b - a) x (c - a)` of triangle `t`.
    pub fn face_normal(&self, t: usize) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        crate::cross3(crate::sub3(b, a), crate::sub3(c, a))
    }

    /// The mesh with every position mapped through the 4 x 4 matrix `m`
    /// ([`mat4_apply_point`](crate::mat4_apply_point): homogeneous, divided
    /// by `w`), triangles kept and normals dropped (a general `m` does not
    /// carry them; use [`Rigid3::transform_mesh`](crate::Rigid3::transform_mesh)
    /// for a rigid motion).
    pub fn mapped(&self, m: &crate::Mat4) -> TriMesh {
        TriMesh {
            positions: self
                .positions
                .iter()
                .map(|&p| crate::mat4_apply_point(m, p))
                .collect(),
            normals: Vec::new(),
            triangles: self.triangles.clone(),
        }
    }
}

/// Unit vertex normals: the normalised sum of the face normals
/// `(b - a) x (c - a)` of the triangles around each vertex, whose lengths are
/// twice the triangle areas (area weighting). A vertex without a triangle, or
/// whose sum vanishes, gets `fallback(vertex)`.
pub fn area_weighted_normals(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    mut fallback: impl FnMut(usize) -> [f64; 3],
) -> Vec<[f64; 3]> {
    let mut sum = vec![[0.0; 3]; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = cross3(sub3(b, a), sub3(c, a));
        for &i in t {
            let s = &mut sum[i as usize];
            s[0] += n[0];
            s[1] += n[1];
            s[2] += n[2];
        }
    }
    sum.iter()
        .enumerate()
        .map(|(i, s)| {
            let n = norm3(*s);
            if n > 0.0 && n.is_finite() {
                [s[0] / n, s[1] / n, s[2] / n]
            } else {
                fallback(i)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapped_by_a_scale_and_shift() {
        let mesh = TriMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [-1.0, 0.5, 2.0]],
            normals: vec![[0.0, 0.0, 1.0]; 3],
            triangles: vec![[0, 1, 2]],
        };
        // x -> 2x + 10, y -> 2y, z -> 2z - 1 (DTU's mm-from-unit kind).
        let m = [
            [2.0, 0.0, 0.0, 10.0],
            [0.0, 2.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, -1.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let out = mesh.mapped(&m);
        assert_eq!(
            out.positions,
            vec![[10.0, 0.0, -1.0], [12.0, 4.0, 5.0], [8.0, 1.0, 3.0]]
        );
        assert!(out.normals.is_empty());
        assert_eq!(out.triangles, mesh.triangles);
    }

    #[test]
    fn area_weights() {
        // Two triangles sharing vertex 0: a unit one in the xy plane (normal
        // +z, area 1/2) and a large one in the xz plane (normal +y, area 2).
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 2.0],
            [2.0, 0.0, 0.0],
            [9.0, 9.0, 9.0],
        ];
        let n = area_weighted_normals(&p, &[[0, 1, 2], [0, 3, 4]], |_| [7.0, 0.0, 0.0]);
        // Sum (0, 0, 1) + (0, 4, 0).
        let m = 17f64.sqrt();
        assert!((n[0][1] - 4.0 / m).abs() < 1e-15 && (n[0][2] - 1.0 / m).abs() < 1e-15);
        assert_eq!(n[1], [0.0, 0.0, 1.0]);
        assert_eq!(n[5], [7.0, 0.0, 0.0]);
    }
}
