//! Claims: how any number of worker processes on one output folder (several `cargo run`
//! on one machine, a Slurm job array, GNU parallel, machines on a shared file system)
//! split the jobs without solving one twice.
//!
//! A worker claims job `id` by creating `DIR/<id>.claim` with create-new semantics (only
//! one creator succeeds, also over NFS v3+), writing its host and pid into it, and keeps
//! the claim alive by touching the file's modification time (the heartbeat) every quarter
//! of the timeout while the job runs. The record is written before the claim is removed,
//! so a job is always either claimed, finished or free. A claim whose heartbeat is older
//! than the timeout belongs to a worker that died (killed, out of memory, a lost node): it
//! is taken over by renaming it to a unique name first (only one rename of a file
//! succeeds), then claiming afresh, so two workers that find it stale at once cannot both
//! take it.

use crate::error::StudyError;
use std::collections::BTreeSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, SystemTime};

/// The environment variable that sets the claim timeout in seconds.
pub const CLAIM_TIMEOUT_ENV: &str = "STUDIES_CLAIM_TIMEOUT_S";

/// The claim timeout when [`CLAIM_TIMEOUT_ENV`] is not set: a worker that has not touched
/// its claim for this long is taken to be dead. Heartbeats come every quarter of it.
pub const DEFAULT_CLAIM_TIMEOUT: Duration = Duration::from_secs(60);

/// The claim timeout: [`CLAIM_TIMEOUT_ENV`] if set, else [`DEFAULT_CLAIM_TIMEOUT`].
///
/// # Errors
/// A value that is not a positive number of seconds.
pub fn claim_timeout_from_env() -> Result<Duration, StudyError> {
    match std::env::var(CLAIM_TIMEOUT_ENV) {
        Err(_) => Ok(DEFAULT_CLAIM_TIMEOUT),
        Ok(v) => parse_timeout(&v),
    }
}

fn parse_timeout(v: &str) -> Result<Duration, StudyError> {
    match v.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(Duration::from_secs_f64(s)),
        _ => Err(StudyError::setting(CLAIM_TIMEOUT_ENV, format!("must be a positive number of seconds, got `{v}`"))),
    }
}

/// The outcome of trying to claim a job.
#[derive(Debug, PartialEq, Eq)]
pub enum ClaimOutcome {
    /// This worker holds the claim now (`took_over`: from a worker whose heartbeat had
    /// stopped, named).
    Claimed {
        /// The dead worker's claim (its host and pid), when it was taken over.
        took_over: Option<String>,
    },
    /// Another live worker holds it (its host and pid).
    HeldBy(String),
}

/// This process's claims in one folder, kept alive by [`Claims::heartbeat`].
pub struct Claims {
    dir: PathBuf,
    timeout: Duration,
    owner: String,
    held: Mutex<BTreeSet<PathBuf>>,
}

impl Claims {
    /// Claims in `dir` with heartbeats that go stale after `timeout`.
    pub fn new(dir: &Path, timeout: Duration) -> Self {
        let owner = format!("{}:{}", hostname(), std::process::id());
        Self { dir: dir.to_path_buf(), timeout, owner, held: Mutex::new(BTreeSet::new()) }
    }

    /// The claim file of job `id`.
    pub fn path(&self, id: &str) -> PathBuf {
        self.dir.join(format!("{id}.claim"))
    }

