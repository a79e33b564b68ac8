//! The BiNI least-squares problem on the masked pixels: unknown layout,
//! neighbour structure, the four scaled one-sided difference equations per
//! pixel, their bilateral weights and the energy.
//!
//! Unknowns are the masked pixels in raster order, stored with one guard
//! element at each end (index 0 and n + 1 are always zero) so that the left
//! and right neighbours of pixel `i` are simply `i - 1` and `i + 1`.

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
    /// Number of unknowns.
    pub n: usize,
    /// Grid index of unknown `i` (guarded index `i + 1`).
    pub pixel: Vec<u32>,
    /// Guarded neighbour indices (or [`NONE`]).
    pub up: Vec<u32>,
    pub down: Vec<u32>,
    pub left: Vec<u32>,
    pub right: Vec<u32>,
    /// Scale of the vertical equations (the facing component, perspective:
    /// `uu*G + vv*R - fy*B`), per unknown (guarded).
    pub nz_v: Vec<f64>,
    /// Scale of the horizontal equations (perspective: `uu*G + vv*R - fx*B`).
    pub nz_h: Vec<f64>,
    /// Right-hand side of the vertical equations (`-G`).
    pub b_v: Vec<f64>,
    /// Right-hand side of the horizontal equations (`-R`).
    pub b_h: Vec<f64>,
    /// Constant-offset runs covering all unknowns in order.
    pub segments: Vec<Segment>,
}

/// The four scaled differences `A z` of every pixel (zero where the
/// neighbour is missing).
pub(crate) struct Differences {
    pub up: Vec<f64>,
    pub down: Vec<f64>,
    pub right: Vec<f64>,
    pub left: Vec<f64>,
}

impl Problem {
    /// Builds the equations. `normals` are camera-frame vectors; the reference
    /// works with the OpenGL components R = x, G = -y, B = -z (exact negations).
    pub fn new(normals: &NormalMap, mask: &Mask, projection: &Projection) -> Self {
        let (w, h) = normals.size();
        let GridGraph {
            n,
            pixel,
            up,
            down,
            left,
            right,
            segments,
        } = GridGraph::new(w, h, mask.as_slice());
        let guarded = |v: f64| {
            let mut a = vec![0.0; n + 2];
            a[0] = v;
            a
        };
        let mut nz_v = guarded(0.0);
        let mut nz_h = guarded(0.0);
        let mut b_v = guarded(0.0);
        let mut b_h = guarded(0.0);
        for (k, &p) in pixel.iter().enumerate() {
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
            n,
            pixel,
            up,
            down,
            left,
            right,
            nz_v,
            nz_h,
            b_v,
            b_h,
            segments,
        }
    }

    /// The four scaled differences of `z` (guarded layout).
    pub fn differences(&self, z: &[f64], out: &mut Differences) {
        for i in 1..=self.n {
            let zi = z[i];
            let at = |j: u32| if j == NONE { zi } else { z[j as usize] };
            out.up[i] = self.nz_v[i] * (at(self.up[i]) - zi);
            out.down[i] = self.nz_v[i] * (zi - at(self.down[i]));
            out.right[i] = self.nz_h[i] * (at(self.right[i]) - zi);
            out.left[i] = self.nz_h[i] * (zi - at(self.left[i]));
        }
    }

    /// Zeroed difference buffers.
    pub fn new_differences(&self) -> Differences {
        Differences {
            up: vec![0.0; self.n + 2],
            down: vec![0.0; self.n + 2],
            right: vec![0.0; self.n + 2],
            left: vec![0.0; self.n + 2],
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

/// Bilateral weights of the "up" and "right" equations (the "down" and
/// "left" ones get one minus these): `w_u = sigmoid_k(down^2 - up^2)`,
/// `w_v = sigmoid_k(left^2 - right^2)` on the scaled differences.
pub(crate) fn update_weights(d: &Differences, k: f64, w_u: &mut [f64], w_v: &mut [f64], n: usize) {
    for i in 1..=n {
        w_u[i] = sigmoid(d.down[i] * d.down[i] - d.up[i] * d.up[i], k);
        w_v[i] = sigmoid(d.left[i] * d.left[i] - d.right[i] * d.right[i], k);
    }
}

/// `1 / (1 + exp(-k x))`.
#[inline]
pub(crate) fn sigmoid(x: f64, k: f64) -> f64 {
    1.0 / (1.0 + (-k * x).exp())
}

/// The weighted energy `sum w (A z - b)^2` over all four equations of every
/// pixel, including those whose neighbour is missing (there `A z = 0`), as the
/// reference counts them.
pub(crate) fn energy(p: &Problem, d: &Differences, w_u: &[f64], w_v: &[f64]) -> f64 {
    let mut e = 0.0;
    for i in 1..=p.n {
        let (bv, bh) = (p.b_v[i], p.b_h[i]);
        let ru = d.up[i] - bv;
        let rd = d.down[i] - bv;
        let rr = d.right[i] - bh;
        let rl = d.left[i] - bh;
        e += w_u[i] * ru * ru
            + (1.0 - w_u[i]) * rd * rd
            + w_v[i] * rr * rr
            + (1.0 - w_v[i]) * rl * rl;
    }
    e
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
