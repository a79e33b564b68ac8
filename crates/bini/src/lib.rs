//! Bilateral normal integration (BiNI; Cao, Santo, Shi, Okura, Matsushita,
//! "Bilateral Normal Integration", ECCV 2022): from a normal map to the depth
//! map whose surface has those normals, keeping depth discontinuities.
//!
//! The energy has four one-sided difference equations per pixel (up, down,
//! right, left), each scaled by the pixel's facing component, weighted by
//! sigmoid bilateral weights that pick the smoother side; it is minimised by
//! iteratively reweighted least squares. Orthographic projection integrates
//! depth, perspective integrates log-depth.
//!
//! Other methods share the output type: [`integrate_cc`] (continuous
//! components, Milano et al. WACV 2026: one scale per smooth component,
//! perspective only), Poisson and the spectral [`baselines`], all reachable
//! through [`integrate_method`].
//!
//! Key items: [`integrate`], [`BiniParams`] (paper defaults), [`BiniOutput`]
//! (depth, weights, [`BiniInfo`]), [`Solver`] (the reference inner solve, an
//! exact iterative one, or a direct sparse Cholesky one), and
//! [`prior_agreement`] (how far a result ended from a depth prior).
//!
//! ```
//! use relief_bini::{integrate, BiniParams};
//! use relief_geom::{Grid, Mask, Projection};
//! // A plane z = 0.25 * col (orthographic, unit pixels): camera-frame normal
//! // (0.25, 0, -1) normalised.
//! let len = (1.0f64 + 0.0625).sqrt();
//! let normals = Grid::filled(16, 12, [0.25 / len, 0.0, -1.0 / len]);
//! let mask = Mask::filled(16, 12, true);
//! let out = integrate(&normals, &mask, &Projection::default(), &BiniParams::default()).unwrap();
//! let slope = out.depth.at(9, 5) - out.depth.at(8, 5);
//! assert!((slope - 0.25).abs() < 1e-3, "slope {slope}");
//! ```
//!
//! # Free offset and scale
//!
//! Normals fix depth up to one constant per connected component of the mask:
//! an offset (orthographic) or a scale (perspective). relief fixes it by a
//! rule, not by what the solver happens to return: without a depth prior each
//! component's mean depth is 0 (orthographic) or its mean log-depth is 0, i.e.
//! its geometric-mean depth is 1 (perspective). Components with a prior pixel
//! take the prior's offset or scale instead.
//!
//! # Excluded pixels
//!
//! Mask pixels with a non-finite or (near-)zero normal are removed from the
//! domain before integration, as are pixels left without any 4-neighbour
//! (isolated); their depth is NaN and [`BiniInfo`] counts them. Grazing
//! normals are counted and kept by default (see [`BiniParams::min_facing_cos`]).

mod agreement;
mod amg;
pub mod baselines;
mod cc;
mod csr;
mod direct;
mod domain;
mod exact;
mod info;
mod irls;
mod par;
mod params;
mod pcg;
mod problem;
mod stencil;

use std::time::Instant;

use relief_geom::{Mask, NormalMap, Projection};

pub use params::{
    BiniParams, DepthPrior, Solver, DEFAULT_CC_PRIOR_WEIGHT, DEFAULT_K, DEFAULT_MAX_ITER,
    DEFAULT_PRIOR_WEIGHT, DEFAULT_STOP_WINDOW, DEFAULT_TOL, EXACT_MAX_ITER, EXACT_STOP_WINDOW,
    REFERENCE_CG_MAX_ITER, REFERENCE_CG_TOL,
};

pub use agreement::{prior_agreement, PriorAgreement};
pub use cc::{integrate_cc, CcParams};
#[doc(hidden)]
pub use cc::{integrate_cc_traced, CcTrace};
pub use info::{
    BiniError, BiniInfo, BiniOutput, Excluded, Piece, Pieces, Progress, Timings, MIN_NORMAL_LENGTH,
};
use problem::Problem;

