//! Jobs that ended without a record: `DIR/<job id>.failed`, a small JSON note of why (the
//! error, the panic's message, or the workers that died running it), so that every worker,
//! `--report-only` and the summary see the failure, and the exit status can say so. A
//! rerun tries the job again; its note is removed once a record is written.

use crate::durable::{unique_token, write_atomic};
use crate::error::StudyError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The suffix of a failed job's note.
pub const FAILURE_SUFFIX: &str = ".failed";

/// How a job failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// The job returned an error (a problem that cannot be built, a file that cannot be
    /// written).
    Error,
    /// The job panicked (a bug: the message says where).
    Panic,
    /// Workers died while running it (killed, out of memory, a lost node) as many times
    /// as the batch allows.
    WorkerDied,
}

impl FailureKind {
    /// The kind as written in notes and summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Error => "error",
            Self::Panic => "panic",
            Self::WorkerDied => "worker_died",
        }
    }
}

/// A failed job's note.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct JobFailure {
    /// The job id.
    pub job: String,
    /// How it failed.
    pub kind: FailureKind,
    /// The error or panic message, or which worker died last.
    pub message: String,
    /// The worker (`host:pid`) that wrote the note.
    pub worker: String,
    /// Workers that started the job before it was given up (1 unless workers died).
    pub attempts: u32,
    /// Unique to this note, so that a worker can tell a failure written during its own run
    /// from one it found on disk when it began.
    pub token: String,
}

impl std::fmt::Display for JobFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({}): {}", self.job, self.kind.as_str(), self.message)
    }
}

impl JobFailure {
    /// A new note for job `id`.
    pub fn new(id: &str, kind: FailureKind, message: impl Into<String>, worker: &str, attempts: u32) -> Self {
        Self {
            job: id.to_string(),
            kind,
            message: message.into(),
            worker: worker.to_string(),
            attempts,
            token: unique_token(),
        }
    }
}

/// The note of job `id` in `dir`.
pub fn failure_path(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}{FAILURE_SUFFIX}"))
}

/// Write a failed job's note (atomically: a reader sees it whole or not at all).
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_failure(dir: &Path, failure: &JobFailure) -> Result<(), StudyError> {
    let text = serde_json::to_string_pretty(failure)
        .map_err(|e| StudyError::run(format!("cannot write the failure of {}: {e}", failure.job)))?;
    write_atomic(&failure_path(dir, &failure.job), text.as_bytes())
}

/// The note of job `id`, if there is one. A note that cannot be parsed still names a
/// failure.
pub fn read_failure(dir: &Path, id: &str) -> Option<JobFailure> {
    let path = failure_path(dir, id);
    let text = std::fs::read_to_string(&path).ok()?;
    Some(serde_json::from_str(&text).unwrap_or_else(|e| JobFailure {
        job: id.to_string(),
        kind: FailureKind::Error,
        message: format!("(its note {} cannot be read: {e})", path.display()),
        worker: String::new(),
        attempts: 0,
        token: crate::durable::checksum(text.as_bytes()),
    }))
}

/// Remove job `id`'s note (after its record was written).
pub fn clear_failure(dir: &Path, id: &str) {
    let _ = std::fs::remove_file(failure_path(dir, id));
}

/// The notes of the jobs `ids` in `dir` that have no record (a record written by a later
/// attempt supersedes a note it did not remove), in the order given.
pub fn read_failures<'a>(dir: &Path, ids: impl IntoIterator<Item = &'a String>) -> Vec<JobFailure> {
    ids.into_iter()
        .filter(|id| !super::records::record_path(dir, id).exists())
        .filter_map(|id| read_failure(dir, id))
        .collect()
}

/// `summary.json`'s account of the failed jobs.
pub fn failures_json(failures: &[JobFailure]) -> serde_json::Value {
    serde_json::json!({
        "count": failures.len(),
        "jobs": failures.iter().map(|f| serde_json::json!({
            "job": f.job, "kind": f.kind.as_str(), "message": f.message, "worker": f.worker, "attempts": f.attempts,
        })).collect::<Vec<_>>(),
    })
}

/// `report.md`'s section on the failed jobs (empty if none).
pub fn failures_markdown(failures: &[JobFailure]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    if !failures.is_empty() {
        let _ = writeln!(
            s,
            "\n## Failed jobs\n\n{} job(s) ended without a record (a rerun tries them again):\n",
            failures.len()
        );
        for f in failures {
            let _ = writeln!(s, "- `{}` ({}, {} attempt(s)): {}", f.job, f.kind.as_str(), f.attempts, f.message);
        }
    }
    s
}
