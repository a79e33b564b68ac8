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
    hit_in_row(s, &row_setup(s, y), x)
}

/// What [`hit_in_row`] shares along one pixel row of one splat: `h_y` is
/// constant along a row and `h_x` linear in x, so the homogeneous
/// intersection is `q(x) = x (T_w × h_y) - T_u × h_y`.
#[derive(Clone, Copy, Debug)]
pub struct RowSetup {
    /// `h_y = y T_w - T_v`.
    pub hy: [Real; 3],
    qa: [Real; 3],
    qb: [Real; 3],
    /// `2 (y_c - y)²`.
    dy2: Real,
    /// Columns outside `span[0]..=span[1]` cannot contribute (a superset
    /// of the row's pixels with `min(ρ_3D, ρ_2D) ≤ ρ_cut`; may be empty).
    pub span: [Real; 2],
}

#[inline(always)]
fn cross(a: [Real; 3], b: [Real; 3]) -> [Real; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The row setup of splat `s` at pixel row `y`.
#[inline(always)]
pub fn row_setup(s: &Splat, y: Real) -> RowSetup {
    let mut r = row_setup_unspanned(s, y);
    r.span = row_span(s, r.qa, r.qb, r.dy2);
    r
}

/// [`row_setup`] without the column span (left as everything): for callers
/// that computed the span once already.
#[inline(always)]
pub fn row_setup_unspanned(s: &Splat, y: Real) -> RowSetup {
    let t = &s.t;
    let hy = [
        y * t[2][0] - t[1][0],
        y * t[2][1] - t[1][1],
        y * t[2][2] - t[1][2],
    ];
    let qa = cross(t[2], hy);
    let qb = cross(t[0], hy).map(|v| -v);
    let dy = s.centre_px[1] - y;
    let dy2 = 2.0 * dy * dy;
    RowSetup {
        hy,
        qa,
        qb,
        dy2,
        span: [Real::NEG_INFINITY, Real::INFINITY],
    }
}

/// The columns of a row where a splat can pass the `ρ ≤ ρ_cut` test: the
/// union of the disk's interval (`q_0² + q_1² ≤ ρ_cut q_2²`, a quadratic in
/// x) and the low-pass filter's (`2 (x_c - x)² + dy2 ≤ ρ_cut`), widened by
/// a pixel each way against rounding. Where the disk's set is not an
/// interval (a surfel seen nearly edge-on), everything.
#[allow(clippy::unnecessary_cast)]
fn row_span(s: &Splat, qa: [Real; 3], qb: [Real; 3], dy2: Real) -> [Real; 2] {
    // In f64: the quadratic's coefficients are squares of homography
    // entries (hundreds of pixels), and f32 cancellation in b² - 4ac lost
    // whole rows of real surfels.
    let r2 = s.rho_cut as f64;
    let (qa, qb) = (qa.map(|v| v as f64), qb.map(|v| v as f64));
    let lp = (r2 - dy2 as f64) * 0.5;
    let cx = s.centre_px[0] as f64;
    let low_pass = (lp >= 0.0).then(|| {
        let h = lp.sqrt();
        [cx - h, cx + h]
    });
    let a = qa[0] * qa[0] + qa[1] * qa[1] - r2 * qa[2] * qa[2];
    let b = 2.0 * (qa[0] * qb[0] + qa[1] * qb[1] - r2 * qa[2] * qb[2]);
    let c = qb[0] * qb[0] + qb[1] * qb[1] - r2 * qb[2] * qb[2];
    let scale = qa[0].abs().max(qa[1].abs()).max(qa[2].abs()).powi(2) * (1.0 + r2);
    let disk = if a > 1e-3 * scale {
        let disc = b * b - 4.0 * a * c;
        if disc < -1e-9 * (b * b + (4.0 * a * c).abs()) {
            None
        } else {
            let root = disc.max(0.0).sqrt();
            Some([(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)])
        }
    } else {
        Some([f64::NEG_INFINITY, f64::INFINITY])
    };
    let span = match (disk, low_pass) {
        (None, None) => return [1.0, -1.0],
        (Some(d), None) | (None, Some(d)) => [d[0] - 1.0, d[1] + 1.0],
        (Some(d), Some(l)) => [d[0].min(l[0]) - 1.0, d[1].max(l[1]) + 1.0],
    };
    if span[0].is_nan() || span[1].is_nan() {
        [Real::NEG_INFINITY, Real::INFINITY]
    } else {
        span.map(|v| v as Real)
    }
}

/// The columns `x0..x1` within `lo..hi` that `span` allows.
#[inline(always)]
pub fn clip_span(span: [Real; 2], lo: usize, hi: usize) -> (usize, usize) {
    if span[0].is_nan() || span[1].is_nan() || span[0] > span[1] {
        return (lo, lo);
    }
    let a = if span[0] > lo as Real {
        (span[0].floor() as usize).clamp(lo, hi)
    } else {
        lo
    };
    let b = if span[1] < hi as Real {
        (span[1].ceil() as usize + 1).clamp(a, hi)
    } else {
        hi
    };
    (a, b)
}

/// The hit at pixel `(x, y)` through the row setup of row `y` (`q` from
/// the row's linear form); [`hit`] in one call.
#[inline(always)]
pub fn hit_in_row(s: &Splat, r: &RowSetup, x: Real) -> Option<Hit> {
    let q2 = x * r.qa[2] + r.qb[2];
    if q2 == 0.0 {
        return None;
    }
    let inv = 1.0 / q2;
    let u = (x * r.qa[0] + r.qb[0]) * inv;
    let v = (x * r.qa[1] + r.qb[1]) * inv;
    let rho3 = u * u + v * v;
    let dx = s.centre_px[0] - x;
    let rho2 = 2.0 * dx * dx + r.dy2;
    let disk = rho3 <= rho2;
    let rho = if disk { rho3 } else { rho2 };
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(rho <= s.rho_cut) {
        return None;
    }
    let t = &s.t;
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
    let hx = [
        x * t[2][0] - t[0][0],
        x * t[2][1] - t[0][1],
        x * t[2][2] - t[0][2],
    ];
    Some(Hit {
        u,
        v,
        q2,
        hx,
        hy: r.hy,
        disk,
        g,
        alpha: if capped { MAX_ALPHA } else { a },
        capped,
        z,
    })
}
