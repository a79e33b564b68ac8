//! Connected components of a triangle mesh and a check of its topology.

use relief_geom::{cross3, sub3, TriMesh, UnionFind};

/// Labels the connected components of `mesh`: two triangles are connected when
/// they share a vertex (index), directly or through other triangles.
///
/// Returns one label per triangle, numbered `0..count` in the order of each
/// component's first triangle, and `count`.
///
/// # Panics
/// If a triangle refers to a vertex index past `mesh.positions`.
pub fn connected_components(mesh: &TriMesh) -> (Vec<u32>, usize) {
    let mut sets = UnionFind::new(mesh.positions.len());
    for &[a, b, c] in &mesh.triangles {
        sets.union(a, b);
        sets.union(a, c);
    }
    let mut label_of_root = vec![u32::MAX; mesh.positions.len()];
    let mut count = 0u32;
    let labels = mesh
        .triangles
        .iter()
        .map(|t| {
            let root = sets.find(t[0]) as usize;
            if label_of_root[root] == u32::MAX {
                label_of_root[root] = count;
                count += 1;
            }
            label_of_root[root]
        })
        .collect();
    (labels, count as usize)
}

/// The component of `mesh` with the most triangles (the first one, in the
/// numbering of [`connected_components`], on a tie), with unused vertices
/// dropped and the rest renumbered in their original order; normals stay
/// aligned with positions. An empty mesh gives an empty mesh.
///
/// # Panics
/// As [`connected_components`].
pub fn largest_component(mesh: &TriMesh) -> TriMesh {
    largest_component_with_map(mesh).0
}

/// [`largest_component`], and for each kept vertex its index in `mesh`: use it
/// to carry per-vertex data along (`colours[old[i] as usize]`).
///
/// # Panics
/// As [`connected_components`].
pub fn largest_component_with_map(mesh: &TriMesh) -> (TriMesh, Vec<u32>) {
    let (labels, count) = connected_components(mesh);
    if count == 0 {
        return (TriMesh::default(), Vec::new());
    }
    let mut sizes = vec![0usize; count];
    for &l in &labels {
        sizes[l as usize] += 1;
    }
    let mut best = 0;
    for (l, &s) in sizes.iter().enumerate() {
        if s > sizes[best] {
            best = l;
        }
    }
    let keep: Vec<&[u32; 3]> = mesh
        .triangles
        .iter()
        .zip(&labels)
        .filter(|(_, &l)| l as usize == best)
        .map(|(t, _)| t)
        .collect();
    let mut used = vec![false; mesh.positions.len()];
    for t in &keep {
        for &v in *t {
            used[v as usize] = true;
        }
    }
    let mut new_index = vec![u32::MAX; mesh.positions.len()];
    let mut old: Vec<u32> = Vec::new();
    for (i, _) in used.iter().enumerate().filter(|(_, &u)| u) {
        new_index[i] = old.len() as u32;
        old.push(i as u32);
    }
    let has_normals = mesh.normals.len() == mesh.positions.len();
    let out = TriMesh {
        positions: old.iter().map(|&i| mesh.positions[i as usize]).collect(),
        normals: if has_normals {
            old.iter().map(|&i| mesh.normals[i as usize]).collect()
        } else {
            Vec::new()
        },
        triangles: keep
            .iter()
            .map(|t| t.map(|v| new_index[v as usize]))
            .collect(),
    };
    (out, old)
}

/// Edge and triangle counts that tell whether a mesh is a closed, oriented
/// 2-manifold (see [`manifold_report`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ManifoldReport {
    /// Vertices used by at least one triangle.
    pub vertices: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Triangles.
    pub triangles: usize,
    /// Edges of exactly one triangle (a hole's rim or the mesh's border).
    pub boundary_edges: usize,
    /// Edges of more than two triangles (fins, T-junctions of sheets).
    pub non_manifold_edges: usize,
    /// Edges of exactly two triangles that run the same way in both, so the
    /// two faces disagree on which side is out.
    pub inconsistently_oriented_edges: usize,
    /// Triangles with a repeated vertex index or zero area.
    pub degenerate_triangles: usize,
}

impl ManifoldReport {
    /// No boundary edges: every edge borders at least two triangles.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0
    }

    /// No edge borders more than two triangles.
    pub fn is_manifold(&self) -> bool {
        self.non_manifold_edges == 0
    }

    /// Every edge shared by two triangles runs opposite ways in them.
    pub fn is_oriented(&self) -> bool {
        self.inconsistently_oriented_edges == 0
    }

    /// `V - E + F` over the used vertices: 2 for a closed sphere-like
    /// surface, 0 for a torus, `2 c` for `c` disjoint spheres.
    pub fn euler_characteristic(&self) -> i64 {
        self.vertices as i64 - self.edges as i64 + self.triangles as i64
    }
}