/// An integration method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Bilateral normal integration ([`integrate`]).
    #[default]
    Bini,
    /// Poisson integration: BiNI's equations with equal weights (k = 0), one
    /// exact solve.
    Poisson,
    /// Continuous components (Milano et al., WACV 2026; perspective only):
    /// [`integrate_cc`].
    Cc,
    /// Frankot-Chellappa (Fourier, periodic, orthographic): [`baselines::frankot_chellappa`].
    FrankotChellappa,
    /// DCT Poisson (cosine transform, Neumann, orthographic): [`baselines::dct_poisson`].
    Dct,
}

impl Method {
    /// `"bini"`, `"cc"`, `"poisson"`, `"fc"` or `"dct"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Bini => "bini",
            Method::Cc => "cc",
            Method::Poisson => "poisson",
            Method::FrankotChellappa => "fc",
            Method::Dct => "dct",
        }
    }
}

/// Integrates with `method`; every method returns the same output (the
/// spectral ones report constant weights 0.5 and no IRLS energies).
pub fn integrate_method(
    method: Method,
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &BiniParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<BiniOutput, BiniError> {
    match method {
        Method::Bini => integrate_with_progress(normals, mask, projection, params, progress),
        Method::Cc => {
            let p = CcParams {
                k: params.k,
                min_facing_cos: params.min_facing_cos,
                prior: params.prior.clone(),
                ..CcParams::default()
            };
            integrate_cc(normals, mask, projection, &p, progress)
        }
        Method::Poisson => {
            let p = BiniParams {
                k: 0.0,
                max_iter: 1,
                solver: Solver::Exact,
                ..params.clone()
            };
            let mut out = integrate_with_progress(normals, mask, projection, &p, progress)?;
            // One solve of a fixed quadratic: converged when that solve was.
            out.info.converged = out.info.cg_capped == 0;
            Ok(out)
        }
        Method::FrankotChellappa | Method::Dct => {
            let t0 = Instant::now();
            check_mask_size(normals, mask)?;
            let (domain, excluded, grazing_kept) =
                domain::domain(normals, mask, projection, params)?;
            let depth = if method == Method::Dct {
                baselines::dct_poisson(normals, &domain, projection)?
            } else {
                baselines::frankot_chellappa(normals, &domain, projection)?
            };
            let half = domain.map(|&m| if m { 0.5 } else { f64::NAN });
            let total = t0.elapsed().as_secs_f64();
            Ok(BiniOutput {
                depth,
                weights_vertical: half.clone(),
                weights_horizontal: half,
                info: BiniInfo {
                    iterations: 1,
                    initial_energy: f64::NAN,
                    converged: true,
                    pixels: domain.count(),
                    components: domain.components().1,
                    excluded,
                    grazing_kept,
                    seconds: Timings {
                        solve: total,
                        total,
                        ..Timings::default()
                    },
                    solver: params.solver,
                    ..BiniInfo::default()
                },
                domain,
                pieces: None,
            })
        }
    }
}

/// Integrates `normals` (camera frame, facing the camera) over `mask`.
pub fn integrate(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &BiniParams,
) -> Result<BiniOutput, BiniError> {
    integrate_with_progress(normals, mask, projection, params, &mut |_| {})
}

/// [`integrate`], calling `progress` after every IRLS step.
pub fn integrate_with_progress(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &BiniParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<BiniOutput, BiniError> {
    let t_start = Instant::now();
    check_params(params)?;
    check_mask_size(normals, mask)?;
    check_prior(normals, params.prior.as_ref())?;
    let (domain, excluded, grazing_kept) = domain::domain(normals, mask, projection, params)?;
    let (labels, components) = domain.components();
    let problem = Problem::new(normals, &domain, projection);
    let n = problem.n;
    let prior = irls::prior_per_unknown(params.prior.as_ref(), &problem, projection);
    let mut it = irls::Iterate::new(n);
    let threads = solver_threads(params.threads, n);
    let mut solver = irls::InnerSolver::new(params.solver, &problem, normals.width(), threads)?;
    let mut info = BiniInfo {
        initial_energy: problem.initial_energy(),
        pixels: n,
        components,
        excluded,
        grazing_kept,
        solver: params.solver,
        ..BiniInfo::default()
    };
    let mut timings = Timings {
        setup: t_start.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    irls::run(
        &problem,
        prior.as_deref(),
        params,
        &mut solver,
        &mut it,
        &mut info,
        &mut timings,
        progress,
    )?;

    // Fix each component's free offset / scale (see crate docs).
    let group = |k: usize| {
        labels.as_slice()[problem.pixel[k] as usize].expect("domain pixel has a label") as usize
    };
    fix_gauge(&mut it.z[1..=n], components, group, |k| {
        prior.as_ref().is_some_and(|v| v[k + 1].is_finite())
    });
    let (depth, wv_grid, wh_grid) = irls::maps(normals, &problem, projection, &it);
    timings.total = t_start.elapsed().as_secs_f64();
    info.seconds = timings;
    Ok(BiniOutput {
        depth,
        weights_vertical: wv_grid,
        weights_horizontal: wh_grid,
        domain,
        info,
        pieces: None,
    })
}

/// The gauge rule shared by every integrator (crate docs): `values` (log
/// depth, or depth in pixel units) fall into `n_groups` groups, `group(i)`
/// naming the group of value `i`; each group without a prior pixel
/// (`has_prior(i)`) is shifted to mean 0, i.e. geometric-mean depth 1 in
/// perspective. A group holding prior pixels keeps the position the prior
/// gave it.
pub(crate) fn fix_gauge(
    values: &mut [f64],
    n_groups: usize,
    group: impl Fn(usize) -> usize,
    has_prior: impl Fn(usize) -> bool,
) {
    let mut sums = vec![(0.0f64, 0usize, false); n_groups];
    for (i, &v) in values.iter().enumerate() {
        let g = &mut sums[group(i)];
        g.0 += v;
        g.1 += 1;
        g.2 |= has_prior(i);
    }
    for (i, v) in values.iter_mut().enumerate() {
        let (sum, count, prior) = sums[group(i)];
        if !prior {
            *v -= sum / count as f64;
        }
    }
}

/// Threads for an inner solve of `n` unknowns: `requested`, or (0) up to two,
/// one per 8k unknowns (smaller systems are faster on one thread).
fn solver_threads(requested: usize, n: usize) -> usize {
    if requested > 0 {
        return requested;
    }
    let available = std::thread::available_parallelism().map_or(1, |v| v.get());
    available.min(2).min(n / 8_192).max(1)
}

fn check_mask_size(normals: &NormalMap, mask: &Mask) -> Result<(), BiniError> {
    if mask.size() != normals.size() {
        return Err(BiniError::SizeMismatch {
            what: "mask",
            normals: normals.size(),
            other: mask.size(),
        });
    }
    Ok(())
}

/// A prior the size of the normal map, with a finite positive weight.
fn check_prior(normals: &NormalMap, prior: Option<&DepthPrior>) -> Result<(), BiniError> {
    let Some(pr) = prior else {
        return Ok(());
    };
    if pr.depth.size() != normals.size() {
        return Err(BiniError::SizeMismatch {
            what: "depth prior",
            normals: normals.size(),
            other: pr.depth.size(),
        });
    }
    if !(pr.weight.is_finite() && pr.weight > 0.0) {
        return Err(BiniError::InvalidParameter(format!(
            "prior weight must be finite and > 0, got {}",
            pr.weight
        )));
    }
    Ok(())
}

/// The bilateral sharpness k: finite and >= 0.
fn check_k(k: f64) -> Result<(), BiniError> {
    if !(k.is_finite() && k >= 0.0) {
        return Err(BiniError::InvalidParameter(format!(
            "k must be finite and >= 0, got {k}"
        )));
    }
    Ok(())
}

fn check_params(p: &BiniParams) -> Result<(), BiniError> {
    let bad = |m: String| Err(BiniError::InvalidParameter(m));
    check_k(p.k)?;
    if !(p.tol.is_finite() && p.tol >= 0.0) {
        return bad(format!("tol must be finite and >= 0, got {}", p.tol));
    }
    if p.max_iter == 0 {
        return bad("max_iter must be at least 1".into());
    }
    if p.stop_window == 0 || p.stop_window > p.max_iter {
        return bad(format!(
            "stop_window must be between 1 and max_iter ({}), got {}",
            p.max_iter, p.stop_window
        ));
    }
    if !(p.cg_tol > 0.0 && p.cg_tol < 1.0) {
        return bad(format!("cg_tol must be in (0, 1), got {}", p.cg_tol));
    }
    Ok(())
}
