//! Issue 18: cc's piece consensus (`CcParams::piece_fit`) on the occlusion
//! suite's bunny on a box (occ10), rendered in-process at full size the way
//! `recon synth diligent --suite occlusion` writes it (16-bit normal PNG, read
//! back). The bunny touches the box at a few visible contacts and occludes it
//! along most of its outline; the scale IRLS's merges froze it 10 mm off
//! (3.43 mm MADE) with the build of issue 19, the piece consensus puts it back.
//!
//! Measured with this build (MADE mm): cc 0.250, cc without the piece
//! consensus 3.427, BiNI (reference mode) 0.252. Not every render is fixed:
//! with f64 normals and the principal point moved by (0.37, 0.61) px
//! (`occ_subpixel`) cc gives 0.250 against BiNI's 0.233, and at half size
//! 1.1-15.0 mm against 0.36-0.99 (docs/validation.md).

use relief_bini::{integrate, integrate_cc, BiniParams, CcParams};
use relief_geom::{DepthMap, NormalFrame, Projection};
use relief_synth::{
    compose_scene, diligent_camera_downscaled, occlusion_suite, rasterize, PartShape, Pose, Shading,
};

mod common;
use common::{shared, Scratch};

/// MADE after one median scale (BiNI's protocol), in the scene's mm.
fn made(depth: &DepthMap, gt: &DepthMap) -> f64 {
    relief_metrics::bini_made(depth, gt).expect("compared pixels")
}

#[test]
fn the_piece_consensus_puts_the_bunny_back_on_its_box() {
    let scene = occlusion_suite()
        .into_iter()
        .find(|s| s.name == "occ10_bunny_on_box")
        .expect("occ10 in the suite");
    let bunny = relief_io::read_obj(&shared("data/stanford-bunny/stanford-bunny.obj")).unwrap();
    let meshes: Vec<_> = scene
        .parts
        .iter()
        .map(|p| match p.shape {
            PartShape::Bunny => bunny.clone(),
            s => s.primitive_mesh().expect("a primitive part"),
        })
        .collect();
    let refs: Vec<_> = meshes.iter().collect();
    let composed = compose_scene(&scene.parts, &refs, &scene.view());
    let (k, w, h) = diligent_camera_downscaled(1);
    let r = rasterize(&composed.mesh, &Pose::IDENTITY, &k, w, h, Shading::Smooth);
    // Through the suite's 16-bit PNG, as `bini compare` reads it.
    let tmp = Scratch::new("cc_pieces");
    let png = tmp.0.join("normal_map.png");
    relief_io::write_normal_map_png16(&png, &r.normals, &r.mask).unwrap();
    let normals = relief_io::read_normal_map(&png, NormalFrame::OpenGl, [false; 3])
        .unwrap()
        .normals;
    let projection = Projection::Perspective(k);
    let cc = |params: &CcParams| {
        let out = integrate_cc(&normals, &r.mask, &projection, params, &mut |_| {}).unwrap();
        (made(&out.depth, &r.depth), out.info.piece_moves)
    };
    let (m_cc, moves) = cc(&CcParams::default());
    let (m_off, _) = cc(&CcParams {
        piece_fit: 0.0,
        ..CcParams::default()
    });
    let bini = integrate(&normals, &r.mask, &projection, &BiniParams::default()).unwrap();
    let m_bini = made(&bini.depth, &r.depth);
    println!(
        "occ10: MADE cc {m_cc:.3} mm ({moves} piece pairs moved), without the piece consensus \
         {m_off:.3}, BiNI {m_bini:.3}"
    );
    assert!(moves >= 1, "the piece consensus moved nothing");
    // Tolerance: 10 % of BiNI's MADE plus 0.02 mm, as for occ09 and occ11.
    assert!(
        m_cc <= 1.1 * m_bini + 0.02,
        "cc {m_cc:.3} mm against BiNI {m_bini:.3}"
    );
}