impl std::fmt::Display for ManifoldReport {
    /// `"V vertices, F triangles: B boundary edges, N non-manifold edges, I
    /// inconsistently oriented edges, D degenerate triangles"`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} vertices, {} triangles: {} boundary edges, {} non-manifold edges, \
             {} inconsistently oriented edges, {} degenerate triangles",
            self.vertices,
            self.triangles,
            self.boundary_edges,
            self.non_manifold_edges,
            self.inconsistently_oriented_edges,
            self.degenerate_triangles
        )
    }
}

/// Counts a mesh's boundary, non-manifold, inconsistently oriented edges and
/// degenerate triangles (edges by vertex index, not position).
///
/// A triangle with a repeated index contributes only its proper edges.
///
/// ```
/// use relief_geom::TriMesh;
/// use relief_mesh::manifold_report;
/// // A tetrahedron, faces wound outward.
/// let tet = TriMesh {
///     positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
///     normals: vec![],
///     triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
/// };
/// let r = manifold_report(&tet);
/// assert!(r.is_closed() && r.is_manifold() && r.is_oriented());
/// assert_eq!(r.euler_characteristic(), 2);
/// ```
///
/// # Panics
/// If a triangle refers to a vertex index past `mesh.positions`.
pub fn manifold_report(mesh: &TriMesh) -> ManifoldReport {
    let mut report = ManifoldReport {
        triangles: mesh.triangles.len(),
        ..Default::default()
    };
    // (low, high, forward): forward when the triangle runs low -> high.
    let mut half_edges: Vec<(u32, u32, bool)> = Vec::with_capacity(3 * mesh.triangles.len());
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = cross3(sub3(b, a), sub3(c, a));
        let repeated = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
        if repeated || n == [0.0; 3] {
            report.degenerate_triangles += 1;
        }
        for i in 0..3 {
            let (p, q) = (t[i], t[(i + 1) % 3]);
            used[p as usize] = true;
            if p != q {
                half_edges.push((p.min(q), p.max(q), p < q));
            }
        }
    }
    report.vertices = used.iter().filter(|&&u| u).count();
    half_edges.sort_unstable();
    let mut i = 0;
    while i < half_edges.len() {
        let key = (half_edges[i].0, half_edges[i].1);
        let mut j = i;
        while j < half_edges.len() && (half_edges[j].0, half_edges[j].1) == key {
            j += 1;
        }
        report.edges += 1;
        match j - i {
            1 => report.boundary_edges += 1,
            2 => {
                if half_edges[i].2 == half_edges[i + 1].2 {
                    report.inconsistently_oriented_edges += 1;
                }
            }
            _ => report.non_manifold_edges += 1,
        }
        i = j;
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tetrahedron wound outward, scaled by `s` and moved by `o`, its
    /// vertex indices starting at `first`.
    fn tetrahedron(s: f64, o: [f64; 3], first: u32) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ]
        .map(|q: [f64; 3]| [o[0] + s * q[0], o[1] + s * q[1], o[2] + s * q[2]]);
        let t =
            [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]].map(|t: [u32; 3]| t.map(|v| v + first));
        (p.to_vec(), t.to_vec())
    }

    fn two_tetrahedra_and_a_triangle() -> TriMesh {
        // A lone triangle (vertices 0-2), a tetrahedron (3-6), an unused
        // vertex (7), and two tetrahedra glued at vertex 8 (8-11 and 8,
        // 12-14): 1, 4 and 8 triangles.
        let mut positions = vec![[9.0, 9.0, 9.0], [10.0, 9.0, 9.0], [9.0, 10.0, 9.0]];
        let mut triangles = vec![[0, 1, 2]];
        let (p, t) = tetrahedron(0.5, [5.0, 0.0, 0.0], 3);
        positions.extend(p);
        triangles.extend(t);
        positions.push([100.0, 100.0, 100.0]);
        let (p, t) = tetrahedron(1.0, [0.0, 0.0, 0.0], 8);
        positions.extend(p);
        triangles.extend(t);
        // A second tetrahedron whose first vertex is vertex 8.
        let (p, t) = tetrahedron(1.0, [-1.0, -1.0, -1.0], 11);
        positions.extend(p.into_iter().skip(1));
        triangles.extend(
            t.into_iter()
                .map(|t| t.map(|v| if v == 11 { 8 } else { v })),
        );
        let normals = (0..positions.len()).map(|i| [i as f64, 0.0, 0.0]).collect();
        TriMesh {
            positions,
            normals,
            triangles,
        }
    }

    #[test]
    fn labels_components_through_shared_vertices() {
        let m = two_tetrahedra_and_a_triangle();
        let (labels, n) = connected_components(&m);
        assert_eq!(n, 3);
        assert_eq!(labels[0], 0);
        assert!(labels[1..5].iter().all(|&l| l == 1));
        assert!(labels[5..].iter().all(|&l| l == 2));
        assert_eq!(connected_components(&TriMesh::default()), (vec![], 0));
    }

    #[test]
    fn keeps_the_largest_component() {
        let m = two_tetrahedra_and_a_triangle();
        let (big, old) = largest_component_with_map(&m);
        assert_eq!(big.triangle_count(), 8);
        assert_eq!(big.vertex_count(), 7);
        assert_eq!(old, vec![8, 9, 10, 11, 12, 13, 14]);
        // Normals follow their vertices; triangles keep their shape.
        for (i, &o) in old.iter().enumerate() {
            assert_eq!(big.positions[i], m.positions[o as usize]);
            assert_eq!(big.normals[i], m.normals[o as usize]);
        }
        for (t, orig) in big.triangles.iter().zip(&m.triangles[5..]) {
            assert_eq!(t.map(|v| old[v as usize]), *orig);
        }
        let r = manifold_report(&big);
        assert!(r.is_closed() && r.is_manifold() && r.is_oriented());
        // Two disjoint tetrahedra of 4 triangles each: a tie keeps the first
        // (size is counted in triangles, not area).
        let mut two = TriMesh::default();
        for (k, s) in [(0u32, 1.0), (4, 2.0)] {
            let (p, t) = tetrahedron(s, [3.0 * k as f64, 0.0, 0.0], k);
            two.positions.extend(p);
            two.triangles.extend(t);
        }
        let kept = largest_component(&two);
        assert_eq!((kept.vertex_count(), kept.triangle_count()), (4, 4));
        assert_eq!(kept.positions[1], [1.0, 0.0, 0.0]);
        assert!(kept.normals.is_empty());
        assert_eq!(largest_component(&TriMesh::default()), TriMesh::default());
    }

    #[test]
    fn reports_a_closed_oriented_tetrahedron() {
        let (positions, triangles) = tetrahedron(1.0, [0.0; 3], 0);
        let m = TriMesh {
            positions,
            normals: vec![],
            triangles,
        };
        let r = manifold_report(&m);
        assert_eq!(
            r,
            ManifoldReport {
                vertices: 4,
                edges: 6,
                triangles: 4,
                ..Default::default()
            }
        );
        assert_eq!(r.euler_characteristic(), 2);
        assert_eq!(
            r.to_string(),
            "4 vertices, 4 triangles: 0 boundary edges, 0 non-manifold edges, \
             0 inconsistently oriented edges, 0 degenerate triangles"
        );
        // Open it: three boundary edges.
        let mut open = m.clone();
        open.triangles.pop();
        let r = manifold_report(&open);
        assert_eq!((r.boundary_edges, r.is_closed()), (3, false));
    }

    #[test]
    fn detects_a_fin_a_flip_and_degenerates() {
        let (positions, triangles) = tetrahedron(1.0, [0.0; 3], 0);
        let mut m = TriMesh {
            positions,
            normals: vec![],
            triangles,
        };
        // A fin: a fifth vertex and a triangle on edge (0, 1).
        m.positions.push([0.5, -1.0, 0.0]);
        m.triangles.push([0, 1, 4]);
        let r = manifold_report(&m);
        assert_eq!(r.non_manifold_edges, 1);
        assert_eq!(r.boundary_edges, 2);
        assert!(!r.is_manifold());
        // A flipped face: its three edges run the same way as a neighbour's.
        let (positions, mut triangles) = tetrahedron(1.0, [0.0; 3], 0);
        triangles[2] = [1, 3, 2];
        let m = TriMesh {
            positions,
            normals: vec![],
            triangles,
        };
        let r = manifold_report(&m);
        assert_eq!(r.inconsistently_oriented_edges, 3);
        assert!(r.is_closed() && r.is_manifold() && !r.is_oriented());
        // Degenerate: a repeated index and a zero-area sliver.
        let m = TriMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            normals: vec![],
            triangles: vec![[0, 1, 1], [0, 1, 2]],
        };
        assert_eq!(manifold_report(&m).degenerate_triangles, 2);
    }
}
