//! The trust-region Sℓ1QP solver (see the crate docs for the method and references).

use crate::convexify::Convexifier;
use crate::newton::{self, ActiveSet, NewtonSystem};
use crate::nlp::{finite, EvalError, Nlp};
use crate::qp::{ClarabelQp, Csc, Qp, QpError, QpSolution, QpSolver};
use ad::Pattern;
use std::ops::ControlFlow;
use std::time::Instant;

/// Settings of the SQP solver. `Default` gives the values documented per field.
#[derive(Clone, Debug)]
pub struct SqpSettings {
    /// Maximal major iterations (500).
    pub max_iter: usize,
    /// Tolerance on the constraint violation, max norm (1e-6).
    pub tol_primal: f64,
    /// Tolerance on the scaled dual infeasibility (1e-6), IPOPT's scaling.
    pub tol_dual: f64,
    /// Tolerance on the scaled complementarity (1e-6).
    pub tol_compl: f64,
    /// Initial trust-region radius in units of the variable scales (1).
    pub initial_radius: f64,
    /// Largest radius (1e6).
    pub max_radius: f64,
    /// Smallest radius before giving up (1e-12).
    pub min_radius: f64,
    /// Initial penalty parameter ν (10).
    pub penalty_init: f64,
    /// Largest penalty parameter (1e12).
    pub penalty_max: f64,
    /// Largest Hessian component convexified by eigenvalue clipping (200).
    pub max_block: usize,
    /// Eigenvalue floor of the convexified Hessian (1e-8).
    pub eig_margin: f64,
    /// Try a second-order correction when a step is rejected (true).
    pub second_order_correction: bool,
    /// Most corrections per rejected step, each from the previous corrected point while
    /// each at least halves the violation (1). Measured: near feasibility on the gait
    /// problem (ν = 10, steps ~1e-3) one correction takes the ℓ1 violation of a rejected
    /// step from 6.9e-3 to 1.1e-4 and its ratio from −85 to −0.35, and a second one makes
    /// it acceptable; but over whole solves 2 corrections gave no faster gait stage and
    /// 25–42 % more iterations on the reaching metabolic problems, so the default is 1.
    pub max_second_order_corrections: usize,
    /// Wall-time limit in seconds (none).
    pub max_time_s: Option<f64>,
    /// Trust-region scale of each variable (default max(1, |x0_j|)).
    pub variable_scale: Option<Vec<f64>>,
    /// Gradient-based scaling of the objective and each constraint at x0, as IPOPT does:
    /// factor min(1, `scaling_max_gradient` / ‖∇·‖∞). The tolerances then apply to the
    /// scaled problem (IPOPT's convention); results are reported unscaled.
    pub gradient_scaling: bool,
    /// Largest gradient entry after scaling (100).
    pub scaling_max_gradient: f64,
    /// Expand the radius after a step on its boundary with reduction ratio above this (0.5).
    pub radius_expand_ratio: f64,
    /// Shrink the radius after an accepted step with reduction ratio below this (0.05).
    /// With 0.25 the gait problem's radius decays to ~1e-4 on accepted steps whose ratio
    /// is only moderately poor (kinks of the tendon and force–velocity curves).
    pub radius_shrink_ratio: f64,
    /// Expansion factor (2).
    pub radius_expand_factor: f64,
    /// Shrink factor after a rejected step (0.5). With 0.75 / 0.25 the reaching problem
    /// settles at radii where every step has ratio ≈ 0.7 and needs 3× more iterations.
    pub radius_shrink_factor: f64,
    /// Feasibility restorations allowed per solve when the SQP stalls infeasible (3).
    pub max_restorations: usize,
    /// Levenberg–Marquardt iterations per restoration (100).
    pub restoration_max_iter: usize,
    /// Restore feasibility before the first SQP iteration when x0 is infeasible (false).
    pub restore_at_start: bool,
    /// Lower ν to max(`penalty_floor`, 2‖λ‖∞) at feasible iterates (true).
    pub penalty_decrease: bool,
    /// Smallest penalty the decrease rule goes to (1e-8). Exactness needs only ν > ‖λ‖∞;
    /// a floor far above the multipliers (e.g. ν₀ for an objective of size 1e-4) makes
    /// the merit function count second-order constraint errors far more than objective
    /// progress, and the iteration crawls with tiny trust regions (measured on the 50-node
    /// reaching effort problem: no convergence in 3000 iterations with floor 10,
    /// convergence in 622 with floor 1e-8).
    pub penalty_floor: f64,
    /// Watchdog on infeasibility: when the constraint violation (max norm) has not fallen
    /// by 10 % over this many iterations while the iterate is infeasible, ν rises tenfold
    /// (0: off, the default). Measured: on the gait problem from a random guess the
    /// violation stalls near 1 at ν = 10; the watchdog takes ν to 1e9 within 100
    /// iterations without moving it, and on the reaching metabolic problems it doubles the
    /// iterations (50 nodes: 843 instead of ~300). Kept as an option for experiments.
    pub stall_window: usize,
    /// Non-monotone acceptance (Toint 1997): a step is also accepted when it reduces the
    /// largest merit value of the last `nonmonotone_memory` accepted iterates by a tenth
    /// of the predicted reduction plus the allowed increase (0: monotone). Measured on the
    /// gait problem: a slack tendon's linearisation predicts no force change, so a step
    /// that takes it taut raises the merit once and is rejected by the monotone test; the
    /// trust region then shrinks until no tendon crosses (radii ~1e-3 for hundreds of
    /// iterations). The next linearisation, on the taut side, repairs such a step.
    /// Default 3: on the reaching benchmark 3 and 5 both halve the QPs; 5 lands HS116 in
    /// a different KKT point.
    pub nonmonotone_memory: usize,
    /// Also accept a step that a filter of (ℓ1 violation, objective) pairs accepts
    /// ([Wächter & Biegler 2006](https://doi.org/10.1007/s10107-004-0559-y), their
    /// constants, and a violation at most 10× the current one), when the merit tests
    /// reject it (true). Measured (solver benchmark, reaching from the specified guess):
    /// near feasibility the ℓ1 merit with ν ≫ ‖λ‖∞ rejects steps whose objective
    /// decrease is as predicted because of second-order constraint errors; with the
    /// filter the effort solves need 166–168 instead of 279–285 iterations and the
    /// 200-node metabolic solve 5.5 s instead of 16.7 s (in a lower minimum, 0.859 W/kg).
    pub filter: bool,
    /// Try a Newton step with the exact Hessian, one sparse LDLᵀ factorisation
    /// (`crate::newton`), before the trust-region QP, at points with a violation at most
    /// `newton_max_violation`; after a failed attempt the next one waits 1, 2, 4, … 64
    /// iterations (true). Measured (Hock–Schittkowski bank, 2026-12-17): HS106 24 instead
    /// of 286 iterations, HS78 4 instead of 6, HS116 40 either way.
    pub newton_steps: bool,
    /// Newton steps are tried only at points with a constraint violation (max norm, scaled
    /// problem) at most this (1e-2): farther out the active set is rarely settled.
    pub newton_max_violation: f64,
    /// Stop with [`SqpStatus::Acceptable`] after this many consecutive iterations that
    /// meet the acceptable tolerances (15; 0: never), as IPOPT's "solved to acceptable
    /// level". Measured on the gait stage 1 from the Winter guess: after ~450 iterations
    /// the iterate slides along a flat valley of a strongly curved constraint (fibre
    /// lengths of tibialis anterior and gastrocnemius at the periodic wrap-around), the
    /// objective changing by 1e-9 per iteration with the dual infeasibility at 2–4e-5
    /// for hundreds of iterations.
    pub acceptable_iter: usize,
    /// When a QP step is rejected because the violation grew, first project the trial
    /// point back onto the constraints with up to 3 Gauss–Newton steps on the Jacobian at
    /// the iterate (one sparse factorisation, `crate::newton::Projector`) and test the
    /// projected point (true): a cheap second-order correction for strongly curved
    /// constraints.
    pub projection: bool,
    /// Projections are tried only from iterates with a violation (max norm, scaled
    /// problem) at most this (1e-2). Measured on the Hock–Schittkowski bank: without the
    /// limit HS116 lands in another local minimum (97.591 instead of 97.5875) after a
    /// projection from a violation of 1e-2.
    pub projection_max_violation: f64,
    /// Shorter steps tried along a rejected QP step, halving each time, before the trust
    /// region shrinks and a new QP is solved (0: none, the default). A trial costs one
    /// function evaluation; a QP costs a whole interior-point solve. With a convex model
    /// the predicted reduction of α·d is at least α times that of d, so the ratio test
    /// stays meaningful (Nocedal & Yuan 1998, trust-region steps with backtracking).
    /// Measured on the gait effort stage 2 from a stage-1 solution (500 iterations, both
    /// runs side by side): 6 trials took 60 steps by backtracking and needed 631 instead of
    /// 714 QPs (281 s instead of 304 s), neither run converged; 2 trials never succeed there
    /// (a rejected step's curvature error is ~6× its predicted reduction, so only α < ⅙
    /// passes). With 6 trials HS116 without Newton steps lands in another local minimum.
    pub backtracking_trials: usize,
    /// Scaled dual infeasibility and complementarity of an acceptable iterate (1e-4).
    pub acceptable_tol_dual: f64,
    /// Largest relative change of the objective over the acceptable iterations (1e-8).
    pub acceptable_obj_change: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 500,
            tol_primal: 1e-6,
            tol_dual: 1e-6,
            tol_compl: 1e-6,
            initial_radius: 1.0,
            max_radius: 1e6,
            min_radius: 1e-12,
            penalty_init: 10.0,
            penalty_max: 1e12,
            max_block: 200,
            eig_margin: 1e-8,
            second_order_correction: true,
            max_second_order_corrections: 1,
            backtracking_trials: 0,
            max_time_s: None,
            variable_scale: None,
            gradient_scaling: true,
            scaling_max_gradient: 100.0,
            radius_expand_ratio: 0.5,
            radius_expand_factor: 2.0,
            radius_shrink_ratio: 0.05,
            radius_shrink_factor: 0.5,
            max_restorations: 3,
            restoration_max_iter: 100,
            restore_at_start: false,
            penalty_decrease: true,
            penalty_floor: 1e-8,
            stall_window: 0,
            nonmonotone_memory: 3,
            filter: true,
            newton_steps: true,
            newton_max_violation: f64::INFINITY,
            acceptable_iter: 15,
            projection: true,
            projection_max_violation: 1e-2,
            acceptable_tol_dual: 1e-4,
            acceptable_obj_change: 1e-8,
        }
    }
}

