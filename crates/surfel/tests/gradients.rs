//! Every hand-written gradient of the rasteriser against central finite
//! differences, per output channel and per parameter type, on scenes of a
//! few surfels.
//!
//! They run in f64 builds (`cargo test -p relief-surfel --release --features
//! f64`, which CI runs), where every entry must agree to 1e-4 relative
//! (plus 1e-5 of the type's largest gradient) with a step of 1e-6. In the
//! default f32 build they are ignored: the step must then be about 2e-3 to
//! rise above the loss's rounding, and a step that large moves pixels across
//! the rendering's discontinuities (the 1/255 alpha cut, the screen box's
//! edge, the median's switch). The f32 arithmetic is the same code; its
//! analytic gradients agreed with the f64 build's to 2e-5 relative on the
//! colour scene here (measured by hand, 2026-12-20).

mod common;

use common::*;
use relief_surfel::raster::hit;
use relief_surfel::{
    CpuRasteriser, PixelGrads, Rasteriser, Real, SceneGrad, SurfelScene, View, ViewStats,
};

/// Which frame channels the loss weighs.
#[derive(Clone, Copy)]
struct Channels {
    rgb: bool,
    alpha: bool,
    depth: bool,
    median: bool,
    normal: bool,
    distortion: bool,
}

const ALL: Channels = Channels {
    rgb: true,
    alpha: true,
    depth: true,
    median: true,
    normal: true,
    distortion: true,
};
const NONE: Channels = Channels {
    rgb: false,
    alpha: false,
    depth: false,
    median: false,
    normal: false,
    distortion: false,
};

/// Random pixel weights: the loss is `Σ_pixels weights · frame`.
fn weights(n: usize, ch: Channels, seed: u64) -> PixelGrads {
    let mut rng = Lcg(seed);
    let mut g = PixelGrads::default();
    g.reset(n);
    for i in 0..n {
        if ch.rgb {
            g.rgb[i] = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
        }
        if ch.alpha {
            g.alpha[i] = rng.range(-1.0, 1.0);
        }
        if ch.depth {
            g.depth_sum[i] = rng.range(-1.0, 1.0);
        }
        if ch.median {
            g.depth_median[i] = rng.range(-1.0, 1.0);
        }
        if ch.normal {
            g.normal[i] = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
        }
        if ch.distortion {
            g.distortion[i] = rng.range(-30.0, 30.0);
        }
    }
    g
}

fn loss(scene: &SurfelScene, view: &View, deg: usize, bg: [Real; 3], wts: &PixelGrads) -> f64 {
    let mut r = CpuRasteriser::new();
    let f = r.forward(scene, view, deg, bg);
    let mut l = 0.0f64;
    for i in 0..view.pixels() {
        for c in 0..3 {
            l += wts.rgb[i][c] as f64 * f.rgb[i][c] as f64
                + wts.normal[i][c] as f64 * f.normal[i][c] as f64;
        }
        l += wts.alpha[i] as f64 * f.alpha[i] as f64
            + wts.depth_sum[i] as f64 * f.depth_sum[i] as f64
            + wts.depth_median[i] as f64 * f.depth_median[i] as f64
            + wts.distortion[i] as f64 * f.distortion[i] as f64;
    }
    l
}

/// The parameters as a flat list of (type name, getter/setter index).
fn param_count(scene: &SurfelScene) -> usize {
    scene.len() * (3 + 2 + 4 + 1 + 48)
}

fn param(scene: &mut SurfelScene, i: usize) -> (&'static str, &mut Real) {
    let per = 58;
    let (k, j) = (i / per, i % per);
    match j {
        0..=2 => ("position", &mut scene.positions[k][j]),
        3..=4 => ("log_scale", &mut scene.log_scales[k][j - 3]),
        5..=8 => ("rotation", &mut scene.rotations[k][j - 5]),
        9 => ("opacity", &mut scene.opacity_logits[k]),
        _ => ("sh", &mut scene.sh[k][(j - 10) / 3][(j - 10) % 3]),
    }
}

fn grad_of(g: &mut SceneGrad, i: usize) -> Real {
    let per = 58;
    let (k, j) = (i / per, i % per);
    match j {
        0..=2 => g.positions[k][j],
        3..=4 => g.log_scales[k][j - 3],
        5..=8 => g.rotations[k][j - 5],
        9 => g.opacity_logits[k],
        _ => g.sh[k][(j - 10) / 3][(j - 10) % 3],
    }
}

