//! Study C: does the continuous energy model agree with the original? Virtual subjects
//! (height, mass and every muscle parameter drawn around their nominal values) walk and
//! run at four speeds; each gait is solved with muscular effort plus tracking of measured
//! gait data, the speed imposed by the periodicity and the duration free
//! (`studies.md` §4). The cost of transport of every solution under the continuous and the
//! original model is then compared with a repeated-measures correlation
//! ([`crate::stats::rm_corr`]).
//!
//! The problems are those of the gait study ([`crate::gait_problem::build_with`]: the half cycle,
//! mirror periodicity, bounds, homotopy stages) with a different objective:
//!
//! J = W_effort · mean over nodes of Σ_j a_j² + mean over nodes and tracked signals of
//! ((y − ȳ)/σ)²,
//!
//! where the tracked signals are the hip, knee and ankle angles and the horizontal and
//! vertical ground reaction forces (in body weights) of both legs, the left leg tracking
//! the right leg's data half a cycle later (the data files of the running condition have
//! the right leg only). Node k of the half cycle sits at the fraction k/(2N) of the
//! measured cycle whatever the duration, so the tracking does not depend on T.
//!
//! Where the solves start: a reference subject (the distribution's mean height and mass,
//! nominal muscles) is solved first from the data, its faster speeds from its slower
//! solutions; then each subject at each condition starts from the reference's solution
//! there ([`reference_guess`]), one batch job per simulation. The subjects differ by a few
//! per cent, so these starts are close, and all subjects start alike.
//!
//! The parts: `data` and `tracking` (what is tracked, the objective), `config`,
//! `reference` and `simulation` (how one simulation starts and runs), `continuation`
//! and `retries` (second chances), `study` (the batch), `records`, `report` and
//! `figures`. Every item is re-exported here.

mod config;
mod continuation;
mod data;
mod figures;
mod records;
mod reference;
mod report;
mod retries;
mod simulation;
mod start;
mod study;
#[cfg(test)]
mod tests;
mod tracking;

pub use config::*;
pub use continuation::*;
pub use data::*;
pub use figures::*;
pub use records::*;
pub use reference::*;
pub use report::*;
pub use simulation::*;
pub use start::*;
pub use study::*;
pub use tracking::*;
