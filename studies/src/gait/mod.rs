//! Study B: predictive gait with the 9-DOF, 16-muscle gait2d model from random initial
//! guesses, minimum metabolic rate versus minimum effort (`studies.md` §3), on the problem
//! of [`crate::gait_problem`].
//!
//! The study (`study`): starts × objectives through [`crate::batch`], one record per start
//! on disk (`records`), then the summary, the table and the report (`report`, with the
//! lowest `minima`) and the `figures`, rebuilt from whatever records are on disk (so
//! shards and resumed runs give one summary); both read a solution's `cycle`. Every item
//! is re-exported here.

mod cycle;
mod figures;
mod minima;
mod records;
mod report;
mod study;
mod study_config;

pub use cycle::{aligned_to_heel_strike, paper_sign};
pub use figures::*;
pub use records::*;
pub use report::*;
pub use study::*;
pub use study_config::*;
