//! The solver's settings, grouped by the part of the method they steer. Every field says
//! what it does and its default; why a default is what it is, with the runs that measured
//! it, is in docs/experiments.md, "Why the SQP's defaults are what they are".

use thiserror::Error;

/// Settings of the SQP solver; `Default` gives the defaults each field names. Check a
/// hand-made value with [`SqpSettings::validate`] (every solve does).
#[derive(Clone, Debug, Default)]
pub struct SqpSettings {
    /// When a solve stops.
    pub termination: Termination,
    /// The ℓ∞ trust region of the QP steps.
    pub trust_region: TrustRegion,
    /// The penalty ν of the ℓ1 merit function f + ν·‖violation‖₁.
    pub penalty: Penalty,
    /// Convexification of the Hessian for the QPs.
    pub hessian: Convexification,
    /// Newton steps on the current active set.
    pub newton: NewtonSteps,
    /// Which trial points are taken, and the corrections tried before a new QP.
    pub acceptance: Acceptance,
    /// Gradient-based scaling of the problem.
    pub scaling: Scaling,
    /// Feasibility restoration.
    pub restoration: Restoration,
    /// Options kept for experiments, off by default; see each one's docs.
    pub experimental: Experimental,
}

/// When a solve stops.
#[derive(Clone, Debug)]
pub struct Termination {
    /// Most major iterations (500).
    pub max_iter: usize,
    /// Wall-time limit in seconds (none).
    pub max_time_s: Option<f64>,
    /// Constraint violation, max norm, of a solution (1e-6).
    pub tol_primal: f64,
    /// Scaled dual infeasibility of a solution (1e-6), IPOPT's scaling.
    pub tol_dual: f64,
    /// Scaled complementarity of a solution (1e-6).
    pub tol_compl: f64,
    /// Stop as [`Acceptable`](super::SqpStatus::Acceptable) after this many iterates in a
    /// row within the acceptable tolerances whose objective no longer changes (15; 0: never).
    pub acceptable_iter: usize,
    /// Scaled dual infeasibility and complementarity of an acceptable iterate (1e-4).
    pub acceptable_tol_dual: f64,
    /// Largest relative change of the objective over the acceptable iterates (1e-8).
    pub acceptable_obj_change: f64,
}

impl Default for Termination {
    fn default() -> Self {
        Self {
            max_iter: 500,
            max_time_s: None,
            tol_primal: 1e-6,
            tol_dual: 1e-6,
            tol_compl: 1e-6,
            acceptable_iter: 15,
            acceptable_tol_dual: 1e-4,
            acceptable_obj_change: 1e-8,
        }
    }
}

/// The ℓ∞ trust region of the QP steps, in units of the variable scales.
#[derive(Clone, Debug)]
pub struct TrustRegion {
    /// Initial radius (1).
    pub initial_radius: f64,
    /// Largest radius (1e6).
    pub max_radius: f64,
    /// Smallest radius before the solve stops as `StepFailed` (1e-12).
    pub min_radius: f64,
    /// Expand after a step on the boundary with a reduction ratio above this (0.5).
    pub expand_ratio: f64,
    /// Shrink after an accepted step with a reduction ratio below this (0.05).
    pub shrink_ratio: f64,
    /// Expansion factor (2).
    pub expand_factor: f64,
    /// Shrink factor after a rejected step (0.5).
    pub shrink_factor: f64,
    /// Scale of each variable (default max(1, |x0_j|)).
    pub variable_scale: Option<Vec<f64>>,
}

impl Default for TrustRegion {
    fn default() -> Self {
        Self {
            initial_radius: 1.0,
            max_radius: 1e6,
            min_radius: 1e-12,
            expand_ratio: 0.5,
            shrink_ratio: 0.05,
            expand_factor: 2.0,
            shrink_factor: 0.5,
            variable_scale: None,
        }
    }
}

/// The penalty ν of the ℓ1 merit function, steered by feasibility LPs (Byrd, Nocedal &
/// Waltz 2008).
#[derive(Clone, Debug)]
pub struct Penalty {
    /// Initial ν (10; raised to 2‖λ₀‖∞ for a warm start).
    pub initial: f64,
    /// Largest ν (1e12).
    pub max: f64,
    /// Lower ν to max(`floor`, 2‖λ‖∞) at feasible iterates (true).
    pub decrease: bool,
    /// Smallest ν the decrease goes to (1e-8).
    pub floor: f64,
    /// Leave out a steering LP when a bound on its value (LP duality) shows it cannot
    /// change the decision (true; the iterates are the same either way).
    pub skip_decided_feasibility_lps: bool,
}

impl Default for Penalty {
    fn default() -> Self {
        Self { initial: 10.0, max: 1e12, decrease: true, floor: 1e-8, skip_decided_feasibility_lps: true }
    }
}

