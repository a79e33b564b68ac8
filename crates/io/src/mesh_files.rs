//! Triangle meshes as PLY (binary write; binary or ASCII read) and OBJ files
//! (write; read of positions, normals and faces).

use std::io::Write;
use std::path::Path;

use relief_geom::TriMesh;

use crate::atomic::write_atomic;
use crate::error::read_bytes;
use crate::ply_format::{parse_ply, ply_error, Element, Ply, Property};
use crate::IoError;

pub(crate) fn check_mesh(path: &Path, mesh: &TriMesh) -> Result<bool, IoError> {
    let n = mesh.positions.len();
    let with_normals = !mesh.normals.is_empty();
    if with_normals && mesh.normals.len() != n {
        return Err(IoError::bad_input(
            path,
            format!("mesh has {n} vertices but {} normals", mesh.normals.len()),
        ));
    }
    if let Some((t, tri)) = mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
    {
        return Err(IoError::bad_input(
            path,
            format!("mesh triangle {t} {tri:?} refers past its {n} vertices"),
        ));
    }
    Ok(with_normals)
}

/// Writes a mesh as a binary little-endian PLY file (atomic): `element vertex`
/// with float `x y z` (and `nx ny nz` when the mesh has normals), `element face`
/// with `list uchar int vertex_indices`. Opens in MeshLab, Open3D, trimesh and
/// Blender.
pub fn write_ply(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    let with_normals = check_mesh(path, mesh)?;
    if mesh.positions.len() > i32::MAX as usize {
        return Err(IoError::bad_input(
            path,
            "mesh has too many vertices for PLY int indices",
        ));
    }
    let mut header =
        String::from("ply\nformat binary_little_endian 1.0\ncomment written by relief\n");
    header += &format!("element vertex {}\n", mesh.positions.len());
    header += "property float x\nproperty float y\nproperty float z\n";
    if with_normals {
        header += "property float nx\nproperty float ny\nproperty float nz\n";
    }
    header += &format!("element face {}\n", mesh.triangles.len());
    header += "property list uchar int vertex_indices\nend_header\n";
    write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        for (i, p) in mesh.positions.iter().enumerate() {
            let mut record = [0u8; 24];
            for (k, v) in p.iter().enumerate() {
                record[4 * k..4 * k + 4].copy_from_slice(&(*v as f32).to_le_bytes());
            }
            if with_normals {
                for (k, v) in mesh.normals[i].iter().enumerate() {
                    record[12 + 4 * k..16 + 4 * k].copy_from_slice(&(*v as f32).to_le_bytes());
                }
                w.write_all(&record)?;
            } else {
                w.write_all(&record[..12])?;
            }
        }
        for t in &mesh.triangles {
            let mut record = [3u8; 13];
            for (k, &i) in t.iter().enumerate() {
                record[1 + 4 * k..5 + 4 * k].copy_from_slice(&(i as i32).to_le_bytes());
            }
            w.write_all(&record)?;
        }
        Ok(())
    })
}

/// Writes a mesh as a Wavefront OBJ file (atomic): `v x y z` lines, `vn` lines
/// when the mesh has normals, and 1-based faces `f a//a b//b c//c` (or
/// `f a b c` without normals).
pub fn write_obj(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    let with_normals = check_mesh(path, mesh)?;
    write_atomic(path, |w| {
        writeln!(w, "# written by relief")?;
        for p in &mesh.positions {
            writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
        }
        if with_normals {
            for n in &mesh.normals {
                writeln!(w, "vn {} {} {}", n[0], n[1], n[2])?;
            }
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| i as u64 + 1);
            if with_normals {
                writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
            } else {
                writeln!(w, "f {a} {b} {c}")?;
            }
        }
        Ok(())
    })
}

