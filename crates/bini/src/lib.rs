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
//! Key items: [`integrate`], [`BiniParams`] (paper defaults), [`BiniOutput`]
//! (depth, weights, [`BiniInfo`]), [`Solver`] (the reference inner solve or an
//! exact one).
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
mod exact;
mod params;
mod pcg;
mod problem;
mod stencil;

use std::time::Instant;

use relief_geom::{DepthMap, Grid, Mask, NormalMap, Projection};

pub use params::{
    BiniParams, DepthPrior, Solver, DEFAULT_K, DEFAULT_MAX_ITER, DEFAULT_TOL,
    REFERENCE_CG_MAX_ITER, REFERENCE_CG_TOL,
};

use problem::Problem;
use stencil::Stencil;

/// Normals shorter than this are treated as missing ("zero normals").
pub const MIN_NORMAL_LENGTH: f64 = 1e-3;

/// Why integration cannot proceed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BiniError {
    /// Normal map and mask (or prior) differ in size.
    #[error("size mismatch: normal map is {normals:?} (width, height) but {what} is {other:?}")]
    SizeMismatch {
        /// What was compared.
        what: &'static str,
        /// Size of the normal map.
        normals: (usize, usize),
        /// Size of the other input.
        other: (usize, usize),
    },
    /// The mask has no pixel inside.
    #[error("the mask is empty: no pixel to integrate")]
    EmptyMask,
    /// Every mask pixel has an unusable normal.
    #[error("no usable normal inside the mask ({non_finite} non-finite, {zero} zero-length, {grazing} grazing)")]
    NoValidNormals {
        /// Pixels with a NaN or infinite component.
        non_finite: usize,
        /// Pixels with a (near-)zero vector.
        zero: usize,
        /// Pixels excluded as grazing.
        grazing: usize,
    },
    /// Every valid pixel is isolated: no two 4-neighbours to relate.
    #[error("the mask has no two 4-connected pixels ({0} isolated pixels): nothing to integrate")]
    OnlyIsolatedPixels(usize),
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

/// Pixels removed from the domain, by cause.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Excluded {
    /// Mask pixels whose normal had a NaN or infinite component.
    pub non_finite: usize,
    /// Mask pixels whose normal was shorter than [`MIN_NORMAL_LENGTH`].
    pub zero: usize,
    /// Mask pixels excluded by [`BiniParams::min_facing_cos`].
    pub grazing: usize,
    /// Pixels left without any valid 4-neighbour.
    pub isolated: usize,
}

/// Seconds spent per phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Validation, domain and equation set-up.
    pub setup: f64,
    /// Refilling the system per IRLS step.
    pub assemble: f64,
    /// Inner linear solves.
    pub solve: f64,
    /// Weights and energy updates.
    pub weights: f64,
    /// Everything.
    pub total: f64,
}

/// What happened during integration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BiniInfo {
    /// IRLS iterations done (= linear solves).
    pub iterations: usize,
    /// Energy after each iteration (the reference's `energy_list`).
    pub energies: Vec<f64>,
    /// Energy at the start (z = 0, weights 0.5): `0.5 b'b`.
    pub initial_energy: f64,
    /// True when the relative energy change fell below the tolerance.
    pub converged: bool,
    /// Inner CG iterations of each solve.
    pub cg_iterations: Vec<usize>,
    /// Inner solves that hit their iteration cap.
    pub cg_capped: usize,
    /// Pixels integrated.
    pub pixels: usize,
    /// Connected components integrated.
    pub components: usize,
    /// Pixels removed from the domain.
    pub excluded: Excluded,
    /// Mask pixels with a facing cosine <= 0.05 (kept unless excluded).
    pub grazing_kept: usize,
    /// Seconds per phase.
    pub seconds: Timings,
    /// Solver used.
    pub solver: Solver,
}

impl BiniInfo {
    /// Final energy (the initial one when no iteration ran).
    pub fn energy(&self) -> f64 {
        self.energies.last().copied().unwrap_or(self.initial_energy)
    }
}

/// One IRLS step, as reported to a progress callback.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Iteration just finished (1-based).
    pub iteration: usize,
    /// Maximum iterations.
    pub max_iter: usize,
    /// Energy after it.
    pub energy: f64,
    /// Relative energy change.
    pub relative_change: f64,
    /// Inner CG iterations it took.
    pub cg_iterations: usize,
}

/// Result of [`integrate`].
#[derive(Clone, Debug)]
pub struct BiniOutput {
    /// Depth along the optical axis; NaN outside the integrated domain.
    pub depth: DepthMap,
    /// Bilateral weight of each pixel's "up" equation (its "down" one has one
    /// minus it); NaN outside.
    pub weights_vertical: Grid<f64>,
    /// Bilateral weight of each pixel's "right" equation (its "left" one has
    /// one minus it); NaN outside.
    pub weights_horizontal: Grid<f64>,
    /// The domain actually integrated (mask minus excluded pixels).
    pub domain: Mask,
    /// Iterations, energies, timings.
    pub info: BiniInfo,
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
    if mask.size() != normals.size() {
        return Err(BiniError::SizeMismatch {
            what: "mask",
            normals: normals.size(),
            other: mask.size(),
        });
    }
    if let Some(prior) = &params.prior {
        if prior.depth.size() != normals.size() {
            return Err(BiniError::SizeMismatch {
                what: "depth prior",
                normals: normals.size(),
                other: prior.depth.size(),
            });
        }
    }
    let (domain, excluded, grazing_kept) = domain(normals, mask, projection, params)?;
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
        Solver::Exact => Some(exact::ExactSolver::new(&problem, normals.width())),
        Solver::Reference => None,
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
        let cg = match exact_solver.as_mut() {
            None => {
                pcg::jacobi_inverse(&stencil.diag, &mut inv_diag);
                pcg::solve(
                    &problem,
                    &chunks,
                    &stencil,
                    &inv_diag,
                    &rhs,
                    &mut z,
                    params.cg_tol,
                    params.cg_max_iter,
                    threads,
                    &mut work,
                )
            }
            Some(s) => s.solve(&problem, &stencil, &rhs, &mut z, params.cg_max_iter),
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
        if relative_change < params.tol {
            info.converged = true;
            break;
        }
        energy_prev = energy;
    }

