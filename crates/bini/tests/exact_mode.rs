//! The exact mode's own parts: its stop window, and results that do not
//! depend on the thread count.

use relief_bini::{integrate, BiniParams, EXACT_MAX_ITER, EXACT_STOP_WINDOW};
use relief_synth::{default_perspective, render, Rendered, StepParams, Surface};

/// The analytic tests' step (with its default bump): BiNI needs tens of IRLS
/// steps on it.
fn step_with_bump(w: usize, h: usize) -> Rendered {
    let p = StepParams {
        height: 8.0,
        tilt_change: [0.0, 4.0],
        ..StepParams::default()
    };
    render(&Surface::Step(p), w, h, &default_perspective(w, h))
}

#[test]
fn exact_defaults_are_the_window_rule_and_the_raised_cap() {
    let p = BiniParams::exact();
    assert_eq!(p.solver, relief_bini::Solver::Exact);
    assert_eq!(
        (p.stop_window, p.max_iter),
        (EXACT_STOP_WINDOW, EXACT_MAX_ITER)
    );
    let d = BiniParams::default();
    assert_eq!(
        (d.stop_window, d.max_iter),
        (1, 150),
        "the reference keeps upstream's rule"
    );
}

/// IRLS stops at the first step `i >= w` with `|E(i-w) - E(i)| / E(i-w) < w tol`
/// (`E(0)` the energy before the first solve), for the one-step rule and the
/// window alike.
#[test]
fn irls_stops_at_the_first_step_the_window_rule_allows() {
    let (w, h) = (128, 96);
    let r = step_with_bump(w, h);
    let projection = default_perspective(w, h);
    let mut stops = Vec::new();
    for window in [1, 4, EXACT_STOP_WINDOW] {
        let params = BiniParams {
            stop_window: window,
            ..BiniParams::exact()
        };
        let out = integrate(&r.normals, &r.mask, &projection, &params).unwrap();
        let info = &out.info;
        assert!(info.converged, "window {window}: stopped by the rule");
        let mut e = vec![info.initial_energy];
        e.extend(&info.energies);
        let passes = |i: usize| {
            i >= window && (e[i - window] - e[i]).abs() / e[i - window] < window as f64 * params.tol
        };
        let first = (1..e.len()).find(|&i| passes(i)).expect("some step passes");
        assert_eq!(info.iterations, first, "window {window}");
        assert_eq!(info.iterations, info.energies.len());
        stops.push((window, info.iterations, *e.last().unwrap()));
    }
    println!("window, iterations, energy: {stops:?}");
    // Measured: 55, 56 and 60 steps, energies 124.8237, 124.8141, 124.7870.
    assert!(
        stops[2].1 > stops[0].1 && stops[2].2 < stops[0].2,
        "the window runs on to a lower energy: {stops:?}"
    );
}

/// The exact solver's passes run on rayon's pool in fixed chunks: one thread
/// and two give the same bits.
#[test]
fn exact_mode_gives_the_same_bits_on_one_thread_and_two() {
    let (w, h) = (256, 192); // 49k pixels: several chunks
    let r = step_with_bump(w, h);
    let projection = default_perspective(w, h);
    let run = |threads: usize| {
        let params = BiniParams {
            threads,
            max_iter: 12,
            ..BiniParams::exact()
        };
        integrate(&r.normals, &r.mask, &projection, &params).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.info.iterations, two.info.iterations);
    assert_eq!(one.info.cg_iterations, two.info.cg_iterations);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.info.energies), bits(&two.info.energies));
    assert_eq!(bits(one.depth.as_slice()), bits(two.depth.as_slice()));
}

/// A window of 0, or longer than the cap (which could never stop by the
/// rule), is refused with a message naming both.
#[test]
fn a_stop_window_outside_1_to_the_cap_is_refused() {
    let (w, h) = (32, 24);
    let r = step_with_bump(w, h);
    let projection = default_perspective(w, h);
    for window in [0, EXACT_MAX_ITER + 1] {
        let params = BiniParams {
            stop_window: window,
            ..BiniParams::exact()
        };
        let err = integrate(&r.normals, &r.mask, &projection, &params).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("stop_window") && text.contains(&EXACT_MAX_ITER.to_string()),
            "{text}"
        );
    }
}
