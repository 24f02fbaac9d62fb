//! The state of one solve, split by role: the fixed problem, the derivatives at the
//! iterate, the iterate, the globalisation's memory, the Newton steps' state, what the
//! observer is told of the current iteration, and the statistics.

use super::{eval_point, ElasticStructure, Filter, SqpResult, SqpSettings, SqpStats, SqpStatus, ACTIVE_TOL};
use crate::convexify::Convexifier;
use crate::fixed::FixedProblem;
use crate::newton::{self, ActiveSet};
use crate::nlp::{Nlp, NlpBounds};
use crate::qp::{Csc, QpSolver};
use ad::Pattern;
use std::collections::VecDeque;

/// Why a solve stopped: its status and, for a failure, what failed where.
pub(super) struct Stop {
    pub status: SqpStatus,
    pub message: Option<String>,
}

impl Stop {
    /// A stop with a message saying why.
    pub fn because(status: SqpStatus, message: String) -> Self {
        Self { status, message: Some(message) }
    }
}

impl From<SqpStatus> for Stop {
    fn from(status: SqpStatus) -> Self {
        Self { status, message: None }
    }
}

/// The failed result of a solve that could not start.
pub(super) fn not_started(x: Vec<f64>, m: usize, stop: Stop, stats: SqpStats) -> SqpResult {
    SqpResult {
        lambda: vec![0.0; m],
        z_bounds: vec![0.0; x.len()],
        objective: f64::NAN,
        x,
        status: stop.status,
        message: stop.message,
        stats,
    }
}

/// A point with its objective and constraint values.
#[derive(Clone)]
pub(super) struct Point {
    pub x: Vec<f64>,
    pub f: f64,
    pub c: Vec<f64>,
}

/// What a solve does not change: the problem, its bounds and patterns, the variables'
/// trust-region scales, and the structures built from them once (the elastic QP's rows
/// and columns, the Hessian's blocks for convexification).
pub(super) struct Problem<'a, P: Nlp> {
    pub nlp: &'a P,
    pub n: usize,
    pub m: usize,
    pub bounds: NlpBounds<'a>,
    pub scale: Vec<f64>,
    pub jpat: &'a Pattern,
    pub hpat: &'a Pattern,
    pub es: ElasticStructure,
    pub convex: Convexifier,
}

impl<P: Nlp> Problem<'_, P> {
    /// The fixed data the Newton steps and projections read.
    pub fn fixed(&self) -> FixedProblem<'_> {
        FixedProblem { bounds: self.bounds, scale: &self.scale, jpat: self.jpat, hpat: self.hpat }
    }
}

/// The derivatives at the iterate: gradient, Jacobian, and the Hessian of the Lagrangian
/// exact (for the Newton steps) and convexified (when the problem provides it).
pub(super) struct Derivatives {
    pub jac: Csc,
    pub grad: Vec<f64>,
    pub hvals: Vec<f64>,
    pub hconv: Vec<f64>,
}

/// The iterate: the point, its constraint multipliers and the bound multipliers the KKT
/// errors imply.
pub(super) struct Iterate {
    pub pt: Point,
    pub lambda: Vec<f64>,
    pub z_bounds: Vec<f64>,
}

/// What the globalisation remembers from one iteration to the next.
pub(super) struct Globalisation {
    /// The penalty ν of the merit function f + ν·ℓ1(c).
    pub penalty: f64,
    /// The trust-region radius, in units of the variable scales.
    pub radius: f64,
    /// The filter of (violation, objective) pairs.
    pub filter: Filter,
    /// (objective, ℓ1 violation) of the last accepted iterates, for non-monotone
    /// acceptance. Kept across a restoration on purpose (docs/experiments.md).
    pub merit_history: VecDeque<(f64, f64)>,
    /// The violation (max norm) of every iterate, and the iteration the penalty watchdog
    /// last raised ν at.
    pub violation_history: Vec<f64>,
    pub last_raise: usize,
    /// QP steps in a row that did not move the point.
    pub null_steps: usize,
    /// Feasibility restorations run after stalls.
    pub restorations: usize,
    pub soc: CorrectionMemory,
    /// Whether the last QP paid for no violation, so that the next is tried tight.
    pub tight_hint: bool,
}

/// Second-order corrections in a row that failed, and corrections left out since the last
/// one tried (`Run::corrected`).
#[derive(Default)]
pub(super) struct CorrectionMemory {
    pub failures: usize,
    pub skips_since_try: usize,
}

/// The Newton steps' state: their systems and shifts, the active set of the current
/// iterate (the first guess of a Newton step's set), and the back-off after failed
/// attempts or stalls.
pub(super) struct NewtonState {
    pub steps: newton::NewtonSteps,
    pub active_now: ActiveSet,
    pub backoff: usize,
    /// The first iteration the next attempt may come at.
    pub resume: usize,
    /// Iteration and dual infeasibility where the current window of consecutive Newton
    /// steps began (`newton_stalls`).
    pub window: Option<(usize, f64)>,
}