    // Fix each component's free offset / scale (see crate docs).
    let mut sums = vec![(0.0f64, 0usize, false); components];
    for (k, &p) in problem.pixel.iter().enumerate() {
        let c = labels.as_slice()[p as usize].expect("domain pixel has a label") as usize;
        sums[c].0 += z[k + 1];
        sums[c].1 += 1;
        if prior.as_ref().is_some_and(|v| v[k + 1].is_finite()) {
            sums[c].2 = true;
        }
    }
    let (w, h) = normals.size();
    let mut depth = Grid::filled(w, h, f64::NAN);
    let mut wv_grid = Grid::filled(w, h, f64::NAN);
    let mut wh_grid = Grid::filled(w, h, f64::NAN);
    for (k, &p) in problem.pixel.iter().enumerate() {
        let p = p as usize;
        let c = labels.as_slice()[p].unwrap() as usize;
        let (s, count, has_prior) = sums[c];
        let zi = if has_prior {
            z[k + 1]
        } else {
            z[k + 1] - s / count as f64
        };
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

/// Threads for an inner solve of `n` unknowns: `requested`, or (0) up to two,
/// one per 8k unknowns (smaller systems are faster on one thread).
fn solver_threads(requested: usize, n: usize) -> usize {
    if requested > 0 {
        return requested;
    }
    let available = std::thread::available_parallelism().map_or(1, |v| v.get());
    available.min(2).min(n / 8_192).max(1)
}

fn check_params(p: &BiniParams) -> Result<(), BiniError> {
    let bad = |m: String| Err(BiniError::InvalidParameter(m));
    if !(p.k.is_finite() && p.k >= 0.0) {
        return bad(format!("k must be finite and >= 0, got {}", p.k));
    }
    if !(p.tol.is_finite() && p.tol >= 0.0) {
        return bad(format!("tol must be finite and >= 0, got {}", p.tol));
    }
    if p.max_iter == 0 {
        return bad("max_iter must be at least 1".into());
    }
    if !(p.cg_tol > 0.0 && p.cg_tol < 1.0) {
        return bad(format!("cg_tol must be in (0, 1), got {}", p.cg_tol));
    }
    if let Some(pr) = &p.prior {
        if !(pr.weight.is_finite() && pr.weight > 0.0) {
            return bad(format!(
                "prior weight must be finite and > 0, got {}",
                pr.weight
            ));
        }
    }
    Ok(())
}

/// The integration domain: mask minus unusable normals and isolated pixels.
fn domain(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &BiniParams,
) -> Result<(Mask, Excluded, usize), BiniError> {
    if mask.count() == 0 {
        return Err(BiniError::EmptyMask);
    }
    let (w, h) = normals.size();
    let mut ex = Excluded::default();
    let mut grazing_kept = 0;
    let mut dom = mask.clone();
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            if !dom.as_slice()[i] {
                continue;
            }
            let n = normals.as_slice()[i];
            let keep = if !n.iter().all(|v| v.is_finite()) {
                ex.non_finite += 1;
                false
            } else if relief_geom::norm3(n) < MIN_NORMAL_LENGTH {
                ex.zero += 1;
                false
            } else {
                let facing = relief_geom::dot3(
                    relief_geom::normalize3(n),
                    projection.toward_camera(col as f64, row as f64),
                );
                match params.min_facing_cos {
                    Some(m) if facing < m => {
                        ex.grazing += 1;
                        false
                    }
                    _ => {
                        if facing <= 0.05 {
                            grazing_kept += 1;
                        }
                        true
                    }
                }
            };
            dom.as_mut_slice()[i] = keep;
        }
    }
    if dom.count() == 0 {
        return Err(BiniError::NoValidNormals {
            non_finite: ex.non_finite,
            zero: ex.zero,
            grazing: ex.grazing,
        });
    }
    // Drop pixels without any 4-neighbour in the domain.
    let snapshot = dom.clone();
    for row in 0..h {
        for col in 0..w {
            if !snapshot.at(col, row) {
                continue;
            }
            let has = (col > 0 && snapshot.at(col - 1, row))
                || (col + 1 < w && snapshot.at(col + 1, row))
                || (row > 0 && snapshot.at(col, row - 1))
                || (row + 1 < h && snapshot.at(col, row + 1));
            if !has {
                dom.set(col, row, false);
                ex.isolated += 1;
            }
        }
    }
    if dom.count() == 0 {
        return Err(BiniError::OnlyIsolatedPixels(ex.isolated));
    }
    Ok((dom, ex, grazing_kept))
}
