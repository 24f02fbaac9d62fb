//! One solve, phase by phase. [`solve`] is the outer loop; each phase of an iteration is a
//! method of [`Run`], which holds the problem's fixed data and the state that changes from
//! one iteration to the next:
//! 1. [`Run::derivatives`] — gradient and Jacobian at the iterate;
//! 2. [`Run::measure`] — violation, penalty watchdog, KKT errors;
//! 3. [`Run::termination`] — converged, acceptable, or a limit;
//! 4. [`Run::newton_step`] — a Newton step on the current active set, when it may help;
//! 5. [`Run::qp_step`] — otherwise the trust-region step from the elastic QP, with
//!    [`Run::steer_penalty`], and for a rejected trial point [`Run::project_trial`],
//!    [`Run::second_order_correction`] and [`Run::backtrack`];
//! 6. [`Run::take`] the accepted step, or [`Run::restore_after_stall`].

use super::steering::Linearised;
use super::ACTIVE_TOL;
use super::{debug_enabled, ElasticStructure, IterInfo, Observer, SqpResult, SqpSettings, SqpStats, SqpStatus};
use super::{eval_point, kkt_errors, pt_trial, stalled_penalty, update_radius, violation, Filter, Point, StepKind};
use crate::convexify::Convexifier;
use crate::newton::{self, ActiveSet};
use crate::nlp::{finite, Nlp};
use crate::qp::{Csc, Qp, QpError, QpSolution, QpSolver};
use ad::Pattern;
use std::collections::VecDeque;
use std::time::Instant;

/// A step that passed an acceptance test: the new point, its multipliers, the step's
/// scaled length, its reduction ratio and the active set the QP's multipliers show.
struct Accepted {
    pt: Point,
    lambda: Vec<f64>,
    step: f64,
    ratio: f64,
    active: ActiveSet,
}

/// The QP matrices of one iteration: the convexified Hessian, and the elastic QP's
/// quadratic term with it (the step QP) and without it (the feasibility LP).
struct Quadratic {
    h: Csc,
    full: Csc,
    zero: Csc,
}

/// One QP step within the current trust region, before its trial point is judged.
struct Candidate {
    /// The trust-region box of the step.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The QP's solution.
    sol: QpSolution,
    /// The step actually made (projected into the bounds).
    d: Vec<f64>,
    /// Its linearised ℓ1 violation.
    ld: f64,
    /// The model's objective change ∇f·d + ½dᵀHd.
    model_obj: f64,
    /// Predicted reduction of the merit function.
    pred: f64,
    /// Scaled length ‖d / scale‖∞.
    step: f64,
    /// Merit value at the iterate.
    phi0: f64,
    /// The rounding level of φ both reductions are shifted by.
    noise: f64,
    /// The predicted decrease is at roundoff level.
    negligible: bool,
}

impl Candidate {
    /// Reduction ratio of a trial merit value. Both reductions are shifted by the rounding
    /// level of φ, so that near a solution, where they are at roundoff, the ratio tends to
    /// 1 instead of noise (Conn, Gould & Toint 2000, §17.4.2).
    fn ratio_of(&self, phi: f64) -> f64 {
        (self.phi0 - phi + self.noise) / (self.pred + self.noise)
    }
}

/// The state of one solve.
struct Run<'a, P: Nlp, Q: QpSolver> {
    // --- fixed for the solve
    nlp: &'a P,
    qp: &'a mut Q,
    set: SqpSettings,
    n: usize,
    m: usize,
    xl: Vec<f64>,
    xu: Vec<f64>,
    gl: Vec<f64>,
    gu: Vec<f64>,
    scale: Vec<f64>,
    jpat: Pattern,
    hpat: Pattern,
    es: ElasticStructure,
    convex: Convexifier,
    // --- derivatives at the iterate
    jac: Csc,
    grad: Vec<f64>,
    hvals: Vec<f64>,
    hconv: Vec<f64>,
    // --- the iterate and the method's state
    pt: Point,
    lambda: Vec<f64>,
    z_bounds: Vec<f64>,
    penalty: f64,
    radius: f64,
    last_step: f64,
    last_ratio: f64,
    soc_used: bool,
    /// Second-order corrections in a row that failed, and corrections left out since the
    /// last one tried ([`Run::corrected`]).
    soc_failures: usize,
    soc_skips_since_try: usize,
    /// Whether the last QP paid for no violation, so that the next is tried tight.
    tight_hint: bool,
    null_steps: usize,
    restorations: usize,
    /// QP solves, their interior-point iterations, and rejected trial steps in this iteration.
    it_qps: usize,
    it_qpit: u64,
    it_rej: usize,
    violation_history: Vec<f64>,
    /// Objective values of the last acceptable_iter + 1 iterates of the current run of
    /// acceptable ones.
    acceptable_run: VecDeque<f64>,
    last_raise: usize,
    /// (objective, ℓ1 violation) of the last accepted iterates, for non-monotone
    /// acceptance. Kept across a restoration on purpose: clearing it there took the
    /// reaching effort solve (50 nodes) from 279 to 1319 iterations (measured).
    merit_history: VecDeque<(f64, f64)>,
    filter: Filter,
    // --- Newton-step state: the active set of the current iterate (the first guess of a
    // Newton step's set), the last system, the last Hessian shift, and a back-off after
    // failed attempts.
    active_now: ActiveSet,
    newton_cache: newton::SystemCache,
    projector: newton::Projector,
    delta_w_last: f64,
    prox: f64,
    newton_used: bool,
    newton_backoff: usize,
    newton_resume: usize,
    /// Iteration and dual infeasibility where the current window of consecutive Newton
    /// steps began (see [`newton_stalls`]).
    newton_window: Option<(usize, f64)>,
    stats: SqpStats,
}

