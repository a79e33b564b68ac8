//! A 3 x 5 pixel bitmap font for labels, and text drawn with it.

use crate::RgbImage;

/// Width of a glyph, font pixels.
pub const GLYPH_WIDTH: usize = 3;
/// Height of a glyph, font pixels.
pub const GLYPH_HEIGHT: usize = 5;
/// Horizontal advance from one glyph to the next (glyph plus one pixel of
/// space), font pixels.
pub const GLYPH_ADVANCE: usize = 4;

/// The rows of `c`, top first, one `u8` per row (bit 2 = left column). The
/// font knows digits, lowercase and uppercase ASCII letters, space and
/// `. , - + / : ( ) % °`; any other character is drawn as a blank.
pub fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 3, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        ',' => [0, 0, 0, 2, 4],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '/' => [1, 1, 2, 4, 4],
        ':' => [0, 2, 0, 2, 0],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        '%' => [5, 1, 2, 4, 5],
        '°' => [7, 5, 7, 0, 0],
        'a' => [0, 3, 5, 5, 3],
        'b' => [4, 4, 6, 5, 6],
        'c' => [0, 3, 4, 4, 3],
        'd' => [1, 1, 3, 5, 3],
        'e' => [0, 2, 5, 6, 3],
        'f' => [1, 2, 7, 2, 2],
        'g' => [0, 3, 5, 3, 6],
        'h' => [4, 4, 6, 5, 5],
        'i' => [2, 0, 2, 2, 2],
        'j' => [1, 0, 1, 5, 2],
        'k' => [4, 5, 6, 6, 5],
        'l' => [6, 2, 2, 2, 7],
        'm' => [0, 0, 7, 7, 5],
        'n' => [0, 0, 6, 5, 5],
        'o' => [0, 0, 2, 5, 2],
        'p' => [0, 6, 5, 6, 4],
        'q' => [0, 3, 5, 3, 1],
        'r' => [0, 0, 3, 4, 4],
        's' => [0, 3, 6, 1, 6],
        't' => [2, 7, 2, 2, 1],
        'u' => [0, 0, 5, 5, 3],
        'v' => [0, 0, 5, 5, 2],
        'w' => [0, 0, 5, 7, 7],
        'x' => [0, 0, 5, 2, 5],
        'y' => [0, 5, 5, 3, 6],
        'z' => [0, 7, 2, 4, 7],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        _ => [0; 5],
    }
}

/// Width of `text` drawn at `scale`, pixels (no space after the last glyph).
pub fn text_width(text: &str, scale: usize) -> usize {
    match text.chars().count() {
        0 => 0,
        n => ((n - 1) * GLYPH_ADVANCE + GLYPH_WIDTH) * scale,
    }
}

/// Draws `text` in `colour` with its top-left corner at `(col, row)`, each
/// font pixel `scale x scale` image pixels; what falls outside the image is
/// dropped.
pub fn draw_text(
    image: &mut RgbImage,
    col: usize,
    row: usize,
    text: &str,
    scale: usize,
    colour: [u8; 3],
) {
    let (w, h) = image.size();
    for (k, ch) in text.chars().enumerate() {
        for (r, bits) in glyph(ch).iter().enumerate() {
            for b in 0..GLYPH_WIDTH {
                if bits & (4 >> b) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let x = col + (k * GLYPH_ADVANCE + b) * scale + dx;
                        let y = row + r * scale + dy;
                        if x < w && y < h {
                            image.set(x, y, colour);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_printable_glyph_has_pixels_and_fits_three_columns() {
        let printable = "0123456789.,-+/:()%°abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";
        for c in printable.chars() {
            let g = glyph(c);
            assert!(g.iter().any(|&r| r != 0), "{c} is blank");
            assert!(g.iter().all(|&r| r < 8), "{c} is wider than 3");
        }
        assert_eq!(glyph(' '), [0; 5]);
    }

    #[test]
    fn text_is_drawn_where_its_width_says() {
        let mut img = RgbImage::filled(40, 12, [255; 3]);
        draw_text(&mut img, 1, 1, "10mm", 2, [0; 3]);
        let w = text_width("10mm", 2);
        assert_eq!(w, (3 * 4 + 3) * 2);
        let inked: Vec<(usize, usize)> = (0..12)
            .flat_map(|r| (0..40).map(move |c| (c, r)))
            .filter(|&(c, r)| img.at(c, r) == [0; 3])
            .collect();
        assert!(!inked.is_empty());
        let max_col = inked.iter().map(|p| p.0).max().unwrap();
        let min_col = inked.iter().map(|p| p.0).min().unwrap();
        // '1' has ink in its left column; 'm' ends in its last one.
        assert_eq!(min_col, 1);
        assert_eq!(max_col, 1 + w - 1);
        assert!(inked.iter().all(|&(_, r)| (1..11).contains(&r)));
    }
}