/// How a solve ended. Every way to stop is a status, never a panic.
#[derive(Clone, Debug, PartialEq)]
pub enum SqpStatus {
    /// A KKT point within the tolerances.
    Converged,
    /// Feasible within the tolerance, with dual infeasibility and complementarity within
    /// the acceptable tolerances and the objective unchanged for
    /// [`SqpSettings::acceptable_iter`] iterations (IPOPT's "solved to acceptable level").
    Acceptable,
    /// The iteration limit was reached.
    IterationLimit,
    /// The time limit was reached.
    TimeLimit,
    /// A stationary point of the constraint violation that is not feasible: no step
    /// within the trust region reduces the linearised violation.
    Infeasible,
    /// The trust region shrank below its minimum without an acceptable step (the
    /// trust-region counterpart of "line search failed").
    StepFailed,
    /// The QP subproblem could not be solved (the message says why).
    QpFailed(String),
    /// The problem could not be evaluated at the initial point (or its derivatives).
    EvaluationError(String),
    /// An observer asked to stop.
    Interrupted,
}

impl SqpStatus {
    /// A short machine-readable name (`"converged"`, `"iteration_limit"`, …).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::Acceptable => "acceptable",
            Self::IterationLimit => "iteration_limit",
            Self::TimeLimit => "time_limit",
            Self::Infeasible => "infeasible",
            Self::StepFailed => "step_failed",
            Self::QpFailed(_) => "qp_failed",
            Self::EvaluationError(_) => "evaluation_error",
            Self::Interrupted => "interrupted",
        }
    }
    /// Whether the solve converged to the tolerances.
    pub fn is_converged(&self) -> bool {
        *self == Self::Converged
    }
    /// Whether the solve converged to the tolerances or to the acceptable level.
    pub fn is_solved(&self) -> bool {
        matches!(self, Self::Converged | Self::Acceptable)
    }
}

/// Counters and timings of a solve.
#[derive(Clone, Debug, Default)]
pub struct SqpStats {
    /// Major iterations (derivative evaluations).
    pub iterations: usize,
    /// Accepted steps.
    pub accepted_steps: usize,
    /// QP (and LP) subproblems solved.
    pub qp_solves: usize,
    /// Interior-point iterations over all subproblems.
    pub qp_iterations: u64,
    /// Second-order corrections tried.
    pub soc_tries: usize,
    /// QP steps accepted after backtracking along them (see `backtracking_trials`).
    pub backtracking_steps: usize,
    /// Steps accepted only by the non-monotone test.
    pub nonmonotone_steps: usize,
    /// Steps taken because the filter accepted them (the merit tests did not).
    pub filter_steps: usize,
    /// QP steps accepted after a projection onto the constraints.
    pub projections: usize,
    /// Accepted Newton steps (no QP in those iterations).
    pub newton_steps: usize,
    /// Newton steps tried and given up for the QP step (active set not settled, line
    /// search failed).
    pub newton_fallbacks: usize,
    /// Trust radius at the end (a warm start of a neighbouring problem can begin there).
    pub final_radius: f64,
    /// Sparse LDLᵀ factorisations of Newton systems (inertia corrections included).
    pub factorisations: usize,
    /// Total wall time \[s\].
    pub time_total: f64,
    /// Time in derivative evaluations (gradient, Jacobian, Hessian) \[s\].
    pub time_derivatives: f64,
    /// Time in function evaluations of trial points \[s\].
    pub time_functions: f64,
    /// Time convexifying Hessians \[s\].
    pub time_convexify: f64,
    /// Time building QPs \[s\].
    pub time_qp_assembly: f64,
    /// Time inside clarabel \[s\].
    pub time_qp_solve: f64,
    /// Time building, factorising (faer) and solving Newton systems \[s\].
    pub time_kkt: f64,
    /// Feasibility restorations run.
    pub restorations: usize,
    /// Levenberg–Marquardt iterations in restorations.
    pub restoration_iterations: usize,
    /// Final constraint violation (max norm) of the caller's problem (the termination test
    /// applies to the gradient-scaled problem, as in IPOPT).
    pub primal_infeasibility: f64,
    /// Final scaled dual infeasibility.
    pub dual_infeasibility: f64,
    /// Final scaled complementarity.
    pub complementarity: f64,
    /// Final penalty parameter.
    pub penalty: f64,
}

impl SqpStats {
    /// Add the counters and timings of another solve (e.g. the next stage of a
    /// continuation); the final-state fields take `other`'s values.
    pub fn accumulate(&mut self, other: &SqpStats) {
        self.iterations += other.iterations;
        self.accepted_steps += other.accepted_steps;
        self.qp_solves += other.qp_solves;
        self.qp_iterations += other.qp_iterations;
        self.soc_tries += other.soc_tries;
        self.backtracking_steps += other.backtracking_steps;
        self.nonmonotone_steps += other.nonmonotone_steps;
        self.filter_steps += other.filter_steps;
        self.newton_steps += other.newton_steps;
        self.newton_fallbacks += other.newton_fallbacks;
        self.factorisations += other.factorisations;
        self.time_kkt += other.time_kkt;
        self.time_total += other.time_total;
        self.time_derivatives += other.time_derivatives;
        self.time_functions += other.time_functions;
        self.time_convexify += other.time_convexify;
        self.time_qp_assembly += other.time_qp_assembly;
        self.time_qp_solve += other.time_qp_solve;
        self.restorations += other.restorations;
        self.projections += other.projections;
        self.restoration_iterations += other.restoration_iterations;
        self.primal_infeasibility = other.primal_infeasibility;
        self.dual_infeasibility = other.dual_infeasibility;
        self.complementarity = other.complementarity;
        self.penalty = other.penalty;
        self.final_radius = other.final_radius;
    }
    /// Wall time not in any measured phase \[s\].
    pub fn time_other(&self) -> f64 {
        (self.time_total
            - self.time_derivatives
            - self.time_functions
            - self.time_convexify
            - self.time_qp_assembly
            - self.time_qp_solve
            - self.time_kkt)
            .max(0.0)
    }
}

/// Result of a solve: the last accepted point, its multipliers and the status.
#[derive(Clone, Debug)]
pub struct SqpResult {
    /// Variables.
    pub x: Vec<f64>,
    /// Constraint multipliers (∇f + Jᵀλ − z = 0 at a KKT point).
    pub lambda: Vec<f64>,
    /// Bound multipliers (positive at a lower bound, negative at an upper bound).
    pub z_bounds: Vec<f64>,
    /// f(x).
    pub objective: f64,
    /// How it ended.
    pub status: SqpStatus,
    /// Counters and timings.
    pub stats: SqpStats,
}

/// What an observer sees after every major iteration.
#[derive(Clone, Debug)]
pub struct IterInfo {
    /// Iteration number (0 = the initial point).
    pub iter: usize,
    /// f(x) of the problem the iterations run on: with
    /// [`SqpSettings::gradient_scaling`] the scaled one (the final [`SqpResult`], also
    /// given to [`Observer::on_finish`], is the caller's).
    pub objective: f64,
    /// Constraint violation (max norm, of the same problem).
    pub primal_inf: f64,
    /// Scaled dual infeasibility.
    pub dual_inf: f64,
    /// Penalty parameter.
    pub penalty: f64,
    /// Trust-region radius.
    pub radius: f64,
    /// Scaled max norm of the accepted step.
    pub step: f64,
    /// Actual over predicted reduction of the accepted step.
    pub ratio: f64,
    /// Subproblems solved in this iteration.
    pub qp_solves: usize,
    /// Interior-point iterations in this iteration.
    pub qp_iterations: u64,
    /// Steps rejected in this iteration before acceptance.
    pub rejected: usize,
    /// Whether the accepted step was a second-order correction.
    pub soc: bool,
    /// Whether the accepted step was a Newton step (no QP; `ratio` is then its
    /// line-search step length).
    pub newton: bool,
    /// Wall time since the start \[s\].
    pub time: f64,
}

/// Progress callback; return `ControlFlow::Break(())` to stop (status `Interrupted`).
pub trait Observer {
    /// Called after each iteration.
    fn on_iter(&mut self, info: &IterInfo) -> ControlFlow<()>;
    /// Called once at the end.
    fn on_finish(&mut self, _result: &SqpResult) {}
}

/// An observer that does nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn on_iter(&mut self, _: &IterInfo) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Prints an iteration table to standard error (a header every 25 rows).
#[derive(Clone, Debug, Default)]
pub struct TablePrinter {
    rows: usize,
    /// Text put before every line (e.g. the name of the start).
    pub prefix: String,
}

impl TablePrinter {
    /// A printer whose lines start with `prefix`.
    pub fn with_prefix(prefix: impl Into<String>) -> Self {
        Self { rows: 0, prefix: prefix.into() }
    }
}

