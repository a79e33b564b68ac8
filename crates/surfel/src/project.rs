//! The per-view preprocess of every surfel (2DGS paper Sec. 4.1; facts in
//! `../shared/reference/2dgs.md` §1.2): near cull, the splat-to-pixel
//! homography `T`, the normal facing the camera, the 3-sigma screen box,
//! the SH colour; and its backward pass from splat gradients to the raw
//! scene parameters.
//!
//! `T = K [s_u R t_u | s_v R t_v | R p + t]` (camera rotation `R`,
//! translation `t`), so that `T (u, v, 1)ᵀ = (x w, y w, w)` with `w` the
//! camera depth of the disk point `(u, v)`. Its rows `T_u, T_v, T_w` are
//! what the rasteriser intersects.

use rayon::prelude::*;

use crate::scene::{quat_to_mat, quat_to_mat_backward, sigmoid, SceneGrad, SurfelScene};
use crate::sh;
use crate::view::View;
use crate::Real;

/// Points nearer the camera than this (camera depth, scene units) are
/// culled (2DGS's `near_n`).
pub const NEAR: Real = 0.2;

/// The cut-off of a surfel's screen box, in standard deviations (2DGS).
pub const CUTOFF_SIGMA: Real = 3.0;

/// The smallest screen radius, pixels: the low-pass filter's 3 sigma
/// (`3 · √2 / 2`).
pub const MIN_RADIUS_PX: Real = 3.0 * std::f64::consts::FRAC_1_SQRT_2 as Real;

/// Contributions below this alpha are skipped (2DGS: 1/255).
pub const MIN_ALPHA: Real = 1.0 / 255.0;

/// One surfel as one view sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Splat {
    /// Rows `T_u, T_v, T_w` of the homography.
    pub t: [[Real; 3]; 3],
    /// The projected centre `(T_u[2] / T_w[2], T_v[2] / T_w[2])`, pixels.
    pub centre_px: [Real; 2],
    /// Screen box: columns `x0..x1`, rows `y0..y1` (exclusive ends),
    /// clipped to the image; empty when the splat is culled.
    pub bbox: [u32; 4],
    /// Unit normal in the camera frame, turned to face the camera.
    pub normal: [Real; 3],
    /// +1 or -1: the sign that turned the normal to face the camera.
    pub normal_sign: Real,
    /// Colour after the clamp at 0.
    pub colour: [Real; 3],
    /// Per channel, whether the clamp is inactive (the gradient flows).
    pub colour_free: [bool; 3],
    /// Camera depth of the centre (`T_w[2]`).
    pub depth: Real,
    /// Opacity `sigmoid(logit)`.
    pub opacity: Real,
    /// `ρ` beyond which `o e^(-ρ/2) < 1/255`: `2 ln(255 o)`.
    pub rho_cut: Real,
    /// Whether the splat takes part in this view.
    pub visible: bool,
}

impl Splat {
    /// The screen box's pixel count.
    pub fn box_area(&self) -> usize {
        let [x0, y0, x1, y1] = self.bbox;
        (x1.saturating_sub(x0) as usize) * (y1.saturating_sub(y0) as usize)
    }
}

/// The gradient of a loss with respect to one splat's per-view quantities.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SplatGrad {
    /// d/d `t` (rows as in [`Splat::t`]).
    pub t: [[Real; 3]; 3],
    /// d/d colour (after the clamp).
    pub colour: [Real; 3],
    /// d/d camera-frame normal (the facing one).
    pub normal: [Real; 3],
    /// d/d opacity (activated).
    pub opacity: Real,
    /// The part of d/d (`T_u[2]`, `T_v[2]`) from the disk branch only: the
    /// densification statistic's source (2DGS leaves the low-pass filter's
    /// part out).
    pub centre_stat: [Real; 2],
}

impl SplatGrad {
    /// Adds `o` into `self`.
    #[inline]
    pub fn add(&mut self, o: &SplatGrad) {
        for i in 0..3 {
            for j in 0..3 {
                self.t[i][j] += o.t[i][j];
            }
            self.colour[i] += o.colour[i];
            self.normal[i] += o.normal[i];
        }
        self.opacity += o.opacity;
        self.centre_stat[0] += o.centre_stat[0];
        self.centre_stat[1] += o.centre_stat[1];
    }
}

