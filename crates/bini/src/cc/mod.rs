//! Normal integration with continuous components (Milano et al., "Towards
//! Fast and Scalable Normal Integration using Continuous Components", WACV
//! 2026), implemented from the paper's description.
//!
//! 1. **Edges.** Every pair of 8-neighbours in the domain carries the log
//!    depth ratio that the two tangent planes predict (see [`edges`] for the
//!    derivation; exact on planes). Ratios outside `[1/1.1, 1.1]` are suspect.
//! 2. **Continuous components.** Edges whose normals differ by at most
//!    [`CcParams::continuity_angle_rad`] are surely continuous; their
//!    connected components are the initial components.
//! 3. **Fill.** Inside each component, log depth up to a constant by least
//!    squares over its continuous edges (a spanning-tree start, then CG
//!    preconditioned by pairwise-aggregation multigrid; the components are
//!    independent, so two groups of them are solved side by side).
//! 4. **Scales.** One log scale per component, fitted to the edges between
//!    components by IRLS: uniform weights in the first iteration and the first
//!    after each merge, then BiNI-style bilateral weights times a soft outlier
//!    factor `sigmoid(3.89 (-log10 |r| - 4))` (0.02 at |r| = 1e-3, 0.98 at
//!    1e-5). Suspect edges enter with a fixed small weight. Small systems
//!    are solved by Jacobi CG on two threads; from 1,024 components CG with
//!    multigrid over standard aggregation of the strong couplings, except
//!    the cold uniform-weight solve after a merge of 10,000 or more
//!    components, which uses the pairwise multigrid.
//! 5. **Merging.** Every [`CcParams::merge_every`] iterations, or once the
//!    relative energy change is below [`CcParams::merge_tol`], each component
//!    picks its crossing edge with the smallest |residual| and components
//!    merge along the picks (Boruvka: the count at least halves). It ends when
//!    no edge crosses between components.
//! 6. **Piece consensus** (relief's addition, issue 18; the `pieces` module).
//!    The finished log depth splits into pieces whose inside edges fit
//!    within [`CcParams::piece_fit`]; where two big pieces' crossing edges
//!    agree on another relative offset far more than on the current one
//!    (touching parts that also meet at occlusion jumps, whose merge froze
//!    an offset that hung on rounding), the pieces move to it; pieces that
//!    hold depth-prior pixels never move (the others hang on them by their
//!    strongest links).
//!    `piece_fit = 0` turns it off. With a depth prior, each group of
//!    linked pieces that holds prior pixels then moves as a whole to their
//!    median depth, and the groups without any follow the largest that has
//!    some (`anchors::move_to_prior`): one prior pixel places a whole piece.
//! 7. **Refinement** (relief's addition, not in the paper). A few
//!    multigrid-CG steps of one weighted least-squares solve over every pixel
//!    and edge, the non-continuous edges weighted by the squared outlier
//!    factor of their final residuals (the `refine` module has the reasoning
//!    and the measured effect: DiLiGenT bear 0.039 → 0.018 mm MADE, cat 0.063 →
//!    0.039). [`CcParams::refine_iterations`] `= 0` gives the paper's method.
//!
//! 8. **Pieces** (relief's addition, issue 18; the `anchors` module). The
//!    result's pieces (`BiniOutput::pieces`): regions linked by at least 32
//!    crossing edges that fit and that two degrees of normal error cannot
//!    move out of the fit, unless 32 such edges say that each side is in
//!    front of the other; the largest is the reference, and every piece not
//!    linked to it (or, with a depth prior, holding no prior pixel) has a
//!    depth the normals do not fix. One-sided: a piece called unknown is.
//!
//! Only ray directions enter, so the method needs a camera: orthographic input
//! is refused with [`BiniError::NeedsCamera`].

mod anchors;
mod crossing;
pub(crate) mod edges;
mod graph;
mod multigrid;
mod pieces;
mod refine;
mod scales;

use std::time::Instant;

use rayon::prelude::*;

use relief_geom::{dot3, normalize3, Grid, Intrinsics, Mask, NormalMap, Projection, UnionFind};

use crate::{
    BiniError, BiniInfo, BiniOutput, BiniParams, DepthPrior, Piece, Pieces, Progress, Solver,
    Timings,
};
use edges::{Edges, NO_EDGE};
use graph::gauge_ridge;
use multigrid::mg_cg_csr;
use scales::ScaleIrls;