impl Observer for TablePrinter {
    fn on_iter(&mut self, i: &IterInfo) -> ControlFlow<()> {
        if self.rows.is_multiple_of(25) {
            eprintln!(
                "{}{:>5} {:>14} {:>9} {:>9} {:>8} {:>8} {:>8} {:>7} {:>4} {:>5} {:>3} {:>8}",
                self.prefix,
                "iter",
                "objective",
                "inf_pr",
                "inf_du",
                "penalty",
                "radius",
                "step",
                "ratio",
                "qps",
                "qpit",
                "rej",
                "time[s]"
            );
        }
        self.rows += 1;
        eprintln!(
            "{}{:>5} {:>14.7e} {:>9.2e} {:>9.2e} {:>8.1e} {:>8.1e} {:>8.1e} {:>7.3} {:>4} {:>5} {:>3}{}{} {:>8.3}",
            self.prefix,
            i.iter,
            i.objective,
            i.primal_inf,
            i.dual_inf,
            i.penalty,
            i.radius,
            i.step,
            i.ratio,
            i.qp_solves,
            i.qp_iterations,
            i.rejected,
            if i.soc { "s" } else { " " },
            if i.newton { "n" } else { " " },
            i.time
        );
        ControlFlow::Continue(())
    }
    fn on_finish(&mut self, r: &SqpResult) {
        eprintln!(
            "{}SQP {}: objective {:.10e}, {} iterations, {} QPs ({} IP iterations), {} Newton steps ({} factorisations), {:.3} s",
            self.prefix,
            r.status.as_str(),
            r.objective,
            r.stats.iterations,
            r.stats.qp_solves,
            r.stats.qp_iterations,
            r.stats.newton_steps,
            r.stats.factorisations,
            r.stats.time_total
        );
    }
}

/// The SQP solver; `Sqp::default()` uses clarabel for the subproblems.
#[derive(Clone, Debug, Default)]
pub struct Sqp<Q: QpSolver = ClarabelQp> {
    /// Settings.
    pub settings: SqpSettings,
    /// The QP solver.
    pub qp: Q,
}

/// Kind of a constraint row.
#[derive(Clone, Copy, Debug, PartialEq)]
enum RowKind {
    Equality,
    Inequality { lower: bool, upper: bool },
    Free,
}

/// The elastic QP's fixed structure: variables z = [d, slacks], rows
/// [equalities | inequality lower | inequality upper | d ≤ hi | −d ≤ −lo | −slack ≤ 0].
struct ElasticStructure {
    n: usize,
    nz: usize,
    /// QP row of each constraint's equality / lower / upper row.
    eq_row: Vec<usize>,
    lo_row: Vec<usize>,
    up_row: Vec<usize>,
    n_eq: usize,
    n_rows: usize,
    a: Csc,
    /// For each Jacobian value k: the A value slots and signs it goes to.
    jmap: Vec<[(usize, f64); 2]>,
    /// First row of the d-bound block.
    bound_row: usize,
}

const NONE: usize = usize::MAX;

/// A variable within this (relative to its scale) of a bound, or an inequality row
/// within this of a side, counts as active for the Newton steps: the interior-point QP
/// leaves strongly active bounds ~1e-9–1e-7 inside.
const ACTIVE_TOL: f64 = 1e-6;

impl ElasticStructure {
    fn new(n: usize, g_lower: &[f64], g_upper: &[f64], jac: &Pattern) -> Self {
        let m = g_lower.len();
        let kinds: Vec<RowKind> = (0..m)
            .map(|i| {
                let (l, u) = (g_lower[i], g_upper[i]);
                if l == u {
                    RowKind::Equality
                } else if l.is_finite() || u.is_finite() {
                    RowKind::Inequality { lower: l.is_finite(), upper: u.is_finite() }
                } else {
                    RowKind::Free
                }
            })
            .collect();
        let mut row = 0;
        let (mut eq_row, mut lo_row, mut up_row) = (vec![NONE; m], vec![NONE; m], vec![NONE; m]);
        for i in 0..m {
            if kinds[i] == RowKind::Equality {
                eq_row[i] = row;
                row += 1;
            }
        }
        let n_eq = row;
        for i in 0..m {
            if let RowKind::Inequality { lower: true, .. } = kinds[i] {
                lo_row[i] = row;
                row += 1;
            }
        }
        for i in 0..m {
            if let RowKind::Inequality { upper: true, .. } = kinds[i] {
                up_row[i] = row;
                row += 1;
            }
        }
        // slack columns
        let mut slack_entries: Vec<(usize, usize, f64)> = Vec::new(); // (row, col, value)
        let mut col = n;
        for i in 0..m {
            match kinds[i] {
                RowKind::Equality => {
                    slack_entries.push((eq_row[i], col, -1.0));
                    slack_entries.push((eq_row[i], col + 1, 1.0));
                    col += 2;
                }
                RowKind::Inequality { lower, upper } => {
                    if lower {
                        slack_entries.push((lo_row[i], col, -1.0));
                    }
                    if upper {
                        slack_entries.push((up_row[i], col, -1.0));
                    }
                    col += 1;
                }
                RowKind::Free => {}
            }
        }
        let nz = col;
        let bound_row = row;
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        for j in 0..n {
            entries.push((bound_row + j, j, 1.0));
            entries.push((bound_row + n + j, j, -1.0));
        }
        let slack_row = bound_row + 2 * n;
        for s in n..nz {
            entries.push((slack_row + s - n, s, -1.0));
        }
        let n_rows = slack_row + nz - n;
        entries.extend(slack_entries);
        let jac_entries: Vec<(usize, usize)> = jac.entries().collect();
        let mut all: Vec<(usize, usize)> = entries.iter().map(|&(r, c, _)| (r, c)).collect();
        for &(i, j) in &jac_entries {
            for r in [eq_row[i], lo_row[i], up_row[i]] {
                if r != NONE {
                    all.push((r, j));
                }
            }
        }
        let pat = Pattern::from_entries(n_rows, nz, all);
        let mut values = vec![0.0; pat.nnz()];
        for &(r, c, v) in &entries {
            values[pat.find(r, c).expect("entry")] = v;
        }
        let jmap = jac_entries
            .iter()
            .map(|&(i, j)| {
                let mut slots = [(NONE, 0.0); 2];
                let mut t = 0;
                if eq_row[i] != NONE {
                    slots[t] = (pat.find(eq_row[i], j).expect("eq"), 1.0);
                    t += 1;
                }
                if lo_row[i] != NONE {
                    slots[t] = (pat.find(lo_row[i], j).expect("lo"), -1.0);
                    t += 1;
                }
                if up_row[i] != NONE {
                    slots[t] = (pat.find(up_row[i], j).expect("up"), 1.0);
                }
                slots
            })
            .collect();
        let a =
            Csc { nrows: n_rows, ncols: nz, colptr: pat.col_ptr().to_vec(), rowidx: pat.row_idx().to_vec(), values };
        Self { n, nz, eq_row, lo_row, up_row, n_eq, n_rows, a, jmap, bound_row }
    }

    fn set_jacobian(&mut self, jv: &[f64]) {
        for (k, slots) in self.jmap.iter().enumerate() {
            for &(s, sign) in slots {
                if s != NONE {
                    self.a.values[s] = sign * jv[k];
                }
            }
        }
    }

    /// Right-hand side for constraint values `c` and the step box [lo, hi].
    fn rhs(&self, c: &[f64], gl: &[f64], gu: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
        let mut b = vec![0.0; self.n_rows];
        for i in 0..c.len() {
            if self.eq_row[i] != NONE {
                b[self.eq_row[i]] = gl[i] - c[i];
            }
            if self.lo_row[i] != NONE {
                b[self.lo_row[i]] = c[i] - gl[i];
            }
            if self.up_row[i] != NONE {
                b[self.up_row[i]] = gu[i] - c[i];
            }
        }
        for j in 0..self.n {
            b[self.bound_row + j] = hi[j];
            b[self.bound_row + self.n + j] = -lo[j];
        }
        b
    }

    /// Objective vector: `g` (or zero) for d, `penalty` for every slack.
    fn linear_cost(&self, g: Option<&[f64]>, penalty: f64) -> Vec<f64> {
        let mut q = vec![penalty; self.nz];
        match g {
            Some(g) => q[..self.n].copy_from_slice(g),
            None => q[..self.n].fill(0.0),
        }
        q
    }

    /// P over z from the convexified Hessian over d (optionally scaled).
    fn quad(&self, h: &Csc, scale: f64) -> Csc {
        let mut colptr = h.colptr.clone();
        let last = *colptr.last().unwrap_or(&0);
        colptr.resize(self.nz + 1, last);
        Csc {
            nrows: self.nz,
            ncols: self.nz,
            colptr,
            rowidx: h.rowidx.clone(),
            values: h.values.iter().map(|v| v * scale).collect(),
        }
    }

    /// The active set a QP solution shows: bounds (not trust-region sides) and
    /// inequality sides with a positive multiplier.
    fn active_set(&self, y: &[f64], lo: &[f64], hi: &[f64], xl: &[f64], xu: &[f64], x: &[f64]) -> ActiveSet {
        let n = self.n;
        let ymax = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = 1e-6 * (1.0 + ymax);
        let var = (0..n)
            .map(|j| {
                if xl[j] == xu[j] {
                    -1
                } else if y[self.bound_row + j] > tol && hi[j] == xu[j] - x[j] {
                    1
                } else if y[self.bound_row + n + j] > tol && lo[j] == xl[j] - x[j] {
                    -1
                } else {
                    0
                }
            })
            .collect();
        let row = (0..self.eq_row.len())
            .map(|i| {
                if self.eq_row[i] != NONE {
                    2
                } else if self.lo_row[i] != NONE && y[self.lo_row[i]] > tol {
                    -1
                } else if self.up_row[i] != NONE && y[self.up_row[i]] > tol {
                    1
                } else {
                    0
                }
            })
            .collect();
        ActiveSet { var, row }
    }

    /// Constraint multipliers from the QP duals.
    fn multipliers(&self, y: &[f64], m: usize) -> Vec<f64> {
        (0..m)
            .map(|i| {
                let mut l = 0.0;
                if self.eq_row[i] != NONE {
                    l += y[self.eq_row[i]];
                }
                if self.lo_row[i] != NONE {
                    l -= y[self.lo_row[i]];
                }
                if self.up_row[i] != NONE {
                    l += y[self.up_row[i]];
                }
                l
            })
            .collect()
    }
}

