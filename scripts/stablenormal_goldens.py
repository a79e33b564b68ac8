"""Reference goldens for relief-stablenormal (crates/stablenormal): StableNormal's YOSO step on
tiny random-weight models.

What it makes (all under crates/stablenormal/tests/data/):
  tiny-yoso/                      a diffusers multi-folder model, laid out like the real
                                  Stable-X/yoso-normal-v0-3 folder (model_index.json, unet/,
                                  controlnet/ with only the fp16 variant and _class_name
                                  "ControlNetVAEModel", vae/, scheduler/) plus
                                  prompt_embeds.safetensors (stands in for the CLIP embedding
                                  of the empty prompt);
  tiny-yoso-golden.safetensors    float32 inputs and reference outputs of every stage;
  PROVENANCE.md                   what each file is, the formulas, versions and sizes.

Every parameter of the three models is overwritten with random values (diffusers starts the
zero-convs, conv_out, the transformers' proj_out ... at zero), so that no path is trivially
zero. The goldens are computed from the models as reloaded from the files on disk (controlnet:
fp16 weights upcast to fp32), and checked to match the in-memory models bit for bit.

The ControlNetVAEModel forward is not in diffusers; `controlnet_vae_forward` below is written
from the facts in shared/reference/stablenormal.md section 1.4, following diffusers'
ControlNetModel.forward: the image latent is the `sample` fed to conv_in, no conditioning
embedding is added, the zero-convs controlnet_down_blocks / controlnet_mid_block are not
applied, and the raw down-path residuals (conv_in output first) and the raw mid-block output
are returned, each times conditioning_scale (1.0).

Hand check, not run in CI (needs torch, diffusers, safetensors, numpy from PyPI):

    python3 -m venv /work/venv-sn
    /work/venv-sn/bin/pip install torch diffusers safetensors numpy
    /work/venv-sn/bin/python scripts/stablenormal_goldens.py

Run with torch 2.16.0 (+cu132 wheel, run on the CPU), diffusers 0.43.0, safetensors 0.8.0,
numpy 2.4.6, Python 3.11.7. Deterministic: torch.manual_seed(0), one CPU thread, float32.
"""

import hashlib
import json
import os
import platform
import shutil
import sys

import numpy as np
import safetensors
import torch
import diffusers
from diffusers import AutoencoderKL, ControlNetModel, DDIMScheduler, UNet2DConditionModel
from safetensors.torch import load_file, save_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "crates", "stablenormal", "tests", "data")
MODEL = os.path.join(DATA, "tiny-yoso")
GOLDEN = os.path.join(DATA, "tiny-yoso-golden.safetensors")
PROVENANCE = os.path.join(DATA, "PROVENANCE.md")
DATE = "2026-12-22"
SEED = 0
TIMESTEPS = (401, 0)
CONDITIONING_SCALE = 1.0
IMAGE_SHAPE = (1, 3, 48, 64)
LATENT_SHAPE = (1, 4, 6, 8)
PROMPT_SHAPE = (1, 77, 24)

UNET_KW = dict(
    sample_size=8,
    in_channels=4,
    out_channels=4,
    down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"),
    up_block_types=("UpBlock2D", "CrossAttnUpBlock2D"),
    block_out_channels=(32, 64),
    layers_per_block=2,
    attention_head_dim=(2, 4),
    cross_attention_dim=24,
    norm_num_groups=32,
    use_linear_projection=True,
)
CONTROLNET_KW = dict(
    in_channels=4,
    conditioning_channels=3,
    down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"),
    block_out_channels=(32, 64),
    layers_per_block=2,
    attention_head_dim=(2, 4),
    cross_attention_dim=24,
    norm_num_groups=32,
    use_linear_projection=True,
    conditioning_embedding_out_channels=(8, 16),
)
VAE_KW = dict(
    in_channels=3,
    out_channels=3,
    down_block_types=("DownEncoderBlock2D",) * 4,
    up_block_types=("UpDecoderBlock2D",) * 4,
    block_out_channels=(8, 16, 16, 16),
    layers_per_block=1,
    latent_channels=4,
    norm_num_groups=4,
    sample_size=64,
)
SCHEDULER_KW = dict(
    num_train_timesteps=1000,
    beta_start=0.00085,
    beta_end=0.012,
    beta_schedule="scaled_linear",
    prediction_type="sample",
    timestep_spacing="leading",
    steps_offset=0,
    clip_sample=False,
    set_alpha_to_one=False,
)
CONTROLNET_WEIGHTS = "diffusion_pytorch_model.fp16.safetensors"