/// How the Hessian of the Lagrangian is made positive semidefinite for the QPs (when the
/// problem does not convexify its own, [`Nlp::convex_hessian_values`](crate::Nlp::convex_hessian_values)).
#[derive(Clone, Debug)]
pub struct Convexification {
    /// Largest connected block of the Hessian convexified by eigenvalue clipping (200).
    pub max_block: usize,
    /// Eigenvalue floor of the convexified Hessian (1e-8).
    pub eig_margin: f64,
}

impl Default for Convexification {
    fn default() -> Self {
        Self { max_block: 200, eig_margin: 1e-8 }
    }
}

/// Newton steps with the exact Hessian on the current active set, tried before the QP.
#[derive(Clone, Debug)]
pub struct NewtonSteps {
    /// Try them (true).
    pub enabled: bool,
    /// Only at points with a violation (max norm, scaled problem) at most this (∞).
    pub max_violation: f64,
    /// Consecutive Newton steps after which, if they have not halved the dual
    /// infeasibility, ten QP steps come first (30; 0: never).
    pub stall_window: usize,
}

impl Default for NewtonSteps {
    fn default() -> Self {
        Self { enabled: true, max_violation: f64::INFINITY, stall_window: 30 }
    }
}

/// Which trial points are taken and what is tried on a rejected one before a new QP.
#[derive(Clone, Debug)]
pub struct Acceptance {
    /// Accept against the worst merit value of the last this many iterates, Toint's
    /// non-monotone test (3; 0: monotone).
    pub nonmonotone_memory: usize,
    /// Also accept what a filter of (ℓ1 violation, objective) pairs accepts (true).
    pub filter: bool,
    /// A second-order correction of a rejected step (true).
    pub second_order_correction: bool,
    /// Corrections per rejected step, each from the last while each halves the violation (1).
    pub max_second_order_corrections: usize,
    /// Project a trial point whose violation grew back onto the constraints (true).
    pub projection: bool,
    /// Projections only from iterates with a violation at most this (1e-2).
    pub projection_max_violation: f64,
    /// Shorter steps along a rejected step whose violation grew, each projected, before a
    /// new QP (3; 0: none).
    pub projected_backtracking_trials: usize,
    /// Projected backtracking only from iterates with a violation at most this (1e-3).
    pub projected_backtracking_max_violation: f64,
}

impl Default for Acceptance {
    fn default() -> Self {
        Self {
            nonmonotone_memory: 3,
            filter: true,
            second_order_correction: true,
            max_second_order_corrections: 1,
            projection: true,
            projection_max_violation: 1e-2,
            projected_backtracking_trials: 3,
            projected_backtracking_max_violation: 1e-3,
        }
    }
}

/// Gradient-based scaling of the objective and each constraint at x0, as IPOPT's: the
/// tolerances then apply to the scaled problem; results are reported unscaled.
#[derive(Clone, Debug)]
pub struct Scaling {
    /// Scale (true).
    pub enabled: bool,
    /// Largest gradient entry after scaling (100).
    pub max_gradient: f64,
}

impl Default for Scaling {
    fn default() -> Self {
        Self { enabled: true, max_gradient: 100.0 }
    }
}

/// Feasibility restoration by Levenberg–Marquardt on ½‖violation‖².
#[derive(Clone, Debug)]
pub struct Restoration {
    /// Restorations per solve when the SQP stalls infeasible (3).
    pub max_per_solve: usize,
    /// Iterations per restoration (100).
    pub max_iter: usize,
    /// Restore before the first iteration when x0 is infeasible (false).
    pub at_start: bool,
}

impl Default for Restoration {
    fn default() -> Self {
        Self { max_per_solve: 3, max_iter: 100, at_start: false }
    }
}

/// Options kept to repeat the experiments that decided against them (docs/experiments.md);
/// off by default.
#[derive(Clone, Debug)]
pub struct Experimental {
    /// Solve a QP first without its elastic slacks after one that paid for no violation
    /// (false).
    pub tight_qps: bool,
    /// Penalty watchdog: raise ν tenfold when the violation has not fallen by 10 % over
    /// this many infeasible iterations (0: off).
    pub penalty_watchdog_window: usize,
    /// After this many failed second-order corrections in a row, correct only every
    /// `soc_retry_every`-th step until one succeeds (0: always correct).
    pub soc_skip_after_failures: usize,
    /// See `soc_skip_after_failures` (10).
    pub soc_retry_every: usize,
    /// Plain halvings along a rejected step before a new QP (0: none).
    pub backtracking_trials: usize,
}

impl Default for Experimental {
    fn default() -> Self {
        Self {
            tight_qps: false,
            penalty_watchdog_window: 0,
            soc_skip_after_failures: 0,
            soc_retry_every: 10,
            backtracking_trials: 0,
        }
    }
}

/// A setting out of its range.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("SQP setting {field} = {value}: {requirement}")]
pub struct SettingsError {
    /// The setting, as `group.field`.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// What it must be.
    pub requirement: &'static str,
}

