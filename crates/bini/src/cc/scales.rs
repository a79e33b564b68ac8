//! Step 4 and 5 of the crate docs: one log scale per component, fitted to
//! the edges between components by IRLS, and the Boruvka merges.

use rayon::prelude::*;

use super::crossing::{after_merge, boruvka, consensus, crossing_edges, gather, picks};
use super::crossing::{CrossEdge, Pairs};
use super::graph::{add_gauge_ridge, cg, GraphSystem};
use super::multigrid::{mg_cg, mg_cg_strength};
use super::{add_scales, CcParams, CcTrace, Pixels};
use super::{CG_MAX_ITER, MG_COLD_COMPONENTS, MG_STRONG_COMPONENTS, PAR_MIN, STRONG};
use crate::{BiniInfo, Progress, Timings};
use std::time::Instant;

/// The scale IRLS's state between iterations.
pub(super) struct ScaleIrls {
    /// Per unknown: the fill (log depth up to its component's scale).
    f: Vec<f64>,
    /// Per unknown: its component, `0..n_comp`.
    pub comp: Vec<u32>,
    pub n_comp: usize,
    /// Per component: its log scale.
    s: Vec<f64>,
    /// The edges between components, their pairs and pair agreements.
    pub cross: Vec<CrossEdge>,
    pairs: Pairs,
    agree: Vec<f64>,
    /// Iterations since the last merge (1 in the first after it).
    since_merge: usize,
    energy_prev: f64,
    /// Per crossing edge: this iteration's weight.
    weights: Vec<f64>,
    /// Iterations run.
    pub iteration: usize,
}

impl ScaleIrls {
    pub fn new(px: &Pixels, f: Vec<f64>, comp: Vec<u32>, n_comp: usize, params: &CcParams) -> Self {
        let cross = gather(
            &px.edges,
            &crossing_edges(&px.edges, &comp),
            &f,
            &comp,
            &px.scale2,
        );
        let pairs = Pairs::new(&cross, n_comp);
        let agree = agreement(&cross, &pairs, params);
        ScaleIrls {
            f,
            comp,
            n_comp,
            s: vec![0.0; n_comp],
            cross,
            pairs,
            agree,
            since_merge: 0,
            energy_prev: f64::INFINITY,
            weights: Vec::new(),
            iteration: 0,
        }
    }

    /// One iteration: reweight, assemble and solve the component system,
    /// report, and merge when due.
    pub fn step(
        &mut self,
        px: &Pixels,
        params: &CcParams,
        info: &mut BiniInfo,
        timings: &mut Timings,
        progress: &mut dyn FnMut(&Progress),
        trace: &mut Option<&mut dyn FnMut(&CcTrace)>,
    ) {
        self.iteration += 1;
        self.since_merge += 1;
        let t0 = Instant::now();
        // Edge weights: uniform right after a merge, then bilateral times
        // the soft outlier factor.
        let uniform = self.since_merge == 1;
        let s = &self.s;
        self.cross
            .par_iter()
            .with_min_len(PAR_MIN)
            .zip(self.agree.par_iter())
            .map(|(x, &g)| x.weight(s, params.k, uniform) * g)
            .collect_into_vec(&mut self.weights);
        let (diag, rhs) = self.system(px);
        let t1 = Instant::now();
        let (cg_iters, cg_ok) = self.solve(&diag, &rhs, params.cg_tol);
        let t2 = Instant::now();
        let energy = self.energy(px);
        let relative_change = if self.energy_prev.is_finite() && self.energy_prev > 0.0 {
            (energy - self.energy_prev).abs() / self.energy_prev
        } else {
            f64::INFINITY
        };
        info.iterations = self.iteration;
        info.energies.push(energy);
        info.cg_iterations.push(cg_iters);
        if !cg_ok {
            info.cg_capped += 1;
        }
        progress(&Progress {
            iteration: self.iteration,
            max_iter: params.max_iter,
            energy,
            relative_change,
            cg_iterations: cg_iters,
        });
        self.energy_prev = energy;
        let merging = self.since_merge >= params.merge_every
            || (self.since_merge >= 2 && relative_change < params.merge_tol);
        if let Some(t) = trace.as_mut() {
            t(&self.trace(px, uniform, merging));
        }
        if merging {
            self.merge(params);
            info.merges += 1;
        }
        timings.assemble += (t1 - t0).as_secs_f64();
        timings.solve += (t2 - t1).as_secs_f64();
        timings.weights += t2.elapsed().as_secs_f64();
    }

    /// The component system `sum_e W_e (s_A - s_B - c_e)^2` (+ prior), with
    /// the gauge ridge: (diagonal, right-hand side); the pairs' weights are
    /// refilled on the way.
    fn system(&mut self, px: &Pixels) -> (Vec<f64>, Vec<f64>) {
        let mut diag = vec![0.0; self.n_comp];
        let mut rhs = vec![0.0; self.n_comp];
        let pairs = &mut self.pairs;
        pairs.weights.iter_mut().for_each(|v| *v = 0.0);
        for ((x, &wt), &pair) in self.cross.iter().zip(&self.weights).zip(&pairs.of_edge) {
            let (ca, cb) = (x.ca as usize, x.cb as usize);
            let c = x.target;
            diag[ca] += wt;
            diag[cb] += wt;
            rhs[ca] += wt * c;
            rhs[cb] -= wt * c;
            pairs.weights[pair as usize] += wt;
        }
        if let Some((pv, lambda)) = &px.prior {
            for (i, &p) in pv.iter().enumerate() {
                if p.is_finite() {
                    let c = self.comp[i] as usize;
                    diag[c] += lambda;
                    rhs[c] += lambda * (p - self.f[i]);
                }
            }
        }
        add_gauge_ridge(&mut diag);
        (diag, rhs)
    }

