//! Issue 18: continuous components on two touching scenes of the occlusion
//! suite (`relief_synth::occlusion_suite`: occ09, a sphere sunk into a tilted
//! slab, and occ11, two fused spheres), rendered here at half the DiLiGenT
//! camera's resolution (306 x 256), with the renderer's own normals. Parts
//! that touch at a visible crease and also meet at occlusion jumps: cc used
//! to fit the parts' relative scale to all crossing edges (jumps included)
//! and freeze it at the merge, 3.45 mm MADE on occ09 at full size against
//! BiNI's 0.23; the pair consensus (`CcParams::consensus_width`) fixes it.
//!
//! Measured with this build (MADE mm, cc / BiNI reference mode / cc with
//! the consensus off): occ09 0.234 / 0.388 / 3.289, occ11 0.107 / 0.535 / 0.393
//! (4.5 s for all six runs).

use relief_bini::{integrate, integrate_cc, BiniParams, CcParams, DepthPrior};
use relief_geom::{DepthMap, Projection};
use relief_synth::{
    compose_scene, diligent_camera_downscaled, occlusion_suite, rasterize, ComposedScene,
    MeshRender, OcclusionScene, Pose, Shading,
};

/// MADE after one median scale (BiNI's protocol), in the scene's mm.
fn made(depth: &DepthMap, gt: &DepthMap) -> f64 {
    let mut pairs = Vec::new();
    for (&d, &g) in depth.as_slice().iter().zip(gt.as_slice()) {
        if d.is_finite() && g.is_finite() && g > 0.0 && d > 0.0 {
            pairs.push((g, d));
        }
    }
    let mut ratios: Vec<f64> = pairs.iter().map(|(g, d)| g / d).collect();
    ratios.sort_by(f64::total_cmp);
    let s = ratios[ratios.len() / 2];
    pairs.iter().map(|(g, d)| (g - s * d).abs()).sum::<f64>() / pairs.len() as f64
}

/// The suite's scene whose name starts with `name` (primitive parts only),
/// rendered through `k` at `w x h`.
fn render(
    name: &str,
    k: &relief_geom::Intrinsics,
    w: usize,
    h: usize,
) -> (OcclusionScene, ComposedScene, MeshRender) {
    let scene = occlusion_suite()
        .into_iter()
        .find(|s| s.name.starts_with(name))
        .unwrap();
    let meshes: Vec<_> = scene
        .parts
        .iter()
        .map(|p| p.shape.primitive_mesh().expect("a primitive part"))
        .collect();
    let refs: Vec<_> = meshes.iter().collect();
    let composed = compose_scene(&scene.parts, &refs, &scene.view());
    let r = rasterize(&composed.mesh, &Pose::IDENTITY, k, w, h, Shading::Smooth);
    (scene, composed, r)
}

#[test]
fn cc_is_no_worse_than_bini_on_touching_parts() {
    let (k, w, h) = diligent_camera_downscaled(2);
    let projection = Projection::Perspective(k);
    for name in ["occ09", "occ11"] {
        let (scene, _, r) = render(name, &k, w, h);
        let bini = integrate(&r.normals, &r.mask, &projection, &BiniParams::default()).unwrap();
        let cc = integrate_cc(
            &r.normals,
            &r.mask,
            &projection,
            &CcParams::default(),
            &mut |_| {},
        )
        .unwrap();
        let off = CcParams {
            consensus_width: 0.0,
            ..CcParams::default()
        };
        let paper = integrate_cc(&r.normals, &r.mask, &projection, &off, &mut |_| {}).unwrap();
        let (m_bini, m_cc, m_paper) = (
            made(&bini.depth, &r.depth),
            made(&cc.depth, &r.depth),
            made(&paper.depth, &r.depth),
        );
        println!(
            "{}: MADE cc {m_cc:.3} mm, BiNI {m_bini:.3}, cc without consensus {m_paper:.3}",
            scene.name
        );
        // Tolerance: 10 % of BiNI's MADE plus 0.02 mm.
        assert!(
            m_cc <= 1.1 * m_bini + 0.02,
            "{}: cc {m_cc:.3} mm against BiNI {m_bini:.3}",
            scene.name
        );
    }
}

/// One ground-truth depth pixel per part: the middle one, in raster order,
/// of the part's pixels whose 8 neighbours show the same part.
fn one_pixel_per_part(parts: &relief_geom::Grid<Option<u32>>, gt: &DepthMap) -> DepthMap {
    let (w, h) = (parts.width(), parts.height());
    let p = parts.as_slice();
    let n_parts = p.iter().flatten().max().map_or(0, |&m| m as usize + 1);
    let mut inner: Vec<Vec<usize>> = vec![Vec::new(); n_parts];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            let Some(k) = p[i] else { continue };
            let same = (-1isize..=1).all(|dy| {
                (-1isize..=1).all(|dx| p[(i as isize + dy * w as isize + dx) as usize] == Some(k))
            });
            if same && gt.as_slice()[i].is_finite() {
                inner[k as usize].push(i);
            }
        }
    }
    let mut prior = relief_geom::Grid::filled(w, h, f64::NAN);
    for pixels in &inner {
        let i = pixels[pixels.len() / 2];
        prior.as_mut_slice()[i] = gt.as_slice()[i];
    }
    prior
}

#[test]
fn one_prior_pixel_per_part_fixes_separate_parts_for_cc_but_not_for_bini() {
    // occ02: a box and a sphere that never touch visibly, so no normal tells
    // their relative depth; at full size every mode is 32 mm off, cc with one
    // GT pixel per part 0.012 mm, the exact mode with --lambda1 1e6 and the
    // same pixels still 32 mm (a sparse prior pins its pixels in BiNI's
    // energy: the CLI warns about it).
    let (k, w, h) = diligent_camera_downscaled(2);
    let projection = Projection::Perspective(k);
    let (scene, composed, r) = render("occ02", &k, w, h);
    let prior = one_pixel_per_part(&composed.part_map(&r.triangle), &r.depth);
    let n_prior = prior.as_slice().iter().filter(|v| v.is_finite()).count();
    assert_eq!(n_prior, scene.parts.len());
    let cc = |prior: Option<DepthPrior>| {
        let params = CcParams {
            prior,
            ..CcParams::default()
        };
        let out = integrate_cc(&r.normals, &r.mask, &projection, &params, &mut |_| {}).unwrap();
        made(&out.depth, &r.depth)
    };
    let without = cc(None);
    let with = cc(Some(DepthPrior {
        depth: prior.clone(),
        weight: relief_bini::DEFAULT_CC_PRIOR_WEIGHT,
    }));
    let exact = integrate(
        &r.normals,
        &r.mask,
        &projection,
        &BiniParams {
            prior: Some(DepthPrior {
                depth: prior,
                weight: 1e6,
            }),
            ..BiniParams::exact()
        },
    )
    .unwrap();
    let exact = made(&exact.depth, &r.depth);
    println!("occ02 at half size: cc {without:.3} mm without prior, {with:.3} with one pixel per part; exact with it {exact:.3}");
    assert!(without > 10.0, "cc without a prior: {without:.3} mm");
    assert!(with < 0.5, "cc with one prior pixel per part: {with:.3} mm");
    assert!(exact > 10.0, "exact with one prior pixel per part: {exact:.3} mm (update the CLI warning and README if this is fixed)");
}