    /// Claim job `id`, taking over a stale claim.
    ///
    /// # Errors
    /// A claim file that can be neither created nor read (a folder that is not writable).
    pub fn try_claim(&self, id: &str) -> Result<ClaimOutcome, StudyError> {
        let path = self.path(id);
        let mut took_over = None;
        // two rounds: a stale claim is moved away in the first, claimed in the second
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default();
                    let text = serde_json::json!({ "owner": self.owner, "claimed_unix_s": now.as_secs() }).to_string();
                    f.write_all(text.as_bytes()).map_err(|e| StudyError::io("write", &path, e))?;
                    self.held.lock().unwrap_or_else(|e| e.into_inner()).insert(path);
                    return Ok(ClaimOutcome::Claimed { took_over });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = claim_owner(&path);
                    let age = std::fs::metadata(&path)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| SystemTime::now().duration_since(t).ok());
                    match age {
                        // released between the attempt and the look: try again
                        None if !path.exists() => continue,
                        Some(a) if a > self.timeout => {
                            let stale = self.dir.join(format!(".{id}.claim.stale.{}", self.owner.replace(':', ".")));
                            if std::fs::rename(&path, &stale).is_ok() {
                                let _ = std::fs::remove_file(&stale);
                                took_over = Some(format!("{holder}, heartbeat {:.0} s old", a.as_secs_f64()));
                            }
                            // else another worker moved it first; the next round sees its claim
                        }
                        _ => return Ok(ClaimOutcome::HeldBy(holder)),
                    }
                }
                Err(e) => return Err(StudyError::io("create", &path, e)),
            }
        }
        Ok(ClaimOutcome::HeldBy(claim_owner(&path)))
    }

    /// How long a worker waits before it looks again at jobs that others hold: a tenth of
    /// the timeout, between 50 ms and 5 s.
    pub fn poll_interval(&self) -> Duration {
        (self.timeout / 10).clamp(Duration::from_millis(50), Duration::from_secs(5))
    }

    /// Give up the claim of job `id` (after its record is written, or after it failed).
    /// A claim that another worker has taken over meanwhile is left alone.
    pub fn release(&self, id: &str) {
        let path = self.path(id);
        self.held.lock().unwrap_or_else(|e| e.into_inner()).remove(&path);
        if claim_owner(&path) == self.owner {
            let _ = std::fs::remove_file(&path);
        }
    }

    /// Touch every claim this process holds every quarter of the timeout until `stop` is
    /// set (run it on a thread of its own for as long as jobs run).
    pub fn heartbeat(&self, stop: &AtomicBool) {
        let beat = (self.timeout / 4).max(Duration::from_millis(50));
        let tick = beat.min(Duration::from_millis(200));
        let mut since = Duration::ZERO;
        while !stop.load(Ordering::SeqCst) {
            std::thread::sleep(tick);
            since += tick;
            if since >= beat {
                since = Duration::ZERO;
                let held: Vec<PathBuf> = self.held.lock().unwrap_or_else(|e| e.into_inner()).iter().cloned().collect();
                for p in held {
                    if let Ok(f) = std::fs::OpenOptions::new().write(true).open(&p) {
                        let _ = f.set_modified(SystemTime::now());
                    }
                }
            }
        }
    }
}

/// Who holds a claim (`host:pid`), or "an unknown worker" while its file is being written.
fn claim_owner(path: &Path) -> String {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["owner"].as_str().map(str::to_string))
        .unwrap_or_else(|| "an unknown worker".into())
}

/// This machine's name (Linux: the kernel's hostname; else `$HOSTNAME`).
fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_claim_is_held_once_kept_alive_by_its_heartbeat_and_taken_over_when_stale() {
        let dir = std::env::temp_dir().join(format!("claims_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let timeout = Duration::from_millis(400);
        let mut a = Claims::new(&dir, timeout);
        let mut b = Claims::new(&dir, timeout);
        (a.owner, b.owner) = ("host-a:1".into(), "host-b:2".into());
        assert_eq!(a.try_claim("job").unwrap(), ClaimOutcome::Claimed { took_over: None });
        assert_eq!(b.try_claim("job").unwrap(), ClaimOutcome::HeldBy("host-a:1".into()));
        // a's heartbeat keeps the claim fresh past the timeout
        let stop = AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| a.heartbeat(&stop));
            std::thread::sleep(3 * timeout);
            assert_eq!(b.try_claim("job").unwrap(), ClaimOutcome::HeldBy("host-a:1".into()));
            stop.store(true, Ordering::SeqCst);
        });
        // a stops beating (as a killed worker): b takes the claim over, and a's release
        // afterwards leaves b's claim alone
        std::thread::sleep(2 * timeout);
        match b.try_claim("job").unwrap() {
            ClaimOutcome::Claimed { took_over: Some(from) } => {
                assert!(from.starts_with("host-a:1, heartbeat"), "{from}")
            }
            other => panic!("{other:?}"),
        }
        a.release("job");
        assert_eq!(claim_owner(&b.path("job")), "host-b:2");
        b.release("job");
        assert!(!b.path("job").exists());
        assert_eq!(a.try_claim("job").unwrap(), ClaimOutcome::Claimed { took_over: None });
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_timeout_is_a_positive_number_of_seconds() {
        assert_eq!(parse_timeout(" 2.5 ").unwrap(), Duration::from_millis(2500));
        for bad in ["0", "-1", "soon", "inf", ""] {
            let e = parse_timeout(bad).unwrap_err().to_string();
            assert!(e.starts_with("STUDIES_CLAIM_TIMEOUT_S must be a positive number of seconds"), "{e}");
        }
    }
}
