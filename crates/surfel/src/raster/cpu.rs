//! The CPU rasteriser: rayon over rows of 16 x 16 tiles, no per-pixel
//! allocation. The backward pass re-walks each pixel's list back to front,
//! recovering the transmittance by division (alpha is capped at 0.99), and
//! writes each splat-tile pair's gradient into its own slot; the slots are
//! summed per surfel in tile order, so results do not depend on threads.

use std::time::Instant;

use rayon::prelude::*;

use super::bin::{TileBins, TILE};
use super::hit::{clip_span, hit_in_row, row_setup, row_setup_unspanned};
use super::{ndc_depth, Frame, PixelGrads, RasterCounts, Rasteriser, ViewStats};
use crate::project::{project, project_backward, Splat, SplatGrad};
use crate::scene::{SceneGrad, SurfelScene};
use crate::view::View;
use crate::Real;

/// Compositing stops once the transmittance would fall below this (2DGS).
pub const MIN_TRANSMITTANCE: Real = 1e-4;

/// Per visible splat and row of its screen box, the columns `x0..x1` that
/// can contribute ([`clip_span`] of the row's span within the box). Rows are
/// solved once per view here instead of once per tile and pass (the f64
/// quadratic was 15 % of a training step on DTU scan 65).
#[derive(Clone, Debug, Default)]
struct RowSpans {
    /// `spans[start[k]..start[k + 1]]` are splat `k`'s rows `y0..y1`.
    start: Vec<usize>,
    spans: Vec<[u16; 2]>,
}

impl RowSpans {
    /// Splats per parallel block.
    const BLOCK: usize = 512;

    fn build(&mut self, splats: &[Splat]) {
        self.start.clear();
        let mut n = 0;
        for s in splats {
            self.start.push(n);
            if s.visible {
                n += s.bbox[3].saturating_sub(s.bbox[1]) as usize;
            }
        }
        self.start.push(n);
        self.spans.clear();
        self.spans.resize(n, [0, 0]);
        let mut blocks = Vec::with_capacity(splats.len().div_ceil(Self::BLOCK));
        let mut rest = &mut self.spans[..];
        for b in (0..splats.len()).step_by(Self::BLOCK) {
            let e = (b + Self::BLOCK).min(splats.len());
            let (head, tail) = rest.split_at_mut(self.start[e] - self.start[b]);
            blocks.push((&splats[b..e], head));
            rest = tail;
        }
        blocks.into_par_iter().for_each(|(block, out)| {
            let mut o = 0;
            for s in block.iter().filter(|s| s.visible) {
                let [bx0, by0, bx1, by1] = s.bbox.map(|v| v as usize);
                for y in by0..by1 {
                    let (a, b) = clip_span(row_setup(s, y as Real).span, bx0, bx1);
                    out[o] = [a as u16, b as u16];
                    o += 1;
                }
            }
        });
    }

    /// Splat `k`'s columns at row `y`, within `lo..hi`; may be empty.
    #[inline(always)]
    fn columns(&self, k: usize, y0: usize, y: usize, lo: usize, hi: usize) -> (usize, usize) {
        let [a, b] = self.spans[self.start[k] + y - y0];
        ((a as usize).max(lo), (b as usize).min(hi))
    }
}

/// Asks for the cache line at `p` ahead of its use: a tile list visits its
/// splats in depth order, so each entry's splat and row spans are a cache
/// miss that the long per-entry loop leaves the CPU no chance to overlap.
#[inline(always)]
fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint; it reads nothing and cannot fault.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((p as *const T).cast::<i8>());
        _mm_prefetch::<_MM_HINT_T0>((p as *const T).cast::<i8>().wrapping_add(64));
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Prefetches what the entry `pos + 2` of `list` will read first, and the
/// row spans of entry `pos + 1`.
#[inline(always)]
fn prefetch_entry(splats: &[Splat], spans: &RowSpans, list: &[u32], pos: usize, step: isize) {
    let ahead = |d: isize| {
        let q = pos as isize + d * step;
        (q >= 0 && (q as usize) < list.len()).then(|| list[q as usize] as usize)
    };
    if let Some(k) = ahead(2) {
        prefetch(&splats[k]);
        prefetch(&spans.start[k]);
    }
    if let Some(k) = ahead(1) {
        if let Some(first) = spans.spans.get(spans.start[k]) {
            prefetch(first);
        }
    }
}

