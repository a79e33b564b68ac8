//! Surfel scenes in files: the 2DGS splat PLY both ways, and the training
//! views of a scan in the surfel crate's types.

// `Real` is f32 or f64 by a feature of relief-surfel: the casts stay.
#![allow(clippy::unnecessary_cast)]

use relief_geom::{Camera, Grid, Mask, NormalMap};
use relief_io::SplatCloud;
use relief_surfel::scene::SH_COEFFS;
use relief_surfel::{Real, SurfelScene, TrainView, View};

/// The scene in the 3DGS/2DGS PLY convention (`f_rest` channel-major).
pub fn scene_to_cloud(scene: &SurfelScene) -> SplatCloud {
    let n = scene.len();
    let mut c = SplatCloud::default();
    c.f_rest.reserve(n * 45);
    for k in 0..n {
        c.positions.push(scene.positions[k].map(|v| v as f32));
        c.normals.push(scene.normal(k).map(|v| v as f32));
        c.f_dc.push(scene.sh[k][0].map(|v| v as f32));
        for ch in 0..3 {
            for coeff in 1..SH_COEFFS {
                c.f_rest.push(scene.sh[k][coeff][ch] as f32);
            }
        }
        c.opacity_logit.push(scene.opacity_logits[k] as f32);
        c.log_scales.push(scene.log_scales[k].map(|v| v as f32));
        c.rotations_wxyz.push(scene.rotations[k].map(|v| v as f32));
    }
    c
}

/// A splat PLY's points as a surfel scene (missing SH degrees are zero).
pub fn cloud_to_scene(c: &SplatCloud) -> SurfelScene {
    let mut scene = SurfelScene::default();
    let rest = c.rest_per_point() / 3;
    for k in 0..c.len() {
        let mut sh = [[0.0 as Real; 3]; SH_COEFFS];
        sh[0] = c.f_dc[k].map(|v| v as Real);
        for ch in 0..3 {
            for j in 0..rest {
                sh[1 + j][ch] = c.f_rest[k * rest * 3 + ch * rest + j] as Real;
            }
        }
        scene.push(
            c.positions[k].map(|v| v as Real),
            c.log_scales[k].map(|v| v as Real),
            c.rotations_wxyz[k].map(|v| v as Real),
            c.opacity_logit[k] as Real,
            sh,
        );
    }
    scene
}

/// One view of a scan for training.
pub fn train_view(
    camera: &Camera,
    image: &Grid<[f64; 3]>,
    mask: Option<&Mask>,
    prior: Option<&NormalMap>,
) -> TrainView {
    TrainView {
        view: View::from_camera(camera),
        image: image
            .as_slice()
            .iter()
            .map(|c| c.map(|v| v as Real))
            .collect(),
        mask: mask.map(|m| m.as_slice().to_vec()),
        prior: prior.map(prior_values),
    }
}

/// A normal map's vectors in the surfel crate's type, NaN where invalid.
pub fn prior_values(p: &NormalMap) -> Vec<[Real; 3]> {
    p.as_slice()
        .iter()
        .map(|n| {
            if n.iter().all(|v| v.is_finite()) {
                n.map(|v| v as Real)
            } else {
                [Real::NAN; 3]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_survives_the_splat_cloud_both_ways() {
        let mut scene = SurfelScene::default();
        let mut sh = [[0.0; 3]; SH_COEFFS];
        for (c, coeff) in sh.iter_mut().enumerate() {
            for (ch, v) in coeff.iter_mut().enumerate() {
                *v = (c * 3 + ch) as Real * 0.01;
            }
        }
        scene.push([0.1, 0.2, 0.3], [-2.0, -3.0], [0.9, 0.1, 0.2, 0.3], 0.4, sh);
        let cloud = scene_to_cloud(&scene);
        // 3DGS layout: f_rest_0..14 red coefficients 1..15, then green, blue.
        assert_eq!(cloud.f_rest.len(), 45);
        assert_eq!(cloud.f_rest[0], sh[1][0] as f32);
        assert_eq!(cloud.f_rest[15], sh[1][1] as f32);
        assert_eq!(cloud.f_rest[44], sh[15][2] as f32);
        assert_eq!(cloud_to_scene(&cloud), scene);
    }
}