@torch.no_grad()
def randomize(model):
    """Overwrite every parameter: norm weights 1 + 0.1 N(0,1), norm biases 0.1 N(0,1), other
    weights N(0, 1/fan_in) (fan_in = in_features * kernel area), other biases 0.1 N(0,1)."""
    norm_types = (torch.nn.GroupNorm, torch.nn.LayerNorm)
    norm_params = set()
    for module in model.modules():
        if isinstance(module, norm_types):
            for p in module.parameters(recurse=False):
                norm_params.add(id(p))
    count = 0
    for name, p in model.named_parameters():
        if id(p) in norm_params:
            if name.endswith("weight"):
                p.copy_(1.0 + 0.1 * torch.randn_like(p))
            else:
                p.copy_(0.1 * torch.randn_like(p))
        elif p.dim() >= 2:
            fan_in = p[0].numel()
            p.copy_(torch.randn_like(p) / fan_in**0.5)
        else:
            p.copy_(0.1 * torch.randn_like(p))
        count += 1
    assert count == len(list(model.parameters()))
    for name, p in model.named_parameters():
        assert p.abs().max() > 0, name


@torch.no_grad()
def controlnet_vae_forward(controlnet, sample, timestep, encoder_hidden_states, conditioning_scale=1.0):
    """StableNormal's ControlNetVAEModel.forward, as a function on a diffusers ControlNetModel
    (shared/reference/stablenormal.md section 1.4): diffusers' ControlNetModel.forward with the
    image latent as `sample`, no controlnet_cond embedding, no zero-convs. Returns (down, mid):
    the raw down-path residuals (conv_in output first) and the raw mid-block output, each times
    conditioning_scale."""
    # 1. time (as in ControlNetModel.forward: int timestep -> int64 tensor, broadcast to batch)
    timesteps = timestep
    if not torch.is_tensor(timesteps):
        dtype = torch.float64 if isinstance(timestep, float) else torch.int64
        timesteps = torch.tensor([timesteps], dtype=dtype, device=sample.device)
    elif len(timesteps.shape) == 0:
        timesteps = timesteps[None].to(sample.device)
    timesteps = timesteps.expand(sample.shape[0])
    t_emb = controlnet.time_proj(timesteps).to(dtype=sample.dtype)
    emb = controlnet.time_embedding(t_emb, None)
    assert controlnet.class_embedding is None and controlnet.config.addition_embed_type is None

    # 2. pre-process: conv_in on the 4-channel latent; NO controlnet_cond_embedding
    sample = controlnet.conv_in(sample)

    # 3. down
    down_block_res_samples = (sample,)
    for downsample_block in controlnet.down_blocks:
        if getattr(downsample_block, "has_cross_attention", False):
            sample, res_samples = downsample_block(
                hidden_states=sample, temb=emb, encoder_hidden_states=encoder_hidden_states
            )
        else:
            sample, res_samples = downsample_block(hidden_states=sample, temb=emb)
        down_block_res_samples += res_samples

    # 4. mid
    if getattr(controlnet.mid_block, "has_cross_attention", False):
        sample = controlnet.mid_block(sample, emb, encoder_hidden_states=encoder_hidden_states)
    else:
        sample = controlnet.mid_block(sample, emb)

    # 5. zero-convs (controlnet_down_blocks, controlnet_mid_block) are discarded
    # 6. scaling
    down = [s * conditioning_scale for s in down_block_res_samples]
    mid = sample * conditioning_scale
    return down, mid


