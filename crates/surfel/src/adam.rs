//! Adam (Kingma and Ba 2015) over the scene's parameter arrays, one
//! learning rate per parameter type as 2DGS sets them, with the global step
//! for the bias correction (as PyTorch's per-tensor step: surfels added by
//! densification start with zero moments).

use rayon::prelude::*;

use crate::scene::{retain_by, SceneGrad, SurfelScene, SH_COEFFS};
use crate::Real;

/// Adam's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamParams {
    /// First-moment decay.
    pub beta1: Real,
    /// Second-moment decay.
    pub beta2: Real,
    /// Denominator guard (2DGS: 1e-15).
    pub eps: Real,
}

impl Default for AdamParams {
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-15,
        }
    }
}

/// Learning rates of one step, per parameter type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearningRates {
    /// Positions (scene units).
    pub position: Real,
    /// Log scales.
    pub log_scale: Real,
    /// Quaternions.
    pub rotation: Real,
    /// Opacity logits.
    pub opacity: Real,
    /// The DC SH coefficient.
    pub sh_dc: Real,
    /// The higher SH coefficients.
    pub sh_rest: Real,
}

/// The first and second moments of every parameter, laid out as the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AdamState {
    /// Steps taken.
    pub step: u64,
    /// First moments.
    pub m: SceneGrad,
    /// Second moments.
    pub v: SceneGrad,
}

#[inline]
fn update(
    p: &mut Real,
    g: Real,
    m: &mut Real,
    v: &mut Real,
    lr: Real,
    a: &AdamParams,
    c1: Real,
    c2: Real,
) {
    *m = a.beta1 * *m + (1.0 - a.beta1) * g;
    *v = a.beta2 * *v + (1.0 - a.beta2) * g * g;
    let mh = *m / c1;
    let vh = *v / c2;
    *p -= lr * mh / (vh.sqrt() + a.eps);
}

impl AdamState {
    /// Zero moments for `n` surfels.
    pub fn new(n: usize) -> Self {
        Self {
            step: 0,
            m: SceneGrad::zeros(n),
            v: SceneGrad::zeros(n),
        }
    }

    /// One Adam step of `scene` along `grad`.
    pub fn step(
        &mut self,
        scene: &mut SurfelScene,
        grad: &SceneGrad,
        lr: &LearningRates,
        a: &AdamParams,
    ) {
        self.step += 1;
        let t = self.step as i32;
        let c1 = 1.0 - a.beta1.powi(t);
        let c2 = 1.0 - a.beta2.powi(t);
        let (m, v) = (&mut self.m, &mut self.v);
        // One parallel pass per parameter array (element-wise: the same bits
        // on any number of threads).
        let run = |p: &mut [Real], g: &[Real], m: &mut [Real], v: &mut [Real], lr: Real| {
            (p, g, m, v)
                .into_par_iter()
                .with_min_len(4096)
                .for_each(|(p, &g, m, v)| update(p, g, m, v, lr, a, c1, c2));
        };
        run(
            scene.positions.as_flattened_mut(),
            grad.positions.as_flattened(),
            m.positions.as_flattened_mut(),
            v.positions.as_flattened_mut(),
            lr.position,
        );
        run(
            scene.log_scales.as_flattened_mut(),
            grad.log_scales.as_flattened(),
            m.log_scales.as_flattened_mut(),
            v.log_scales.as_flattened_mut(),
            lr.log_scale,
        );
        run(
            scene.rotations.as_flattened_mut(),
            grad.rotations.as_flattened(),
            m.rotations.as_flattened_mut(),
            v.rotations.as_flattened_mut(),
            lr.rotation,
        );
        run(
            &mut scene.opacity_logits,
            &grad.opacity_logits,
            &mut m.opacity_logits,
            &mut v.opacity_logits,
            lr.opacity,
        );
        // SH: the DC coefficient (first 3 of each surfel's 48) at its own rate.
        (
            scene.sh.par_iter_mut(),
            grad.sh.par_iter(),
            m.sh.par_iter_mut(),
            v.sh.par_iter_mut(),
        )
            .into_par_iter()
            .with_min_len(256)
            .for_each(|(p, g, m, v)| {
                for c in 0..SH_COEFFS {
                    let r = if c == 0 { lr.sh_dc } else { lr.sh_rest };
                    for ch in 0..3 {
                        update(
                            &mut p[c][ch],
                            g[c][ch],
                            &mut m[c][ch],
                            &mut v[c][ch],
                            r,
                            a,
                            c1,
                            c2,
                        );
                    }
                }
            });
    }

    /// Keeps the moments of the surfels kept by [`SurfelScene::retain`].
    pub fn retain(&mut self, keep: &[bool]) {
        for g in [&mut self.m, &mut self.v] {
            retain_by(&mut g.positions, keep);
            retain_by(&mut g.log_scales, keep);
            retain_by(&mut g.rotations, keep);
            retain_by(&mut g.opacity_logits, keep);
            retain_by(&mut g.sh, keep);
        }
    }

    /// Appends zero moments for `n` new surfels.
    pub fn extend_zeros(&mut self, n: usize) {
        for g in [&mut self.m, &mut self.v] {
            let len = g.positions.len() + n;
            g.positions.resize(len, [0.0; 3]);
            g.log_scales.resize(len, [0.0; 2]);
            g.rotations.resize(len, [0.0; 4]);
            g.opacity_logits.resize(len, 0.0);
            g.sh.resize(len, [[0.0; 3]; SH_COEFFS]);
        }
    }

    /// Zeroes the opacity moments (after an opacity reset, as 2DGS replaces
    /// the opacity tensor in its optimiser).
    pub fn reset_opacity(&mut self) {
        self.m.opacity_logits.iter_mut().for_each(|v| *v = 0.0);
        self.v.opacity_logits.iter_mut().for_each(|v| *v = 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_minimises_a_quadratic_and_its_first_step_is_the_learning_rate() {
        let mut scene = SurfelScene::default();
        scene.push(
            [1.0, -2.0, 0.5],
            [0.0; 2],
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            [[0.0; 3]; SH_COEFFS],
        );
        let mut adam = AdamState::new(1);
        let lr = LearningRates {
            position: 0.01,
            log_scale: 0.0,
            rotation: 0.0,
            opacity: 0.0,
            sh_dc: 0.0,
            sh_rest: 0.0,
        };
        let a = AdamParams {
            eps: 1e-12,
            ..AdamParams::default()
        };
        // L = |p|² / 2: the first bias-corrected step moves each coordinate by lr.
        let mut g = SceneGrad::zeros(1);
        g.positions[0] = scene.positions[0];
        adam.step(&mut scene, &g, &lr, &a);
        for (got, want) in scene.positions[0].iter().zip([0.99, -1.99, 0.49]) {
            assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        }
        for _ in 0..2000 {
            g.positions[0] = scene.positions[0];
            adam.step(&mut scene, &g, &lr, &a);
        }
        assert!(
            scene.positions[0].iter().all(|v| v.abs() < 0.02),
            "{:?}",
            scene.positions[0]
        );
    }
}