/// What the backward pass needs of each pixel's forward pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PixelState {
    /// Final transmittance.
    t_final: Real,
    /// List positions before this one were walked.
    n_done: u32,
    /// List position of the median-depth surfel, or `u32::MAX`.
    median: u32,
    /// `Σ w`, `Σ w m`, `Σ w m²`.
    wsum: Real,
    m1: Real,
    m2: Real,
}

/// One tile's per-pixel compositing state (local index `(y - y0) * TILE + (x - x0)`).
#[derive(Debug)]
struct TileAcc {
    t: [Real; TILE * TILE],
    c: [[Real; 3]; TILE * TILE],
    n: [[Real; 3]; TILE * TILE],
    wsum: [Real; TILE * TILE],
    zsum: [Real; TILE * TILE],
    m1: [Real; TILE * TILE],
    m2: [Real; TILE * TILE],
    d: [Real; TILE * TILE],
    zmed: [Real; TILE * TILE],
    median: [u32; TILE * TILE],
    done: [u32; TILE * TILE],
}

impl Default for TileAcc {
    fn default() -> Self {
        Self {
            t: [1.0; TILE * TILE],
            c: [[0.0; 3]; TILE * TILE],
            n: [[0.0; 3]; TILE * TILE],
            wsum: [0.0; TILE * TILE],
            zsum: [0.0; TILE * TILE],
            m1: [0.0; TILE * TILE],
            m2: [0.0; TILE * TILE],
            d: [0.0; TILE * TILE],
            zmed: [0.0; TILE * TILE],
            median: [u32::MAX; TILE * TILE],
            done: [u32::MAX; TILE * TILE],
        }
    }
}

/// Composites one tile front to back, splat by splat over the pixels of
/// its screen box (each pixel sees its splats in list order, as a
/// per-pixel loop would); returns the splat-pixel evaluations.
fn composite_tile(
    splats: &[Splat],
    spans: &RowSpans,
    list: &[u32],
    [x0, y0, x1, y1]: [usize; 4],
    a: &mut TileAcc,
) -> u64 {
    *a = TileAcc::default();
    let mut active = (x1 - x0) * (y1 - y0);
    let mut evals = 0u64;
    for (pos, &k) in list.iter().enumerate() {
        prefetch_entry(splats, spans, list, pos, 1);
        let s = &splats[k as usize];
        let [bx0, by0, bx1, by1] = s.bbox.map(|v| v as usize);
        let (rx0, rx1) = (bx0.max(x0), bx1.min(x1));
        let (ry0, ry1) = (by0.max(y0), by1.min(y1));
        for y in ry0..ry1 {
            let (cx0, cx1) = spans.columns(k as usize, by0, y, rx0, rx1);
            if cx0 >= cx1 {
                continue;
            }
            let row = row_setup_unspanned(s, y as Real);
            for x in cx0..cx1 {
                let l = (y - y0) * TILE + (x - x0);
                if a.done[l] != u32::MAX {
                    continue;
                }
                evals += 1;
                let Some(hv) = hit_in_row(s, &row, x as Real) else {
                    continue;
                };
                let t = a.t[l];
                let t_next = t * (1.0 - hv.alpha);
                if t_next < MIN_TRANSMITTANCE {
                    a.done[l] = pos as u32;
                    active -= 1;
                    continue;
                }
                let wi = hv.alpha * t;
                let (m, _) = ndc_depth(hv.z);
                a.d[l] += wi * (m * m * a.wsum[l] + a.m2[l] - 2.0 * m * a.m1[l]);
                a.wsum[l] += wi;
                a.m1[l] += wi * m;
                a.m2[l] += wi * m * m;
                a.zsum[l] += wi * hv.z;
                for ch in 0..3 {
                    a.c[l][ch] += wi * s.colour[ch];
                    a.n[l][ch] += wi * s.normal[ch];
                }
                if t > 0.5 {
                    a.median[l] = pos as u32;
                    a.zmed[l] = hv.z;
                }
                a.t[l] = t_next;
            }
        }
        if active == 0 {
            break;
        }
    }
    for v in a.done.iter_mut() {
        if *v == u32::MAX {
            *v = list.len() as u32;
        }
    }
    evals
}

/// One tile's per-pixel state for the backward pass.
struct TileBack {
    st: [PixelState; TILE * TILE],
    d_c: [[Real; 3]; TILE * TILE],
    d_n: [[Real; 3]; TILE * TILE],
    d_a: [Real; TILE * TILE],
    d_d: [Real; TILE * TILE],
    d_dist: [Real; TILE * TILE],
    d_med: [Real; TILE * TILE],
    behind: [Real; TILE * TILE],
    t_after: [Real; TILE * TILE],
}

