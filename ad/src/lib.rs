//! # ad — the automatic-differentiation layer
//!
//! Every model in this workspace is written once, generic over a [`Scalar`], and this
//! crate turns such code into exact first and second derivatives:
//!
//! * [`Scalar`]: the bound model code is written against (`num-dual`'s `DualNum` with
//!   `f64` as primitive, `Copy`). Only statically sized duals are `Copy`, which keeps
//!   every derivative evaluation allocation-free.
//! * [`smooth`]: the one smoothing vocabulary shared by all models (the square-root
//!   forms ½(x ± √(x² + ε²)) of Koelewijn et al. 2018, soft-plus, smooth abs, tanh step).
//! * [`VectorFn`] / [`Evaluator`]: a small local function y = f(x) (a few to a few dozen
//!   inputs), and its object-safe `f64` view with dense local Jacobians and Hessians of
//!   wᵀf computed by forward-mode duals ([`derivatives`]).
//! * [`Pattern`] and [`detect`]: structural-zero detection inside a local function (union
//!   over probe points) and CSC patterns; [`assembly`] scatters many local blocks into
//!   a global CSC matrix through index maps built once.
//! * [`structured`]: functions assembled from small additive elements, differentiated
//!   element by element (duals of each element's own width) and composed by the chain
//!   rule, with an element-wise PSD Hessian that keeps the sparsity.
//! * [`check`]: central finite differences against which every derivative in the
//!   workspace is tested.
//!
//! ```
//! use ad::{Scalar, VectorFn, Evaluator};
//! struct Rosenbrock;
//! impl VectorFn for Rosenbrock {
//!     fn n_in(&self) -> usize { 2 }
//!     fn n_out(&self) -> usize { 1 }
//!     fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
//!         let a = -x[0] + 1.0;
//!         let b = x[1] - x[0] * x[0];
//!         y[0] = a * a + b * b * 100.0;
//!     }
//! }
//! let mut jac = [0.0; 2];
//! let mut val = [0.0; 1];
//! Rosenbrock.jacobian(&[1.0, 1.0], &mut val, &mut jac);
//! assert_eq!(jac, [0.0, 0.0]);
//! let mut hess = [0.0; 4];
//! Rosenbrock.hessian(&[1.0, 1.0], &[1.0], &mut hess);
//! assert_eq!(hess, [802.0, -400.0, -400.0, 200.0]);
//! ```
#![warn(missing_docs)]

pub mod assembly;
pub mod bench_support;
pub mod check;
pub mod derivatives;
pub mod detect;
pub mod pattern;
pub mod smooth;
pub mod structured;

pub use derivatives::{Evaluator, SingleWidth, VectorFn};
pub use pattern::Pattern;
pub use structured::{Affine, Composed, Element, ElementSum, RateScaled};

/// Re-exported dual number types (model code never needs to name them).
pub use num_dual::{Derivative, Dual2SVec64, Dual64, DualNum, DualSVec64, HyperDual64, HyperDualSVec64};

/// The scalar type every model function is generic over.
///
/// `f64` for plain values and the statically sized dual numbers of `num-dual` for
/// derivatives. Write constants on the right (`x * 2.0`, `x + 1.0`) and build them with
/// [`Scalar::cst`] where a scalar is needed on its own.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync + 'static {
    /// A constant of this scalar type (no derivative part).
    #[inline]
    fn cst(v: f64) -> Self {
        Self::from(v)
    }
    /// The real (value) part.
    #[inline]
    fn value(&self) -> f64 {
        self.re()
    }
}

impl<T> Scalar for T where T: DualNum<Primitive = f64> + Copy + Send + Sync + 'static {}