/// ℓ1 violation of g_L ≤ c ≤ g_U, and its max norm.
pub(crate) fn violation(c: &[f64], gl: &[f64], gu: &[f64]) -> (f64, f64) {
    let (mut l1, mut inf) = (0.0f64, 0.0f64);
    for i in 0..c.len() {
        let v = (gl[i] - c[i]).max(c[i] - gu[i]).max(0.0);
        l1 += v;
        inf = inf.max(v);
    }
    (l1, inf)
}

/// Current-iterate data.
struct Point {
    x: Vec<f64>,
    f: f64,
    c: Vec<f64>,
}

fn eval_point<P: Nlp>(nlp: &P, x: Vec<f64>) -> Result<Point, EvalError> {
    let f = nlp.objective(&x)?;
    if !f.is_finite() {
        return Err(EvalError(format!("objective = {f}")));
    }
    let mut c = vec![0.0; nlp.m()];
    nlp.constraints(&x, &mut c)?;
    finite("constraint", &c)?;
    Ok(Point { x, f, c })
}

/// Whether `SQP_DEBUG` is set: the solver then prints to standard error why Newton
/// attempts are given up, the reductions of every QP trial step and the largest dual
/// residuals (read once per process).
pub(crate) fn debug_enabled() -> bool {
    static DEBUG: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DEBUG.get_or_init(|| std::env::var_os("SQP_DEBUG").is_some())
}

/// KKT errors at x for multipliers λ: (scaled dual infeasibility, scaled complementarity,
/// bound multipliers).
#[allow(clippy::too_many_arguments)]
fn kkt_errors(
    n: usize,
    grad: &[f64],
    jac: &Csc,
    lambda: &[f64],
    x: &[f64],
    c: &[f64],
    xl: &[f64],
    xu: &[f64],
    gl: &[f64],
    gu: &[f64],
) -> (f64, f64, Vec<f64>) {
    let mut r = grad.to_vec();
    jac.tmul_add(lambda, &mut r);
    let mut z = vec![0.0; n];
    let mut dual: f64 = 0.0;
    let mut compl: f64 = 0.0;
    for j in 0..n {
        // A residual pointing out of a near bound is that bound's multiplier; the
        // complementarity z·gap then measures it. The interior-point QP leaves such
        // variables ~1e-7 inside their bounds, so an activity threshold would call them
        // dual infeasible for ever (measured: a cycle at 3e-6 on the reaching problem).
        let gap_lo = x[j] - xl[j];
        let gap_hi = xu[j] - x[j];
        let zj = if r[j] > 0.0 && gap_lo < 1.0 || r[j] < 0.0 && gap_hi < 1.0 { r[j] } else { 0.0 };
        z[j] = zj;
        dual = dual.max((r[j] - zj).abs());
        if zj > 0.0 {
            compl = compl.max(zj * gap_lo);
        } else if zj < 0.0 {
            compl = compl.max(-zj * gap_hi);
        }
    }
    for i in 0..c.len() {
        if gl[i] == gu[i] {
            continue;
        }
        // λ > 0 pushes against the upper side, λ < 0 against the lower side
        let gap = if lambda[i] > 0.0 { gu[i] - c[i] } else { c[i] - gl[i] };
        if gap.is_finite() {
            compl = compl.max((lambda[i] * gap).abs());
        } else if lambda[i] != 0.0 {
            compl = compl.max(lambda[i].abs());
        }
    }
    if debug_enabled() {
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|a, b| (r[*b] - z[*b]).abs().total_cmp(&(r[*a] - z[*a]).abs()));
        let top: Vec<String> = idx
            .iter()
            .take(5)
            .map(|&j| format!("{j}:{:.2e}(x {:.3e} [{:.2e},{:.2e}])", r[j] - z[j], x[j], xl[j], xu[j]))
            .collect();
        eprintln!("  dual residual top: {}", top.join(" "));
    }
    let s_max = 100.0;
    let norm1 = lambda.iter().map(|v| v.abs()).sum::<f64>() + z.iter().map(|v| v.abs()).sum::<f64>();
    let s_d = (norm1 / ((n + lambda.len()).max(1) as f64)).max(s_max) / s_max;
    (dual / s_d, compl / s_d, z)
}

impl Sqp<ClarabelQp> {
    /// A solver with these settings and clarabel for the subproblems.
    pub fn new(settings: SqpSettings) -> Self {
        Self { settings, qp: ClarabelQp::default() }
    }
}

impl<Q: QpSolver> Sqp<Q> {
    /// Solve `nlp` from `x0` (projected into the bounds), reporting to `obs`.
    pub fn solve<P: Nlp>(&mut self, nlp: &P, x0: &[f64], obs: &mut dyn Observer) -> SqpResult {
        self.solve_warm(nlp, x0, None, obs)
    }

    /// [`Sqp::solve`] with initial constraint multipliers (e.g. the previous stage's of a
    /// continuation, whose constraints are the same): the first Hessian then carries the
    /// constraint curvature and the penalty starts above ‖λ‖∞.
    pub fn solve_warm<P: Nlp>(
        &mut self,
        nlp: &P,
        x0: &[f64],
        lambda0: Option<&[f64]>,
        obs: &mut dyn Observer,
    ) -> SqpResult {
        let lambda0 = lambda0.filter(|l| l.len() == nlp.m() && l.iter().all(|v| v.is_finite()));
        // the observer's last word is about the caller's problem (the iterations it saw
        // were of the scaled one)
        let r = self.solve_scaled_or_not(nlp, x0, lambda0, obs);
        obs.on_finish(&r);
        r
    }

    fn solve_scaled_or_not<P: Nlp>(
        &mut self,
        nlp: &P,
        x0: &[f64],
        lambda0: Option<&[f64]>,
        obs: &mut dyn Observer,
    ) -> SqpResult {
        if !self.settings.gradient_scaling {
            return self.solve_unscaled(nlp, x0, lambda0.map(|l| l.to_vec()), obs);
        }
        match GradientScaled::new(nlp, x0, self.settings.scaling_max_gradient) {
            Ok(scaled) => {
                // λ̃ = λ·s_f/s_c in the scaled problem
                let l0 = lambda0.map(|l| l.iter().zip(&scaled.sc).map(|(l, sc)| l * scaled.sf / sc).collect());
                let mut r = self.solve_unscaled(&scaled, x0, l0, obs);
                // back to the original problem: λ = λ̃·s_c/s_f, z = z̃/s_f
                for (l, sc) in r.lambda.iter_mut().zip(&scaled.sc) {
                    *l *= sc / scaled.sf;
                }
                r.z_bounds.iter_mut().for_each(|z| *z /= scaled.sf);
                r.objective = nlp.objective(&r.x).unwrap_or(f64::NAN);
                // report the violation of the caller's problem (termination used the scaled one)
                let mut c = vec![0.0; nlp.m()];
                if nlp.constraints(&r.x, &mut c).is_ok() {
                    let b = nlp.bounds();
                    r.stats.primal_infeasibility = violation(&c, b.g_lower, b.g_upper).1;
                }
                r
            }
            // evaluation failed at x0: let the unscaled solve report it as a status
            Err(_) => self.solve_unscaled(nlp, x0, None, obs),
        }
    }

    /// One feasibility restoration from `pt`, with its work counted in `stats`.
    fn restore<P: Nlp>(&mut self, nlp: &P, pt: &Point, stats: &mut SqpStats) -> Option<crate::restoration::Restored> {
        let t = Instant::now();
        let r = crate::restoration::restore(
            nlp,
            &mut self.qp,
            &pt.x,
            &pt.c,
            0.1 * self.settings.tol_primal,
            self.settings.restoration_max_iter,
        )
        .ok();
        stats.time_qp_solve += t.elapsed().as_secs_f64();
        stats.restorations += 1;
        if let Some(r) = &r {
            stats.qp_solves += r.qp_solves;
            stats.qp_iterations += r.qp_iterations;
            stats.restoration_iterations += r.iterations;
        }
        r
    }

