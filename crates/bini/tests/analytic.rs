//! Closed-form surfaces from `relief-synth` integrated back: smooth ones to
//! within 1e-3 of their depth range in both projections and both solver
//! modes; the step piece by piece, where equal weights (k = 0) smear it.

use relief_bini::{integrate, BiniParams, Solver};
use relief_geom::{Grid, Projection};
use relief_metrics::{relative_rmse_ls, Alignment};
use relief_synth::{default_orthographic, default_perspective, render, Bump, StepParams, Surface};

// BiNI's one-sided differences are first-order accurate, so the error of a
// curved surface scales with pixel size over curvature radius: 128 x 96 puts
// the sphere cap at ~38 px radius.
mod common;
use common::{every_nth_pixel, sphere_cap, whole, H, W};

fn projections() -> [(Projection, Alignment); 2] {
    [
        (default_orthographic(), Alignment::Offset),
        (default_perspective(W, H), Alignment::Scale),
    ]
}

/// A step whose height changes along the line (8 +- 4 units), so that its
/// normals are not integrable across the line.
fn step() -> (Surface, usize) {
    let p = StepParams {
        height: 8.0,
        tilt_change: [0.0, 4.0],
        ..StepParams::default()
    };
    (Surface::Step(p), p.column(W))
}

fn error(
    surface: &Surface,
    projection: &Projection,
    alignment: Alignment,
    params: &BiniParams,
    groups: impl Fn(&relief_synth::Rendered) -> Grid<Option<u32>>,
) -> (f64, usize) {
    let r = render(surface, W, H, projection);
    let out = integrate(&r.normals, &r.mask, projection, params).unwrap();
    assert_eq!(out.info.pixels, r.mask.count());
    let e = relative_rmse_ls(&out.depth, &r.depth, &groups(&r), alignment).unwrap();
    (e, out.info.iterations)
}

#[test]
fn smooth_surfaces_come_back_within_1e3_of_depth_range() {
    for solver in [Solver::Reference, Solver::Exact] {
        let params = BiniParams {
            solver,
            ..BiniParams::default()
        };
        for surface in [
            Surface::plane_default(),
            sphere_cap(),
            Surface::bumps_default(),
        ] {
            for (projection, alignment) in projections() {
                let (e, it) = error(&surface, &projection, alignment, &params, |r| {
                    whole(&r.mask)
                });
                println!(
                    "{} {} {:?}: {e:.2e} after {it} iterations",
                    surface.name(),
                    projection.name(),
                    solver
                );
                assert!(
                    e < 1e-3,
                    "{} {} {:?}: relative RMSE {e:.2e}",
                    surface.name(),
                    projection.name(),
                    solver
                );
            }
        }
    }
}

#[test]
fn planes_are_exact_with_the_exact_solver() {
    // A plane satisfies every difference equation exactly: only the inner
    // solve's accuracy is left.
    let params = BiniParams {
        solver: Solver::Exact,
        ..BiniParams::default()
    };
    for (projection, alignment) in projections() {
        let (e, _) = error(
            &Surface::plane_default(),
            &projection,
            alignment,
            &params,
            |r| whole(&r.mask),
        );
        assert!(e < 1e-6, "plane {}: {e:.2e}", projection.name());
    }
}

#[test]
fn step_pieces_are_kept_where_equal_weights_smear_them() {
    let (surface, column) = step();
    // Each piece aligned on its own (the jump height is not observable from
    // normals), leaving out the two columns next to the jump: BiNI's
    // one-sided differences may attach either of them to the other piece.
    let pieces = |r: &relief_synth::Rendered| {
        Grid::from_fn(W, H, |c, row| {
            if c + 1 == column || c == column {
                None
            } else {
                r.pieces.at(c, row)
            }
        })
    };
    for (projection, alignment) in projections() {
        let (bini, it) = error(
            &surface,
            &projection,
            alignment,
            &BiniParams::default(),
            pieces,
        );
        let poisson = BiniParams {
            k: 0.0,
            ..BiniParams::default()
        };
        let (smooth, _) = error(&surface, &projection, alignment, &poisson, pieces);
        println!(
            "step {}: bini {bini:.2e} ({it} iterations), k = 0 {smooth:.2e}",
            projection.name()
        );
        assert!(
            smooth > 0.1,
            "k = 0 should smear the step ({}): {smooth:.2e}",
            projection.name()
        );
        // Not 1e-3 at this size: see the tests below for why, how it scales,
        // and the size at which every piece is within 1e-3.
        let bound = match projection {
            Projection::Orthographic { .. } => 6e-3,
            Projection::Perspective(_) => 1.3e-2,
        };
        assert!(bini < bound, "step {}: {bini:.2e}", projection.name());
        assert!(
            bini * 10.0 < smooth,
            "step {}: bini {bini:.2e} vs k = 0 {smooth:.2e}",
            projection.name()
        );
    }
}

