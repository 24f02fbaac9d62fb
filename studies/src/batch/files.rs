//! Files written so that a reader sees them whole or not at all.

use crate::error::StudyError;
use std::path::Path;

/// Write `bytes` to `path` atomically (temporary file in the same folder, then rename).
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let dir = path
        .parent()
        .ok_or_else(|| StudyError::OutputFolder { dir: path.to_path_buf(), reason: "has no parent folder".into() })?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("record");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| StudyError::io("write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| StudyError::io("replace", path, e))
}

/// Write a trajectory as `dir/name` atomically (a temporary file, then a rename), so a
/// job's CSV is either complete or absent.
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_trajectory_atomic(dir: &Path, name: &str, t: &transcription::Trajectory) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    t.write_csv(&tmp)?;
    let path = dir.join(name);
    std::fs::rename(&tmp, &path).map_err(|e| StudyError::io("replace", &path, e))
}
