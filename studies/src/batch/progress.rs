//! What a running job shows: a spinner line on a terminal, a line every 30 s otherwise.

use indicatif::ProgressBar;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// What a running job reports to the progress display.
pub struct JobProgress {
    pub(super) bar: Option<ProgressBar>,
    pub(super) label: String,
    pub(super) last_print: Mutex<Instant>,
}

impl JobProgress {
    /// Progress of a job run outside a batch (e.g. one simulation from library code):
    /// printed to stderr at most every 30 s under `label`.
    pub fn quiet(label: &str) -> Self {
        Self { bar: None, label: label.to_string(), last_print: Mutex::new(Instant::now()) }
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
}