/// Piece 0 of the step integrated at `w x h`, orthographic, default BiNI,
/// with the mask cut to `mask(col, column)`; relative RMSE of piece 0 without
/// its last column, and the run's output.
fn step_piece0(
    w: usize,
    h: usize,
    mask: impl Fn(usize, usize) -> bool,
) -> (f64, relief_bini::BiniOutput, usize) {
    let (surface, _) = step();
    let Surface::Step(p) = surface else {
        unreachable!()
    };
    let column = p.column(w);
    let projection = default_orthographic();
    let r = render(&surface, w, h, &projection);
    let cut = Grid::from_fn(w, h, |c, row| r.mask.at(c, row) && mask(c, column));
    let out = integrate(&r.normals, &cut, &projection, &BiniParams::default()).unwrap();
    let piece0 = Grid::from_fn(w, h, |c, row| {
        (c + 1 < column).then(|| r.pieces.at(c, row)).flatten()
    });
    let e = relative_rmse_ls(&out.depth, &r.depth, &piece0, Alignment::Offset).unwrap();
    (e, out, column)
}

#[test]
fn the_step_error_is_the_first_column_past_the_jump_joined_to_piece_0() {
    // Why the step's pieces miss 1e-3 at 128 x 96 (the reference BiNI, which
    // the parity tests match, computes the same): BiNI ends with the first
    // column of piece 1 joined to piece 0 (its right equation cut, its left
    // one kept). That column carries piece 1's normals, whose vertical slope
    // differs from piece 0's by the jump's change along the line, so it bends
    // the whole of piece 0 by about a pixel. Piece 0 alone comes back exact;
    // piece 0 plus that one column reproduces the full error; the error is
    // about one pixel against a range that grows with the image, so it halves
    // when the size doubles (measured: 4.7e-3, 2.4e-3, 1.2e-3, 1.0e-3 at
    // widths 128, 256, 512, 640; perspective 1.0e-2 to 2.0e-3).
    let (full, out, column) = step_piece0(W, H, |_, _| true);
    let (alone, _, _) = step_piece0(W, H, |c, column| c < column);
    let (plus_one, _, _) = step_piece0(W, H, |c, column| c <= column);
    println!("piece 0: full {full:.2e}, alone {alone:.2e}, plus one column {plus_one:.2e}");
    assert!(alone < 2e-4, "piece 0 alone: {alone:.2e}");
    assert!(
        (plus_one / full - 1.0).abs() < 0.25,
        "piece 0 plus one column {plus_one:.2e} vs the full step {full:.2e}"
    );
    assert!(full > 10.0 * alone, "full {full:.2e} vs alone {alone:.2e}");
    // The join: the first column past the jump has its right equation cut
    // (weight near 0, so its left one near 1) on most rows.
    let joined = (0..H)
        .filter(|&row| out.weights_horizontal.at(column, row) < 1e-3)
        .count();
    assert!(joined * 10 >= H * 8, "{joined} of {H} rows joined");
    // About a pixel of bend against a growing range: half the error at twice
    // the size.
    let (double, _, _) = step_piece0(2 * W, 2 * H, |_, _| true);
    println!("piece 0 at {}x{}: {double:.2e}", 2 * W, 2 * H);
    assert!(
        (0.4..0.6).contains(&(double / full)),
        "{double:.2e} at twice the size vs {full:.2e}"
    );
}

/// Worst relative RMSE over the two pieces of `surface` (a step) at `w x h`,
/// each aligned on its own, leaving out the two columns next to the jump;
/// and the run's output.
fn step_pieces_error(
    p: StepParams,
    w: usize,
    h: usize,
    projection: &Projection,
    alignment: Alignment,
    params: &BiniParams,
) -> (f64, relief_bini::BiniOutput) {
    let column = p.column(w);
    let r = render(&Surface::Step(p), w, h, projection);
    let out = integrate(&r.normals, &r.mask, projection, params).unwrap();
    let pieces = Grid::from_fn(w, h, |c, row| {
        if c + 1 == column || c == column {
            None
        } else {
            r.pieces.at(c, row)
        }
    });
    let e = relative_rmse_ls(&out.depth, &r.depth, &pieces, alignment).unwrap();
    (e, out)
}

