//! What a running job sees of its batch: the progress display (a spinner line on a
//! terminal, a line every 30 s otherwise), the files it writes beside its record, and
//! whether its claim is still its own.

use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What a running job reports to its batch.
pub struct JobProgress {
    pub(super) bar: Option<ProgressBar>,
    pub(super) label: String,
    pub(super) last_print: Mutex<Instant>,
    pub(super) attached: Mutex<Vec<PathBuf>>,
    pub(super) lost: Option<Arc<AtomicBool>>,
}

impl JobProgress {
    /// Progress of a job run outside a batch (e.g. one simulation from library code):
    /// printed to stderr at most every 30 s under `label`.
    pub fn quiet(label: &str) -> Self {
        Self::new(None, label, None)
    }

    pub(super) fn new(bar: Option<ProgressBar>, label: &str, lost: Option<Arc<AtomicBool>>) -> Self {
        Self {
            bar,
            label: label.to_string(),
            last_print: Mutex::new(Instant::now()),
            attached: Mutex::new(Vec::new()),
            lost,
        }
    }

    /// Show `status` (e.g. "stage 2/3, iteration 140, inf 3e-4") for this job. Without a
    /// terminal it is printed at most every 30 s.
    pub fn set(&self, status: &str) {
        match &self.bar {
            Some(b) => b.set_message(format!("{}: {status}", self.label)),
            None => {
                let mut last = self.last_print.lock().unwrap_or_else(|e| e.into_inner());
                if last.elapsed() >= Duration::from_secs(30) {
                    *last = Instant::now();
                    eprintln!("  {}: {status}", self.label);
                }
            }
        }
    }

    /// Note a file the job wrote beside its record (its trajectory): the record is then
    /// written with the file's size and checksum, and is read back only while the file
    /// still matches them.
    pub fn attach(&self, file: &Path) {
        self.attached.lock().unwrap_or_else(|e| e.into_inner()).push(file.to_path_buf());
    }

    /// Whether another worker has taken this job over (this worker was paused, or its
    /// heartbeat did not reach the file system): the job may stop, as its result will not
    /// be written.
    pub fn claim_lost(&self) -> bool {
        self.lost.as_ref().is_some_and(|l| l.load(Ordering::SeqCst))
    }
}