    /// Exactness needs only ν > ‖λ‖∞; a much larger ν makes the elastic QP badly
    /// conditioned near the solution, so it comes down once the point is feasible.
    fn lower_penalty(&self, penalty: &mut f64, pt: &Point, lambda: &[f64], gl: &[f64], gu: &[f64]) {
        let set = &self.settings;
        if set.penalty_decrease && violation(&pt.c, gl, gu).1 <= set.tol_primal {
            let lmax = lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()));
            *penalty = penalty.min((2.0 * lmax).max(set.penalty_floor));
        }
    }

    fn solve_unscaled<P: Nlp>(
        &mut self,
        nlp: &P,
        x0: &[f64],
        lambda0: Option<Vec<f64>>,
        obs: &mut dyn Observer,
    ) -> SqpResult {
        let start = Instant::now();
        let set = self.settings.clone();
        let (n, m) = (nlp.n(), nlp.m());
        let b = nlp.bounds();
        let (xl, xu, gl, gu) = (b.x_lower.to_vec(), b.x_upper.to_vec(), b.g_lower.to_vec(), b.g_upper.to_vec());
        let mut stats = SqpStats::default();
        let fail = |x: Vec<f64>, status: SqpStatus, stats: SqpStats| SqpResult {
            lambda: vec![0.0; m],
            z_bounds: vec![0.0; x.len()],
            objective: f64::NAN,
            x,
            status,
            stats,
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
            return fail(x0.to_vec(), SqpStatus::EvaluationError(msg), stats);
        }
        if let Some(j) = (0..n).find(|&j| xl[j].is_nan() || xu[j].is_nan() || xl[j] > xu[j]) {
            let msg = format!("variable {j} has bounds [{}, {}]", xl[j], xu[j]);
            return fail(x0.to_vec(), SqpStatus::EvaluationError(msg), stats);
        }
        let x: Vec<f64> = (0..n).map(|j| x0[j].clamp(xl[j], xu[j])).collect();
        let scale: Vec<f64> = match &set.variable_scale {
            Some(s) if s.len() == n => s.clone(),
            _ => x.iter().map(|v| v.abs().max(1.0)).collect(),
        };
        let jpat = nlp.jacobian_pattern().clone();
        let hpat = nlp.hessian_pattern().clone();
        let mut es = ElasticStructure::new(n, &gl, &gu, &jpat);
        let mut convex = Convexifier::new(&hpat, set.max_block, set.eig_margin);
        let mut jac = Csc {
            nrows: m,
            ncols: n,
            colptr: jpat.col_ptr().to_vec(),
            rowidx: jpat.row_idx().to_vec(),
            values: vec![0.0; jpat.nnz()],
        };
        let mut hvals = vec![0.0; hpat.nnz()];
        let mut hconv = vec![0.0; hpat.nnz()];
        let mut grad = vec![0.0; n];

        let mut pt = match eval_point(nlp, x) {
            Ok(p) => p,
            Err(e) => {
                return fail(x0.to_vec(), SqpStatus::EvaluationError(format!("at the initial point: {}", e.0)), stats)
            }
        };
        if set.restore_at_start && violation(&pt.c, &gl, &gu).1 > set.tol_primal {
            if let Some(r) = self.restore(nlp, &pt, &mut stats) {
                if let Ok(f) = nlp.objective(&r.x) {
                    pt = Point { x: r.x, f, c: r.c };
                }
            }
        }
        let mut lambda = lambda0.unwrap_or_else(|| vec![0.0; m]);
        let mut z_bounds = vec![0.0; n];
        let mut penalty =
            set.penalty_init.max(2.0 * lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()))).min(set.penalty_max);
        let mut radius = set.initial_radius;
        let mut last_step = 0.0;
        let mut last_ratio = f64::NAN;
        let mut status = SqpStatus::IterationLimit;
        let mut soc_used = false;
        let mut null_steps = 0usize;
        let mut restorations = 0usize;
        let (mut it_qps, mut it_qpit, mut it_rej) = (0usize, 0u64, 0usize);
        let mut violation_history: Vec<f64> = Vec::new();
        // objective values of the last acceptable_iter + 1 iterates of the current run of
        // acceptable ones
        let mut acceptable_run: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
        let mut last_raise = 0usize;
        // (objective, ℓ1 violation) of the last accepted iterates, for non-monotone
        // acceptance. Kept across a restoration on purpose: clearing it there took the
        // reaching effort solve (50 nodes) from 279 to 1319 iterations (measured).
        let mut merit_history: std::collections::VecDeque<(f64, f64)> = std::collections::VecDeque::new();
        let mut filter = Filter::new(violation(&pt.c, &gl, &gu).0);
        // Newton-step state: the active set of the current iterate (the first guess of a
        // Newton step's set), the last system, the last Hessian shift, and a back-off
        // after failed attempts.
        let active_of = |p: &Point| ActiveSet::at(&p.x, &xl, &xu, &scale, &p.c, &gl, &gu, ACTIVE_TOL);
        let mut active_now = active_of(&pt);
        let mut newton_cache: Option<NewtonSystem> = None;
        let mut projector = newton::Projector::new(&scale);
        let mut delta_w_last = 0.0;
        let mut prox = 0.0;
        let mut newton_used = false;
        let (mut newton_backoff, mut newton_resume) = (0usize, 0usize);

        for iter in 0..=set.max_iter {
            stats.iterations = iter;
            // --- derivatives at the current point
            let t0 = Instant::now();
            let derivs = nlp
                .gradient(&pt.x, &mut grad)
                .and_then(|_| finite("gradient", &grad))
                .and_then(|_| nlp.jacobian_values(&pt.x, &mut jac.values))
                .and_then(|_| finite("jacobian", &jac.values));
            stats.time_derivatives += t0.elapsed().as_secs_f64();
            if let Err(e) = derivs {
                status = SqpStatus::EvaluationError(format!("derivatives at iteration {iter}: {}", e.0));
                break;
            }
            let (l0, inf_pr) = violation(&pt.c, &gl, &gu);
            violation_history.push(inf_pr);
            penalty = stalled_penalty(&violation_history, &mut last_raise, penalty, &set);
            let (inf_du, compl, z) = kkt_errors(n, &grad, &jac, &lambda, &pt.x, &pt.c, &xl, &xu, &gl, &gu);
            z_bounds = z;
            stats.primal_infeasibility = inf_pr;
            stats.dual_infeasibility = inf_du;
            stats.complementarity = compl;
            stats.penalty = penalty;
            let info = IterInfo {
                iter,
                objective: pt.f,
                primal_inf: inf_pr,
                dual_inf: inf_du,
                penalty,
                radius,
                step: last_step,
                ratio: last_ratio,
                qp_solves: it_qps,
                qp_iterations: it_qpit,
                rejected: it_rej,
                soc: soc_used,
                newton: newton_used,
                time: start.elapsed().as_secs_f64(),
            };
            if obs.on_iter(&info).is_break() {
                status = SqpStatus::Interrupted;
                break;
            }
            if inf_pr <= set.tol_primal && inf_du <= set.tol_dual && compl <= set.tol_compl {
                status = SqpStatus::Converged;
                break;
            }
            if inf_pr <= set.tol_primal && inf_du <= set.acceptable_tol_dual && compl <= set.acceptable_tol_dual {
                acceptable_run.push_back(pt.f);
                if acceptable_run.len() > set.acceptable_iter + 1 {
                    acceptable_run.pop_front();
                }
            } else {
                acceptable_run.clear();
            }
            if set.acceptable_iter > 0 && acceptable_run.len() > set.acceptable_iter {
                let change = acceptable_run.iter().map(|f| (f - pt.f).abs()).fold(0.0, f64::max);
                if change <= set.acceptable_obj_change * (1.0 + pt.f.abs()) {
                    status = SqpStatus::Acceptable;
                    break;
                }
            }
            if iter == set.max_iter {
                status = SqpStatus::IterationLimit;
                break;
            }
            if set.max_time_s.is_some_and(|t| start.elapsed().as_secs_f64() > t) {
                status = SqpStatus::TimeLimit;
                break;
            }
            if set.nonmonotone_memory > 0 {
                merit_history.push_back((pt.f, l0));
                while merit_history.len() > set.nonmonotone_memory {
                    merit_history.pop_front();
                }
            }
            // --- a Newton step with the current active set
            newton_used = false;
            // whether `hvals` holds the exact Hessian at (x, λ) (the QP path then reuses it)
            let mut exact_hessian_ready = false;
            if set.newton_steps && inf_pr <= set.newton_max_violation && iter >= newton_resume {
                let t0 = Instant::now();
                let hess = nlp.hessian_values(&pt.x, 1.0, &lambda, &mut hvals).and_then(|_| finite("hessian", &hvals));
                stats.time_derivatives += t0.elapsed().as_secs_f64();
                exact_hessian_ready = hess.is_ok();
                if exact_hessian_ready {
                    let it = newton::Iterate { x: &pt.x, f: pt.f, c: &pt.c, grad: &grad, jac: &jac, hvals: &hvals };
                    let bounds =
                        newton::Bounds { xl: &xl, xu: &xu, gl: &gl, gu: &gu, scale: &scale, hpat: &hpat, jpat: &jpat };
                    let mut counters = newton::Counters::default();
                    let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
                    let r = newton::newton_iteration(
                        &mut newton_cache,
                        active_now.clone(),
                        &it,
                        &bounds,
                        penalty,
                        set.penalty_max,
                        &mut delta_w_last,
                        &mut prox,
                        &mut eval,
                        &mut counters,
                    );
                    stats.factorisations += counters.factorisations;
                    stats.time_kkt += counters.time_kkt;
                    stats.time_functions += counters.time_functions;
                    match r {
                        Ok(acc) => {
                            penalty = acc.penalty;
                            pt = Point { x: acc.x, f: acc.f, c: acc.c };
                            // the multipliers move as far as the primal step (IPOPT's
                            // alpha_for_y = primal): the full step's λ belongs to a point
                            // the line search did not reach (measured: dual infeasibility
                            // 1e-3 instead of 1e-4 after a step of α = 1/8)
                            if !acc.unsettled {
                                for (l, ln) in lambda.iter_mut().zip(&acc.lambda) {
                                    *l += acc.alpha * (ln - *l);
                                }
                            }
                            self.lower_penalty(&mut penalty, &pt, &lambda, &gl, &gu);
                            (last_step, last_ratio) = (acc.step, acc.alpha);
                            // a later QP step starts from a radius the Newton steps have shown to work
                            radius = radius.max(2.0 * acc.step).min(set.max_radius);
                            (it_qps, it_qpit, it_rej) = (0, 0, 0);
                            soc_used = acc.soc;
                            newton_used = true;
                            newton_backoff = 0;
                            if acc.unsettled {
                                // a QP step next: it re-estimates the active set
                                newton_resume = iter + 2;
                            }
                            null_steps = 0;
                            stats.accepted_steps += 1;
                            stats.newton_steps += 1;
                            active_now = active_of(&pt);
                            continue;
                        }
                        Err(why) => {
                            if debug_enabled() {
                                eprintln!("Newton step at iteration {iter} given up: {why}");
                            }
                            stats.newton_fallbacks += 1;
                            // back off: an attempt costs a few factorisations, and far from a
                            // solution the active set changes from one iteration to the next.
                            // While the proximal shift is below PROX_MAX_RETRY the next attempt
                            // comes at the next iteration. (A failed attempt no longer raises
                            // the shift — only unsettled steps do — so this retries unchanged
                            // settings; the measured runs had it, doubling was not re-measured.)
                            newton_backoff =
                                if prox < newton::PROX_MAX_RETRY { 1 } else { (2 * newton_backoff).clamp(1, 64) };
                            newton_resume = iter + newton_backoff;
                        }
                    }
                }
            }
            // Hessian of the Lagrangian, made PSD: by the problem's own element-wise
            // clipping where it offers one, else by the solver's per-component clipping.
            let t0 = Instant::now();
            let h = match nlp.convex_hessian_values(&pt.x, 1.0, &lambda, set.eig_margin, &mut hconv) {
                Some(Ok(())) => {
                    stats.time_derivatives += t0.elapsed().as_secs_f64();
                    Csc {
                        nrows: n,
                        ncols: n,
                        colptr: hpat.col_ptr().to_vec(),
                        rowidx: hpat.row_idx().to_vec(),
                        values: hconv.clone(),
                    }
                }
                Some(Err(e)) => {
                    status = SqpStatus::EvaluationError(format!("Hessian at iteration {iter}: {}", e.0));
                    break;
                }
                None => {
                    if let Err(e) = if exact_hessian_ready {
                        Ok(())
                    } else {
                        nlp.hessian_values(&pt.x, 1.0, &lambda, &mut hvals).and_then(|_| finite("hessian", &hvals))
                    } {
                        status = SqpStatus::EvaluationError(format!("Hessian at iteration {iter}: {}", e.0));
                        break;
                    }
                    stats.time_derivatives += t0.elapsed().as_secs_f64();
                    let tc = Instant::now();
                    let h = convex.apply(&hvals);
                    stats.time_convexify += tc.elapsed().as_secs_f64();
                    h
                }
            };
            es.set_jacobian(&jac.values);
            let p_full = es.quad(&h, 1.0);
            let p_zero = es.quad(&h, 0.0);
            (it_qps, it_qpit, it_rej) = (0, 0, 0);
            soc_used = false;

            // --- inner loop: find an acceptable step, shrinking the trust region
            let accepted = loop {
                if radius < set.min_radius {
                    break Err(SqpStatus::StepFailed);
                }
                let lo: Vec<f64> = (0..n).map(|j| (xl[j] - pt.x[j]).max(-radius * scale[j]).min(0.0)).collect();
                let hi: Vec<f64> = (0..n).map(|j| (xu[j] - pt.x[j]).min(radius * scale[j]).max(0.0)).collect();
                let ta = Instant::now();
                let rhs = es.rhs(&pt.c, &gl, &gu, &lo, &hi);
                stats.time_qp_assembly += ta.elapsed().as_secs_f64();
                let mut solve = |p: &Csc, q: &[f64], b: &[f64], stats: &mut SqpStats| -> Result<QpSolution, QpError> {
                    let ts = Instant::now();
                    let r = self.qp.solve(&Qp { p, q, a: &es.a, b, n_eq: es.n_eq });
                    stats.time_qp_solve += ts.elapsed().as_secs_f64();
                    stats.qp_solves += 1;
                    it_qps += 1;
                    if let Ok(s) = &r {
                        stats.qp_iterations += s.iterations as u64;
                        it_qpit += s.iterations as u64;
                    }
                    r
                };
                let lin_viol = |d: &[f64]| {
                    let mut cl = pt.c.clone();
                    jac.mul_add(d, &mut cl);
                    violation(&cl, &gl, &gu).0
                };
                let q = es.linear_cost(Some(&grad), penalty);
                let mut sol = match solve(&p_full, &q, &rhs, &mut stats) {
                    Ok(s) => s,
                    Err(e) => {
                        radius *= 0.25;
                        if radius < set.min_radius {
                            break Err(SqpStatus::QpFailed(e.to_string()));
                        }
                        continue;
                    }
                };
                let mut ld = lin_viol(&sol.z[..n]);
                // --- penalty steering
                // The feasibility LP decides two things: whether ν must rise (the step
                // achieves less than 10 % of the LP's linearised decrease l0 − l∞) and
                // whether x is an infeasible stationary point (l0 − l∞ ≈ 0). A step that
                // already removes 10 % of l0 settles both, since l0 − l∞ ≤ l0: the LP
                // cannot change the outcome and is skipped.
                if ld > 1e-9 * (1.0 + l0) && l0 - ld < 0.1 * l0 {
                    let feas = solve(&p_zero, &es.linear_cost(None, 1.0), &rhs, &mut stats);
                    if let Ok(fs) = feas {
                        let l_inf = lin_viol(&fs.z[..n]);
                        let fstep = (0..n).map(|j| fs.z[j].abs() / scale[j]).fold(0.0, f64::max);
                        if l0 > set.tol_primal && l0 - l_inf <= 1e-10 * (1.0 + l0) && fstep < 0.99 * radius {
                            break Err(SqpStatus::Infeasible);
                        }
                        let mut tries = 0;
                        while l0 - ld < 0.1 * (l0 - l_inf) && penalty < set.penalty_max && tries < 8 {
                            penalty = (penalty * 10.0).min(set.penalty_max);
                            tries += 1;
                            let q = es.linear_cost(Some(&grad), penalty);
                            match solve(&p_full, &q, &rhs, &mut stats) {
                                Ok(s) => {
                                    sol = s;
                                    ld = lin_viol(&sol.z[..n]);
                                }
                                Err(_) => break,
                            }
                        }
                    }
                }
                // The interior-point QP meets the bounds only to its tolerance: take the step
                // that is actually made (projected into the bounds) and predict with it, else
                // near a solution with active bounds the prediction counts ∇f_j·1e-9 terms
                // the trial point cannot realise and good steps are rejected (measured).
                let d: Vec<f64> = (0..n).map(|j| (pt.x[j] + sol.z[j]).clamp(xl[j], xu[j]) - pt.x[j]).collect();
                let ld = lin_viol(&d);
                let model_obj = grad.iter().zip(&d).map(|(g, d)| g * d).sum::<f64>() + 0.5 * h.quad_upper(&d);
                // pred ≥ ½ ν (l0 − ld): raise ν if needed (no new QP: d stays a valid step)
                if l0 - ld > 1e-12 * (1.0 + l0) {
                    let need = model_obj / (0.5 * (l0 - ld));
                    if need > penalty {
                        penalty = need.min(set.penalty_max);
                    }
                }
                let pred = -model_obj + penalty * (l0 - ld);
                let step = (0..n).map(|j| d[j].abs() / scale[j]).fold(0.0, f64::max);
                let phi0 = pt.f + penalty * l0;
                let negligible = pred <= 1e-14 * (1.0 + phi0.abs()) || step == 0.0;
                if negligible && step == 0.0 {
                    // x is stationary for the model: keep it and take the QP's
                    // multipliers (the KKT test decides); twice in a row is a stall.
                    if null_steps >= 1 {
                        break Err(SqpStatus::StepFailed);
                    }
                    null_steps += 1;
                    break Ok((
                        pt_trial(&pt),
                        es.multipliers(&sol.y, m),
                        0.0,
                        0.0,
                        es.active_set(&sol.y, &lo, &hi, &xl, &xu, &pt.x),
                    ));
                }
                // --- trial point
                let tf = Instant::now();
                let x_new: Vec<f64> = (0..n).map(|j| pt.x[j] + d[j]).collect();
                let trial = eval_point(nlp, x_new);
                stats.time_functions += tf.elapsed().as_secs_f64();
                // Both reductions are shifted by the rounding level of φ, so that near a
                // solution, where they are at roundoff, the ratio tends to 1 instead of
                // noise (Conn, Gould & Toint 2000, §17.4.2).
                let noise = 1e-13 * (1.0 + phi0.abs());
                let ratio_of = |phi: f64| (phi0 - phi + noise) / (pred + noise);
                // ℓ1 violation and merit value of the trial point (None: not evaluated)
                let l1_trial = trial.as_ref().ok().map(|tp| violation(&tp.c, &gl, &gu).0);
                let phi_trial = trial.as_ref().ok().zip(l1_trial).map(|(tp, l1)| tp.f + penalty * l1);
                let ratio = phi_trial.map_or(f64::NEG_INFINITY, ratio_of);
                if debug_enabled() {
                    if let (Ok(tp), Some(l1)) = (&trial, l1_trial) {
                        eprintln!(
                            "QP step {iter}: pred_f {:.3e} pred_c {:.3e} (l0 {:.3e} ld {:.3e}) ared_f {:.3e} ared_c {:.3e} (l1 {:.3e}) step {:.2e}",
                            -model_obj,
                            penalty * (l0 - ld),
                            l0,
                            ld,
                            pt.f - tp.f,
                            penalty * (l0 - l1),
                            l1,
                            step
                        );
                    }
                }
                // A step whose predicted decrease is at roundoff level is taken when it does
                // not increase the merit function beyond roundoff (it refines the multipliers).
                let roundoff_ok = negligible && phi_trial.is_some_and(|phi| phi <= phi0 + 1e-12 * (1.0 + phi0.abs()));
                if negligible && !roundoff_ok && null_steps >= 1 {
                    break Err(SqpStatus::StepFailed);
                }
                // --- second-order correction (Maratos effect): re-linearise the constraints
                // at the trial point, keep the model of the objective; repeated from the
                // corrected point (up to `max_second_order_corrections`) while each
                // correction at least halves the violation.
                let mut second_order_correction = |stats: &mut SqpStats| {
                    let (Ok(tp), Some(l1)) = (&trial, l1_trial) else {
                        return None;
                    };
                    let mut base_c = tp.c.clone();
                    let mut base_s = d.clone();
                    let mut base_l1 = l1;
                    for _ in 0..set.max_second_order_corrections {
                        let mut c_soc = base_c.clone();
                        let mut js = vec![0.0; m];
                        jac.mul_add(&base_s, &mut js);
                        for i in 0..m {
                            c_soc[i] -= js[i];
                        }
                        let rhs_soc = es.rhs(&c_soc, &gl, &gu, &lo, &hi);
                        stats.soc_tries += 1;
                        let Ok(s2) = solve(&p_full, &es.linear_cost(Some(&grad), penalty), &rhs_soc, stats) else {
                            return None;
                        };
                        let s2d: Vec<f64> = (0..n).map(|j| (pt.x[j] + s2.z[j]).clamp(xl[j], xu[j]) - pt.x[j]).collect();
                        let x2: Vec<f64> = (0..n).map(|j| pt.x[j] + s2d[j]).collect();
                        let Ok(tp2) = eval_point(nlp, x2) else {
                            return None;
                        };
                        let l1_2 = violation(&tp2.c, &gl, &gu).0;
                        let r2 = ratio_of(tp2.f + penalty * l1_2);
                        if r2 >= 1e-8 {
                            let step2 = (0..n).map(|j| s2d[j].abs() / scale[j]).fold(0.0, f64::max);
                            let act = es.active_set(&s2.y, &lo, &hi, &xl, &xu, &pt.x);
                            return Some((tp2, es.multipliers(&s2.y, m), step2, r2, act));
                        }
                        if l1_2 > 0.5 * base_l1 {
                            return None;
                        }
                        (base_c, base_s, base_l1) = (tp2.c, s2d, l1_2);
                    }
                    None
                };
                let plain_ok = ratio >= 1e-8 || roundoff_ok;
                if set.projection
                    && inf_pr <= set.projection_max_violation
                    && !plain_ok
                    && !negligible
                    && l1_trial.is_some_and(|l1| l1 > l0)
                {
                    if let Ok(tp) = &trial {
                        let mut counters = newton::Counters::default();
                        let mut eval = |x: Vec<f64>| eval_point(nlp, x).ok().map(|p| (p.f, p.c));
                        let projected = projector.project(
                            tp.x.clone(),
                            tp.c.clone(),
                            &jac,
                            &jpat,
                            (&xl, &xu, &gl, &gu),
                            3,
                            &mut eval,
                            &mut counters,
                        );
                        stats.factorisations += counters.factorisations;
                        stats.time_kkt += counters.time_kkt;
                        stats.time_functions += counters.time_functions;
                        if let Some((xp, fp, cp)) = projected {
                            let rp = ratio_of(fp + penalty * violation(&cp, &gl, &gu).0);
                            if rp >= 1e-8 {
                                stats.projections += 1;
                                null_steps = 0;
                                radius = update_radius(radius, rp, step, &set);
                                let act = es.active_set(&sol.y, &lo, &hi, &xl, &xu, &pt.x);
                                break Ok((Point { x: xp, f: fp, c: cp }, es.multipliers(&sol.y, m), step, rp, act));
                            }
                        }
                    }
                }
                // At a feasible point, a step rejected because its violation grew
                // (second-order constraint error) is corrected before the non-monotone and
                // filter tests may take it as it is: near a solution on a strongly curved
                // constraint, taking such steps cycles between two points at radii of
                // ~5e-6 (measured on the gait stage 1 from the Winter guess: dual
                // infeasibility stuck at 2e-5). Farther out the non-monotone and filter
                // tests come first: correcting there too took the same stage from
                // objective 0.56 to 0.83 at iteration 98 (1.8 instead of 1.1 QPs per
                // iteration).
                let soc_first = set.second_order_correction
                    && inf_pr <= set.tol_primal
                    && !plain_ok
                    && !negligible
                    && l1_trial.is_some_and(|l1| l1 > l0);
                let mut corrected = if soc_first { second_order_correction(&mut stats) } else { None };
                if corrected.is_none() {
                    // --- the monotone test, else the non-monotone one against the worst merit
                    // value of the last iterates (the current one among them)
                    let nonmonotone = !negligible
                        && phi_trial.is_some_and(|phi| {
                            let phi_ref = merit_history.iter().map(|&(f, l)| f + penalty * l).fold(phi0, f64::max);
                            phi_ref > phi0 && (phi_ref - phi + noise) / (phi_ref - phi0 + pred + noise) >= 0.1
                        });
                    // --- the filter test (Wächter & Biegler 2006), when the merit tests fail
                    let filter_kind = if set.filter && !negligible && !(plain_ok || nonmonotone) {
                        trial
                            .as_ref()
                            .ok()
                            .zip(l1_trial)
                            .and_then(|(tp, l1)| filter.accepts(pt.f, l0, tp.f, l1, -model_obj))
                    } else {
                        None
                    };
                    if plain_ok || nonmonotone || filter_kind.is_some() {
                        if let Some(kind) = filter_kind {
                            null_steps = 0;
                            stats.filter_steps += 1;
                            let tp = trial.as_ref().expect("the filter accepts evaluated points only");
                            let f_ratio = (pt.f - tp.f) / (-model_obj).max(1e-300);
                            if kind == StepKind::Feasibility {
                                filter.add(pt.f, l0);
                            }
                            // The radius follows the objective's ratio after objective-type steps
                            // and stays after feasibility-type ones. Measured: letting it follow
                            // the objective's ratio after both took the reaching solves from
                            // 166–481 to 120–343 iterations, but the gait demo's effort stage 1
                            // then ended at a violation of 3e-2 instead of 2.5e-4 (larger radii,
                            // larger constraint errors), too high to hand on to stage 2.
                            let r = if kind == StepKind::Objective { f_ratio } else { 0.1 };
                            radius = update_radius(radius, r, step, &set);
                        } else if plain_ok {
                            null_steps = usize::from(negligible);
                            radius = update_radius(radius, ratio, step, &set);
                        } else {
                            // the radius stays: the step is taken, but the model was poor
                            null_steps = 0;
                            stats.nonmonotone_steps += 1;
                        }
                        let tp = trial.expect("a ratio or merit test passed only for evaluated points");
                        let act = es.active_set(&sol.y, &lo, &hi, &xl, &xu, &pt.x);
                        break Ok((tp, es.multipliers(&sol.y, m), step, ratio, act));
                    }
                    if set.second_order_correction && !soc_first {
                        corrected = second_order_correction(&mut stats);
                    }
                }
                if let Some((tp2, lam2, step2, r2, act)) = corrected {
                    soc_used = true;
                    null_steps = 0;
                    radius = update_radius(radius, r2, step.max(step2), &set);
                    break Ok((tp2, lam2, step2, r2, act));
                }
                // --- backtracking along the rejected step (function evaluations only)
                if !negligible {
                    let gd: f64 = grad.iter().zip(&d).map(|(g, d)| g * d).sum();
                    let half_dhd = model_obj - gd;
                    let mut alpha = 1.0;
                    let mut found = None;
                    for _ in 0..set.backtracking_trials {
                        alpha *= 0.5;
                        let da: Vec<f64> = d.iter().map(|v| alpha * v).collect();
                        let pred_a = -(alpha * gd + alpha * alpha * half_dhd) + penalty * (l0 - lin_viol(&da));
                        if pred_a <= 0.0 {
                            break;
                        }
                        let tf = Instant::now();
                        let trial_a = eval_point(nlp, (0..n).map(|j| pt.x[j] + da[j]).collect());
                        stats.time_functions += tf.elapsed().as_secs_f64();
                        let Ok(tp) = trial_a else { continue };
                        let phi_a = tp.f + penalty * violation(&tp.c, &gl, &gu).0;
                        let ratio_a = (phi0 - phi_a + noise) / (pred_a + noise);
                        if ratio_a >= 1e-8 {
                            found = Some((tp, ratio_a));
                            break;
                        }
                    }
                    if let Some((tp, ratio_a)) = found {
                        null_steps = 0;
                        stats.backtracking_steps += 1;
                        let step_a = alpha * step;
                        radius = update_radius(step_a, ratio_a, step_a, &set);
                        let act = es.active_set(&sol.y, &lo, &hi, &xl, &xu, &pt.x);
                        let lam_qp = es.multipliers(&sol.y, m);
                        let lam: Vec<f64> = lambda.iter().zip(&lam_qp).map(|(l, q)| l + alpha * (q - l)).collect();
                        break Ok((tp, lam, step_a, ratio_a, act));
                    }
                }
                it_rej += 1;
                radius = set.radius_shrink_factor * step.min(radius);
            };
            match accepted {
                Ok((tp, lam, step, ratio, act)) => {
                    pt = tp;
                    lambda = lam;
                    self.lower_penalty(&mut penalty, &pt, &lambda, &gl, &gu);
                    // the QP's multipliers say which bounds hold the step
                    active_now = act;
                    last_step = step;
                    last_ratio = ratio;
                    stats.accepted_steps += 1;
                }
                Err(s) => {
                    // A stall while infeasible: restore feasibility with Levenberg–Marquardt
                    // on ½‖violation‖², then resume from the restored point.
                    let (l1, linf) = violation(&pt.c, &gl, &gu);
                    if linf > set.tol_primal && restorations < set.max_restorations {
                        restorations += 1;
                        if let Some(r) = self.restore(nlp, &pt, &mut stats) {
                            let (l1n, _) = violation(&r.c, &gl, &gu);
                            if l1n < 0.5 * l1 {
                                if let Ok(f) = nlp.objective(&r.x) {
                                    pt = Point { x: r.x, f, c: r.c };
                                    lambda.fill(0.0);
                                    penalty = set.penalty_init;
                                    radius = set.initial_radius;
                                    (last_step, last_ratio) = (0.0, f64::NAN);
                                    null_steps = 0;
                                    active_now = active_of(&pt);
                                    continue;
                                }
                            }
                        }
                    }
                    status = s;
                    break;
                }
            }
        }
        stats.time_total = start.elapsed().as_secs_f64();
        stats.penalty = penalty;
        stats.final_radius = radius;
        SqpResult { objective: pt.f, x: pt.x, lambda, z_bounds, status, stats }
    }
}

