//! Reading a sparse depth prior given as pixel positions and depths
//! (`col row depth` per line), the form a few anchor pixels take.

use std::path::Path;

use relief_geom::{DepthMap, Grid};

use crate::error::read_bytes;
use crate::IoError;

/// Reads prior depths at pixels from a text file into a `width x height`
/// depth map (NaN elsewhere). One pixel per line, `col row depth`, separated
/// by whitespace or commas; `#` starts a comment; blank lines and one first
/// line `col,row,depth` (a CSV header, any case) are skipped. Columns and
/// rows are 0-based integers inside the image (the pixel `(col, row)` of a
/// normal map, as `report.json`'s `sample` pixels are written).
///
/// Errors name the file and line: a count other than 3, a token that is not
/// a number, a position that is not a whole number or lies outside the
/// image, a depth that is not finite, or one pixel given twice with two
/// depths.
///
/// ```
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let dir = std::env::temp_dir().join(format!("relief_doc_points_{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("anchors.csv");
/// std::fs::write(&path, "col,row,depth\n10, 4, 1502.5\n3 7 1498 # on the box\n")?;
/// let prior = relief_io::read_depth_points(&path, 16, 12)?;
/// assert_eq!(prior.at(10, 4), 1502.5);
/// assert_eq!(prior.at(3, 7), 1498.0);
/// assert!(prior.at(0, 0).is_nan());
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok(())
/// # }
/// ```
pub fn read_depth_points(path: &Path, width: usize, height: usize) -> Result<DepthMap, IoError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "depth points file".to_string());
    let err = |problem: String| IoError::DepthPoints {
        problem,
        path: path.to_path_buf(),
    };
    let text = String::from_utf8(read_bytes(path)?)
        .map_err(|_| err(format!("{name} is not a text file (invalid UTF-8)")))?;
    parse(&text, width, height)
        .map_err(|(line, problem)| err(format!("{name} line {line}: {problem}")))
}

/// The depth map of `text` (see [`read_depth_points`]), or the 1-based line
/// and problem.
fn parse(text: &str, width: usize, height: usize) -> Result<DepthMap, (usize, String)> {
    // A byte-order mark (spreadsheets write one) is not part of the header.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut depth = Grid::filled(width, height, f64::NAN);
    let mut first = true;
    for (k, line) in text.lines().enumerate() {
        let line_no = k + 1;
        let content = line.split('#').next().unwrap_or("");
        let tokens: Vec<&str> = content
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .collect();
        if tokens.is_empty() {
            continue;
        }
        let header = first
            && tokens.len() == 3
            && tokens
                .iter()
                .zip(["col", "row", "depth"])
                .all(|(t, w)| t.eq_ignore_ascii_case(w));
        first = false;
        if header {
            continue;
        }
        if tokens.len() != 3 {
            return Err((
                line_no,
                format!("expected 3 values (col row depth), found {}", tokens.len()),
            ));
        }
        let mut v = [0.0f64; 3];
        for (x, t) in v.iter_mut().zip(&tokens) {
            *x = t
                .parse()
                .map_err(|_| (line_no, format!("{t:?} is not a number")))?;
        }
        let position = |x: f64, what: &str, size: usize| -> Result<usize, (usize, String)> {
            if x.fract() != 0.0 || !x.is_finite() {
                return Err((line_no, format!("{what} {x} is not a whole number")));
            }
            if x < 0.0 || x >= size as f64 {
                return Err((
                    line_no,
                    format!("{what} {x} is outside the image ({width} x {height})"),
                ));
            }
            Ok(x as usize)
        };
        let (c, r) = (
            position(v[0], "column", width)?,
            position(v[1], "row", height)?,
        );
        if !v[2].is_finite() {
            return Err((line_no, format!("depth {} is not finite", v[2])));
        }
        let old = depth.at(c, r);
        if old.is_finite() && old != v[2] {
            return Err((
                line_no,
                format!(
                    "pixel ({c}, {r}) is given twice, with depths {old} and {}",
                    v[2]
                ),
            ));
        }
        depth.set(c, r, v[2]);
    }
    Ok(depth)
}

#[cfg(test)]
mod tests {
    use super::parse;

    #[test]
    fn pixels_land_where_named_and_the_rest_is_nan() {
        let d = parse(
            "# anchors\nCOL, ROW, DEPTH\n\n5 2 700.25\n0,0,1e3\n5 2 700.25\n",
            8,
            4,
        )
        .unwrap();
        assert_eq!((d.at(5, 2), d.at(0, 0)), (700.25, 1000.0));
        assert_eq!(d.as_slice().iter().filter(|z| z.is_finite()).count(), 2);
    }

    #[test]
    fn a_byte_order_mark_before_the_header_is_skipped() {
        let d = parse("\u{feff}col,row,depth\r\n1,2,3.5\r\n", 4, 4).unwrap();
        assert_eq!(d.at(1, 2), 3.5);
    }

    #[test]
    fn bad_lines_are_named() {
        for (text, line, says) in [
            ("1 2\n", 1, "expected 3 values"),
            ("col row depth\n1 2 x\n", 2, "\"x\" is not a number"),
            ("1.5 2 3\n", 1, "column 1.5 is not a whole number"),
            ("1 4 3\n", 1, "row 4 is outside the image (8 x 4)"),
            ("-1 0 3\n", 1, "column -1 is outside"),
            ("1 1 nan\n", 1, "depth NaN is not finite"),
            ("1 1 2\n\n1 1 3\n", 3, "given twice"),
            ("1 1 2\ncol row depth\n", 2, "\"col\" is not a number"),
        ] {
            let (l, problem) = parse(text, 8, 4).unwrap_err();
            assert_eq!(l, line, "{text:?}: {problem}");
            assert!(problem.contains(says), "{text:?}: {problem}");
        }
    }
}
