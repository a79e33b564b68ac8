#!/usr/bin/env python3
"""Issue 18's lever used the way `bini` asks for it: integrate with cc, give
the ground-truth depth at the sample pixel of every piece the map calls
unknown (`report.json` `cc.pieces.unknown[].sample`; in the first round also
at piece 1's), as a `col,row,depth` CSV (`--depth-prior anchors.csv`), and
integrate again, until the map names no unknown piece or --rounds is
reached. Prints per round the prior pixels, MADE (BiNI protocol, mm), the
unknown pieces and how many prior pixels the result misses
(`prior.agreement.over_tolerance`). Needs numpy.

    python3 scripts/occlusion_map_rounds.py SUITE_DIR OUT_DIR [--only occ07,occ13] [--rounds 4]
"""
import argparse
import json
import os
import subprocess

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("suite")
    ap.add_argument("out")
    ap.add_argument("--bini", default="target/release/bini")
    ap.add_argument("--only", default="")
    ap.add_argument("--rounds", type=int, default=4)
    a = ap.parse_args()
    only = [s for s in a.only.split(",") if s]
    scenes = sorted(
        s for s in os.listdir(a.suite)
        if os.path.exists(os.path.join(a.suite, s, "normal_map.png"))
        and (not only or any(s.startswith(o) for o in only))
    )
    print("| scene | round | prior px | MADE mm | unknown pieces (px) | prior px missed |")
    print("|---|---|---|---|---|---|")
    for s in scenes:
        d = os.path.join(a.suite, s)
        gt = np.load(os.path.join(d, "depth_gt.npy")).astype(np.float64)
        anchors = {}
        os.makedirs(os.path.join(a.out, s), exist_ok=True)
        for k in range(a.rounds + 1):
            out = os.path.join(a.out, s, f"round_{k}")
            cmd = [a.bini, "integrate", os.path.join(d, "normal_map.png"),
                   "--mask", os.path.join(d, "mask.png"), "-K", os.path.join(d, "K.txt"),
                   "--gt-depth", os.path.join(d, "depth_gt.npy"), "--method", "cc",
                   "-o", out, "--json", "-q"]
            if anchors:
                csv = os.path.join(a.out, s, f"anchors_{k}.csv")
                with open(csv, "w") as f:
                    f.write("col,row,depth\n")
                    for (c, r), z in sorted(anchors.items()):
                        f.write(f"{c},{r},{z!r}\n")
                cmd += ["--depth-prior", csv]
            r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
            pieces = r["cc"]["pieces"]
            unknown = pieces["unknown"]
            missed = r.get("prior", {}).get("agreement", {}).get("over_tolerance", "-")
            print(f"| {s} | {k} | {len(anchors)} | {r['metrics']['depth']['made_bini_protocol']:.3f} | "
                  f"{len(unknown)} ({sum(u['pixels'] for u in unknown)}) | {missed} |", flush=True)
            if not unknown or k == a.rounds:
                break
            picks = [u["sample"] for u in unknown]
            if k == 0 and pieces["known"]:
                picks.append(pieces["known"][0]["sample"])
            for c, row in picks:
                if np.isfinite(gt[row, c]) and gt[row, c] > 0:
                    anchors[(c, row)] = float(gt[row, c])


if __name__ == "__main__":
    main()