/// An NLP with its objective and constraints multiplied by gradient-based factors.
struct GradientScaled<'a, P: Nlp> {
    nlp: &'a P,
    sf: f64,
    sc: Vec<f64>,
    scaled_lower: Vec<f64>,
    scaled_upper: Vec<f64>,
}

impl<'a, P: Nlp> GradientScaled<'a, P> {
    fn new(nlp: &'a P, x0: &[f64], max_grad: f64) -> Result<Self, EvalError> {
        let (n, m) = (nlp.n(), nlp.m());
        let b = nlp.bounds();
        let x: Vec<f64> = (0..n.min(x0.len())).map(|j| x0[j].clamp(b.x_lower[j], b.x_upper[j])).collect();
        if x.len() != n {
            return Err(EvalError("dimension mismatch".into()));
        }
        let mut g = vec![0.0; n];
        nlp.gradient(&x, &mut g)?;
        finite("gradient", &g)?;
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let sf = if gmax > max_grad { max_grad / gmax } else { 1.0 };
        let pat = nlp.jacobian_pattern();
        let mut jv = vec![0.0; pat.nnz()];
        nlp.jacobian_values(&x, &mut jv)?;
        finite("jacobian", &jv)?;
        let mut rmax = vec![0.0f64; m];
        for (k, i) in pat.row_idx().iter().enumerate() {
            rmax[*i] = rmax[*i].max(jv[k].abs());
        }
        let sc: Vec<f64> = rmax.iter().map(|&r| if r > max_grad { max_grad / r } else { 1.0 }).collect();
        let scaled_lower = b.g_lower.iter().zip(&sc).map(|(l, s)| l * s).collect();
        let scaled_upper = b.g_upper.iter().zip(&sc).map(|(u, s)| u * s).collect();
        Ok(Self { nlp, sf, sc, scaled_lower, scaled_upper })
    }
}

