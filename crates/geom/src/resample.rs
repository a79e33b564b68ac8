//! Resampling images on the pixel grid: box filters for integer
//! downscales (colour images, masks, normal maps) and bilinear resizing of
//! normal maps, with pixel centres aligned and undefined pixels kept
//! undefined.

use crate::{norm3, Grid, Mask, NormalMap};

/// Below this length a resized or averaged vector has no direction (NaN).
const MIN_LENGTH: f64 = 1e-6;

/// `v` scaled to unit length, or NaN when it is not finite or (nearly) zero.
pub fn unit_or_nan(v: [f64; 3]) -> [f64; 3] {
    let n = norm3(v);
    if n.is_finite() && n > MIN_LENGTH {
        v.map(|c| c / n)
    } else {
        [f64::NAN; 3]
    }
}

/// An image box-filtered by `f >= 1`: each output pixel the mean of an
/// `f x f` block, trailing rows and columns dropped (`width / f` by
/// `height / f`).
///
/// # Panics
/// If `f` is 0.
pub fn box_downscale_rgb(img: &Grid<[f64; 3]>, f: usize) -> Grid<[f64; 3]> {
    let n = (f * f) as f64;
    Grid::from_fn(img.width() / f, img.height() / f, |c, r| {
        let mut sum = [0.0; 3];
        for y in f * r..f * r + f {
            for x in f * c..f * c + f {
                let v = img.at(x, y);
                for k in 0..3 {
                    sum[k] += v[k];
                }
            }
        }
        sum.map(|s| s / n)
    })
}

/// A mask downscaled by `f >= 1`: an output pixel is inside when more than
/// half of its `f x f` block is, trailing rows and columns dropped.
///
/// # Panics
/// If `f` is 0.
pub fn majority_downscale(mask: &Mask, f: usize) -> Mask {
    Grid::from_fn(mask.width() / f, mask.height() / f, |c, r| {
        let inside = (f * r..f * r + f)
            .flat_map(|y| (f * c..f * c + f).map(move |x| (x, y)))
            .filter(|&(x, y)| mask.at(x, y))
            .count();
        2 * inside > f * f
    })
}

/// Resizes a normal map to `width x height` by bilinear interpolation of
/// the vectors, then renormalises.
///
/// Pixel centres are aligned (output pixel `c` samples input column
/// `(c + 0.5) · w_in / width - 0.5`, clamped to the map), so a map resized
/// to its own size is only renormalised. An output pixel is NaN where any
/// input pixel it interpolates with a non-zero weight is NaN (or not
/// finite), and where the interpolated vector is (nearly) zero; priors are
/// never invented at the edge of a masked region. Downsizing by more than 2
/// skips input pixels (bilinear, not an area filter); an empty input map
/// gives an all-NaN output.
pub fn resize_normal_map(map: &NormalMap, width: usize, height: usize) -> NormalMap {
    let (w, h) = map.size();
    if w == 0 || h == 0 {
        return Grid::filled(width, height, [f64::NAN; 3]);
    }
    // Source coordinate, lower tap, upper tap and the upper tap's weight.
    let taps = |n_in: usize, n_out: usize, i: usize| {
        let s = ((i as f64 + 0.5) * n_in as f64 / n_out as f64 - 0.5).clamp(0.0, (n_in - 1) as f64);
        let lo = s.floor() as usize;
        (lo, (lo + 1).min(n_in - 1), s - lo as f64)
    };
    let cols: Vec<_> = (0..width).map(|c| taps(w, width, c)).collect();
    let rows: Vec<_> = (0..height).map(|r| taps(h, height, r)).collect();
    Grid::from_fn(width, height, |c, r| {
        let (x0, x1, tx) = cols[c];
        let (y0, y1, ty) = rows[r];
        let mut sum = [0.0; 3];
        for (x, y, weight) in [
            (x0, y0, (1.0 - tx) * (1.0 - ty)),
            (x1, y0, tx * (1.0 - ty)),
            (x0, y1, (1.0 - tx) * ty),
            (x1, y1, tx * ty),
        ] {
            if weight == 0.0 {
                continue;
            }
            let v = map.at(x, y);
            if !v.iter().all(|c| c.is_finite()) {
                return [f64::NAN; 3];
            }
            for k in 0..3 {
                sum[k] += weight * v[k];
            }
        }
        unit_or_nan(sum)
    })
}

