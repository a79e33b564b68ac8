//! Gaussian splat clouds as PLY, the `point_cloud.ply` of 2D Gaussian
//! Splatting (Huang et al., SIGGRAPH 2024) and 3D Gaussian Splatting
//! (Kerbl et al., SIGGRAPH 2023): one `vertex` element, one float property
//! per parameter, no faces.

use std::io::Write;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::read_bytes;
use crate::ply_format::{parse_ply, ply_error, Property};
use crate::IoError;

/// The numbers of `f_rest_*` properties per point that a splat PLY may hold:
/// spherical harmonics of degree 0, 1, 2 and 3, `3 ((d + 1)² - 1)` floats.
pub const SPLAT_REST_COUNTS: [usize; 4] = [0, 9, 24, 45];

/// A cloud of 2D Gaussian surfels (splats) as 2DGS stores it, one entry per
/// point in every field.
///
/// The fields hold the raw, pre-activation parameters, as in the file:
/// opacity as a logit (`sigmoid` gives the opacity), scales as natural
/// logarithms (`exp` gives the standard deviations along the surfel's two
/// tangent axes), rotations as quaternions `(w, x, y, z)`, not necessarily
/// normalised.
///
/// Colours are spherical-harmonic coefficients. `f_dc` is the degree-0
/// coefficient of red, green and blue. `f_rest` holds the higher-degree
/// coefficients, [`rest_per_point`](Self::rest_per_point) floats per point
/// in the file's order `f_rest_0, f_rest_1, ...`. In the 3DGS convention
/// (which 2DGS keeps) they are channel-major: for degree 3 (45 floats)
/// `f_rest_k` for `k` in `0..15` is the red channel's coefficients 1 to 15,
/// `15..30` green's and `30..45` blue's; degree 0 has none, degrees 1 and 2
/// have 9 and 24 floats (3 and 8 per channel, same layout).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SplatCloud {
    /// Centres, world frame.
    pub positions: Vec<[f32; 3]>,
    /// Normals as stored (3DGS writes zeros; 2DGS's normal is the rotation's
    /// third axis, so the file's normals are not used by either).
    pub normals: Vec<[f32; 3]>,
    /// Degree-0 spherical-harmonic coefficients, RGB.
    pub f_dc: Vec<[f32; 3]>,
    /// Higher-degree coefficients, row-major: point `i`'s are
    /// `f_rest[i * R .. (i + 1) * R]` with `R = rest_per_point()`.
    pub f_rest: Vec<f32>,
    /// Opacity before the sigmoid.
    pub opacity_logit: Vec<f32>,
    /// Natural logarithms of the two tangent standard deviations.
    pub log_scales: Vec<[f32; 2]>,
    /// Rotation quaternions `(w, x, y, z)`.
    pub rotations_wxyz: Vec<[f32; 4]>,
}

impl SplatCloud {
    /// The number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Floats of `f_rest` per point (0 for an empty cloud).
    pub fn rest_per_point(&self) -> usize {
        self.f_rest.len().checked_div(self.len()).unwrap_or(0)
    }

    /// The spherical-harmonic degree that `rest_per_point` implies (0 to 3),
    /// `None` if it is not one of [`SPLAT_REST_COUNTS`].
    pub fn sh_degree(&self) -> Option<usize> {
        SPLAT_REST_COUNTS
            .iter()
            .position(|&r| r == self.rest_per_point())
    }
}

