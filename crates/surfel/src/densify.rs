//! Adaptive density control (3DGS, kept by 2DGS; facts in
//! `../shared/reference/2dgs.md` §1.6): surfels whose mean screen-space
//! gradient is large are cloned (small ones) or split in two within their
//! plane (large ones); transparent, huge or screen-filling ones are pruned.

use relief_geom::SplitMix64;

use crate::adam::AdamState;
use crate::raster::ViewStats;
use crate::scene::{quat_to_mat, SurfelScene};
use crate::Real;

/// Densification thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensifyParams {
    /// Mean NDC gradient of the projected centre above which a surfel is
    /// densified (2DGS: 2e-4).
    pub grad_threshold: Real,
    /// Surfels whose larger scale is at most this fraction of the scene
    /// extent are cloned, larger ones split (0.01).
    pub clone_scale_fraction: Real,
    /// Surfels below this opacity are pruned (0.05).
    pub prune_opacity: Real,
    /// With `prune_large`, surfels whose screen radius exceeded this are
    /// pruned (20 px).
    pub max_screen_radius_px: Real,
    /// With `prune_large`, surfels larger than this fraction of the extent
    /// are pruned (0.1).
    pub max_scale_fraction: Real,
    /// No densification beyond this many surfels (the candidates with the
    /// largest gradients go first).
    pub max_surfels: usize,
}

impl Default for DensifyParams {
    fn default() -> Self {
        Self {
            grad_threshold: 2e-4,
            clone_scale_fraction: 0.01,
            prune_opacity: 0.05,
            max_screen_radius_px: 20.0,
            max_scale_fraction: 0.1,
            max_surfels: 300_000,
        }
    }
}

/// Per-surfel statistics gathered between densifications.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DensifyStats {
    /// Sum of the centre's NDC gradient norms over the views that saw it.
    pub grad_sum: Vec<Real>,
    /// Views that saw it.
    pub seen: Vec<u32>,
    /// Largest screen radius, pixels.
    pub max_radius_px: Vec<Real>,
}

impl DensifyStats {
    /// Zero statistics for `n` surfels.
    pub fn new(n: usize) -> Self {
        Self {
            grad_sum: vec![0.0; n],
            seen: vec![0; n],
            max_radius_px: vec![0.0; n],
        }
    }

    /// Adds one view's statistics.
    pub fn add(&mut self, v: &ViewStats) {
        for k in 0..self.seen.len() {
            if v.visible[k] {
                self.grad_sum[k] += v.centre_grad_ndc[k];
                self.seen[k] += 1;
                self.max_radius_px[k] = self.max_radius_px[k].max(v.radius_px[k]);
            }
        }
    }
}

/// What one densification did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DensifyInfo {
    /// Surfels cloned.
    pub cloned: usize,
    /// Surfels split (each replaced by two).
    pub split: usize,
    /// Surfels pruned.
    pub pruned: usize,
}

/// Clones, splits and prunes `scene` (and `adam`'s moments with it) by
/// `stats`, which are reset for the new surfel count. `extent` is the scene
/// radius (2DGS: 1.1 times the cameras' largest distance from their mean).
pub fn densify_and_prune(
    scene: &mut SurfelScene,
    adam: &mut AdamState,
    stats: &mut DensifyStats,
    extent: Real,
    params: &DensifyParams,
    prune_large: bool,
    rng: &mut SplitMix64,
) -> DensifyInfo {
    let n = scene.len();
    let mut info = DensifyInfo::default();
    let mut candidates: Vec<(Real, usize)> = (0..n)
        .filter(|&k| stats.seen[k] > 0)
        .map(|k| (stats.grad_sum[k] / stats.seen[k] as Real, k))
        .filter(|&(g, _)| g >= params.grad_threshold)
        .collect();
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let room = params.max_surfels.saturating_sub(n);
    candidates.truncate(room);
    candidates.sort_by_key(|&(_, k)| k);
    let clone_limit = params.clone_scale_fraction * extent;
    let mut remove = vec![false; n];
    for &(_, k) in &candidates {
        let [su, sv] = scene.log_scales[k].map(|l| l.exp());
        if su.max(sv) <= clone_limit {
            let (p, s, q, o, sh) = (
                scene.positions[k],
                scene.log_scales[k],
                scene.rotations[k],
                scene.opacity_logits[k],
                scene.sh[k],
            );
            scene.push(p, s, q, o, sh);
            info.cloned += 1;
        } else {
            let r = quat_to_mat(scene.rotations[k]);
            for _ in 0..2 {
                let (a, b) = rng.normal_pair();
                let (a, b) = (a as Real * su, b as Real * sv);
                let p = [0, 1, 2].map(|i| scene.positions[k][i] + r[i][0] * a + r[i][1] * b);
                let s = [su, sv].map(|v| (v / 1.6).ln());
                let (q, o, sh) = (scene.rotations[k], scene.opacity_logits[k], scene.sh[k]);
                scene.push(p, s, q, o, sh);
            }
            remove[k] = true;
            info.split += 1;
        }
    }
    adam.extend_zeros(scene.len() - n);
    // Prune: split parents, transparent surfels and (late) huge ones.
    let max_scale = params.max_scale_fraction * extent;
    let mut keep: Vec<bool> = (0..scene.len())
        .map(|k| {
            if k < n && remove[k] {
                return false;
            }
            if scene.opacity(k) < params.prune_opacity {
                return false;
            }
            if prune_large {
                let big_screen = k < n && stats.max_radius_px[k] > params.max_screen_radius_px;
                let [su, sv] = scene.log_scales[k].map(|l| l.exp());
                if big_screen || su.max(sv) > max_scale {
                    return false;
                }
            }
            true
        })
        .collect();
    if keep.iter().all(|&k| !k) {
        // Never prune the scene to nothing: keep the most opaque surfel.
        let best = (0..scene.len())
            .max_by(|&a, &b| scene.opacity_logits[a].total_cmp(&scene.opacity_logits[b]))
            .unwrap_or(0);
        if !keep.is_empty() {
            keep[best] = true;
        }
    }
    info.pruned = keep.iter().filter(|&&k| !k).count() - info.split;
    scene.retain(&keep);
    adam.retain(&keep);
    *stats = DensifyStats::new(scene.len());
    info
}

