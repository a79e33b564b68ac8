//! Reading pinhole intrinsics from a text file holding the 3 x 3 matrix K.

use std::path::Path;

use relief_geom::Intrinsics;

use crate::error::read_bytes;
use crate::IoError;

const TOLERANCE: f64 = 1e-9;

/// Reads a camera matrix `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]` from a
/// text file of exactly 9 numbers, row-major, separated by whitespace,
/// newlines or commas (e.g. `numpy.savetxt` output; `#` starts a comment).
///
/// Errors name the problem: a count other than 9, a token that is not a
/// number, a non-zero skew `s` or a bottom row other than `(0, 0, 1)`
/// (tolerance 1e-9), or focal lengths / principal point that
/// [`Intrinsics::new`] rejects.
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics, IoError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "intrinsics file".to_string());
    let err = |problem: String| IoError::Intrinsics {
        problem,
        path: path.to_path_buf(),
    };
    let bytes = read_bytes(path)?;
    let text = String::from_utf8(bytes)
        .map_err(|_| err(format!("{name} is not a text file (invalid UTF-8)")))?;
    let mut values = Vec::with_capacity(9);
    for line in text.lines() {
        let content = line.split('#').next().unwrap_or("");
        for token in content
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
        {
            let v: f64 = token.parse().map_err(|_| {
                err(format!(
                    "{name} holds {token:?} (value {}), which is not a number",
                    values.len() + 1
                ))
            })?;
            values.push(v);
        }
    }
    if values.len() != 9 {
        return Err(err(format!(
            "{name} must hold 9 numbers (a 3 x 3 matrix), found {}",
            values.len()
        )));
    }
    let k = |r: usize, c: usize| values[3 * r + c];
    let near = |v: f64, target: f64| (v - target).abs() <= TOLERANCE;
    if !near(k(0, 1), 0.0) {
        return Err(err(format!(
            "{name} has skew K[0][1] = {}; relief supports zero skew only",
            k(0, 1)
        )));
    }
    if !(near(k(1, 0), 0.0) && near(k(2, 0), 0.0) && near(k(2, 1), 0.0) && near(k(2, 2), 1.0)) {
        return Err(err(format!(
            "{name} is not a camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (K[1][0] = {}, bottom row ({}, {}, {}))",
            k(1, 0),
            k(2, 0),
            k(2, 1),
            k(2, 2)
        )));
    }
    Intrinsics::new(k(0, 0), k(1, 1), k(0, 2), k(1, 2))
        .map_err(|e| err(format!("{name} holds {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    #[test]
    fn bad_files_error() {
        let dir = temp_dir("intrinsics");
        let path = dir.join("K.txt");
        std::fs::write(&path, "1 0 2\n0 1 3\n0 0\n").unwrap();
        assert_eq!(
            read_intrinsics(&path).unwrap_err().to_string(),
            format!(
                "K.txt must hold 9 numbers (a 3 x 3 matrix), found 8: {}",
                path.display()
            )
        );
        std::fs::write(&path, "1 0 2\n0 1 3\n0 0 one\n").unwrap();
        let e = read_intrinsics(&path).unwrap_err().to_string();
        assert!(e.contains("\"one\"") && e.contains("not a number"), "{e}");
        std::fs::write(&path, "1 0.5 2\n0 1 3\n0 0 1\n").unwrap();
        assert!(read_intrinsics(&path)
            .unwrap_err()
            .to_string()
            .contains("skew"));
        std::fs::write(&path, "1 0 2\n0 1 3\n0 0 2\n").unwrap();
        assert!(read_intrinsics(&path)
            .unwrap_err()
            .to_string()
            .contains("bottom row"));
        std::fs::write(&path, "-1 0 2\n0 1 3\n0 0 1\n").unwrap();
        let e = read_intrinsics(&path).unwrap_err().to_string();
        assert!(e.contains("focal"), "{e}");
        std::fs::write(&path, "# K\n500, 0, 320\n0, 500, 240\n0, 0, 1\n").unwrap();
        let k = read_intrinsics(&path).unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (500.0, 500.0, 320.0, 240.0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
