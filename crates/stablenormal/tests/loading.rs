//! Bad model folders give one clear error naming the file and, for weights,
//! the tensor and both shapes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use relief_stablenormal::{DType, Device, Tensor, Yoso};

fn tiny() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny-yoso")
}

static N: AtomicU64 = AtomicU64::new(0);

/// A fresh copy of the tiny model folder.
fn copy_of_tiny() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "relief-sn-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    copy_dir(&tiny(), &dir);
    dir
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn load_err(dir: &Path) -> String {
    Yoso::load(dir, &Device::Cpu, DType::F32)
        .unwrap_err()
        .to_string()
}

/// Rewrites a safetensors file through `edit`.
fn edit_weights(path: &Path, edit: impl FnOnce(&mut HashMap<String, Tensor>)) {
    let mut t = candle_core::safetensors::load(path, &Device::Cpu).unwrap();
    edit(&mut t);
    candle_core::safetensors::save(&t, path).unwrap();
}

#[test]
fn a_missing_tensor_is_named_with_its_file() {
    let dir = copy_of_tiny();
    let file = dir.join("unet/diffusion_pytorch_model.fp16.safetensors");
    edit_weights(&file, |t| {
        t.remove("mid_block.resnets.0.conv1.weight").unwrap();
    });
    let e = load_err(&dir);
    assert!(
        e.contains("missing tensor `mid_block.resnets.0.conv1.weight`"),
        "{e}"
    );
    assert!(
        e.contains("unet/diffusion_pytorch_model.fp16.safetensors"),
        "{e}"
    );
}

#[test]
fn a_wrong_shape_names_both_shapes() {
    let dir = copy_of_tiny();
    let file = dir.join("vae/diffusion_pytorch_model.safetensors");
    edit_weights(&file, |t| {
        t.insert(
            "decoder.conv_out.weight".into(),
            Tensor::zeros((3, 8, 1, 1), DType::F32, &Device::Cpu).unwrap(),
        );
    });
    let e = load_err(&dir);
    assert!(
        e.contains("`decoder.conv_out.weight` has shape [3, 8, 1, 1]"),
        "{e}"
    );
    assert!(e.contains("the model needs [3, 8, 3, 3]"), "{e}");
    assert!(e.contains("vae/diffusion_pytorch_model.safetensors"), "{e}");
}

#[test]
fn a_truncated_weight_file_is_one_clear_error() {
    let dir = copy_of_tiny();
    let file = dir.join("controlnet/diffusion_pytorch_model.fp16.safetensors");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() - 1000]).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("controlnet/diffusion_pytorch_model.fp16.safetensors"),
        "{e}"
    );
    assert!(e.contains("truncated"), "{e}");
}

#[test]
fn extra_tensors_are_ignored_and_fp32_files_load_where_fp16_ones_were() {
    let dir = copy_of_tiny();
    // Replace the fp16 ControlNet file by an fp32 one with one more tensor.
    let fp16 = dir.join("controlnet/diffusion_pytorch_model.fp16.safetensors");
    let mut t = candle_core::safetensors::load(&fp16, &Device::Cpu).unwrap();
    for v in t.values_mut() {
        *v = v.to_dtype(DType::F32).unwrap();
    }
    t.insert(
        "some_future_head.weight".into(),
        Tensor::zeros(2, DType::F32, &Device::Cpu).unwrap(),
    );
    std::fs::remove_file(&fp16).unwrap();
    candle_core::safetensors::save(
        &t,
        dir.join("controlnet/diffusion_pytorch_model.safetensors"),
    )
    .unwrap();
    let m = Yoso::load(&dir, &Device::Cpu, DType::F32).unwrap();
    let (_, cn) = &m.report.components[1];
    assert!(cn.file.ends_with("diffusion_pytorch_model.safetensors"));
    assert!(cn.ignored.contains(&"some_future_head.weight".to_string()));
    // Same outputs as the fp16 original (upcast fp16 values are exact in f32).
    let orig = Yoso::load(&tiny(), &Device::Cpu, DType::F32).unwrap();
    let latent = Tensor::ones((1, 4, 2, 2), DType::F32, &Device::Cpu).unwrap();
    let a = m.residuals(&latent, 401.0).unwrap().mid;
    let b = orig.residuals(&latent, 401.0).unwrap().mid;
    let d: f32 = (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar()
        .unwrap();
    assert_eq!(d, 0.0);
}

#[test]
fn missing_parts_of_the_folder_say_what_is_missing() {
    let e = load_err(Path::new("/no/such/model"));
    assert!(
        e.contains("/no/such/model") && e.contains("no such model folder"),
        "{e}"
    );

    let dir = copy_of_tiny();
    std::fs::remove_file(dir.join("prompt_embeds.safetensors")).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("prompt_embeds.safetensors") && e.contains("stablenormal_prompt_embeds.py"),
        "{e}"
    );

    let dir = copy_of_tiny();
    std::fs::remove_dir_all(dir.join("unet")).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("unet") && e.contains("no such component folder"),
        "{e}"
    );

    let dir = copy_of_tiny();
    std::fs::remove_file(dir.join("vae/diffusion_pytorch_model.safetensors")).unwrap();
    let e = load_err(&dir);
    assert!(e.contains("vae") && e.contains("holds neither"), "{e}");

    let dir = copy_of_tiny();
    std::fs::write(dir.join("unet/config.json"), "{ not json").unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("unet/config.json") && e.contains("not JSON"),
        "{e}"
    );
}

#[test]
fn unsupported_configs_are_refused_by_name() {
    let dir = copy_of_tiny();
    let path = dir.join("unet/config.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["class_embed_type"] = "timestep".into();
    std::fs::write(&path, json.to_string()).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("class_embed_type") && e.contains("not supported"),
        "{e}"
    );

    let dir = copy_of_tiny();
    let path = dir.join("prompt_embeds.safetensors");
    edit_weights(&path, |t| {
        t.insert(
            "prompt_embeds".into(),
            Tensor::zeros((1, 77, 16), DType::F32, &Device::Cpu).unwrap(),
        );
    });
    let e = load_err(&dir);
    assert!(
        e.contains("[1, 77, 16]") && e.contains("[1, 77, 24]"),
        "{e}"
    );
}
