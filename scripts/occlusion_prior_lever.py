#!/usr/bin/env python3
"""Issue 18's lever, measured: how many ground-truth depth pixels per part
(`--depth-prior`) fix the relative depths of the parts of an occlusion-suite
scene (`recon synth diligent --suite occlusion`), per method.

For N in --counts, draws N mask pixels per part (`parts.png`) at random
(seeded, away from the part's border so each sees that part's surface),
writes them as a prior (`.npy`, NaN elsewhere) and runs `bini integrate`
with the prior (optionally with Gaussian noise of --noise-mm) in three settings: the reference mode and the exact mode
with `--lambda1 1e6`, and cc with its default prior weight. Prints MADE
(BiNI protocol, mm) as a markdown table. Needs numpy and pillow.

    python3 scripts/occlusion_prior_lever.py SUITE_DIR OUT_DIR [--only occ10,occ13] [--counts 0,1,3,10,30] [--seed 0] [--methods reference,exact,cc] [--noise-mm 0]
"""
import argparse
import json
import os
import subprocess

import numpy as np
from PIL import Image

SETTINGS = [
    ("reference", ["--lambda1", "1e6"]),
    ("exact", ["--solver", "exact", "--lambda1", "1e6"]),
    ("cc", ["--method", "cc"]),
]


def interior(mask):
    """Pixels whose 8 neighbours are in the same mask."""
    m = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            m &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("suite")
    ap.add_argument("out")
    ap.add_argument("--bini", default="target/release/bini")
    ap.add_argument("--only", default="")
    ap.add_argument("--counts", default="0,1,3,10,30")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", default="reference,exact,cc", help="settings to run, of reference, exact, cc")
    ap.add_argument("--noise-mm", type=float, default=0.0, help="Gaussian noise (mm, sigma) added to each prior depth")
    a = ap.parse_args()
    settings = [st for st in SETTINGS if st[0] in a.methods.split(",")]
    counts = [int(c) for c in a.counts.split(",")]
    only = [s for s in a.only.split(",") if s]
    scenes = sorted(
        d
        for d in os.listdir(a.suite)
        if os.path.exists(os.path.join(a.suite, d, "parts.png"))
        and (not only or any(d.startswith(o) for o in only))
    )
    print("| scene | prior px per part | " + " | ".join(f"{n} MADE mm" for n, _ in settings) + " |")
    print("|---|---|" + "---|" * len(settings))
    for s in scenes:
        d = os.path.join(a.suite, s)
        gt = np.load(os.path.join(d, "depth_gt.npy")).astype(np.float64)
        parts = np.array(Image.open(os.path.join(d, "parts.png")))
        if parts.ndim == 3:
            parts = parts[..., 0]
        labels = [k for k in np.unique(parts) if k != 0]
        rng = np.random.default_rng(a.seed)
        for n in counts:
            prior = np.full(gt.shape, np.nan, dtype=np.float32)
            for k in labels:
                ys, xs = np.nonzero(interior(parts == k) & np.isfinite(gt))
                if n and len(ys):
                    pick = rng.choice(len(ys), size=min(n, len(ys)), replace=False)
                    noise = rng.normal(0.0, a.noise_mm, size=len(pick)) if a.noise_mm > 0 else 0.0
                    prior[ys[pick], xs[pick]] = gt[ys[pick], xs[pick]] + noise
            os.makedirs(os.path.join(a.out, s), exist_ok=True)
            prior_path = os.path.join(a.out, s, f"prior_{n}.npy")
            np.save(prior_path, prior)
            cells = []
            for name, extra in settings:
                out = os.path.join(a.out, s, f"{name}_{n}")
                cmd = [a.bini, "integrate", os.path.join(d, "normal_map.png"),
                       "--mask", os.path.join(d, "mask.png"), "-K", os.path.join(d, "K.txt"),
                       "--gt-depth", os.path.join(d, "depth_gt.npy"), "-o", out, "--json", "-q"]
                if n:
                    cmd += ["--depth-prior", prior_path]
                    cmd += extra
                else:
                    cmd += [x for x in extra if x in ("--solver", "exact", "--method", "cc")]
                r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
                cells.append(f"{r['metrics']['depth']['made_bini_protocol']:.3f}")
            print(f"| {s} | {n} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
