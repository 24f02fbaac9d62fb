//! Phase 4 of an iteration: a Newton step on the current active set, when it may help, and
//! the back-off after failed attempts.

use super::state::{Point, Run};
use super::{debug_enabled, eval_point};
use crate::newton::{self, MeritPenalty};
use crate::nlp::{finite, Nlp};
use crate::qp::QpSolver;
use std::time::Instant;

/// QP steps after a stall of the Newton steps (see `SqpSettings::newton_stall_window`).
/// Measured on the metabolic last stage of seed 11 (`gait_last_stage`): with one QP step
/// after each stall the Newton steps crept on as before for another 470 iterations
/// (converged after 912, 91.8 s); with 10, converged after 516 (52.7 s).
const NEWTON_STALL_BACKOFF: usize = 10;

/// Whether consecutive Newton steps stall: called after each accepted Newton step with the
/// dual infeasibility `inf_du` of its iteration `iter`; true when `window` iterations
/// since the window began (all of them Newton steps: any other iteration clears
/// `start`) have not halved it. A window that did halve it starts again. `window` 0: never.
fn newton_stalls(start: &mut Option<(usize, f64)>, window: usize, iter: usize, inf_du: f64) -> bool {
    if window == 0 {
        return false;
    }
    match *start {
        None => {
            *start = Some((iter, inf_du));
            false
        }
        Some((first, before)) if iter >= first + window => {
            let stalled = inf_du > 0.5 * before;
            *start = if stalled { None } else { Some((iter, inf_du)) };
            stalled
        }
        Some(_) => false,
    }
}

/// What [`Run::newton_step`] did.
pub(super) enum NewtonOutcome {
    /// A Newton step was accepted: the iteration is done.
    Taken,
    /// No Newton step; `exact_hessian_ready`: the exact Hessian at (x, λ) is in `hvals`.
    NotTaken { exact_hessian_ready: bool },
}