/// Reads a PLY mesh: `binary_little_endian`, `binary_big_endian` or `ascii`;
/// vertex `x y z` (any scalar type, float or double typically), optional
/// `nx ny nz`, and faces as a list property `vertex_indices` (or
/// `vertex_index`) of any integer types. Polygons are fan-triangulated; faces
/// of fewer than 3 vertices are skipped; other elements and properties are
/// ignored. Truncated files, missing `x y z` and out-of-range indices are
/// errors.
pub fn read_ply(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_bytes(path)?;
    let err = |problem: String| ply_error(path, problem);
    let Ply {
        elements,
        mut body,
        body_len,
    } = parse_ply(&bytes, path)?;

    let vertex = elements
        .iter()
        .find(|e| e.name == "vertex")
        .ok_or_else(|| err("PLY has no vertex element".into()))?;
    let find = |e: &Element, name: &str| e.properties.iter().position(|p| p.name() == name);
    let xyz = ["x", "y", "z"].map(|n| find(vertex, n));
    let [Some(ix), Some(iy), Some(iz)] = xyz else {
        return Err(err("PLY vertices lack x, y, z properties".into()));
    };
    let nxyz = match ["nx", "ny", "nz"].map(|n| find(vertex, n)) {
        [Some(a), Some(b), Some(c)] => Some([a, b, c]),
        _ => None,
    };

    // A cap on up-front allocation: every record takes at least one byte.
    let cap = |count: usize| count.min(body_len);
    let mut mesh = TriMesh::default();
    let mut values = Vec::new();
    for element in &elements {
        let is_vertex = element.name == "vertex";
        let is_face = element.name == "face";
        let face_list = if is_face {
            element
                .properties
                .iter()
                .position(|p| matches!(p, Property::List(n, _, _) if n == "vertex_indices" || n == "vertex_index"))
                .or_else(|| element.properties.iter().position(|p| matches!(p, Property::List(..))))
        } else {
            None
        };
        if is_vertex {
            mesh.positions.reserve(cap(element.count));
            if nxyz.is_some() {
                mesh.normals.reserve(cap(element.count));
            }
        }
        for record in 0..element.count {
            let truncated = || {
                err(format!(
                    "PLY is truncated or corrupt ({} {record} of {} is incomplete)",
                    element.name, element.count
                ))
            };
            values.clear();
            let mut polygon: Vec<u32> = Vec::new();
            for (pi, prop) in element.properties.iter().enumerate() {
                match prop {
                    Property::Scalar(_, ty) => values.push(body.next(*ty).ok_or_else(truncated)?),
                    Property::List(_, count_ty, item_ty) => {
                        values.push(f64::NAN);
                        let n = body.next(*count_ty).ok_or_else(truncated)?;
                        if !(n >= 0.0 && n.fract() == 0.0) {
                            return Err(truncated());
                        }
                        for _ in 0..n as usize {
                            let v = body.next(*item_ty).ok_or_else(truncated)?;
                            if Some(pi) == face_list {
                                if !(v >= 0.0 && v.fract() == 0.0 && v < vertex.count as f64) {
                                    return Err(err(format!(
                                        "PLY face {record} refers to vertex {v}, but there are {} vertices",
                                        vertex.count
                                    )));
                                }
                                polygon.push(v as u32);
                            }
                        }
                    }
                }
            }
            if is_vertex {
                mesh.positions.push([values[ix], values[iy], values[iz]]);
                if let Some([a, b, c]) = nxyz {
                    mesh.normals.push([values[a], values[b], values[c]]);
                }
            } else if is_face && polygon.len() >= 3 {
                for k in 1..polygon.len() - 1 {
                    mesh.triangles
                        .push([polygon[0], polygon[k], polygon[k + 1]]);
                }
            }
        }
    }
    Ok(mesh)
}

/// The 0-based index of OBJ index `i` (1-based, or negative: counted back
/// from the `count` vertices or normals read so far) on line `lineno`.
fn obj_index(path: &Path, lineno: usize, i: i64, count: usize, what: &str) -> Result<u32, IoError> {
    let n = count as i64;
    let index = if i > 0 {
        i - 1
    } else if i < 0 && -i <= n {
        n + i
    } else if i == 0 {
        return Err(obj_error(
            path,
            format!("OBJ line {lineno} has {what} index 0 (indices start at 1)"),
        ));
    } else {
        let whats = if what == "vertex" {
            "vertices"
        } else {
            "normals"
        };
        return Err(obj_error(
            path,
            format!("OBJ line {lineno} refers to {what} {i}, but only {n} {whats} precede it"),
        ));
    };
    u32::try_from(index).map_err(|_| {
        obj_error(
            path,
            format!("OBJ line {lineno} has {what} index {i}, too large"),
        )
    })
}

