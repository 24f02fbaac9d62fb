//! Whether a QP step's trial point is taken: the ratio test, the projection onto the
//! constraints, the second-order correction, the non-monotone and filter tests, and
//! (projected) backtracking, in that order of preference.

use super::state::Stop;
use super::state::{Point, Run};
use super::step::{Accepted, Candidate, Quadratic};
use super::{debug_enabled, eval_point, update_radius, SqpStatus, StepKind};
use crate::newton::{self};
use crate::nlp::Nlp;
use crate::qp::QpSolver;
use std::time::Instant;

impl<P: Nlp, Q: QpSolver> Run<'_, P, Q> {
    /// Evaluate the candidate's trial point and run the acceptance tests in turn: the
    /// ratio test, then (for a step whose violation grew) the projection and the
    /// second-order correction, the non-monotone test, the filter, projected
    /// backtracking, and backtracking.
    /// `None`: rejected, the trust region shrinks.
    pub(super) fn judge(
        &mut self,
        quad: &Quadratic,
        c: &Candidate,
        l0: f64,
        inf_pr: f64,
    ) -> Result<Option<Accepted>, Stop> {
        let n = self.problem.n;
        let tf = Instant::now();
        let x_new: Vec<f64> = (0..n).map(|j| self.iterate.pt.x[j] + c.d[j]).collect();
        let trial = eval_point(self.problem.nlp, x_new).ok();
        self.stats.time_functions += tf.elapsed().as_secs_f64();
        // ℓ1 violation and merit value of the trial point (None: not evaluated)
        let l1_trial = trial.as_ref().map(|tp| self.problem.bounds.violation(&tp.c).0);
        let phi_trial = trial.as_ref().zip(l1_trial).map(|(tp, l1)| tp.f + self.glob.penalty * l1);
        let ratio = phi_trial.map_or(f64::NEG_INFINITY, |phi| c.ratio_of(phi));
        if debug_enabled() {
            if let (Some(tp), Some(l1)) = (&trial, l1_trial) {
                eprintln!(
                    "QP step {}: pred_f {:.3e} pred_c {:.3e} (l0 {:.3e} ld {:.3e}) ared_f {:.3e} ared_c {:.3e} (l1 {:.3e}) step {:.2e}",
                    self.stats.iterations,
                    -c.model_obj,
                    self.glob.penalty * (l0 - c.ld),
                    l0,
                    c.ld,
                    self.iterate.pt.f - tp.f,
                    self.glob.penalty * (l0 - l1),
                    l1,
                    c.step
                );
            }
        }
        // A step whose predicted decrease is at roundoff level is taken when it does not
        // increase the merit function beyond roundoff (it refines the multipliers).
        let roundoff_ok = c.negligible && phi_trial.is_some_and(|phi| phi <= c.phi0 + 1e-12 * (1.0 + c.phi0.abs()));
        if c.negligible && !roundoff_ok && self.glob.null_steps >= 1 {
            return Err(SqpStatus::StepFailed.into());
        }
        let plain_ok = ratio >= 1e-8 || roundoff_ok;
        let violation_grew = !plain_ok && !c.negligible && l1_trial.is_some_and(|l1| l1 > l0);
        if self.set.acceptance.projection && inf_pr <= self.set.acceptance.projection_max_violation && violation_grew {
            if let Some(tp) = &trial {
                if let Some(acc) = self.project_trial(c, tp) {
                    return Ok(Some(acc));
                }
            }
        }
        // At a feasible point, a step rejected because its violation grew (second-order
        // constraint error) is corrected before the non-monotone and filter tests may take
        // it as it is: near a solution on a strongly curved constraint, taking such steps
        // cycles between two points at radii of ~5e-6 (measured on the gait stage 1 from
        // the Winter guess: dual infeasibility stuck at 2e-5). Farther out the non-monotone
        // and filter tests come first: correcting there too took the same stage from
        // objective 0.56 to 0.83 at iteration 98 (1.8 instead of 1.1 QPs per iteration).
        let soc_first =
            self.set.acceptance.second_order_correction && inf_pr <= self.set.termination.tol_primal && violation_grew;
        let mut corrected = match (&trial, l1_trial) {
            (Some(tp), Some(l1)) if soc_first => self.corrected(quad, c, tp, l1),
            _ => None,
        };
        if corrected.is_none() {
            // the monotone test, else the non-monotone one against the worst merit value of
            // the last iterates (the current one among them)
            let nonmonotone = !c.negligible
                && phi_trial.is_some_and(|phi| {
                    let phi_ref =
                        self.glob.merit_history.iter().map(|&(f, l)| f + self.glob.penalty * l).fold(c.phi0, f64::max);
                    phi_ref > c.phi0 && (phi_ref - phi + c.noise) / (phi_ref - c.phi0 + c.pred + c.noise) >= 0.1
                });
            // the filter test (Wächter & Biegler 2006), when the merit tests fail
            let filter_kind = if self.set.acceptance.filter && !c.negligible && !(plain_ok || nonmonotone) {
                trial
                    .as_ref()
                    .zip(l1_trial)
                    .and_then(|(tp, l1)| self.glob.filter.accepts(self.iterate.pt.f, l0, tp.f, l1, -c.model_obj))
            } else {
                None
            };
            if plain_ok || nonmonotone || filter_kind.is_some() {
                let tp = trial.expect("a ratio, merit or filter test passed only for evaluated points");
                if let Some(kind) = filter_kind {
                    self.glob.null_steps = 0;
                    self.stats.filter_steps += 1;
                    let f_ratio = (self.iterate.pt.f - tp.f) / (-c.model_obj).max(1e-300);
                    if kind == StepKind::Feasibility {
                        self.glob.filter.add(self.iterate.pt.f, l0);
                    }
                    // The radius follows the objective's ratio after objective-type steps
                    // and stays after feasibility-type ones. Measured: letting it follow the
                    // objective's ratio after both took the reaching solves from 166–481 to
                    // 120–343 iterations, but the gait demo's effort stage 1 then ended at a
                    // violation of 3e-2 instead of 2.5e-4 (larger radii, larger constraint
                    // errors), too high to hand on to stage 2.
                    let r = if kind == StepKind::Objective { f_ratio } else { 0.1 };
                    self.glob.radius = update_radius(self.glob.radius, r, c.step, self.set);
                } else if plain_ok {
                    self.glob.null_steps = usize::from(c.negligible);
                    self.glob.radius = update_radius(self.glob.radius, ratio, c.step, self.set);
                } else {
                    // the radius stays: the step is taken, but the model was poor
                    self.glob.null_steps = 0;
                    self.stats.nonmonotone_steps += 1;
                }
                let active =
                    self.problem.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.problem.bounds, &self.iterate.pt.x);
                let lambda = self.problem.es.multipliers(&c.sol.y, self.problem.m);
                return Ok(Some(Accepted { pt: tp, lambda, step: c.step, ratio, active }));
            }
            if self.set.acceptance.second_order_correction && !soc_first {
                corrected = match (&trial, l1_trial) {
                    (Some(tp), Some(l1)) => self.corrected(quad, c, tp, l1),
                    _ => None,
                };
            }
        }
        if let Some(acc) = corrected {
            self.log.soc = true;
            self.glob.null_steps = 0;
            self.glob.radius = update_radius(self.glob.radius, acc.ratio, c.step.max(acc.step), self.set);
            return Ok(Some(acc));
        }
        if c.negligible {
            return Ok(None);
        }
        // shorter steps along it, projected, before a new QP on a smaller trust region
        if self.set.acceptance.projection
            && inf_pr <= self.set.acceptance.projected_backtracking_max_violation
            && violation_grew
        {
            if let Some(acc) = self.backtrack(c, l0, self.set.acceptance.projected_backtracking_trials, true) {
                return Ok(Some(acc));
            }
        }
        Ok(self.backtrack(c, l0, self.set.experimental.backtracking_trials, false))
    }

    /// A trial point whose violation grew, projected back onto the constraints
    /// (Gauss–Newton steps on the iterate's Jacobian, one factorisation).
    pub(super) fn project_trial(&mut self, c: &Candidate, tp: &Point) -> Option<Accepted> {
        let pp = self.project_point(tp)?;
        let rp = c.ratio_of(pp.f + self.glob.penalty * self.problem.bounds.violation(&pp.c).0);
        if rp < 1e-8 {
            return None;
        }
        self.stats.projections += 1;
        self.glob.null_steps = 0;
        self.glob.radius = update_radius(self.glob.radius, rp, c.step, self.set);
        let active = self.problem.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.problem.bounds, &self.iterate.pt.x);
        Some(Accepted {
            pt: pp,
            lambda: self.problem.es.multipliers(&c.sol.y, self.problem.m),
            step: c.step,
            ratio: rp,
            active,
        })
    }

    /// A point projected back onto the constraints by up to 3 Gauss–Newton steps on the
    /// iterate's Jacobian (one factorisation), its work counted; None if the first step
    /// did not halve the violation.
    pub(super) fn project_point(&mut self, tp: &Point) -> Option<Point> {
        let mut counters = newton::Counters::default();
        let nlp = self.problem.nlp;
        let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
        let fixed = self.problem.fixed();
        let projected =
            self.projector.project((tp.x.clone(), tp.c.clone()), &self.deriv.jac, &fixed, &mut eval, &mut counters);
        self.stats.add_newton_work(&counters);
        let (x, f, c) = projected?;
        Some(Point { x, f, c })
    }

    /// The second-order correction, unless the last ones failed: after
    /// `soc_skip_after_failures` failures in a row only every `soc_retry_every`-th
    /// candidate is corrected, until one succeeds.
    pub(super) fn corrected(&mut self, quad: &Quadratic, c: &Candidate, tp: &Point, l1: f64) -> Option<Accepted> {
        let streak = self.set.experimental.soc_skip_after_failures;
        if streak > 0
            && self.glob.soc.failures >= streak
            && self.glob.soc.skips_since_try + 1 < self.set.experimental.soc_retry_every
        {
            self.glob.soc.skips_since_try += 1;
            self.stats.soc_skipped += 1;
            return None;
        }
        self.glob.soc.skips_since_try = 0;
        let acc = self.second_order_correction(quad, c, tp, l1);
        self.glob.soc.failures = if acc.is_some() { 0 } else { self.glob.soc.failures + 1 };
        acc
    }

    /// Second-order correction (Maratos effect): re-linearise the constraints at the trial
    /// point, keep the model of the objective; repeated from the corrected point (up to
    /// `max_second_order_corrections`) while each correction at least halves the violation.
    pub(super) fn second_order_correction(
        &mut self,
        quad: &Quadratic,
        c: &Candidate,
        tp: &Point,
        l1: f64,
    ) -> Option<Accepted> {
        let (n, m) = (self.problem.n, self.problem.m);
        let mut base_c = tp.c.clone();
        let mut base_s = c.d.clone();
        let mut base_l1 = l1;
        for _ in 0..self.set.acceptance.max_second_order_corrections {
            let mut c_soc = base_c.clone();
            let mut js = vec![0.0; m];
            self.deriv.jac.mul_add(&base_s, &mut js);
            for i in 0..m {
                c_soc[i] -= js[i];
            }
            let rhs_soc = self.problem.es.rhs(&c_soc, &self.problem.bounds, &c.lo, &c.hi);
            self.stats.soc_tries += 1;
            let q = self.problem.es.linear_cost(Some(&self.deriv.grad), self.glob.penalty);
            let s2 = self.solve_qp(&quad.full, &q, &rhs_soc).ok()?;
            let s2d = self.within_bounds(&s2.z);
            let x2: Vec<f64> = (0..n).map(|j| self.iterate.pt.x[j] + s2d[j]).collect();
            let tp2 = eval_point(self.problem.nlp, x2).ok()?;
            let l1_2 = self.problem.bounds.violation(&tp2.c).0;
            let r2 = c.ratio_of(tp2.f + self.glob.penalty * l1_2);
            if r2 >= 1e-8 {
                self.stats.soc_accepted += 1;
                let step2 = self.scaled_length(&s2d);
                let active = self.problem.es.active_set(&s2.y, &c.lo, &c.hi, &self.problem.bounds, &self.iterate.pt.x);
                return Some(Accepted {
                    pt: tp2,
                    lambda: self.problem.es.multipliers(&s2.y, m),
                    step: step2,
                    ratio: r2,
                    active,
                });
            }
            if l1_2 > 0.5 * base_l1 {
                return None;
            }
            (base_c, base_s, base_l1) = (tp2.c, s2d, l1_2);
        }
        None
    }

    /// Backtracking along a rejected step: halve it, up to `trials` times, while the model
    /// still predicts a decrease, and take the first fraction the ratio test accepts. The
    /// prediction for α·d is the model's (α ∇f·d + α² ½dᵀHd and the linearised violation
    /// of α·d), at least α times that of d for a convex model; the trust region restarts
    /// from the step taken, as after a QP on that radius.
    ///
    /// With `project`, a fraction that fails as it is is projected onto the constraints and
    /// tested again (projected backtracking, for steps whose violation grew). Measured on
    /// the last stage of effort seed 1 (30 nodes, iteration 134): a step whose ℓ1
    /// violation grew from 5.4e-4 to 2.6e-2 was rejected and the QP solved again at half,
    /// a quarter and an eighth of the radius (with a second-order-correction QP after
    /// each), 7 QPs until the projection of the eighth passed.
    pub(super) fn backtrack(&mut self, c: &Candidate, l0: f64, trials: usize, project: bool) -> Option<Accepted> {
        let n = self.problem.n;
        let gd: f64 = self.deriv.grad.iter().zip(&c.d).map(|(g, d)| g * d).sum();
        let half_dhd = c.model_obj - gd;
        let mut alpha = 1.0;
        let mut found = None;
        for _ in 0..trials {
            alpha *= 0.5;
            let da: Vec<f64> = c.d.iter().map(|v| alpha * v).collect();
            let pred_a =
                -(alpha * gd + alpha * alpha * half_dhd) + self.glob.penalty * (l0 - self.linearised_violation(&da));
            if pred_a <= 0.0 {
                break;
            }
            let ratio_of = |phi: f64| (c.phi0 - phi + c.noise) / (pred_a + c.noise);
            let tf = Instant::now();
            let trial_a = eval_point(self.problem.nlp, (0..n).map(|j| self.iterate.pt.x[j] + da[j]).collect());
            self.stats.time_functions += tf.elapsed().as_secs_f64();
            let Ok(tp) = trial_a else { continue };
            let ratio_a = ratio_of(tp.f + self.glob.penalty * self.problem.bounds.violation(&tp.c).0);
            if ratio_a >= 1e-8 {
                found = Some((tp, ratio_a));
                break;
            }
            if project {
                if let Some(pp) = self.project_point(&tp) {
                    let ratio_p = ratio_of(pp.f + self.glob.penalty * self.problem.bounds.violation(&pp.c).0);
                    if ratio_p >= 1e-8 {
                        self.stats.projections += 1;
                        found = Some((pp, ratio_p));
                        break;
                    }
                }
            }
        }
        let (pt, ratio_a) = found?;
        self.glob.null_steps = 0;
        if project {
            self.stats.projected_backtracks += 1;
        } else {
            self.stats.backtracking_steps += 1;
        }
        let step_a = alpha * c.step;
        self.glob.radius = update_radius(step_a, ratio_a, step_a, self.set);
        let active = self.problem.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.problem.bounds, &self.iterate.pt.x);
        let lam_qp = self.problem.es.multipliers(&c.sol.y, self.problem.m);
        let lambda: Vec<f64> = self.iterate.lambda.iter().zip(&lam_qp).map(|(l, q)| l + alpha * (q - l)).collect();
        Some(Accepted { pt, lambda, step: step_a, ratio: ratio_a, active })
    }
}