#[inline]
fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Projects every surfel of `scene` into `view` (SH evaluated up to
/// `sh_degree`), in parallel, into `out` (resized to the scene).
pub fn project(scene: &SurfelScene, view: &View, sh_degree: usize, out: &mut Vec<Splat>) {
    out.clear();
    out.resize(scene.len(), Splat::default());
    let centre = view.centre();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(k, s)| *s = project_one(scene, k, view, centre, sh_degree));
}

fn project_one(
    scene: &SurfelScene,
    k: usize,
    view: &View,
    cam_centre: [Real; 3],
    sh_degree: usize,
) -> Splat {
    let p = scene.positions[k];
    let pc = view.to_camera(p);
    let mut s = Splat::default();
    if pc[2] <= NEAR || !pc[2].is_finite() {
        return s;
    }
    let r = quat_to_mat(scene.rotations[k]);
    let [su, sv] = scene.log_scales[k].map(|l| l.exp());
    let tu = view.rotate([r[0][0], r[1][0], r[2][0]]);
    let tv = view.rotate([r[0][1], r[1][1], r[2][1]]);
    let tw = view.rotate([r[0][2], r[1][2], r[2][2]]);
    let a = tu.map(|v| v * su);
    let b = tv.map(|v| v * sv);
    let kk = view.intrinsics;
    // Rows of K [a b pc].
    let row = |f: Real, c: Real, i: usize| -> [Real; 3] {
        [
            f * a[i] + c * a[2],
            f * b[i] + c * b[2],
            f * pc[i] + c * pc[2],
        ]
    };
    let t = [
        row(kk.fx, kk.cx, 0),
        row(kk.fy, kk.cy, 1),
        [a[2], b[2], pc[2]],
    ];
    // The 3-sigma ellipse's screen box (the dual quadric of the disk's
    // cut-off circle): t = (c², c², -1), d = Σ t_i T_w,i².
    let c2 = CUTOFF_SIGMA * CUTOFF_SIGMA;
    let tvec = [c2, c2, -1.0];
    let d = tvec[0] * t[2][0] * t[2][0] + tvec[1] * t[2][1] * t[2][1] + tvec[2] * t[2][2] * t[2][2];
    if d >= 0.0 {
        // The cut-off circle reaches the camera's plane: cull.
        return s;
    }
    let f = tvec.map(|v| v / d);
    let bx = f[0] * t[0][0] * t[2][0] + f[1] * t[0][1] * t[2][1] + f[2] * t[0][2] * t[2][2];
    let by = f[0] * t[1][0] * t[2][0] + f[1] * t[1][1] * t[2][1] + f[2] * t[1][2] * t[2][2];
    let ex =
        bx * bx - (f[0] * t[0][0] * t[0][0] + f[1] * t[0][1] * t[0][1] + f[2] * t[0][2] * t[0][2]);
    let ey =
        by * by - (f[0] * t[1][0] * t[1][0] + f[1] * t[1][1] * t[1][1] + f[2] * t[1][2] * t[1][2]);
    let hx = ex.max(1e-4).sqrt();
    let hy = ey.max(1e-4).sqrt();
    let centre_px = [t[0][2] / t[2][2], t[1][2] / t[2][2]];
    // The box must hold the disk's box and the low-pass filter's disk
    // around the projected centre.
    let lp = MIN_RADIUS_PX;
    let x0 = (bx - hx).min(centre_px[0] - lp);
    let x1 = (bx + hx).max(centre_px[0] + lp);
    let y0 = (by - hy).min(centre_px[1] - lp);
    let y1 = (by + hy).max(centre_px[1] + lp);
    if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
        return s;
    }
    let (w, h) = (view.width as Real, view.height as Real);
    let cx0 = x0.ceil().max(0.0);
    let cy0 = y0.ceil().max(0.0);
    let cx1 = (x1.floor() + 1.0).min(w);
    let cy1 = (y1.floor() + 1.0).min(h);
    if cx0 >= cx1 || cy0 >= cy1 {
        return s;
    }
    s.bbox = [cx0 as u32, cy0 as u32, cx1 as u32, cy1 as u32];
    s.t = t;
    s.centre_px = centre_px;
    s.depth = pc[2];
    s.normal_sign = if dot(tw, pc) > 0.0 { -1.0 } else { 1.0 };
    s.normal = tw.map(|v| v * s.normal_sign);
    s.opacity = sigmoid(scene.opacity_logits[k]);
    s.rho_cut = 2.0 * (255.0 * s.opacity).max(1e-30).ln();
    let dir = sub_normalised(p, cam_centre).0;
    let (basis, _) = sh::basis(dir, sh_degree);
    let raw = sh::eval(&scene.sh[k], &basis, sh_degree);
    s.colour = raw.map(|c| c.max(0.0));
    s.colour_free = raw.map(|c| c > 0.0);
    s.visible = s.rho_cut > 0.0;
    s
}

