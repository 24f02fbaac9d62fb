//! Writing result files: CSV tables and JSON summaries, into folders created on demand.

use crate::error::StudyError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The program version recorded in every result file.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Create `dir` (and parents) and return it.
///
/// # Errors
/// The I/O error, with the folder named.
pub fn ensure_dir(dir: &Path) -> Result<PathBuf, StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create the output folder", dir, e))?;
    Ok(dir.to_path_buf())
}

/// Write a CSV file with a header row and numeric columns of equal length (atomically).
///
/// # Errors
/// Mismatched column lengths or an I/O error, with the file named.
pub fn write_csv(path: &Path, header: &[&str], columns: &[&[f64]]) -> Result<(), StudyError> {
    if header.len() != columns.len() {
        return Err(StudyError::run(format!(
            "{}: {} header names for {} columns",
            path.display(),
            header.len(),
            columns.len()
        )));
    }
    let n = columns.first().map_or(0, |c| c.len());
    if let Some(c) = columns.iter().position(|c| c.len() != n) {
        return Err(StudyError::run(format!(
            "{}: column `{}` has {} rows, expected {n}",
            path.display(),
            header[c],
            columns[c].len()
        )));
    }
    let mut s = header.join(",");
    s.push('\n');
    for i in 0..n {
        for (k, c) in columns.iter().enumerate() {
            if k > 0 {
                s.push(',');
            }
            let _ = write!(s, "{}", c[i]);
        }
        s.push('\n');
    }
    crate::durable::write_atomic(path, s.as_bytes())
}

/// Write pretty-printed JSON (atomically: a reader sees the old file or the new one whole).
///
/// # Errors
/// An I/O error, with the file named.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), StudyError> {
    crate::durable::write_atomic(path, (json_text(value) + "\n").as_bytes())
}

/// A JSON value as pretty-printed text (a `Value` always serialises).
pub fn json_text(value: &serde_json::Value) -> String {
    format!("{value:#}")
}

/// Deserialize a number that JSON holds as `null` when it was not finite (serde_json writes
/// NaN and ±∞ as `null`) back into NaN, so that a record with an undefined value (e.g. the
/// violation of a solve without stages) reads back instead of making the record unreadable.
///
/// # Errors
/// A value that is neither a number nor `null`.
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize as _;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}
