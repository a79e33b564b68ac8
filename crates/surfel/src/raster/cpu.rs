//! The CPU rasteriser: rayon over rows of 16 x 16 tiles, no per-pixel
//! allocation. The backward pass re-walks each pixel's list back to front,
//! recovering the transmittance by division (alpha is capped at 0.99), and
//! writes each splat-tile pair's gradient into its own slot; the slots are
//! summed per surfel in tile order, so results do not depend on threads.

use std::time::Instant;

use rayon::prelude::*;

use super::bin::{TileBins, TILE};
use super::hit::hit;
use super::{ndc_depth, Frame, PixelGrads, RasterCounts, Rasteriser, ViewStats};
use crate::project::{project, project_backward, Splat, SplatGrad};
use crate::scene::{SceneGrad, SurfelScene};
use crate::view::View;
use crate::Real;

/// Compositing stops once the transmittance would fall below this (2DGS).
pub const MIN_TRANSMITTANCE: Real = 1e-4;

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

/// The CPU [`Rasteriser`]; holds its buffers between calls.
#[derive(Debug, Default)]
pub struct CpuRasteriser {
    splats: Vec<Splat>,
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
        let projected = Instant::now();
        self.frame.reset(w, h);
        self.state.clear();
        self.state.resize(w * h, PixelState::default());
        let rows = TILE * w;
        let splats = &self.splats;
        let bins = &self.bins;
        let f = &mut self.frame;
        let evaluations: u64 = (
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
            .map(|(ty, (rgb, alpha, dsum, dmed, normal, dist, state))| {
                let mut evals = 0u64;
                let y_end = ((ty + 1) * TILE).min(h);
                for tx in 0..bins.tiles_x {
                    let list = bins.tile(ty * bins.tiles_x + tx);
                    let x_end = ((tx + 1) * TILE).min(w);
                    for y in ty * TILE..y_end {
                        for x in tx * TILE..x_end {
                            let i = (y - ty * TILE) * w + x;
                            let (xf, yf) = (x as Real, y as Real);
                            let mut t = 1.0;
                            let mut c = [0.0; 3];
                            let mut n = [0.0; 3];
                            let (mut wsum, mut zsum, mut m1, mut m2, mut d) =
                                (0.0, 0.0, 0.0, 0.0, 0.0);
                            let mut median = u32::MAX;
                            let mut zmed = 0.0;
                            let mut done = list.len() as u32;
                            for (pos, &k) in list.iter().enumerate() {
                                let s = &splats[k as usize];
                                let [x0, y0, x1, y1] = s.bbox;
                                if (x as u32) < x0
                                    || (x as u32) >= x1
                                    || (y as u32) < y0
                                    || (y as u32) >= y1
                                {
                                    continue;
                                }
                                evals += 1;
                                let Some(hv) = hit(s, xf, yf) else { continue };
                                let t_next = t * (1.0 - hv.alpha);
                                if t_next < MIN_TRANSMITTANCE {
                                    done = pos as u32;
                                    break;
                                }
                                let wi = hv.alpha * t;
                                let (m, _) = ndc_depth(hv.z);
                                d += wi * (m * m * wsum + m2 - 2.0 * m * m1);
                                wsum += wi;
                                m1 += wi * m;
                                m2 += wi * m * m;
                                zsum += wi * hv.z;
                                for ch in 0..3 {
                                    c[ch] += wi * s.colour[ch];
                                    n[ch] += wi * s.normal[ch];
                                }
                                if t > 0.5 {
                                    median = pos as u32;
                                    zmed = hv.z;
                                }
                                t = t_next;
                            }
                            rgb[i] = [0, 1, 2].map(|ch| c[ch] + t * background[ch]);
                            alpha[i] = wsum;
                            dsum[i] = zsum;
                            dmed[i] = zmed;
                            normal[i] = n;
                            dist[i] = d;
                            state[i] = PixelState {
                                t_final: t,
                                n_done: done,
                                median,
                                wsum,
                                m1,
                                m2,
                            };
                        }
                    }
                }
                evals
            })
            .sum();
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
        // Each tile row's slots, contiguous because tiles are row-major.
        let mut chunks = Vec::with_capacity(bins.tiles_y);
        let mut rest = &mut self.entry_grads[..];
        for ty in 0..bins.tiles_y {
            let a = bins.offsets[ty * bins.tiles_x];
            let b = bins.offsets[(ty + 1) * bins.tiles_x];
            let (head, tail) = rest.split_at_mut(b - a);
            chunks.push(head);
            rest = tail;
        }
        let splats = &self.splats;
        let state = &self.state;
        let bg = self.background;
        chunks.par_iter_mut().enumerate().for_each(|(ty, slots)| {
            let row_base = bins.offsets[ty * bins.tiles_x];
            let y_end = ((ty + 1) * TILE).min(h);
            for tx in 0..bins.tiles_x {
                let t_id = ty * bins.tiles_x + tx;
                let list = bins.tile(t_id);
                let local =
                    &mut slots[bins.offsets[t_id] - row_base..bins.offsets[t_id + 1] - row_base];
                let x_end = ((tx + 1) * TILE).min(w);
                for y in ty * TILE..y_end {
                    for x in tx * TILE..x_end {
                        let i = y * w + x;
                        let st = state[i];
                        let (xf, yf) = (x as Real, y as Real);
                        let d_c = g.rgb[i];
                        let d_a = g.alpha[i];
                        let d_d = g.depth_sum[i];
                        let d_n = g.normal[i];
                        let d_dist = g.distortion[i];
                        let d_med = g.depth_median[i];
                        // The normalised value behind the current surfel.
                        let mut behind = d_c[0] * bg[0] + d_c[1] * bg[1] + d_c[2] * bg[2];
                        let mut t_after = st.t_final;
                        for pos in (0..st.n_done as usize).rev() {
                            let s = &splats[list[pos] as usize];
                            let [x0, y0, x1, y1] = s.bbox;
                            if (x as u32) < x0
                                || (x as u32) >= x1
                                || (y as u32) < y0
                                || (y as u32) >= y1
                            {
                                continue;
                            }
                            let Some(hv) = hit(s, xf, yf) else { continue };
                            let a = hv.alpha;
                            let t_i = t_after / (1.0 - a);
                            t_after = t_i;
                            let wi = a * t_i;
                            let (m, dm_dz) = ndc_depth(hv.z);
                            let gw = m * m * st.wsum - 2.0 * m * st.m1 + st.m2;
                            let f_eff = d_c[0] * s.colour[0]
                                + d_c[1] * s.colour[1]
                                + d_c[2] * s.colour[2]
                                + d_a
                                + d_d * hv.z
                                + d_n[0] * s.normal[0]
                                + d_n[1] * s.normal[1]
                                + d_n[2] * s.normal[2]
                                + d_dist * gw;
                            let d_alpha = t_i * (f_eff - behind);
                            behind = a * f_eff + (1.0 - a) * behind;
                            let out = &mut local[pos];
                            for ch in 0..3 {
                                out.colour[ch] += wi * d_c[ch];
                                out.normal[ch] += wi * d_n[ch];
                            }
                            let mut dz =
                                wi * d_d + d_dist * 2.0 * wi * (m * st.wsum - st.m1) * dm_dz;
                            if pos as u32 == st.median {
                                dz += d_med;
                            }
                            let mut d_rho = 0.0;
                            if !hv.capped {
                                out.opacity += d_alpha * hv.g;
                                d_rho = -0.5 * a * d_alpha;
                            }
                            let t = &s.t;
                            // z = u T_w0 + v T_w1 + T_w2 on both branches.
                            let mut du = dz * t[2][0];
                            let mut dv = dz * t[2][1];
                            out.t[2][0] += dz * hv.u;
                            out.t[2][1] += dz * hv.v;
                            out.t[2][2] += dz;
                            if hv.disk {
                                du += d_rho * 2.0 * hv.u;
                                dv += d_rho * 2.0 * hv.v;
                            } else {
                                let inv = 1.0 / t[2][2];
                                let (xc, yc) = (s.centre_px[0], s.centre_px[1]);
                                let dxc = d_rho * 4.0 * (xc - xf);
                                let dyc = d_rho * 4.0 * (yc - yf);
                                out.t[0][2] += dxc * inv;
                                out.t[1][2] += dyc * inv;
                                out.t[2][2] -= (dxc * xc + dyc * yc) * inv;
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
                                out.t[0][j] -= dhx[j];
                                out.t[1][j] -= dhy[j];
                                out.t[2][j] += xf * dhx[j] + yf * dhy[j];
                            }
                            out.centre_stat[0] -= dhx[2];
                            out.centre_stat[1] -= dhy[2];
                        }
                    }
                }
            }
        });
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
