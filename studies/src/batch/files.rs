//! Files written so that a reader sees them whole or not at all ([`crate::durable`]).

use crate::error::StudyError;
use std::path::Path;

pub use crate::durable::write_atomic;

/// Write a trajectory as `dir/name` atomically and durably, so a job's CSV is either
/// complete or absent.
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_trajectory_atomic(dir: &Path, name: &str, t: &transcription::Trajectory) -> Result<(), StudyError> {
    write_atomic(&dir.join(name), t.csv_text().as_bytes())
}
