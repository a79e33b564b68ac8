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
//!
//! Also cc's map of which pieces' depths are known (`BiniOutput::pieces`)
//! on occ13 (Spot's head) and occ02 (a sphere placed at a chance offset),
//! and the depth prior's lever on occ13, occ02 and occ07.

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

/// A suite scene rendered in-process at full size and read back through the
/// suite's 16-bit normal PNG (as `bini compare` reads it): the scene, its
/// composition, the render (truth) and the normals as read.
struct Rendered {
    scene: relief_synth::OcclusionScene,
    composed: relief_synth::ComposedScene,
    r: relief_synth::MeshRender,
    normals: relief_geom::NormalMap,
    k: relief_geom::Intrinsics,
}

fn render(name: &str) -> Rendered {
    let scene = occlusion_suite()
        .into_iter()
        .find(|s| s.name == name)
        .expect("the scene is in the suite");
    let meshes: Vec<_> = scene
        .parts
        .iter()
        .map(|p| match p.shape {
            PartShape::Bunny => {
                relief_io::read_obj(&shared("data/stanford-bunny/stanford-bunny.obj")).unwrap()
            }
            PartShape::Spot => {
                relief_io::read_obj(&shared("data/keenan-spot/spot_triangulated.obj")).unwrap()
            }
            s => s.primitive_mesh().expect("a primitive part"),
        })
        .collect();
    let refs: Vec<_> = meshes.iter().collect();
    let composed = compose_scene(&scene.parts, &refs, &scene.view());
    let (k, w, h) = diligent_camera_downscaled(1);
    let r = rasterize(&composed.mesh, &Pose::IDENTITY, &k, w, h, Shading::Smooth);
    let tmp = Scratch::new(name);
    let png = tmp.0.join("normal_map.png");
    relief_io::write_normal_map_png16(&png, &r.normals, &r.mask).unwrap();
    let normals = relief_io::read_normal_map(&png, NormalFrame::OpenGl, [false; 3])
        .unwrap()
        .normals;
    Rendered {
        scene,
        composed,
        r,
        normals,
        k,
    }
}

/// cc with its defaults on a render, and the index of its first part of
/// `shape`.
fn cc_and_part(
    rendered: &Rendered,
    shape: fn(&PartShape) -> bool,
) -> (relief_bini::BiniOutput, u32) {
    let projection = Projection::Perspective(rendered.k);
    let out = integrate_cc(
        &rendered.normals,
        &rendered.r.mask,
        &projection,
        &CcParams::default(),
        &mut |_| {},
    )
    .unwrap();
    let part = rendered
        .scene
        .parts
        .iter()
        .position(|p| shape(&p.shape))
        .expect("the scene has that part") as u32;
    (out, part)
}

