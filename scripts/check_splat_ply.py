#!/usr/bin/env python3
"""Check a splat PLY written by relief's `write_splat_ply` with plyfile.

Usage:
    cargo run -p relief-io --release --example splat_ply -- OUT.ply
    python3 scripts/check_splat_ply.py OUT.ply

Opens OUT.ply with plyfile (the reader 3DGS and 2DGS load point_cloud.ply
with) and checks that
- the file is binary_little_endian with one element, `vertex`, of 100 points;
- the vertex properties are all float32, in 2DGS's order: x y z nx ny nz
  f_dc_0..2 f_rest_0..44 opacity scale_0 scale_1 rot_0..3;
- every value equals the example's formula for point i (crates/io/examples/
  splat_ply.rs): position (i/2, -i/4, 1 + i/8), normal (0, 0, 1),
  f_dc (i/8, -i/16, 0.25), f_rest_k (i + k)/64, opacity i/16 - 2,
  scales (-i/32, -1 - i/32), rotation (1, 0, 0, i/128), exact in float32;
- 3DGS's way of reading f_rest (reshape to (N, 3, 15): channel-major) gives
  red's coefficients from f_rest_0..14.
Exits 1 if any check fails (listing every failure), 2 on bad usage.
Needs: numpy, plyfile (pip install numpy plyfile).
"""

import sys

import numpy as np
from plyfile import PlyData

N = 100
REST = 45


def expected_names():
    return (
        ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
        + [f"f_rest_{k}" for k in range(REST)]
        + ["opacity", "scale_0", "scale_1", "rot_0", "rot_1", "rot_2", "rot_3"]
    )


def expected_columns():
    i = np.arange(N, dtype=np.float32)
    one = np.ones(N, dtype=np.float32)
    zero = np.zeros(N, dtype=np.float32)
    cols = {
        "x": i / 2, "y": -i / 4, "z": 1 + i / 8,
        "nx": zero, "ny": zero, "nz": one,
        "f_dc_0": i / 8, "f_dc_1": -i / 16, "f_dc_2": 0.25 * one,
        "opacity": i / 16 - 2, "scale_0": -i / 32, "scale_1": -1 - i / 32,
        "rot_0": one, "rot_1": zero, "rot_2": zero, "rot_3": i / 128,
    }
    for k in range(REST):
        cols[f"f_rest_{k}"] = (i + np.float32(k)) / 64
    return {k: v.astype(np.float32) for k, v in cols.items()}


def check(path):
    failures = []
    ply = PlyData.read(path)
    if ply.text or ply.byte_order != "<":
        failures.append(f"format is not binary_little_endian (text={ply.text}, byte order {ply.byte_order!r})")
    names = [e.name for e in ply.elements]
    if names != ["vertex"]:
        failures.append(f"elements are {names}, expected ['vertex']")
        return failures
    vertex = ply["vertex"]
    if vertex.count != N:
        failures.append(f"{vertex.count} vertices, expected {N}")
    props = [p.name for p in vertex.properties]
    if props != expected_names():
        failures.append(f"properties are {props}")
    kinds = {p.val_dtype for p in vertex.properties}
    if kinds != {"f4"}:
        failures.append(f"property types are {sorted(kinds)}, expected all float32 ('f4')")
    data = vertex.data
    for name, want in expected_columns().items():
        if name not in data.dtype.names:
            failures.append(f"property {name} missing")
            continue
        got = np.asarray(data[name])
        if got.dtype != np.float32 or not np.array_equal(got, want):
            bad = int(np.argmax(got != want)) if got.shape == want.shape else -1
            failures.append(f"{name}: point {bad} is {got[bad] if bad >= 0 else got.shape}, expected {want[bad] if bad >= 0 else want.shape}")
    # 3DGS's load_ply: f_rest_* sorted by index, reshaped (N, 3, (deg+1)^2 - 1).
    rest = np.stack([np.asarray(data[f"f_rest_{k}"]) for k in range(REST)], axis=1)
    red = rest.reshape(N, 3, REST // 3)[:, 0, :]
    if not np.array_equal(red, rest[:, :15]):
        failures.append("3DGS's reshape does not give red's coefficients from f_rest_0..14")
    return failures


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    failures = check(sys.argv[1])
    if failures:
        for f in failures:
            print(f"FAIL {sys.argv[1]}: {f}")
        sys.exit(1)
    print(f"ok {sys.argv[1]}: {N} splats, {len(expected_names())} float32 properties in 2DGS's order, values exact")


if __name__ == "__main__":
    main()
