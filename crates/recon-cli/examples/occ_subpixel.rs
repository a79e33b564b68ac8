//! Issue 18: how much of the gap between cc and BiNI on the touching scenes of
//! the occlusion suite depends on where the parts' creases fall between pixel
//! centres. Renders each touching scene with the principal point moved by a
//! fraction of a pixel (the whole image shifts by that much; the surfaces and
//! the truth are the same), integrates with BiNI (reference mode) and cc, and
//! prints MADE (one median scale, mm) per shift.
//!
//!     cargo run --release -p relief-recon-cli --example occ_subpixel -- [DOWNSCALE [SCENE [MIN_EDGES [CONTESTED]]]]
//!
//! `NO_PIECES=1` turns the piece consensus off (`CcParams::piece_fit = 0`);
//! `NOISE_DEG=s` adds Gaussian normal noise of about s degrees; `PIECES=1`
//! checks cc's map of known and unknown pieces against the truth.
//!
//! SCENE filters by name prefix (default: occ09-occ13); MIN_EDGES and
//! CONTESTED override `CcParams::consensus_min_edges` / `_contested`.

use relief_bini::{integrate, integrate_cc, BiniParams, CcParams};
use relief_geom::{DepthMap, Projection};
use relief_synth::{
    compose_scene, diligent_camera_downscaled, occlusion_suite, rasterize, PartShape, Pose, Shading,
};

/// Per part: the median log ratio (1e-3) of the truth to the depth after
/// the global median scale.
fn part_offsets(depth: &DepthMap, gt: &DepthMap, parts: &[Option<u32>]) -> Vec<f64> {
    let mut r: Vec<f64> = depth
        .as_slice()
        .iter()
        .zip(gt.as_slice())
        .filter(|(d, g)| d.is_finite() && g.is_finite() && **g > 0.0 && **d > 0.0)
        .map(|(d, g)| (g / d).ln())
        .collect();
    r.sort_by(f64::total_cmp);
    let s = r[r.len() / 2];
    let np = parts.iter().flatten().max().map_or(0, |&m| m as usize + 1);
    (0..np)
        .map(|k| {
            let mut v: Vec<f64> = depth
                .as_slice()
                .iter()
                .zip(gt.as_slice())
                .zip(parts)
                .filter(|((d, g), p)| {
                    **p == Some(k as u32) && d.is_finite() && g.is_finite() && **d > 0.0
                })
                .map(|((d, g), _)| (g / d).ln() - s)
                .collect();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN) * 1e3
        })
        .collect()
}

/// MADE after one median scale (BiNI's protocol).
fn made(depth: &DepthMap, gt: &DepthMap) -> f64 {
    let pairs: Vec<(f64, f64)> = depth
        .as_slice()
        .iter()
        .zip(gt.as_slice())
        .filter(|(d, g)| d.is_finite() && g.is_finite() && **g > 0.0 && **d > 0.0)
        .map(|(&d, &g)| (g, d))
        .collect();
    let mut r: Vec<f64> = pairs.iter().map(|(g, d)| g / d).collect();
    r.sort_by(f64::total_cmp);
    let s = r[r.len() / 2];
    pairs.iter().map(|(g, d)| (g - s * d).abs()).sum::<f64>() / pairs.len() as f64
}

