//! The steps of [`crate::integrate_with_progress`]: the prior per unknown,
//! the inner solver of each IRLS step, the IRLS loop with its stop window,
//! and the output maps.

use std::time::Instant;

use relief_geom::{Grid, NormalMap, Projection};

use crate::problem::{self, Problem};
use crate::stencil::{self, Chunk, Stencil};
use crate::{direct, exact, pcg};
use crate::{BiniError, BiniInfo, BiniParams, DepthPrior, Progress, Solver, Timings};

/// The prior per unknown (guarded indices `1..=n`) in the integrated
/// variable (log depth in perspective), NaN where it has no value; `None`
/// without a prior or without a single finite value.
pub(crate) fn prior_per_unknown(
    prior: Option<&DepthPrior>,
    problem: &Problem,
    projection: &Projection,
) -> Option<Vec<f64>> {
    let v = prior.map(|pr| {
        let mut v = vec![f64::NAN; problem.n + 2];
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
    v.filter(|v| v.iter().any(|x| x.is_finite()))
}

/// The solver of each IRLS step's system ([`Solver`]).
pub(crate) enum InnerSolver {
    /// The reference Jacobi PCG over fixed chunks.
    Reference {
        inv_diag: Vec<f64>,
        chunks: Vec<Chunk>,
        work: pcg::CgWork,
        threads: usize,
    },
    Exact(exact::ExactSolver),
    Direct(direct::DirectSolver),
}

impl InnerSolver {
    pub fn new(
        solver: Solver,
        problem: &Problem,
        width: usize,
        threads: usize,
    ) -> Result<Self, BiniError> {
        Ok(match solver {
            Solver::Reference => InnerSolver::Reference {
                inv_diag: vec![0.0; problem.n + 2],
                chunks: stencil::make_chunks(&problem.segments),
                work: pcg::CgWork::new(problem.n),
                threads,
            },
            Solver::Exact => {
                InnerSolver::Exact(exact::ExactSolver::new(problem, width, threads > 1))
            }
            Solver::Direct => {
                InnerSolver::Direct(direct::DirectSolver::new(&problem.graph, threads)?)
            }
        })
    }

    /// Solves `stencil z = rhs` from the given `z`.
    fn solve(
        &mut self,
        problem: &Problem,
        a: &Stencil,
        rhs: &[f64],
        z: &mut [f64],
        prior: Option<&[f64]>,
        params: &BiniParams,
    ) -> Result<pcg::CgInfo, BiniError> {
        Ok(match self {
            InnerSolver::Direct(d) => {
                let has_prior = |i: usize| prior.is_some_and(|v| v[i].is_finite());
                d.solve(&problem.graph, a, rhs, z, &has_prior)?
            }
            InnerSolver::Reference {
                inv_diag,
                chunks,
                work,
                threads,
            } => {
                pcg::jacobi_inverse(&a.diag, inv_diag);
                pcg::solve(
                    &pcg::StencilOp { problem, chunks, a },
                    inv_diag,
                    rhs,
                    z,
                    params.cg_tol,
                    params.cg_max_iter,
                    *threads,
                    work,
                )
            }
            InnerSolver::Exact(s) => s.solve(problem, a, rhs, z, params.cg_max_iter),
        })
    }
}

/// The IRLS iterate: the integrated variable `z` and the weights of the
/// "up" and "right" equations (guarded indices `1..=n`).
pub(crate) struct Iterate {
    pub z: Vec<f64>,
    pub w_u: Vec<f64>,
    pub w_v: Vec<f64>,
}

impl Iterate {
    /// `z = 0`, every weight 0.5.
    pub fn new(n: usize) -> Self {
        Iterate {
            z: vec![0.0; n + 2],
            w_u: vec![0.5; n + 2],
            w_v: vec![0.5; n + 2],
        }
    }
}

/// Shifts `z` by the mean prior residual over the unknowns with a prior
/// value, as the reference does before each step.
fn shift_to_prior(z: &mut [f64], pv: &[f64], n: usize) {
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

/// The IRLS loop: per step the prior shift, the stencil, the inner solve
/// and the reweighting, until the energy changes by less than
/// `stop_window * tol` relative over `stop_window` steps or `max_iter`.
/// Fills `info`'s per-step records and `timings`' sums.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run(
    problem: &Problem,
    prior: Option<&[f64]>,
    params: &BiniParams,
    solver: &mut InnerSolver,
    it: &mut Iterate,
    info: &mut BiniInfo,
    timings: &mut Timings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), BiniError> {
    let n = problem.n;
    let mut rhs = vec![0.0; n + 2];
    let mut stencil = Stencil::zeros(n);
    let prior_term = prior.map(|v| (v, params.prior.as_ref().map_or(0.0, |p| p.weight)));
    let mut energy_prev = info.initial_energy;
    // Energies before each step's solve, for the stop window.
    let mut history = vec![info.initial_energy];
    for iteration in 1..=params.max_iter {
        let t0 = Instant::now();
        if let Some(pv) = prior {
            shift_to_prior(&mut it.z, pv, n);
        }
        stencil.assemble(problem, &it.w_u, &it.w_v, prior_term, &mut rhs);
        let t1 = Instant::now();
        let cg = solver.solve(problem, &stencil, &rhs, &mut it.z, prior, params)?;
        let t2 = Instant::now();
        let energy = problem::reweight(problem, &it.z, params.k, &mut it.w_u, &mut it.w_v);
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
    Ok(())
}

/// The depth map (`z` times the pixel size, or `exp(z)` in perspective) and
/// the weight maps on the grid of `normals`, NaN outside the domain.
pub(crate) fn maps(
    normals: &NormalMap,
    problem: &Problem,
    projection: &Projection,
    it: &Iterate,
) -> (Grid<f64>, Grid<f64>, Grid<f64>) {
    let (w, h) = normals.size();
    let mut depth = Grid::filled(w, h, f64::NAN);
    let mut wv_grid = Grid::filled(w, h, f64::NAN);
    let mut wh_grid = Grid::filled(w, h, f64::NAN);
    for (k, &p) in problem.pixel.iter().enumerate() {
        let p = p as usize;
        let zi = it.z[k + 1];
        depth.as_mut_slice()[p] = match projection {
            Projection::Orthographic { pixel_size } => zi * pixel_size,
            Projection::Perspective(_) => zi.exp(),
        };
        wv_grid.as_mut_slice()[p] = it.w_u[k + 1];
        wh_grid.as_mut_slice()[p] = it.w_v[k + 1];
    }
    (depth, wv_grid, wh_grid)
}
