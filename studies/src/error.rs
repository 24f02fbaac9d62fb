//! The studies' one error type. Each variant says what failed and where (file, line,
//! column, setting), and whether it is the user's input or a run that failed: the binaries
//! exit with [`StudyError::exit_code`] (2 for bad input, 1 for a failed run).

use std::path::{Path, PathBuf};

/// What went wrong in a study, and where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A file or folder could not be read, written, created or moved.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was tried: "read", "write", "create", …
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A configuration file is not valid TOML or does not fit the settings (toml names
    /// the line, column and key).
    #[error("config {file}: {reason}")]
    Config {
        /// The file (or "the command line").
        file: String,
        /// What is wrong, with where.
        reason: String,
    },
    /// A setting is out of range.
    #[error("{field} {reason}")]
    Setting {
        /// The setting, as a path of keys (`bounds.hip_deg`, `stages[2].epsilon`).
        field: String,
        /// What it must be, and what it was.
        reason: String,
    },
    /// A data file (CSV table, JSON record) is malformed.
    #[error("{file}{}{}: {reason}", line.map(|l| format!(", line {l}")).unwrap_or_default(),
        column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default())]
    Data {
        /// The file (or the name of data shipped with the crate).
        file: String,
        /// The line (1-based) where known.
        line: Option<usize>,
        /// The column where known.
        column: Option<String>,
        /// What is wrong.
        reason: String,
    },
    /// An output folder holds results of other settings, or is missing what a step needs.
    #[error("{}: {reason}", dir.display())]
    OutputFolder {
        /// The folder.
        dir: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// A model's parameters or inputs are invalid.
    #[error("{context}: {source}")]
    Model {
        /// Which model or subject.
        context: String,
        /// The model's own error.
        #[source]
        source: models::ModelError,
    },
    /// The optimal-control problem could not be set up.
    #[error("{context}: {source}")]
    Problem {
        /// Which problem or stage.
        context: String,
        /// The transcription's own error.
        #[source]
        source: transcription::ProblemError,
    },
    /// A trajectory file could not be read or written, or does not fit the problem.
    #[error(transparent)]
    Trajectory(#[from] transcription::TrajectoryError),
    /// A figure could not be rendered.
    #[error("{}: {reason}", path.display())]
    Render {
        /// The image file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A statistic cannot be computed from the data given.
    #[error("{function}: {reason}")]
    Statistics {
        /// The statistic.
        function: &'static str,
        /// Why not.
        reason: String,
    },
    /// A run could not be completed (a solve that cannot start, a study with nothing to
    /// compute, results that changed while it ran).
    #[error("{0}")]
    Run(String),
    /// An error with the step that met it (a subject, a condition, a stage).
    #[error("{context}: {source}")]
    Within {
        /// The step.
        context: String,
        /// What went wrong in it.
        #[source]
        source: Box<StudyError>,
    },
}

/// A study's result.
pub type Result<T, E = StudyError> = std::result::Result<T, E>;

impl StudyError {
    /// An I/O failure on `path`.
    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        Self::Io { action, path: path.to_path_buf(), source }
    }
    /// A setting out of range: `field` and what it must be.
    pub fn setting(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Setting { field: field.into(), reason: reason.into() }
    }
    /// A malformed data file, with the line and column where known.
    pub fn data(file: impl Into<String>, line: Option<usize>, column: Option<&str>, reason: impl Into<String>) -> Self {
        Self::Data { file: file.into(), line, column: column.map(str::to_string), reason: reason.into() }
    }
    /// A model error in `context`.
    pub fn model(context: impl Into<String>, source: models::ModelError) -> Self {
        Self::Model { context: context.into(), source }
    }
    /// A problem-building error in `context`.
    pub fn problem(context: impl Into<String>, source: transcription::ProblemError) -> Self {
        Self::Problem { context: context.into(), source }
    }
    /// A run that could not be completed.
    pub fn run(reason: impl Into<String>) -> Self {
        Self::Run(reason.into())
    }
    /// This error inside `context` (the subject, condition or stage it arose in).
    pub fn within(self, context: impl Into<String>) -> Self {
        Self::Within { context: context.into(), source: Box::new(self) }
    }
    /// Whether the user's input is at fault (a config, a setting, a data file, an output
    /// folder of other settings, invalid parameters) rather than a run.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Config { .. } | Self::Setting { .. } | Self::Data { .. } | Self::OutputFolder { .. } => true,
            Self::Model { source, .. } => !matches!(source, models::ModelError::Input { .. }),
            Self::Problem { .. } => true,
            Self::Within { source, .. } => source.is_bad_input(),
            Self::Io { .. } | Self::Trajectory(_) | Self::Render { .. } | Self::Statistics { .. } | Self::Run(_) => {
                false
            }
        }
    }
    /// The exit code of a binary that stops on this error: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        if self.is_bad_input() {
            2
        } else {
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_what_and_where_and_exit_codes_tell_input_from_runs() {
        let e = StudyError::data("walk.csv", Some(12), Some("hip_mean_deg"), "not a number: `x`");
        assert_eq!(e.to_string(), "walk.csv, line 12, column `hip_mean_deg`: not a number: `x`");
        assert_eq!(e.exit_code(), 2);
        let e = StudyError::setting("stages[1].epsilon", "must be positive, got -1").within("conditions[2] (walking)");
        assert_eq!(e.to_string(), "conditions[2] (walking): stages[1].epsilon must be positive, got -1");
        assert_eq!(e.exit_code(), 2);
        let e = StudyError::io("write", Path::new("/x/y.json"), std::io::Error::other("disk full"));
        assert_eq!(e.to_string(), "cannot write /x/y.json: disk full");
        assert_eq!(e.exit_code(), 1);
        assert_eq!(StudyError::run("no stage was run").exit_code(), 1);
        assert_eq!(StudyError::data("f.csv", None, None, "empty").to_string(), "f.csv: empty");
    }
}