def expected_residual_count(cfg):
    n = 1  # conv_in
    for i, _ in enumerate(cfg["down_block_types"]):
        n += cfg["layers_per_block"]
        if i < len(cfg["down_block_types"]) - 1:
            n += 1  # downsampler
    return n


@torch.no_grad()
def yoso_goldens(unet, controlnet, vae, image, noise, prompt_embeds):
    sf = vae.config.scaling_factor
    out = {"image": image, "noise": noise}
    latent = vae.encode(image).latent_dist.mode() * sf
    out["vae_latent"] = latent
    out["vae_decoded"] = vae.decode(latent / sf).sample
    n_res = expected_residual_count(dict(unet.config))
    for t in TIMESTEPS:
        down, mid = controlnet_vae_forward(controlnet, latent, t, prompt_embeds, CONDITIONING_SCALE)
        assert len(down) == n_res == len(controlnet.controlnet_down_blocks), (len(down), n_res)
        for i, d in enumerate(down):
            out[f"cn_down_{t}_{i}"] = d
        out[f"cn_mid_{t}"] = mid
        x0 = unet(
            noise,
            t,
            encoder_hidden_states=prompt_embeds,
            down_block_additional_residuals=down,
            mid_block_additional_residual=mid,
        ).sample
        out[f"unet_{t}"] = x0
        out[f"unet_plain_{t}"] = unet(noise, t, encoder_hidden_states=prompt_embeds).sample
        decoded = vae.decode(x0 / sf).sample
        out[f"decoded_{t}"] = decoded
        out[f"normal_{t}"] = decoded / decoded.norm(dim=1, keepdim=True).clamp(min=1e-6)
    return {k: v.detach().contiguous().float() for k, v in out.items()}


def load_from_disk():
    unet = UNet2DConditionModel.from_pretrained(
        os.path.join(MODEL, "unet"), variant="fp16", torch_dtype=torch.float32
    ).eval()
    vae = AutoencoderKL.from_pretrained(os.path.join(MODEL, "vae")).float().eval()
    # controlnet: config _class_name is ControlNetVAEModel (not in diffusers); build a
    # ControlNetModel from the config and load the fp16 file by hand, upcast to fp32 ...
    cn_dir = os.path.join(MODEL, "controlnet")
    cfg = ControlNetModel.load_config(cn_dir)
    cn = ControlNetModel.from_config(cfg).float().eval()
    sd16 = load_file(os.path.join(cn_dir, CONTROLNET_WEIGHTS))
    assert all(v.dtype == torch.float16 for v in sd16.values())
    missing, unexpected = cn.load_state_dict({k: v.float() for k, v in sd16.items()}, strict=True)
    assert not missing and not unexpected
    # ... and check diffusers' own from_pretrained(variant="fp16") gives the same weights
    cn2 = ControlNetModel.from_pretrained(cn_dir, variant="fp16", torch_dtype=torch.float32).eval()
    sd_a, sd_b = cn.state_dict(), cn2.state_dict()
    assert sd_a.keys() == sd_b.keys()
    for k in sd_a:
        assert sd_a[k].dtype == sd_b[k].dtype == torch.float32 and torch.equal(sd_a[k], sd_b[k]), k
    prompt_embeds = load_file(os.path.join(MODEL, "prompt_embeds.safetensors"))["prompt_embeds"]
    return unet, cn, vae, prompt_embeds


