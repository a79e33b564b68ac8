//! The BiNI least-squares problem on the masked pixels: unknown layout,
//! neighbour structure, the four scaled one-sided difference equations per
//! pixel, their bilateral weights and the energy.
//!
//! Unknowns are the masked pixels in raster order, stored with one guard
//! element at each end (index 0 and n + 1 are always zero) so that the left
//! and right neighbours of pixel `i` are simply `i - 1` and `i + 1`.

use rayon::prelude::*;
use relief_geom::{Mask, NormalMap, Projection};

/// No neighbour.
pub(crate) const NONE: u32 = u32::MAX;

/// A run of consecutive unknowns in one image row whose up and down
/// neighbours (if any) sit at a constant index offset.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Segment {
    /// First unknown (guarded index).
    pub start: u32,
    /// One past the last unknown (guarded index).
    pub end: u32,
    /// `i - up` for every pixel of the run, or 0 when none has an up neighbour.
    pub up_offset: u32,
    /// `down - i` for every pixel of the run, or 0 when none has a down neighbour.
    pub down_offset: u32,
}

/// The per-pixel equations of BiNI (reference facts in
/// `shared/reference/bini-upstream.md`, BiNI paper Eqs. 3-9).
pub(crate) struct Problem {
    /// Unknowns and their neighbours (also reachable through `Deref`).
    pub graph: GridGraph,
    /// Scale of the vertical equations (the facing component, perspective:
    /// `uu*G + vv*R - fy*B`), per unknown (guarded).
    pub nz_v: Vec<f64>,
    /// Scale of the horizontal equations (perspective: `uu*G + vv*R - fx*B`).
    pub nz_h: Vec<f64>,
    /// Right-hand side of the vertical equations (`-G`).
    pub b_v: Vec<f64>,
    /// Right-hand side of the horizontal equations (`-R`).
    pub b_h: Vec<f64>,
}

impl std::ops::Deref for Problem {
    type Target = GridGraph;
    fn deref(&self) -> &GridGraph {
        &self.graph
    }
}

impl Problem {
    /// Builds the equations. `normals` are camera-frame vectors; the reference
    /// works with the OpenGL components R = x, G = -y, B = -z (exact negations).
    pub fn new(normals: &NormalMap, mask: &Mask, projection: &Projection) -> Self {
        let (w, h) = normals.size();
        let graph = GridGraph::new(w, h, mask.as_slice());
        let n = graph.n;
        let mut nz_v = vec![0.0; n + 2];
        let mut nz_h = vec![0.0; n + 2];
        let mut b_v = vec![0.0; n + 2];
        let mut b_h = vec![0.0; n + 2];
        for (k, &p) in graph.pixel.iter().enumerate() {
            let i = k + 1;
            let p = p as usize;
            let (col, row) = (p % w, p / w);
            let n_cam = normals.as_slice()[p];
            let (r, g, b) = (n_cam[0], -n_cam[1], -n_cam[2]);
            b_v[i] = -g;
            b_h[i] = -r;
            match projection {
                Projection::Orthographic { .. } => {
                    nz_v[i] = -b;
                    nz_h[i] = -b;
                }
                Projection::Perspective(k) => {
                    let uu = k.cy - row as f64;
                    let vv = col as f64 - k.cx;
                    nz_v[i] = uu * g + vv * r + k.fy * (-b);
                    nz_h[i] = uu * g + vv * r + k.fx * (-b);
                }
            }
        }
        Self {
            graph,
            nz_v,
            nz_h,
            b_v,
            b_h,
        }
    }

    /// `0.5 * b'b`: the energy at z = 0 with all weights 0.5.
    pub fn initial_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 1..=self.n {
            e += 2.0 * self.b_v[i] * self.b_v[i] + 2.0 * self.b_h[i] * self.b_h[i];
        }
        0.5 * e
    }
}

/// Pixels per chunk of the parallel per-pixel passes (reweighting and
/// assembly); fixed, so sums do not depend on the thread count.
pub(crate) const PASS_CHUNK: usize = 4096;

