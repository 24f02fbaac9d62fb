//! The trust-region step from the elastic QP: the QP's matrices, the solve (counted), the
//! penalty steering, and the step's prediction.

use super::state::Run;
use super::state::Stop;
use super::steering::Linearised;
use super::step::{Accepted, Candidate, Quadratic};
use super::SqpStatus;
use crate::nlp::{finite, Nlp};
use crate::qp::{Csc, Qp, QpError, QpSolution, QpSolver};
use std::time::Instant;

impl<P: Nlp, Q: QpSolver> Run<'_, P, Q> {
    /// The Hessian of the Lagrangian made PSD (by the problem's own element-wise clipping
    /// where it offers one, else by the solver's per-block clipping) and the elastic QP's
    /// quadratic terms with it; the QP's Jacobian rows are updated too.
    pub(super) fn quadratic(&mut self, iter: usize, exact_hessian_ready: bool) -> Result<Quadratic, Stop> {
        let t0 = Instant::now();
        let (x, lambda) = (&self.iterate.pt.x, &self.iterate.lambda);
        let hess_error = |e: crate::nlp::EvalError| {
            Stop::because(SqpStatus::EvaluationError, format!("Hessian at iteration {iter}: {e}"))
        };
        let h = match self.problem.nlp.convex_hessian_values(
            x,
            1.0,
            lambda,
            self.set.hessian.eig_margin,
            &mut self.deriv.hconv,
        ) {
            Some(Ok(())) => {
                self.stats.time_derivatives += t0.elapsed().as_secs_f64();
                Csc {
                    nrows: self.problem.n,
                    ncols: self.problem.n,
                    colptr: self.problem.hpat.col_ptr().to_vec(),
                    rowidx: self.problem.hpat.row_idx().to_vec(),
                    values: self.deriv.hconv.clone(),
                }
            }
            Some(Err(e)) => return Err(hess_error(e)),
            None => {
                if !exact_hessian_ready {
                    self.problem
                        .nlp
                        .hessian_values(x, 1.0, lambda, &mut self.deriv.hvals)
                        .and_then(|_| finite("hessian", &self.deriv.hvals))
                        .map_err(hess_error)?;
                }
                self.stats.time_derivatives += t0.elapsed().as_secs_f64();
                let tc = Instant::now();
                let h = self.problem.convex.apply(&self.deriv.hvals);
                self.stats.time_convexify += tc.elapsed().as_secs_f64();
                h
            }
        };
        self.problem.es.set_jacobian(&self.deriv.jac.values);
        let (full, zero) = (self.problem.es.quad(&h, 1.0), self.problem.es.quad(&h, 0.0));
        (self.log.qps, self.log.qp_iterations, self.log.rejected) = (0, 0, 0);
        self.log.soc = false;
        Ok(Quadratic { h, full, zero })
    }

    /// One elastic QP (P over the slacks too, its linear cost, its right-hand side),
    /// solved first without the slacks when the last one paid for no violation
    /// ([`SqpSettings::tight_qps`](crate::SqpSettings)).
    pub(super) fn solve_qp(&mut self, p: &Csc, q: &[f64], b: &[f64]) -> Result<QpSolution, QpError> {
        if self.set.experimental.tight_qps && self.glob.tight_hint {
            let (at, pt, qt, bt) = self.problem.es.tight_qp(p, q, b);
            let widened = self
                .solve_counted(Some(&at), &pt, &qt, &bt)
                .ok()
                .and_then(|s| self.problem.es.widen(&s.z, &s.y, q).map(|(z, y)| QpSolution { z, y, ..s }));
            if let Some(sol) = widened {
                self.stats.qp_tight += 1;
                return Ok(sol);
            }
            self.stats.qp_tight_failed += 1;
        }
        let r = self.solve_counted(None, p, q, b);
        if let Ok(s) = &r {
            self.glob.tight_hint = self.problem.es.slacks_vanish(&s.z);
        }
        r
    }

    /// One QP solve, counted and timed: with the elastic structure's A, or with the
    /// tight QP's `tight_a`.
    pub(super) fn solve_counted(
        &mut self,
        tight_a: Option<&Csc>,
        p: &Csc,
        q: &[f64],
        b: &[f64],
    ) -> Result<QpSolution, QpError> {
        let ts = Instant::now();
        let a = tight_a.unwrap_or(&self.problem.es.a);
        let r = self.qp.solve(&Qp { p, q, a, b, n_eq: self.problem.es.n_eq });
        let dt = ts.elapsed().as_secs_f64();
        self.stats.time_qp_solve += dt;
        if tight_a.is_some() {
            self.stats.time_qp_tight += dt;
            self.stats.qp_tight_iterations += r.as_ref().map_or(0, |s| s.iterations as u64);
        }
        self.stats.qp_solves += 1;
        self.log.qps += 1;
        if let Ok(s) = &r {
            self.stats.qp_kkt_dim = self.stats.qp_kkt_dim.max(s.kkt_dim);
            self.stats.qp_factor_nnz = self.stats.qp_factor_nnz.max(s.factor_nnz);
            self.stats.qp_retries += usize::from(s.retried);
            self.stats.qp_iterations += s.iterations as u64;
            self.log.qp_iterations += s.iterations as u64;
        }
        r
    }

    /// ℓ1 violation of the constraints linearised at the iterate, after step `d`.
    pub(super) fn linearised_violation(&self, d: &[f64]) -> f64 {
        let mut cl = self.iterate.pt.c.clone();
        self.deriv.jac.mul_add(d, &mut cl);
        self.problem.bounds.violation(&cl).0
    }

    /// Scaled length ‖d / scale‖∞.
    pub(super) fn scaled_length(&self, d: &[f64]) -> f64 {
        (0..self.problem.n).map(|j| d[j].abs() / self.problem.scale[j]).fold(0.0, f64::max)
    }

    /// `z` (a QP step) cut back into the variable bounds.
    pub(super) fn within_bounds(&self, z: &[f64]) -> Vec<f64> {
        (0..self.problem.n)
            .map(|j| self.problem.bounds.clamp(j, self.iterate.pt.x[j] + z[j]) - self.iterate.pt.x[j])
            .collect()
    }

    /// Phase 5: find an acceptable step, shrinking the trust region after rejections.
    pub(super) fn qp_step(&mut self, quad: &Quadratic, l0: f64, inf_pr: f64) -> Result<Accepted, Stop> {
        let n = self.problem.n;
        loop {
            if self.glob.radius < self.set.trust_region.min_radius {
                return Err(SqpStatus::StepFailed.into());
            }
            let (radius, pt) = (self.glob.radius, &self.iterate.pt);
            let lo: Vec<f64> = (0..n)
                .map(|j| (self.problem.bounds.x_lower[j] - pt.x[j]).max(-radius * self.problem.scale[j]).min(0.0))
                .collect();
            let hi: Vec<f64> = (0..n)
                .map(|j| (self.problem.bounds.x_upper[j] - pt.x[j]).min(radius * self.problem.scale[j]).max(0.0))
                .collect();
            let ta = Instant::now();
            let rhs = self.problem.es.rhs(&pt.c, &self.problem.bounds, &lo, &hi);
            self.stats.time_qp_assembly += ta.elapsed().as_secs_f64();
            let q = self.problem.es.linear_cost(Some(&self.deriv.grad), self.glob.penalty);
            let sol = match self.solve_qp(&quad.full, &q, &rhs) {
                Ok(s) => s,
                Err(e) => {
                    self.glob.radius *= 0.25;
                    if self.glob.radius < self.set.trust_region.min_radius {
                        return Err(Stop::because(SqpStatus::QpFailed, e.to_string()));
                    }
                    continue;
                }
            };
            let sol = self.steer_penalty(quad, (&rhs, &lo, &hi), sol, l0)?;
            let c = self.candidate(quad, lo, hi, sol, l0);
            if c.negligible && c.step == 0.0 {
                // x is stationary for the model: keep it and take the QP's multipliers (the
                // KKT test decides); twice in a row is a stall.
                if self.glob.null_steps >= 1 {
                    return Err(SqpStatus::StepFailed.into());
                }
                self.glob.null_steps += 1;
                let active =
                    self.problem.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.problem.bounds, &self.iterate.pt.x);
                return Ok(Accepted {
                    pt: self.iterate.pt.clone(),
                    lambda: self.problem.es.multipliers(&c.sol.y, self.problem.m),
                    step: 0.0,
                    ratio: 0.0,
                    active,
                });
            }
            if let Some(acc) = self.judge(quad, &c, l0, inf_pr)? {
                return Ok(acc);
            }
            self.log.rejected += 1;
            self.glob.radius = self.set.trust_region.shrink_factor * c.step.min(self.glob.radius);
        }
    }

    /// Penalty steering (Byrd, Nocedal & Waltz 2008). The feasibility LP decides two
    /// things: whether ν must rise (the step achieves less than 10 % of the LP's
    /// linearised decrease l0 − l∞) and whether x is an infeasible stationary point
    /// (l0 − l∞ ≈ 0). A step that already removes 10 % of l0 settles both, since
    /// l0 − l∞ ≤ l0: the LP cannot change the outcome and is skipped. The same holds with
    /// any lower bound b ≤ l∞ in place of 0, and LP duality gives one for the price of a
    /// few products with the Jacobian ([`Linearised::best_bound`]).
    pub(super) fn steer_penalty(
        &mut self,
        quad: &Quadratic,
        (rhs, lo, hi): (&[f64], &[f64], &[f64]),
        mut sol: QpSolution,
        l0: f64,
    ) -> Result<QpSolution, Stop> {
        let n = self.problem.n;
        let mut ld = self.linearised_violation(&sol.z[..n]);
        if !(ld > 1e-9 * (1.0 + l0) && l0 - ld < 0.1 * l0) {
            return Ok(sol);
        }
        // a lower bound on l∞ that already settles both questions makes the LP redundant
        // (see `steering`); the margin keeps the infeasibility test's 1e-10 out of reach
        // of the LP's interior-point tolerance
        if self.set.penalty.skip_decided_feasibility_lps && l0 - ld > 1e-8 * (1.0 + l0) {
            let lin = Linearised {
                c: &self.iterate.pt.c,
                gl: self.problem.bounds.g_lower,
                gu: self.problem.bounds.g_upper,
                jac: &self.deriv.jac,
                lo,
                hi,
            };
            let lambda = self.problem.es.multipliers(&sol.y, self.problem.m);
            if l0 - ld >= 0.1 * (l0 - lin.best_bound(&sol.z[..n], &lambda, self.glob.penalty)) {
                self.stats.feasibility_lps_skipped += 1;
                return Ok(sol);
            }
        }
        self.stats.feasibility_lps += 1;
        let feasibility_cost = self.problem.es.linear_cost(None, 1.0);
        let Ok(fs) = self.solve_qp(&quad.zero, &feasibility_cost, rhs) else {
            return Ok(sol);
        };
        let l_inf = self.linearised_violation(&fs.z[..n]);
        let fstep = self.scaled_length(&fs.z[..n]);
        if l0 > self.set.termination.tol_primal && l0 - l_inf <= 1e-10 * (1.0 + l0) && fstep < 0.99 * self.glob.radius {
            return Err(SqpStatus::Infeasible.into());
        }
        let mut tries = 0;
        while l0 - ld < 0.1 * (l0 - l_inf) && self.glob.penalty < self.set.penalty.max && tries < 8 {
            self.glob.penalty = (self.glob.penalty * 10.0).min(self.set.penalty.max);
            tries += 1;
            let q = self.problem.es.linear_cost(Some(&self.deriv.grad), self.glob.penalty);
            match self.solve_qp(&quad.full, &q, rhs) {
                Ok(s) => {
                    sol = s;
                    ld = self.linearised_violation(&sol.z[..n]);
                }
                Err(_) => break,
            }
        }
        Ok(sol)
    }

    /// The step the QP's solution makes, and what the model predicts for it.
    pub(super) fn candidate(
        &mut self,
        quad: &Quadratic,
        lo: Vec<f64>,
        hi: Vec<f64>,
        sol: QpSolution,
        l0: f64,
    ) -> Candidate {
        // The interior-point QP meets the bounds only to its tolerance: take the step that
        // is actually made (projected into the bounds) and predict with it, else near a
        // solution with active bounds the prediction counts ∇f_j·1e-9 terms the trial
        // point cannot realise and good steps are rejected (measured).
        let d = self.within_bounds(&sol.z);
        let ld = self.linearised_violation(&d);
        let model_obj = self.deriv.grad.iter().zip(&d).map(|(g, d)| g * d).sum::<f64>() + 0.5 * quad.h.quad_upper(&d);
        // pred ≥ ½ ν (l0 − ld): raise ν if needed (no new QP: d stays a valid step)
        if l0 - ld > 1e-12 * (1.0 + l0) {
            let need = model_obj / (0.5 * (l0 - ld));
            if need > self.glob.penalty {
                self.glob.penalty = need.min(self.set.penalty.max);
            }
        }
        let pred = -model_obj + self.glob.penalty * (l0 - ld);
        let step = self.scaled_length(&d);
        let phi0 = self.iterate.pt.f + self.glob.penalty * l0;
        let negligible = pred <= 1e-14 * (1.0 + phi0.abs()) || step == 0.0;
        let noise = 1e-13 * (1.0 + phi0.abs());
        Candidate { lo, hi, sol, d, ld, model_obj, pred, step, phi0, noise, negligible }
    }
}
