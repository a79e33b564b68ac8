//! The direct solver (`Solver::Direct`, faer's sparse Cholesky) as the oracle
//! of the exact mode: on analytic surfaces both run the same IRLS trajectory
//! (same steps, same energy, same depth to the exact mode's inner
//! tolerance); on a plane the direct one is exact to round-off; free
//! constants, priors and bad input are handled.

mod common;

use common::{sphere_cap, whole, H, W};
use relief_bini::{integrate, BiniError, BiniParams, DepthPrior, Solver};
use relief_geom::{Grid, Mask, Projection};
use relief_metrics::{relative_rmse_ls, Alignment};
use relief_synth::{default_orthographic, default_perspective, render, Surface};

fn projections() -> [(Projection, Alignment); 2] {
    [
        (default_orthographic(), Alignment::Offset),
        (default_perspective(W, H), Alignment::Scale),
    ]
}

/// The largest depth difference over the depth range, in the integrated
/// variable (log-depth in perspective, where the gauge is a scale).
fn max_difference_over_range(a: &Grid<f64>, b: &Grid<f64>, log: bool) -> f64 {
    let v = |d: f64| if log { d.ln() } else { d };
    let (mut lo, mut hi, mut diff) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for (&x, &y) in a.as_slice().iter().zip(b.as_slice()) {
        assert_eq!(x.is_finite(), y.is_finite(), "same domain");
        if x.is_finite() {
            lo = lo.min(v(y));
            hi = hi.max(v(y));
            diff = diff.max((v(x) - v(y)).abs());
        }
    }
    diff / (hi - lo)
}

/// Both modes share the stop rule (window 10, cap 300) and the gauge rule,
/// so their outputs compare without any alignment. The exact mode stops its
/// inner CG at a relative residual of 1e-6: its depth is within about that
/// fraction of the range times the system's amplification of a residual,
/// which is small on these smooth, well-connected masks (measured: 1.1e-7 at
/// most), so 1e-6 of the depth range is a bound with a margin. The final
/// energy (reweighted from the final depth) moves by about the same relative
/// amount (measured: 2.6e-8 at most): 1e-6 relative as well.
#[test]
fn direct_and_exact_agree_on_plane_and_sphere() {
    for surface in [Surface::plane_default(), sphere_cap()] {
        for (projection, _) in projections() {
            let r = render(&surface, W, H, &projection);
            let exact = integrate(&r.normals, &r.mask, &projection, &BiniParams::exact()).unwrap();
            let direct =
                integrate(&r.normals, &r.mask, &projection, &BiniParams::direct()).unwrap();
            assert_eq!(direct.info.solver, Solver::Direct);
            let (ee, ed) = (exact.info.energy(), direct.info.energy());
            let energy_rel = (ee - ed).abs() / ee.max(f64::MIN_POSITIVE);
            let log = matches!(projection, Projection::Perspective(_));
            let depth = max_difference_over_range(&direct.depth, &exact.depth, log);
            println!(
                "{} {}: {} / {} iterations, energy {ed:.6e} vs {ee:.6e} (rel {energy_rel:.1e}), depth {depth:.1e} of range",
                surface.name(),
                projection.name(),
                direct.info.iterations,
                exact.info.iterations
            );
            assert_eq!(
                direct.info.iterations,
                exact.info.iterations,
                "{} {}",
                surface.name(),
                projection.name()
            );
            assert!(
                energy_rel < 1e-6,
                "{} {}: energy {ed} vs {ee}",
                surface.name(),
                projection.name()
            );
            assert!(
                depth < 1e-6,
                "{} {}: depth differs by {depth:.2e} of the range",
                surface.name(),
                projection.name()
            );
        }
    }
}

/// An orthographic plane satisfies every difference equation: with exact
/// steps only round-off is left (the exact mode's test allows 1e-6 for its
/// CG). In perspective the one-sided differences of log-depth are not exact
/// for a plane (measured 2.05e-7 with either solver), so 1e-6 there.
#[test]
fn orthographic_planes_are_exact_to_round_off() {
    for (projection, alignment) in projections() {
        let r = render(&Surface::plane_default(), W, H, &projection);
        let out = integrate(&r.normals, &r.mask, &projection, &BiniParams::direct()).unwrap();
        let e = relative_rmse_ls(&out.depth, &r.depth, &whole(&r.mask), alignment).unwrap();
        let bound = match projection {
            Projection::Orthographic { .. } => 1e-9,
            Projection::Perspective(_) => 1e-6,
        };
        println!("plane {}: {e:.2e}", projection.name());
        assert!(e < bound, "plane {}: {e:.2e}", projection.name());
    }
}

/// Two separate squares (two free constants, no prior): each is the plane,
/// each gets the gauge rule's mean depth 0, and with a prior on one square
/// that square takes the prior's offset.
#[test]
fn separate_pieces_and_priors() {
    let projection = default_orthographic();
    let r = render(&Surface::plane_default(), W, H, &projection);
    let mask = Mask::from_fn(W, H, |c, row| {
        r.mask.at(c, row)
            && (10..40).contains(&row)
            && ((10..50).contains(&c) || (70..110).contains(&c))
    });
    let out = integrate(&r.normals, &mask, &projection, &BiniParams::direct()).unwrap();
    assert_eq!(out.info.components, 2);
    let piece = |c: usize| (c >= 70) as u32;
    let groups = Grid::from_fn(W, H, |c, row| mask.at(c, row).then(|| piece(c)));
    let e = relative_rmse_ls(&out.depth, &r.depth, &groups, Alignment::Offset).unwrap();
    assert!(e < 1e-9, "pieces: {e:.2e}");
    for p in 0..2 {
        let (s, n) = (0..H)
            .flat_map(|row| (0..W).map(move |c| (c, row)))
            .filter(|&(c, row)| mask.at(c, row) && piece(c) == p)
            .fold((0.0, 0), |(s, n), (c, row)| {
                (s + out.depth.at(c, row), n + 1)
            });
        assert!(
            (s / n as f64).abs() < 1e-9,
            "piece {p}: mean depth {}",
            s / n as f64
        );
    }

    // The true depth + 5 as a prior on every 7th pixel of the left square.
    let prior = Grid::from_fn(W, H, |c, row| {
        if mask.at(c, row) && c < 50 && (row * W + c).is_multiple_of(7) {
            r.depth.at(c, row) + 5.0
        } else {
            f64::NAN
        }
    });
    let params = BiniParams {
        prior: Some(DepthPrior {
            depth: prior,
            weight: 1e-4,
        }),
        ..BiniParams::direct()
    };
    let out = integrate(&r.normals, &mask, &projection, &params).unwrap();
    let mut worst = 0.0f64;
    for row in 0..H {
        for c in 0..50 {
            if mask.at(c, row) {
                worst = worst.max((out.depth.at(c, row) - r.depth.at(c, row) - 5.0).abs());
            }
        }
    }
    // The normals are exact, so the prior is met exactly, up to round-off.
    assert!(worst < 1e-6, "left square off the prior by {worst:.2e}");
}

#[test]
fn an_empty_mask_is_a_clear_error() {
    let projection = default_orthographic();
    let r = render(&Surface::plane_default(), 16, 12, &projection);
    let err = integrate(
        &r.normals,
        &Mask::filled(16, 12, false),
        &projection,
        &BiniParams::direct(),
    )
    .unwrap_err();
    assert_eq!(err, BiniError::EmptyMask);
    assert!(err.to_string().contains("the mask is empty"), "{err}");
}