/// Parameters of continuous-components integration; `Default` gives the
/// paper's DiLiGenT settings.
#[derive(Clone, Debug)]
pub struct CcParams {
    /// Normals of two neighbours closer than this (radians) make a surely
    /// continuous edge (3.5 degrees; the paper uses 2 for scenes).
    pub continuity_angle_rad: f64,
    /// Predicted depth ratios outside `[1 / max_ratio, max_ratio]` are
    /// suspect (1.1).
    pub max_ratio: f64,
    /// Merge components at least every this many IRLS iterations (5).
    pub merge_every: usize,
    /// Merge as soon as the relative energy change falls below this (1e-3).
    pub merge_tol: f64,
    /// Relative residual tolerance of the inner (Jacobi) CG of the scale
    /// solves (1e-6: the paper's 1e-3 relative to the right-hand side left the
    /// low-frequency scale modes unsolved here, 4.1 mm MADE on buddha after
    /// the first block against 0.17 mm).
    pub cg_tol: f64,
    /// Relative residual tolerance of the fill solve (1e-4); the refinement
    /// stops there too.
    pub fill_tol: f64,
    /// Multigrid-CG steps of the final pixel-level refinement (5; 0: none,
    /// the paper's method), documented with measurements in `cc/refine.rs`.
    pub refine_iterations: usize,
    /// Sharpness k of the bilateral weights (BiNI's 2).
    pub k: f64,
    /// Cap on IRLS iterations (300; DiLiGenT needs 20-35).
    pub max_iter: usize,
    /// Pixels whose normal faces the camera less than this cosine are
    /// excluded (`None`: keep all, as BiNI).
    pub min_facing_cos: Option<f64>,
    /// Optional depth prior; its weight multiplies each prior pixel's squared
    /// log-depth residual, against edge weights of about 1.
    pub prior: Option<DepthPrior>,
    /// Width (log depth) of the pair consensus (relief's addition, issue 18;
    /// 0: off, the paper's method; 1e-3): every scale solve, the uniform one
    /// after a merge included, weighs each crossing edge of a contested
    /// component pair by how well its target agrees with the densest
    /// cluster of the pair's targets, and the Boruvka picks avoid edges
    /// that disagree (`crossing::consensus`).
    pub consensus_width: f64,
    /// Pairs with fewer crossing edges than this keep every edge at full
    /// weight (32).
    pub consensus_min_edges: usize,
    /// Only pairs with at least this fraction of their edges more than
    /// `3 consensus_width` from the consensus are reweighted (0.2).
    pub consensus_contested: f64,
    /// Fit tolerance (log depth) of the piece consensus (relief's addition,
    /// issue 18; 0: off; 1e-4), once the scale IRLS is done: the log depth
    /// splits into pieces whose inside edges fit within it, and where two
    /// big pieces' edges agree on another offset far more than on the
    /// current one, the pieces move to it, unless both hold depth-prior
    /// pixels (`pieces::piece_consensus`).
    pub piece_fit: f64,
}

/// One scale-IRLS iteration as [`integrate_cc_traced`] reports it (for
/// diagnostics; not part of the stable interface).
#[doc(hidden)]
pub struct CcTrace<'a> {
    pub iteration: usize,
    /// Uniform (first after a merge) weights.
    pub uniform: bool,
    /// A merge follows this iteration.
    pub merging: bool,
    pub n_comp: usize,
    /// Grid index of every unknown, and its component.
    pub pixels: &'a [u32],
    pub comp: &'a [u32],
    /// Per crossing edge: grid indices of its ends, residual after this
    /// iteration's solve, the weight that solve used, its pair agreement.
    pub ends: Vec<(u32, u32)>,
    pub residual: Vec<f64>,
    pub weight: &'a [f64],
    pub agree: &'a [f64],
    /// When merging: each component's picked crossing edge (an index into
    /// the per-edge vectors, `u32::MAX` for none).
    pub picks: Vec<u32>,
}

/// Work items per parallel task (and the fixed chunk of the energy sums).
const PAR_MIN: usize = 4096;

/// From this many components the cold, uniform-weight scale solve right
/// after a merge uses multigrid-preconditioned CG instead of Jacobi
/// (measured: plant with stand-in focal lengths 900, 1188 and 1600 took
/// 6.8 / 6.5 / 6.3 s against 7.3 / 7.9 / 7.7 s; DiLiGenT, whose largest count
/// is buddha's 13,884, unchanged in time).
const MG_COLD_COMPONENTS: usize = 10_000;

