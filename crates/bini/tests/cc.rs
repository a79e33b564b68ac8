//! Continuous-components integration on closed-form surfaces: planes exactly,
//! smooth surfaces within 1e-3 of their depth range, steps piece by piece,
//! a sparse prior fixing the free scale, and orthographic input refused.

use relief_bini::{integrate_cc, BiniError, CcParams, DepthPrior};
use relief_geom::{Grid, Mask, Projection};
use relief_metrics::{relative_rmse_ls, Alignment};
use relief_synth::{default_orthographic, default_perspective, render, StepParams, Surface};

mod common;
use common::{every_nth_pixel, sphere_cap, whole, H, W};

fn run(surface: &Surface, params: &CcParams) -> (relief_synth::Rendered, relief_bini::BiniOutput) {
    let projection = default_perspective(W, H);
    let r = render(surface, W, H, &projection);
    let out = integrate_cc(&r.normals, &r.mask, &projection, params, &mut |_| {}).unwrap();
    assert_eq!(out.info.pixels, r.mask.count());
    (r, out)
}

#[test]
fn a_plane_is_exact() {
    let (r, out) = run(&Surface::plane_default(), &CcParams::default());
    let e = relative_rmse_ls(&out.depth, &r.depth, &whole(&r.mask), Alignment::Scale).unwrap();
    println!("plane: {e:.2e}, {} iterations", out.info.iterations);
    assert!(e < 1e-9, "plane: relative RMSE {e:.2e}");
}

#[test]
fn smooth_surfaces_come_back_within_1e3_of_depth_range() {
    for surface in [sphere_cap(), Surface::bumps_default()] {
        let (r, out) = run(&surface, &CcParams::default());
        let e = relative_rmse_ls(&out.depth, &r.depth, &whole(&r.mask), Alignment::Scale).unwrap();
        println!(
            "{}: {e:.2e} after {} iterations, converged {}",
            surface.name(),
            out.info.iterations,
            out.info.converged
        );
        assert!(out.info.converged, "{}", surface.name());
        assert!(e < 1e-3, "{}: relative RMSE {e:.2e}", surface.name());
    }
}

#[test]
fn step_pieces_are_kept() {
    let p = StepParams {
        height: 8.0,
        tilt_change: [0.0, 4.0],
        ..StepParams::default()
    };
    let column = p.column(W);
    let pieces = |r: &relief_synth::Rendered| {
        Grid::from_fn(W, H, |c, row| {
            if c + 1 == column || c == column {
                None
            } else {
                r.pieces.at(c, row)
            }
        })
    };
    // With and without the final pixel-level refinement: it must not join
    // the pieces again.
    for refine_iterations in [CcParams::default().refine_iterations, 0] {
        let params = CcParams {
            refine_iterations,
            ..CcParams::default()
        };
        let (r, out) = run(&Surface::Step(p), &params);
        let e = relative_rmse_ls(&out.depth, &r.depth, &pieces(&r), Alignment::Scale).unwrap();
        println!(
            "step, refine {refine_iterations}: {e:.2e} after {} iterations, {} refinement CG steps",
            out.info.iterations, out.info.refine_cg_iterations
        );
        assert!(out.info.refine_cg_iterations <= refine_iterations);
        assert!(
            e < 1e-3,
            "step pieces, refine {refine_iterations}: relative RMSE {e:.2e}"
        );
    }
}

#[test]
fn a_sparse_prior_fixes_the_free_scale() {
    let projection = default_perspective(W, H);
    let r = render(&sphere_cap(), W, H, &projection);
    let prior = every_nth_pixel(&r, 100);
    let params = CcParams {
        prior: Some(DepthPrior {
            depth: prior,
            weight: 1.0,
        }),
        ..CcParams::default()
    };
    let out = integrate_cc(&r.normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
    let e = relative_rmse_ls(&out.depth, &r.depth, &whole(&r.mask), Alignment::None).unwrap();
    let without = integrate_cc(
        &r.normals,
        &r.mask,
        &projection,
        &CcParams::default(),
        &mut |_| {},
    )
    .unwrap();
    let e0 = relative_rmse_ls(&without.depth, &r.depth, &whole(&r.mask), Alignment::None).unwrap();
    println!("prior: unaligned {e:.2e} (without {e0:.2e})");
    assert!(e < 1e-3, "unaligned relative RMSE with prior {e:.2e}");
    assert!(
        e0 > 0.1,
        "without a prior the free scale must show: {e0:.2e}"
    );
}

#[test]
fn orthographic_input_is_refused() {
    let r = render(&Surface::plane_default(), 16, 12, &default_orthographic());
    let err = integrate_cc(
        &r.normals,
        &r.mask,
        &Projection::default(),
        &CcParams::default(),
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(err, BiniError::NeedsCamera("cc"));
    assert!(
        err.to_string().contains("needs a perspective camera"),
        "{err}"
    );
}

#[test]
fn an_empty_mask_is_an_error() {
    let projection = default_perspective(W, H);
    let r = render(&Surface::plane_default(), W, H, &projection);
    let err = integrate_cc(
        &r.normals,
        &Mask::filled(W, H, false),
        &projection,
        &CcParams::default(),
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(err, BiniError::EmptyMask);
}

#[test]
fn calls_from_inside_the_thread_pool_finish_with_the_same_depth() {
    // Eight integrations side by side on rayon's global pool, each calling
    // into that pool itself (a caller's `par_iter` over images), against one
    // call from outside any pool. A call that parked its pool thread while
    // the work it queued waited for a free one would hang here once every
    // pool thread holds a call.
    let projection = default_perspective(W, H);
    let r = render(&sphere_cap(), W, H, &projection);
    let params = CcParams::default();
    let mut steps = 0;
    let outside = integrate_cc(&r.normals, &r.mask, &projection, &params, &mut |_| {
        steps += 1
    })
    .unwrap();
    assert_eq!(steps, outside.info.iterations, "one report per IRLS step");
    use rayon::prelude::*;
    let inside: Vec<_> = (0..8)
        .into_par_iter()
        .map(|_| integrate_cc(&r.normals, &r.mask, &projection, &params, &mut |_| {}).unwrap())
        .collect();
    for out in inside {
        let same = out
            .depth
            .as_slice()
            .iter()
            .zip(outside.depth.as_slice())
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "depth differs from the call outside the pool");
    }
}