/// Checks that the fields agree and every value is finite; returns the
/// number of `f_rest` floats per point.
fn check_cloud(path: &Path, cloud: &SplatCloud) -> Result<usize, IoError> {
    let n = cloud.len();
    for (what, len) in [
        ("normals", cloud.normals.len()),
        ("f_dc", cloud.f_dc.len()),
        ("opacity_logit", cloud.opacity_logit.len()),
        ("log_scales", cloud.log_scales.len()),
        ("rotations_wxyz", cloud.rotations_wxyz.len()),
    ] {
        if len != n {
            return Err(IoError::bad_input(
                path,
                format!("splat cloud has {n} positions but {len} {what}"),
            ));
        }
    }
    let rest = cloud.rest_per_point();
    if rest * n != cloud.f_rest.len() || !SPLAT_REST_COUNTS.contains(&rest) {
        return Err(IoError::bad_input(
            path,
            format!(
                "splat cloud has {} f_rest floats for {n} points; a point holds 0, 9, 24 or 45 \
                 (spherical harmonics of degree 0 to 3)",
                cloud.f_rest.len()
            ),
        ));
    }
    let fields: [(&str, &[f32]); 7] = [
        ("position", cloud.positions.as_flattened()),
        ("normal", cloud.normals.as_flattened()),
        ("f_dc", cloud.f_dc.as_flattened()),
        ("f_rest", &cloud.f_rest),
        ("opacity_logit", &cloud.opacity_logit),
        ("log_scales", cloud.log_scales.as_flattened()),
        ("rotations_wxyz", cloud.rotations_wxyz.as_flattened()),
    ];
    for (what, values) in fields {
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            let per = values.len().checked_div(n).unwrap_or(1).max(1);
            return Err(IoError::bad_input(
                path,
                format!(
                    "splat point {} has a non-finite {what} value ({})",
                    k / per,
                    values[k]
                ),
            ));
        }
    }
    Ok(rest)
}

/// Writes a splat cloud as the PLY file 2DGS writes (atomic): format
/// `binary_little_endian 1.0`, `element vertex N` and only float properties,
/// in this order: `x y z nx ny nz f_dc_0 f_dc_1 f_dc_2 f_rest_0 ..
/// f_rest_{R-1} opacity scale_0 scale_1 rot_0 rot_1 rot_2 rot_3` (`rot_0` is
/// `w`); no faces. Opens in 2DGS's and 3DGS's loaders and in `plyfile`.
///
/// Errors before anything is written: fields of different lengths, an
/// `f_rest` that is not 0, 9, 24 or 45 floats per point, and non-finite
/// values (the point and field named).
///
/// ```
/// use relief_io::{read_splat_ply, write_splat_ply, SplatCloud};
///
/// let dir = std::env::temp_dir().join(format!("relief-io-splat-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("point_cloud.ply");
/// // One surfel with degree-1 colour (9 f_rest floats: 3 per channel).
/// let cloud = SplatCloud {
///     positions: vec![[0.0, 0.0, 1.0]],
///     normals: vec![[0.0; 3]],
///     f_dc: vec![[0.5; 3]],
///     f_rest: vec![0.0; 9],
///     opacity_logit: vec![2.0],
///     log_scales: vec![[-4.0, -4.5]],
///     rotations_wxyz: vec![[1.0, 0.0, 0.0, 0.0]],
/// };
/// write_splat_ply(&path, &cloud)?;
/// let back = read_splat_ply(&path)?;
/// assert_eq!((back.len(), back.rest_per_point(), back.sh_degree()), (1, 9, Some(1)));
/// assert_eq!(back, cloud);
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write_splat_ply(path: &Path, cloud: &SplatCloud) -> Result<(), IoError> {
    let rest = check_cloud(path, cloud)?;
    let mut header =
        String::from("ply\nformat binary_little_endian 1.0\ncomment written by relief\n");
    header += &format!("element vertex {}\n", cloud.len());
    let names = [
        "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2",
    ]
    .map(String::from)
    .into_iter()
    .chain((0..rest).map(|k| format!("f_rest_{k}")))
    .chain(
        [
            "opacity", "scale_0", "scale_1", "rot_0", "rot_1", "rot_2", "rot_3",
        ]
        .map(String::from),
    );
    for name in names {
        header += &format!("property float {name}\n");
    }
    header += "end_header\n";
    write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        let mut record = Vec::with_capacity(4 * (16 + rest));
        for i in 0..cloud.len() {
            record.clear();
            let values = cloud.positions[i]
                .iter()
                .chain(&cloud.normals[i])
                .chain(&cloud.f_dc[i])
                .chain(&cloud.f_rest[i * rest..(i + 1) * rest])
                .chain(std::iter::once(&cloud.opacity_logit[i]))
                .chain(&cloud.log_scales[i])
                .chain(&cloud.rotations_wxyz[i]);
            for v in values {
                record.extend_from_slice(&v.to_le_bytes());
            }
            w.write_all(&record)?;
        }
        Ok(())
    })
}

