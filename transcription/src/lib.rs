//! # transcription — direct collocation of implicit dynamics
//!
//! An [`OcpProblem`] (a [`models::Model`] in implicit form 0 = f(x, ẋ, u), a mesh, a
//! scheme, goals, bounds and a boundary condition) becomes a [`Transcription`], which
//! implements [`solvers::Nlp`] with exact sparse Jacobians and Hessians.
//!
//! Variables are the states and controls at the nodes; ẋ is not a variable but the
//! scheme's difference quotient, so each *interval* block involves the variables of two
//! neighbouring nodes `[x_a, u_a, x_b, u_b]`:
//!
//! * [`Scheme::BackwardEuler`] (the paper's): f(x_b, (x_b − x_a)/h, u_b) = 0;
//! * [`Scheme::Midpoint`] (the implicit midpoint / trapezoidal-type rule of gait2d's
//!   optimisation code): f((x_a + x_b)/2, (x_b − x_a)/h, (u_a + u_b)/2) = 0.
//!
//! Integral goals are evaluated at the same (x, ẋ, u) as the dynamics and weighted by h,
//! so the objective and the dynamics see the same velocities. A periodic boundary closes
//! the last interval onto the first node through a signed permutation and shift of the
//! states (left/right symmetry of a half gait cycle, a forward translation).
//!
//! Derivatives come from `ad` on each small interval block (dense local duals), are
//! assembled into global CSC matrices through index maps built once, and the Hessian can
//! be convexified *per interval block* before assembly ([`solvers::Nlp::convex_hessian_values`]):
//! the sum of PSD blocks is PSD and the banded sparsity survives. Variables are scaled by
//! the model's scales; residual rows by the model's residual scales.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

mod blocks;
mod problem;
mod trajectory;

pub use blocks::{EndpointGoal, Goal, IntervalPoint, NodeGoal, PathConstraint};
pub use problem::{Boundary, OcpProblem, ProblemError, Scheme, StateMap, Transcription};
pub use trajectory::{Trajectory, TrajectoryError};
