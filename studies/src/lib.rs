//! # studies — the paper's studies as programs
//!
//! One binary per study (`energy_curves`, `reaching`, `gait`, `correlation`), each a thin
//! command line over its module here ([`reaching`], [`gait`] with [`gait_study`],
//! [`correlation`]), sharing the parts a user's own study needs too: [`batch`] (parallel,
//! resumable, shardable jobs), [`subjects`] (virtual subjects), [`stats`]
//! (repeated-measures correlation), [`plot`] (SVG figures without any system library) and
//! [`output`] (CSV and JSON files).
#![warn(missing_docs)]

pub mod batch;
pub mod correlation;
pub mod gait;
pub mod gait_study;
pub mod output;
pub mod plot;
pub mod reaching;
pub mod stats;
pub mod subjects;
