//! Newton steps for a fixed active set: one sparse LDLᵀ factorisation per SQP iteration
//! instead of a trust-region QP (~20 interior-point iterations, each a factorisation).
//!
//! Once the QP steps stop changing which bounds are active, the SQP step is the Newton
//! step of the equality-constrained problem in the free variables, with the exact Hessian
//! of the Lagrangian (IPOPT's primal-dual system without the barrier):
//!
//! ```text
//! [ W_FF + δ_w I   J_EFᵀ  ] [ d_F ]     [ −∇f_F − W_FA d_A      ]
//! [ J_EF          −δ_c I  ] [ λ_E ]  =  [ −(c_E − t_E) − J_EA d_A ]
//! ```
//!
//! F are the free variables, A the variables held on a bound (d_A moves them onto it), E
//! the equality rows and the inequality rows active at one side t. δ_w is raised until the
//! matrix has the inertia of a minimum ([`crate::kkt`]), so the exact curvature is kept
//! wherever it is already convex on the constraints' null space; the convexified Hessian
//! of the QP steps has lost most of it (‖H − H₊‖_F/‖H‖_F ≈ 0.9 on the gait NLP), and with
//! it the fast local convergence (measured on HS106: 70 instead of 320 iterations).
//!
//! The step is used only if it confirms its active set: free variables stay inside their
//! bounds, held variables and active rows have multipliers of the right sign, dropped
//! rows stay satisfied. Otherwise the set is corrected (a few rounds) or the SQP falls
//! back to its QP step. Acceptance is an Armijo backtracking on the same ℓ1 merit
//! function as the QP steps, with one second-order correction at the full step.

mod active_set;
mod projector;
mod step;
mod system;
#[cfg(test)]
mod tests;

pub(crate) use active_set::{ActiveSet, StepFacts};
pub(crate) use projector::Projector;
pub(crate) use step::{Counters, Iterate, MeritPenalty, NewtonSteps, PROX_MAX_RETRY};
pub(crate) use system::{sym_upper_mul, NewtonSystem, SystemCache};

/// No KKT row or slot.
const NONE: usize = usize::MAX;
