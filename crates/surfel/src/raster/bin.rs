//! Tile binning: every visible splat is listed in each 16 x 16 tile its
//! screen box touches, each tile's list sorted front to back by the depth
//! of the splats' centres (ties by index, so the order never depends on
//! threads).

use rayon::prelude::*;

use crate::project::Splat;

/// Tile side, pixels (2DGS's 16 x 16 blocks).
pub const TILE: usize = 16;

/// Per-tile lists of splat indices, flat.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TileBins {
    /// Tiles per row.
    pub tiles_x: usize,
    /// Tile rows.
    pub tiles_y: usize,
    /// `entries[offsets[t]..offsets[t + 1]]` are tile `t`'s splats
    /// (tiles row-major), front to back.
    pub offsets: Vec<usize>,
    /// Splat indices.
    pub entries: Vec<u32>,
}

impl TileBins {
    /// Bins `splats` for a `width x height` image, reusing the storage.
    pub fn build(&mut self, splats: &[Splat], width: usize, height: usize) {
        self.tiles_x = width.div_ceil(TILE);
        self.tiles_y = height.div_ceil(TILE);
        let n_tiles = self.tiles_x * self.tiles_y;
        let range = |s: &Splat| {
            let [x0, y0, x1, y1] = s.bbox.map(|v| v as usize);
            (
                x0 / TILE,
                y0 / TILE,
                (x1 - 1) / TILE + 1,
                (y1 - 1) / TILE + 1,
            )
        };
        self.offsets.clear();
        self.offsets.resize(n_tiles + 1, 0);
        for s in splats.iter().filter(|s| s.visible) {
            let (tx0, ty0, tx1, ty1) = range(s);
            for ty in ty0..ty1 {
                for tx in tx0..tx1 {
                    self.offsets[ty * self.tiles_x + tx + 1] += 1;
                }
            }
        }
        for t in 0..n_tiles {
            self.offsets[t + 1] += self.offsets[t];
        }
        self.entries.clear();
        self.entries.resize(self.offsets[n_tiles], 0);
        let mut fill: Vec<usize> = self.offsets[..n_tiles].to_vec();
        for (k, s) in splats.iter().enumerate().filter(|(_, s)| s.visible) {
            let (tx0, ty0, tx1, ty1) = range(s);
            for ty in ty0..ty1 {
                for tx in tx0..tx1 {
                    let t = ty * self.tiles_x + tx;
                    self.entries[fill[t]] = k as u32;
                    fill[t] += 1;
                }
            }
        }
        let mut lists = Vec::with_capacity(n_tiles);
        let mut rest = &mut self.entries[..];
        for t in 0..n_tiles {
            let (head, tail) = rest.split_at_mut(self.offsets[t + 1] - self.offsets[t]);
            lists.push(head);
            rest = tail;
        }
        lists.par_iter_mut().for_each(|list| {
            list.sort_unstable_by(|&a, &b| {
                splats[a as usize]
                    .depth
                    .total_cmp(&splats[b as usize].depth)
                    .then(a.cmp(&b))
            })
        });
    }

    /// Tile `t`'s splats, front to back.
    pub fn tile(&self, t: usize) -> &[u32] {
        &self.entries[self.offsets[t]..self.offsets[t + 1]]
    }
}
