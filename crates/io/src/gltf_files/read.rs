//! Reading glTF 2.0 meshes (`.glb`, `.gltf`) through the `gltf` crate: the
//! buffers (GLB chunk, external file or base64 `data:` URI), the scene's
//! node tree with its transforms, and each triangle primitive's positions,
//! normals and indices.

use std::path::Path;

use relief_geom::TriMesh;

use super::gltf_error;
use crate::error::{no_panic, read_bytes};
use crate::IoError;

/// A column-major 4 x 4 matrix, as glTF stores node transforms.
type Mat = [[f64; 4]; 4];

const IDENTITY: Mat = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `a * b` of column-major matrices.
fn mul(a: &Mat, b: &Mat) -> Mat {
    let mut out = [[0.0; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            out[c][r] = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    out
}

fn apply_point(m: &Mat, p: [f32; 3]) -> [f64; 3] {
    let p = p.map(f64::from);
    std::array::from_fn(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
}

/// The cofactor matrix of `m`'s upper 3 x 3 (rows), which maps normals as
/// the inverse transpose does, up to the positive factor `|det|` and the
/// determinant's sign; and the determinant.
fn normal_matrix(m: &Mat) -> ([[f64; 3]; 3], f64) {
    // a[r][c] = m[c][r]: the linear part in row-major order.
    let a: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| m[c][r]));
    let cof = |r: usize, c: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        a[r1][c1] * a[r2][c2] - a[r1][c2] * a[r2][c1]
    };
    let cofactors: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| cof(r, c)));
    let det = (0..3).map(|c| a[0][c] * cofactors[0][c]).sum::<f64>();
    (cofactors, det)
}

/// Decodes standard base64 (RFC 4648, padding optional).
fn decode_base64(text: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let bytes = text.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= value(c)? << (18 - 6 * i);
        }
        let n = chunk.len() - 1;
        out.extend_from_slice(&acc.to_be_bytes()[1..1 + n]);
    }
    Some(out)
}

