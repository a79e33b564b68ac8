//! Parity with diffusers on a random-weight tiny YOSO model (the same
//! architecture as Stable-X/yoso-normal-v0-3 at toy widths): every stage
//! against the reference outputs in `tests/data/tiny-yoso-golden.safetensors`,
//! made by `scripts/stablenormal_goldens.py` (provenance in
//! `tests/data/PROVENANCE.md`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use relief_stablenormal::{DType, Device, Tensor, Yoso};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

fn goldens() -> HashMap<String, Tensor> {
    candle_core::safetensors::load(data("tiny-yoso-golden.safetensors"), &Device::Cpu).unwrap()
}

fn model() -> Yoso {
    Yoso::load(&data("tiny-yoso"), &Device::Cpu, DType::F32).unwrap()
}

/// Max |a - b| after checking the shapes agree.
fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
    assert_eq!(a.dims(), b.dims(), "shapes differ");
    (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap()
}

const TOL: f32 = 1e-4;

fn assert_close(name: &str, got: &Tensor, want: &Tensor) {
    let d = max_diff(got, want);
    let scale = want
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert!(scale > 0.05, "{name}: golden is nearly zero ({scale})");
    assert!(d < TOL, "{name}: max |diff| {d} (values up to {scale})");
}

#[test]
fn vae_encode_mean_and_decode_match_diffusers() {
    let (m, g) = (model(), goldens());
    let latent = m.vae_encoder.encode_mean(&g["image"]).unwrap();
    assert_close("vae_latent", &latent, &g["vae_latent"]);
    let decoded = m.vae_decoder.decode(&g["vae_latent"]).unwrap();
    assert_close("vae_decoded", &decoded, &g["vae_decoded"]);
}

#[test]
fn controlnet_residuals_match_diffusers_at_both_timesteps() {
    let (m, g) = (model(), goldens());
    for t in [401, 0] {
        let r = m.residuals(&g["vae_latent"], t as f64).unwrap();
        assert_eq!(r.down.len(), 6, "1 + 2 x 2 resnets + 1 downsampler");
        for (i, d) in r.down.iter().enumerate() {
            assert_close(
                &format!("cn_down_{t}_{i}"),
                d,
                &g[&format!("cn_down_{t}_{i}")],
            );
        }
        assert_close(&format!("cn_mid_{t}"), &r.mid, &g[&format!("cn_mid_{t}")]);
    }
}

#[test]
fn unet_with_and_without_residuals_matches_diffusers() {
    let (m, g) = (model(), goldens());
    for t in [401, 0] {
        let plain = m.unet(&g["noise"], t as f64, None).unwrap();
        assert_close(
            &format!("unet_plain_{t}"),
            &plain,
            &g[&format!("unet_plain_{t}")],
        );
        // Built from the golden residuals, so this checks the UNet alone.
        let down: Vec<Tensor> = (0..6)
            .map(|i| g[&format!("cn_down_{t}_{i}")].clone())
            .collect();
        let r = relief_stablenormal::Residuals {
            down,
            mid: g[&format!("cn_mid_{t}")].clone(),
        };
        let x0 = m.unet(&g["noise"], t as f64, Some(&r)).unwrap();
        assert_close(&format!("unet_{t}"), &x0, &g[&format!("unet_{t}")]);
        // The residuals matter: without them the output is far off.
        assert!(max_diff(&plain, &g[&format!("unet_{t}")]) > 0.3);
    }
}

#[test]
fn the_whole_yoso_step_matches_diffusers_for_the_full_and_turbo_timesteps() {
    let (m, g) = (model(), goldens());
    for t in [401, 0] {
        let decoded = m.decode_step(&g["image"], &g["noise"], t as f64).unwrap();
        assert_close(
            &format!("decoded_{t}"),
            &decoded,
            &g[&format!("decoded_{t}")],
        );
        let normal = m.predict(&g["image"], &g["noise"], t as f64).unwrap();
        assert_close(&format!("normal_{t}"), &normal, &g[&format!("normal_{t}")]);
    }
}

#[test]
fn loading_reports_the_ignored_zero_convs_and_nothing_else() {
    let m = model();
    let names: Vec<&str> = m
        .report
        .components
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(names, ["vae", "controlnet", "unet"]);
    for (name, r) in &m.report.components {
        if name == "controlnet" {
            assert!(r.file.ends_with("diffusion_pytorch_model.fp16.safetensors"));
            assert!(!r.ignored.is_empty());
            for key in &r.ignored {
                assert!(
                    key.starts_with("controlnet_down_blocks.")
                        || key.starts_with("controlnet_mid_block.")
                        || key.starts_with("controlnet_cond_embedding."),
                    "unexpectedly unused: {key}"
                );
            }
            assert!(r
                .ignored
                .iter()
                .any(|k| k.starts_with("controlnet_mid_block.")));
        } else {
            assert!(r.ignored.is_empty(), "{name} left {:?} unused", r.ignored);
        }
    }
}

#[test]
fn the_model_computes_in_f16_too_close_to_f32() {
    let g = goldens();
    // candle's CPU backend has f16 convolutions and matmuls; the result is
    // returned as f32. On this random-weight model f16 rounding moves the
    // normals by a few hundredths on average (the decoded vectors are far
    // from unit length, so normalising amplifies); a wrong layer would move
    // them by O(1).
    let m = Yoso::load(&data("tiny-yoso"), &Device::Cpu, DType::F16).unwrap();
    assert_eq!(m.dtype, DType::F16);
    let normal = m.predict(&g["image"], &g["noise"], 401.0).unwrap();
    let mean = (&normal - &g["normal_401"])
        .unwrap()
        .abs()
        .unwrap()
        .mean_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    eprintln!(
        "f16: mean |diff| {mean}, max {}",
        max_diff(&normal, &g["normal_401"])
    );
    assert!(mean < 0.01, "f16 normals differ by {mean} on average");
}
