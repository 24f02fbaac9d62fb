//! # solvers — nonlinear programming by SQP on clarabel QPs
//!
//! [`Nlp`] is the interface between a problem (e.g. a direct-collocation transcription)
//! and a solver: dimensions, bounds, values, and sparse first and second derivatives with
//! patterns fixed before the first iteration. `solvers` never sees a model.
//!
//! [`Sqp`] is a trust-region Sℓ1QP method (Fletcher's sequential ℓ1 quadratic
//! programming): every subproblem minimises a quadratic model of the exact penalty
//! function f + ν·‖constraint violation‖₁ inside an ℓ∞ trust region. The subproblem is an
//! *elastic* QP (slacks on the linearised constraints), so it is feasible even where the
//! linearisation is inconsistent, e.g. at an initial guess without control authority. The
//! penalty ν is steered (Byrd, Nocedal & Waltz 2008) by a feasibility LP so that every
//! step makes the linearised infeasibility progress that is achievable; this is the
//! feasibility-restoration behaviour, built into every step. The Hessian of the Lagrangian
//! is exact and made positive semidefinite block by block ([`convexify`]), so the QP keeps
//! its sparsity. A second-order correction counters the Maratos effect.
//!
//! A trial step is accepted when it reduces the merit function enough (the ratio test),
//! or the worst merit value of the last few iterates (non-monotone, Toint 1997), or when a
//! filter of (violation, objective) pairs accepts it (Wächter & Biegler 2006, with the
//! violation allowed to grow at most tenfold per step). The filter matters near
//! feasibility, where ν ≫ ‖λ‖∞ makes the merit function count second-order constraint
//! errors far more than the objective decrease that the step achieves.
//!
//! Before the QP, an iteration may try a *Newton step*: the equality-constrained KKT
//! system of the current active set with the exact Hessian, factorised once by faer's
//! sparse LDLᵀ ([`kkt`]), the Hessian shifted only until the matrix has the inertia of a
//! minimum (as in IPOPT), accepted by an Armijo line search on the same merit function.
//! It is taken only if it confirms its active set (a few rounds of correction allowed);
//! otherwise the QP step is taken and the next attempt waits. Its line search projects
//! each trial point back onto the active rows with the same factor.
//!
//! A QP step whose trial point is rejected because its violation grew is first projected
//! back onto the constraints (Gauss–Newton steps on the Jacobian at the iterate, one
//! sparse factorisation): on strongly curved constraints (muscle contraction dynamics)
//! the violation grows with the square of the step while the objective falls linearly.
//!
//! A solve stops as *converged* at the tolerances, or as *acceptable* when a run of
//! iterates meets looser tolerances and the objective no longer changes (IPOPT's
//! "solved to acceptable level"): some transcriptions slide along a flat valley for
//! hundreds of iterations with the dual infeasibility just above the tolerance.
//!
//! # References
//! * R. Fletcher, *Practical Methods of Optimization*, 2nd ed., Wiley 1987, ch. 14.
//! * R. H. Byrd, J. Nocedal, R. A. Waltz, "Steering exact penalty methods for nonlinear
//!   programming", Optimization Methods & Software 23 (2008).
//! * A. Wächter, L. T. Biegler, "On the implementation of an interior-point filter
//!   line-search algorithm", Math. Programming 106 (2006) — the scaled KKT error and the
//!   filter used here.
//! * Ph. L. Toint, "Non-monotone trust-region algorithms for nonlinear optimization subject
//!   to convex constraints", Math. Programming 77 (1997).
//!
//! # Example
//!
//! min x₀² + x₁² subject to x₀ + x₁ = 1, written once as a generic function (outputs
//! `[f, c]`) and solved from (3, −1):
//!
//! ```
//! use ad::{Scalar, VectorFn};
//! use solvers::{DenseNlp, NoObserver, Sqp, SqpSettings, SqpStatus};
//!
//! struct Problem;
//! impl VectorFn for Problem {
//!     fn n_in(&self) -> usize { 2 }
//!     fn n_out(&self) -> usize { 2 }
//!     fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
//!         y[0] = x[0] * x[0] + x[1] * x[1];
//!         y[1] = x[0] + x[1];
//!     }
//! }
//! let inf = f64::INFINITY;
//! let nlp = DenseNlp::new(Problem, vec![-inf; 2], vec![inf; 2], vec![1.0], vec![1.0]);
//! let r = Sqp::new(SqpSettings::default()).solve(&nlp, &[3.0, -1.0], &mut NoObserver);
//! assert_eq!(r.status, SqpStatus::Converged);
//! assert!((r.x[0] - 0.5).abs() < 1e-6 && (r.x[1] - 0.5).abs() < 1e-6);
//! assert!((r.objective - 0.5).abs() < 1e-6);
//! ```
#![warn(missing_docs)]
// Index loops mirror the mathematics of sparse and dense linear algebra here.
#![allow(clippy::needless_range_loop)]

pub mod convexify;
mod debug;
pub mod dense;
mod fixed;
pub mod kkt;
mod newton;
pub mod nlp;
pub mod qp;
mod restoration;
pub mod sqp;

pub use dense::DenseNlp;
pub use nlp::{EvalError, Nlp, NlpBounds};
pub use qp::{ClarabelQp, KktFactor, Qp, QpError, QpSolution, QpSolver, Refinement};
pub use sqp::settings::{
    Acceptance, Convexification, Experimental, NewtonSteps, Penalty, Restoration, Scaling, Termination, TrustRegion,
};
pub use sqp::{
    IterInfo, NoObserver, Observer, SettingsError, Sqp, SqpResult, SqpSettings, SqpStats, SqpStatus, TablePrinter,
};
