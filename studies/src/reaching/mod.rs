//! Study A: the single-joint reaching task, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). The binary `reaching` is a thin command line over [`run`].
//!
//! The parts: `goals`, `config`, `problem`, `solve` (one solve, and the coarse-to-fine
//! sequence), `solution`, `study` and `figures`. Every item is re-exported here.

mod config;
mod figures;
mod goals;
mod problem;
mod solution;
mod solve;
mod study;

pub use config::*;
pub use figures::figures;
pub use goals::*;
pub use problem::*;
pub use solution::*;
pub use solve::*;
pub use study::*;