def dir_size(path):
    total = 0
    for base, _, files in os.walk(path):
        for f in files:
            total += os.path.getsize(os.path.join(base, f))
    return total


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def main():
    torch.set_num_threads(1)
    torch.manual_seed(SEED)

    # ---- models, random weights ----------------------------------------------------------
    unet = UNet2DConditionModel(**UNET_KW).eval()
    controlnet = ControlNetModel(**CONTROLNET_KW).eval()
    vae = AutoencoderKL(**VAE_KW).eval()
    assert vae.config.scaling_factor == 0.18215
    for m in (unet, controlnet, vae):
        randomize(m)
    prompt_embeds = torch.randn(PROMPT_SHAPE)
    image = torch.rand(IMAGE_SHAPE) * 2.0 - 1.0
    noise = torch.randn(LATENT_SHAPE)

    # ---- write the model folder ----------------------------------------------------------
    if os.path.isdir(MODEL):
        shutil.rmtree(MODEL)
    os.makedirs(MODEL)
    # The UNet is written as the fp16 variant only too (as the published folders hold it),
    # which keeps the goldens small; the in-memory copy then holds the rounded weights.
    unet = unet.half()
    unet.save_pretrained(os.path.join(MODEL, "unet"), safe_serialization=True, variant="fp16")
    unet = unet.float()
    vae.save_pretrained(os.path.join(MODEL, "vae"), safe_serialization=True)
    controlnet = controlnet.half()
    cn_dir = os.path.join(MODEL, "controlnet")
    controlnet.save_pretrained(cn_dir, safe_serialization=True, variant="fp16")
    controlnet = controlnet.float()  # in-memory copy now holds the fp16-rounded weights
    with open(os.path.join(cn_dir, "config.json")) as f:
        cn_cfg = json.load(f)
    cn_cfg["_class_name"] = "ControlNetVAEModel"
    with open(os.path.join(cn_dir, "config.json"), "w") as f:
        json.dump(cn_cfg, f, indent=2, sort_keys=True)
        f.write("\n")
    assert sorted(os.listdir(cn_dir)) == ["config.json", CONTROLNET_WEIGHTS], os.listdir(cn_dir)
    cn_keys = load_file(os.path.join(cn_dir, CONTROLNET_WEIGHTS)).keys()
    for prefix in ("controlnet_down_blocks.", "controlnet_mid_block.", "controlnet_cond_embedding."):
        assert any(k.startswith(prefix) for k in cn_keys), prefix
    DDIMScheduler(**SCHEDULER_KW).save_pretrained(os.path.join(MODEL, "scheduler"))
    save_file(
        {"prompt_embeds": prompt_embeds.contiguous()},
        os.path.join(MODEL, "prompt_embeds.safetensors"),
    )
    model_index = {
        "_class_name": "YOSONormalsPipeline",
        "_diffusers_version": diffusers.__version__,
        "controlnet": ["controlnetvae", "ControlNetVAEModel"],
        "scheduler": ["diffusers", "DDIMScheduler"],
        "text_encoder": [None, None],
        "tokenizer": [None, None],
        "unet": ["diffusers", "UNet2DConditionModel"],
        "vae": ["diffusers", "AutoencoderKL"],
    }
    with open(os.path.join(MODEL, "model_index.json"), "w") as f:
        json.dump(model_index, f, indent=2)
        f.write("\n")

    # ---- goldens from the files on disk; in-memory models must agree bit for bit -----------
    d_unet, d_cn, d_vae, d_prompt = load_from_disk()
    assert torch.equal(d_prompt, prompt_embeds)
    golden = yoso_goldens(d_unet, d_cn, d_vae, image, noise, d_prompt)
    mem = yoso_goldens(unet, controlnet, vae, image, noise, prompt_embeds)
    assert golden.keys() == mem.keys()
    for k in golden:
        assert torch.equal(golden[k], mem[k]), f"{k}: disk and memory differ"
    for k, v in golden.items():
        assert torch.isfinite(v).all(), k
    for t in TIMESTEPS:
        m = golden[f"decoded_{t}"].abs().max().item()
        assert 0.1 <= m <= 10.0, (t, m)
        # the residuals matter: x0 with and without them differ by O(1)
        diff = (golden[f"unet_{t}"] - golden[f"unet_plain_{t}"]).abs().max().item()
        assert diff > 0.1, (t, diff)
    assert not torch.equal(golden["unet_401"], golden["unet_0"])
    save_file(golden, GOLDEN)
    reread = load_file(GOLDEN)
    for k in golden:
        assert torch.equal(reread[k], golden[k]), k

    # ---- report -------------------------------------------------------------------------
    rows = []
    for k, v in golden.items():
        rows.append((k, list(v.shape), v.abs().max().item()))
        print(f"{k:18s} {str(list(v.shape)):16s} max|v| = {v.abs().max().item():.6g}")
    files = []
    for base, _, fs in sorted(os.walk(MODEL)):
        for f in sorted(fs):
            p = os.path.join(base, f)
            files.append((os.path.relpath(p, DATA), os.path.getsize(p), sha256(p)))
    files.append((os.path.relpath(GOLDEN, DATA), os.path.getsize(GOLDEN), sha256(GOLDEN)))
    for name, size, _ in files:
        print(f"{size:9d}  {name}")
    n_params = {
        "unet": sum(p.numel() for p in unet.parameters()),
        "controlnet": sum(p.numel() for p in controlnet.parameters()),
        "vae": sum(p.numel() for p in vae.parameters()),
    }
    print("params:", n_params)
    print(f"tiny-yoso/ {dir_size(MODEL)} bytes, golden {os.path.getsize(GOLDEN)} bytes")
    write_provenance(rows, files, n_params, cn_cfg)