/// From this many components the scale solves (the cold one right after a
/// merge below [`MG_COLD_COMPONENTS`], and the reweighted, warm ones) use CG
/// preconditioned by multigrid over standard aggregation of the strong
/// couplings ([`STRONG`]). The reweighted weights span many orders
/// of magnitude (the outlier factor, suspect edges), which Jacobi handles
/// badly and aggregation across weak couplings too. Measured (Python
/// prototype with pyamg, then this code): plant's 37k-component solves take
/// 16-34 iterations against Jacobi's 900-1,600, and buddha's 14k-component
/// ones 6-10 against 190-250. For the cold solves between 1,024 and 10,000
/// components (buddha's 3,110 after its first merge) it replaced Jacobi:
/// DiLiGenT's eight 0.824 -> 0.772 s same run, plant 2.78-2.86 -> 2.60-2.77 s.
const MG_STRONG_COMPONENTS: usize = 1024;

/// Strength threshold of the strong-coupling aggregation: `w_ij >= theta
/// sqrt(d_i d_j)`. 0.05 was fastest on DiLiGenT and plant among 0.01, 0.05,
/// 0.08 and 0.15.
const STRONG: f64 = 0.05;

/// Weight of a suspect edge (ratio out of range) relative to a normal one.
const SUSPECT_WEIGHT: f64 = 1e-3;
/// Cap on the inner CG iterations of any solve.
const CG_MAX_ITER: usize = 20_000;

impl Default for CcParams {
    fn default() -> Self {
        Self {
            continuity_angle_rad: 3.5f64.to_radians(),
            max_ratio: 1.1,
            merge_every: 5,
            merge_tol: 1e-3,
            cg_tol: 1e-6,
            fill_tol: 1e-4,
            refine_iterations: 5,
            k: crate::DEFAULT_K,
            max_iter: 300,
            min_facing_cos: None,
            prior: None,
            consensus_width: 1e-3,
            consensus_min_edges: 32,
            consensus_contested: 0.2,
            piece_fit: 1e-4,
        }
    }
}

/// Soft outlier factor of a log-depth residual.
fn outlier_factor(r: f64) -> f64 {
    let x = -(r.abs().max(1e-300)).log10() - 4.0;
    1.0 / (1.0 + (-3.89 * x).exp())
}

fn sigmoid(x: f64, k: f64) -> f64 {
    1.0 / (1.0 + (-k * x).exp())
}

