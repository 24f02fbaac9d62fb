//! Which bounds and rows a Newton step holds, and what contradicts that after a step.

use crate::fixed::FixedProblem;
use crate::nlp::NlpBounds;

/// Which bounds and rows a Newton step holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ActiveSet {
    /// Per variable: 0 free, −1 held at its lower bound, +1 at its upper bound.
    pub var: Vec<i8>,
    /// Per constraint row: 2 equality, −1 / +1 inequality active at its lower / upper
    /// side, 0 dropped (inactive or free).
    pub row: Vec<i8>,
}

impl ActiveSet {
    /// The bounds and inequality sides that x and c(x) are within `tol` (relative to the
    /// variable scale, resp. absolute on the scaled rows) of.
    pub fn at(fixed: &FixedProblem<'_>, x: &[f64], c: &[f64], tol: f64) -> Self {
        let (b, scale) = (&fixed.bounds, fixed.scale);
        let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
        let var = (0..x.len())
            .map(|j| {
                let t = tol * scale[j];
                if xl[j] == xu[j] || x[j] - xl[j] <= t {
                    -1
                } else if xu[j] - x[j] <= t {
                    1
                } else {
                    0
                }
            })
            .collect();
        let row = (0..c.len())
            .map(|i| {
                if gl[i] == gu[i] {
                    2
                } else if c[i] - gl[i] <= tol {
                    -1
                } else if gu[i] - c[i] <= tol {
                    1
                } else {
                    0
                }
            })
            .collect();
        Self { var, row }
    }
}

/// What a Newton step says about its active set: the point, the step, the reduced
/// gradient ∇f + W d + Jᵀλ (the bound multipliers), the linearised constraints after the
/// step and the row multipliers.
#[derive(Clone, Copy)]
pub(crate) struct StepFacts<'a> {
    pub x: &'a [f64],
    pub d: &'a [f64],
    pub reduced_grad: &'a [f64],
    pub c_lin: &'a [f64],
    pub lambda: &'a [f64],
}

impl ActiveSet {
    /// What contradicts this active set after a Newton step, as a corrected set (None:
    /// the step confirms it): a free variable the step takes across a bound, a held one
    /// or a held row whose multiplier has the wrong sign beyond `mult_tol`, a dropped row
    /// the linearisation violates.
    pub fn contradicted_by(&self, step: &StepFacts<'_>, b: &NlpBounds<'_>, mult_tol: f64) -> Option<ActiveSet> {
        let active = self;
        let StepFacts { x, d, reduced_grad, c_lin, lambda } = *step;
        let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
        let mut next = active.clone();
        let mut changed = false;
        for j in 0..x.len() {
            match active.var[j] {
                0 => {
                    if x[j] + d[j] < xl[j] {
                        next.var[j] = -1;
                        changed = true;
                    } else if x[j] + d[j] > xu[j] {
                        next.var[j] = 1;
                        changed = true;
                    }
                }
                // ∇f + W d + Jᵀλ is the bound multiplier z (z ≥ 0 at a lower bound: the
                // objective would fall by moving inwards otherwise)
                -1 if xl[j] < xu[j] && reduced_grad[j] < -mult_tol => {
                    next.var[j] = 0;
                    changed = true;
                }
                1 if xl[j] < xu[j] && reduced_grad[j] > mult_tol => {
                    next.var[j] = 0;
                    changed = true;
                }
                _ => {}
            }
        }
        for i in 0..c_lin.len() {
            match active.row[i] {
                0 => {
                    if c_lin[i] < gl[i] {
                        next.row[i] = -1;
                        changed = true;
                    } else if c_lin[i] > gu[i] {
                        next.row[i] = 1;
                        changed = true;
                    }
                }
                // λ > 0 pushes against the upper side, λ < 0 against the lower one
                -1 if lambda[i] > mult_tol => {
                    next.row[i] = 0;
                    changed = true;
                }
                1 if lambda[i] < -mult_tol => {
                    next.row[i] = 0;
                    changed = true;
                }
                _ => {}
            }
        }
        changed.then_some(next)
    }
}
