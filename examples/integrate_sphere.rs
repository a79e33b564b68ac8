//! Renders a sphere cap with closed-form normals, integrates it with BiNI in
//! perspective, and checks the recovered depth against the closed form.
//!
//! `cargo run --release --example integrate_sphere`

use relief::{bini, metrics, synth};

fn main() {
    let (w, h) = (160, 120);
    let projection = synth::default_perspective(w, h);
    let surface = synth::Surface::SphereCap(synth::SphereParams {
        min_facing_cosine: 0.3,
        ..synth::SphereParams::default()
    });
    let r = synth::render(&surface, w, h, &projection);
    let out = bini::integrate(
        &r.normals,
        &r.mask,
        &projection,
        &bini::BiniParams::default(),
    )
    .expect("integration");
    let (labels, _) = out.domain.components();
    let err = metrics::relative_rmse_ls(&out.depth, &r.depth, &labels, metrics::Alignment::Scale)
        .expect("overlap");
    println!(
        "sphere cap {w}x{h}, {} px: {} IRLS iterations, energy {:.4}, relative depth RMSE {err:.2e}",
        out.info.pixels,
        out.info.iterations,
        out.info.energy()
    );
    assert!(err < 1e-3, "relative depth RMSE {err:.2e} above 1e-3");
}
