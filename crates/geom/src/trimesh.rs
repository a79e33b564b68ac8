//! An indexed triangle mesh.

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
}