/// Turns every normal by about `sigma` radians: a Gaussian tangent offset
/// per axis (Box-Muller over a fixed xorshift sequence), renormalised.
fn add_noise(normals: &mut relief_geom::NormalMap, sigma: f64) {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    for n in normals.as_mut_slice() {
        if !n.iter().all(|v| v.is_finite()) {
            continue;
        }
        let mut g = || (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
        let m = [n[0] + sigma * g(), n[1] + sigma * g(), n[2] + sigma * g()];
        *n = relief_geom::normalize3(m);
    }
}

/// PIECES=1: how well `pieces` says which depths are known. After the
/// median scale, each pixel's error relative to the reference piece's
/// median: pixels of known pieces more than 2 mm off, pixels of big
/// unknown pieces whose median is within 2 mm, and of those more than 2 mm
/// off.
fn piece_check(depth: &DepthMap, gt: &DepthMap, pieces: &relief_bini::Pieces) -> [usize; 3] {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ok = |i: usize| {
        let (d, g) = (depth.as_slice()[i], gt.as_slice()[i]);
        d.is_finite() && g.is_finite() && g > 0.0 && d > 0.0
    };
    let n = depth.as_slice().len();
    let scale = median(
        (0..n)
            .filter(|&i| ok(i))
            .map(|i| gt.as_slice()[i] / depth.as_slice()[i])
            .collect(),
    );
    let err = |i: usize| depth.as_slice()[i] * scale - gt.as_slice()[i];
    let label = pieces.label.as_slice();
    let errs_of = |l: u32| -> Vec<f64> {
        (0..n)
            .filter(|&i| ok(i) && label[i] == l)
            .map(err)
            .collect()
    };
    let e0 = median(errs_of(1));
    let mut out = [0usize; 3];
    for (l, p) in pieces.pieces.iter().enumerate() {
        let l = l as u32 + 1;
        let e = errs_of(l);
        if e.is_empty() {
            continue;
        }
        if p.known {
            out[0] += e.iter().filter(|v| (*v - e0).abs() > 2.0).count();
        } else if p.pixels >= 256 {
            let off = (median(e.clone()) - e0).abs() > 2.0;
            out[if off { 2 } else { 1 }] += e.len();
        }
    }
    out
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let downscale: usize = args.first().map_or(Ok(1), |a| a.parse())?;
    let filter = args.get(1).cloned();
    let defaults = CcParams::default();
    let cc_params = CcParams {
        consensus_min_edges: args
            .get(2)
            .map_or(Ok(defaults.consensus_min_edges), |a| a.parse())?,
        consensus_contested: args
            .get(3)
            .map_or(Ok(defaults.consensus_contested), |a| a.parse())?,
        // NO_PIECES=1: without the piece consensus.
        piece_fit: if std::env::var_os("NO_PIECES").is_some() {
            0.0
        } else {
            defaults.piece_fit
        },
        ..defaults
    };
    // NOISE_DEG=s: each normal turned by a Gaussian angle of s degrees per
    // axis (a fixed xorshift sequence), as a learned estimator's are.
    let noise_deg: f64 = std::env::var("NOISE_DEG").map_or(Ok(0.0), |v| v.parse())?;
    let (k0, w, h) = diligent_camera_downscaled(downscale);
    let bunny = std::path::PathBuf::from("../shared/data/stanford-bunny/stanford-bunny.obj");
    let spot = std::path::PathBuf::from("../shared/data/keenan-spot/spot_triangulated.obj");
    println!("| scene | shift (px, x / y) | BiNI | cc | cc / BiNI |");
    println!("|---|---|---|---|---|");
    let mut sums = [0.0f64; 2];
    let mut count = 0;
    for scene in occlusion_suite().into_iter().filter(|s| match &filter {
        Some(f) => s.name.starts_with(f.as_str()),
        None => ["occ09", "occ10", "occ11", "occ12", "occ13"]
            .iter()
            .any(|n| s.name.starts_with(n)),
    }) {
        let meshes: Vec<_> = scene
            .parts
            .iter()
            .map(|p| match p.shape {
                PartShape::Bunny => relief_io::read_obj(bunny.as_ref()),
                PartShape::Spot => relief_io::read_obj(spot.as_ref()),
                s => Ok(s.primitive_mesh().expect("a primitive part")),
            })
            .collect::<Result<_, _>>()?;
        let refs: Vec<_> = meshes.iter().collect();
        let composed = compose_scene(&scene.parts, &refs, &scene.view());
        for (dx, dy) in [
            (0.0, 0.0),
            (0.0, 0.25),
            (0.0, 0.5),
            (0.0, 0.75),
            (0.37, 0.61),
        ] {
            let mut k = k0;
            k.cx += dx;
            k.cy += dy;
            let mut r = rasterize(&composed.mesh, &Pose::IDENTITY, &k, w, h, Shading::Smooth);
            if noise_deg > 0.0 {
                add_noise(&mut r.normals, noise_deg.to_radians());
            }
            let projection = Projection::Perspective(k);
            let cc = integrate_cc(&r.normals, &r.mask, &projection, &cc_params, &mut |_| {})?;
            // NO_BINI=1: cc alone (BiNI's column is then NaN).
            let bini = if std::env::var_os("NO_BINI").is_some() {
                None
            } else {
                Some(integrate(
                    &r.normals,
                    &r.mask,
                    &projection,
                    &BiniParams::default(),
                )?)
            };
            let mb = bini.as_ref().map_or(f64::NAN, |b| made(&b.depth, &r.depth));
            let mc = made(&cc.depth, &r.depth);
            if std::env::var_os("PARTS").is_some() {
                let parts = composed.part_map(&r.triangle);
                let fmt = |d: &DepthMap| {
                    part_offsets(d, &r.depth, parts.as_slice())
                        .iter()
                        .map(|v| format!("{v:+.3}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                };
                eprintln!(
                    "{} {dx}/{dy}: part log offsets (1e-3) BiNI [{}] cc [{}]",
                    scene.name,
                    bini.as_ref().map_or("-".to_string(), |b| fmt(&b.depth)),
                    fmt(&cc.depth)
                );
            }
            if std::env::var_os("PIECES").is_some() {
                if let Some(p) = &cc.pieces {
                    let [wrong_known, needless, flagged] = piece_check(&cc.depth, &r.depth, p);
                    eprintln!(
                        "{} {dx}/{dy}: pieces {}, unknown >= 256 px {}: off by > 2 mm but called known {wrong_known} px, \
                         called unknown but within 2 mm {needless} px, called unknown and off {flagged} px",
                        scene.name,
                        p.pieces.len(),
                        p.unknown(256).count()
                    );
                }
            }
            sums[0] += mb;
            sums[1] += mc;
            count += 1;
            println!(
                "| {} | {dx} / {dy} | {mb:.3} | {mc:.3} | {:.2} |",
                scene.name,
                mc / mb
            );
        }
    }
    println!(
        "mean over {count}: BiNI {:.3}, cc {:.3} ({:+.0} %)",
        sums[0] / count as f64,
        sums[1] / count as f64,
        100.0 * (sums[1] / sums[0] - 1.0)
    );
    Ok(())
}
