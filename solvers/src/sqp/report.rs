//! What a solve reports: its status, counters and timings, and the per-iteration
//! observer interface.

use std::ops::{AddAssign, ControlFlow};

/// How a solve ended. Every way to stop is a status, never a panic; what failed, where,
/// is in [`SqpResult::message`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SqpStatus {
    /// A KKT point within the tolerances.
    Converged,
    /// Feasible within the tolerance, with dual infeasibility and complementarity within
    /// the acceptable tolerances and the objective unchanged for
    /// [`Termination::acceptable_iter`](super::settings::Termination::acceptable_iter) iterations (IPOPT's "solved to acceptable level").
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
    /// The QP subproblem could not be solved.
    QpFailed,
    /// The problem or its derivatives could not be evaluated at an iterate.
    EvaluationError,
    /// An observer asked to stop.
    Interrupted,
    /// The settings, the starting point's length or the bounds are not valid.
    InvalidInput,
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
            Self::QpFailed => "qp_failed",
            Self::EvaluationError => "evaluation_error",
            Self::Interrupted => "interrupted",
            Self::InvalidInput => "invalid_input",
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

impl std::fmt::Display for SqpStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Counters and timings of a solve. `+=` adds another solve's (the next stage of a
/// continuation); the final-state fields then take the other's values.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct SqpStats {
    /// Major iterations (derivative evaluations).
    pub iterations: usize,
    /// Accepted steps.
    pub accepted_steps: usize,
    /// QP (and LP) subproblems solved.
    pub qp_solves: usize,
    /// Interior-point iterations over all subproblems.
    pub qp_iterations: u64,
    /// Rows of the largest KKT matrix clarabel factorised (the elastic QP's variables and
    /// rows; the same for every QP of a solve).
    pub qp_kkt_dim: usize,
    /// Non-zeros of the factor L of that KKT matrix.
    pub qp_factor_nnz: usize,
    /// QPs solved a second time, with iterative refinement (see [`crate::Refinement`]).
    pub qp_retries: usize,
    /// QPs solved without their elastic slacks (`SqpSettings::tight_qps`), and the
    /// attempts at that which ended in the elastic QP after all.
    pub qp_tight: usize,
    /// See `qp_tight`.
    pub qp_tight_failed: usize,
    /// Interior-point iterations and time of the tight attempts (all of them, the failed
    /// included; also counted in `qp_iterations` and `time_qp_solve`).
    pub qp_tight_iterations: u64,
    /// See `qp_tight_iterations` \[s\].
    pub time_qp_tight: f64,
    /// Feasibility LPs solved for penalty steering (also counted in `qp_solves`), and
    /// those a lower bound on their value showed to be redundant, not solved.
    pub feasibility_lps: usize,
    /// See `feasibility_lps`.
    pub feasibility_lps_skipped: usize,
    /// Second-order corrections tried (each a QP).
    pub soc_tries: usize,
    /// Steps accepted after a second-order correction.
    pub soc_accepted: usize,
    /// Corrections not tried because the last ones failed (see
    /// `SqpSettings::soc_skip_after_failures`).
    pub soc_skipped: usize,
    /// QP steps accepted after backtracking along them (see `backtracking_trials`).
    pub backtracking_steps: usize,
    /// Steps accepted only by the non-monotone test.
    pub nonmonotone_steps: usize,
    /// Steps taken because the filter accepted them (the merit tests did not).
    pub filter_steps: usize,
    /// QP steps accepted after a projection onto the constraints.
    pub projections: usize,
    /// Rejected QP steps taken shortened, each trial point projected when it did not
    /// pass as it was (see `SqpSettings::projected_backtracking_trials`; the projected
    /// ones are also counted in `projections`).
    pub projected_backtracks: usize,
    /// Accepted Newton steps (no QP in those iterations).
    pub newton_steps: usize,
    /// Newton steps tried and given up for the QP step (active set not settled, line
    /// search failed).
    pub newton_fallbacks: usize,
    /// Windows of Newton steps that did not halve the dual infeasibility, each followed
    /// by QP steps (see `SqpSettings::newton_stall_window`).
    pub newton_stalls: usize,
    /// Trust radius at the end (a warm start of a neighbouring problem can begin there).
    pub final_radius: f64,
    /// Sparse LDLᵀ factorisations of Newton systems (inertia corrections included).
    pub factorisations: usize,
    /// Newton systems built, each with an ordering and a symbolic factorisation (a system
    /// whose structure is still cached is not built again).
    pub symbolic_analyses: usize,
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

impl AddAssign<&SqpStats> for SqpStats {
    fn add_assign(&mut self, other: &SqpStats) {
        self.iterations += other.iterations;
        self.accepted_steps += other.accepted_steps;
        self.qp_solves += other.qp_solves;
        self.qp_iterations += other.qp_iterations;
        self.qp_kkt_dim = self.qp_kkt_dim.max(other.qp_kkt_dim);
        self.qp_factor_nnz = self.qp_factor_nnz.max(other.qp_factor_nnz);
        self.qp_retries += other.qp_retries;
        self.qp_tight += other.qp_tight;
        self.qp_tight_failed += other.qp_tight_failed;
        self.qp_tight_iterations += other.qp_tight_iterations;
        self.time_qp_tight += other.time_qp_tight;
        self.feasibility_lps += other.feasibility_lps;
        self.feasibility_lps_skipped += other.feasibility_lps_skipped;
        self.soc_tries += other.soc_tries;
        self.soc_accepted += other.soc_accepted;
        self.soc_skipped += other.soc_skipped;
        self.backtracking_steps += other.backtracking_steps;
        self.projected_backtracks += other.projected_backtracks;
        self.nonmonotone_steps += other.nonmonotone_steps;
        self.filter_steps += other.filter_steps;
        self.newton_steps += other.newton_steps;
        self.newton_fallbacks += other.newton_fallbacks;
        self.newton_stalls += other.newton_stalls;
        self.factorisations += other.factorisations;
        self.symbolic_analyses += other.symbolic_analyses;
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
}

impl SqpStats {
    /// Count the work of a Newton attempt or a projection.
    pub(crate) fn add_newton_work(&mut self, c: &crate::newton::Counters) {
        self.factorisations += c.factorisations;
        self.symbolic_analyses += c.symbolic_analyses;
        self.time_kkt += c.time_kkt;
        self.time_functions += c.time_functions;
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
    /// What failed and where, for a status that is a failure (`QpFailed`,
    /// `EvaluationError`, `InvalidInput`).
    pub message: Option<String>,
    /// Counters and timings.
    pub stats: SqpStats,
}

/// What an observer sees after every major iteration.
#[derive(Clone, Debug)]
pub struct IterInfo {
    /// Iteration number (0 = the initial point).
    pub iter: usize,
    /// f(x) of the problem the iterations run on: with
    /// [`Scaling::enabled`](super::settings::Scaling::enabled) the scaled one (the final [`SqpResult`], also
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
        let why = r.message.as_deref().map(|m| format!(" ({m})")).unwrap_or_default();
        eprintln!(
            "{}SQP {}{why}: objective {:.10e}, {} iterations, {} QPs ({} IP iterations), {} Newton steps ({} factorisations), {:.3} s",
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
