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
//!
//! # Example
//!
//! A double integrator (ẍ = u) moved from rest at 0 to rest at 1 in 1 s with minimal
//! ∫u² dt, whose continuous optimum is 12:
//!
//! ```
//! use ad::Scalar;
//! use models::{Layout, Model, VarInfo};
//! use solvers::{NoObserver, Sqp, SqpSettings, SqpStatus};
//! use transcription::{Goal, IntervalPoint, OcpProblem};
//!
//! struct DoubleIntegrator(Layout);
//! impl Model for DoubleIntegrator {
//!     fn layout(&self) -> &Layout { &self.0 }
//!     fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
//!         f[0] = xd[0] - x[1]; // ẋ = v
//!         f[1] = xd[1] - u[0]; // v̇ = u
//!     }
//! }
//! struct Effort;
//! impl Goal<DoubleIntegrator> for Effort {
//!     fn name(&self) -> &str { "u^2" }
//!     fn integrand<D: Scalar>(&self, _: &DoubleIntegrator, p: &IntervalPoint<'_, D>) -> D { p.u[0] * p.u[0] }
//! }
//!
//! let layout = Layout {
//!     states: vec![VarInfo::new("x", -2.0, 2.0, 1.0), VarInfo::new("v", -5.0, 5.0, 1.0)],
//!     controls: vec![VarInfo::new("u", -50.0, 50.0, 10.0)],
//!     residuals: vec![VarInfo::new("kinematics", 0.0, 0.0, 1.0), VarInfo::new("dynamics", 0.0, 0.0, 1.0)],
//! };
//! let nodes = 21;
//! let mut p = OcpProblem::new(DoubleIntegrator(layout), nodes, 1.0);
//! p.add_goal(Effort, 1.0);
//! p.set_node_bounds(0, "x", 0.0, 0.0)?.set_node_bounds(0, "v", 0.0, 0.0)?;
//! p.set_node_bounds(nodes - 1, "x", 1.0, 1.0)?.set_node_bounds(nodes - 1, "v", 0.0, 0.0)?;
//! let nlp = p.transcribe()?;
//! let guess = nlp.pack(&vec![vec![0.0; 3]; nodes]);
//! let r = Sqp::new(SqpSettings::default()).solve(&nlp, &guess, &mut NoObserver);
//! assert_eq!(r.status, SqpStatus::Converged);
//! assert!((r.objective - 12.0).abs() < 2.0, "{}", r.objective);
//! # Ok::<(), transcription::ProblemError>(())
//! ```
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

mod blocks;
mod mesh;
mod problem;
mod trajectory;

pub use blocks::{EndpointGoal, Goal, IntervalPoint, NodeGoal, PathConstraint};
pub use mesh::{Boundary, Scheme, StateMap};
pub use problem::{OcpProblem, ProblemError, Transcription};
pub use trajectory::{Trajectory, TrajectoryError};