def write_provenance(rows, files, n_params, cn_cfg):
    def j(d):
        return json.dumps(d)

    lines = [
        "# tests/data: provenance",
        "",
        "Made by `scripts/stablenormal_goldens.py` (run from the repository root):",
        "",
        "    python3 -m venv /work/venv-sn",
        "    /work/venv-sn/bin/pip install torch diffusers safetensors numpy",
        "    /work/venv-sn/bin/python scripts/stablenormal_goldens.py",
        "",
        f"- Date: {DATE}. Seed: `torch.manual_seed({SEED})`, `torch.set_num_threads(1)`, CPU, float32, `torch.no_grad()`.",
        f"- Versions: torch {torch.__version__}, diffusers {diffusers.__version__}, safetensors "
        f"{safetensors.__version__}, numpy {np.__version__}, Python {platform.python_version()}.",
        "- Licences: StableNormal and diffusers are Apache-2.0. All weights here are random; nothing "
        "was downloaded from a model hub.",
        "- The ControlNetVAEModel forward (`controlnet_vae_forward` in the script) is not in diffusers; it was "
        "written from the facts in shared/reference/stablenormal.md section 1.4, following diffusers' "
        "`ControlNetModel.forward`.",
        "",
        "## Files",
        "",
        "`tiny-yoso/` is a diffusers multi-folder model laid out like Stable-X/yoso-normal-v0-3:",
        "",
        "- `model_index.json`: `_class_name` YOSONormalsPipeline; text_encoder and tokenizer are `[null, null]` "
        "(the prompt embedding is shipped instead).",
        f"- `unet/`: `UNet2DConditionModel(**{j(UNET_KW)})`, fp16 variant only (`diffusion_pytorch_model.fp16.safetensors`, upcast to fp32 for the reference; norm_num_groups 32 because candle 0.11's DownBlock2D/UpBlock2D resnets always use 32 groups) "
        "`diffusion_pytorch_model.safetensors`, written by `save_pretrained(safe_serialization=True)`.",
        f"- `controlnet/`: `ControlNetModel(**{j(CONTROLNET_KW)})`, converted with `.half()` and written "
        "by `save_pretrained(safe_serialization=True, variant=\"fp16\")`: only "
        "`diffusion_pytorch_model.fp16.safetensors` (all float16). Its config.json's `_class_name` was then "
        "changed to `ControlNetVAEModel` (as in the real StableNormal folder). The file still holds the "
        "unused `controlnet_cond_embedding.*`, `controlnet_down_blocks.*` and `controlnet_mid_block.*`; "
        "a loader must ignore them.",
        f"- `vae/`: `AutoencoderKL(**{j(VAE_KW)})`, fp32, scaling_factor 0.18215, downsampling factor 8.",
        f"- `scheduler/scheduler_config.json`: `DDIMScheduler(**{j(SCHEDULER_KW)})` (not used by the goldens).",
        f"- `prompt_embeds.safetensors`: one float32 tensor `prompt_embeds` {list(PROMPT_SHAPE)}, N(0,1); "
        "stands in for the CLIP embedding of the empty prompt.",
        "",
        f"Parameter counts: {j(n_params)}.",
        "",
        "Random weights (every parameter of the three models, in the order unet, controlnet, vae, each in "
        "`named_parameters()` order): GroupNorm/LayerNorm weights 1 + 0.1 N(0,1), their biases 0.1 N(0,1); "
        "other weights N(0,1)/sqrt(fan_in) with fan_in = in_features x kernel area; other biases 0.1 N(0,1). "
        "Then, from the same generator: prompt_embeds = randn, image = 2 rand - 1, noise = randn.",
        "",
        "## Goldens (`tiny-yoso-golden.safetensors`, all float32)",
        "",
        "Computed from the models as reloaded from the files on disk (controlnet: the fp16 file loaded into a "
        "`ControlNetModel` built from its config.json and upcast to fp32; this was also checked to equal "
        "`ControlNetModel.from_pretrained(dir, variant=\"fp16\", torch_dtype=float32)`), and checked to equal the "
        "in-memory models' outputs bit for bit. With sf = vae.config.scaling_factor = 0.18215:",
        "",
        "- `image` [1,3,48,64]: uniform in [-1,1]. `noise` [1,4,6,8]: N(0,1).",
        "- `vae_latent` = `vae.encode(image).latent_dist.mode() * sf` (mode = mean; quant_conv applied).",
        "- `vae_decoded` = `vae.decode(vae_latent / sf).sample` (post_quant_conv applied).",
        "- For t in (401, 0), with `down, mid = controlnet_vae(controlnet, vae_latent, t, prompt_embeds, conditioning_scale=1.0)`:",
        "  - `cn_down_{t}_{i}`, i = 0..5: the raw down-path residuals: i = 0 is conv_in's output, then each "
        "resnet(+transformer) output and the downsampler output of every down block (1 + 3 + 2 = 6, the "
        "UNet's `down_block_res_samples` count). No controlnet_cond embedding, no zero-convs; times 1.0.",
        "  - `cn_mid_{t}`: the raw mid-block (UNetMidBlock2DCrossAttn) output, no controlnet_mid_block; times 1.0.",
        "  - `unet_{t}` = `unet(noise, t, encoder_hidden_states=prompt_embeds, down_block_additional_residuals=down, "
        "mid_block_additional_residual=mid).sample` (the x0 latent).",
        "  - `unet_plain_{t}` = `unet(noise, t, encoder_hidden_states=prompt_embeds).sample` (no residuals).",
        "  - `decoded_{t}` = `vae.decode(unet_{t} / sf).sample`.",
        "  - `normal_{t}` = `decoded_{t} / decoded_{t}.norm(dim=1, keepdim=True).clamp(min=1e-6)`.",
        "- Timesteps are passed as Python ints (diffusers makes an int64 tensor); the time embedding is "
        "`Timesteps(16, flip_sin_to_cos=True, freq_shift=0)` then `TimestepEmbedding(16, 64)`.",
        "",
        "| key | shape | max abs |",
        "| --- | --- | --- |",
    ]
    for k, shape, m in rows:
        lines.append(f"| `{k}` | {shape} | {m:.6g} |")
    lines += ["", "## Sizes and SHA-256", "", "| file | bytes | sha256 |", "| --- | --- | --- |"]
    for name, size, h in files:
        lines.append(f"| `{name}` | {size} | `{h}` |")
    lines += [
        "",
        "## config.json fields as diffusers wrote them (controlnet)",
        "",
        "```json",
        json.dumps(cn_cfg, indent=2, sort_keys=True),
        "```",
        "",
    ]
    with open(PROVENANCE, "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
