//! The interface between a dynamic model and the transcription: a model in implicit form
//! 0 = f(x, ẋ, u), written once for every scalar type, with names, bounds and scales of its
//! variables.

use ad::{Element, ElementSum, Scalar, VectorFn};
use std::sync::Arc;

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
    /// The residual as a sum of small elements over the point `[x | ẋ | u]`, if the model
    /// offers one (see [`Part`]): the transcription then differentiates element by
    /// element and convexifies each element's Hessian, which is far cheaper and keeps the
    /// Hessian sparse. `None` (the default): the residual is differentiated as a whole,
    /// which is exact but costs dense duals over all inputs.
    fn elements(&self) -> Option<Arc<ElementSum>> {
        None
    }
}

/// A typed piece of a model's residual: a [`VectorFn`] with the point entries it reads and
/// the residual rows it adds to. A model that lists its residual as such parts gets both
/// its plain residual ([`sum_parts`]) and its structured derivatives ([`element_sum`])
/// from the same list, so the structure is declared once.
#[derive(Clone, Debug)]
pub struct Part<F> {
    /// The function.
    pub f: F,
    /// Indices into the point `[x | ẋ | u]`.
    pub inputs: Vec<usize>,
    /// Residual rows the outputs are added to.
    pub outputs: Vec<usize>,
}

/// The residual as the sum of `parts`, for any scalar type.
pub fn sum_parts<D: Scalar, F: VectorFn>(parts: &[Part<F>], x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
    let (nx, nu) = (x.len(), u.len());
    f.fill(D::cst(0.0));
    let mut lx: Vec<D> = Vec::with_capacity(32);
    let mut ly: Vec<D> = Vec::with_capacity(16);
    for p in parts {
        lx.clear();
        lx.extend(p.inputs.iter().map(|&i| {
            if i < nx {
                x[i]
            } else if i < 2 * nx {
                xd[i - nx]
            } else {
                debug_assert!(i < 2 * nx + nu);
                u[i - 2 * nx]
            }
        }));
        ly.clear();
        ly.resize(p.outputs.len(), D::cst(0.0));
        p.f.eval(&lx, &mut ly);
        for (&r, v) in p.outputs.iter().zip(&ly) {
            f[r] += *v;
        }
    }
}

/// The [`ElementSum`] of `parts` over the point of a model with this layout. Sparsity is
/// detected at a few points inside the layout's bounds (ẋ within ±10 per second of each
/// state's range).
pub fn element_sum<F: VectorFn + Clone + 'static>(layout: &Layout, parts: &[Part<F>]) -> ElementSum {
    element_sum_rows(layout, parts, layout.residuals.len())
}

/// [`element_sum`] for parts that add into `rows` outputs of their own (e.g. the one row of
/// an objective's integrand) instead of the model's residual rows.
pub fn element_sum_rows<F: VectorFn + Clone + 'static>(layout: &Layout, parts: &[Part<F>], rows: usize) -> ElementSum {
    let box_of = |v: &VarInfo| {
        let lo = if v.lower.is_finite() { v.lower } else { -1.0 };
        let hi = if v.upper.is_finite() { v.upper } else { lo + 2.0 };
        (lo, hi)
    };
    let mut lo = Vec::new();
    let mut hi = Vec::new();
    for v in &layout.states {
        let (l, h) = box_of(v);
        lo.push(l);
        hi.push(h);
    }
    for v in &layout.states {
        let (l, h) = box_of(v);
        lo.push(-10.0 * (h - l).max(1.0));
        hi.push(10.0 * (h - l).max(1.0));
    }
    for v in &layout.controls {
        let (l, h) = box_of(v);
        lo.push(l);
        hi.push(h);
    }
    let probes = ad::detect::probe_points(&lo, &hi, 4, 29);
    let elements = parts
        .iter()
        .map(|p| {
            let local: Vec<Vec<f64>> = probes.iter().map(|q| p.inputs.iter().map(|&i| q[i]).collect()).collect();
            Element::new(p.f.clone(), p.inputs.clone(), p.outputs.clone(), &local)
        })
        .collect();
    ElementSum::new(lo.len(), rows, elements)
}