impl<P: Nlp> Nlp for GradientScaled<'_, P> {
    fn n(&self) -> usize {
        self.nlp.n()
    }
    fn m(&self) -> usize {
        self.nlp.m()
    }
    fn bounds(&self) -> crate::nlp::NlpBounds<'_> {
        let b = self.nlp.bounds();
        crate::nlp::NlpBounds {
            x_lower: b.x_lower,
            x_upper: b.x_upper,
            g_lower: &self.scaled_lower,
            g_upper: &self.scaled_upper,
        }
    }
    fn jacobian_pattern(&self) -> &Pattern {
        self.nlp.jacobian_pattern()
    }
    fn hessian_pattern(&self) -> &Pattern {
        self.nlp.hessian_pattern()
    }
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(self.nlp.objective(x)? * self.sf)
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.gradient(x, g)?;
        g.iter_mut().for_each(|v| *v *= self.sf);
        Ok(())
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.constraints(x, c)?;
        c.iter_mut().zip(&self.sc).for_each(|(v, s)| *v *= s);
        Ok(())
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.jacobian_values(x, v)?;
        for (val, i) in v.iter_mut().zip(self.nlp.jacobian_pattern().row_idx()) {
            *val *= self.sc[*i];
        }
        Ok(())
    }
    fn hessian_values(&self, x: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        let l: Vec<f64> = lambda.iter().zip(&self.sc).map(|(l, s)| l * s).collect();
        self.nlp.hessian_values(x, sigma * self.sf, &l, v)
    }
    fn convex_hessian_values(
        &self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: f64,
        v: &mut [f64],
    ) -> Option<Result<(), EvalError>> {
        let l: Vec<f64> = lambda.iter().zip(&self.sc).map(|(l, s)| l * s).collect();
        self.nlp.convex_hessian_values(x, sigma * self.sf, &l, margin, v)
    }
}