#[test]
fn the_piece_consensus_puts_the_bunny_back_on_its_box() {
    let Rendered { r, normals, k, .. } = render("occ10_bunny_on_box");
    let projection = Projection::Perspective(k);
    let cc = |params: &CcParams| {
        let out = integrate_cc(&normals, &r.mask, &projection, params, &mut |_| {}).unwrap();
        (made(&out.depth, &r.depth), out.info.piece_moves, out.pieces)
    };
    let (m_cc, moves, pieces) = cc(&CcParams::default());
    // The bunny touches the box: one piece, no piece of unknown depth.
    let unknown = pieces
        .as_ref()
        .map_or(usize::MAX, |p| p.unknown(256).count());
    assert_eq!(unknown, 0, "occ10 has pieces of unknown depth");
    let (m_off, _, _) = cc(&CcParams {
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

/// Issue 18: cc's map of pieces whose depth the normals fix
/// (`BiniOutput::pieces`), on the suite's Spot, sphere and box (occ13),
/// rendered at full size through the 16-bit PNG. Spot's head hides its
/// neck and meets the body and the box only at jumps: every mode puts it
/// about 18-20 mm too far (cc 18.2 mm, BiNI 20.0), and the map must call it
/// unknown, while the sphere and Spot's body, which touch the box, belong
/// to the reference piece. Measured with this build: one unknown piece of
/// 8,658 pixels, all Spot's, 18.2 mm off; the reference piece holds 89,281
/// pixels, 14 of them more than 2 mm off. With the 2-degree rule of
/// informative edges the head is flagged at all five sub-pixel shifts
/// (`PIECES=1 occ_subpixel`; with 1 degree at two), but at half size the
/// map errs both ways (docs/validation.md).
#[test]
fn spots_head_is_a_piece_of_unknown_depth() {
    let rendered = render("occ13_spot_sphere_on_box");
    let (out, spot_part) = cc_and_part(&rendered, |s| matches!(s, PartShape::Spot));
    let Rendered {
        composed,
        r,
        normals,
        k,
        ..
    } = rendered;
    let (w, h) = r.depth.size();
    let projection = Projection::Perspective(k);
    let pieces = out.pieces.as_ref().expect("cc reports its pieces");
    let parts = composed.part_map(&r.triangle);
    // Each pixel's error after the median scale, relative to the reference
    // piece's median error (mm).
    let (depth, gt, label) = (
        out.depth.as_slice(),
        r.depth.as_slice(),
        pieces.label.as_slice(),
    );
    let ok = |i: usize| depth[i].is_finite() && gt[i].is_finite() && gt[i] > 0.0;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let scale = median(
        (0..depth.len())
            .filter(|&i| ok(i))
            .map(|i| gt[i] / depth[i])
            .collect(),
    );
    let err = |i: usize| depth[i] * scale - gt[i];
    let errors = |l: u32| -> Vec<f64> {
        (0..depth.len())
            .filter(|&i| ok(i) && label[i] == l)
            .map(err)
            .collect()
    };
    let e1 = median(errors(1));
    let unknown: Vec<_> = pieces.unknown(256).collect();
    assert_eq!(
        unknown.len(),
        1,
        "unknown pieces: {:?}",
        pieces.pieces.iter().take(4).collect::<Vec<_>>()
    );
    let (l, head) = unknown[0];
    let spot_px = (0..label.len())
        .filter(|&i| label[i] == l && parts.as_slice()[i] == Some(spot_part))
        .count();
    let off = median(errors(l)) - e1;
    let known_off = errors(1).iter().filter(|e| (*e - e1).abs() > 2.0).count();
    println!(
        "occ13: unknown piece {l}: {} px ({spot_px} Spot's), {off:+.2} mm off; reference {} px, {known_off} more than 2 mm off",
        head.pixels, pieces.pieces[0].pixels
    );
    assert!(
        spot_px as f64 >= 0.95 * head.pixels as f64,
        "not Spot's head"
    );
    assert!(
        (5000..12000).contains(&head.pixels),
        "head of {} px",
        head.pixels
    );
    assert!(off.abs() > 5.0, "the unknown piece is only {off:.2} mm off");
    assert!(
        (known_off as f64) < 0.01 * pieces.pieces[0].pixels as f64,
        "{known_off} pixels of the reference piece more than 2 mm off"
    );
    let s = head.sample;
    assert_eq!(
        pieces.label.get(s.0, s.1),
        Some(l),
        "the sample lies in its piece"
    );

    // The lever: the true depth at the head's sample and at piece 1's.
    // cc moves each piece that holds prior pixels as a whole, the others
    // with the largest (measured: 0.308 mm, against 1.84 without and BiNI's
    // 2.24; 1.51 when only the scale IRLS saw the prior). Bound: a quarter
    // of BiNI's MADE.
    let mut prior = relief_geom::Grid::filled(w, h, f64::NAN);
    for (c, row) in [head.sample, pieces.pieces[0].sample] {
        let v = r.depth.get(c, row).expect("inside the image");
        prior.as_mut_slice()[row * w + c] = v;
    }
    let params = CcParams {
        prior: Some(relief_bini::DepthPrior {
            depth: prior,
            weight: relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
        }),
        ..CcParams::default()
    };
    let anchored = integrate_cc(&normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
    let m = made(&anchored.depth, &r.depth);
    println!(
        "occ13 with two prior pixels: MADE {m:.3} mm, {} pieces moved to the prior",
        anchored.info.prior_piece_moves
    );
    assert!(
        anchored.info.prior_piece_moves >= 1,
        "no piece moved to the prior"
    );
    assert!(m < 0.56, "MADE {m:.3} mm with the head anchored");
    let still = anchored.pieces.as_ref().unwrap();
    assert!(
        still
            .pieces
            .iter()
            .any(|p| p.known && p.prior_pixels > 0 && p.pixels >= 5000),
        "no big piece holds a prior pixel"
    );
}

/// occ07 (bunny, sphere, Spot, a back box: separate parts) with 30 true
/// depth pixels per part, evenly spaced over each part's inner pixels (in
/// row-major order, the first a fifth of the spacing in). Every piece that
/// holds prior pixels ends at them: until 2026-12-25 the piece consensus
/// could move one off its prior through a piece without. Measured (MADE mm,
/// worst prior pixel's log-depth error): 1.83 and 1.8e-4; the old build
/// 9.56 and 6.7e-2. (With the first pixel half the spacing in both builds
/// pass: 2.67 mm, 1.9e-4. Pieces without prior pixels, such as the
/// bunny's far ear, stay unknown and off.)
/// A prior of `per_part` ground-truth pixels per part, evenly spaced over
/// each part's pixels whose 8 neighbours show the same part, and their
/// indices.
fn evenly_spaced_prior(
    composed: &relief_synth::ComposedScene,
    r: &relief_synth::MeshRender,
    parts_count: u32,
    per_part: usize,
) -> (DepthMap, Vec<usize>) {
    let (w, h) = r.depth.size();
    let parts = composed.part_map(&r.triangle);
    let part = |c: isize, row: isize| -> Option<u32> {
        if c < 0 || row < 0 || c >= w as isize || row >= h as isize {
            return None;
        }
        parts.get(c as usize, row as usize).flatten()
    };
    let mut prior = relief_geom::Grid::filled(w, h, f64::NAN);
    let mut picked = Vec::new();
    for p in 0..parts_count {
        // Pixels whose 8 neighbours show the same part.
        let inner: Vec<usize> = (0..w * h)
            .filter(|&i| {
                let (c, row) = ((i % w) as isize, (i / w) as isize);
                (-1..=1).all(|dr| (-1..=1).all(|dc| part(c + dc, row + dr) == Some(p)))
            })
            .collect();
        assert!(inner.len() > 1000, "part {p}: {} inner pixels", inner.len());
        for j in 0..per_part {
            let i = inner[j * inner.len() / per_part + inner.len() / (5 * per_part)];
            prior.as_mut_slice()[i] = r.depth.as_slice()[i];
            picked.push(i);
        }
    }
    (prior, picked)
}

#[test]
fn pieces_that_hold_prior_pixels_end_at_them() {
    let Rendered {
        composed,
        r,
        normals,
        k,
        ..
    } = render("occ07_four_parts");
    let (prior, picked) = evenly_spaced_prior(&composed, &r, 4, 30);
    let params = CcParams {
        prior: Some(relief_bini::DepthPrior {
            depth: prior,
            weight: relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
        }),
        ..CcParams::default()
    };
    let projection = Projection::Perspective(k);
    let out = integrate_cc(&normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
    let (depth, gt) = (out.depth.as_slice(), r.depth.as_slice());
    let worst = picked
        .iter()
        .map(|&i| (depth[i] / gt[i]).ln().abs())
        .fold(0.0, f64::max);
    let m = made(&out.depth, &r.depth);
    println!("occ07 with 30 prior pixels per part: MADE {m:.3} mm, worst prior pixel off by {worst:.2e} in log depth");
    // Measured 1.8e-4 (the old build 6.7e-2): within cc's link window,
    // 3e-4 (groups move to their prior only past it), and a margin. MADE:
    // about twice the measured 1.83 mm (the old build 9.56).
    assert!(
        worst < 1e-3,
        "a prior pixel is {worst:.2e} off in log depth"
    );
    assert!(m < 4.0, "MADE {m:.3} mm");
}

/// occ02: a sphere in front of a box, apart. The solve puts the sphere
/// where some of its jump edges fit, enough for a link by count; the
/// occlusion order refuses it (informative edges beyond every crease say
/// the box is in front in places, the sphere in others), so the sphere is
/// a piece of unknown depth, and one prior pixel at its sample and one at
/// the box's place both. Measured: one unknown piece of 23,198 px, all
/// sphere; MADE 32.4 mm without a prior, 0.012 with the two pixels.
#[test]
fn a_sphere_placed_at_a_chance_offset_is_called_unknown() {
    let rendered = render("occ02_box_sphere");
    let (out, sphere) = cc_and_part(&rendered, |s| matches!(s, PartShape::Sphere));
    let Rendered {
        composed,
        r,
        normals,
        k,
        ..
    } = rendered;
    let (w, h) = r.depth.size();
    let projection = Projection::Perspective(k);
    let pieces = out.pieces.as_ref().expect("cc reports its pieces");
    let parts = composed.part_map(&r.triangle);
    let unknown: Vec<_> = pieces.unknown(256).collect();
    assert_eq!(unknown.len(), 1, "unknown pieces: {}", unknown.len());
    let (l, piece) = unknown[0];
    let sphere_px = (0..w * h)
        .filter(|&i| pieces.label.as_slice()[i] == l && parts.as_slice()[i] == Some(sphere))
        .count();
    let all_sphere = parts
        .as_slice()
        .iter()
        .filter(|p| **p == Some(sphere))
        .count();
    println!(
        "occ02: unknown piece {l} of {} px, {sphere_px} of the sphere's {all_sphere}; MADE {:.3} mm",
        piece.pixels,
        made(&out.depth, &r.depth)
    );
    assert!(
        sphere_px as f64 >= 0.99 * piece.pixels as f64,
        "not the sphere"
    );
    assert!(
        sphere_px as f64 >= 0.95 * all_sphere as f64,
        "only part of the sphere"
    );
    let mut prior = relief_geom::Grid::filled(w, h, f64::NAN);
    for (c, row) in [piece.sample, pieces.pieces[0].sample] {
        prior.as_mut_slice()[row * w + c] = r.depth.get(c, row).expect("inside the image");
    }
    let params = CcParams {
        prior: Some(relief_bini::DepthPrior {
            depth: prior,
            weight: relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
        }),
        ..CcParams::default()
    };
    let anchored = integrate_cc(&normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
    let m = made(&anchored.depth, &r.depth);
    println!("occ02 with two prior pixels: MADE {m:.3} mm");
    // Ten times the measured 0.012 mm; 32.4 without.
    assert!(m < 0.12, "MADE {m:.3} mm with the sphere anchored");
}

/// The prior's agreement (`relief_bini::prior_agreement`, `report.json`
/// `prior.agreement`, the warning past `--prior-tolerance-percent`): occ08's
/// two boxes have parallel front faces, so cc puts both sides of their jump
/// into one continuous component, and one prior pixel on each box cannot
/// both be met: measured 0.545 and 0.571 % (8 mm) off. On occ10, where cc
/// is right, 30 prior pixels per part all agree (measured: within 0.009 %).
/// With the lever script's random pixels (seed 0): occ08 0.58-0.67 % at 1
/// and 3 per part, every pixel past 0.2 %; none past it on occ09-13 at 1, 3
/// or 30 per part.
#[test]
fn a_prior_that_the_result_cannot_meet_is_measured_as_missed() {
    for (name, parts, per_part) in [
        ("occ08_parallel_boxes", 2, 1),
        ("occ10_bunny_on_box", 2, 30),
    ] {
        let Rendered {
            composed,
            r,
            normals,
            k,
            ..
        } = render(name);
        let (prior, _) = evenly_spaced_prior(&composed, &r, parts, per_part);
        let params = CcParams {
            prior: Some(relief_bini::DepthPrior {
                depth: prior.clone(),
                weight: relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
            }),
            ..CcParams::default()
        };
        let projection = Projection::Perspective(k);
        let out = integrate_cc(&normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
        let a = relief_bini::prior_agreement(&out.depth, &out.domain, &prior, &projection)
            .expect("prior pixels inside the domain");
        println!(
            "{name}, {per_part} prior px per part: median {:.3} %, max {:.3} %, MADE {:.3} mm",
            100.0 * a.median_relative,
            100.0 * a.max_relative,
            made(&out.depth, &r.depth)
        );
        assert_eq!(a.pixels, parts as usize * per_part);
        if name.starts_with("occ08") {
            // Half the boxes' 1.3 % jump each, less what the fit leaves.
            assert!(a.over(0.003) == a.pixels, "{:?}", a.offsets);
        } else {
            // Ten times below the 0.2 % default, with a margin.
            assert!(a.max_relative < 0.02e-2, "{:?}", a.offsets);
        }
    }
}