impl SqpSettings {
    /// Check every setting's range: tolerances, radii, factors and penalties positive and
    /// finite where they must be, and ordered where they bound each other.
    ///
    /// # Errors
    /// The first setting out of range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let fail = |field, value: f64, requirement| Err(SettingsError { field, value: value.to_string(), requirement });
        let positive = |field, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                fail(field, v, "must be positive and finite")
            }
        };
        let t = &self.termination;
        positive("termination.tol_primal", t.tol_primal)?;
        positive("termination.tol_dual", t.tol_dual)?;
        positive("termination.tol_compl", t.tol_compl)?;
        positive("termination.acceptable_tol_dual", t.acceptable_tol_dual)?;
        if !(t.acceptable_obj_change >= 0.0 && t.acceptable_obj_change.is_finite()) {
            return fail(
                "termination.acceptable_obj_change",
                t.acceptable_obj_change,
                "must be non-negative and finite",
            );
        }
        if let Some(s) = t.max_time_s {
            if s.is_nan() || s <= 0.0 {
                return fail("termination.max_time_s", s, "must be a positive number of seconds");
            }
        }
        let r = &self.trust_region;
        positive("trust_region.min_radius", r.min_radius)?;
        positive("trust_region.initial_radius", r.initial_radius)?;
        if r.max_radius.is_nan() || r.max_radius < r.initial_radius {
            return fail("trust_region.max_radius", r.max_radius, "must be at least the initial radius");
        }
        if r.initial_radius < r.min_radius {
            return fail("trust_region.initial_radius", r.initial_radius, "must be at least the smallest radius");
        }
        if !(r.expand_factor > 1.0 && r.expand_factor.is_finite()) {
            return fail("trust_region.expand_factor", r.expand_factor, "must be above 1 and finite");
        }
        if !(r.shrink_factor > 0.0 && r.shrink_factor < 1.0) {
            return fail("trust_region.shrink_factor", r.shrink_factor, "must lie in (0, 1)");
        }
        if !(r.shrink_ratio > 0.0 && r.shrink_ratio < 1.0) {
            return fail("trust_region.shrink_ratio", r.shrink_ratio, "must lie in (0, 1)");
        }
        if !(r.expand_ratio >= r.shrink_ratio && r.expand_ratio < 1.0) {
            return fail("trust_region.expand_ratio", r.expand_ratio, "must lie in [shrink_ratio, 1)");
        }
        if let Some(s) = r.variable_scale.iter().flatten().find(|s| !(**s > 0.0 && s.is_finite())) {
            return fail("trust_region.variable_scale", *s, "must hold positive, finite scales");
        }
        let p = &self.penalty;
        positive("penalty.initial", p.initial)?;
        if p.max.is_nan() || p.max < p.initial {
            return fail("penalty.max", p.max, "must be at least the initial penalty");
        }
        if !(p.floor >= 0.0 && p.floor <= p.max) {
            return fail("penalty.floor", p.floor, "must lie in [0, penalty.max]");
        }
        if self.hessian.max_block == 0 {
            return fail("hessian.max_block", 0.0, "must be at least 1");
        }
        if !(self.hessian.eig_margin >= 0.0 && self.hessian.eig_margin.is_finite()) {
            return fail("hessian.eig_margin", self.hessian.eig_margin, "must be non-negative and finite");
        }
        if self.newton.max_violation.is_nan() || self.newton.max_violation < 0.0 {
            return fail("newton.max_violation", self.newton.max_violation, "must be non-negative (∞: everywhere)");
        }
        let a = &self.acceptance;
        if a.projection_max_violation.is_nan() || a.projection_max_violation < 0.0 {
            return fail("acceptance.projection_max_violation", a.projection_max_violation, "must be non-negative");
        }
        if a.projected_backtracking_max_violation.is_nan() || a.projected_backtracking_max_violation < 0.0 {
            let v = a.projected_backtracking_max_violation;
            return fail("acceptance.projected_backtracking_max_violation", v, "must be non-negative");
        }
        positive("scaling.max_gradient", self.scaling.max_gradient)?;
        if self.experimental.soc_retry_every == 0 {
            return fail("experimental.soc_retry_every", 0.0, "must be at least 1");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_each_range_is_checked() {
        assert_eq!(SqpSettings::default().validate(), Ok(()));
        let mut s = SqpSettings::default();
        s.termination.tol_dual = 0.0;
        assert_eq!(s.validate().unwrap_err().field, "termination.tol_dual");
        let mut s = SqpSettings::default();
        s.trust_region.shrink_factor = 1.5;
        let e = s.validate().unwrap_err();
        assert_eq!(e.to_string(), "SQP setting trust_region.shrink_factor = 1.5: must lie in (0, 1)");
        let mut s = SqpSettings::default();
        s.trust_region.variable_scale = Some(vec![1.0, f64::NAN]);
        assert_eq!(s.validate().unwrap_err().field, "trust_region.variable_scale");
        let mut s = SqpSettings::default();
        s.penalty.max = 1.0;
        assert_eq!(s.validate().unwrap_err().field, "penalty.max");
        let mut s = SqpSettings::default();
        s.termination.max_time_s = Some(f64::NAN);
        assert_eq!(s.validate().unwrap_err().field, "termination.max_time_s");
    }
}
