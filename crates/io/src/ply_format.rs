//! The PLY container, shared by the mesh reader (`mesh_files.rs`) and the
//! splat reader (`splat_ply.rs`): the header's elements and properties, and
//! the body's values one at a time (ASCII, or binary in either byte order).

use std::path::Path;

use crate::IoError;

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

/// One property of an element: a scalar, or a list (count type, item type).
#[derive(Debug)]
pub(crate) enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

impl Property {
    pub(crate) fn name(&self) -> &str {
        match self {
            Property::Scalar(n, _) | Property::List(n, _, _) => n,
        }
    }
}

/// An element of the header (`element vertex 8`) with its properties in
/// file order.
#[derive(Debug)]
pub(crate) struct Element {
    pub name: String,
    pub count: usize,
    pub properties: Vec<Property>,
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// Reads PLY body values one at a time, binary or ASCII.
pub(crate) struct Body<'a> {
    encoding: Encoding,
    bytes: &'a [u8],
    pos: usize,
    tokens: std::str::SplitAsciiWhitespace<'a>,
}

impl Body<'_> {
    /// The next value as f64; `None` at the end of the body (or, in ASCII,
    /// at a token that is not a number).
    pub(crate) fn next(&mut self, ty: Scalar) -> Option<f64> {
        if self.encoding == Encoding::Ascii {
            return self.tokens.next()?.parse::<f64>().ok();
        }
        let n = ty.size();
        let raw = self.bytes.get(self.pos..self.pos + n)?;
        self.pos += n;
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(raw);
        if self.encoding == Encoding::Big {
            b[..n].reverse();
        }
        Some(match ty {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }
}

/// A parsed PLY file: its elements and a reader positioned at the body.
pub(crate) struct Ply<'a> {
    pub elements: Vec<Element>,
    pub body: Body<'a>,
    /// The body's length in bytes: a cap on up-front allocation, since every
    /// record takes at least one byte.
    pub body_len: usize,
}

/// An [`IoError::Ply`] for `path`.
pub(crate) fn ply_error(path: &Path, problem: String) -> IoError {
    IoError::Ply {
        problem,
        path: path.to_path_buf(),
    }
}

/// Parses the header of a PLY file's bytes: `ascii`, `binary_little_endian`
/// or `binary_big_endian`; comments and `obj_info` lines skipped. Errors: no
/// `ply` magic line, no `end_header`, a header that is not text, a malformed
/// line (its number named), an unknown format, no format line, an ASCII body
/// that is not text.
pub(crate) fn parse_ply<'a>(bytes: &'a [u8], path: &Path) -> Result<Ply<'a>, IoError> {
    let err = |problem: String| ply_error(path, problem);
    if !bytes.starts_with(b"ply\n") && !bytes.starts_with(b"ply\r\n") {
        return Err(err(
            "PLY magic line \"ply\" missing (the file is not a PLY file)".into(),
        ));
    }
    const END: &[u8] = b"\nend_header";
    let end = bytes
        .windows(END.len())
        .position(|w| w == END)
        .ok_or_else(|| err("PLY header is truncated (no end_header line)".into()))?
        + 1;
    let mut body_start = end + END.len() - 1;
    while body_start < bytes.len() && bytes[body_start] != b'\n' {
        body_start += 1;
    }
    body_start = (body_start + 1).min(bytes.len());
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| err("PLY header is not ASCII text".into()))?;

    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for (lineno, line) in header.lines().enumerate().skip(1) {
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let bad = || {
            err(format!(
                "PLY header line {} is malformed ({:?})",
                lineno + 1,
                line.trim()
            ))
        };
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", kind, _version] => {
                encoding = Some(match *kind {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    other => return Err(err(format!("PLY format {other:?} is unknown"))),
                });
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count.parse().map_err(|_| bad())?,
                properties: Vec::new(),
            }),
            ["property", "list", count_ty, item_ty, name] => {
                let (Some(c), Some(i)) = (Scalar::parse(count_ty), Scalar::parse(item_ty)) else {
                    return Err(bad());
                };
                elements
                    .last_mut()
                    .ok_or_else(bad)?
                    .properties
                    .push(Property::List(name.to_string(), c, i));
            }
            ["property", ty, name] => {
                let t = Scalar::parse(ty).ok_or_else(bad)?;
                elements
                    .last_mut()
                    .ok_or_else(bad)?
                    .properties
                    .push(Property::Scalar(name.to_string(), t));
            }
            _ => return Err(bad()),
        }
    }
    let encoding = encoding.ok_or_else(|| err("PLY header has no format line".into()))?;
    let body_bytes = &bytes[body_start..];
    let text = if encoding == Encoding::Ascii {
        std::str::from_utf8(body_bytes).map_err(|_| err("PLY ASCII body is not text".into()))?
    } else {
        ""
    };
    Ok(Ply {
        elements,
        body: Body {
            encoding,
            bytes: body_bytes,
            pos: 0,
            tokens: text.split_ascii_whitespace(),
        },
        body_len: body_bytes.len(),
    })
}
