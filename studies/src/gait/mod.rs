//! Study B: predictive gait with the 9-DOF, 16-muscle gait2d model from random initial
//! guesses, minimum metabolic rate versus minimum effort (`studies.md` §3).
//!
//! The problem (`problem_config`, `problem`): one half cycle of a left/right symmetric
//! gait on backward-Euler nodes, closed by the mirror map (the node after the last is the
//! first node with left and right swapped and the hip moved forward by v·T/2), solved in
//! stages (contact, mesh, ε and regularisation continuation), each warm-started from the
//! last. [`solve_start`] runs one seeded start through its stages (`solve`).
//!
//! The study (`study`): starts × objectives through [`crate::batch`], one record per start
//! on disk (`records`), then the summary, the table and the report (`report`, with the
//! lowest `minima`) and the `figures`, rebuilt from whatever records are on disk (so
//! shards and resumed runs give one summary); both read a solution's `cycle`. Every item
//! is re-exported here.

mod cycle;
mod data;
mod evaluate;
mod figures;
mod full_cycle;
mod guess;
mod minima;
mod objective;
mod plausibility;
mod problem;
mod problem_config;
mod records;
mod report;
mod solve;
mod study;
mod study_config;

pub use cycle::{aligned_to_heel_strike, paper_sign};
pub use data::*;
pub use evaluate::*;
pub use figures::*;
pub use full_cycle::*;
pub use guess::*;
pub use objective::*;
pub use plausibility::*;
pub use problem::*;
pub use problem_config::*;
pub use records::*;
pub use report::*;
pub use solve::*;
pub use study::*;
pub use study_config::*;