#[test]
fn step_pieces_come_back_within_1e3_of_their_range_at_1536x1152() {
    // The step of the tests above, sampled 12x finer. BiNI's error there is
    // one column of piece 1 joined to piece 0, about a pixel of bend against
    // the piece's range, so it falls as the pixel shrinks (next tests); at
    // 1536 x 1152 every piece is within 1e-3 in both projections, while equal
    // weights still smear the pieces by more than 10 % of their range.
    // The exact inner solve (the reference one would take minutes here): at
    // 128 x 96 both solvers give the same step error (4.70e-3 / 4.74e-3).
    // Measured: 3.9e-4 orthographic (22 iterations), 7.6e-4 perspective (95).
    let (surface, _) = step();
    let Surface::Step(p) = surface else {
        unreachable!()
    };
    let (w, h) = (1536, 1152);
    let exact = BiniParams {
        solver: Solver::Exact,
        ..BiniParams::default()
    };
    let poisson = BiniParams {
        k: 0.0,
        ..exact.clone()
    };
    for (projection, alignment) in [
        (default_orthographic(), Alignment::Offset),
        (default_perspective(w, h), Alignment::Scale),
    ] {
        let (bini, out) = step_pieces_error(p, w, h, &projection, alignment, &exact);
        let (smooth, _) = step_pieces_error(p, w, h, &projection, alignment, &poisson);
        println!(
            "step {w}x{h} {}: bini {bini:.2e} ({} iterations), k = 0 {smooth:.2e}",
            projection.name(),
            out.info.iterations
        );
        assert!(
            bini < 1e-3,
            "step {w}x{h} {}: {bini:.2e}",
            projection.name()
        );
        assert!(
            smooth > 0.1,
            "k = 0 should smear the step ({}): {smooth:.2e}",
            projection.name()
        );
    }
}

#[test]
fn the_cut_lands_one_column_inside_the_steeper_piece() {
    // Why BiNI misplaces the cut: each equation is scaled by its pixel's n_z,
    // so a steeper piece's equations weigh less (n_z squared). The first,
    // Poisson-like solve puts the smear where it is cheapest, inside the
    // steeper piece, and the reweighting then cuts there: one column inside
    // it. With mirror slopes (equal n_z on both sides, no bump) the cut lands
    // on the line and both pieces come back exact; swap which piece is
    // steep and the cut moves to the other side.
    let projection = default_orthographic();
    let params = BiniParams::default();
    let cut_after = |out: &relief_bini::BiniOutput, c: usize| {
        (0..H)
            .filter(|&row| out.weights_horizontal.at(c, row) < 1e-3)
            .count()
    };
    // The edge after column c is kept (right weight well above 0) on most rows.
    let kept_after = |out: &relief_bini::BiniOutput, c: usize| {
        (0..H)
            .filter(|&row| out.weights_horizontal.at(c, row) > 0.1)
            .count()
    };
    let flat = Bump {
        amplitude: 0.0,
        ..StepParams::default().bump
    };
    // Slopes -2 and +2 along the line: the cut sits on it.
    let mirror = StepParams {
        height: 8.0,
        tilt: [0.25, -2.0],
        tilt_change: [0.0, 4.0],
        bump: flat,
        ..StepParams::default()
    };
    let column = mirror.column(W);
    let (e, out) = step_pieces_error(mirror, W, H, &projection, Alignment::Offset, &params);
    println!("mirror slopes: {e:.2e}");
    assert!(e < 2e-4, "mirror slopes: {e:.2e}");
    assert!(cut_after(&out, column - 1) * 10 >= H * 9);
    assert!(kept_after(&out, column - 2) * 10 >= H * 9);
    assert!(kept_after(&out, column) * 10 >= H * 9);
    // Piece 1 steep (slopes 0.1 and 4.1, the tests' step): the cut is one
    // column right of the line (the test above), and piece 0 is bent.
    // Piece 0 steep (4.1 and 0.1): one column left, and piece 1 is bent.
    let (surface, _) = step();
    let Surface::Step(p1) = surface else {
        unreachable!()
    };
    let p0 = StepParams {
        tilt: [0.25, 4.1],
        tilt_change: [0.0, -4.0],
        ..p1
    };
    for (p, c, bent) in [(p1, column, 0u32), (p0, column - 2, 1)] {
        let r = render(&Surface::Step(p), W, H, &projection);
        let out = integrate(&r.normals, &r.mask, &projection, &params).unwrap();
        assert!(
            cut_after(&out, c) * 10 >= H * 8,
            "{:?}: cut after column {c} on {} of {H} rows",
            p.tilt,
            cut_after(&out, c)
        );
        // Not both: the edge on the line itself stays joined.
        assert!(
            kept_after(&out, column - 1) * 10 >= H * 8,
            "{:?}: the line's edge kept on {} of {H} rows",
            p.tilt,
            kept_after(&out, column - 1)
        );
        let piece = |want: u32| {
            Grid::from_fn(W, H, |col, row| {
                (col + 1 != column && col != column && r.pieces.at(col, row) == Some(want))
                    .then_some(0)
            })
        };
        let bent_e =
            relative_rmse_ls(&out.depth, &r.depth, &piece(bent), Alignment::Offset).unwrap();
        let other_e =
            relative_rmse_ls(&out.depth, &r.depth, &piece(1 - bent), Alignment::Offset).unwrap();
        println!(
            "tilt {:?}: piece {bent} {bent_e:.2e}, piece {} {other_e:.2e}",
            p.tilt,
            1 - bent
        );
        assert!(
            bent_e > 2e-3 && other_e < 3e-4,
            "{bent_e:.2e} / {other_e:.2e}"
        );
    }
}

