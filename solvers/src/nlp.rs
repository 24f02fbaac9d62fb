//! The nonlinear program a solver sees:
//!
//! minimise f(x) subject to g_L ≤ c(x) ≤ g_U and x_L ≤ x ≤ x_U,
//!
//! with g_L = g_U marking an equality and infinite bounds marking absent sides.

use ad::Pattern;

/// Bounds of the variables and the constraints.
#[derive(Clone, Copy, Debug)]
pub struct NlpBounds<'a> {
    /// Lower bounds of x (−∞ for none).
    pub x_lower: &'a [f64],
    /// Upper bounds of x (+∞ for none).
    pub x_upper: &'a [f64],
    /// Lower bounds of c(x).
    pub g_lower: &'a [f64],
    /// Upper bounds of c(x).
    pub g_upper: &'a [f64],
}

impl NlpBounds<'_> {
    /// The ℓ1 violation of g_L ≤ c ≤ g_U and its max norm.
    pub fn violation(&self, c: &[f64]) -> (f64, f64) {
        violation(c, self.g_lower, self.g_upper)
    }
    /// x_j moved into its bounds.
    pub fn clamp(&self, j: usize, x: f64) -> f64 {
        x.clamp(self.x_lower[j], self.x_upper[j])
    }
}

/// An evaluation that could not produce a number. At a trial point the solver treats it
/// as a rejected step and shortens the step; at the iterate it ends the solve with
/// [`SqpStatus::EvaluationError`](crate::SqpStatus::EvaluationError) and this message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// An output is NaN or infinite.
    #[error("{what}[{index}] = {value}")]
    NonFinite {
        /// What was evaluated (`"constraint"`, `"gradient"`, …).
        what: String,
        /// The entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The objective is NaN or infinite.
    #[error("objective = {0}")]
    NonFiniteObjective(f64),
    /// An argument or output of the wrong length.
    #[error("{what} has length {len}, expected {expected}")]
    Length {
        /// What it is.
        what: &'static str,
        /// Its length.
        len: usize,
        /// The length expected.
        expected: usize,
    },
    /// The problem's own evaluation failed (a model's domain error, a failed simulation).
    #[error("{0}")]
    Problem(String),
}

/// A nonlinear program with sparse exact derivatives.
///
/// The patterns must not change between calls. The Hessian is that of the Lagrangian
/// σ·f(x) + Σ λ_i c_i(x), upper triangle, in the order of [`Nlp::hessian_pattern`].
pub trait Nlp: Sync {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Number of constraints.
    fn m(&self) -> usize;
    /// Variable and constraint bounds.
    fn bounds(&self) -> NlpBounds<'_>;
    /// Pattern of ∂c/∂x (m × n).
    fn jacobian_pattern(&self) -> &Pattern;
    /// Upper-triangular pattern of the Hessian of the Lagrangian (n × n).
    fn hessian_pattern(&self) -> &Pattern;
    /// f(x).
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError>;
    /// ∇f(x) into `g`.
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError>;
    /// c(x) into `c`.
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError>;
    /// Values of ∂c/∂x in pattern order into `v`.
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> Result<(), EvalError>;
    /// Values of ∇²(σ f + λᵀc) in pattern order into `v`.
    fn hessian_values(&self, x: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError>;

    /// A positive semidefinite approximation of ∇²(σ f + λᵀc) in the same pattern, with
    /// eigenvalues of its parts at least `margin`, if the problem can provide one better
    /// than the solver's own convexification — typically by clipping each small element
    /// block before assembly (a sum of PSD blocks is PSD, and the sparsity is kept even
    /// where neighbouring blocks share variables). `None` (the default): the solver
    /// convexifies [`Nlp::hessian_values`] itself.
    fn convex_hessian_values(
        &self,
        _x: &[f64],
        _sigma: f64,
        _lambda: &[f64],
        _margin: f64,
        _v: &mut [f64],
    ) -> Option<Result<(), EvalError>> {
        None
    }
}

/// Map a non-finite result to an [`EvalError`] naming what was evaluated and where —
/// for [`Nlp`] implementations to check their outputs.
pub fn finite(what: &str, v: &[f64]) -> Result<(), EvalError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(EvalError::NonFinite { what: what.to_string(), index: i, value: v[i] }),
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