/// Recomputes the bilateral weights from `z` and returns the new energy.
///
/// Weights of the "up" and "right" equations (the "down" and "left" ones get
/// one minus these): `w_u = sigmoid_k(down^2 - up^2)`,
/// `w_v = sigmoid_k(left^2 - right^2)` on the scaled differences `A z` (zero
/// where the neighbour is missing). The energy is `sum w (A z - b)^2` over all
/// four equations of every pixel with the new weights, including those whose
/// neighbour is missing (there `A z = 0`), as the reference counts them.
pub(crate) fn reweight(p: &Problem, z: &[f64], k: f64, w_u: &mut [f64], w_v: &mut [f64]) -> f64 {
    let n = p.n;
    let partials: Vec<f64> = w_u[1..=n]
        .par_chunks_mut(PASS_CHUNK)
        .zip(w_v[1..=n].par_chunks_mut(PASS_CHUNK))
        .enumerate()
        .map(|(c, (wu, wv))| {
            let base = 1 + c * PASS_CHUNK;
            let mut e = 0.0;
            for j in 0..wu.len() {
                let i = base + j;
                let zi = z[i];
                let at = |q: u32| if q == NONE { zi } else { z[q as usize] };
                let up = p.nz_v[i] * (at(p.up[i]) - zi);
                let down = p.nz_v[i] * (zi - at(p.down[i]));
                let right = p.nz_h[i] * (at(p.right[i]) - zi);
                let left = p.nz_h[i] * (zi - at(p.left[i]));
                let a = sigmoid(down * down - up * up, k);
                let b = sigmoid(left * left - right * right, k);
                wu[j] = a;
                wv[j] = b;
                let (bv, bh) = (p.b_v[i], p.b_h[i]);
                let (ru, rd, rr, rl) = (up - bv, down - bv, right - bh, left - bh);
                e += a * ru * ru + (1.0 - a) * rd * rd + b * rr * rr + (1.0 - b) * rl * rl;
            }
            e
        })
        .collect();
    partials.iter().sum()
}

/// `1 / (1 + exp(-k x))`.
#[inline]
pub(crate) fn sigmoid(x: f64, k: f64) -> f64 {
    1.0 / (1.0 + (-k * x).exp())
}

pub(crate) fn build_segments(n: usize, up: &[u32], down: &[u32], right: &[u32]) -> Vec<Segment> {
    let mut segments = Vec::new();
    let mut i = 1usize;
    let offset_up = |i: usize| if up[i] == NONE { 0 } else { i as u32 - up[i] };
    let offset_down = |i: usize| {
        if down[i] == NONE {
            0
        } else {
            down[i] - i as u32
        }
    };
    while i <= n {
        let (ou, od) = (offset_up(i), offset_down(i));
        let start = i;
        // Extend while the next unknown is this one's right neighbour and the
        // offsets stay the same.
        while i < n
            && right[i] == (i + 1) as u32
            && offset_up(i + 1) == ou
            && offset_down(i + 1) == od
        {
            i += 1;
        }
        segments.push(Segment {
            start: start as u32,
            end: (i + 1) as u32,
            up_offset: ou,
            down_offset: od,
        });
        i += 1;
    }
    segments
}

/// The 4-neighbour graph of the inside pixels of a `w x h` grid, unknowns in
/// raster order (guarded layout), with the constant-offset segments.
pub(crate) struct GridGraph {
    pub n: usize,
    pub pixel: Vec<u32>,
    pub up: Vec<u32>,
    pub down: Vec<u32>,
    pub left: Vec<u32>,
    pub right: Vec<u32>,
    pub segments: Vec<Segment>,
}

impl GridGraph {
    pub fn new(w: usize, h: usize, inside: &[bool]) -> Self {
        let mut index = vec![NONE; w * h];
        let mut pixel = Vec::new();
        for (p, &is_in) in inside.iter().enumerate() {
            if is_in {
                index[p] = pixel.len() as u32 + 1;
                pixel.push(p as u32);
            }
        }
        let n = pixel.len();
        let mut up = vec![NONE; n + 2];
        let mut down = vec![NONE; n + 2];
        let mut left = vec![NONE; n + 2];
        let mut right = vec![NONE; n + 2];
        for (k, &p) in pixel.iter().enumerate() {
            let i = k + 1;
            let p = p as usize;
            let (col, row) = (p % w, p / w);
            if row > 0 {
                up[i] = index[p - w];
            }
            if row + 1 < h {
                down[i] = index[p + w];
            }
            if col > 0 {
                left[i] = index[p - 1];
            }
            if col + 1 < w {
                right[i] = index[p + 1];
            }
        }
        let segments = build_segments(n, &up, &down, &right);
        Self {
            n,
            pixel,
            up,
            down,
            left,
            right,
            segments,
        }
    }
}