/// `%XX` escapes of a relative URI decoded (glTF's URIs are RFC 3986).
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The data of every buffer, each at least its declared length.
fn load_buffers(
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    path: &Path,
) -> Result<Vec<Vec<u8>>, IoError> {
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let i = buffer.index();
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                gltf_error(
                    path,
                    format!("glTF buffer {i} is the GLB chunk, which is missing"),
                )
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let (_, payload) = uri.split_once(";base64,").ok_or_else(|| {
                    gltf_error(
                        path,
                        format!("glTF buffer {i} is a data URI without base64"),
                    )
                })?;
                decode_base64(payload).ok_or_else(|| {
                    gltf_error(path, format!("glTF buffer {i} holds invalid base64"))
                })?
            }
            gltf::buffer::Source::Uri(uri) => {
                let relative = percent_decode(uri)
                    .filter(|u| !u.contains("://"))
                    .ok_or_else(|| {
                        gltf_error(
                            path,
                            format!("glTF buffer {i} has URI {uri:?}, not a relative file"),
                        )
                    })?;
                let file = path.parent().unwrap_or(Path::new(".")).join(relative);
                read_bytes(&file)?
            }
        };
        if data.len() < buffer.length() {
            return Err(gltf_error(
                path,
                format!(
                    "glTF buffer {i} is truncated ({} bytes of {})",
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// Reads a glTF 2.0 mesh from binary `.glb` or JSON `.gltf` (buffers in the
/// GLB chunk, in files beside it, or in base64 `data:` URIs): every
/// triangle primitive (modes triangles, strip and fan) of the default scene
/// (else the first scene; else every mesh, untransformed), placed by its
/// nodes' transforms and merged into one mesh. Points and lines are skipped.
///
/// Coordinates are kept in the file's frame (glTF: y up, the viewer on +z),
/// as [`crate::read_obj`] keeps an OBJ's; [`crate::write_glb`] turned relief's
/// camera frame into it by `(x, y, z) -> (x, -y, -z)`, its own inverse.
/// Normals are kept (turned by the nodes' inverse transposes and normalised)
/// when every primitive has them; a mirroring transform flips windings back.
///
/// Errors: a file `gltf` rejects (corrupt, invalid indices), a missing or
/// short buffer, an index past its primitive's vertices, no triangles.
pub fn read_gltf(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_bytes(path)?;
    no_panic(
        || {
            let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(&bytes)
                .map_err(|e| gltf_error(path, format!("glTF file is invalid or corrupt ({e})")))?;
            let buffers = load_buffers(&document, blob, path)?;
            let mut placed: Vec<(gltf::Mesh<'_>, Mat)> = Vec::new();
            let scene = document
                .default_scene()
                .or_else(|| document.scenes().next());
            match scene {
                Some(scene) => {
                    let node_count = document.nodes().len();
                    // (node, parent transform, depth): a depth past the node
                    // count means the hierarchy has a cycle.
                    let mut stack: Vec<(gltf::Node<'_>, Mat, usize)> =
                        scene.nodes().map(|n| (n, IDENTITY, 0)).collect();
                    while let Some((node, parent, depth)) = stack.pop() {
                        if depth > node_count {
                            return Err(gltf_error(path, "glTF node hierarchy has a cycle"));
                        }
                        let local = node.transform().matrix().map(|c| c.map(f64::from));
                        let world = mul(&parent, &local);
                        if let Some(mesh) = node.mesh() {
                            placed.push((mesh, world));
                        }
                        stack.extend(node.children().map(|c| (c, world, depth + 1)));
                    }
                }
                None => placed.extend(document.meshes().map(|m| (m, IDENTITY))),
            }
            merge_primitives(&placed, &buffers, path)
        },
        |msg| {
            gltf_error(
                path,
                format!("glTF file is corrupt (decoder failed: {msg})"),
            )
        },
    )
}

/// The triangles of every placed mesh's primitives, as one mesh.
fn merge_primitives(
    placed: &[(gltf::Mesh<'_>, Mat)],
    buffers: &[Vec<u8>],
    path: &Path,
) -> Result<TriMesh, IoError> {
    use gltf::mesh::Mode;
    let mut mesh = TriMesh::default();
    let mut all_normals = true;
    for (m, world) in placed {
        let (normal_m, det) = normal_matrix(world);
        for primitive in m.primitives() {
            let mode = primitive.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                continue;
            }
            let what = format!("glTF mesh {} primitive {}", m.index(), primitive.index());
            let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| gltf_error(path, format!("{what} has no readable POSITION")))?
                .collect();
            let n = positions.len();
            let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(|r| r.collect());
            let indices: Vec<u32> = match reader.read_indices() {
                Some(r) => r.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(gltf_error(
                    path,
                    format!("{what} has index {bad}, past its {n} vertices"),
                ));
            }
            let base = u32::try_from(mesh.positions.len())
                .ok()
                .filter(|b| b.checked_add(n as u32).is_some())
                .ok_or_else(|| gltf_error(path, "glTF mesh has too many vertices"))?;
            let corners: Vec<[u32; 3]> = match mode {
                Mode::Triangles => indices
                    .chunks_exact(3)
                    .map(|t| [t[0], t[1], t[2]])
                    .collect(),
                Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
                    .map(|k| {
                        let t = [indices[k], indices[k + 1], indices[k + 2]];
                        if k % 2 == 0 {
                            t
                        } else {
                            [t[1], t[0], t[2]]
                        }
                    })
                    .collect(),
                _ => (1..indices.len().saturating_sub(1))
                    .map(|k| [indices[0], indices[k], indices[k + 1]])
                    .collect(),
            };
            mesh.positions
                .extend(positions.iter().map(|&p| apply_point(world, p)));
            match (normals, all_normals) {
                (Some(normals), true) if normals.len() == n => {
                    mesh.normals.extend(normals.iter().map(|v| {
                        let v = v.map(f64::from);
                        let t: [f64; 3] = std::array::from_fn(|r| {
                            (0..3).map(|c| normal_m[r][c] * v[c]).sum::<f64>() * det.signum()
                        });
                        let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                        t.map(|c| c / len)
                    }))
                }
                _ => all_normals = false,
            }
            mesh.triangles.extend(corners.into_iter().map(|t| {
                let t = t.map(|i| base + i);
                if det < 0.0 {
                    [t[0], t[2], t[1]]
                } else {
                    t
                }
            }));
        }
    }
    if !all_normals || mesh.normals.iter().flatten().any(|c| !c.is_finite()) {
        mesh.normals.clear();
    }
    if mesh.triangles.is_empty() {
        return Err(gltf_error(
            path,
            format!(
                "glTF has no triangles ({} vertices in triangle primitives)",
                mesh.positions.len()
            ),
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;
    use gltf::json;

    /// relief's camera frame to glTF's, as `write_glb` turns it.
    fn turned(v: [f64; 3]) -> [f64; 3] {
        [v[0], -v[1], -v[2]]
    }

    fn sample() -> TriMesh {
        TriMesh {
            positions: vec![
                [0.0, 0.0, 2.0],
                [1.0, 0.0, 2.0],
                [0.0, 1.0, 2.5],
                [1.0, 1.0, 3.0],
            ],
            normals: vec![
                [0.0, 0.0, -1.0],
                [0.0, 0.6, -0.8],
                [0.6, 0.0, -0.8],
                [0.0, 0.0, -1.0],
            ],
            triangles: vec![[0, 2, 1], [1, 2, 3]],
        }
    }

    /// The JSON root and binary chunk of a GLB file written by `write_glb`.
    fn split_glb(bytes: &[u8]) -> (json::Root, Vec<u8>) {
        let glb = gltf::binary::Glb::from_slice(bytes).unwrap();
        let root = json::deserialize::from_slice(&glb.json).unwrap();
        (root, glb.bin.unwrap().into_owned())
    }

    fn encode_base64(data: &[u8]) -> String {
        const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for chunk in data.chunks(3) {
            let b = [
                chunk[0],
                *chunk.get(1).unwrap_or(&0),
                *chunk.get(2).unwrap_or(&0),
            ];
            let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
            for i in 0..4 {
                if i <= chunk.len() {
                    out.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(decode_base64("TWFu").unwrap(), b"Man");
        assert_eq!(decode_base64("TWE=").unwrap(), b"Ma");
        assert_eq!(decode_base64("TQ==").unwrap(), b"M");
        assert_eq!(decode_base64("").unwrap(), b"");
        assert!(decode_base64("T").is_none() && decode_base64("TW!u").is_none());
        let all: Vec<u8> = (0..=255).collect();
        assert_eq!(decode_base64(&encode_base64(&all)).unwrap(), all);
        assert_eq!(percent_decode("my%20mesh.bin").unwrap(), "my mesh.bin");
        assert!(percent_decode("bad%2").is_none());
    }

    #[test]
    fn glb_written_by_relief_reads_back_in_the_gltf_frame() {
        let dir = temp_dir("gltf-read");
        let path = dir.join("m.glb");
        let mesh = sample();
        crate::write_glb(&path, &mesh).unwrap();
        let back = read_gltf(&path).unwrap();
        assert_eq!(back.triangles, mesh.triangles);
        // f32 in the file: these values are exact.
        let want: Vec<[f64; 3]> = mesh.positions.iter().map(|&p| turned(p)).collect();
        assert_eq!(back.positions, want);
        for (got, n) in back.normals.iter().zip(&mesh.normals) {
            let want = turned(*n);
            assert!(
                (0..3).all(|k| (got[k] - want[k]).abs() < 1e-7),
                "{got:?} {want:?}"
            );
        }
        assert_eq!(back.normals.len(), 4);
        // Without normals: none come back.
        let bare = TriMesh {
            normals: Vec::new(),
            ..sample()
        };
        crate::write_glb(&path, &bare).unwrap();
        assert!(read_gltf(&path).unwrap().normals.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn gltf_json_with_external_and_data_uri_buffers() {
        let dir = temp_dir("gltf-json");
        let glb = dir.join("m.glb");
        crate::write_glb(&glb, &sample()).unwrap();
        let want = read_gltf(&glb).unwrap();
        let (mut root, bin) = split_glb(&std::fs::read(&glb).unwrap());
        // A buffer file beside the .gltf, its name percent-encoded.
        std::fs::write(dir.join("my mesh.bin"), &bin).unwrap();
        root.buffers[0].uri = Some("my%20mesh.bin".into());
        let path = dir.join("m.gltf");
        std::fs::write(&path, json::serialize::to_vec(&root).unwrap()).unwrap();
        assert_eq!(read_gltf(&path).unwrap(), want);
        // The same buffer as a base64 data URI.
        root.buffers[0].uri = Some(format!(
            "data:application/octet-stream;base64,{}",
            encode_base64(&bin)
        ));
        std::fs::write(&path, json::serialize::to_vec(&root).unwrap()).unwrap();
        assert_eq!(read_gltf(&path).unwrap(), want);
        // A missing buffer file is an error naming it.
        root.buffers[0].uri = Some("gone.bin".into());
        std::fs::write(&path, json::serialize::to_vec(&root).unwrap()).unwrap();
        let e = read_gltf(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("cannot read file") && e.ends_with("gone.bin"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn node_transforms_place_and_mirror_the_mesh() {
        let dir = temp_dir("gltf-nodes");
        let glb = dir.join("m.glb");
        let mesh = sample();
        crate::write_glb(&glb, &mesh).unwrap();
        let plain = read_gltf(&glb).unwrap();
        let (mut root, bin) = split_glb(&std::fs::read(&glb).unwrap());
        // Node 0 (the mesh) becomes the child of a parent translated by
        // (10, 0, 0); a second instance is mirrored in x (scale -1, 1, 1).
        root.nodes[0].translation = Some([0.0, 5.0, 0.0]);
        root.nodes.push(json::Node {
            children: Some(vec![json::Index::new(0)]),
            translation: Some([10.0, 0.0, 0.0]),
            ..Default::default()
        });
        root.nodes.push(json::Node {
            mesh: Some(json::Index::new(0)),
            scale: Some([-1.0, 1.0, 1.0]),
            ..Default::default()
        });
        root.scenes[0].nodes = vec![json::Index::new(1), json::Index::new(2)];
        let path = dir.join("nodes.glb");
        let out = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: std::borrow::Cow::Owned(json::serialize::to_vec(&root).unwrap()),
            bin: Some(std::borrow::Cow::Owned(bin)),
        };
        out.to_writer(std::fs::File::create(&path).unwrap())
            .unwrap();
        let m = read_gltf(&path).unwrap();
        assert_eq!(m.vertex_count(), 8);
        // The stack visits the scene's last node first: the mirrored copy.
        let (mirrored, moved) = m.positions.split_at(4);
        for (i, p) in plain.positions.iter().enumerate() {
            assert_eq!(moved[i], [p[0] + 10.0, p[1] + 5.0, p[2]]);
            assert_eq!(mirrored[i], [-p[0], p[1], p[2]]);
            let (n, nm) = (plain.normals[i], m.normals[i]);
            assert!((nm[0] + n[0]).abs() < 1e-12 && (nm[1] - n[1]).abs() < 1e-12);
        }
        // The mirror reverses windings; they are flipped back.
        assert_eq!(m.triangles[0], [0, 1, 2]);
        assert_eq!(m.triangles[2], [4, 6, 5]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_files_are_errors_that_name_the_file() {
        let dir = temp_dir("gltf-bad");
        let glb = dir.join("m.glb");
        crate::write_glb(&glb, &sample()).unwrap();
        let bytes = std::fs::read(&glb).unwrap();
        let path = dir.join("bad.glb");
        // Truncated: the GLB container is short of its declared length.
        std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        let e = read_gltf(&path).unwrap_err().to_string();
        assert!(e.starts_with("glTF file is invalid or corrupt"), "{e}");
        assert!(e.ends_with("bad.glb"), "{e}");
        std::fs::write(&path, b"not glTF at all").unwrap();
        let e = read_gltf(&path).unwrap_err().to_string();
        assert!(e.starts_with("glTF file is invalid or corrupt"), "{e}");
        // An index past the vertices (the last index of the binary chunk).
        let mut bad = bytes.clone();
        let at = bad.len() - 4;
        bad[at..].copy_from_slice(&9u32.to_le_bytes());
        std::fs::write(&path, &bad).unwrap();
        let e = read_gltf(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("glTF mesh 0 primitive 0 has index 9, past its 4 vertices"),
            "{e}"
        );
        // Points only: no triangles.
        let (mut root, bin) = split_glb(&bytes);
        root.meshes[0].primitives[0].mode =
            json::validation::Checked::Valid(json::mesh::Mode::Points);
        let out = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: std::borrow::Cow::Owned(json::serialize::to_vec(&root).unwrap()),
            bin: Some(std::borrow::Cow::Owned(bin)),
        };
        out.to_writer(std::fs::File::create(&path).unwrap())
            .unwrap();
        let e = read_gltf(&path).unwrap_err().to_string();
        assert!(e.starts_with("glTF has no triangles"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