impl Default for TileBack {
    fn default() -> Self {
        Self {
            st: [PixelState::default(); TILE * TILE],
            d_c: [[0.0; 3]; TILE * TILE],
            d_n: [[0.0; 3]; TILE * TILE],
            d_a: [0.0; TILE * TILE],
            d_d: [0.0; TILE * TILE],
            d_dist: [0.0; TILE * TILE],
            d_med: [0.0; TILE * TILE],
            behind: [0.0; TILE * TILE],
            t_after: [0.0; TILE * TILE],
        }
    }
}

/// The backward pass of one tile, splat by splat back to front over the
/// pixels of each screen box; splat `pos`'s gradient goes to `out[pos]`.
fn backward_tile(
    splats: &[Splat],
    spans: &RowSpans,
    list: &[u32],
    [x0, y0, x1, y1]: [usize; 4],
    p: &mut TileBack,
    out: &mut [SplatGrad],
) {
    for pos in (0..list.len()).rev() {
        prefetch_entry(splats, spans, list, pos, -1);
        let k = list[pos] as usize;
        let s = &splats[k];
        let [bx0, by0, bx1, by1] = s.bbox.map(|v| v as usize);
        let (rx0, rx1) = (bx0.max(x0), bx1.min(x1));
        let (ry0, ry1) = (by0.max(y0), by1.min(y1));
        let mut acc = SplatGrad::default();
        let t = &s.t;
        for y in ry0..ry1 {
            let (cx0, cx1) = spans.columns(k, by0, y, rx0, rx1);
            if cx0 >= cx1 {
                continue;
            }
            let yf = y as Real;
            let row = row_setup_unspanned(s, yf);
            for x in cx0..cx1 {
                let l = (y - y0) * TILE + (x - x0);
                let st = p.st[l];
                if pos as u32 >= st.n_done {
                    continue;
                }
                let xf = x as Real;
                let Some(hv) = hit_in_row(s, &row, xf) else {
                    continue;
                };
                let d_c = p.d_c[l];
                let d_n = p.d_n[l];
                let d_d = p.d_d[l];
                let d_dist = p.d_dist[l];
                let a = hv.alpha;
                let t_i = p.t_after[l] / (1.0 - a);
                p.t_after[l] = t_i;
                let wi = a * t_i;
                let (m, dm_dz) = ndc_depth(hv.z);
                let gw = m * m * st.wsum - 2.0 * m * st.m1 + st.m2;
                let f_eff = d_c[0] * s.colour[0]
                    + d_c[1] * s.colour[1]
                    + d_c[2] * s.colour[2]
                    + p.d_a[l]
                    + d_d * hv.z
                    + d_n[0] * s.normal[0]
                    + d_n[1] * s.normal[1]
                    + d_n[2] * s.normal[2]
                    + d_dist * gw;
                let behind = p.behind[l];
                let d_alpha = t_i * (f_eff - behind);
                p.behind[l] = a * f_eff + (1.0 - a) * behind;
                for ch in 0..3 {
                    acc.colour[ch] += wi * d_c[ch];
                    acc.normal[ch] += wi * d_n[ch];
                }
                let mut dz = wi * d_d + d_dist * 2.0 * wi * (m * st.wsum - st.m1) * dm_dz;
                if pos as u32 == st.median {
                    dz += p.d_med[l];
                }
                let mut d_rho = 0.0;
                if !hv.capped {
                    acc.opacity += d_alpha * hv.g;
                    d_rho = -0.5 * a * d_alpha;
                }
                // z = u T_w0 + v T_w1 + T_w2 on both branches.
                let mut du = dz * t[2][0];
                let mut dv = dz * t[2][1];
                acc.t[2][0] += dz * hv.u;
                acc.t[2][1] += dz * hv.v;
                acc.t[2][2] += dz;
                if hv.disk {
                    du += d_rho * 2.0 * hv.u;
                    dv += d_rho * 2.0 * hv.v;
                } else {
                    let inv = 1.0 / t[2][2];
                    let (xc, yc) = (s.centre_px[0], s.centre_px[1]);
                    let dxc = d_rho * 4.0 * (xc - xf);
                    let dyc = d_rho * 4.0 * (yc - yf);
                    acc.t[0][2] += dxc * inv;
                    acc.t[1][2] += dyc * inv;
                    acc.t[2][2] -= (dxc * xc + dyc * yc) * inv;
                }
                let inv = 1.0 / hv.q2;
                let dq = [du * inv, dv * inv, -(du * hv.u + dv * hv.v) * inv];
                // q = h_x × h_y.
                let (hx, hy) = (hv.hx, hv.hy);
                let dhx = [
                    hy[1] * dq[2] - hy[2] * dq[1],
                    hy[2] * dq[0] - hy[0] * dq[2],
                    hy[0] * dq[1] - hy[1] * dq[0],
                ];
                let dhy = [
                    dq[1] * hx[2] - dq[2] * hx[1],
                    dq[2] * hx[0] - dq[0] * hx[2],
                    dq[0] * hx[1] - dq[1] * hx[0],
                ];
                for j in 0..3 {
                    acc.t[0][j] -= dhx[j];
                    acc.t[1][j] -= dhy[j];
                    acc.t[2][j] += xf * dhx[j] + yf * dhy[j];
                }
                acc.centre_stat[0] -= dhx[2];
                acc.centre_stat[1] -= dhy[2];
            }
        }
        out[pos] = acc;
    }
}