/// Where a vertex property's value goes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    Position(usize),
    Normal(usize),
    Dc(usize),
    Rest(usize),
    Opacity,
    Scale(usize),
    Rotation(usize),
    Ignored,
}

/// The properties a splat PLY must have.
const REQUIRED: [&str; 12] = [
    "x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "rot_0", "rot_1",
    "rot_2",
];
const REQUIRED_ROT_3: &str = "rot_3";

fn slot_of(name: &str) -> Slot {
    let xyz = |n: &str| ["x", "y", "z"].iter().position(|&a| a == n);
    let rest_index = name
        .strip_prefix("f_rest_")
        .and_then(|k| k.parse::<usize>().ok())
        .filter(|k| name == format!("f_rest_{k}"));
    if let Some(k) = xyz(name) {
        return Slot::Position(k);
    }
    if let Some(k) = name.strip_prefix('n').and_then(xyz) {
        return Slot::Normal(k);
    }
    if let Some(k) = rest_index {
        return Slot::Rest(k);
    }
    match name {
        "f_dc_0" => Slot::Dc(0),
        "f_dc_1" => Slot::Dc(1),
        "f_dc_2" => Slot::Dc(2),
        "opacity" => Slot::Opacity,
        "scale_0" => Slot::Scale(0),
        "scale_1" => Slot::Scale(1),
        "rot_0" => Slot::Rotation(0),
        "rot_1" => Slot::Rotation(1),
        "rot_2" => Slot::Rotation(2),
        "rot_3" => Slot::Rotation(3),
        // 3DGS's third scale, and anything else: not a 2DGS parameter.
        _ => Slot::Ignored,
    }
}

