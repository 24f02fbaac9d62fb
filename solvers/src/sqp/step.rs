//! What one QP step is made of: the QP's matrices, the candidate step before its trial
//! point is judged, and a step that passed an acceptance test.

use super::state::Point;
use crate::newton::ActiveSet;
use crate::qp::{Csc, QpSolution};

/// The QP matrices of one iteration: the convexified Hessian, and the elastic QP's
/// quadratic term with it (the step QP) and without it (the feasibility LP).
pub(super) struct Quadratic {
    pub h: Csc,
    pub full: Csc,
    pub zero: Csc,
}

/// One QP step within the current trust region, before its trial point is judged.
pub(super) struct Candidate {
    /// The trust-region box of the step.
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// The QP's solution.
    pub sol: QpSolution,
    /// The step actually made (projected into the bounds).
    pub d: Vec<f64>,
    /// Its linearised ℓ1 violation.
    pub ld: f64,
    /// The model's objective change ∇f·d + ½dᵀHd.
    pub model_obj: f64,
    /// Predicted reduction of the merit function.
    pub pred: f64,
    /// Scaled length ‖d / scale‖∞.
    pub step: f64,
    /// Merit value at the iterate.
    pub phi0: f64,
    /// The rounding level of φ both reductions are shifted by.
    pub noise: f64,
    /// The predicted decrease is at roundoff level.
    pub negligible: bool,
}

impl Candidate {
    /// Reduction ratio of a trial merit value. Both reductions are shifted by the rounding
    /// level of φ, so that near a solution, where they are at roundoff, the ratio tends to
    /// 1 instead of noise (Conn, Gould & Toint 2000, §17.4.2).
    pub(super) fn ratio_of(&self, phi: f64) -> f64 {
        (self.phi0 - phi + self.noise) / (self.pred + self.noise)
    }
}

/// A step that passed an acceptance test: the new point, its multipliers, the step's
/// scaled length, its reduction ratio and the active set the QP's multipliers show.
pub(super) struct Accepted {
    pub pt: Point,
    pub lambda: Vec<f64>,
    pub step: f64,
    pub ratio: f64,
    pub active: ActiveSet,
}