/// Per-vertex normals from an OBJ's per-corner ones: the normalised mean of
/// the normals of each vertex's corners, or none at all unless every vertex
/// is used, every corner has a normal and no mean is zero (indices checked
/// by the caller).
fn vertex_normals(
    mesh: &TriMesh,
    file_normals: &[[f64; 3]],
    corner_normals: &[Option<[u32; 3]>],
) -> Vec<[f64; 3]> {
    if file_normals.is_empty() || corner_normals.iter().any(Option::is_none) {
        return Vec::new();
    }
    let mut sum = vec![[0.0f64; 3]; mesh.positions.len()];
    let mut first: Vec<Option<u32>> = vec![None; mesh.positions.len()];
    let mut all_same = vec![true; mesh.positions.len()];
    for (tri, normals) in mesh.triangles.iter().zip(corner_normals) {
        for (&v, &n) in tri.iter().zip(&normals.expect("checked")) {
            let (v, file_n) = (v as usize, file_normals[n as usize]);
            (0..3).for_each(|k| sum[v][k] += file_n[k]);
            match first[v] {
                None => first[v] = Some(n),
                Some(f) => all_same[v] &= f == n,
            }
        }
    }
    if first.iter().any(Option::is_none) {
        return Vec::new();
    }
    let normals: Option<Vec<[f64; 3]>> = sum
        .iter()
        .zip(&first)
        .zip(&all_same)
        .map(|((s, f), &same)| {
            // One normal for the vertex: the file's, not a sum of copies.
            let v = if same {
                file_normals[f.expect("checked") as usize]
            } else {
                *s
            };
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            (len > 0.0 && len.is_finite()).then(|| v.map(|c| c / len))
        })
        .collect();
    normals.unwrap_or_default()
}

/// Reads a triangle mesh by its extension (case-insensitive): `.obj`
/// ([`read_obj`]), `.ply` ([`read_ply`]), `.glb` or `.gltf`
/// ([`crate::read_gltf`]). Coordinates are the file's own.
pub fn read_mesh(path: &Path) -> Result<TriMesh, IoError> {
    match crate::error::extension_lower(path).as_str() {
        "obj" => read_obj(path),
        "ply" => read_ply(path),
        "glb" | "gltf" => crate::read_gltf(path),
        _ => Err(IoError::Unsupported {
            what: "mesh",
            extension: crate::error::extension_raw(path),
            expected: ".obj, .ply, .glb or .gltf",
            path: path.to_path_buf(),
        }),
    }
}

/// An OBJ problem as an [`IoError`]. `IoError` has no OBJ variant yet, so OBJ
/// errors travel as [`IoError::Ply`] (the mesh-file variant); every message
/// starts with "OBJ" and names the line.
fn obj_error(path: &Path, problem: String) -> IoError {
    IoError::Ply {
        problem,
        path: path.to_path_buf(),
    }
}