/// The failed result of a solve that could not start.
fn not_started(x: Vec<f64>, m: usize, status: SqpStatus, stats: SqpStats) -> SqpResult {
    SqpResult { lambda: vec![0.0; m], z_bounds: vec![0.0; x.len()], objective: f64::NAN, x, status, stats }
}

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
    let mut status = SqpStatus::IterationLimit;
    for iter in 0..=run.set.max_iter {
        run.stats.iterations = iter;
        if let Err(s) = run.derivatives(iter) {
            status = s;
            break;
        }
        let (l0, inf_pr, inf_du, compl) = run.measure();
        if obs.on_iter(&run.info(iter, inf_pr, inf_du, start)).is_break() {
            status = SqpStatus::Interrupted;
            break;
        }
        if let Some(s) = run.termination(iter, inf_pr, inf_du, compl, start) {
            status = s;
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
                status = s;
                break;
            }
        };
        match run.qp_step(&quad, l0, inf_pr) {
            Ok(acc) => run.take(acc),
            Err(s) => {
                if !run.restore_after_stall() {
                    status = s;
                    break;
                }
            }
        }
    }
    run.finish(status, start)
}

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
enum NewtonOutcome {
    /// A Newton step was accepted: the iteration is done.
    Taken,
    /// No Newton step; `exact_hessian_ready`: the exact Hessian at (x, λ) is in `hvals`.
    NotTaken { exact_hessian_ready: bool },
}

