"""Independent golden for relief-surfel's SSIM (crates/surfel/src/loss/photometric.rs).

Computes, in float64, the SSIM of Wang et al. (IEEE TIP 2004) as the 3DGS/2DGS training
loss uses it: per channel, an 11x11 Gaussian window (sigma 1.5, normalised to sum 1), zero
padding of 5 px (the window sums at the border include zeros, like torch conv2d with
padding 5), C1 = 0.01^2, C2 = 0.03^2, mean over all pixels and channels. Unlike the Rust
code it convolves with the full 2-D window (scipy.signal.convolve2d, mode "same",
boundary "fill"), not two 1-D passes. The image pair is a fixed formula of (x, y, c),
the same as `golden_pair` in the Rust tests; x is the first image.

Hand check, not run in CI (needs numpy and scipy: `pip install numpy scipy`):

    python3 scripts/ssim_golden.py

Measured (numpy 2.4.6, scipy 1.17.1): ssim = 0.6342722896407449,
l1 = 0.13518876084260698, copied with this provenance into the Rust test
`ssim_matches_the_independent_python_golden`.
"""

import numpy as np
import scipy
from scipy.signal import convolve2d

WIDTH, HEIGHT = 32, 24
C1 = 0.01**2
C2 = 0.03**2


def golden_pair(width, height):
    """The pair (rendered, target), each of shape (3, height, width)."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    r = np.empty((3, height, width))
    t = np.empty((3, height, width))
    for c in range(3):
        r[c] = (
            0.5
            + 0.3 * np.sin(0.37 * x + 0.21 * y + 1.3 * c)
            + 0.15 * np.cos(0.9 * x - 0.45 * y + 0.7 * c)
        )
        t[c] = (
            0.5
            + 0.3 * np.sin(0.35 * x + 0.24 * y + 1.3 * c + 0.4)
            + 0.1 * np.cos(1.1 * x + 0.3 * y - 0.5 * c)
        )
    return r, t


def window():
    k = np.arange(11, dtype=np.float64) - 5.0
    g = np.exp(-(k**2) / (2.0 * 1.5**2))
    g /= g.sum()
    return np.outer(g, g)


def ssim(x, y):
    win = window()

    def conv(a):
        return convolve2d(a, win, mode="same", boundary="fill", fillvalue=0.0)

    maps = []
    for c in range(x.shape[0]):
        xc, yc = x[c], y[c]
        mu_x, mu_y = conv(xc), conv(yc)
        var_x = conv(xc * xc) - mu_x**2
        var_y = conv(yc * yc) - mu_y**2
        cov = conv(xc * yc) - mu_x * mu_y
        num = (2 * mu_x * mu_y + C1) * (2 * cov + C2)
        den = (mu_x**2 + mu_y**2 + C1) * (var_x + var_y + C2)
        maps.append(num / den)
    return float(np.mean(maps))


def main():
    r, t = golden_pair(WIDTH, HEIGHT)
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, {WIDTH}x{HEIGHT}")
    print(f"ssim = {ssim(r, t)!r}")
    print(f"l1 = {float(np.mean(np.abs(r - t)))!r}")


if __name__ == "__main__":
    main()