impl<P: Nlp, Q: QpSolver> Run<'_, P, Q> {
    /// Phase 4: a Newton step with the current active set, when allowed (near feasibility,
    /// not backing off after a failed attempt).
    pub(super) fn newton_step(&mut self, iter: usize, inf_pr: f64) -> NewtonOutcome {
        self.log.newton = false;
        let set = &self.set;
        if !(set.newton.enabled && inf_pr <= set.newton.max_violation && iter >= self.newton.resume) {
            self.newton.window = None;
            return NewtonOutcome::NotTaken { exact_hessian_ready: false };
        }
        let t0 = Instant::now();
        let hess = self
            .problem
            .nlp
            .hessian_values(&self.iterate.pt.x, 1.0, &self.iterate.lambda, &mut self.deriv.hvals)
            .and_then(|_| finite("hessian", &self.deriv.hvals));
        self.stats.time_derivatives += t0.elapsed().as_secs_f64();
        if hess.is_err() {
            return NewtonOutcome::NotTaken { exact_hessian_ready: false };
        }
        let it = newton::Iterate {
            x: &self.iterate.pt.x,
            f: self.iterate.pt.f,
            c: &self.iterate.pt.c,
            grad: &self.deriv.grad,
            jac: &self.deriv.jac,
            hvals: &self.deriv.hvals,
        };
        let mut counters = newton::Counters::default();
        let nlp = self.problem.nlp;
        let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
        let penalty = MeritPenalty { value: self.glob.penalty, max: self.set.penalty.max };
        let fixed = self.problem.fixed();
        let r =
            self.newton.steps.attempt(self.newton.active_now.clone(), &it, &fixed, penalty, &mut eval, &mut counters);
        self.stats.add_newton_work(&counters);
        match r {
            Ok(acc) => {
                self.glob.penalty = acc.penalty;
                self.iterate.pt = Point { x: acc.x, f: acc.f, c: acc.c };
                // the multipliers move as far as the primal step (IPOPT's alpha_for_y =
                // primal): the full step's λ belongs to a point the line search did not
                // reach (measured: dual infeasibility 1e-3 instead of 1e-4 after a step of
                // α = 1/8)
                if !acc.unsettled {
                    for (l, ln) in self.iterate.lambda.iter_mut().zip(&acc.lambda) {
                        *l += acc.alpha * (ln - *l);
                    }
                }
                self.lower_penalty();
                (self.log.step, self.log.ratio) = (acc.step, acc.alpha);
                // The trust radius is left as the QP steps set it: it bounds the QP's model
                // (the convexified Hessian), which a Newton step on the exact Hessian says
                // nothing about. Raised to twice the Newton step (the rule before), the QP
                // step after a failed Newton attempt took 3–7 rejections, two QPs each, to
                // shrink back. Measured on correlation tracking solves from the reference's
                // solution: 188 → 75 QPs (subject 1, walking 1.3 m/s, same minimum), 94 → 77
                // (subject 2, running 3.6, 72 → 67 s side by side), 266 → 56 (subject 3,
                // walking 1.8, 154 → 66 s, another minimum); HS116 68 → 41 iterations;
                // reaching unchanged (3.3 s and 9.4–10 s at 200 nodes either way).
                (self.log.qps, self.log.qp_iterations, self.log.rejected) = (0, 0, 0);
                self.log.soc = acc.soc;
                self.log.newton = true;
                self.newton.backoff = 0;
                if acc.unsettled {
                    // a QP step next: it re-estimates the active set
                    self.newton.resume = iter + 2;
                }
                let window = self.set.newton.stall_window;
                if newton_stalls(&mut self.newton.window, window, iter, self.stats.dual_infeasibility) {
                    self.newton.resume = iter + 1 + NEWTON_STALL_BACKOFF;
                    self.stats.newton_stalls += 1;
                }
                self.glob.null_steps = 0;
                self.stats.accepted_steps += 1;
                self.stats.newton_steps += 1;
                // The next Newton step starts from the set this one settled on. Estimated
                // again from the new point (bounds within ACTIVE_TOL), it holds variables
                // the step had just released; the next attempt then spent its 12 rounds
                // and failed, and a QP step followed every other Newton step. Measured:
                // HS106 8 instead of 44 iterations; reaching effort 200 nodes 12.4 s
                // instead of 35.7 s (250 instead of 494 iterations); a correlation
                // tracking solve (subject 1, running 4.3 m/s, from the reference) 76 s
                // instead of 111 s, the same objective.
                self.newton.active_now = match acc.active {
                    Some(settled) => settled,
                    None => self.active_of(&self.iterate.pt),
                };
                NewtonOutcome::Taken
            }
            Err(why) => {
                self.newton.window = None;
                if debug_enabled() {
                    eprintln!("Newton step at iteration {iter} given up: {why}");
                }
                self.stats.newton_fallbacks += 1;
                // back off: an attempt costs a few factorisations, and far from a solution
                // the active set changes from one iteration to the next. While the proximal
                // shift is below PROX_MAX_RETRY the next attempt comes at the next
                // iteration; above it the wait doubles, up to 64 iterations.
                self.newton.backoff = if self.newton.steps.proximal_shift() < newton::PROX_MAX_RETRY {
                    1
                } else {
                    (2 * self.newton.backoff).clamp(1, 64)
                };
                self.newton.resume = iter + self.newton.backoff;
                NewtonOutcome::NotTaken { exact_hessian_ready: true }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::newton_stalls;

    #[test]
    fn newton_steps_stall_when_a_window_does_not_halve_the_dual_infeasibility() {
        let mut start = None;
        // a window of 3 iterations at a constant dual infeasibility stalls at its end
        assert!(!newton_stalls(&mut start, 3, 10, 5e-4));
        assert!(!newton_stalls(&mut start, 3, 11, 5e-4));
        assert!(!newton_stalls(&mut start, 3, 12, 4e-4));
        assert!(newton_stalls(&mut start, 3, 13, 3e-4));
        assert_eq!(start, None);
        // one that halves it starts a new window from where it ended
        assert!(!newton_stalls(&mut start, 3, 20, 1e-3));
        assert!(!newton_stalls(&mut start, 3, 23, 4e-4));
        assert_eq!(start, Some((23, 4e-4)));
        assert!(!newton_stalls(&mut start, 3, 25, 3e-4));
        assert!(newton_stalls(&mut start, 3, 26, 3e-4));
        // switched off
        let mut start = None;
        assert!((0..100).all(|k| !newton_stalls(&mut start, 0, k, 1.0)));
    }
}
