//! One ray against one splat: the homogeneous-plane intersection and the
//! low-pass filter (2DGS paper Eq. 8-11).

use crate::project::{Splat, MIN_ALPHA, NEAR};
use crate::Real;

/// The largest alpha of one surfel (2DGS).
pub const MAX_ALPHA: Real = 0.99;

/// A pixel's intersection with a splat that contributes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Disk coordinates of the intersection.
    pub u: Real,
    /// Disk coordinates of the intersection.
    pub v: Real,
    /// The homogeneous intersection's last coordinate.
    pub q2: Real,
    /// `h_x = x T_w - T_u`.
    pub hx: [Real; 3],
    /// `h_y = y T_w - T_v`.
    pub hy: [Real; 3],
    /// True on the disk branch (`u² + v² ≤ ρ_2D`), false on the low-pass one.
    pub disk: bool,
    /// `exp(-ρ / 2)`.
    pub g: Real,
    /// `min(0.99, o g)`.
    pub alpha: Real,
    /// Whether alpha was capped at 0.99.
    pub capped: bool,
    /// Camera depth of the ray's intersection with the surfel's plane (on
    /// both branches, so that a plane of surfels renders its exact depth).
    pub z: Real,
}

/// The hit of pixel `(x, y)` on `s`, or `None` if it does not contribute
/// (no intersection, nearer than [`NEAR`], alpha below 1/255).
#[inline(always)]
pub fn hit(s: &Splat, x: Real, y: Real) -> Option<Hit> {
    let t = &s.t;
    let hx = [
        x * t[2][0] - t[0][0],
        x * t[2][1] - t[0][1],
        x * t[2][2] - t[0][2],
    ];
    let hy = [
        y * t[2][0] - t[1][0],
        y * t[2][1] - t[1][1],
        y * t[2][2] - t[1][2],
    ];
    let q = [
        hx[1] * hy[2] - hx[2] * hy[1],
        hx[2] * hy[0] - hx[0] * hy[2],
        hx[0] * hy[1] - hx[1] * hy[0],
    ];
    if q[2] == 0.0 {
        return None;
    }
    let inv = 1.0 / q[2];
    let u = q[0] * inv;
    let v = q[1] * inv;
    let rho3 = u * u + v * v;
    let dx = s.centre_px[0] - x;
    let dy = s.centre_px[1] - y;
    let rho2 = 2.0 * (dx * dx + dy * dy);
    let disk = rho3 <= rho2;
    let rho = if disk { rho3 } else { rho2 };
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(rho <= s.rho_cut) {
        return None; // o e^(-ρ/2) < 1/255 (also rejects NaN)
    }
    let z = u * t[2][0] + v * t[2][1] + t[2][2];
    if z < NEAR {
        return None;
    }
    let g = (-0.5 * rho).exp();
    let a = s.opacity * g;
    if a < MIN_ALPHA {
        return None;
    }
    let capped = a > MAX_ALPHA;
    Some(Hit {
        u,
        v,
        q2: q[2],
        hx,
        hy,
        disk,
        g,
        alpha: if capped { MAX_ALPHA } else { a },
        capped,
        z,
    })
}
