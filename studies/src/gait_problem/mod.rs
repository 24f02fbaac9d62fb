//! The predictive gait problem with gait2d, as the gait study, the correlation study and a
//! user's own study use it.
//!
//! The problem (`problem_config`, `problem`): one half cycle of a left/right symmetric
//! gait on backward-Euler nodes, closed by the mirror map (the node after the last is the
//! first node with left and right swapped and the hip moved forward by v·T/2), with an
//! objective (`objective`), solved in stages (contact, mesh, ε and regularisation
//! continuation), each warm-started from the last, from a random or a data guess
//! (`guess`, `data`). [`solve_start`] runs one start through its stages (`solve`);
//! [`evaluate`] unfolds a solution into the whole cycle (`full_cycle`), checks that it is
//! a plausible gait (`plausibility`) and computes its metabolic rates. Every item is
//! re-exported here.

mod data;
mod evaluate;
mod full_cycle;
mod guess;
mod objective;
mod plausibility;
mod problem;
mod problem_config;
mod solve;

pub use data::*;
pub use evaluate::*;
pub use full_cycle::*;
pub use guess::*;
pub use objective::*;
pub use plausibility::*;
pub use problem::*;
pub use problem_config::*;
pub use solve::*;
