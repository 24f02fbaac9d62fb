//! # studies — the paper's studies as programs
//!
//! One binary per study (`energy_curves`, `reaching`, `gait`, `correlation`), each a thin
//! command line over its module here ([`reaching`], [`gait`], [`correlation`]: a folder
//! per study, a file per job, every item re-exported at the study's module), sharing the
//! parts a user's own study needs too: [`batch`] (parallel, resumable jobs, split between
//! any number of worker processes on one folder), [`subjects`] (virtual subjects),
//! [`stats`] (repeated-measures correlation), [`plot`] and [`render`] (SVG figures and
//! their PNG renderings), [`output`] (CSV and JSON files, written whole and durably through
//! [`durable`]; records keep NaN and ±∞ through [`json_nonfinite`]) and [`error`] (the one error
//! type, [`StudyError`], with what failed and where).
//!
//! # Example
//!
//! The repeated-measures correlation the correlation study reports, on three subjects
//! measured twice each (within each subject y rises with x):
//!
//! ```
//! let subject = ["a", "a", "b", "b", "c", "c"];
//! let x = [1.0, 2.0, 5.0, 6.0, 3.0, 4.0];
//! let y = [2.0, 3.1, 1.0, 2.0, 7.0, 7.9];
//! let r = studies::stats::rm_corr(&subject, &x, &y).unwrap();
//! assert!(r.r > 0.99 && r.dof == 2);
//! ```
#![warn(missing_docs)]

pub mod batch;
pub mod cli;
pub mod config_file;
pub mod correlation;
pub mod durable;
pub mod error;
pub mod gait;
pub mod gait_problem;
pub mod json_nonfinite;
pub mod output;
pub mod plot;
pub mod reaching;
pub mod render;
pub mod stats;
pub mod subjects;

pub use error::StudyError;
