//! The NLP's values and derivatives, interval by interval.

use crate::blocks::IntervalMap;
use crate::mesh::Boundary;
use ad::{Evaluator, Pattern};
use models::Model;
use solvers::{EvalError, Nlp, NlpBounds};
use std::sync::Arc;

use super::structure::*;

impl<M: Model> Transcription<M> {
    fn interval_map(&self, iv: &Interval) -> IntervalMap {
        let wrap = match (&self.problem.boundary, iv.wrap) {
            (Boundary::Periodic(m), true) => Some(Arc::new(m.clone())),
            _ => None,
        };
        IntervalMap {
            nx: self.nx,
            nu: self.nu,
            h: self.h,
            free_intervals: self.t_index.map(|_| self.intervals.len()),
            scheme: self.problem.scheme,
            wrap,
        }
    }

    /// The collocation points (x, ẋ, u) of every interval, unscaled, for analysis.
    pub fn collocation_points(&self, y: &[f64]) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        self.intervals.iter().map(|iv| self.interval_map(iv).point(&self.local(&iv.vars, y))).collect()
    }

    /// Value of each goal (name, weighted value) at `y`.
    pub fn goal_values(&self, y: &[f64]) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = self
            .problem
            .goals
            .iter()
            .enumerate()
            .map(|(g, e)| {
                let s: f64 = self
                    .intervals
                    .iter()
                    .map(|iv| {
                        let mut v = [0.0];
                        self.kind(iv).goals[g].values(&self.local(&iv.vars, y), &mut v);
                        v[0]
                    })
                    .sum();
                (e.name.clone(), s * e.weight)
            })
            .collect();
        if let Some(ep) = &self.endpoints {
            let z = self.local(&ep.vars, y);
            for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                let mut v = [0.0];
                b.values(&z, &mut v);
                out.push((e.name.clone(), v[0] * e.weight));
            }
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            let s: f64 = set
                .blocks
                .iter()
                .zip(&set.vars)
                .map(|(b, vars)| {
                    let mut v = [0.0];
                    b.values(&self.local(vars, y), &mut v);
                    v[0]
                })
                .sum();
            out.push((e.name.clone(), s * e.weight));
        }
        out
    }

    pub(super) fn hessian_impl(
        &self,
        y: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: Option<f64>,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        v.fill(0.0);
        let psd = margin.is_some();
        // the scaled local Hessian of one block: `blocks` adds its terms into `local`
        let block = |vars: &[usize], blocks: &LocalHessianSum<'_>, pattern: &Pattern| {
            let nl = vars.len();
            let mut local = vec![0.0; nl * nl];
            let mut tmp = vec![0.0; nl * nl];
            let z = self.local(vars, y);
            blocks(&z, &mut local, &mut tmp);
            for i in 0..nl {
                for j in 0..nl {
                    local[i * nl + j] *= self.scale[vars[i]] * self.scale[vars[j]];
                }
            }
            // each block's Hessian is PSD already (clipped element by element or as a
            // whole); a margin on the diagonal, in scaled variables, makes it definite
            if let Some(margin) = margin {
                for (i, j) in pattern.entries() {
                    if i == j {
                        local[i * nl + i] += margin;
                    }
                }
            }
            local
        };
        let hess_of = |ev: &Arc<dyn Evaluator>, pattern: &Pattern, z: &[f64], w: &[f64], out: &mut [f64]| {
            if psd {
                ev.hessian_psd_with_pattern(z, w, 0.0, pattern, out)
            } else {
                ev.hessian_with_pattern(z, w, pattern, out)
            }
        };
        let locals = self.per_interval(|iv| {
            let kb = self.kind(iv);
            let sum = |z: &[f64], local: &mut [f64], tmp: &mut [f64]| {
                let nc = kb.constraints.len();
                for (c, ev) in kb.constraints.iter().enumerate() {
                    let w: Vec<f64> =
                        (0..ev.n_out()).map(|r| lambda[iv.rows0[c] + r] / self.block_row_scale[c][r]).collect();
                    hess_of(ev, &kb.block_hess_patterns[c], z, &w, tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
                for (g, ev) in kb.goals.iter().enumerate() {
                    hess_of(ev, &kb.block_hess_patterns[nc + g], z, &[sigma * self.problem.goals[g].weight], tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
            };
            block(&iv.vars, &sum, &kb.hess_pattern)
        });
        for (iv, local) in self.intervals.iter().zip(&locals) {
            iv.hess_map.add(local, 1.0, v);
        }
        if let Some(ep) = &self.endpoints {
            let sum = |z: &[f64], local: &mut [f64], tmp: &mut [f64]| {
                for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                    // the blocks' combined pattern contains each block's
                    hess_of(b, &ep.hess_pattern, z, &[sigma * e.weight], tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
            };
            let local = block(&ep.vars, &sum, &ep.hess_pattern);
            ep.hess_map.add(&local, 1.0, v);
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            for ((b, vars), map) in set.blocks.iter().zip(&set.vars).zip(&set.hess_maps) {
                let sum = |z: &[f64], local: &mut [f64], _tmp: &mut [f64]| {
                    hess_of(b, &set.hess_pattern, z, &[sigma * e.weight], local)
                };
                map.add(&block(vars, &sum, &set.hess_pattern), 1.0, v);
            }
        }
        solvers::nlp::finite("hessian", v)
    }
}

/// Adds a block's weighted local Hessians into `local` (dense n×n) using `tmp` as scratch.
type LocalHessianSum<'a> = dyn Fn(&[f64], &mut [f64], &mut [f64]) + 'a;

impl<M: Model> Nlp for Transcription<M> {
    fn n(&self) -> usize {
        self.scale.len()
    }
    fn m(&self) -> usize {
        self.g_lower.len()
    }
    fn bounds(&self) -> NlpBounds<'_> {
        NlpBounds { x_lower: &self.y_lower, x_upper: &self.y_upper, g_lower: &self.g_lower, g_upper: &self.g_upper }
    }
    fn jacobian_pattern(&self) -> &Pattern {
        &self.jac
    }
    fn hessian_pattern(&self) -> &Pattern {
        &self.hess
    }
    fn objective(&self, y: &[f64]) -> Result<f64, EvalError> {
        let f: f64 = self.goal_values(y).iter().map(|(_, v)| v).sum();
        if f.is_finite() {
            Ok(f)
        } else {
            Err(EvalError::NonFiniteObjective(f))
        }
    }
    fn gradient(&self, y: &[f64], grad: &mut [f64]) -> Result<(), EvalError> {
        grad.fill(0.0);
        let add = |vars: &[usize], ev: &Arc<dyn Evaluator>, w: f64, grad: &mut [f64]| {
            let z = self.local(vars, y);
            let mut j = vec![0.0; z.len()];
            let mut v = [0.0];
            ev.jacobian(&z, &mut v, &mut j);
            for (k, &var) in vars.iter().enumerate() {
                grad[var] += w * j[k] * self.scale[var];
            }
        };
        for iv in &self.intervals {
            for (g, ev) in self.kind(iv).goals.iter().enumerate() {
                add(&iv.vars, ev, self.problem.goals[g].weight, grad);
            }
        }
        if let Some(ep) = &self.endpoints {
            for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                add(&ep.vars, b, e.weight, grad);
            }
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            for (b, vars) in set.blocks.iter().zip(&set.vars) {
                add(vars, b, e.weight, grad);
            }
        }
        solvers::nlp::finite("gradient", grad)
    }
    fn constraints(&self, y: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        for iv in &self.intervals {
            let z = self.local(&iv.vars, y);
            for (k, ev) in self.kind(iv).constraints.iter().enumerate() {
                let out = &mut c[iv.rows0[k]..iv.rows0[k] + ev.n_out()];
                ev.values(&z, out);
                out.iter_mut().zip(&self.block_row_scale[k]).for_each(|(v, s)| *v /= s);
            }
        }
        solvers::nlp::finite("constraint", c)
    }
    fn jacobian_values(&self, y: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        v.fill(0.0);
        let blocks = self.per_interval(|iv| {
            let z = self.local(&iv.vars, y);
            let kind = self.kind(iv);
            kind.constraints
                .iter()
                .zip(&kind.jac_patterns)
                .map(|(ev, pattern)| {
                    let mut local = vec![0.0; ev.n_out() * z.len()];
                    let mut res = vec![0.0; ev.n_out()];
                    ev.jacobian_with_pattern(&z, &mut res, pattern, &mut local);
                    local
                })
                .collect::<Vec<_>>()
        });
        for (iv, locals) in self.intervals.iter().zip(&blocks) {
            for (local, (map, factor)) in locals.iter().zip(&iv.jac_maps) {
                for ((&l, &g), &f) in map.local.iter().zip(&map.global).zip(factor) {
                    v[g] += local[l] * f;
                }
            }
        }
        solvers::nlp::finite("jacobian", v)
    }
    fn hessian_values(&self, y: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.hessian_impl(y, sigma, lambda, None, v)
    }
    fn convex_hessian_values(
        &self,
        y: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: f64,
        v: &mut [f64],
    ) -> Option<Result<(), EvalError>> {
        if self.problem.convexify_blocks {
            Some(self.hessian_impl(y, sigma, lambda, Some(margin), v))
        } else {
            None
        }
    }
}