/// Reads a Wavefront OBJ mesh: `v x y z` lines (extra values such as `w` or
/// vertex colours are ignored), `vn x y z` normals and `f` lines whose corners
/// are `v`, `v/vt`, `v//vn` or `v/vt/vn`, with 1-based indices or negative
/// ones counted back from the last vertex (normal) read so far. Vertices keep
/// the file's order, unused ones included. Polygons are fan-triangulated
/// (`f a b c d` gives `[a, b, c]` and `[a, c, d]`). Texture coordinates,
/// groups, materials, lines and other statements are ignored.
///
/// Normals: OBJ gives one per face corner, [`TriMesh`] one per vertex. When
/// every vertex is used by a face corner and every corner names a `vn`, each
/// vertex gets the normalised mean of its corners' normals (the file's normal,
/// normalised, where all its corners name the same); otherwise, or where a
/// mean is zero, the mesh's normals are left empty.
///
/// A malformed `v`, `vn` or `f` line, an index of 0 or past the vertices
/// (normals), and a file without vertices or faces are errors; the message
/// names the line number (1-based) and ends with the file's path.
pub fn read_obj(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_bytes(path)?;
    let text = String::from_utf8_lossy(&bytes);
    let mut mesh = TriMesh::default();
    // The largest positive index and its line, checked once all vertices are
    // known (OBJ readers commonly accept forward references).
    let mut max_index: Option<(u64, usize)> = None;
    let mut max_normal: Option<(u64, usize)> = None;
    let mut polygon: Vec<u32> = Vec::new();
    // `vn` lines, and each triangle's corner normals (None: a corner without).
    let mut file_normals: Vec<[f64; 3]> = Vec::new();
    let mut corner_normals: Vec<Option<[u32; 3]>> = Vec::new();
    let mut polygon_normals: Vec<Option<u32>> = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let lineno = lineno + 1;
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_ascii_whitespace();
        let malformed = |why: &str| {
            obj_error(
                path,
                format!("OBJ line {lineno} is malformed ({why}: {:?})", line.trim()),
            )
        };
        match words.next() {
            Some("v") => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    *c = words
                        .next()
                        .ok_or_else(|| malformed("a vertex needs x, y and z"))?
                        .parse::<f64>()
                        .map_err(|_| malformed("a coordinate is not a number"))?;
                }
                if words.any(|w| w.parse::<f64>().is_err()) {
                    return Err(malformed("a coordinate is not a number"));
                }
                mesh.positions.push(p);
            }
            Some("vn") => {
                let mut n = [0.0; 3];
                for c in &mut n {
                    *c = words
                        .next()
                        .ok_or_else(|| malformed("a normal needs x, y and z"))?
                        .parse::<f64>()
                        .map_err(|_| malformed("a normal component is not a number"))?;
                }
                if words.next().is_some() {
                    return Err(malformed("a normal has more than x, y and z"));
                }
                file_normals.push(n);
            }
            Some("f") => {
                polygon.clear();
                polygon_normals.clear();
                for corner in words {
                    let mut parts = corner.split('/');
                    let v = parts.next().unwrap_or("");
                    let rest: Vec<&str> = parts.collect();
                    if rest.len() > 2
                        || rest
                            .iter()
                            .any(|r| !r.is_empty() && r.parse::<i64>().is_err())
                    {
                        return Err(malformed("a corner is not v, v/vt, v//vn or v/vt/vn"));
                    }
                    let i: i64 = v
                        .parse()
                        .map_err(|_| malformed("a vertex index is not an integer"))?;
                    let index = obj_index(path, lineno, i, mesh.positions.len(), "vertex")?;
                    if max_index.is_none_or(|(m, _)| u64::from(index) > m) {
                        max_index = Some((u64::from(index), lineno));
                    }
                    let normal = match rest.get(1).filter(|r| !r.is_empty()) {
                        None => None,
                        Some(r) => {
                            let i: i64 = r.parse().expect("checked above");
                            let index = obj_index(path, lineno, i, file_normals.len(), "normal")?;
                            if max_normal.is_none_or(|(m, _)| u64::from(index) > m) {
                                max_normal = Some((u64::from(index), lineno));
                            }
                            Some(index)
                        }
                    };
                    polygon_normals.push(normal);
                    polygon.push(index);
                }
                if polygon.len() < 3 {
                    return Err(malformed("a face needs at least 3 vertices"));
                }
                for k in 1..polygon.len() - 1 {
                    mesh.triangles
                        .push([polygon[0], polygon[k], polygon[k + 1]]);
                    let (a, b, c) = (
                        polygon_normals[0],
                        polygon_normals[k],
                        polygon_normals[k + 1],
                    );
                    corner_normals.push(a.zip(b).zip(c).map(|((a, b), c)| [a, b, c]));
                }
            }
            _ => {}
        }
    }
    let n = mesh.positions.len() as u64;
    if let Some((m, lineno)) = max_index.filter(|&(m, _)| m >= n) {
        return Err(obj_error(
            path,
            format!(
                "OBJ line {lineno} refers to vertex {}, but the file has {n} vertices",
                m + 1
            ),
        ));
    }
    let nn = file_normals.len() as u64;
    if let Some((m, lineno)) = max_normal.filter(|&(m, _)| m >= nn) {
        return Err(obj_error(
            path,
            format!(
                "OBJ line {lineno} refers to normal {}, but the file has {nn} normals",
                m + 1
            ),
        ));
    }
    mesh.normals = vertex_normals(&mesh, &file_normals, &corner_normals);
    if mesh.positions.is_empty() || mesh.triangles.is_empty() {
        return Err(obj_error(
            path,
            format!(
                "OBJ has no mesh ({} vertices, {} faces)",
                mesh.positions.len(),
                mesh.triangles.len()
            ),
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    fn sample_mesh() -> TriMesh {
        TriMesh {
            positions: vec![
                [0.0, 0.0, 1.0],
                [1.5, 0.0, 1.25],
                [0.0, -2.0, 0.1],
                [1.0, 1.0, 1.0 / 3.0],
            ],
            normals: vec![[0.0, 0.0, -1.0]; 4],
            triangles: vec![[0, 1, 2], [1, 3, 2]],
        }
    }

    #[test]
    fn ply_round_trip() {
        let dir = temp_dir("ply");
        let path = dir.join("mesh.ply");
        let mesh = sample_mesh();
        write_ply(&path, &mesh).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.starts_with("ply\nformat binary_little_endian 1.0\ncomment "));
        assert!(text.contains("element vertex 4\nproperty float x\n"));
        assert!(text.contains("property float nz\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"));
        let back = read_ply(&path).unwrap();
        let f32s = |v: &Vec<[f64; 3]>| -> Vec<[f64; 3]> {
            v.iter().map(|p| p.map(|c| c as f32 as f64)).collect()
        };
        assert_eq!(back.positions, f32s(&mesh.positions));
        assert_eq!(back.normals, f32s(&mesh.normals));
        assert_eq!(back.triangles, mesh.triangles);
        // Without normals.
        let bare = TriMesh {
            normals: vec![],
            ..mesh.clone()
        };
        write_ply(&path, &bare).unwrap();
        let back = read_ply(&path).unwrap();
        assert!(back.normals.is_empty());
        assert_eq!(back.triangles, mesh.triangles);
        // Truncated.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let e = read_ply(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("PLY is truncated or corrupt (face 1 of 2"),
            "{e}"
        );
        assert!(e.ends_with(&path.display().to_string()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ascii_ply_with_quads_and_doubles() {
        let dir = temp_dir("ply-ascii");
        let path = dir.join("quad.ply");
        std::fs::write(
            &path,
            "ply\r\nformat ascii 1.0\r\ncomment hi\r\nelement vertex 4\r\nproperty double x\r\nproperty double y\r\n\
             property double z\r\nproperty uchar red\r\nelement face 1\r\nproperty list uchar uint vertex_index\r\n\
             end_header\r\n0 0 0 255\r\n1 0 0 1\r\n1 1 0 2\r\n0 1 0.5 3\r\n4 0 1 2 3\r\n",
        )
        .unwrap();
        let m = read_ply(&path).unwrap();
        assert_eq!(m.positions[3], [0.0, 1.0, 0.5]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        std::fs::write(
            &path,
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
        )
        .unwrap();
        let e = read_ply(&path).unwrap_err().to_string();
        assert!(e.starts_with("PLY vertices lack x, y, z"), "{e}");
        std::fs::write(&path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 0 7\n").unwrap();
        let e = read_ply(&path).unwrap_err().to_string();
        assert!(e.contains("refers to vertex 7"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn obj_lines() {
        let dir = temp_dir("obj");
        let path = dir.join("mesh.obj");
        write_obj(&path, &sample_mesh()).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let count = |p: &str| text.lines().filter(|l| l.starts_with(p)).count();
        assert_eq!((count("v "), count("vn "), count("f ")), (4, 4, 2));
        assert!(text.contains("\nf 2//2 4//4 3//3\n"));
        assert!(text.contains("\nv 1.5 0 1.25\n"));
        let bad = TriMesh {
            triangles: vec![[0, 1, 9]],
            ..sample_mesh()
        };
        assert!(write_obj(&path, &bad).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn obj_corner_forms_negative_indices_and_quads() {
        let dir = temp_dir("obj-read");
        let path = dir.join("forms.obj");
        std::fs::write(
            &path,
            "# a comment\r\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0 0.5 0.5 0.5\n\
             v 0 1 0.5 # trailing comment\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\ns off\n\
             f 1 2 3\nf 1/1 2/2 3/3\nf 1//1 2//1 3//1\nf 1/1/1 2/2/1 3/3/1\nf -4 -3 -2 -1\n",
        )
        .unwrap();
        let m = read_obj(&path).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.positions[3], [0.0, 1.0, 0.5]);
        assert!(m.normals.is_empty());
        assert_eq!(
            m.triangles,
            vec![
                [0, 1, 2],
                [0, 1, 2],
                [0, 1, 2],
                [0, 1, 2],
                [0, 1, 2],
                [0, 2, 3]
            ]
        );
        // Write, read back: the same mesh (OBJ text is exact for these values).
        let back_path = dir.join("back.obj");
        write_obj(&back_path, &m).unwrap();
        assert_eq!(read_obj(&back_path).unwrap(), m);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn obj_vn_normals_become_vertex_normals() {
        let dir = temp_dir("obj-vn");
        // write_obj's `f a//a` corners: the normals come back as written.
        let path = dir.join("round.obj");
        let mesh = sample_mesh();
        write_obj(&path, &mesh).unwrap();
        assert_eq!(read_obj(&path).unwrap(), mesh);
        // Vertex 0 is used with normals 1 and 2 (the mean of (0, 0, 1) and
        // (1, 0, 0) normalised), the others with one each; a non-unit file
        // normal is normalised.
        std::fs::write(
            &path,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvn 1 0 0\nvn 0 0 2\n\
             f 1//1 2//1 3//3\nf 1//2 4//2 2//-3\n",
        )
        .unwrap();
        let m = read_obj(&path).unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert_eq!(m.normals.len(), 4);
        assert!((0..3).all(|k| (m.normals[0][k] - [h, 0.0, h][k]).abs() < 1e-15));
        assert_eq!(m.normals[1], [0.0, 0.0, 1.0]); // normals 1 and -3 are one line
        assert_eq!(m.normals[2], [0.0, 0.0, 1.0]);
        assert_eq!(m.normals[3], [1.0, 0.0, 0.0]);
        // An unused vertex, or opposite normals that cancel: no normals.
        for text in [
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 1\nf 1//1 2//1 3//1\n",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvn 0 0 -1\n\
             f 1//1 2//1 3//1\nf 2//2 4//2 3//2\n",
        ] {
            std::fs::write(&path, text).unwrap();
            let m = read_obj(&path).unwrap();
            assert!(m.normals.is_empty() && !m.triangles.is_empty(), "{text:?}");
        }
        // Bad normals name their line.
        for (text, start) in [
            (
                "v 0 0 0\nvn 0 1\n",
                "OBJ line 2 is malformed (a normal needs x, y and z",
            ),
            (
                "vn 0 0 1 1\n",
                "OBJ line 1 is malformed (a normal has more than",
            ),
            (
                "vn 0 z 1\n",
                "OBJ line 1 is malformed (a normal component is not",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//0 3//1\n",
                "OBJ line 5 has normal index 0",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//-2 3//1\n",
                "OBJ line 5 refers to normal -2, but only 1 normals precede it",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//2 3//1\n",
                "OBJ line 5 refers to normal 2, but the file has 1 normals",
            ),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = read_obj(&path).unwrap_err().to_string();
            assert!(e.starts_with(start), "{text:?}: {e}");
            assert!(e.ends_with(&path.display().to_string()), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn obj_errors_name_the_line_and_file() {
        let dir = temp_dir("obj-bad");
        let path = dir.join("bad.obj");
        let cases = [
            (
                "v 0 0 0\nv 1 0\n",
                "OBJ line 2 is malformed (a vertex needs x, y and z",
            ),
            (
                "v 0 0 zero\n",
                "OBJ line 1 is malformed (a coordinate is not a number",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2\n",
                "OBJ line 5 is malformed (a face needs at least 3",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n",
                "OBJ line 4 is malformed (a vertex index",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2/a 3\n",
                "OBJ line 4 is malformed (a corner is not",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
                "OBJ line 4 has vertex index 0",
            ),
            (
                "v 0 0 0\nv 1 0 0\nf 1 2 -3\nv 0 1 0\n",
                "OBJ line 3 refers to vertex -3, but only 2",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n",
                "OBJ line 5 refers to vertex 4, but the file has 3",
            ),
            ("# nothing\n", "OBJ has no mesh (0 vertices, 0 faces)"),
            ("v 0 0 0\n", "OBJ has no mesh (1 vertices, 0 faces)"),
        ];
        for (text, start) in cases {
            std::fs::write(&path, text).unwrap();
            let e = read_obj(&path).unwrap_err().to_string();
            assert!(e.starts_with(start), "{text:?}: {e}");
            assert!(e.ends_with(&path.display().to_string()), "{e}");
        }
        // Forward references are accepted.
        std::fs::write(&path, "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(read_obj(&path).unwrap().triangles, vec![[0, 1, 2]]);
        let e = read_obj(&dir.join("missing.obj")).unwrap_err().to_string();
        assert!(e.starts_with("cannot read file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