/// The penalty after the infeasibility watchdog (see [`SqpSettings::stall_window`]):
/// ×10 when the violation of the last `stall_window` iterations stayed above 90 % of the
/// value before them, at most once per window.
fn stalled_penalty(history: &[f64], last_raise: &mut usize, penalty: f64, set: &SqpSettings) -> f64 {
    let w = set.stall_window;
    let iter = history.len().saturating_sub(1);
    if w == 0 || iter < w || iter < *last_raise + w {
        return penalty;
    }
    let now = history[iter];
    if now <= set.tol_primal {
        return penalty;
    }
    let before = history[iter - w];
    let best = history[iter - w + 1..].iter().copied().fold(f64::INFINITY, f64::min);
    if best > 0.9 * before {
        *last_raise = iter;
        return (penalty * 10.0).min(set.penalty_max);
    }
    penalty
}

/// How the filter accepted a step.
#[derive(Clone, Copy, Debug, PartialEq)]
enum StepKind {
    /// The model predicts enough objective decrease for the violation: an Armijo test on
    /// the objective alone (the filter is not augmented).
    Objective,
    /// Sufficient decrease of the violation or the objective relative to the violation
    /// (the current point enters the filter).
    Feasibility,
}

/// The filter of (ℓ1 violation, objective) pairs, with IPOPT's constants.
struct Filter {
    entries: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
}

impl Filter {
    const GAMMA_THETA: f64 = 1e-5;
    const GAMMA_F: f64 = 1e-5;
    const ETA_F: f64 = 1e-4;
    const S_THETA: f64 = 1.1;
    const S_F: f64 = 2.3;
    const GROWTH: f64 = 10.0;

    fn new(theta0: f64) -> Self {
        Self { entries: Vec::new(), theta_max: 1e4 * theta0.max(1.0), theta_min: 1e-4 * theta0.max(1.0) }
    }

    /// Whether (θ⁺, f⁺) is acceptable from (θ, f) with predicted objective decrease `pred_f`.
    fn accepts(&self, f: f64, theta: f64, f_new: f64, theta_new: f64, pred_f: f64) -> Option<StepKind> {
        // A trust-region step is not a Newton step: bound the growth of the violation
        // per step (measured: with IPOPT's θ_max alone, the reaching metabolic problem
        // cycles through violations from 1e-2 to 4e2).
        let theta_cap = self.theta_max.min((Self::GROWTH * theta).max(self.theta_min));
        // (a NaN violation is never acceptable)
        let within_cap = theta_new <= theta_cap;
        if !within_cap || self.entries.iter().any(|&(t, fj)| theta_new >= t && f_new >= fj) {
            return None;
        }
        let switching = pred_f > 0.0 && pred_f.powf(Self::S_F) > theta.powf(Self::S_THETA);
        if switching && theta <= self.theta_min {
            return (f - f_new >= Self::ETA_F * pred_f).then_some(StepKind::Objective);
        }
        let progress = theta_new <= (1.0 - Self::GAMMA_THETA) * theta || f_new <= f - Self::GAMMA_F * theta;
        progress.then_some(StepKind::Feasibility)
    }

    /// Augment the filter by the current point (with its margins).
    fn add(&mut self, f: f64, theta: f64) {
        let (t, fj) = ((1.0 - Self::GAMMA_THETA) * theta, f - Self::GAMMA_F * theta);
        self.entries.retain(|&(te, fe)| !(te >= t && fe >= fj));
        self.entries.push((t, fj));
    }
}

/// Trust-region update after an accepted step with reduction ratio `ratio`.
fn update_radius(radius: f64, ratio: f64, step: f64, set: &SqpSettings) -> f64 {
    if ratio > set.radius_expand_ratio && step >= 0.8 * radius {
        (set.radius_expand_factor * radius).min(set.max_radius)
    } else if ratio < set.radius_shrink_ratio {
        0.5 * step.max(radius * 0.1)
    } else {
        radius
    }
}

/// A copy of the current point (used when the model predicts no decrease at a tiny radius).
fn pt_trial(p: &Point) -> Point {
    Point { x: p.x.clone(), f: p.f, c: p.c.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_accepts_progress_and_rejects_dominated_points() {
        // θ0 = 1: θ_min = 1e-4, θ_max = 1e4
        let mut f = Filter::new(1.0);
        // nearly feasible with a good objective prediction: an objective step, judged by
        // the objective alone (Armijo), the violation may grow up to the cap
        assert_eq!(f.accepts(1.0, 1e-6, 0.99, 1e-5, 0.01), Some(StepKind::Objective));
        assert_eq!(f.accepts(1.0, 1e-6, 1.0 - 1e-7, 1e-5, 0.01), None, "no sufficient decrease");
        assert_eq!(f.accepts(1.0, 1e-6, 0.99, 2e-4, 0.01), None, "violation above the growth cap");
        // infeasible: less violation is progress, an objective increase is allowed
        assert_eq!(f.accepts(1.0, 0.5, 1.2, 0.4, 0.0), Some(StepKind::Feasibility));
        assert_eq!(f.accepts(1.0, 0.5, 1.2, 0.6, 0.0), None);
        // an entry blocks every point that is worse in both measures
        f.add(1.0, 0.5);
        assert_eq!(f.accepts(0.9, 0.6, 1.1, 0.55, 0.0), None, "dominated by the entry (0.5, 1.0)");
        assert_eq!(f.accepts(0.9, 0.6, 0.95, 0.55, 0.0), Some(StepKind::Feasibility));
        // a dominated entry is dropped when a better one is added
        f.add(0.8, 0.3);
        assert_eq!(f.entries.len(), 1);
    }

    #[test]
    fn watchdog_raises_the_penalty_only_on_a_stall() {
        let set = SqpSettings { stall_window: 3, ..Default::default() };
        let mut last = 0;
        // falling violation: no change
        let falling = [10.0, 5.0, 2.0, 1.0, 0.5];
        assert_eq!(stalled_penalty(&falling, &mut last, 10.0, &set), 10.0);
        // flat for a window: ×10, then not again within the next window
        let mut flat = vec![1.0; 4];
        assert_eq!(stalled_penalty(&flat, &mut last, 10.0, &set), 100.0);
        flat.push(1.0);
        assert_eq!(stalled_penalty(&flat, &mut last, 100.0, &set), 100.0);
        // feasible: no change; off: no change
        let mut last = 0;
        assert_eq!(stalled_penalty(&[1e-9; 5], &mut last, 10.0, &set), 10.0);
        let off = SqpSettings::default();
        assert_eq!(stalled_penalty(&[1.0; 20], &mut last, 10.0, &off), 10.0);
    }
}
