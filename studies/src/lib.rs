//! # studies — the paper's studies as programs
//!
//! One binary per study (`energy_curves`, and the reaching, gait and correlation studies
//! as they land), sharing output helpers: [`plot`] writes SVG figures without any system
//! library, [`output`] writes CSV and JSON files and reports where they went.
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
