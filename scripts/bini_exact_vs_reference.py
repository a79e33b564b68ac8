"""Independent check: does BiNI with an exact inner solve end below the reference?

A from-scratch BiNI for orthographic objects (no K.txt) (Cao et al., ECCV 2022) written from the facts in
../shared/reference/bini-upstream.md, not from the authors' code. It runs each object
three times: with the reference's inner solve (Jacobi-preconditioned CG, warm start,
relative tolerance 1e-3, at most 5000 iterations; here scipy's CG), with a direct sparse
solve (SuperLU) under the authors' stop rule, and with a direct solve under the stop window
of relief's exact mode; it prints the IRLS iterations and final energy of each beside the recorded
ones in ../shared/reference/bini-upstream/<object>/energy.npy.

Hand check, not run in CI (needs numpy, scipy, pypng: `pip install numpy scipy pypng`):

    python3 scripts/bini_exact_vs_reference.py ../shared/data/bini/Fig5_human ...

Measured (2026-12-18): the CG runs reproduce the recorded energies of Fig5_human,
supp_limitation2 and supp_limitation3 to all printed digits; the direct solves end higher
(2582.367673, 1083.903296, 589.953906), as relief's exact steps under the authors' rule
(`--solver exact --stop-window 1 --max-iter 150`) do. With the stop window of relief's
exact mode the direct solves end at 2576.617335 (72 iterations), 25.640968 (83) and
533.478211 (264), as `--solver exact` does (2576.617331, 25.640968, 533.478212).
"""

import sys

import numpy as np
import png  # pypng: reads 16-bit RGB PNGs as they are
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spl


def read_png(path):
    w, h, rows, info = png.Reader(filename=path).read()
    a = np.array([np.array(r) for r in rows]).reshape(h, w, info["planes"])
    return a, info["bitdepth"]


def load(folder):
    im, bits = read_png(f"{folder}/normal_map.png")
    normals = im[..., :3].astype(np.float64) / (2**bits - 1) * 2 - 1  # not renormalised
    m, _ = read_png(f"{folder}/mask.png")
    return normals, m[..., :3].max(-1) != 0


def difference_rows(normals, mask):
    """Up, down, right, left one-sided differences scaled by the centre's n_z = -B.

    Up and right are the positive axes. A row whose neighbour is outside the mask (or
    the image) is empty but keeps its right-hand side.
    """
    h, w = mask.shape
    index = -np.ones((h, w), int)
    index[mask] = np.arange(mask.sum())
    r, g, b = (normals[..., c][mask] for c in range(3))
    nz = -b
    rows, cols = np.nonzero(mask)
    n = len(rows)
    mats = []
    for dr, dc, sign in [(-1, 0, 1.0), (1, 0, -1.0), (0, 1, 1.0), (0, -1, -1.0)]:
        r2, c2 = rows + dr, cols + dc
        ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
        ok[ok] &= mask[r2[ok], c2[ok]]
        i = np.nonzero(ok)[0]
        j = index[r2[ok], c2[ok]]
        vals = np.concatenate([sign * nz[i], -sign * nz[i]])
        mats.append(sp.csr_matrix((vals, (np.concatenate([i, i]), np.concatenate([j, i]))), shape=(n, n)))
    return mats, np.concatenate([-g, -g, -r, -r])


def sigmoid(x, k):
    return 0.5 * (1.0 + np.tanh(0.5 * k * x))


def direct_solve(system, rhs):
    """Exact solve of the singular system (a free offset per connected part):
    one pixel of each part is held at 0 and the rest solved with SuperLU."""
    parts, label = csgraph.connected_components(system, directed=False)
    pinned = np.zeros(system.shape[0], bool)
    pinned[[np.flatnonzero(label == p)[0] for p in range(parts)]] = True
    free = ~pinned
    z = np.zeros(system.shape[0])
    z[free] = spl.spsolve(system[free][:, free].tocsc(), rhs[free])
    return z


def bini(folder, exact, k=2.0, tol=1e-4, max_iter=150, window=1):
    """IRLS; stops at step i when |E(i - window) - E(i)| / E(i - window) < window * tol
    (E(0) the energy before the first solve): window 1 is the authors' rule, 10 that of
    relief's exact mode (with max_iter 300)."""
    normals, mask = load(folder)
    (up, down, right, left), rhs_rows = difference_rows(normals, mask)
    a = sp.vstack([up, down, right, left]).tocsr()
    n = up.shape[0]
    z = np.zeros(n)
    w_u = np.full(n, 0.5)
    w_v = np.full(n, 0.5)
    energy = 0.5 * rhs_rows @ rhs_rows
    energies = []
    history = [energy]
    for _ in range(max_iter):
        weights = sp.diags(np.concatenate([w_u, 1 - w_u, w_v, 1 - w_v]))
        system = (a.T @ weights @ a).tocsr()
        rhs = a.T @ (weights @ rhs_rows)
        if exact:
            z = direct_solve(system, rhs)
        else:
            jacobi = sp.diags(1.0 / np.maximum(system.diagonal(), 1e-5))
            z, _ = spl.cg(system, rhs, x0=z, M=jacobi, rtol=1e-3, maxiter=5000)
        w_u = sigmoid((down @ z) ** 2 - (up @ z) ** 2, k)
        w_v = sigmoid((left @ z) ** 2 - (right @ z) ** 2, k)
        residual = a @ z - rhs_rows
        new = float(np.concatenate([w_u, 1 - w_u, w_v, 1 - w_v]) @ (residual * residual))
        energies.append(new)
        history.append(new)
        if len(history) > window:
            then = history[-1 - window]
            if abs(then - new) / then < window * tol:
                break
    return energies


def main(folders):
    for folder in folders:
        name = folder.rstrip("/").split("/")[-1]
        try:
            recorded = np.load(f"{folder}/../../../reference/bini-upstream/{name}/energy.npy")
            rec = f"recorded {len(recorded)} iterations, {recorded[-1]:.6f}"
        except OSError:
            rec = "no recorded energies"
        cg = bini(folder, exact=False)
        direct = bini(folder, exact=True)
        window = bini(folder, exact=True, max_iter=300, window=10)
        print(
            f"{name}: Jacobi CG {len(cg)} iterations, {cg[-1]:.6f}; "
            f"direct solve {len(direct)} iterations, {direct[-1]:.6f}; "
            f"direct solve, stop window 10: {len(window)} iterations, {window[-1]:.6f}; {rec}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