/// Checks the analytic gradient against central differences for every
/// parameter; returns the worst relative error per parameter type.
fn check(scene: &SurfelScene, view: &View, deg: usize, ch: Channels, seed: u64, what: &str) {
    let bg = [0.2, 0.5, 0.1];
    let wts = weights(view.pixels(), ch, seed);
    let mut r = CpuRasteriser::new();
    r.forward(scene, view, deg, bg);
    let mut g = SceneGrad::zeros(scene.len());
    r.backward(scene, view, &wts, &mut g, &mut ViewStats::default());
    let h: Real = 1e-6;
    let mut analytic = Vec::new();
    let mut numeric = Vec::new();
    let mut names = Vec::new();
    for i in 0..param_count(scene) {
        let mut a = scene.clone();
        let (name, v) = param(&mut a, i);
        *v += h;
        let mut b = scene.clone();
        *param(&mut b, i).1 -= h;
        let fd = (loss(&a, view, deg, bg, &wts) - loss(&b, view, deg, bg, &wts)) / (2.0 * h as f64);
        analytic.push(grad_of(&mut g, i) as f64);
        numeric.push(fd);
        names.push(name);
    }
    // Tolerance relative to the largest gradient of the same parameter type.
    let mut failures = Vec::new();
    let overall = analytic
        .iter()
        .chain(&numeric)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for name in ["position", "log_scale", "rotation", "opacity", "sh"] {
        let idx: Vec<usize> = (0..names.len()).filter(|&i| names[i] == name).collect();
        let scale = idx
            .iter()
            .map(|&i| analytic[i].abs().max(numeric[i].abs()))
            .fold(0.0, f64::max);
        if scale < 1e-7 * overall {
            // No dependence (the median depth of a disk point does not depend
            // on the scales): both sides must be zero to rounding.
            continue;
        }
        let (rtol, atol) = (1e-4, 1e-5);
        let mut worst = 0.0f64;
        let mut bad = Vec::new();
        for &i in &idx {
            let err = (analytic[i] - numeric[i]).abs();
            let bound = rtol * analytic[i].abs().max(numeric[i].abs()) + atol * scale;
            worst = worst.max(err / scale);
            if err > bound {
                bad.push(format!(
                    "{what}: {name} #{i} (surfel {}): analytic {:.6e}, finite differences {:.6e}",
                    i / 58,
                    analytic[i],
                    numeric[i]
                ));
            }
        }
        let allowed = 0;
        eprintln!(
            "{what}: {name}: worst error {worst:.2e} of the largest gradient {scale:.3e}; {} of {} outside the bound (allowed {allowed})",
            bad.len(),
            idx.len()
        );
        if bad.len() > allowed {
            failures.extend(bad);
        }
    }
    assert!(
        failures.is_empty(),
        "{} mismatches:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_scene_uses_both_branches_of_the_low_pass_filter() {
    let scene = small_scene(6, 7);
    let view = front_view(32, 24, 30.0);
    let mut r = CpuRasteriser::new();
    r.forward(&scene, &view, 3, [0.0; 3]);
    let (mut disk, mut low_pass) = (0, 0);
    for s in r.splats().iter().filter(|s| s.visible) {
        for y in 0..24 {
            for x in 0..32 {
                if let Some(hv) = hit(s, x as Real, y as Real) {
                    if hv.disk {
                        disk += 1;
                    } else {
                        low_pass += 1;
                    }
                }
            }
        }
    }
    assert!(
        disk > 100 && low_pass > 10,
        "disk {disk}, low-pass {low_pass}"
    );
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "finite differences need f64: --features f64 (CI runs it)"
)]
fn colour_and_alpha_gradients_match_finite_differences() {
    let ch = Channels {
        rgb: true,
        alpha: true,
        ..NONE
    };
    check(
        &small_scene(6, 7),
        &front_view(32, 24, 30.0),
        3,
        ch,
        1,
        "rgb+alpha",
    );
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "finite differences need f64: --features f64 (CI runs it)"
)]
fn depth_and_normal_gradients_match_finite_differences() {
    let ch = Channels {
        depth: true,
        normal: true,
        ..NONE
    };
    check(
        &small_scene(6, 7),
        &front_view(32, 24, 30.0),
        3,
        ch,
        2,
        "depth+normal",
    );
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "finite differences need f64: --features f64 (CI runs it)"
)]
fn median_depth_gradient_matches_finite_differences() {
    let ch = Channels {
        median: true,
        ..NONE
    };
    check(
        &small_scene(6, 11),
        &front_view(32, 24, 30.0),
        0,
        ch,
        3,
        "median",
    );
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "finite differences need f64: --features f64 (CI runs it)"
)]
fn distortion_gradient_matches_finite_differences() {
    let ch = Channels {
        distortion: true,
        ..NONE
    };
    check(
        &small_scene(6, 7),
        &front_view(32, 24, 30.0),
        0,
        ch,
        4,
        "distortion",
    );
}

#[test]
#[cfg_attr(
    not(feature = "f64"),
    ignore = "finite differences need f64: --features f64 (CI runs it)"
)]
fn all_channels_through_a_turned_camera_match_finite_differences() {
    let mut scene = small_scene(8, 21);
    // Move the scene to the world origin; the turned camera sees it at depth 3.
    for p in &mut scene.positions {
        p[2] -= 3.0;
    }
    check(
        &scene,
        &turned_view(28, 26, 28.0, 0.4, 3.0),
        2,
        ALL,
        5,
        "turned",
    );
}