/// A normal map box-filtered by `f` (each output pixel the mean of an
/// `f x f` block, trailing rows and columns dropped, as the DTU images are),
/// renormalised; NaN where any pixel of the block is not finite.
pub fn box_downscale_normals(map: &NormalMap, f: usize) -> NormalMap {
    if f <= 1 {
        return map.clone();
    }
    Grid::from_fn(map.width() / f, map.height() / f, |c, r| {
        let mut sum = [0.0; 3];
        for y in f * r..f * r + f {
            for x in f * c..f * c + f {
                let v = map.at(x, y);
                if !v.iter().all(|c| c.is_finite()) {
                    return [f64::NAN; 3];
                }
                for k in 0..3 {
                    sum[k] += v[k];
                }
            }
        }
        unit_or_nan(sum)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
    }

    fn is_nan(v: [f64; 3]) -> bool {
        v.iter().all(|c| c.is_nan())
    }

    /// A smooth field of unit normals facing the camera (-z).
    fn field(w: usize, h: usize) -> NormalMap {
        Grid::from_fn(w, h, |c, r| {
            let (x, y) = (c as f64 / w as f64 - 0.5, r as f64 / h as f64 - 0.5);
            unit_or_nan([0.6 * x, -0.4 * y, -1.0])
        })
    }

    #[test]
    fn box_downscale_of_colour_and_masks() {
        let img = Grid::from_fn(5, 4, |c, r| [c as f64, r as f64, (c * r) as f64]);
        let half = box_downscale_rgb(&img, 2);
        assert_eq!(half.size(), (2, 2));
        // Block (2..4, 2..4): mean col 2.5, row 2.5, mean of c*r = (4+6+6+9)/4.
        assert_eq!(half.at(1, 1), [2.5, 2.5, 6.25]);
        let mask = Mask::from_fn(4, 2, |c, r| c == 0 || (c == 2 && r == 0) || c == 3);
        // Blocks: {0,1}: 2 of 4 inside (not more than half); {2,3}: 3 of 4.
        let m = majority_downscale(&mask, 2);
        assert_eq!(m.as_slice(), &[false, true]);
        assert_eq!(majority_downscale(&mask, 1), mask);
    }

    #[test]
    fn resize_same_size_upsample_and_nan() {
        let m = field(8, 6);
        let same = resize_normal_map(&m, 8, 6);
        for (a, b) in same.as_slice().iter().zip(m.as_slice()) {
            assert!(close(*a, *b, 1e-15));
        }
        // Doubling: every output pixel lies between its neighbours, unit length.
        let big = resize_normal_map(&m, 16, 12);
        for v in big.as_slice() {
            assert!((norm3(*v) - 1.0).abs() < 1e-12);
        }
        // Pixel-centre alignment: output (1, 1) samples input (0.25, 0.25).
        let want = unit_or_nan(
            [
                (0, 0, 0.5625),
                (1, 0, 0.1875),
                (0, 1, 0.1875),
                (1, 1, 0.0625),
            ]
            .iter()
            .fold([0.0; 3], |s, &(x, y, wt)| {
                let v = m.at(x, y);
                [s[0] + wt * v[0], s[1] + wt * v[1], s[2] + wt * v[2]]
            }),
        );
        assert!(close(big.at(1, 1), want, 1e-12));
        // Corners clamp to the corner pixel.
        assert!(close(big.at(0, 0), m.at(0, 0), 1e-12));
        // A NaN pixel blanks the outputs that interpolate it, no others.
        let mut holed = m.clone();
        holed.set(3, 2, [f64::NAN; 3]);
        let out = resize_normal_map(&holed, 16, 12);
        for r in 0..12 {
            for c in 0..16 {
                let near = (5..=8).contains(&c) && (3..=6).contains(&r);
                assert_eq!(is_nan(out.at(c, r)), near, "({c}, {r})");
            }
        }
        // Opposite vectors cancel: NaN, not an arbitrary direction.
        let flip = Grid::from_fn(2, 1, |c, _| [0.0, 0.0, if c == 0 { 1.0 } else { -1.0 }]);
        assert!(is_nan(resize_normal_map(&flip, 1, 1).at(0, 0)));
        let empty: NormalMap = Grid::filled(0, 0, [0.0; 3]);
        assert!(is_nan(resize_normal_map(&empty, 2, 2).at(1, 1)));
    }

    #[test]
    fn box_downscale_means_blocks_and_keeps_nan() {
        let mut m = field(6, 4);
        let half = box_downscale_normals(&m, 2);
        assert_eq!(half.size(), (3, 2));
        let sum = [(2, 2), (3, 2), (2, 3), (3, 3)]
            .iter()
            .fold([0.0; 3], |s, &(x, y)| {
                let v = m.at(x, y);
                [s[0] + v[0], s[1] + v[1], s[2] + v[2]]
            });
        assert!(close(half.at(1, 1), unit_or_nan(sum), 1e-15));
        m.set(5, 0, [f64::NAN; 3]);
        let half = box_downscale_normals(&m, 2);
        assert!(is_nan(half.at(2, 0)) && !is_nan(half.at(2, 1)) && !is_nan(half.at(1, 0)));
    }
}