/// Reads a splat PLY such as 2DGS's or 3DGS's `point_cloud.ply` (see
/// [`write_splat_ply`] for the layout written).
///
/// Tolerated: `ascii`, `binary_little_endian` or `binary_big_endian`;
/// properties in any order and of any scalar type (`float`, `double`, ...;
/// values are stored as f32); other properties and elements (ignored). A
/// 3DGS file's third scale `scale_2` is ignored: 2DGS surfels are flat and
/// have two scales, so reading a 3DGS cloud keeps its two first axes. The
/// normals `nx ny nz` are optional (zeros when absent, as 3DGS writes them).
///
/// Errors ([`IoError::Ply`], the problem named, the path last): a bad or
/// truncated header; no `vertex` element; a missing required property
/// (`x y z f_dc_0..2 opacity scale_0 scale_1 rot_0..3`, all missing names
/// listed) or one that is a list; `f_rest_*` properties that are not
/// `f_rest_0 .. f_rest_{R-1}` with `R` in [`SPLAT_REST_COUNTS`]; a body
/// that ends early or holds a non-number; a non-finite value in a property
/// that is read (the vertex and property named).
pub fn read_splat_ply(path: &Path) -> Result<SplatCloud, IoError> {
    let bytes = read_bytes(path)?;
    let err = |problem: String| ply_error(path, problem);
    let mut ply = parse_ply(&bytes, path)?;
    let Some(vi) = ply.elements.iter().position(|e| e.name == "vertex") else {
        return Err(err(
            "PLY has no vertex element (a splat file has one)".into()
        ));
    };
    let vertex = &ply.elements[vi];
    let mut slots: Vec<Slot> = vertex
        .properties
        .iter()
        .map(|p| slot_of(p.name()))
        .collect();
    // The first property of a name counts; repeats are ignored.
    for i in 0..slots.len() {
        if slots[..i].contains(&slots[i]) {
            slots[i] = Slot::Ignored;
        }
    }
    let has = |s: Slot| slots.contains(&s);
    let missing: Vec<&str> = REQUIRED
        .iter()
        .copied()
        .chain(std::iter::once(REQUIRED_ROT_3))
        .filter(|&name| !has(slot_of(name)))
        .collect();
    if !missing.is_empty() {
        return Err(err(format!(
            "PLY splat vertices lack the propert{} {} (a 2DGS splat file has x y z f_dc_0..2 \
             opacity scale_0 scale_1 rot_0..3)",
            if missing.len() == 1 { "y" } else { "ies" },
            missing.join(", ")
        )));
    }
    if let Some(p) = vertex
        .properties
        .iter()
        .zip(&slots)
        .find(|(p, s)| **s != Slot::Ignored && matches!(p, Property::List(..)))
    {
        return Err(err(format!(
            "PLY splat property {} is a list; splat parameters are scalars",
            p.0.name()
        )));
    }
    let mut rest_indices: Vec<usize> = slots
        .iter()
        .filter_map(|s| match s {
            Slot::Rest(k) => Some(*k),
            _ => None,
        })
        .collect();
    rest_indices.sort_unstable();
    let rest = rest_indices.len();
    if let Some(k) = (0..rest).find(|&k| rest_indices[k] != k) {
        return Err(err(format!(
            "PLY splat properties f_rest_* are not numbered 0..{rest} without gaps (f_rest_{k} \
             missing)"
        )));
    }
    if !SPLAT_REST_COUNTS.contains(&rest) {
        return Err(err(format!(
            "PLY splat vertices have {rest} f_rest properties; spherical harmonics of degree 0 \
             to 3 have 0, 9, 24 or 45"
        )));
    }
    let with_normals = (0..3).all(|k| has(Slot::Normal(k)));

    let n = vertex.count;
    let cap = n.min(ply.body_len);
    let mut cloud = SplatCloud {
        positions: Vec::with_capacity(cap),
        normals: Vec::with_capacity(cap),
        f_dc: Vec::with_capacity(cap),
        f_rest: Vec::with_capacity(cap.saturating_mul(rest).min(ply.body_len)),
        opacity_logit: Vec::with_capacity(cap),
        log_scales: Vec::with_capacity(cap),
        rotations_wxyz: Vec::with_capacity(cap),
    };
    let body = &mut ply.body;
    // Elements before the vertices are read past; those after are not read.
    for element in &ply.elements[..vi] {
        for record in 0..element.count {
            for prop in &element.properties {
                let truncated = || {
                    err(format!(
                        "PLY is truncated or corrupt ({} {record} of {} is incomplete)",
                        element.name, element.count
                    ))
                };
                match prop {
                    Property::Scalar(_, ty) => {
                        body.next(*ty).ok_or_else(truncated)?;
                    }
                    Property::List(_, count_ty, item_ty) => {
                        let len = body.next(*count_ty).ok_or_else(truncated)?;
                        if !(len >= 0.0 && len.fract() == 0.0) {
                            return Err(truncated());
                        }
                        for _ in 0..len as usize {
                            body.next(*item_ty).ok_or_else(truncated)?;
                        }
                    }
                }
            }
        }
    }
    let mut rest_values = vec![0.0f32; rest];
    for i in 0..n {
        let truncated = || {
            err(format!(
                "PLY is truncated or corrupt (vertex {i} of {n} is incomplete)"
            ))
        };
        let mut position = [0.0f32; 3];
        let mut normal = [0.0f32; 3];
        let mut dc = [0.0f32; 3];
        let mut opacity = 0.0f32;
        let mut scales = [0.0f32; 2];
        let mut rotation = [0.0f32; 4];
        for (prop, &slot) in vertex.properties.iter().zip(&slots) {
            let ty = match prop {
                Property::Scalar(_, ty) => *ty,
                Property::List(_, count_ty, item_ty) => {
                    let len = body.next(*count_ty).ok_or_else(truncated)?;
                    if !(len >= 0.0 && len.fract() == 0.0) {
                        return Err(truncated());
                    }
                    for _ in 0..len as usize {
                        body.next(*item_ty).ok_or_else(truncated)?;
                    }
                    continue;
                }
            };
            let raw = body.next(ty).ok_or_else(truncated)?;
            if slot == Slot::Ignored {
                continue;
            }
            let v = raw as f32;
            if !v.is_finite() {
                return Err(err(format!(
                    "PLY splat vertex {i} has a non-finite {} ({raw:e}{})",
                    prop.name(),
                    if raw.is_finite() {
                        ", beyond float range"
                    } else {
                        ""
                    }
                )));
            }
            match slot {
                Slot::Position(k) => position[k] = v,
                Slot::Normal(k) => normal[k] = v,
                Slot::Dc(k) => dc[k] = v,
                Slot::Rest(k) => rest_values[k] = v,
                Slot::Opacity => opacity = v,
                Slot::Scale(k) => scales[k] = v,
                Slot::Rotation(k) => rotation[k] = v,
                Slot::Ignored => unreachable!("skipped above"),
            }
        }
        cloud.positions.push(position);
        cloud
            .normals
            .push(if with_normals { normal } else { [0.0; 3] });
        cloud.f_dc.push(dc);
        cloud.f_rest.extend_from_slice(&rest_values);
        cloud.opacity_logit.push(opacity);
        cloud.log_scales.push(scales);
        cloud.rotations_wxyz.push(rotation);
    }
    Ok(cloud)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    /// A deterministic cloud of `n` points with `rest` f_rest floats each.
    fn cloud(n: usize, rest: usize) -> SplatCloud {
        let v = |i: usize, k: usize| ((i * 31 + k * 7) % 97) as f32 / 8.0 - 6.0;
        SplatCloud {
            positions: (0..n).map(|i| [0, 1, 2].map(|k| v(i, k))).collect(),
            normals: (0..n)
                .map(|i| [0, 1, 2].map(|k| v(i, k + 3) / 9.0))
                .collect(),
            f_dc: (0..n).map(|i| [0, 1, 2].map(|k| v(i, k + 6))).collect(),
            f_rest: (0..n * rest).map(|j| v(j / rest, j % rest + 9)).collect(),
            opacity_logit: (0..n).map(|i| v(i, 60)).collect(),
            log_scales: (0..n).map(|i| [v(i, 61), v(i, 62)]).collect(),
            rotations_wxyz: (0..n).map(|i| [0, 1, 2, 3].map(|k| v(i, k + 63))).collect(),
        }
    }

    fn header_of(path: &Path) -> String {
        let bytes = std::fs::read(path).unwrap();
        let end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap();
        String::from_utf8(bytes[..end + 11].to_vec()).unwrap()
    }

    fn ends_with_path(e: &IoError, path: &Path) -> String {
        let msg = e.to_string();
        assert!(msg.ends_with(&path.display().to_string()), "{msg}");
        msg
    }

    #[test]
    fn round_trip_every_degree_and_layout() {
        let dir = temp_dir("splat-round-trip");
        let path = dir.join("point_cloud.ply");
        for (degree, rest) in SPLAT_REST_COUNTS.into_iter().enumerate() {
            let c = cloud(37, rest);
            assert_eq!((c.rest_per_point(), c.sh_degree()), (rest, Some(degree)));
            write_splat_ply(&path, &c).unwrap();
            let back = read_splat_ply(&path).unwrap();
            assert_eq!(back, c);
            let header = header_of(&path);
            let props: Vec<&str> = header
                .lines()
                .filter_map(|l| l.strip_prefix("property float "))
                .collect();
            let mut expected = vec!["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1"];
            expected.push("f_dc_2");
            let rest_names: Vec<String> = (0..rest).map(|k| format!("f_rest_{k}")).collect();
            expected.extend(rest_names.iter().map(String::as_str));
            expected.extend(["opacity", "scale_0", "scale_1", "rot_0", "rot_1", "rot_2"]);
            expected.push("rot_3");
            assert_eq!(props, expected);
            assert!(header.starts_with(
                "ply\nformat binary_little_endian 1.0\ncomment written by relief\nelement vertex 37\n"
            ));
            assert_eq!(
                header.lines().filter(|l| l.starts_with("element")).count(),
                1
            );
            let size = std::fs::metadata(&path).unwrap().len() as usize;
            assert_eq!(size, header.len() + 37 * 4 * (16 + rest));
        }
        // An empty cloud.
        write_splat_ply(&path, &SplatCloud::default()).unwrap();
        let back = read_splat_ply(&path).unwrap();
        assert!(back.is_empty() && back.rest_per_point() == 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ascii_any_order_doubles_extras_and_scale_2() {
        let dir = temp_dir("splat-ascii");
        let path = dir.join("gs.ply");
        let mut text = String::from("ply\nformat ascii 1.0\ncomment 3DGS-like\n");
        text += "element camera 1\nproperty float fov\nproperty list uchar int ids\n";
        text += "element vertex 2\n";
        for (ty, name) in [
            ("double", "rot_3"),
            ("float", "x"),
            ("float", "y"),
            ("double", "z"),
            ("uchar", "red"),
            ("float", "f_dc_0"),
            ("float", "f_dc_1"),
            ("float", "f_dc_2"),
            ("float", "scale_2"),
            ("float", "scale_1"),
            ("float", "scale_0"),
            ("float", "opacity"),
            ("float", "rot_0"),
            ("float", "rot_1"),
            ("float", "rot_2"),
        ] {
            text += &format!("property {ty} {name}\n");
        }
        text += "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
        text += "0.5 2 7 8\n";
        text += "0.25 1 2 3.5 255 0.1 0.2 0.3 -9 -1 -2 0.75 1 0 0\n";
        text += "1e300 -1 -2 -3 0 1 2 3 nan -5 -6 -7 0 1 0\n";
        text += "3 0 1 1\n";
        std::fs::write(&path, text.replace("1e300", "0.5")).unwrap();
        let c = read_splat_ply(&path).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c.positions, [[1.0, 2.0, 3.5], [-1.0, -2.0, -3.0]]);
        assert_eq!(c.normals, [[0.0; 3]; 2]);
        assert_eq!(c.f_dc, [[0.1, 0.2, 0.3], [1.0, 2.0, 3.0]]);
        assert_eq!(c.log_scales, [[-2.0, -1.0], [-6.0, -5.0]]);
        assert_eq!(c.opacity_logit, [0.75, -7.0]);
        assert_eq!(
            c.rotations_wxyz,
            [[1.0, 0.0, 0.0, 0.25], [0.0, 1.0, 0.0, 0.5]]
        );
        assert_eq!((c.rest_per_point(), c.f_rest.len()), (0, 0));
        // rot_3 = 1e300 does not fit a float.
        std::fs::write(&path, &text).unwrap();
        let e = read_splat_ply(&path).unwrap_err();
        let msg = ends_with_path(&e, &path);
        assert!(
            msg.starts_with(
                "PLY splat vertex 1 has a non-finite rot_3 (1e300, beyond float range)"
            ),
            "{msg}"
        );
        // NaN in a property that is read.
        std::fs::write(&path, text.replace("1e300", "0").replace("-5 -6", "nan -6")).unwrap();
        let msg = ends_with_path(&read_splat_ply(&path).unwrap_err(), &path);
        assert!(
            msg.starts_with("PLY splat vertex 1 has a non-finite scale_1 (NaN)"),
            "{msg}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn big_endian_doubles() {
        let dir = temp_dir("splat-be");
        let path = dir.join("be.ply");
        let names = [
            "x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "rot_0",
            "rot_1", "rot_2", "rot_3",
        ];
        let mut bytes = b"ply\nformat binary_big_endian 1.0\nelement vertex 1\n".to_vec();
        for name in names {
            bytes.extend(format!("property double {name}\n").bytes());
        }
        bytes.extend(b"end_header\n");
        for k in 0..names.len() {
            bytes.extend((k as f64 * 0.5).to_be_bytes());
        }
        std::fs::write(&path, &bytes).unwrap();
        let c = read_splat_ply(&path).unwrap();
        assert_eq!(c.positions[0], [0.0, 0.5, 1.0]);
        assert_eq!(c.rotations_wxyz[0], [4.5, 5.0, 5.5, 6.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncated_missing_and_bad_files() {
        let dir = temp_dir("splat-bad");
        let path = dir.join("point_cloud.ply");
        write_splat_ply(&path, &cloud(5, 9)).unwrap();
        let full = std::fs::read(&path).unwrap();
        let bad = dir.join("bad.ply");
        // Truncated body: the last vertex is incomplete.
        std::fs::write(&bad, &full[..full.len() - 3]).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(
            msg.starts_with("PLY is truncated or corrupt (vertex 4 of 5 is incomplete)"),
            "{msg}"
        );
        // Truncated header.
        std::fs::write(&bad, &full[..40]).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(msg.starts_with("PLY header is truncated"), "{msg}");
        // Not a PLY file; a malformed header line.
        std::fs::write(&bad, b"solid stl\n").unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(msg.starts_with("PLY magic line"), "{msg}");
        let header = header_of(&path);
        let broken = header.replace("property float opacity", "property float");
        std::fs::write(&bad, broken.as_bytes()).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(msg.contains("is malformed (\"property float\")"), "{msg}");
        // Missing properties, all named.
        let renamed = header
            .replace("property float opacity", "property float alpha")
            .replace("property float rot_3", "property float rot_9");
        std::fs::write(&bad, renamed.as_bytes()).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(
            msg.starts_with("PLY splat vertices lack the properties opacity, rot_3"),
            "{msg}"
        );
        // f_rest counts: 8 (not a degree), and a gap.
        let eight = header.replace("property float f_rest_8\n", "");
        std::fs::write(&bad, eight.as_bytes()).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(
            msg.starts_with("PLY splat vertices have 8 f_rest properties"),
            "{msg}"
        );
        let gap = header.replace("f_rest_3\n", "f_rest_12\n");
        std::fs::write(&bad, gap.as_bytes()).unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(
            msg.contains("not numbered 0..9 without gaps (f_rest_3 missing)"),
            "{msg}"
        );
        // No vertex element.
        std::fs::write(&bad, b"ply\nformat ascii 1.0\nelement face 0\nend_header\n").unwrap();
        let msg = ends_with_path(&read_splat_ply(&bad).unwrap_err(), &bad);
        assert!(msg.starts_with("PLY has no vertex element"), "{msg}");
        // A missing file.
        let gone = dir.join("gone.ply");
        let msg = ends_with_path(&read_splat_ply(&gone).unwrap_err(), &gone);
        assert!(msg.starts_with("cannot read file"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn writer_refuses_inconsistent_clouds() {
        let dir = temp_dir("splat-write-bad");
        let path = dir.join("point_cloud.ply");
        std::fs::write(&path, b"keep").unwrap();
        let mut c = cloud(4, 24);
        c.log_scales.pop();
        let msg = ends_with_path(&write_splat_ply(&path, &c).unwrap_err(), &path);
        assert!(
            msg.contains("splat cloud has 4 positions but 3 log_scales"),
            "{msg}"
        );
        let mut c = cloud(4, 24);
        c.f_rest.truncate(4 * 10);
        let msg = ends_with_path(&write_splat_ply(&path, &c).unwrap_err(), &path);
        assert!(msg.contains("40 f_rest floats for 4 points"), "{msg}");
        let mut c = cloud(4, 0);
        c.rotations_wxyz[2][1] = f32::INFINITY;
        let msg = ends_with_path(&write_splat_ply(&path, &c).unwrap_err(), &path);
        assert!(
            msg.contains("splat point 2 has a non-finite rotations_wxyz value (inf)"),
            "{msg}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"keep");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