impl<'a, P: Nlp, Q: QpSolver> Run<'a, P, Q> {
    /// Check the problem's dimensions and bounds and evaluate the initial point (restored
    /// first if the settings ask for it).
    fn new(
        settings: &SqpSettings,
        qp: &'a mut Q,
        nlp: &'a P,
        x0: &[f64],
        lambda0: Option<Vec<f64>>,
    ) -> Result<Self, Box<SqpResult>> {
        let set = settings.clone();
        let (n, m) = (nlp.n(), nlp.m());
        let b = nlp.bounds();
        let (xl, xu, gl, gu) = (b.x_lower.to_vec(), b.x_upper.to_vec(), b.g_lower.to_vec(), b.g_upper.to_vec());
        let fail = |x: Vec<f64>, msg: String| {
            Box::new(not_started(x, m, SqpStatus::EvaluationError(msg), SqpStats::default()))
        };
        if x0.len() != n || xl.len() != n || xu.len() != n || gl.len() != m || gu.len() != m {
            let msg = format!(
                "dimension mismatch: n = {n}, m = {m}, x0 {}, bounds {}/{}/{}/{}",
                x0.len(),
                xl.len(),
                xu.len(),
                gl.len(),
                gu.len()
            );
            return Err(fail(x0.to_vec(), msg));
        }
        if let Some(j) = (0..n).find(|&j| xl[j].is_nan() || xu[j].is_nan() || xl[j] > xu[j]) {
            return Err(fail(x0.to_vec(), format!("variable {j} has bounds [{}, {}]", xl[j], xu[j])));
        }
        let x: Vec<f64> = (0..n).map(|j| x0[j].clamp(xl[j], xu[j])).collect();
        let scale: Vec<f64> = match &set.variable_scale {
            Some(s) if s.len() == n => s.clone(),
            _ => x.iter().map(|v| v.abs().max(1.0)).collect(),
        };
        let jpat = nlp.jacobian_pattern().clone();
        let hpat = nlp.hessian_pattern().clone();
        let pt = match eval_point(nlp, x) {
            Ok(p) => p,
            Err(e) => return Err(fail(x0.to_vec(), format!("at the initial point: {}", e.0))),
        };
        let jac = Csc {
            nrows: m,
            ncols: n,
            colptr: jpat.col_ptr().to_vec(),
            rowidx: jpat.row_idx().to_vec(),
            values: vec![0.0; jpat.nnz()],
        };
        let lambda = lambda0.unwrap_or_else(|| vec![0.0; m]);
        let penalty =
            set.penalty_init.max(2.0 * lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()))).min(set.penalty_max);
        let mut run = Run {
            nlp,
            qp,
            n,
            m,
            es: ElasticStructure::new(n, &gl, &gu, &jpat),
            convex: Convexifier::new(&hpat, set.max_block, set.eig_margin),
            jac,
            grad: vec![0.0; n],
            hvals: vec![0.0; hpat.nnz()],
            hconv: vec![0.0; hpat.nnz()],
            filter: Filter::new(violation(&pt.c, &gl, &gu).0),
            active_now: ActiveSet::at(&pt.x, &xl, &xu, &scale, &pt.c, &gl, &gu, ACTIVE_TOL),
            projector: newton::Projector::new(&scale),
            pt,
            lambda,
            z_bounds: vec![0.0; n],
            penalty,
            radius: set.initial_radius,
            last_step: 0.0,
            last_ratio: f64::NAN,
            soc_used: false,
            soc_failures: 0,
            soc_skips_since_try: 0,
            tight_hint: false,
            null_steps: 0,
            restorations: 0,
            it_qps: 0,
            it_qpit: 0,
            it_rej: 0,
            violation_history: Vec::new(),
            acceptable_run: VecDeque::new(),
            last_raise: 0,
            merit_history: VecDeque::new(),
            newton_cache: newton::SystemCache::new(newton::NEWTON_SYSTEMS),
            delta_w_last: 0.0,
            prox: 0.0,
            newton_used: false,
            newton_backoff: 0,
            newton_resume: 0,
            newton_window: None,
            stats: SqpStats::default(),
            xl,
            xu,
            gl,
            gu,
            scale,
            jpat,
            hpat,
            set,
        };
        if run.set.restore_at_start && violation(&run.pt.c, &run.gl, &run.gu).1 > run.set.tol_primal {
            if let Some(r) = run.restore() {
                if let Ok(f) = nlp.objective(&r.x) {
                    run.pt = Point { x: r.x, f, c: r.c };
                }
            }
        }
        // the filter and the active set start from the point the iterations start from
        run.filter = Filter::new(violation(&run.pt.c, &run.gl, &run.gu).0);
        run.active_now = run.active_of(&run.pt);
        Ok(run)
    }

    fn active_of(&self, p: &Point) -> ActiveSet {
        ActiveSet::at(&p.x, &self.xl, &self.xu, &self.scale, &p.c, &self.gl, &self.gu, ACTIVE_TOL)
    }

    /// Phase 1: gradient and Jacobian at the iterate.
    fn derivatives(&mut self, iter: usize) -> Result<(), SqpStatus> {
        let t0 = Instant::now();
        let derivs = self
            .nlp
            .gradient(&self.pt.x, &mut self.grad)
            .and_then(|_| finite("gradient", &self.grad))
            .and_then(|_| self.nlp.jacobian_values(&self.pt.x, &mut self.jac.values))
            .and_then(|_| finite("jacobian", &self.jac.values));
        self.stats.time_derivatives += t0.elapsed().as_secs_f64();
        derivs.map_err(|e| SqpStatus::EvaluationError(format!("derivatives at iteration {iter}: {}", e.0)))
    }

    /// Phase 2: the ℓ1 and max violation, the penalty watchdog, and the KKT errors
    /// (dual infeasibility, complementarity) with the bound multipliers they imply.
    fn measure(&mut self) -> (f64, f64, f64, f64) {
        let (l0, inf_pr) = violation(&self.pt.c, &self.gl, &self.gu);
        self.violation_history.push(inf_pr);
        self.penalty = stalled_penalty(&self.violation_history, &mut self.last_raise, self.penalty, &self.set);
        let p = &self.pt;
        let (inf_du, compl, z) =
            kkt_errors(self.n, &self.grad, &self.jac, &self.lambda, &p.x, &p.c, &self.xl, &self.xu, &self.gl, &self.gu);
        self.z_bounds = z;
        self.stats.primal_infeasibility = inf_pr;
        self.stats.dual_infeasibility = inf_du;
        self.stats.complementarity = compl;
        self.stats.penalty = self.penalty;
        (l0, inf_pr, inf_du, compl)
    }

    /// What the observer sees of this iteration.
    fn info(&self, iter: usize, inf_pr: f64, inf_du: f64, start: Instant) -> IterInfo {
        IterInfo {
            iter,
            objective: self.pt.f,
            primal_inf: inf_pr,
            dual_inf: inf_du,
            penalty: self.penalty,
            radius: self.radius,
            step: self.last_step,
            ratio: self.last_ratio,
            qp_solves: self.it_qps,
            qp_iterations: self.it_qpit,
            rejected: self.it_rej,
            soc: self.soc_used,
            newton: self.newton_used,
            time: start.elapsed().as_secs_f64(),
        }
    }

    /// Phase 3: converged at the tolerances, acceptable (a run of iterates at the looser
    /// tolerances whose objective no longer changes), or at a limit.
    fn termination(&mut self, iter: usize, inf_pr: f64, inf_du: f64, compl: f64, start: Instant) -> Option<SqpStatus> {
        let set = &self.set;
        if inf_pr <= set.tol_primal && inf_du <= set.tol_dual && compl <= set.tol_compl {
            return Some(SqpStatus::Converged);
        }
        if inf_pr <= set.tol_primal && inf_du <= set.acceptable_tol_dual && compl <= set.acceptable_tol_dual {
            self.acceptable_run.push_back(self.pt.f);
            if self.acceptable_run.len() > set.acceptable_iter + 1 {
                self.acceptable_run.pop_front();
            }
        } else {
            self.acceptable_run.clear();
        }
        if set.acceptable_iter > 0 && self.acceptable_run.len() > set.acceptable_iter {
            let f = self.pt.f;
            let change = self.acceptable_run.iter().map(|v| (v - f).abs()).fold(0.0, f64::max);
            if change <= set.acceptable_obj_change * (1.0 + f.abs()) {
                return Some(SqpStatus::Acceptable);
            }
        }
        if iter == set.max_iter {
            return Some(SqpStatus::IterationLimit);
        }
        if set.max_time_s.is_some_and(|t| start.elapsed().as_secs_f64() > t) {
            return Some(SqpStatus::TimeLimit);
        }
        None
    }

    /// The iterate's merit data for the non-monotone test.
    fn remember_merit(&mut self, l0: f64) {
        if self.set.nonmonotone_memory > 0 {
            self.merit_history.push_back((self.pt.f, l0));
            while self.merit_history.len() > self.set.nonmonotone_memory {
                self.merit_history.pop_front();
            }
        }
    }

    /// Phase 4: a Newton step with the current active set, when allowed (near feasibility,
    /// not backing off after a failed attempt).
    fn newton_step(&mut self, iter: usize, inf_pr: f64) -> NewtonOutcome {
        self.newton_used = false;
        let set = &self.set;
        if !(set.newton_steps && inf_pr <= set.newton_max_violation && iter >= self.newton_resume) {
            self.newton_window = None;
            return NewtonOutcome::NotTaken { exact_hessian_ready: false };
        }
        let t0 = Instant::now();
        let hess = self
            .nlp
            .hessian_values(&self.pt.x, 1.0, &self.lambda, &mut self.hvals)
            .and_then(|_| finite("hessian", &self.hvals));
        self.stats.time_derivatives += t0.elapsed().as_secs_f64();
        if hess.is_err() {
            return NewtonOutcome::NotTaken { exact_hessian_ready: false };
        }
        let it = newton::Iterate {
            x: &self.pt.x,
            f: self.pt.f,
            c: &self.pt.c,
            grad: &self.grad,
            jac: &self.jac,
            hvals: &self.hvals,
        };
        let bounds = newton::Bounds {
            xl: &self.xl,
            xu: &self.xu,
            gl: &self.gl,
            gu: &self.gu,
            scale: &self.scale,
            hpat: &self.hpat,
            jpat: &self.jpat,
        };
        let mut counters = newton::Counters::default();
        let nlp = self.nlp;
        let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
        let r = newton::newton_iteration(
            &mut self.newton_cache,
            self.active_now.clone(),
            &it,
            &bounds,
            self.penalty,
            self.set.penalty_max,
            &mut self.delta_w_last,
            &mut self.prox,
            &mut eval,
            &mut counters,
        );
        self.stats.factorisations += counters.factorisations;
        self.stats.symbolic_analyses += counters.symbolic_analyses;
        self.stats.time_kkt += counters.time_kkt;
        self.stats.time_functions += counters.time_functions;
        match r {
            Ok(acc) => {
                self.penalty = acc.penalty;
                self.pt = Point { x: acc.x, f: acc.f, c: acc.c };
                // the multipliers move as far as the primal step (IPOPT's alpha_for_y =
                // primal): the full step's λ belongs to a point the line search did not
                // reach (measured: dual infeasibility 1e-3 instead of 1e-4 after a step of
                // α = 1/8)
                if !acc.unsettled {
                    for (l, ln) in self.lambda.iter_mut().zip(&acc.lambda) {
                        *l += acc.alpha * (ln - *l);
                    }
                }
                self.lower_penalty();
                (self.last_step, self.last_ratio) = (acc.step, acc.alpha);
                // The trust radius is left as the QP steps set it: it bounds the QP's model
                // (the convexified Hessian), which a Newton step on the exact Hessian says
                // nothing about. Raised to twice the Newton step (the rule before), the QP
                // step after a failed Newton attempt took 3–7 rejections, two QPs each, to
                // shrink back. Measured on correlation tracking solves from the reference's
                // solution: 188 → 75 QPs (subject 1, walking 1.3 m/s, same minimum), 94 → 77
                // (subject 2, running 3.6, 72 → 67 s side by side), 266 → 56 (subject 3,
                // walking 1.8, 154 → 66 s, another minimum); HS116 68 → 41 iterations;
                // reaching unchanged (3.3 s and 9.4–10 s at 200 nodes either way).
                (self.it_qps, self.it_qpit, self.it_rej) = (0, 0, 0);
                self.soc_used = acc.soc;
                self.newton_used = true;
                self.newton_backoff = 0;
                if acc.unsettled {
                    // a QP step next: it re-estimates the active set
                    self.newton_resume = iter + 2;
                }
                let window = self.set.newton_stall_window;
                if newton_stalls(&mut self.newton_window, window, iter, self.stats.dual_infeasibility) {
                    self.newton_resume = iter + 1 + NEWTON_STALL_BACKOFF;
                    self.stats.newton_stalls += 1;
                }
                self.null_steps = 0;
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
                self.active_now = match acc.active {
                    Some(settled) => settled,
                    None => self.active_of(&self.pt),
                };
                NewtonOutcome::Taken
            }
            Err(why) => {
                self.newton_window = None;
                if debug_enabled() {
                    eprintln!("Newton step at iteration {iter} given up: {why}");
                }
                self.stats.newton_fallbacks += 1;
                // back off: an attempt costs a few factorisations, and far from a solution
                // the active set changes from one iteration to the next. While the proximal
                // shift is below PROX_MAX_RETRY the next attempt comes at the next
                // iteration. (A failed attempt no longer raises the shift — only unsettled
                // steps do — so this retries unchanged settings; the measured runs had it,
                // doubling was not re-measured.)
                self.newton_backoff =
                    if self.prox < newton::PROX_MAX_RETRY { 1 } else { (2 * self.newton_backoff).clamp(1, 64) };
                self.newton_resume = iter + self.newton_backoff;
                NewtonOutcome::NotTaken { exact_hessian_ready: true }
            }
        }
    }

    /// The Hessian of the Lagrangian made PSD (by the problem's own element-wise clipping
    /// where it offers one, else by the solver's per-block clipping) and the elastic QP's
    /// quadratic terms with it; the QP's Jacobian rows are updated too.
    fn quadratic(&mut self, iter: usize, exact_hessian_ready: bool) -> Result<Quadratic, SqpStatus> {
        let t0 = Instant::now();
        let (x, lambda) = (&self.pt.x, &self.lambda);
        let hess_error =
            |e: crate::nlp::EvalError| SqpStatus::EvaluationError(format!("Hessian at iteration {iter}: {}", e.0));
        let h = match self.nlp.convex_hessian_values(x, 1.0, lambda, self.set.eig_margin, &mut self.hconv) {
            Some(Ok(())) => {
                self.stats.time_derivatives += t0.elapsed().as_secs_f64();
                Csc {
                    nrows: self.n,
                    ncols: self.n,
                    colptr: self.hpat.col_ptr().to_vec(),
                    rowidx: self.hpat.row_idx().to_vec(),
                    values: self.hconv.clone(),
                }
            }
            Some(Err(e)) => return Err(hess_error(e)),
            None => {
                if !exact_hessian_ready {
                    self.nlp
                        .hessian_values(x, 1.0, lambda, &mut self.hvals)
                        .and_then(|_| finite("hessian", &self.hvals))
                        .map_err(hess_error)?;
                }
                self.stats.time_derivatives += t0.elapsed().as_secs_f64();
                let tc = Instant::now();
                let h = self.convex.apply(&self.hvals);
                self.stats.time_convexify += tc.elapsed().as_secs_f64();
                h
            }
        };
        self.es.set_jacobian(&self.jac.values);
        let (full, zero) = (self.es.quad(&h, 1.0), self.es.quad(&h, 0.0));
        (self.it_qps, self.it_qpit, self.it_rej) = (0, 0, 0);
        self.soc_used = false;
        Ok(Quadratic { h, full, zero })
    }

    /// One elastic QP (P over the slacks too, its linear cost, its right-hand side),
    /// solved first without the slacks when the last one paid for no violation
    /// ([`SqpSettings::tight_qps`](crate::SqpSettings)).
    fn solve_qp(&mut self, p: &Csc, q: &[f64], b: &[f64]) -> Result<QpSolution, QpError> {
        if self.set.tight_qps && self.tight_hint {
            let (at, pt, qt, bt) = self.es.tight_qp(p, q, b);
            let widened = self
                .solve_counted(Some(&at), &pt, &qt, &bt)
                .ok()
                .and_then(|s| self.es.widen(&s.z, &s.y, q).map(|(z, y)| QpSolution { z, y, ..s }));
            if let Some(sol) = widened {
                self.stats.qp_tight += 1;
                return Ok(sol);
            }
            self.stats.qp_tight_failed += 1;
        }
        let r = self.solve_counted(None, p, q, b);
        if let Ok(s) = &r {
            self.tight_hint = self.es.slacks_vanish(&s.z);
        }
        r
    }

    /// One QP solve, counted and timed: with the elastic structure's A, or with the
    /// tight QP's `tight_a`.
    fn solve_counted(&mut self, tight_a: Option<&Csc>, p: &Csc, q: &[f64], b: &[f64]) -> Result<QpSolution, QpError> {
        let ts = Instant::now();
        let a = tight_a.unwrap_or(&self.es.a);
        let r = self.qp.solve(&Qp { p, q, a, b, n_eq: self.es.n_eq });
        let dt = ts.elapsed().as_secs_f64();
        self.stats.time_qp_solve += dt;
        if tight_a.is_some() {
            self.stats.time_qp_tight += dt;
            self.stats.qp_tight_iterations += r.as_ref().map_or(0, |s| s.iterations as u64);
        }
        self.stats.qp_solves += 1;
        self.it_qps += 1;
        if let Ok(s) = &r {
            self.stats.qp_kkt_dim = self.stats.qp_kkt_dim.max(s.kkt_dim);
            self.stats.qp_factor_nnz = self.stats.qp_factor_nnz.max(s.factor_nnz);
            self.stats.qp_retries += usize::from(s.retried);
            self.stats.qp_iterations += s.iterations as u64;
            self.it_qpit += s.iterations as u64;
        }
        r
    }

    /// ℓ1 violation of the constraints linearised at the iterate, after step `d`.
    fn linearised_violation(&self, d: &[f64]) -> f64 {
        let mut cl = self.pt.c.clone();
        self.jac.mul_add(d, &mut cl);
        violation(&cl, &self.gl, &self.gu).0
    }

    /// Scaled length ‖d / scale‖∞.
    fn scaled_length(&self, d: &[f64]) -> f64 {
        (0..self.n).map(|j| d[j].abs() / self.scale[j]).fold(0.0, f64::max)
    }

    /// `z` (a QP step) cut back into the variable bounds.
    fn within_bounds(&self, z: &[f64]) -> Vec<f64> {
        (0..self.n).map(|j| (self.pt.x[j] + z[j]).clamp(self.xl[j], self.xu[j]) - self.pt.x[j]).collect()
    }

    /// Phase 5: find an acceptable step, shrinking the trust region after rejections.
    fn qp_step(&mut self, quad: &Quadratic, l0: f64, inf_pr: f64) -> Result<Accepted, SqpStatus> {
        let n = self.n;
        loop {
            if self.radius < self.set.min_radius {
                return Err(SqpStatus::StepFailed);
            }
            let (radius, pt) = (self.radius, &self.pt);
            let lo: Vec<f64> = (0..n).map(|j| (self.xl[j] - pt.x[j]).max(-radius * self.scale[j]).min(0.0)).collect();
            let hi: Vec<f64> = (0..n).map(|j| (self.xu[j] - pt.x[j]).min(radius * self.scale[j]).max(0.0)).collect();
            let ta = Instant::now();
            let rhs = self.es.rhs(&pt.c, &self.gl, &self.gu, &lo, &hi);
            self.stats.time_qp_assembly += ta.elapsed().as_secs_f64();
            let q = self.es.linear_cost(Some(&self.grad), self.penalty);
            let sol = match self.solve_qp(&quad.full, &q, &rhs) {
                Ok(s) => s,
                Err(e) => {
                    self.radius *= 0.25;
                    if self.radius < self.set.min_radius {
                        return Err(SqpStatus::QpFailed(e.to_string()));
                    }
                    continue;
                }
            };
            let sol = self.steer_penalty(quad, (&rhs, &lo, &hi), sol, l0)?;
            let c = self.candidate(quad, lo, hi, sol, l0);
            if c.negligible && c.step == 0.0 {
                // x is stationary for the model: keep it and take the QP's multipliers (the
                // KKT test decides); twice in a row is a stall.
                if self.null_steps >= 1 {
                    return Err(SqpStatus::StepFailed);
                }
                self.null_steps += 1;
                let active = self.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.xl, &self.xu, &self.pt.x);
                return Ok(Accepted {
                    pt: pt_trial(&self.pt),
                    lambda: self.es.multipliers(&c.sol.y, self.m),
                    step: 0.0,
                    ratio: 0.0,
                    active,
                });
            }
            if let Some(acc) = self.judge(quad, &c, l0, inf_pr)? {
                return Ok(acc);
            }
            self.it_rej += 1;
            self.radius = self.set.radius_shrink_factor * c.step.min(self.radius);
        }
    }

    /// Penalty steering (Byrd, Nocedal & Waltz 2008). The feasibility LP decides two
    /// things: whether ν must rise (the step achieves less than 10 % of the LP's
    /// linearised decrease l0 − l∞) and whether x is an infeasible stationary point
    /// (l0 − l∞ ≈ 0). A step that already removes 10 % of l0 settles both, since
    /// l0 − l∞ ≤ l0: the LP cannot change the outcome and is skipped. The same holds with
    /// any lower bound b ≤ l∞ in place of 0, and LP duality gives one for the price of a
    /// few products with the Jacobian ([`Linearised::best_bound`]).
    fn steer_penalty(
        &mut self,
        quad: &Quadratic,
        (rhs, lo, hi): (&[f64], &[f64], &[f64]),
        mut sol: QpSolution,
        l0: f64,
    ) -> Result<QpSolution, SqpStatus> {
        let n = self.n;
        let mut ld = self.linearised_violation(&sol.z[..n]);
        if !(ld > 1e-9 * (1.0 + l0) && l0 - ld < 0.1 * l0) {
            return Ok(sol);
        }
        // a lower bound on l∞ that already settles both questions makes the LP redundant
        // (see `steering`); the margin keeps the infeasibility test's 1e-10 out of reach
        // of the LP's interior-point tolerance
        if self.set.skip_decided_feasibility_lps && l0 - ld > 1e-8 * (1.0 + l0) {
            let lin = Linearised { c: &self.pt.c, gl: &self.gl, gu: &self.gu, jac: &self.jac, lo, hi };
            let lambda = self.es.multipliers(&sol.y, self.m);
            if l0 - ld >= 0.1 * (l0 - lin.best_bound(&sol.z[..n], &lambda, self.penalty)) {
                self.stats.feasibility_lps_skipped += 1;
                return Ok(sol);
            }
        }
        self.stats.feasibility_lps += 1;
        let feasibility_cost = self.es.linear_cost(None, 1.0);
        let Ok(fs) = self.solve_qp(&quad.zero, &feasibility_cost, rhs) else {
            return Ok(sol);
        };
        let l_inf = self.linearised_violation(&fs.z[..n]);
        let fstep = self.scaled_length(&fs.z[..n]);
        if l0 > self.set.tol_primal && l0 - l_inf <= 1e-10 * (1.0 + l0) && fstep < 0.99 * self.radius {
            return Err(SqpStatus::Infeasible);
        }
        let mut tries = 0;
        while l0 - ld < 0.1 * (l0 - l_inf) && self.penalty < self.set.penalty_max && tries < 8 {
            self.penalty = (self.penalty * 10.0).min(self.set.penalty_max);
            tries += 1;
            let q = self.es.linear_cost(Some(&self.grad), self.penalty);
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
    fn candidate(&mut self, quad: &Quadratic, lo: Vec<f64>, hi: Vec<f64>, sol: QpSolution, l0: f64) -> Candidate {
        // The interior-point QP meets the bounds only to its tolerance: take the step that
        // is actually made (projected into the bounds) and predict with it, else near a
        // solution with active bounds the prediction counts ∇f_j·1e-9 terms the trial
        // point cannot realise and good steps are rejected (measured).
        let d = self.within_bounds(&sol.z);
        let ld = self.linearised_violation(&d);
        let model_obj = self.grad.iter().zip(&d).map(|(g, d)| g * d).sum::<f64>() + 0.5 * quad.h.quad_upper(&d);
        // pred ≥ ½ ν (l0 − ld): raise ν if needed (no new QP: d stays a valid step)
        if l0 - ld > 1e-12 * (1.0 + l0) {
            let need = model_obj / (0.5 * (l0 - ld));
            if need > self.penalty {
                self.penalty = need.min(self.set.penalty_max);
            }
        }
        let pred = -model_obj + self.penalty * (l0 - ld);
        let step = self.scaled_length(&d);
        let phi0 = self.pt.f + self.penalty * l0;
        let negligible = pred <= 1e-14 * (1.0 + phi0.abs()) || step == 0.0;
        let noise = 1e-13 * (1.0 + phi0.abs());
        Candidate { lo, hi, sol, d, ld, model_obj, pred, step, phi0, noise, negligible }
    }

    /// Evaluate the candidate's trial point and run the acceptance tests in turn: the
    /// ratio test, then (for a step whose violation grew) the projection and the
    /// second-order correction, the non-monotone test, the filter, projected
    /// backtracking, and backtracking.
    /// `None`: rejected, the trust region shrinks.
    fn judge(&mut self, quad: &Quadratic, c: &Candidate, l0: f64, inf_pr: f64) -> Result<Option<Accepted>, SqpStatus> {
        let n = self.n;
        let tf = Instant::now();
        let x_new: Vec<f64> = (0..n).map(|j| self.pt.x[j] + c.d[j]).collect();
        let trial = eval_point(self.nlp, x_new).ok();
        self.stats.time_functions += tf.elapsed().as_secs_f64();
        // ℓ1 violation and merit value of the trial point (None: not evaluated)
        let l1_trial = trial.as_ref().map(|tp| violation(&tp.c, &self.gl, &self.gu).0);
        let phi_trial = trial.as_ref().zip(l1_trial).map(|(tp, l1)| tp.f + self.penalty * l1);
        let ratio = phi_trial.map_or(f64::NEG_INFINITY, |phi| c.ratio_of(phi));
        if debug_enabled() {
            if let (Some(tp), Some(l1)) = (&trial, l1_trial) {
                eprintln!(
                    "QP step {}: pred_f {:.3e} pred_c {:.3e} (l0 {:.3e} ld {:.3e}) ared_f {:.3e} ared_c {:.3e} (l1 {:.3e}) step {:.2e}",
                    self.stats.iterations,
                    -c.model_obj,
                    self.penalty * (l0 - c.ld),
                    l0,
                    c.ld,
                    self.pt.f - tp.f,
                    self.penalty * (l0 - l1),
                    l1,
                    c.step
                );
            }
        }
        // A step whose predicted decrease is at roundoff level is taken when it does not
        // increase the merit function beyond roundoff (it refines the multipliers).
        let roundoff_ok = c.negligible && phi_trial.is_some_and(|phi| phi <= c.phi0 + 1e-12 * (1.0 + c.phi0.abs()));
        if c.negligible && !roundoff_ok && self.null_steps >= 1 {
            return Err(SqpStatus::StepFailed);
        }
        let plain_ok = ratio >= 1e-8 || roundoff_ok;
        let violation_grew = !plain_ok && !c.negligible && l1_trial.is_some_and(|l1| l1 > l0);
        if self.set.projection && inf_pr <= self.set.projection_max_violation && violation_grew {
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
        let soc_first = self.set.second_order_correction && inf_pr <= self.set.tol_primal && violation_grew;
        let mut corrected = match (&trial, l1_trial) {
            (Some(tp), Some(l1)) if soc_first => self.corrected(quad, c, tp, l1),
            _ => None,
        };
        if corrected.is_none() {
            // the monotone test, else the non-monotone one against the worst merit value of
            // the last iterates (the current one among them)
            let nonmonotone = !c.negligible
                && phi_trial.is_some_and(|phi| {
                    let phi_ref = self.merit_history.iter().map(|&(f, l)| f + self.penalty * l).fold(c.phi0, f64::max);
                    phi_ref > c.phi0 && (phi_ref - phi + c.noise) / (phi_ref - c.phi0 + c.pred + c.noise) >= 0.1
                });
            // the filter test (Wächter & Biegler 2006), when the merit tests fail
            let filter_kind = if self.set.filter && !c.negligible && !(plain_ok || nonmonotone) {
                trial
                    .as_ref()
                    .zip(l1_trial)
                    .and_then(|(tp, l1)| self.filter.accepts(self.pt.f, l0, tp.f, l1, -c.model_obj))
            } else {
                None
            };
            if plain_ok || nonmonotone || filter_kind.is_some() {
                let tp = trial.expect("a ratio, merit or filter test passed only for evaluated points");
                if let Some(kind) = filter_kind {
                    self.null_steps = 0;
                    self.stats.filter_steps += 1;
                    let f_ratio = (self.pt.f - tp.f) / (-c.model_obj).max(1e-300);
                    if kind == StepKind::Feasibility {
                        self.filter.add(self.pt.f, l0);
                    }
                    // The radius follows the objective's ratio after objective-type steps
                    // and stays after feasibility-type ones. Measured: letting it follow the
                    // objective's ratio after both took the reaching solves from 166–481 to
                    // 120–343 iterations, but the gait demo's effort stage 1 then ended at a
                    // violation of 3e-2 instead of 2.5e-4 (larger radii, larger constraint
                    // errors), too high to hand on to stage 2.
                    let r = if kind == StepKind::Objective { f_ratio } else { 0.1 };
                    self.radius = update_radius(self.radius, r, c.step, &self.set);
                } else if plain_ok {
                    self.null_steps = usize::from(c.negligible);
                    self.radius = update_radius(self.radius, ratio, c.step, &self.set);
                } else {
                    // the radius stays: the step is taken, but the model was poor
                    self.null_steps = 0;
                    self.stats.nonmonotone_steps += 1;
                }
                let active = self.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.xl, &self.xu, &self.pt.x);
                let lambda = self.es.multipliers(&c.sol.y, self.m);
                return Ok(Some(Accepted { pt: tp, lambda, step: c.step, ratio, active }));
            }
            if self.set.second_order_correction && !soc_first {
                corrected = match (&trial, l1_trial) {
                    (Some(tp), Some(l1)) => self.corrected(quad, c, tp, l1),
                    _ => None,
                };
            }
        }
        if let Some(acc) = corrected {
            self.soc_used = true;
            self.null_steps = 0;
            self.radius = update_radius(self.radius, acc.ratio, c.step.max(acc.step), &self.set);
            return Ok(Some(acc));
        }
        if c.negligible {
            return Ok(None);
        }
        // shorter steps along it, projected, before a new QP on a smaller trust region
        if self.set.projection && inf_pr <= self.set.projected_backtracking_max_violation && violation_grew {
            if let Some(acc) = self.backtrack(c, l0, self.set.projected_backtracking_trials, true) {
                return Ok(Some(acc));
            }
        }
        Ok(self.backtrack(c, l0, self.set.backtracking_trials, false))
    }

    /// A trial point whose violation grew, projected back onto the constraints
    /// (Gauss–Newton steps on the iterate's Jacobian, one factorisation).
    fn project_trial(&mut self, c: &Candidate, tp: &Point) -> Option<Accepted> {
        let pp = self.project_point(tp)?;
        let rp = c.ratio_of(pp.f + self.penalty * violation(&pp.c, &self.gl, &self.gu).0);
        if rp < 1e-8 {
            return None;
        }
        self.stats.projections += 1;
        self.null_steps = 0;
        self.radius = update_radius(self.radius, rp, c.step, &self.set);
        let active = self.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.xl, &self.xu, &self.pt.x);
        Some(Accepted { pt: pp, lambda: self.es.multipliers(&c.sol.y, self.m), step: c.step, ratio: rp, active })
    }

    /// A point projected back onto the constraints by up to 3 Gauss–Newton steps on the
    /// iterate's Jacobian (one factorisation), its work counted; None if the first step
    /// did not halve the violation.
    fn project_point(&mut self, tp: &Point) -> Option<Point> {
        let mut counters = newton::Counters::default();
        let nlp = self.nlp;
        let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
        let projected = self.projector.project(
            tp.x.clone(),
            tp.c.clone(),
            &self.jac,
            &self.jpat,
            (&self.xl, &self.xu, &self.gl, &self.gu),
            3,
            &mut eval,
            &mut counters,
        );
        self.stats.factorisations += counters.factorisations;
        self.stats.symbolic_analyses += counters.symbolic_analyses;
        self.stats.time_kkt += counters.time_kkt;
        self.stats.time_functions += counters.time_functions;
        let (x, f, c) = projected?;
        Some(Point { x, f, c })
    }

    /// The second-order correction, unless the last ones failed: after
    /// `soc_skip_after_failures` failures in a row only every `soc_retry_every`-th
    /// candidate is corrected, until one succeeds.
    fn corrected(&mut self, quad: &Quadratic, c: &Candidate, tp: &Point, l1: f64) -> Option<Accepted> {
        let streak = self.set.soc_skip_after_failures;
        if streak > 0 && self.soc_failures >= streak && self.soc_skips_since_try + 1 < self.set.soc_retry_every {
            self.soc_skips_since_try += 1;
            self.stats.soc_skipped += 1;
            return None;
        }
        self.soc_skips_since_try = 0;
        let acc = self.second_order_correction(quad, c, tp, l1);
        self.soc_failures = if acc.is_some() { 0 } else { self.soc_failures + 1 };
        acc
    }

    /// Second-order correction (Maratos effect): re-linearise the constraints at the trial
    /// point, keep the model of the objective; repeated from the corrected point (up to
    /// `max_second_order_corrections`) while each correction at least halves the violation.
    fn second_order_correction(&mut self, quad: &Quadratic, c: &Candidate, tp: &Point, l1: f64) -> Option<Accepted> {
        let (n, m) = (self.n, self.m);
        let mut base_c = tp.c.clone();
        let mut base_s = c.d.clone();
        let mut base_l1 = l1;
        for _ in 0..self.set.max_second_order_corrections {
            let mut c_soc = base_c.clone();
            let mut js = vec![0.0; m];
            self.jac.mul_add(&base_s, &mut js);
            for i in 0..m {
                c_soc[i] -= js[i];
            }
            let rhs_soc = self.es.rhs(&c_soc, &self.gl, &self.gu, &c.lo, &c.hi);
            self.stats.soc_tries += 1;
            let q = self.es.linear_cost(Some(&self.grad), self.penalty);
            let s2 = self.solve_qp(&quad.full, &q, &rhs_soc).ok()?;
            let s2d = self.within_bounds(&s2.z);
            let x2: Vec<f64> = (0..n).map(|j| self.pt.x[j] + s2d[j]).collect();
            let tp2 = eval_point(self.nlp, x2).ok()?;
            let l1_2 = violation(&tp2.c, &self.gl, &self.gu).0;
            let r2 = c.ratio_of(tp2.f + self.penalty * l1_2);
            if r2 >= 1e-8 {
                self.stats.soc_accepted += 1;
                let step2 = self.scaled_length(&s2d);
                let active = self.es.active_set(&s2.y, &c.lo, &c.hi, &self.xl, &self.xu, &self.pt.x);
                return Some(Accepted {
                    pt: tp2,
                    lambda: self.es.multipliers(&s2.y, m),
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
    fn backtrack(&mut self, c: &Candidate, l0: f64, trials: usize, project: bool) -> Option<Accepted> {
        let n = self.n;
        let gd: f64 = self.grad.iter().zip(&c.d).map(|(g, d)| g * d).sum();
        let half_dhd = c.model_obj - gd;
        let mut alpha = 1.0;
        let mut found = None;
        for _ in 0..trials {
            alpha *= 0.5;
            let da: Vec<f64> = c.d.iter().map(|v| alpha * v).collect();
            let pred_a =
                -(alpha * gd + alpha * alpha * half_dhd) + self.penalty * (l0 - self.linearised_violation(&da));
            if pred_a <= 0.0 {
                break;
            }
            let ratio_of = |phi: f64| (c.phi0 - phi + c.noise) / (pred_a + c.noise);
            let tf = Instant::now();
            let trial_a = eval_point(self.nlp, (0..n).map(|j| self.pt.x[j] + da[j]).collect());
            self.stats.time_functions += tf.elapsed().as_secs_f64();
            let Ok(tp) = trial_a else { continue };
            let ratio_a = ratio_of(tp.f + self.penalty * violation(&tp.c, &self.gl, &self.gu).0);
            if ratio_a >= 1e-8 {
                found = Some((tp, ratio_a));
                break;
            }
            if project {
                if let Some(pp) = self.project_point(&tp) {
                    let ratio_p = ratio_of(pp.f + self.penalty * violation(&pp.c, &self.gl, &self.gu).0);
                    if ratio_p >= 1e-8 {
                        self.stats.projections += 1;
                        found = Some((pp, ratio_p));
                        break;
                    }
                }
            }
        }
        let (pt, ratio_a) = found?;
        self.null_steps = 0;
        if project {
            self.stats.projected_backtracks += 1;
        } else {
            self.stats.backtracking_steps += 1;
        }
        let step_a = alpha * c.step;
        self.radius = update_radius(step_a, ratio_a, step_a, &self.set);
        let active = self.es.active_set(&c.sol.y, &c.lo, &c.hi, &self.xl, &self.xu, &self.pt.x);
        let lam_qp = self.es.multipliers(&c.sol.y, self.m);
        let lambda: Vec<f64> = self.lambda.iter().zip(&lam_qp).map(|(l, q)| l + alpha * (q - l)).collect();
        Some(Accepted { pt, lambda, step: step_a, ratio: ratio_a, active })
    }

    /// Phase 6: move to the accepted point.
    fn take(&mut self, acc: Accepted) {
        self.pt = acc.pt;
        self.lambda = acc.lambda;
        self.lower_penalty();
        // the QP's multipliers say which bounds hold the step
        self.active_now = acc.active;
        self.last_step = acc.step;
        self.last_ratio = acc.ratio;
        self.stats.accepted_steps += 1;
    }

    /// Exactness needs only ν > ‖λ‖∞; a much larger ν makes the elastic QP badly
    /// conditioned near the solution, so it comes down once the point is feasible.
    fn lower_penalty(&mut self) {
        let set = &self.set;
        if set.penalty_decrease && violation(&self.pt.c, &self.gl, &self.gu).1 <= set.tol_primal {
            let lmax = self.lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()));
            self.penalty = self.penalty.min((2.0 * lmax).max(set.penalty_floor));
        }
    }

    /// One feasibility restoration from the iterate, with its work counted.
    fn restore(&mut self) -> Option<crate::restoration::Restored> {
        let t = Instant::now();
        let r = crate::restoration::restore(
            self.nlp,
            &mut *self.qp,
            &self.pt.x,
            &self.pt.c,
            0.1 * self.set.tol_primal,
            self.set.restoration_max_iter,
        )
        .ok();
        self.stats.time_qp_solve += t.elapsed().as_secs_f64();
        self.stats.restorations += 1;
        if let Some(r) = &r {
            self.stats.qp_solves += r.qp_solves;
            self.stats.qp_iterations += r.qp_iterations;
            self.stats.restoration_iterations += r.iterations;
        }
        r
    }

    /// After a failed step while infeasible: restore feasibility with Levenberg–Marquardt
    /// on ½‖violation‖² and resume from the restored point, if that halves the ℓ1
    /// violation. `false`: no restoration (or none that helped); the solve stops.
    fn restore_after_stall(&mut self) -> bool {
        let (l1, linf) = violation(&self.pt.c, &self.gl, &self.gu);
        if linf <= self.set.tol_primal || self.restorations >= self.set.max_restorations {
            return false;
        }
        self.restorations += 1;
        let Some(r) = self.restore() else { return false };
        let (l1n, _) = violation(&r.c, &self.gl, &self.gu);
        if l1n >= 0.5 * l1 {
            return false;
        }
        let Ok(f) = self.nlp.objective(&r.x) else { return false };
        self.pt = Point { x: r.x, f, c: r.c };
        self.lambda.fill(0.0);
        self.penalty = self.set.penalty_init;
        self.radius = self.set.initial_radius;
        (self.last_step, self.last_ratio) = (0.0, f64::NAN);
        self.null_steps = 0;
        self.active_now = self.active_of(&self.pt);
        true
    }

    fn finish(mut self, status: SqpStatus, start: Instant) -> SqpResult {
        self.stats.time_total = start.elapsed().as_secs_f64();
        self.stats.penalty = self.penalty;
        self.stats.final_radius = self.radius;
        SqpResult {
            objective: self.pt.f,
            x: self.pt.x,
            lambda: self.lambda,
            z_bounds: self.z_bounds,
            status,
            stats: self.stats,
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