/// Sets every opacity to at most `max_opacity` (2DGS: 0.01) and zeroes the
/// opacity moments.
pub fn reset_opacity(scene: &mut SurfelScene, adam: &mut AdamState, max_opacity: Real) {
    let cap = crate::scene::logit(max_opacity);
    for l in &mut scene.opacity_logits {
        *l = l.min(cap);
    }
    adam.reset_opacity();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{logit, SH_COEFFS};

    #[test]
    fn small_surfels_clone_large_ones_split_in_plane_and_faint_ones_go() {
        let mut scene = SurfelScene::default();
        let q = [0.9, 0.1, -0.3, 0.2];
        scene.push(
            [0.0; 3],
            [(0.005 as Real).ln(); 2],
            q,
            logit(0.5),
            [[0.0; 3]; SH_COEFFS],
        );
        scene.push(
            [1.0, 0.0, 0.0],
            [(0.05 as Real).ln(), (0.03 as Real).ln()],
            q,
            logit(0.5),
            [[0.0; 3]; SH_COEFFS],
        );
        scene.push(
            [2.0, 0.0, 0.0],
            [(0.05 as Real).ln(); 2],
            q,
            logit(0.01),
            [[0.0; 3]; SH_COEFFS],
        );
        scene.push(
            [3.0, 0.0, 0.0],
            [(0.05 as Real).ln(); 2],
            q,
            logit(0.5),
            [[0.0; 3]; SH_COEFFS],
        );
        let mut adam = AdamState::new(4);
        let mut stats = DensifyStats::new(4);
        stats.grad_sum = vec![1e-3, 1e-3, 0.0, 1e-5];
        stats.seen = vec![1, 1, 1, 1];
        let info = densify_and_prune(
            &mut scene,
            &mut adam,
            &mut stats,
            1.0,
            &DensifyParams::default(),
            false,
            &mut SplitMix64::new(1),
        );
        assert_eq!(
            info,
            DensifyInfo {
                cloned: 1,
                split: 1,
                pruned: 1
            }
        );
        // Kept: the small one, the untouched one, the clone, two children.
        assert_eq!(scene.len(), 5);
        assert_eq!(scene.positions[0], [0.0; 3]);
        assert_eq!(scene.positions[1], [3.0, 0.0, 0.0]);
        assert_eq!(scene.positions[2], [0.0; 3]);
        let n = scene.normal(3);
        for child in [3, 4] {
            let d = [0, 1, 2].map(|i| scene.positions[child][i] - [1.0, 0.0, 0.0][i]);
            let off_plane: Real = (0..3).map(|i| d[i] * n[i]).sum();
            assert!(
                off_plane.abs() < 1e-5,
                "child {child} leaves the plane by {off_plane}"
            );
            let s = scene.log_scales[child].map(|l| l.exp());
            assert!((s[0] - 0.05 / 1.6).abs() < 1e-6 && (s[1] - 0.03 / 1.6).abs() < 1e-6);
        }
        assert_eq!(adam.m.positions.len(), 5);
        assert_eq!(stats.seen, vec![0; 5]);
    }
}