    /// Solves the component system for the scales, warm from the last ones.
    /// The first solve after a merge starts cold with uniform weights: from
    /// MG_COLD_COMPONENTS pairwise multigrid's ground (plant, 155k
    /// components: 11 iterations against Jacobi's 604). Reweighted solves
    /// start warm. From MG_STRONG_COMPONENTS the rest use the multigrid
    /// that aggregates strong couplings only. Returns (iterations,
    /// converged).
    fn solve(&mut self, diag: &[f64], rhs: &[f64], tol: f64) -> (usize, bool) {
        let sys = GraphSystem {
            pairs: &self.pairs.ends,
            weights: &self.pairs.weights,
            diag,
        };
        let s = &mut self.s;
        if self.since_merge == 1 && self.n_comp >= MG_COLD_COMPONENTS {
            mg_cg(&sys, rhs, s, tol, CG_MAX_ITER)
        } else if self.n_comp >= MG_STRONG_COMPONENTS {
            mg_cg_strength(&sys, rhs, s, tol, CG_MAX_ITER, STRONG)
        } else {
            cg(&sys, rhs, s, tol, CG_MAX_ITER)
        }
    }

    /// The weighted energy of the crossing edges plus the prior's, in fixed
    /// chunks summed in order: the same energy on any thread count.
    fn energy(&self, px: &Pixels) -> f64 {
        let s = &self.s;
        let partial: Vec<f64> = self
            .cross
            .par_chunks(PAR_MIN)
            .zip(self.weights.par_chunks(PAR_MIN))
            .map(|(xs, ws)| {
                xs.iter()
                    .zip(ws)
                    .map(|(x, &wt)| {
                        let r = x.residual(s);
                        wt * r * r
                    })
                    .sum::<f64>()
            })
            .collect();
        let mut energy: f64 = partial.iter().sum();
        if let Some((pv, lambda)) = &px.prior {
            energy += pv
                .iter()
                .zip(self.f.iter().zip(&self.comp))
                .filter(|(p, _)| p.is_finite())
                .map(|(p, (fi, &c))| {
                    let x = fi + s[c as usize];
                    lambda * (x - p) * (x - p)
                })
                .sum::<f64>();
        }
        energy
    }

    /// This iteration's diagnostics.
    fn trace<'a>(&'a self, px: &'a Pixels, uniform: bool, merging: bool) -> CcTrace<'a> {
        let (edges, pixels) = (&px.edges, &px.pixels);
        CcTrace {
            iteration: self.iteration,
            uniform,
            merging,
            n_comp: self.n_comp,
            pixels,
            comp: &self.comp,
            ends: self
                .cross
                .iter()
                .map(|x| {
                    let e = x.edge as usize;
                    (pixels[edges.a[e] as usize], pixels[edges.b[e] as usize])
                })
                .collect(),
            residual: self.cross.iter().map(|x| x.residual(&self.s)).collect(),
            weight: &self.weights,
            agree: &self.agree,
            picks: if merging {
                picks(&self.cross, &self.agree, &self.s, self.n_comp)
            } else {
                Vec::new()
            },
        }
    }

    /// Merges the components along their picks (Boruvka); the pixels' log
    /// depth `u = f + s[comp]` becomes the new fill.
    fn merge(&mut self, params: &CcParams) {
        let (relabel, count) = boruvka(&self.cross, &self.agree, &self.s, self.n_comp);
        add_scales(&mut self.f, &self.comp, &self.s);
        self.comp.iter_mut().for_each(|c| *c = relabel[*c as usize]);
        self.cross = after_merge(&self.cross, &self.s, &relabel);
        self.n_comp = count;
        self.s = vec![0.0; count];
        self.pairs = Pairs::new(&self.cross, count);
        self.agree = agreement(&self.cross, &self.pairs, params);
        self.since_merge = 0;
        self.energy_prev = f64::INFINITY;
    }

    /// The pixels' log depth: the fill as it stands right after a merge (or
    /// without one), else the fill plus the last scales. Leaves the fill
    /// empty.
    pub fn log_depth(&mut self) -> Vec<f64> {
        let mut u = std::mem::take(&mut self.f);
        if self.since_merge > 0 {
            add_scales(&mut u, &self.comp, &self.s);
        }
        u
    }
}

/// Each crossing edge's pair agreement ([`consensus`]) under `params`.
fn agreement(cross: &[CrossEdge], pairs: &Pairs, params: &CcParams) -> Vec<f64> {
    consensus(
        cross,
        pairs,
        params.consensus_width,
        params.consensus_min_edges,
        params.consensus_contested,
    )
}
