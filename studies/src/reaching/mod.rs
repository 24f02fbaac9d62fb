//! Study A: the single-joint reaching task, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). The binary `reaching` is a thin command line over [`run`].
//!
//! The parts: [`goals`], [`config`], [`problem`], [`solve`](mod@solve) (one solve, and the coarse-to-fine
//! sequence), [`solution`] and [`study`]. Every item is re-exported here.

pub mod config;
pub mod goals;
pub mod problem;
pub mod solution;
pub mod solve;
pub mod study;

pub use config::*;
pub use goals::*;
pub use problem::*;
pub use solution::*;
pub use solve::*;
pub use study::*;