/// The CPU [`Rasteriser`]; holds its buffers between calls.
#[derive(Debug, Default)]
pub struct CpuRasteriser {
    splats: Vec<Splat>,
    spans: RowSpans,
    /// Per tile, the forward pass's staging accumulator.
    tiles: Vec<Box<TileAcc>>,
    bins: TileBins,
    frame: Frame,
    state: Vec<PixelState>,
    entry_grads: Vec<SplatGrad>,
    splat_grads: Vec<SplatGrad>,
    sh_degree: usize,
    background: [Real; 3],
    counts: RasterCounts,
}

impl CpuRasteriser {
    /// A rasteriser with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The splats of the last forward pass.
    pub fn splats(&self) -> &[Splat] {
        &self.splats
    }

    /// The tile lists of the last forward pass.
    pub fn bins(&self) -> &TileBins {
        &self.bins
    }
}

impl Rasteriser for CpuRasteriser {
    fn forward(
        &mut self,
        scene: &SurfelScene,
        view: &View,
        sh_degree: usize,
        background: [Real; 3],
    ) -> &Frame {
        let start = Instant::now();
        self.sh_degree = sh_degree;
        self.background = background;
        project(scene, view, sh_degree, &mut self.splats);
        let (w, h) = (view.width, view.height);
        self.bins.build(&self.splats, w, h);
        self.spans.build(&self.splats);
        let projected = Instant::now();
        self.frame.reset(w, h);
        self.state.clear();
        self.state.resize(w * h, PixelState::default());
        let splats = &self.splats;
        let spans = &self.spans;
        let bins = &self.bins;
        let n_tiles = bins.tiles_x * bins.tiles_y;
        // Tiles in parallel (a tile row is too coarse a unit on few cores:
        // the rows through the object hold most of the work), each into its
        // own staging accumulator, then scattered into the frame by rows.
        self.tiles.resize_with(n_tiles, Box::default);
        let tile_box = |t: usize| {
            let (tx, ty) = (t % bins.tiles_x, t / bins.tiles_x);
            [
                tx * TILE,
                ty * TILE,
                ((tx + 1) * TILE).min(w),
                ((ty + 1) * TILE).min(h),
            ]
        };
        let evaluations: u64 = self.tiles[..n_tiles]
            .par_iter_mut()
            .enumerate()
            .map(|(t, acc)| composite_tile(splats, spans, bins.tile(t), tile_box(t), acc))
            .sum();
        let rows = TILE * w;
        let tiles = &self.tiles;
        let f = &mut self.frame;
        (
            f.rgb.par_chunks_mut(rows),
            f.alpha.par_chunks_mut(rows),
            f.depth_sum.par_chunks_mut(rows),
            f.depth_median.par_chunks_mut(rows),
            f.normal.par_chunks_mut(rows),
            f.distortion.par_chunks_mut(rows),
            self.state.par_chunks_mut(rows),
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(ty, (rgb, alpha, dsum, dmed, normal, dist, state))| {
                for tx in 0..bins.tiles_x {
                    let t = ty * bins.tiles_x + tx;
                    let acc = &tiles[t];
                    let [x0, y0, x1, y1] = tile_box(t);
                    for y in y0..y1 {
                        for x in x0..x1 {
                            let l = (y - y0) * TILE + (x - x0);
                            let i = (y - y0) * w + x;
                            let t = acc.t[l];
                            rgb[i] = [0, 1, 2].map(|ch| acc.c[l][ch] + t * background[ch]);
                            alpha[i] = acc.wsum[l];
                            dsum[i] = acc.zsum[l];
                            dmed[i] = acc.zmed[l];
                            normal[i] = acc.n[l];
                            dist[i] = acc.d[l];
                            state[i] = PixelState {
                                t_final: t,
                                n_done: acc.done[l],
                                median: acc.median[l],
                                wsum: acc.wsum[l],
                                m1: acc.m1[l],
                                m2: acc.m2[l],
                            };
                        }
                    }
                }
            });
        self.counts = RasterCounts {
            visible: self.splats.iter().filter(|s| s.visible).count(),
            tile_entries: self.bins.entries.len(),
            evaluations,
            seconds_project: (projected - start).as_secs_f64(),
            seconds_forward: projected.elapsed().as_secs_f64(),
            seconds_backward: 0.0,
        };
        &self.frame
    }