#[test]
fn a_sparse_depth_prior_fixes_the_free_offset_and_scale() {
    // Known depth on every 50th pixel: the result needs no alignment at all.
    for (projection, _) in projections() {
        let r = render(&sphere_cap(), W, H, &projection);
        let prior = every_nth_pixel(&r, 50);
        let params = BiniParams {
            prior: Some(relief_bini::DepthPrior {
                depth: prior,
                weight: 1e-4,
            }),
            ..BiniParams::default()
        };
        let out = integrate(&r.normals, &r.mask, &projection, &params).unwrap();
        let e = relative_rmse_ls(&out.depth, &r.depth, &whole(&r.mask), Alignment::None).unwrap();
        let without = integrate(&r.normals, &r.mask, &projection, &BiniParams::default()).unwrap();
        let e0 =
            relative_rmse_ls(&without.depth, &r.depth, &whole(&r.mask), Alignment::None).unwrap();
        println!(
            "prior {}: unaligned {e:.2e} (without prior {e0:.2e})",
            projection.name()
        );
        assert!(
            e < 2e-3,
            "{}: unaligned relative RMSE with prior {e:.2e}",
            projection.name()
        );
        assert!(
            e0 > 0.1,
            "{}: without a prior the free constant must show: {e0:.2e}",
            projection.name()
        );
    }
}

#[test]
fn each_component_gets_its_own_constant_by_rule() {
    // Two separate halves of a bump field plus one isolated pixel: both halves
    // are integrated, each with mean depth 0 (orthographic) or geometric-mean
    // depth 1 (perspective); the isolated pixel is excluded and counted.
    for (projection, alignment) in projections() {
        let r = render(&Surface::bumps_default(), W, H, &projection);
        let mask = Grid::from_fn(W, H, |c, row| {
            !(W / 2 - 2..=W / 2 + 2).contains(&c) && row != 0 || (c == W / 2 && row == 0)
        });
        let out = integrate(&r.normals, &mask, &projection, &BiniParams::default()).unwrap();
        assert_eq!(out.info.components, 2, "{}", projection.name());
        assert_eq!(out.info.excluded.isolated, 1, "{}", projection.name());
        assert!(out.depth.at(W / 2, 0).is_nan());
        let (labels, n) = out.domain.components();
        assert_eq!(n, 2);
        for label in 0..2u32 {
            let values: Vec<f64> = (0..W * H)
                .filter(|&i| labels.as_slice()[i] == Some(label))
                .map(|i| out.depth.as_slice()[i])
                .collect();
            let centre = match projection {
                Projection::Orthographic { .. } => values.iter().sum::<f64>() / values.len() as f64,
                Projection::Perspective(_) => {
                    (values.iter().map(|d| d.ln()).sum::<f64>() / values.len() as f64).exp() - 1.0
                }
            };
            assert!(
                centre.abs() < 1e-9,
                "{} component {label}: {centre:e}",
                projection.name()
            );
        }
        // Each half, aligned on its own, is the true surface.
        let e = relative_rmse_ls(&out.depth, &r.depth, &labels, alignment).unwrap();
        assert!(e < 1e-3, "{}: {e:.2e}", projection.name());
    }
}
