//! One solve, phase by phase. [`solve`] is the outer loop; each phase of an iteration is a
//! method of [`Run`] (the state of a solve, split by role in `state`):
//! 1. [`Run::derivatives`] — gradient and Jacobian at the iterate;
//! 2. [`Run::measure`] — violation, penalty watchdog, KKT errors;
//! 3. [`Run::termination`] — converged, acceptable, or a limit;
//! 4. `Run::newton_step` (`newton_step`) — a Newton step on the current active set, when
//!    it may help;
//! 5. `Run::qp_step` (`qp_step`) — otherwise the trust-region step from the elastic QP,
//!    its trial point judged by the tests of `acceptance`;
//! 6. [`Run::take`] the accepted step, or `Run::restore_after_stall` (`recovery`).

use super::newton_step::NewtonOutcome;
use super::state::{Run, Stop};
use super::step::Accepted;
use super::{kkt_errors, stalled_penalty, IterInfo, Observer, SqpResult, SqpSettings, SqpStatus};
use crate::nlp::{finite, Nlp};
use crate::qp::QpSolver;
use std::time::Instant;

/// Solve `nlp` (as given: scaling is the caller's) from `x0`.
pub(super) fn solve<P: Nlp, Q: QpSolver>(
    settings: &SqpSettings,
    qp: &mut Q,
    nlp: &P,
    x0: &[f64],
    lambda0: Option<Vec<f64>>,
    obs: &mut dyn Observer,
) -> SqpResult {
    let start = Instant::now();
    let mut run = match Run::new(settings, qp, nlp, x0, lambda0) {
        Ok(r) => r,
        Err(failed) => return *failed,
    };
    let mut stop = Stop::from(SqpStatus::IterationLimit);
    for iter in 0..=run.set.termination.max_iter {
        run.stats.iterations = iter;
        if let Err(s) = run.derivatives(iter) {
            stop = s;
            break;
        }
        let (l0, inf_pr, inf_du, compl) = run.measure();
        if obs.on_iter(&run.info(iter, inf_pr, inf_du, start)).is_break() {
            stop = SqpStatus::Interrupted.into();
            break;
        }
        if let Some(s) = run.termination(iter, inf_pr, inf_du, compl, start) {
            stop = s.into();
            break;
        }
        run.remember_merit(l0);
        let exact_hessian_ready = match run.newton_step(iter, inf_pr) {
            NewtonOutcome::Taken => continue,
            NewtonOutcome::NotTaken { exact_hessian_ready } => exact_hessian_ready,
        };
        let quad = match run.quadratic(iter, exact_hessian_ready) {
            Ok(q) => q,
            Err(s) => {
                stop = s;
                break;
            }
        };
        match run.qp_step(&quad, l0, inf_pr) {
            Ok(acc) => run.take(acc),
            Err(s) => {
                if !run.restore_after_stall() {
                    stop = s;
                    break;
                }
            }
        }
    }
    run.finish(stop, start)
}

