//! The JSON report of `bini integrate` and its one-line summary.

use relief_bini::{BiniOutput, BiniParams};
use relief_geom::{Projection, TriMesh};
use relief_metrics::{Alignment, AngularErrorStats, DepthErrorStats};
use serde_json::{json, Value};

use crate::integrate::{Inputs, IntegrateArgs};

/// The report without metrics and I/O timings.
pub fn build(
    args: &IntegrateArgs,
    inputs: &Inputs,
    out: &BiniOutput,
    mesh: &TriMesh,
    params: &BiniParams,
) -> Value {
    let info = &out.info;
    let (w, h) = inputs.normals.size();
    let camera = match inputs.projection {
        Projection::Orthographic { pixel_size } => json!({ "pixel_size": pixel_size }),
        Projection::Perspective(k) => json!({ "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy }),
    };
    let mut report = json!({
        "tool": format!("bini {}", env!("CARGO_PKG_VERSION")),
        "normals": args.normals.display().to_string(),
        "width": w,
        "height": h,
        "mask_pixels": inputs.mask.count(),
        "pixels": info.pixels,
        "components": info.components,
        "projection": inputs.projection.name(),
        "camera": camera,
        "k": params.k,
        "tol": params.tol,
        "max_iter": params.max_iter,
        "stop_window": params.stop_window,
        "method": format!("{:?}", args.method).to_lowercase(),
        "solver": info.solver.name(),
        "iterations": info.iterations,
        "converged": info.converged,
        "energy": info.energy(),
        "initial_energy": info.initial_energy,
        "energies": info.energies,
        "cg_iterations": info.cg_iterations.iter().sum::<usize>(),
        "cg_capped": info.cg_capped,
        "excluded": {
            "non_finite": info.excluded.non_finite,
            "zero": info.excluded.zero,
            "grazing": info.excluded.grazing,
            "isolated": info.excluded.isolated,
        },
        "grazing_kept": info.grazing_kept,
        "mesh": { "vertices": mesh.vertex_count(), "triangles": mesh.triangle_count() },
    });
    if let (Some(prior), Some(depth)) = (&params.prior, &inputs.prior) {
        let (pixels, mask) =
            crate::integrate::prior_coverage(depth, &inputs.mask, &inputs.projection);
        report["prior"] = json!({
            "pixels": pixels,
            "fraction_of_mask": pixels as f64 / mask.max(1) as f64,
            "weight": prior.weight,
        });
    }
    if info.continuous_components > 0 {
        report["cc"] = json!({
            "initial_components": info.continuous_components,
            "merges": info.merges,
            "suspect_edges": info.suspect_edges,
            "refine_cg_iterations": info.refine_cg_iterations,
            "piece_moves": info.piece_moves,
            "prior_piece_moves": info.prior_piece_moves,
        });
        if let Some(pieces) = &out.pieces {
            report["cc"]["pieces"] = pieces_json(pieces);
        }
    }
    report
}

/// `prior.agreement` of `report.json`: how far the surface ended from the
/// prior around its pixels (percent; the 16 worst pixels listed).
pub fn agreement_json(a: &relief_bini::PriorAgreement, tolerance: f64) -> Value {
    let mut worst: Vec<_> = a.offsets.iter().collect();
    worst.sort_by(|x, y| y.1.abs().total_cmp(&x.1.abs()));
    json!({
        "pixels": a.pixels,
        "median_abs_percent": 100.0 * a.median_relative,
        "max_abs_percent": 100.0 * a.max_relative,
        "tolerance_percent": 100.0 * tolerance,
        "over_tolerance": a.over(tolerance),
        "worst": worst
            .iter()
            .take(16)
            .map(|((c, r), o)| json!({ "pixel": [c, r], "offset_percent": 100.0 * o }))
            .collect::<Vec<_>>(),
    })
}

/// Unknown pieces smaller than this are only counted in `report.json`
/// and not warned about.
pub const PIECE_MIN_PIXELS: usize = 256;

/// `cc.pieces`: how many, the reference, the big pieces whose depth is
/// unknown (label in `pieces.png`, pixels, a sample pixel) and the small
/// ones' totals.
fn pieces_json(pieces: &relief_bini::Pieces) -> Value {
    let unknown: Vec<Value> = pieces
        .unknown(PIECE_MIN_PIXELS)
        .map(|(label, p)| json!({ "label": label, "pixels": p.pixels, "sample": [p.sample.0, p.sample.1] }))
        .collect();
    let small: Vec<&relief_bini::Piece> = pieces
        .pieces
        .iter()
        .filter(|p| !p.known && p.pixels < PIECE_MIN_PIXELS)
        .collect();
    let known: Vec<Value> = pieces
        .pieces
        .iter()
        .enumerate()
        .filter(|(_, p)| p.known)
        .map(|(i, p)| json!({ "label": i + 1, "pixels": p.pixels, "prior_pixels": p.prior_pixels, "sample": [p.sample.0, p.sample.1] }))
        .collect();
    json!({
        "count": pieces.pieces.len(),
        "known": known,
        "unknown": unknown,
        "unknown_pixels": pieces.unknown(PIECE_MIN_PIXELS).map(|(_, p)| p.pixels).sum::<usize>(),
        "small_unknown_pieces": small.len(),
        "small_unknown_pixels": small.iter().map(|p| p.pixels).sum::<usize>(),
    })
}

fn angular_json(s: &AngularErrorStats) -> Value {
    json!({
        "count": s.count,
        "mean_deg": s.mean_deg,
        "median_deg": s.median_deg,
        "rmse_deg": s.rmse_deg,
        "pct_under_11_25": s.pct_under_11_25,
        "pct_under_22_5": s.pct_under_22_5,
        "pct_under_30": s.pct_under_30,
        "n_rmse": s.n_rmse,
    })
}

fn depth_json(s: &DepthErrorStats, alignment: &str, made_bini: Option<f64>) -> Value {
    json!({
        "alignment": alignment,
        "count": s.count,
        "made": s.made,
        "rmse": s.rmse,
        "made_bini_protocol": made_bini,
        "groups": s.groups.iter().map(|g| json!({"label": g.label, "count": g.count, "offset_or_scale": g.offset_or_scale})).collect::<Vec<_>>(),
    })
}

/// Normal and depth errors: the report's `metrics`.
pub fn metrics(inputs: &Inputs, out: &BiniOutput) -> Value {
    let surface = relief_normals::surface_normals(&out.depth, &inputs.projection);
    let mut metrics = serde_json::Map::new();
    if let Some(s) = relief_metrics::angular_error(&surface, &inputs.normals, &out.domain) {
        metrics.insert("surface_vs_input_normals".into(), angular_json(&s));
    }
    if let Some(gt) = &inputs.gt_normals {
        if let Some(s) = relief_metrics::angular_error(&surface, gt, &out.domain) {
            metrics.insert("surface_vs_gt_normals".into(), angular_json(&s));
        }
        if let Some(s) = relief_metrics::angular_error(&inputs.normals, gt, &out.domain) {
            metrics.insert("input_vs_gt_normals".into(), angular_json(&s));
        }
    }
    if let Some(gt) = &inputs.gt_depth {
        let (labels, _) = out.domain.components();
        let (alignment, name) = match inputs.projection {
            Projection::Orthographic { .. } => (Alignment::Offset, "offset per component"),
            Projection::Perspective(_) => (Alignment::Scale, "scale per component"),
        };
        let made_bini = match inputs.projection {
            Projection::Perspective(_) => relief_metrics::bini_made(&out.depth, gt),
            Projection::Orthographic { .. } => None,
        };
        if let Some(s) = relief_metrics::depth_error(&out.depth, gt, &labels, alignment) {
            metrics.insert("depth".into(), depth_json(&s, name, made_bini));
        }
    }
    Value::Object(metrics)
}

/// Fills `seconds`.
pub fn set_seconds(
    report: &mut Value,
    out: &BiniOutput,
    read: f64,
    mesh: f64,
    render: f64,
    metrics: f64,
    write: f64,
    total: f64,
) {
    let t = &out.info.seconds;
    report["seconds"] = json!({
        "total": total,
        "read": read,
        "integrate": t.total,
        "setup": t.setup,
        "assemble": t.assemble,
        "solve": t.solve,
        "weights": t.weights,
        "mesh": mesh,
        "render": render,
        "metrics": metrics,
        "write": write,
    });
}

/// One line: size, iterations, energy, time and the headline errors.
pub fn summary_line(r: &Value) -> String {
    let mut s = format!(
        "bini: {}x{} {}, {} px, {} component(s), {} iterations ({}), energy {}, {:.2} s",
        r["width"],
        r["height"],
        r["projection"].as_str().unwrap_or("?"),
        r["pixels"],
        r["components"],
        r["iterations"],
        if r["converged"].as_bool() == Some(true) {
            "converged"
        } else {
            "not converged"
        },
        r["energy"]
            .as_f64()
            .map_or("-".to_string(), |e| format!("{e:.6}")),
        r["seconds"]["total"].as_f64().unwrap_or(f64::NAN),
    );
    let m = &r["metrics"];
    if let Some(v) = m["surface_vs_input_normals"]["mean_deg"].as_f64() {
        s += &format!(", normal MAE vs input {v:.3} deg");
    }
    if let Some(v) = m["surface_vs_gt_normals"]["mean_deg"].as_f64() {
        s += &format!(", vs GT {v:.3} deg");
    }
    if let Some(v) = m["depth"]["made"].as_f64() {
        s += &format!(
            ", MADE {v:.4}, depth RMSE {:.4}",
            m["depth"]["rmse"].as_f64().unwrap_or(f64::NAN)
        );
    }
    s
}
