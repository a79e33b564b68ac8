//! Which edges between neighbouring pixels are continuous, from BiNI's
//! one-sided weight maps.

use relief_geom::Grid;

/// Default of [`GridMeshParams::min_edge_weight`](crate::GridMeshParams):
/// halfway between a smooth edge (two one-sided weights near 0.5, sum near 1)
/// and a depth jump (both near 0, sum near 0).
pub const DEFAULT_MIN_EDGE_WEIGHT: f64 = 0.5;

/// Continuity of the edges between 4-neighbouring pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeContinuity {
    /// `down.at(col, row)`: the edge between `(col, row)` and `(col, row + 1)`
    /// is continuous (`false` in the last row).
    pub down: Grid<bool>,
    /// `right.at(col, row)`: the edge between `(col, row)` and `(col + 1, row)`
    /// is continuous (`false` in the last column).
    pub right: Grid<bool>,
}

/// Edge continuity from BiNI's weight maps `w_vertical` and `w_horizontal`
/// (per pixel, in 0..1; Cao et al., ECCV 2022, eq. 13–14).
///
/// For pixel `p` with upper neighbour `q = (col, row - 1)`, the equation
/// `p`–up has weight `w_vertical(p)` and `q`–down has weight
/// `1 - w_vertical(q)`; for `p` with right neighbour `q = (col + 1, row)`,
/// `p`–right has weight `w_horizontal(p)` and `q`–left `1 - w_horizontal(q)`.
/// An edge is continuous iff the sum of its two one-sided weights is at least
/// `min_edge_weight`: on a smooth surface both are about 0.5 (sum about 1),
/// across a depth jump both tend to 0. Non-finite weights make the edge
/// discontinuous.
///
/// # Panics
/// If the weight maps differ in size.
pub fn edge_continuity(
    w_vertical: &Grid<f64>,
    w_horizontal: &Grid<f64>,
    min_edge_weight: f64,
) -> EdgeContinuity {
    assert_eq!(
        w_vertical.size(),
        w_horizontal.size(),
        "weight maps differ in size"
    );
    let (w, h) = w_vertical.size();
    let ok = |s: f64| s.is_finite() && s >= min_edge_weight;
    EdgeContinuity {
        // The lower pixel p = (col, row + 1) looks up, q = (col, row) looks down.
        down: Grid::from_fn(w, h, |col, row| {
            row + 1 < h && ok(w_vertical.at(col, row + 1) + 1.0 - w_vertical.at(col, row))
        }),
        right: Grid::from_fn(w, h, |col, row| {
            col + 1 < w && ok(w_horizontal.at(col, row) + 1.0 - w_horizontal.at(col + 1, row))
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_and_jump() {
        let half = Grid::filled(3, 2, 0.5);
        let e = edge_continuity(&half, &half, DEFAULT_MIN_EDGE_WEIGHT);
        assert!(e.right.at(0, 0) && e.right.at(1, 1) && !e.right.at(2, 0));
        assert!(e.down.at(0, 0) && !e.down.at(0, 1));
        // A jump between columns 0 and 1: w_h(0) -> 0, w_h(1) -> 1.
        let wh = Grid::from_vec(3, 2, vec![0.0, 1.0, 0.5, 0.0, 1.0, 0.5]).unwrap();
        let e = edge_continuity(&half, &wh, DEFAULT_MIN_EDGE_WEIGHT);
        assert!(!e.right.at(0, 0) && !e.right.at(0, 1));
        assert!(e.right.at(1, 0) && e.right.at(1, 1));
        // A jump between rows 0 and 1: w_v(1) (row 1 looking up) -> 0,
        // w_v(0) (row 0; its down weight is 1 - w_v) -> 1.
        let wv = Grid::from_vec(3, 2, vec![1.0, 1.0, 0.5, 0.0, 0.0, 0.5]).unwrap();
        let e = edge_continuity(&wv, &half, DEFAULT_MIN_EDGE_WEIGHT);
        assert!(!e.down.at(0, 0) && !e.down.at(1, 0) && e.down.at(2, 0));
        let nan = Grid::filled(3, 2, f64::NAN);
        assert!(!edge_continuity(&nan, &nan, 0.5).right.at(0, 0));
    }
}