impl<P: Nlp, Q: QpSolver> Run<'_, P, Q> {
    /// Phase 1: gradient and Jacobian at the iterate.
    pub(super) fn derivatives(&mut self, iter: usize) -> Result<(), Stop> {
        let t0 = Instant::now();
        let derivs = self
            .problem
            .nlp
            .gradient(&self.iterate.pt.x, &mut self.deriv.grad)
            .and_then(|_| finite("gradient", &self.deriv.grad))
            .and_then(|_| self.problem.nlp.jacobian_values(&self.iterate.pt.x, &mut self.deriv.jac.values))
            .and_then(|_| finite("jacobian", &self.deriv.jac.values));
        self.stats.time_derivatives += t0.elapsed().as_secs_f64();
        derivs.map_err(|e| Stop::because(SqpStatus::EvaluationError, format!("derivatives at iteration {iter}: {e}")))
    }

    /// Phase 2: the ℓ1 and max violation, the penalty watchdog, and the KKT errors
    /// (dual infeasibility, complementarity) with the bound multipliers they imply.
    pub(super) fn measure(&mut self) -> (f64, f64, f64, f64) {
        let (l0, inf_pr) = self.problem.bounds.violation(&self.iterate.pt.c);
        self.glob.violation_history.push(inf_pr);
        self.glob.penalty =
            stalled_penalty(&self.glob.violation_history, &mut self.glob.last_raise, self.glob.penalty, self.set);
        let p = &self.iterate.pt;
        let (inf_du, compl, z) =
            kkt_errors(&self.deriv.grad, &self.deriv.jac, &self.iterate.lambda, &p.x, &p.c, &self.problem.bounds);
        self.iterate.z_bounds = z;
        self.stats.primal_infeasibility = inf_pr;
        self.stats.dual_infeasibility = inf_du;
        self.stats.complementarity = compl;
        self.stats.penalty = self.glob.penalty;
        (l0, inf_pr, inf_du, compl)
    }

    /// What the observer sees of this iteration.
    pub(super) fn info(&self, iter: usize, inf_pr: f64, inf_du: f64, start: Instant) -> IterInfo {
        IterInfo {
            iter,
            objective: self.iterate.pt.f,
            primal_inf: inf_pr,
            dual_inf: inf_du,
            penalty: self.glob.penalty,
            radius: self.glob.radius,
            step: self.log.step,
            ratio: self.log.ratio,
            qp_solves: self.log.qps,
            qp_iterations: self.log.qp_iterations,
            rejected: self.log.rejected,
            soc: self.log.soc,
            newton: self.log.newton,
            time: start.elapsed().as_secs_f64(),
        }
    }

    /// Phase 3: converged at the tolerances, acceptable (a run of iterates at the looser
    /// tolerances whose objective no longer changes), or at a limit.
    pub(super) fn termination(
        &mut self,
        iter: usize,
        inf_pr: f64,
        inf_du: f64,
        compl: f64,
        start: Instant,
    ) -> Option<SqpStatus> {
        let set = &self.set;
        if inf_pr <= set.termination.tol_primal
            && inf_du <= set.termination.tol_dual
            && compl <= set.termination.tol_compl
        {
            return Some(SqpStatus::Converged);
        }
        if inf_pr <= set.termination.tol_primal
            && inf_du <= set.termination.acceptable_tol_dual
            && compl <= set.termination.acceptable_tol_dual
        {
            self.acceptable_run.push_back(self.iterate.pt.f);
            if self.acceptable_run.len() > set.termination.acceptable_iter + 1 {
                self.acceptable_run.pop_front();
            }
        } else {
            self.acceptable_run.clear();
        }
        if set.termination.acceptable_iter > 0 && self.acceptable_run.len() > set.termination.acceptable_iter {
            let f = self.iterate.pt.f;
            let change = self.acceptable_run.iter().map(|v| (v - f).abs()).fold(0.0, f64::max);
            if change <= set.termination.acceptable_obj_change * (1.0 + f.abs()) {
                return Some(SqpStatus::Acceptable);
            }
        }
        if iter == set.termination.max_iter {
            return Some(SqpStatus::IterationLimit);
        }
        if set.termination.max_time_s.is_some_and(|t| start.elapsed().as_secs_f64() > t) {
            return Some(SqpStatus::TimeLimit);
        }
        None
    }

    /// The iterate's merit data for the non-monotone test.
    pub(super) fn remember_merit(&mut self, l0: f64) {
        if self.set.acceptance.nonmonotone_memory > 0 {
            self.glob.merit_history.push_back((self.iterate.pt.f, l0));
            while self.glob.merit_history.len() > self.set.acceptance.nonmonotone_memory {
                self.glob.merit_history.pop_front();
            }
        }
    }

    /// Phase 6: move to the accepted point.
    pub(super) fn take(&mut self, acc: Accepted) {
        self.iterate.pt = acc.pt;
        self.iterate.lambda = acc.lambda;
        self.lower_penalty();
        // the QP's multipliers say which bounds hold the step
        self.newton.active_now = acc.active;
        self.log.step = acc.step;
        self.log.ratio = acc.ratio;
        self.stats.accepted_steps += 1;
    }

    /// Exactness needs only ν > ‖λ‖∞; a much larger ν makes the elastic QP badly
    /// conditioned near the solution, so it comes down once the point is feasible.
    pub(super) fn lower_penalty(&mut self) {
        let set = &self.set;
        if set.penalty.decrease && self.problem.bounds.violation(&self.iterate.pt.c).1 <= set.termination.tol_primal {
            let lmax = self.iterate.lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()));
            self.glob.penalty = self.glob.penalty.min((2.0 * lmax).max(set.penalty.floor));
        }
    }

    /// The result: the last accepted point and why the solve stopped.
    pub(super) fn finish(mut self, stop: Stop, start: Instant) -> SqpResult {
        self.stats.time_total = start.elapsed().as_secs_f64();
        self.stats.penalty = self.glob.penalty;
        self.stats.final_radius = self.glob.radius;
        SqpResult {
            objective: self.iterate.pt.f,
            x: self.iterate.pt.x,
            lambda: self.iterate.lambda,
            z_bounds: self.iterate.z_bounds,
            status: stop.status,
            message: stop.message,
            stats: self.stats,
        }
    }
}
