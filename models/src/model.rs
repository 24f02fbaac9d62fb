//! The interface between a dynamic model and the transcription: a model in implicit form
//! 0 = f(x, ẋ, u), written once for every scalar type, with names, bounds and scales of its
//! variables.

use ad::Scalar;

/// Name, default bounds and scale of one variable (or residual row).
#[derive(Clone, Debug, PartialEq)]
pub struct VarInfo {
    /// Name used in output files.
    pub name: String,
    /// Default lower bound.
    pub lower: f64,
    /// Default upper bound.
    pub upper: f64,
    /// Typical magnitude, used to scale the variable (or residual) in the NLP.
    pub scale: f64,
}

impl VarInfo {
    /// A variable with bounds and scale.
    pub fn new(name: impl Into<String>, lower: f64, upper: f64, scale: f64) -> Self {
        Self { name: name.into(), lower, upper, scale }
    }
}

/// The variables of a model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Layout {
    /// States x (and, implicitly, their derivatives ẋ).
    pub states: Vec<VarInfo>,
    /// Controls u.
    pub controls: Vec<VarInfo>,
    /// Residual rows f (one per state); `lower`/`upper` are ignored, `scale` divides the row.
    pub residuals: Vec<VarInfo>,
}

impl Layout {
    /// Index of the state called `name`.
    pub fn state(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|v| v.name == name)
    }
    /// Index of the control called `name`.
    pub fn control(&self, name: &str) -> Option<usize> {
        self.controls.iter().position(|v| v.name == name)
    }
}

/// A dynamic model in implicit form 0 = f(x, ẋ, u).
///
/// Implementations must be pure and smooth where an optimiser will use them (use
/// [`ad::smooth`] instead of branches on variables).
pub trait Model: Send + Sync + 'static {
    /// Names, bounds and scales.
    fn layout(&self) -> &Layout;
    /// The implicit dynamics residual; `f.len() == layout().residuals.len()`.
    fn residual<D: Scalar>(&self, x: &[D], xdot: &[D], u: &[D], f: &mut [D]);
}
