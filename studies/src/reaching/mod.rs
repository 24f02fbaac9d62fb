//! Study A: the single-joint reaching task, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). The binary `reaching` is a thin command line over [`run`].
//!
//! The parts: [`goals`], [`config`], [`problem`], [`solve`](mod@solve) (one solve, and the coarse-to-fine
//! sequence), [`solution`], [`study`] and [`figures`](mod@figures). Every item is re-exported here.

pub mod config;
pub mod figures;
pub mod goals;
pub mod problem;
pub mod solution;
pub mod solve;
pub mod study;

pub use config::*;
pub use figures::figures;
pub use goals::*;
pub use problem::*;
pub use solution::*;
pub use solve::*;
pub use study::*;
