//! Batches of independent jobs (the starts of the gait study, the simulations of the
//! correlation study, a user's parameter sweep): run in parallel, with live progress,
//! every finished job's record written atomically and durably to disk, resumable, and
//! split between any number of worker processes on one folder.
//!
//! A job's record is `DIR/<job id>.json` (`records`). It is written last, through a
//! temporary file and a rename, with the size and checksum of the files the job wrote
//! beside it, so it exists only when everything the job wrote is complete and is read only
//! while those files still match: a rerun skips every job whose record can be read, and an
//! interrupted run loses at most the jobs that were running. A corrupt record is named
//! with the reason, set aside as `*.json.corrupt` under the job's claim, and its job runs
//! again; a record a newer program wrote, or one that cannot be read at all, is left in
//! place. A job that fails (an error, a panic, workers that die running it) leaves a note
//! `DIR/<job id>.failed` (`failures`) that the summaries list.
//!
//! Workers: each job is claimed before it runs (`claims`), so processes started on one
//! folder at any time (no count known in advance) share the jobs, and the jobs of a worker
//! that stops are taken over once its heartbeat has stood still for the timeout.
//! `--shard I/N` still restricts a process to jobs I, I+N, I+2N, … (1-based). The summary
//! is rebuilt from whatever records are on disk.

mod claims;
mod failures;
mod files;
mod progress;
mod records;
mod run;
mod settings;
mod shard;

pub use claims::{
    claim_timeout_from_env, ClaimOutcome, Claims, CLAIM_TIMEOUT_ENV, DEFAULT_CLAIM_TIMEOUT, MAX_CLAIM_TIMEOUT,
};
pub use failures::{
    clear_failure, failure_path, failures_json, failures_markdown, read_failure, read_failures, write_failure,
    FailureKind, JobFailure,
};
pub use files::{write_atomic, write_trajectory_atomic};
pub use progress::JobProgress;
pub use records::{
    path_inside, read_record, read_records, record_path, record_state, record_text, set_aside, set_aside_records,
    Attachment, RecordState, Unreadable, RECORD_SCHEMA_VERSION,
};
pub use settings::claim_settings;
pub use shard::Shard;

use crate::error::StudyError;
use run::run_jobs;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

/// What a whole study run produced (the gait and correlation studies alike).
pub struct StudyOutcome<R> {
    /// Every record of this configuration on disk.
    pub records: Vec<R>,
    /// Record files that could not be read, with the reasons.
    pub unreadable: Vec<Unreadable>,
    /// Records set aside (`*.json.corrupt`) by a run that solved their jobs again.
    pub set_aside: Vec<PathBuf>,
    /// Jobs of this configuration that failed and have no record (their notes on disk,
    /// whichever worker wrote them).
    pub failed: Vec<JobFailure>,
    /// Files written (summary, figures, report).
    pub files: Vec<PathBuf>,
    /// Wall time of this run \[s\].
    pub time_s: f64,
}

impl<R> StudyOutcome<R> {
    /// The lines a study binary prints after its table: failed jobs, unreadable and
    /// set-aside records, the time and every file written (`records` describes the per-job
    /// folder).
    pub fn print_files(&self, records: &str) {
        for f in &self.failed {
            println!("failed: {f}");
        }
        for u in &self.unreadable {
            println!("unreadable record (left out of the summary): {u}");
        }
        for f in &self.set_aside {
            println!("set aside (its job was solved again): {}", f.display());
        }
        println!("this run: {:.1} s; wrote {records} and", self.time_s);
        for f in &self.files {
            println!("  {}", f.display());
        }
    }

    /// The exit status a study binary ends with when its own check passed: 3 if jobs
    /// failed (a scheduler may requeue the run: a rerun tries them again), else 0.
    pub fn exit_status(&self) -> i32 {
        if self.failed.is_empty() {
            0
        } else {
            EXIT_JOBS_FAILED
        }
    }
}

/// The exit status of a study binary whose batch has failed jobs (an error, a panic,
/// workers that died running it): rerunning it retries them.
pub const EXIT_JOBS_FAILED: i32 = 3;

/// `summary.json`'s account of the record files that are not in the summary.
pub fn unreadable_json(unreadable: &[Unreadable], set_aside: &[PathBuf]) -> serde_json::Value {
    serde_json::json!({
        "count": unreadable.len(),
        "files": unreadable.iter().map(|u| serde_json::json!({ "file": u.file, "reason": u.reason })).collect::<Vec<_>>(),
        "set_aside": set_aside,
    })
}

/// `report.md`'s section on the record files that are not in the summary (empty if none).
pub fn unreadable_markdown(unreadable: &[Unreadable], set_aside: &[PathBuf]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    if !unreadable.is_empty() {
        let _ = writeln!(
            s,
            "\n## Unreadable records\n\n{} record file(s) could not be read and are not in the summary:\n",
            unreadable.len()
        );
        for u in unreadable {
            let _ = writeln!(s, "- `{}`: {}", u.file.display(), u.reason);
        }
    }
    if !set_aside.is_empty() {
        let _ =
            writeln!(s, "\n## Records set aside\n\nThese records could not be read; their jobs were solved again:\n");
        for f in set_aside {
            let _ = writeln!(s, "- `{}`", f.display());
        }
    }
    s
}

