#!/usr/bin/env python3
"""Write the constant prompt embedding a StableNormal model folder needs.

relief runs no CLIP: StableNormal's prompt is a constant (the empty string
for YOSO, "The normal map" for SG-DRN), so its embedding is computed once,
here, with the model folder's own tokenizer and text encoder, exactly as
diffusers' Stable Diffusion pipelines encode a prompt (padding to the
tokenizer's 77 tokens, the text encoder's last hidden state):

    pip install torch transformers safetensors
    python3 scripts/stablenormal_prompt_embeds.py MODEL_DIR            # YOSO: ""
    python3 scripts/stablenormal_prompt_embeds.py MODEL_DIR --prompt "The normal map"

It writes MODEL_DIR/prompt_embeds.safetensors (tensor `prompt_embeds`,
float32, 1 x 77 x 1024 for SD 2.1's CLIP ViT-H) and refuses to overwrite an
existing one unless --force is given. Needs MODEL_DIR/tokenizer/ and
MODEL_DIR/text_encoder/ (the published yoso-normal-* folders have both).
"""

import argparse
import os
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model_dir")
    ap.add_argument("--prompt", default="", help='the prompt (YOSO: "", SG-DRN: "The normal map")')
    ap.add_argument("--force", action="store_true", help="overwrite an existing prompt_embeds.safetensors")
    args = ap.parse_args()

    import torch
    from safetensors.torch import save_file
    from transformers import CLIPTextModel, CLIPTokenizer

    out = os.path.join(args.model_dir, "prompt_embeds.safetensors")
    if os.path.exists(out) and not args.force:
        sys.exit(f"{out} exists; pass --force to overwrite it")
    tok_dir = os.path.join(args.model_dir, "tokenizer")
    enc_dir = os.path.join(args.model_dir, "text_encoder")
    for d in (tok_dir, enc_dir):
        if not os.path.isdir(d):
            sys.exit(f"{d} is missing: the model folder needs its tokenizer and text encoder once")
    tokenizer = CLIPTokenizer.from_pretrained(tok_dir)
    encoder = CLIPTextModel.from_pretrained(enc_dir, torch_dtype=torch.float32).eval()
    ids = tokenizer(
        args.prompt,
        padding="max_length",
        max_length=tokenizer.model_max_length,
        truncation=True,
        return_tensors="pt",
    ).input_ids
    with torch.no_grad():
        embeds = encoder(ids)[0].float().contiguous()
    tmp = out + ".tmp"
    save_file({"prompt_embeds": embeds}, tmp, metadata={"prompt": args.prompt})
    os.replace(tmp, out)
    print(f"{out}: prompt {args.prompt!r}, shape {list(embeds.shape)}")


if __name__ == "__main__":
    main()
