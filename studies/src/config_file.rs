//! Reading the studies' TOML configuration files, with errors that name the file (and,
//! from toml, the line, column and key).

use crate::error::StudyError;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Read the file at `path` and `parse` its text (given the text and the file's name).
///
/// # Errors
/// The file cannot be read ([`StudyError::Config`], bad input), or `parse`'s error.
pub fn read<T>(path: &Path, parse: impl FnOnce(&str, &str) -> Result<T, StudyError>) -> Result<T, StudyError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| StudyError::Config { file: file.clone(), reason: format!("cannot read: {e}") })?;
    parse(&text, &file)
}

/// Parse TOML text into settings (with `deny_unknown_fields`, unknown keys are errors).
///
/// # Errors
/// The TOML error as [`StudyError::Config`] with `file` named.
pub fn parse<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, StudyError> {
    toml::from_str(text).map_err(|e| toml_error(file, &e))
}

/// A TOML error of `file`.
pub fn toml_error(file: &str, e: &dyn std::fmt::Display) -> StudyError {
    StudyError::Config { file: file.into(), reason: e.to_string() }
}
