#!/usr/bin/env python3
"""How far the normals pin the offset between two planar faces that meet at a
crease (issue 18, occ12; docs/validation.md "occ12: the crease phase").

For a scene of `recon synth diligent` (Normal_gt.mat, depth_gt.npy, K.txt,
parts.png), takes the 8-neighbour edges from face A to face B (faces told apart
by their ground-truth normals rounded to 1/20; `--list` prints them per part)
and, per edge, the log depth ratio that the two tangent planes predict with the
crease at the first pixel, at the midpoint (cc's rule, `crates/bini/src/cc/
edges.rs`) and at the second pixel. Prints the offset of B against A that the
midpoint rule gives (mean over the edges, against the truth) and the window of
offsets that keeps every edge's true ratio inside its interval: what any rule on
these normals can know. In mm at the scene's depth. Needs numpy, scipy, pillow.

    python3 scripts/crease_window.py SCENE --list
    python3 scripts/crease_window.py SCENE FACE_A FACE_B [--parts PA PB]
"""
import argparse

import numpy as np
import scipy.io as sio
from PIL import Image


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("faces", nargs="*", type=int, help="face keys A B (see --list)")
    ap.add_argument("--parts", nargs=2, type=int, default=[0, 0], help="part labels of A and B (0: any)")
    ap.add_argument("--list", action="store_true", help="print the faces of each part")
    a = ap.parse_args()
    gt = np.load(f"{a.scene}/depth_gt.npy").astype(np.float64)
    n = sio.loadmat(f"{a.scene}/Normal_gt.mat")["Normal_gt"].astype(np.float64)
    parts = np.array(Image.open(f"{a.scene}/parts.png")).astype(int)
    if parts.ndim == 3:
        parts = parts[..., 0]
    q = np.round(n * 20).astype(int)
    key = q[..., 0] * 10000 + q[..., 1] * 100 + q[..., 2]
    m = gt > 0
    if a.list:
        for p in np.unique(parts[m]):
            ks, cs = np.unique(key[m & (parts == p)], return_counts=True)
            top = sorted(zip(cs, ks), reverse=True)[:6]
            print(f"part {p}: " + ", ".join(f"face {k} ({c} px)" for c, k in top))
        return
    if len(a.faces) != 2:
        ap.error("give two face keys, or --list")
    # OpenGL-frame normals (DiLiGenT) to the camera frame of K: (x, -y, -z).
    nc = np.stack([n[..., 0], -n[..., 1], -n[..., 2]], -1)
    k = np.loadtxt(f"{a.scene}/K.txt")
    h, w = gt.shape
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    ray = np.stack([(cols - k[0, 2]) / k[0, 0], (rows - k[1, 2]) / k[1, 1], np.ones((h, w))], -1)

    def face(f, p):
        return m & (key == f) & ((parts == p) | (p == 0))

    fa, fb = face(a.faces[0], a.parts[0]), face(a.faces[1], a.parts[1])
    lo, mid, hi, true = [], [], [], []
    for dc, dr in [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]:
        ra = slice(max(0, -dr), h - max(0, dr))
        ca = slice(max(0, -dc), w - max(0, dc))
        rb = slice(max(0, dr), h - max(0, -dr))
        cb = slice(max(0, dc), w - max(0, -dc))
        sel = fa[ra, ca] & fb[rb, cb]
        na, nb = nc[ra, ca][sel], nc[rb, cb][sel]
        r_a, r_b = ray[ra, ca][sel], ray[rb, cb][sel]

        def ratio(t):
            r_t = (1 - t) * r_a + t * r_b
            return np.log((na * r_t).sum(-1) * (nb * r_b).sum(-1) / ((na * r_a).sum(-1) * (nb * r_t).sum(-1)))

        l0, l1 = ratio(0.0), ratio(1.0)
        lo.append(np.minimum(l0, l1))
        hi.append(np.maximum(l0, l1))
        mid.append(ratio(0.5))
        true.append(np.log(gt[ra, ca][sel] / gt[rb, cb][sel]))
    lo, mid, hi, true = (np.concatenate(x) for x in (lo, mid, hi, true))
    if len(true) == 0:
        raise SystemExit("the two faces share no edge")
    z_mm = np.median(gt[fa | fb])
    print(f"{len(true)} edges from face {a.faces[0]} to {a.faces[1]}, depth {z_mm:.0f} mm")
    print(f"true ratio inside its interval: {np.mean((true >= lo - 1e-9) & (true <= hi + 1e-9)) * 100:.1f} % of edges")
    print(f"midpoint rule: offset of B {np.mean(mid - true) * z_mm:+.3f} mm against the truth")
    print(f"one edge's interval: {np.median(hi - lo) * z_mm:.3f} mm (median)")
    print(f"window over all edges: [{(lo - true).max() * z_mm:+.3f}, {(hi - true).min() * z_mm:+.3f}] mm around the truth")


if __name__ == "__main__":
    main()
