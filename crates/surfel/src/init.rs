//! The initial surfels. 2DGS starts DTU from COLMAP's sparse points; relief
//! reads no SfM output, so it starts from random points in the unit sphere
//! (the frame DTU scans are normalised to), carved by the masks where a
//! scan has them (a point is kept when it projects inside the mask of every
//! view that sees it: a visual hull), coloured by the mean of the pixels it
//! projects to.

use relief_geom::SplitMix64;

use crate::scene::{logit, SurfelScene, SH_COEFFS};
use crate::sh::rgb_to_dc;
use crate::train::TrainView;
use crate::{Real, SurfelError};

/// How the initial surfels are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitParams {
    /// Surfels to draw.
    pub count: usize,
    /// Radius of the ball they are drawn in, around the origin.
    pub radius: Real,
    /// Initial opacity (2DGS: 0.1).
    pub opacity: Real,
    /// Seed.
    pub seed: u64,
}

impl Default for InitParams {
    fn default() -> Self {
        Self {
            count: 20_000,
            radius: 1.0,
            opacity: 0.1,
            seed: 0,
        }
    }
}

/// The pixel index a world point projects to in `v`, if inside the image.
fn pixel_of(v: &TrainView, p: [Real; 3]) -> Option<usize> {
    let c = v.view.to_camera(p);
    if c[2] <= crate::project::NEAR {
        return None;
    }
    let k = v.view.intrinsics;
    let x = (k.fx * c[0] / c[2] + k.cx).round();
    let y = (k.fy * c[1] / c[2] + k.cy).round();
    if x < 0.0 || y < 0.0 || x >= v.view.width as Real || y >= v.view.height as Real {
        return None;
    }
    Some(y as usize * v.view.width + x as usize)
}

/// Draws the initial scene; returns it and the fraction of candidate points
/// the masks kept (1 without masks).
///
/// # Errors
/// [`SurfelError::NoViews`] without views; [`SurfelError::EmptyScene`] if
/// the masks keep fewer than one candidate in 1,000 (masks and cameras that
/// do not agree).
pub fn init_scene(
    views: &[TrainView],
    params: &InitParams,
) -> Result<(SurfelScene, f64), SurfelError> {
    if views.is_empty() {
        return Err(SurfelError::NoViews);
    }
    let mut rng = SplitMix64::new(params.seed ^ 0x5eed_1417);
    let mut scene = SurfelScene::default();
    let mut tried = 0usize;
    let max_tries = params.count.max(1) * 1000;
    let mut colours = Vec::new();
    while scene.len() < params.count && tried < max_tries {
        tried += 1;
        let p = [0; 3].map(|_| (2.0 * rng.next_f64() - 1.0) as Real * params.radius);
        if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] > params.radius * params.radius {
            continue;
        }
        let mut sum = [0.0; 3];
        let mut seen = 0;
        let mut carved = false;
        for v in views {
            let Some(i) = pixel_of(v, p) else { continue };
            if let Some(m) = &v.mask {
                if !m[i] {
                    carved = true;
                    break;
                }
            }
            for c in 0..3 {
                sum[c] += v.image[i][c];
            }
            seen += 1;
        }
        if carved || seen == 0 {
            continue;
        }
        let rgb = sum.map(|s| s / seen as Real);
        let q = [0; 4].map(|_| rng.next_f64() as Real + 1e-3);
        colours.push(rgb);
        scene.push(p, [0.0; 2], q, logit(params.opacity), [[0.0; 3]; SH_COEFFS]);
    }
    // Candidates inside the ball that were drawn (a ball fills π/6 of its cube).
    let in_ball = tried as f64 * std::f64::consts::PI / 6.0;
    let kept = scene.len() as f64 / in_ball.max(1.0);
    if scene.is_empty() || kept < 1e-3 {
        return Err(SurfelError::EmptyScene);
    }
    // Isotropic scales of the kept points' mean spacing: the kept volume
    // over the count, cubed-rooted.
    let volume = kept * 4.0 / 3.0 * std::f64::consts::PI * (params.radius as f64).powi(3);
    let spacing = (volume / scene.len() as f64).cbrt() as Real;
    for k in 0..scene.len() {
        scene.log_scales[k] = [spacing.ln(); 2];
        scene.sh[k][0] = colours[k].map(rgb_to_dc);
    }
    Ok((scene, kept))
}