/// What the observer is told of the current iteration: its subproblems and rejections,
/// how its step was made, and the accepted step's length and ratio.
#[derive(Default)]
pub(super) struct IterationLog {
    pub qps: usize,
    pub qp_iterations: u64,
    pub rejected: usize,
    pub soc: bool,
    pub newton: bool,
    pub step: f64,
    pub ratio: f64,
}

/// The state of one solve.
pub(super) struct Run<'a, P: Nlp, Q: QpSolver> {
    pub problem: Problem<'a, P>,
    pub qp: &'a mut Q,
    pub set: &'a SqpSettings,
    pub deriv: Derivatives,
    pub iterate: Iterate,
    pub glob: Globalisation,
    pub newton: NewtonState,
    /// Projections of trial points onto the constraints (acceptance).
    pub projector: newton::Projector,
    pub log: IterationLog,
    /// Objective values of the last `acceptable_iter` + 1 iterates of the current run of
    /// acceptable ones (termination).
    pub acceptable_run: VecDeque<f64>,
    pub stats: SqpStats,
}

impl<'a, P: Nlp, Q: QpSolver> Run<'a, P, Q> {
    /// Check the problem's dimensions and bounds and evaluate the initial point (restored
    /// first if the settings ask for it).
    pub fn new(
        set: &'a SqpSettings,
        qp: &'a mut Q,
        nlp: &'a P,
        x0: &[f64],
        lambda0: Option<Vec<f64>>,
    ) -> Result<Self, Box<SqpResult>> {
        let (n, m) = (nlp.n(), nlp.m());
        let b = nlp.bounds();
        let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
        let fail = |x: Vec<f64>, status: SqpStatus, msg: String| {
            Box::new(not_started(x, m, Stop::because(status, msg), SqpStats::default()))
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
            return Err(fail(x0.to_vec(), SqpStatus::InvalidInput, msg));
        }
        if let Some(j) = (0..n).find(|&j| xl[j].is_nan() || xu[j].is_nan() || xl[j] > xu[j]) {
            let msg = format!("variable {j} has bounds [{}, {}]", xl[j], xu[j]);
            return Err(fail(x0.to_vec(), SqpStatus::InvalidInput, msg));
        }
        let x: Vec<f64> = (0..n).map(|j| x0[j].clamp(xl[j], xu[j])).collect();
        let scale: Vec<f64> = match &set.trust_region.variable_scale {
            Some(s) if s.len() == n => s.clone(),
            _ => x.iter().map(|v| v.abs().max(1.0)).collect(),
        };
        let (jpat, hpat) = (nlp.jacobian_pattern(), nlp.hessian_pattern());
        let pt = match eval_point(nlp, x) {
            Ok(p) => p,
            Err(e) => return Err(fail(x0.to_vec(), SqpStatus::EvaluationError, format!("at the initial point: {e}"))),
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
            set.penalty.initial.max(2.0 * lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()))).min(set.penalty.max);
        let problem = Problem {
            nlp,
            n,
            m,
            bounds: b,
            es: ElasticStructure::new(n, gl, gu, jpat),
            convex: Convexifier::new(hpat, set.hessian.max_block, set.hessian.eig_margin),
            scale,
            jpat,
            hpat,
        };
        let active_now = ActiveSet::at(&problem.fixed(), &pt.x, &pt.c, ACTIVE_TOL);
        let mut run = Run {
            deriv: Derivatives { jac, grad: vec![0.0; n], hvals: vec![0.0; hpat.nnz()], hconv: vec![0.0; hpat.nnz()] },
            glob: Globalisation {
                penalty,
                radius: set.trust_region.initial_radius,
                filter: Filter::new(b.violation(&pt.c).0),
                merit_history: VecDeque::new(),
                violation_history: Vec::new(),
                last_raise: 0,
                null_steps: 0,
                restorations: 0,
                soc: CorrectionMemory::default(),
                tight_hint: false,
            },
            newton: NewtonState { steps: newton::NewtonSteps::new(), active_now, backoff: 0, resume: 0, window: None },
            projector: newton::Projector::new(&problem.scale),
            iterate: Iterate { pt, lambda, z_bounds: vec![0.0; n] },
            log: IterationLog { ratio: f64::NAN, ..IterationLog::default() },
            acceptable_run: VecDeque::new(),
            stats: SqpStats::default(),
            problem,
            qp,
            set,
        };
        if set.restoration.at_start && b.violation(&run.iterate.pt.c).1 > set.termination.tol_primal {
            if let Some(r) = run.restore() {
                if let Ok(f) = nlp.objective(&r.x) {
                    run.iterate.pt = Point { x: r.x, f, c: r.c };
                    // the filter and the active set start from the point the iterations
                    // start from
                    run.glob.filter = Filter::new(b.violation(&run.iterate.pt.c).0);
                    run.newton.active_now = run.active_of(&run.iterate.pt);
                }
            }
        }
        Ok(run)
    }

    /// The bounds and rows active at `p` (within [`ACTIVE_TOL`]).
    pub fn active_of(&self, p: &Point) -> ActiveSet {
        ActiveSet::at(&self.problem.fixed(), &p.x, &p.c, ACTIVE_TOL)
    }
}
