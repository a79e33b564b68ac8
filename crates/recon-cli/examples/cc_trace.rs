//! Issue 18: what continuous-components integration does, merge by merge,
//! with the crossing edges between two GT parts of an occlusion-suite scene
//! (`recon synth diligent --suite occlusion`).
//!
//! For every scale-IRLS iteration, over the crossing edges whose ends lie in
//! different parts (`parts.png`): contact edges (GT |dz| <= 2 mm) and jump
//! edges (> 10 mm), the 10/50/90 % quantiles of their signed log-depth
//! residuals times 1500 mm (at a crease the residual is the error in the two
//! parts' relative offset), their total weights, and at a merge which kind
//! of edge the Boruvka picks chose. Last, per part its MADE and median log
//! offset after the global median scale, and the MADE (one median scale, mm).
//!
//!     cargo run --release -p relief-recon-cli --example cc_trace -- SCENE [WIDTH [MIN_EDGES]]
//!
//! WIDTH is `CcParams::consensus_width` (0: the paper's method).

use std::path::PathBuf;

use relief_bini::{integrate_cc_traced, CcParams, CcTrace};
use relief_geom::{NormalFrame, Projection};

/// (residual, weight) per edge.
type Residuals = Vec<(f64, f64)>;

fn quantiles(v: &mut [f64]) -> String {
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * 1500.0;
    format!("{:+.2}/{:+.2}/{:+.2}", q(0.1), q(0.5), q(0.9))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .expect("usage: cc_trace SCENE [WIDTH [MIN_EDGES]]"),
    );
    let defaults = CcParams::default();
    let width: f64 = args
        .get(1)
        .map_or(Ok(defaults.consensus_width), |a| a.parse())?;
    let min_edges: usize = args
        .get(2)
        .map_or(Ok(defaults.consensus_min_edges), |a| a.parse())?;
    // SHIFT="dx,dy": render the scene named by the folder in-process with
    // f64 normals and the principal point moved by (dx, dy) pixels, as
    // `occ_subpixel` does, instead of reading its files; DOWNSCALE=N renders
    // at 1/N of the DiLiGenT camera's resolution.
    let (normals, mask, depth, k, parts) = match std::env::var("SHIFT") {
        Ok(shift) => {
            let (dx, dy) = shift.split_once(',').expect("SHIFT=dx,dy");
            let (dx, dy): (f64, f64) = (dx.parse()?, dy.parse()?);
            let name = dir.file_name().unwrap().to_string_lossy().to_string();
            let scene = relief_synth::occlusion_suite()
                .into_iter()
                .find(|s| s.name == name)
                .expect("a scene of the suite");
            let meshes: Vec<_> = scene
                .parts
                .iter()
                .map(|p| match p.shape {
                    relief_synth::PartShape::Bunny => relief_io::read_obj(
                        "../shared/data/stanford-bunny/stanford-bunny.obj".as_ref(),
                    ),
                    relief_synth::PartShape::Spot => relief_io::read_obj(
                        "../shared/data/keenan-spot/spot_triangulated.obj".as_ref(),
                    ),
                    s => Ok(s.primitive_mesh().expect("a primitive part")),
                })
                .collect::<Result<_, _>>()?;
            let refs: Vec<_> = meshes.iter().collect();
            let composed = relief_synth::compose_scene(&scene.parts, &refs, &scene.view());
            let down: usize = std::env::var("DOWNSCALE").map_or(1, |v| v.parse().unwrap());
            let (mut k, w, h) = relief_synth::diligent_camera_downscaled(down);
            k.cx += dx;
            k.cy += dy;
            let r = relief_synth::rasterize(
                &composed.mesh,
                &relief_synth::Pose::IDENTITY,
                &k,
                w,
                h,
                relief_synth::Shading::Smooth,
            );
            let parts: Vec<u8> = composed
                .part_map(&r.triangle)
                .as_slice()
                .iter()
                .map(|p| p.map_or(0, |p| p as u8 + 1))
                .collect();
            (r.normals, r.mask, r.depth, k, parts)
        }
        Err(_) => {
            let normals = relief_io::read_normal_map(
                &dir.join("normal_map.png"),
                NormalFrame::OpenGl,
                [false; 3],
            )?
            .normals;
            let (w, h) = normals.size();
            let mask = relief_io::read_mask(&dir.join("mask.png"), Some((w, h)))?;
            let depth = relief_io::read_depth(&dir.join("depth_gt.npy"))?;
            let k = relief_io::read_intrinsics(&dir.join("K.txt"))?;
            let parts = image::open(dir.join("parts.png"))?.to_luma8().into_raw();
            (normals, mask, depth, k, parts)
        }
    };
    let part = |g: u32| parts[g as usize];
    let z = |g: u32| depth.as_slice()[g as usize];
    let params = CcParams {
        consensus_width: width,
        consensus_min_edges: min_edges,
        ..CcParams::default()
    };
    println!(
        "{} (consensus width {width}, min edges {min_edges})",
        dir.display()
    );
    println!("| it | comps | uniform | merge | part pair | contact n / r q10/50/90 mm / weight | jump n / r q10/50/90 mm / weight | picks across parts: contact / jump / other |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut trace = |t: &CcTrace| {
        let mut by_pair: std::collections::BTreeMap<(u8, u8), [Residuals; 2]> = Default::default();
        for (j, &(a, b)) in t.ends.iter().enumerate() {
            let (pa, pb) = (part(a), part(b));
            if pa == pb {
                continue;
            }
            let dz = (z(a) - z(b)).abs();
            let kind = if dz <= 2.0 {
                0
            } else if dz > 10.0 {
                1
            } else {
                continue;
            };
            // Orient low part -> high part.
            let r = if pa < pb {
                t.residual[j]
            } else {
                -t.residual[j]
            };
            by_pair.entry((pa.min(pb), pa.max(pb))).or_default()[kind].push((r, t.weight[j]));
        }
        let mut picks = [0usize; 3];
        for &j in &t.picks {
            if j == u32::MAX {
                continue;
            }
            let (a, b) = t.ends[j as usize];
            if part(a) != part(b) {
                let dz = (z(a) - z(b)).abs();
                picks[if dz <= 2.0 {
                    0
                } else if dz > 10.0 {
                    1
                } else {
                    2
                }] += 1;
            }
        }
        for ((pa, pb), [c, jmp]) in &by_pair {
            let cell = |v: &[(f64, f64)]| {
                let mut r: Vec<f64> = v.iter().map(|x| x.0).collect();
                let wsum: f64 = v.iter().map(|x| x.1).sum();
                format!("{} / {} / {:.3e}", v.len(), quantiles(&mut r), wsum)
            };
            println!(
                "| {} | {} | {} | {} | {pa}-{pb} | {} | {} | {} |",
                t.iteration,
                t.n_comp,
                t.uniform,
                t.merging,
                cell(c),
                cell(jmp),
                if t.merging {
                    format!("{} / {} / {}", picks[0], picks[1], picks[2])
                } else {
                    String::new()
                }
            );
        }
    };
    let t0 = std::time::Instant::now();
    let out = integrate_cc_traced(
        &normals,
        &mask,
        &Projection::Perspective(k),
        &params,
        &mut trace,
    )?;
    let secs = t0.elapsed().as_secs_f64();
    let mut ratios = Vec::new();
    let mut pairs = Vec::new();
    for (g, &d) in out.depth.as_slice().iter().enumerate() {
        let gt = depth.as_slice()[g];
        if d.is_finite() && gt.is_finite() && gt > 0.0 && mask.as_slice()[g] {
            ratios.push(gt / d);
            pairs.push((gt, d));
        }
    }
    ratios.sort_by(f64::total_cmp);
    let s = ratios[ratios.len() / 2];
    let made = pairs.iter().map(|(gt, d)| (gt - s * d).abs()).sum::<f64>() / pairs.len() as f64;
    let n_parts = parts.iter().copied().max().unwrap_or(0);
    for part_id in 1..=n_parts {
        let mut v: Vec<(f64, f64)> = Vec::new();
        for (g, &d) in out.depth.as_slice().iter().enumerate() {
            let gt = depth.as_slice()[g];
            if parts[g] == part_id
                && d.is_finite()
                && gt.is_finite()
                && gt > 0.0
                && mask.as_slice()[g]
            {
                v.push((gt, d));
            }
        }
        if v.is_empty() {
            continue;
        }
        let mut lr: Vec<f64> = v.iter().map(|(gt, d)| (gt / (s * d)).ln()).collect();
        lr.sort_by(f64::total_cmp);
        let part_made = v.iter().map(|(gt, d)| (gt - s * d).abs()).sum::<f64>() / v.len() as f64;
        println!(
            "part {part_id}: {} px, MADE {part_made:.3} mm, median log offset {:+.3e}",
            v.len(),
            lr[lr.len() / 2]
        );
    }
    println!(
        "MADE {made:.3} mm, {} iterations, {} merges, {} initial components, {secs:.2} s (traced)",
        out.info.iterations, out.info.merges, out.info.continuous_components
    );
    Ok(())
}