/// Integrates `normals` (camera frame, facing the camera) over `mask` with
/// continuous components; `progress` is called after every IRLS step, on
/// the calling thread.
pub fn integrate_cc(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &CcParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<BiniOutput, BiniError> {
    // The work runs on a thread of rayon's pool: its many short parallel
    // steps (two-half smoothing sweeps, chunked sums) then fork cheaply
    // instead of each waking the pool from outside, which cost more than
    // the sweeps gained (pot1's refinement: 24 ms on the calling thread,
    // 17 ms on the pool). The steps' reports come back over a channel.
    // Called from a pool thread already (a caller's `par_iter` over images),
    // it runs right there: a blocked pool thread waiting for work it queued
    // could starve the pool.
    if rayon::current_thread_index().is_some() {
        return integrate_on_pool(normals, mask, projection, params, progress, None);
    }
    let (tx, rx) = std::sync::mpsc::channel::<Progress>();
    std::thread::scope(|threads| {
        let worker = threads.spawn(move || {
            rayon::scope(|_| {
                integrate_on_pool(
                    normals,
                    mask,
                    projection,
                    params,
                    &mut |p: &Progress| {
                        // The receiver lives until this thread ends.
                        let _ = tx.send(*p);
                    },
                    None,
                )
            })
        });
        for p in rx {
            progress(&p);
        }
        worker
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

/// [`integrate_cc`] on the calling thread, reporting every scale-IRLS
/// iteration to `trace` (diagnostics).
#[doc(hidden)]
pub fn integrate_cc_traced(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &CcParams,
    trace: &mut dyn FnMut(&CcTrace),
) -> Result<BiniOutput, BiniError> {
    integrate_on_pool(normals, mask, projection, params, &mut |_| {}, Some(trace))
}

/// [`integrate_cc`]'s work, on the pool: the pixel problem, the initial
/// components and their fill, the scale IRLS with merging ([`scales`]), the
/// refinement, the gauge and the output maps.
fn integrate_on_pool(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &CcParams,
    progress: &mut dyn FnMut(&Progress),
    mut trace: Option<&mut dyn FnMut(&CcTrace)>,
) -> Result<BiniOutput, BiniError> {
    let t_start = Instant::now();
    let Projection::Perspective(k) = projection else {
        return Err(BiniError::NeedsCamera("cc"));
    };
    check(params)?;
    crate::check_mask_size(normals, mask)?;
    crate::check_prior(normals, params.prior.as_ref())?;
    let px = Pixels::new(normals, mask, projection, k, params)?;
    let n = px.pixels.len();
    let (comp, n_comp) = initial_components(&px.edges, n);
    let t_fill = Instant::now();
    let (f, fill_iters) = fill(&px.edges, &comp, params.fill_tol);
    let mut timings = Timings {
        setup: t_fill.duration_since(t_start).as_secs_f64(),
        solve: t_fill.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    let mut info = BiniInfo {
        initial_energy: f64::NAN,
        pixels: n,
        components: px.domain.components().1,
        excluded: px.excluded,
        grazing_kept: px.grazing_kept,
        solver: Solver::Reference,
        continuous_components: n_comp,
        suspect_edges: px.suspect_edges,
        ..BiniInfo::default()
    };
    info.cg_iterations.push(fill_iters);

    let comp0 = comp.clone();
    let mut irls = ScaleIrls::new(&px, f, comp, n_comp, params);
    while !irls.cross.is_empty() && irls.iteration < params.max_iter {
        irls.step(&px, params, &mut info, &mut timings, progress, &mut trace);
    }
    // Converged: every component merged into one per connected part.
    info.converged = irls.cross.is_empty() && info.cg_capped == 0;
    let mut u = irls.log_depth();

    let units = pieces::unit_normals(&px.pixels, normals);
    let gentle = pieces::gentle_edges(&px.edges, &units);
    let informative = anchors::informative_edges(&px.edges, &units, 0.5 * (k.fx + k.fy));
    let ray = |i: u32| {
        let g = px.pixels[i as usize] as usize;
        let (col, row) = ((g % px.w) as f64, (g / px.w) as f64);
        [(col - k.cx) / k.fx, (row - k.cy) / k.fy, 1.0]
    };
    let crease = |e: usize| anchors::crease_range(&px.edges, e, &units, &ray);
    let region_fit = if params.piece_fit > 0.0 {
        params.piece_fit
    } else {
        anchors::FIT
    };
    let resid = pieces::residuals(&px.edges, &u);
    let regions = pieces::regions(&px.edges, &comp0, n_comp, &resid, region_fit, &gentle);
    let has_prior = |i: usize| px.prior.as_ref().is_some_and(|(pv, _)| pv[i].is_finite());
    if params.piece_fit > 0.0 {
        info.piece_moves = pieces::piece_consensus(
            &px.edges,
            &comp0,
            &regions,
            &resid,
            &mut u,
            &has_prior,
            &informative,
        );
    }
    if let Some((prior_log, _)) = px.prior.as_ref() {
        info.prior_piece_moves = anchors::move_to_prior(
            &px.edges,
            &comp0,
            n_comp,
            &gentle,
            &mut u,
            &informative,
            &crease,
            prior_log,
            &px.pixels,
            px.w,
        );
    }
    let t_refine = Instant::now();
    info.refine_cg_iterations = refine::refine(
        &px.edges,
        &mut u,
        px.prior.as_ref(),
        params.refine_iterations,
        params.fill_tol,
    );
    timings.solve += t_refine.elapsed().as_secs_f64();
    let gauged = gauge(&px, &irls, &u);
    let (depth, weights_vertical, weights_horizontal) = px.maps(&u, &gauged, params.k);
    let pieces = px.pieces(&comp0, n_comp, &gentle, &u, &informative, &crease);
    timings.total = t_start.elapsed().as_secs_f64();
    info.seconds = timings;
    Ok(BiniOutput {
        depth,
        weights_vertical,
        weights_horizontal,
        domain: px.domain,
        info,
        pieces: Some(pieces),
    })
}

/// The pixel side of a cc problem: the domain and its pixels, the edges
/// between them, each pixel's squared difference scale and the prior's log
/// depth.
struct Pixels {
    domain: Mask,
    excluded: crate::Excluded,
    grazing_kept: usize,
    /// Grid size.
    w: usize,
    h: usize,
    /// Grid index of each unknown.
    pixels: Vec<u32>,
    edges: Edges,
    suspect_edges: usize,
    /// Per unknown: `(f * facing cosine)^2`.
    scale2: Vec<f64>,
    /// Per unknown the prior's log depth (NaN: none), and its weight.
    prior: Option<(Vec<f64>, f64)>,
}

impl Pixels {
    fn new(
        normals: &NormalMap,
        mask: &Mask,
        projection: &Projection,
        k: &Intrinsics,
        params: &CcParams,
    ) -> Result<Self, BiniError> {
        let domain_params = BiniParams {
            min_facing_cos: params.min_facing_cos,
            ..BiniParams::default()
        };
        let (domain, excluded, grazing_kept) =
            crate::domain::domain(normals, mask, projection, &domain_params)?;
        let (w, h) = normals.size();
        let mut index = vec![u32::MAX; w * h];
        let mut pixels = Vec::with_capacity(domain.count());
        for (g, &inside) in domain.as_slice().iter().enumerate() {
            if inside {
                index[g] = pixels.len() as u32;
                pixels.push(g as u32);
            }
        }
        let unit: Vec<[f64; 3]> = pixels
            .par_iter()
            .with_min_len(PAR_MIN)
            .map(|&g| normalize3(normals.as_slice()[g as usize]))
            .collect();
        let (edges, counts) = Edges::new(
            w,
            h,
            &pixels,
            &index,
            &unit,
            k,
            params.continuity_angle_rad.cos(),
            params.max_ratio,
        );
        // Difference scale per pixel: BiNI's perspective equations are log-depth
        // differences times about f * (facing cosine).
        let focal = 0.5 * (k.fx + k.fy);
        let scale2: Vec<f64> = pixels
            .par_iter()
            .with_min_len(PAR_MIN)
            .zip(&unit)
            .map(|(&g, &nv)| {
                let s = focal * facing(k, w, g as usize, nv).max(0.0);
                s * s
            })
            .collect();
        let prior = prior_log(params.prior.as_ref(), &pixels);
        Ok(Pixels {
            domain,
            excluded,
            grazing_kept,
            w,
            h,
            pixels,
            edges,
            suspect_edges: counts.suspect,
            scale2,
            prior,
        })
    }

    /// The depth map `exp(gauged)` and BiNI's weights of each pixel's "up"
    /// and "right" equations from the final residuals `u` of its four
    /// 4-neighbour edges, on the grid (NaN outside the domain).
    /// Which pieces' depths are fixed ([`anchors`]), as the public map.
    fn pieces(
        &self,
        comp0: &[u32],
        n0: usize,
        gentle: &[bool],
        u: &[f64],
        informative: &[bool],
        crease: &anchors::CreaseRange,
    ) -> Pieces {
        let has_prior = |i: usize| self.prior.as_ref().is_some_and(|(pv, _)| pv[i].is_finite());
        let (label, groups) = anchors::groups(
            &self.edges,
            comp0,
            n0,
            gentle,
            u,
            informative,
            crease,
            &has_prior,
            &self.pixels,
            self.w,
        );
        let mut grid = Grid::filled(self.w, self.h, 0u32);
        for (&g, &l) in self.pixels.iter().zip(&label) {
            grid.as_mut_slice()[g as usize] = l + 1;
        }
        let pieces = groups
            .iter()
            .map(|g| {
                let p = self.pixels[g.sample as usize] as usize;
                Piece {
                    pixels: g.pixels,
                    prior_pixels: g.prior_pixels,
                    known: g.known,
                    sample: (p % self.w, p / self.w),
                }
            })
            .collect();
        Pieces {
            label: grid,
            pieces,
        }
    }

    fn maps(&self, u: &[f64], gauged: &[f64], k: f64) -> (Grid<f64>, Grid<f64>, Grid<f64>) {
        let edges = &self.edges;
        let mut depth = Grid::filled(self.w, self.h, f64::NAN);
        let mut wv = Grid::filled(self.w, self.h, f64::NAN);
        let mut wh = Grid::filled(self.w, self.h, f64::NAN);
        let diff = |d: usize, i: usize| {
            let e = edges.dirs[8 * i + d];
            if e == NO_EDGE {
                0.0
            } else {
                residual(edges, u, e as usize)
            }
        };
        let values: Vec<[f64; 3]> = (0..self.pixels.len())
            .into_par_iter()
            .with_min_len(PAR_MIN)
            .map(|i| {
                let (right, down, left, up) = (diff(0, i), diff(2, i), diff(4, i), diff(6, i));
                [
                    gauged[i].exp(),
                    sigmoid(self.scale2[i] * (down * down - up * up), k),
                    sigmoid(self.scale2[i] * (left * left - right * right), k),
                ]
            })
            .collect();
        for (&g, v) in self.pixels.iter().zip(&values) {
            let g = g as usize;
            depth.as_mut_slice()[g] = v[0];
            wv.as_mut_slice()[g] = v[1];
            wh.as_mut_slice()[g] = v[2];
        }
        (depth, wv, wh)
    }
}

/// The components of the surely continuous edges: (label per unknown,
/// count).
pub(super) fn initial_components(edges: &Edges, n: usize) -> (Vec<u32>, usize) {
    let mut uf = UnionFind::new(n);
    for e in 0..edges.len() {
        if edges.continuous[e] {
            uf.union(edges.a[e], edges.b[e]);
        }
    }
    uf.labels()
}

/// `u` with a free offset fixed per connected part of the edge graph (see
/// the crate docs). When no edge crosses between components any more, the
/// components are those parts (each grew along edges from a connected
/// start); otherwise the parts are found afresh.
fn gauge(px: &Pixels, irls: &ScaleIrls, u: &[f64]) -> Vec<f64> {
    let found;
    let (part, n_part): (&[u32], usize) = if irls.cross.is_empty() {
        (&irls.comp, irls.n_comp)
    } else {
        let mut guf = UnionFind::new(px.pixels.len());
        for e in 0..px.edges.len() {
            guf.union(px.edges.a[e], px.edges.b[e]);
        }
        found = guf.labels();
        (&found.0, found.1)
    };
    let mut gauged = u.to_vec();
    crate::fix_gauge(
        &mut gauged,
        n_part,
        |i| part[i] as usize,
        |i| px.prior.as_ref().is_some_and(|(pv, _)| pv[i].is_finite()),
    );
    gauged
}

/// `v_i += s[comp_i]` for every pixel (the scale IRLS only needs the
/// pixels' log depth `f + s[comp]` at a merge and at the end).
fn add_scales(v: &mut [f64], comp: &[u32], s: &[f64]) {
    v.par_iter_mut()
        .with_min_len(PAR_MIN)
        .zip(comp.par_iter())
        .for_each(|(vi, &c)| *vi += s[c as usize]);
}

fn check(p: &CcParams) -> Result<(), BiniError> {
    let bad = |m: String| Err(BiniError::InvalidParameter(m));
    if !(p.continuity_angle_rad.is_finite() && p.continuity_angle_rad >= 0.0) {
        return bad(format!(
            "continuity angle must be finite and >= 0, got {}",
            p.continuity_angle_rad
        ));
    }
    if !(p.max_ratio.is_finite() && p.max_ratio > 1.0) {
        return bad(format!("max_ratio must be > 1, got {}", p.max_ratio));
    }
    if !(p.consensus_width.is_finite() && p.consensus_width >= 0.0) {
        return bad(format!(
            "consensus_width must be finite and >= 0, got {}",
            p.consensus_width
        ));
    }
    if !(p.piece_fit.is_finite() && p.piece_fit >= 0.0) {
        return bad(format!(
            "piece_fit must be finite and >= 0, got {}",
            p.piece_fit
        ));
    }
    if !(0.0..=1.0).contains(&p.consensus_contested) {
        return bad(format!(
            "consensus_contested must be in [0, 1], got {}",
            p.consensus_contested
        ));
    }
    if p.merge_every == 0 || p.max_iter == 0 {
        return bad("merge_every and max_iter must be at least 1".into());
    }
    for (name, v) in [("cg_tol", p.cg_tol), ("fill_tol", p.fill_tol)] {
        if !(v > 0.0 && v < 1.0) {
            return bad(format!("{name} must be in (0, 1), got {v}"));
        }
    }
    crate::check_k(p.k)
}

/// Cosine between the normal and the direction toward the camera.
fn facing(k: &Intrinsics, width: usize, g: usize, n: [f64; 3]) -> f64 {
    let (col, row) = ((g % width) as f64, (g / width) as f64);
    let r = normalize3([(col - k.cx) / k.fx, (row - k.cy) / k.fy, 1.0]);
    -dot3(n, r)
}

/// Prior log-depths per unknown (NaN where none) and the weight, if any.
fn prior_log(prior: Option<&DepthPrior>, pixels: &[u32]) -> Option<(Vec<f64>, f64)> {
    let pr = prior?;
    let v: Vec<f64> = pixels
        .iter()
        .map(|&g| {
            let d = pr.depth.as_slice()[g as usize];
            if d > 0.0 && d.is_finite() {
                d.ln()
            } else {
                f64::NAN
            }
        })
        .collect();
    v.iter().any(|x| x.is_finite()).then_some((v, pr.weight))
}

#[inline]
fn residual(edges: &Edges, u: &[f64], e: usize) -> f64 {
    u[edges.a[e] as usize] - u[edges.b[e] as usize] - edges.log_ratio[e]
}

/// Log depth per pixel, up to one constant per component, from the
/// continuous edges: a breadth-first spanning-tree start refined by CG on
/// the components' Laplacian. Returns the values and the CG iterations.
fn fill(edges: &Edges, comp: &[u32], tol: f64) -> (Vec<f64>, usize) {
    let n = comp.len();
    // The system is block-diagonal over the components: two groups of whole
    // components with about equal pixel counts (largest first, each to the
    // lighter group) are built and solved side by side. The groups depend on
    // the components alone, so the result does not depend on the thread count.
    let n_comp = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut size = vec![0usize; n_comp];
    for &c in comp {
        size[c as usize] += 1;
    }
    let mut order: Vec<usize> = (0..n_comp).collect();
    order.sort_unstable_by_key(|&c| (std::cmp::Reverse(size[c]), c));
    let mut group = vec![0u8; n_comp];
    let mut load = [0usize; 2];
    for c in order {
        let g = usize::from(load[1] < load[0]);
        group[c] = g as u8;
        load[g] += size[c];
    }
    // Each unknown's index within its group.
    let mut local = vec![0u32; n];
    let mut members: [Vec<u32>; 2] = [Vec::new(), Vec::new()];
    for i in 0..n {
        let m = &mut members[group[comp[i] as usize] as usize];
        local[i] = m.len() as u32;
        m.push(i as u32);
    }
    let solve = |g: usize| {
        // The spanning-tree start, component by component (each from its
        // first unknown), in the group's local numbering.
        let m = &members[g];
        let mut x = vec![0.0; m.len()];
        let mut seen = vec![false; m.len()];
        let mut queue = std::collections::VecDeque::new();
        for &root in m {
            if seen[local[root as usize] as usize] {
                continue;
            }
            seen[local[root as usize] as usize] = true;
            queue.push_back(root as usize);
            while let Some(p) = queue.pop_front() {
                let xp = x[local[p] as usize];
                for d in 0..8 {
                    let e = edges.dirs[8 * p + d];
                    if e == NO_EDGE || !edges.continuous[e as usize] {
                        continue;
                    }
                    let e = e as usize;
                    // u_a - u_b = log_ratio.
                    let (q, value) = if d < 4 {
                        (edges.b[e] as usize, xp - edges.log_ratio[e])
                    } else {
                        (edges.a[e] as usize, xp + edges.log_ratio[e])
                    };
                    let lq = local[q] as usize;
                    if !seen[lq] {
                        seen[lq] = true;
                        x[lq] = value;
                        queue.push_back(q);
                    }
                }
            }
        }
        // Continuous edges never leave a component, so a row's continuous
        // edges all stay in its group.
        let (a, rhs) = edges.pixel_csr(
            m,
            |j| local[j as usize],
            |e| edges.continuous[e].then_some(1.0),
            |_| (0.0, 0.0),
            gauge_ridge,
        );
        let (iters, _) = mg_cg_csr(a, &rhs, &mut x, tol, CG_MAX_ITER);
        (x, iters)
    };
    let ((x0, it0), (x1, it1)) = rayon::join(|| solve(0), || solve(1));
    let mut f = vec![0.0; n];
    for (m, x) in members.iter().zip([x0, x1]) {
        for (&i, v) in m.iter().zip(x) {
            f[i as usize] = v;
        }
    }
    (f, it0.max(it1))
}
