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
//! exact iterative one, or a direct sparse Cholesky one).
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

mod amg;
pub mod baselines;
mod cc;
mod csr;
mod direct;
mod domain;
mod exact;
mod info;
mod par;
mod params;
mod pcg;
mod problem;
mod stencil;

use std::time::Instant;

use relief_geom::{Grid, Mask, NormalMap, Projection};

pub use params::{
    BiniParams, DepthPrior, Solver, DEFAULT_CC_PRIOR_WEIGHT, DEFAULT_K, DEFAULT_MAX_ITER,
    DEFAULT_PRIOR_WEIGHT, DEFAULT_STOP_WINDOW, DEFAULT_TOL, EXACT_MAX_ITER, EXACT_STOP_WINDOW,
    REFERENCE_CG_MAX_ITER, REFERENCE_CG_TOL,
};

pub use cc::{integrate_cc, CcParams};
#[doc(hidden)]
pub use cc::{integrate_cc_traced, CcTrace};
pub use info::{BiniError, BiniInfo, BiniOutput, Excluded, Progress, Timings, MIN_NORMAL_LENGTH};
use problem::Problem;
use stencil::Stencil;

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

    // Prior values per unknown, in the integrated variable (log-depth in perspective).
    let prior: Option<Vec<f64>> = params.prior.as_ref().map(|pr| {
        let mut v = vec![f64::NAN; n + 2];
        for (k, &p) in problem.pixel.iter().enumerate() {
            let d = pr.depth.as_slice()[p as usize];
            v[k + 1] = match projection {
                Projection::Orthographic { .. } => d,
                Projection::Perspective(_) => {
                    if d > 0.0 {
                        d.ln()
                    } else {
                        f64::NAN
                    }
                }
            };
        }
        v
    });
    let prior = prior.filter(|v| v.iter().any(|x| x.is_finite()));

    let mut z = vec![0.0; n + 2];
    let mut w_u = vec![0.5; n + 2];
    let mut w_v = vec![0.5; n + 2];
    let mut rhs = vec![0.0; n + 2];
    let mut stencil = Stencil::zeros(n);
    let mut inv_diag = vec![0.0; n + 2];
    let chunks = stencil::make_chunks(&problem.segments);
    let mut work = pcg::CgWork::new(n);
    let threads = solver_threads(params.threads, n);
    let mut exact_solver = match params.solver {
        Solver::Exact => Some(exact::ExactSolver::new(
            &problem,
            normals.width(),
            threads > 1,
        )),
        Solver::Reference | Solver::Direct => None,
    };
    let mut direct_solver = match params.solver {
        Solver::Direct => Some(direct::DirectSolver::new(&problem.graph, threads)?),
        Solver::Reference | Solver::Exact => None,
    };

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
    let mut energy_prev = info.initial_energy;
    // Energies before each step's solve, for the stop window.
    let mut history = vec![info.initial_energy];
    for iteration in 1..=params.max_iter {
        let t0 = Instant::now();
        if let Some(pv) = &prior {
            // The reference shifts z by the mean prior residual first.
            let (mut s, mut c) = (0.0, 0usize);
            for i in 1..=n {
                if pv[i].is_finite() {
                    s += pv[i] - z[i];
                    c += 1;
                }
            }
            let shift = s / c as f64;
            for zi in &mut z[1..=n] {
                *zi += shift;
            }
        }
        stencil.assemble(
            &problem,
            &w_u,
            &w_v,
            prior
                .as_deref()
                .map(|v| (v, params.prior.as_ref().unwrap().weight)),
            &mut rhs,
        );
        let t1 = Instant::now();
        let cg = match (exact_solver.as_mut(), direct_solver.as_mut()) {
            (_, Some(d)) => {
                let has_prior = |i: usize| prior.as_ref().is_some_and(|v| v[i].is_finite());
                d.solve(&problem.graph, &stencil, &rhs, &mut z, &has_prior)?
            }
            (None, None) => {
                pcg::jacobi_inverse(&stencil.diag, &mut inv_diag);
                pcg::solve(
                    &pcg::StencilOp {
                        problem: &problem,
                        chunks: &chunks,
                        a: &stencil,
                    },
                    &inv_diag,
                    &rhs,
                    &mut z,
                    params.cg_tol,
                    params.cg_max_iter,
                    threads,
                    &mut work,
                )
            }
            (Some(s), None) => s.solve(&problem, &stencil, &rhs, &mut z, params.cg_max_iter),
        };
        let t2 = Instant::now();
        let energy = problem::reweight(&problem, &z, params.k, &mut w_u, &mut w_v);
        let t3 = Instant::now();
        timings.assemble += (t1 - t0).as_secs_f64();
        timings.solve += (t2 - t1).as_secs_f64();
        timings.weights += (t3 - t2).as_secs_f64();

        let relative_change = (energy - energy_prev).abs() / energy_prev;
        info.iterations = iteration;
        info.energies.push(energy);
        info.cg_iterations.push(cg.iterations);
        if !cg.converged {
            info.cg_capped += 1;
        }
        progress(&Progress {
            iteration,
            max_iter: params.max_iter,
            energy,
            relative_change,
            cg_iterations: cg.iterations,
        });
        history.push(energy);
        let w = params.stop_window;
        if iteration >= w {
            let then = history[iteration - w];
            if (then - energy).abs() / then < w as f64 * params.tol {
                info.converged = true;
                break;
            }
        }
        energy_prev = energy;
    }

    // Fix each component's free offset / scale (see crate docs).
    let group = |k: usize| {
        labels.as_slice()[problem.pixel[k] as usize].expect("domain pixel has a label") as usize
    };
    fix_gauge(&mut z[1..=n], components, group, |k| {
        prior.as_ref().is_some_and(|v| v[k + 1].is_finite())
    });
    let (w, h) = normals.size();
    let mut depth = Grid::filled(w, h, f64::NAN);
    let mut wv_grid = Grid::filled(w, h, f64::NAN);
    let mut wh_grid = Grid::filled(w, h, f64::NAN);
    for (k, &p) in problem.pixel.iter().enumerate() {
        let p = p as usize;
        let zi = z[k + 1];
        depth.as_mut_slice()[p] = match projection {
            Projection::Orthographic { pixel_size } => zi * pixel_size,
            Projection::Perspective(_) => zi.exp(),
        };
        wv_grid.as_mut_slice()[p] = w_u[k + 1];
        wh_grid.as_mut_slice()[p] = w_v[k + 1];
    }
    timings.total = t_start.elapsed().as_secs_f64();
    info.seconds = timings;
    Ok(BiniOutput {
        depth,
        weights_vertical: wv_grid,
        weights_horizontal: wh_grid,
        domain,
        info,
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