#[inline]
fn sub_normalised(p: [Real; 3], c: [Real; 3]) -> ([Real; 3], Real) {
    let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    let n = dot(d, d).sqrt().max(1e-12);
    (d.map(|v| v / n), n)
}

/// Adds to `out` the gradient with respect to the raw parameters of
/// `scene` of a loss whose gradient with respect to the splats of `view`
/// (as [`project`] made them) is `grads`; returns nothing for splats that
/// were not visible. Parallel over surfels.
pub fn project_backward(
    scene: &SurfelScene,
    view: &View,
    sh_degree: usize,
    splats: &[Splat],
    grads: &[SplatGrad],
    out: &mut SceneGrad,
) {
    let centre = view.centre();
    let kk = view.intrinsics;
    (
        out.positions.par_iter_mut(),
        out.log_scales.par_iter_mut(),
        out.rotations.par_iter_mut(),
        out.opacity_logits.par_iter_mut(),
        out.sh.par_iter_mut(),
    )
        .into_par_iter()
        .enumerate()
        .with_min_len(256)
        .for_each(|(k, (gp, gs, gq, go, gsh))| {
            let s = &splats[k];
            if !s.visible {
                return;
            }
            let g = &grads[k];
            // T = K [a b pc]: column c of T is K v_c, so d/d v_c = Kᵀ d/d col_c.
            let col = |c: usize| -> [Real; 3] {
                let (g0, g1, g2) = (g.t[0][c], g.t[1][c], g.t[2][c]);
                [kk.fx * g0, kk.fy * g1, kk.cx * g0 + kk.cy * g1 + g2]
            };
            let (da, db, dpc) = (col(0), col(1), col(2));
            let r = quat_to_mat(scene.rotations[k]);
            let [su, sv] = scene.log_scales[k].map(|l| l.exp());
            let tu = view.rotate([r[0][0], r[1][0], r[2][0]]);
            let tv = view.rotate([r[0][1], r[1][1], r[2][1]]);
            // a = s_u R t_u, b = s_v R t_v (R the camera rotation).
            gs[0] += dot(da, tu) * su;
            gs[1] += dot(db, tv) * sv;
            let dtu = view.rotate_back(da.map(|v| v * su));
            let dtv = view.rotate_back(db.map(|v| v * sv));
            let dtw = view.rotate_back(g.normal.map(|v| v * s.normal_sign));
            let d_r = [
                [dtu[0], dtv[0], dtw[0]],
                [dtu[1], dtv[1], dtw[1]],
                [dtu[2], dtv[2], dtw[2]],
            ];
            let dq = quat_to_mat_backward(scene.rotations[k], &d_r);
            for i in 0..4 {
                gq[i] += dq[i];
            }
            let mut dp = view.rotate_back(dpc);
            *go += g.opacity * s.opacity * (1.0 - s.opacity);
            // Colour: rgb = max(0, Σ sh_k Y_k(dir) + 0.5).
            let dc = [0, 1, 2].map(|c| if s.colour_free[c] { g.colour[c] } else { 0.0 });
            if dc != [0.0; 3] {
                let p = scene.positions[k];
                let (dir, len) = sub_normalised(p, centre);
                let (basis, dbasis) = sh::basis(dir, sh_degree);
                let mut ddir = [0.0; 3];
                for c in 0..sh::coeffs_of_degree(sh_degree) {
                    let mut along = 0.0;
                    for ch in 0..3 {
                        gsh[c][ch] += basis[c] * dc[ch];
                        along += scene.sh[k][c][ch] * dc[ch];
                    }
                    for i in 0..3 {
                        ddir[i] += along * dbasis[c][i];
                    }
                }
                // dir = (p - c) / |p - c|: d/dp = (I - dir dirᵀ) / |p - c|.
                let along = dot(ddir, dir);
                for i in 0..3 {
                    dp[i] += (ddir[i] - dir[i] * along) / len;
                }
            }
            for i in 0..3 {
                gp[i] += dp[i];
            }
        });
}