    fn backward(
        &mut self,
        scene: &SurfelScene,
        view: &View,
        g: &PixelGrads,
        grad: &mut SceneGrad,
        stats: &mut ViewStats,
    ) {
        let start = Instant::now();
        let (w, h) = (view.width, view.height);
        assert_eq!(
            self.frame.width * self.frame.height,
            w * h,
            "backward after forward of the same view"
        );
        assert_eq!(
            self.splats.len(),
            scene.len(),
            "backward of the scene that was rendered"
        );
        assert_eq!(g.rgb.len(), w * h, "pixel gradients of the view's size");
        let bins = &self.bins;
        self.entry_grads.clear();
        self.entry_grads
            .resize(bins.entries.len(), SplatGrad::default());
        // Each tile's slots, contiguous.
        let n_tiles = bins.tiles_x * bins.tiles_y;
        let mut chunks = Vec::with_capacity(n_tiles);
        let mut rest = &mut self.entry_grads[..];
        for t in 0..n_tiles {
            let (head, tail) = rest.split_at_mut(bins.offsets[t + 1] - bins.offsets[t]);
            chunks.push(head);
            rest = tail;
        }
        let splats = &self.splats;
        let spans = &self.spans;
        let state = &self.state;
        let bg = self.background;
        chunks.par_iter_mut().enumerate().for_each_init(
            Box::<TileBack>::default,
            |px, (t_id, local)| {
                let (tx, ty) = (t_id % bins.tiles_x, t_id / bins.tiles_x);
                let (x0, x1) = (tx * TILE, ((tx + 1) * TILE).min(w));
                let (y0, y1) = (ty * TILE, ((ty + 1) * TILE).min(h));
                for y in y0..y1 {
                    for x in x0..x1 {
                        let l = (y - y0) * TILE + (x - x0);
                        let i = y * w + x;
                        let st = state[i];
                        px.st[l] = st;
                        px.d_c[l] = g.rgb[i];
                        px.d_n[l] = g.normal[i];
                        px.d_a[l] = g.alpha[i];
                        px.d_d[l] = g.depth_sum[i];
                        px.d_dist[l] = g.distortion[i];
                        px.d_med[l] = g.depth_median[i];
                        px.behind[l] =
                            g.rgb[i][0] * bg[0] + g.rgb[i][1] * bg[1] + g.rgb[i][2] * bg[2];
                        px.t_after[l] = st.t_final;
                    }
                }
                backward_tile(splats, spans, bins.tile(t_id), [x0, y0, x1, y1], px, local);
            },
        );
        self.splat_grads.clear();
        self.splat_grads.resize(scene.len(), SplatGrad::default());
        for (e, &k) in bins.entries.iter().enumerate() {
            self.splat_grads[k as usize].add(&self.entry_grads[e]);
        }
        stats.visible.clear();
        stats.centre_grad_ndc.clear();
        stats.radius_px.clear();
        for (s, sg) in self.splats.iter().zip(&self.splat_grads) {
            stats.visible.push(s.visible);
            let gx = sg.centre_stat[0] * s.depth * w as Real * 0.5;
            let gy = sg.centre_stat[1] * s.depth * h as Real * 0.5;
            stats.centre_grad_ndc.push((gx * gx + gy * gy).sqrt());
            let [x0, y0, x1, y1] = s.bbox;
            stats
                .radius_px
                .push(0.5 * (x1.saturating_sub(x0).max(y1.saturating_sub(y0))) as Real);
        }
        project_backward(
            scene,
            view,
            self.sh_degree,
            &self.splats,
            &self.splat_grads,
            grad,
        );
        self.counts.seconds_backward = start.elapsed().as_secs_f64();
    }

    fn counts(&self) -> RasterCounts {
        self.counts
    }
}
