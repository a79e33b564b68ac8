//! Writing binary glTF 2.0 (`.glb`): one mesh, one primitive, float
//! positions and normals, `u32` indices; the JSON chunk built from
//! `gltf-json`'s typed structs, the container by `gltf::binary::Glb`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use relief_geom::TriMesh;

use crate::atomic::write_atomic;
use crate::mesh_files::check_mesh;
use crate::IoError;

/// relief's camera frame (x right, y down, z forward) to glTF's (x right, y
/// up, z toward the viewer): a half turn about x, so windings keep their
/// orientation.
fn to_gltf(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, -v[1] as f32, -v[2] as f32]
}

/// A buffer view of `len` bytes at `offset` of buffer 0.
fn view(offset: usize, len: usize, target: json::buffer::Target) -> json::buffer::View {
    json::buffer::View {
        buffer: json::Index::new(0),
        byte_length: USize64::from(len),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        extensions: None,
        extras: Default::default(),
        target: Some(Valid(target)),
    }
}

/// An accessor of `count` elements over a whole buffer view.
fn accessor(
    view: json::Index<json::buffer::View>,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    bounds: Option<([f32; 3], [f32; 3])>,
) -> json::Accessor {
    // `+ 0.0` turns -0 into 0.
    let value = |v: [f32; 3]| json::Value::from(v.map(|c| c + 0.0).to_vec());
    json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: Default::default(),
        type_: Valid(type_),
        min: bounds.map(|b| value(b.0)),
        max: bounds.map(|b| value(b.1)),
        normalized: false,
        sparse: None,
    }
}

/// Writes a mesh as binary glTF 2.0 (atomic), for viewers and engines
/// (Blender, three.js, `trimesh`). glTF is y-up with the viewer on +z, so
/// positions and normals are turned from relief's camera frame by a half turn
/// about x (`(x, y, z) -> (x, -y, -z)`): a mesh seen by the camera faces the
/// viewer of the glTF file. Normals are written when the mesh has them.
pub fn write_glb(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    let with_normals = check_mesh(path, mesh)?;
    let nv = mesh.positions.len();
    let nt = mesh.triangles.len();
    if nv == 0 || nt == 0 {
        return Err(IoError::bad_input(
            path,
            "glTF mesh needs vertices and triangles",
        ));
    }
    let mut bin: Vec<u8> = Vec::with_capacity(nv * 24 + nt * 12);
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for &p in &mesh.positions {
        let q = to_gltf(p);
        for a in 0..3 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
            bin.extend_from_slice(&q[a].to_le_bytes());
        }
    }
    if !(lo.iter().chain(&hi).all(|v| v.is_finite())) {
        return Err(IoError::bad_input(
            path,
            "glTF mesh has non-finite vertex positions",
        ));
    }
    let positions_len = bin.len();
    if with_normals {
        for &n in &mesh.normals {
            for c in to_gltf(n) {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let normals_len = bin.len() - positions_len;
    for t in &mesh.triangles {
        for &i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let indices_len = bin.len() - positions_len - normals_len;
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some("relief".into()),
            ..Default::default()
        },
        ..Default::default()
    };
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        extensions: None,
        extras: Default::default(),
        uri: None,
    });
    let mut attributes = BTreeMap::new();
    let positions_view = root.push(view(0, positions_len, Target::ArrayBuffer));
    let positions = root.push(accessor(
        positions_view,
        nv,
        ComponentType::F32,
        Type::Vec3,
        Some((lo, hi)),
    ));
    attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
    if with_normals {
        let normals_view = root.push(view(positions_len, normals_len, Target::ArrayBuffer));
        let normals = root.push(accessor(
            normals_view,
            nv,
            ComponentType::F32,
            Type::Vec3,
            None,
        ));
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
    }
    let indices_view = root.push(view(
        positions_len + normals_len,
        indices_len,
        Target::ElementArrayBuffer,
    ));
    let indices = root.push(accessor(
        indices_view,
        3 * nt,
        ComponentType::U32,
        Type::Scalar,
        None,
    ));
    let primitive = json::mesh::Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: Some(indices),
        material: None,
        mode: Valid(json::mesh::Mode::Triangles),
        targets: None,
    };
    let mesh_index = root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        primitives: vec![primitive],
        weights: None,
    });
    let node = root.push(json::Node {
        mesh: Some(mesh_index),
        ..Default::default()
    });
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        nodes: vec![node],
    });
    root.scene = Some(scene);
    let json = json::serialize::to_vec(&root).map_err(|e| IoError::Write {
        path: path.to_path_buf(),
        error: std::io::Error::other(e),
    })?;
    let total = 12 + 8 + json.len().next_multiple_of(4) + 8 + bin.len().next_multiple_of(4);
    if u32::try_from(total).is_err() {
        return Err(IoError::bad_input(
            path,
            "mesh too large for a glTF file (4 GiB)",
        ));
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // Recomputed by `to_writer`.
            length: 0,
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    write_atomic(path, |w| {
        glb.to_writer(w).map_err(|e| match e {
            gltf::Error::Io(e) => e,
            other => std::io::Error::other(other.to_string()),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn glb_layout_and_values() {
        let dir = temp_dir("glb");
        let path = dir.join("m.glb");
        let mesh = TriMesh {
            positions: vec![[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.5]],
            normals: vec![[0.0, 0.0, -1.0]; 3],
            triangles: vec![[0, 2, 1]],
        };
        write_glb(&path, &mesh).unwrap();
        let b = std::fs::read(&path).unwrap();
        let u = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        assert_eq!(&b[0..4], b"glTF");
        assert_eq!((u(4), u(8) as usize), (2, b.len()));
        let json_len = u(12) as usize;
        assert_eq!(&b[16..20], b"JSON");
        assert_eq!(json_len % 4, 0);
        let json = std::str::from_utf8(&b[20..20 + json_len]).unwrap();
        assert!(json.contains(r#""POSITION":0,"NORMAL":1"#), "{json}");
        // The bounds as numbers (serde writes `-1.0` where the hand-built
        // JSON wrote `-1`), -0 written as 0.
        let root: json::Root = json::deserialize::from_str(json.trim_end()).unwrap();
        let bound = |v: &[f32]| Some(json::Value::from(v.to_vec()));
        assert_eq!(root.accessors[0].min, bound(&[0.0, -1.0, -2.5]), "{json}");
        assert_eq!(root.accessors[0].max, bound(&[1.0, 0.0, -2.0]), "{json}");
        assert!(!json.contains("-0.0"), "{json}");
        assert_eq!(root.accessors[2].count.0, 3);
        let bin = 20 + json_len;
        assert_eq!(&b[bin + 4..bin + 8], b"BIN\0");
        let f = |o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let data = bin + 8;
        // Vertex 2 at (0, 1, 2.5) becomes (0, -1, -2.5); its normal (0, 0, -1) becomes (0, 0, 1).
        assert_eq!(
            [f(data + 24), f(data + 28), f(data + 32)],
            [0.0, -1.0, -2.5]
        );
        assert_eq!(f(data + 36 + 8), 1.0);
        // Indices as written.
        assert_eq!([u(data + 72), u(data + 76), u(data + 80)], [0, 2, 1]);
        // Bad meshes are refused and nothing is written.
        let bad = dir.join("bad.glb");
        assert!(write_glb(&bad, &TriMesh::default()).is_err());
        assert!(!bad.exists());
    }
}