/// How a batch went.
#[derive(Clone, Debug, Default)]
pub struct BatchReport {
    /// Jobs in this shard.
    pub in_shard: usize,
    /// Jobs skipped because their record was already on disk.
    pub resumed: usize,
    /// Jobs run now, by this process.
    pub ran: usize,
    /// Jobs of this shard that other workers on the folder finished while this one ran.
    pub by_others: usize,
    /// Jobs of this run that failed (an error, a panic, workers that died running them);
    /// their records are absent and their notes on disk.
    pub errors: Vec<JobFailure>,
    /// Wall time \[s\].
    pub time_s: f64,
}

/// A batch of jobs (id, job), ready to run on its folder `DIR`: [`Batch::new`], the
/// options by method, then [`Batch::run`]. By default every job of the batch runs (shard
/// 1/1) on one thread, every record counts as a success, a record on disk is kept, a job
/// may start as soon as it is claimed, and the claim timeout is
/// [`claim_timeout_from_env`]'s.
pub struct Batch<'a, J, R> {
    jobs: &'a [(String, J)],
    dir: &'a Path,
    shard: Shard,
    threads: usize,
    success: Box<dyn Fn(&R) -> bool + Sync + 'a>,
    redo: Box<dyn Fn(&R) -> bool + Sync + 'a>,
    ready: Option<&'a (dyn Fn(&J) -> bool + Sync)>,
    permits: Option<&'a Permits>,
    claim_timeout: Option<Duration>,
}

impl<'a, J: Sync, R: Serialize + DeserializeOwned + Send> Batch<'a, J, R> {
    /// The jobs, their records in `dir`.
    pub fn new(jobs: &'a [(String, J)], dir: &'a Path) -> Self {
        Self {
            jobs,
            dir,
            shard: Shard::default(),
            threads: 1,
            success: Box::new(|_| true),
            redo: Box::new(|_| false),
            ready: None,
            permits: None,
            claim_timeout: None,
        }
    }

    /// Only this shard's jobs.
    pub fn shard(mut self, shard: Shard) -> Self {
        self.shard = shard;
        self
    }

    /// Jobs run at once by this process.
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Whether a record counts as a success in the progress display.
    pub fn success(mut self, success: impl Fn(&R) -> bool + Sync + 'a) -> Self {
        self.success = Box::new(success);
        self
    }

    /// Run again the jobs whose record on disk `redo` rejects (e.g. simulations that did
    /// not converge, after the way they start has changed); the new record replaces the
    /// old one only once it is complete.
    pub fn redo(mut self, redo: impl Fn(&R) -> bool + Sync + 'a) -> Self {
        self.redo = Box::new(redo);
        self
    }

    /// Start a job only once `ready` says what it starts from exists: a job that is not
    /// ready waits, without its claim, and is looked at again after the others.
    pub fn ready_when(mut self, ready: &'a (dyn Fn(&J) -> bool + Sync)) -> Self {
        self.ready = Some(ready);
        self
    }

    /// Hold one of `permits`, shared with other batches, while a job runs.
    pub fn permits(mut self, permits: &'a Permits) -> Self {
        self.permits = Some(permits);
        self
    }

    /// How long another worker's claim must stand still before this batch takes its job
    /// over.
    pub fn claim_timeout(mut self, timeout: Duration) -> Self {
        self.claim_timeout = Some(timeout);
        self
    }

    /// Run the jobs with `run`, which does the work and returns the record (then written
    /// atomically), skipping those whose record exists (and is not to be redone).
    ///
    /// A job that returns an error, panics, or whose workers die [`MAX_JOB_ATTEMPTS`]
    /// times ends as a failed job: its note `DIR/<id>.failed` says why (`failures`), it
    /// is in the report, its claim is released, and the batch goes on. A rerun tries it
    /// again.
    ///
    /// # Errors
    /// A folder that cannot be created, and jobs whose ids cannot name files or are not
    /// unique; a job's failure is listed in the report.
    pub fn run(
        self,
        run: impl Fn(&J, &JobProgress) -> Result<R, StudyError> + Sync,
    ) -> Result<BatchReport, StudyError> {
        run_jobs(self, run)
    }
}

/// A limit on the jobs running at once, shared by batches that run side by side: each job
/// holds a permit while it runs. Why: a study's reference solves and the simulations
/// waiting for them run as two batches at the same time, so that a core freed by one
/// reference takes up simulations while another reference is still solving, and the
/// permits keep the two batches together at one job per core.
pub struct Permits {
    free: Mutex<usize>,
    freed: std::sync::Condvar,
}

impl Permits {
    /// `n` permits (at least one).
    pub fn new(n: usize) -> Self {
        Self { free: Mutex::new(n.max(1)), freed: std::sync::Condvar::new() }
    }

    /// Wait for a permit; it is given back when the guard is dropped.
    pub fn acquire(&self) -> Permit<'_> {
        let mut free = self.free.lock().unwrap_or_else(|e| e.into_inner());
        while *free == 0 {
            free = self.freed.wait(free).unwrap_or_else(|e| e.into_inner());
        }
        *free -= 1;
        Permit(self)
    }
}

/// A permit of [`Permits`], held while a job runs.
pub struct Permit<'a>(&'a Permits);

impl Drop for Permit<'_> {
    fn drop(&mut self) {
        *self.0.free.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        self.0.freed.notify_one();
    }
}

/// How many workers may die running one job (killed, out of memory, a lost node: their
/// heartbeat stops and another worker takes the job over) before it is given up as failed
/// with that reason, instead of killing every worker that takes it.
pub const MAX_JOB_ATTEMPTS: u32 = 3;

#[cfg(test)]
mod tests;
