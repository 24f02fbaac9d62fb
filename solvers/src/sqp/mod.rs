//! The trust-region Sℓ1QP solver (see the crate docs for the method and references).
//!
//! One file per part of the method:
//! - [`settings`]: every option with its default, grouped, and their check;
//! - [`report`]: statuses, counters and timings, and the observer interface;
//! - `scaling`: gradient-based scaling of the problem;
//! - `state`: the state of one solve, split by role;
//! - `iteration`: one solve, phase by phase (derivatives, KKT errors, termination, the
//!   accepted step);
//! - `newton_step`: an iteration's Newton step and its back-off;
//! - `step`: what a QP step is made of (the QP, the candidate, the accepted step);
//! - `qp_step`: an iteration's trust-region QP step, with penalty steering;
//! - `acceptance`: which trial points are taken, and the corrections tried first;
//! - `recovery`: feasibility restoration;
//! - `elastic`: the elastic QP subproblem's structure;
//! - `globalisation`: the filter, the trust-region update and the penalty watchdog;
//! - `steering`: when penalty steering needs its feasibility LP;
//! - `termination`: the scaled KKT errors of the termination test;
//! - this file: the solver's entry points and the evaluation of a point.

mod acceptance;
mod elastic;
mod globalisation;
mod iteration;
mod newton_step;
mod qp_step;
mod recovery;
pub mod report;
mod scaling;
pub mod settings;
mod state;
mod steering;
mod step;
mod termination;

pub use report::{IterInfo, NoObserver, Observer, SqpResult, SqpStats, SqpStatus, TablePrinter};
pub use settings::{SettingsError, SqpSettings};

pub(crate) use crate::debug::debug_enabled;
use crate::nlp::{finite, EvalError, Nlp};
use crate::qp::{ClarabelQp, QpSolver};
use elastic::ElasticStructure;
use globalisation::{stalled_penalty, update_radius, Filter, StepKind};
use scaling::GradientScaled;
use state::Point;
use state::{not_started, Stop};
use termination::kkt_errors;

/// A variable within this (relative to its scale) of a bound, or an inequality row
/// within this of a side, counts as active for the Newton steps: the interior-point QP
/// leaves strongly active bounds ~1e-9–1e-7 inside.
const ACTIVE_TOL: f64 = 1e-6;

/// The SQP solver; `Sqp::default()` uses clarabel for the subproblems.
#[derive(Clone, Debug, Default)]
pub struct Sqp<Q: QpSolver = ClarabelQp> {
    /// Settings.
    pub settings: SqpSettings,
    /// The QP solver.
    pub qp: Q,
}

/// The objective and constraints at `x`, checked to be finite.
fn eval_point<P: Nlp>(nlp: &P, x: Vec<f64>) -> Result<Point, EvalError> {
    let f = nlp.objective(&x)?;
    if !f.is_finite() {
        return Err(EvalError::NonFiniteObjective(f));
    }
    let mut c = vec![0.0; nlp.m()];
    nlp.constraints(&x, &mut c)?;
    finite("constraint", &c)?;
    Ok(Point { x, f, c })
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
        if let Err(e) = self.settings.validate() {
            let r = not_started(
                x0.to_vec(),
                nlp.m(),
                Stop::because(SqpStatus::InvalidInput, e.to_string()),
                SqpStats::default(),
            );
            obs.on_finish(&r);
            return r;
        }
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
        if !self.settings.scaling.enabled {
            return iteration::solve(&self.settings, &mut self.qp, nlp, x0, lambda0.map(|l| l.to_vec()), obs);
        }
        match GradientScaled::new(nlp, x0, self.settings.scaling.max_gradient) {
            Ok(scaled) => {
                // λ̃ = λ·s_f/s_c in the scaled problem
                let l0 = lambda0.map(|l| l.iter().zip(&scaled.sc).map(|(l, sc)| l * scaled.sf / sc).collect());
                let mut r = iteration::solve(&self.settings, &mut self.qp, &scaled, x0, l0, obs);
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
                    r.stats.primal_infeasibility = b.violation(&c).1;
                }
                r
            }
            // evaluation failed at x0: let the unscaled solve report it as a status
            Err(_) => iteration::solve(&self.settings, &mut self.qp, nlp, x0, None, obs),
        }
    }
}
