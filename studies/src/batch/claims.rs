//! Claims: how any number of worker processes on one output folder (several `cargo run`
//! on one machine, a Slurm job array, GNU parallel, machines on a shared file system)
//! split the jobs without solving one twice.
//!
//! - **Claiming.** A worker claims job `id` by creating `DIR/<id>.claim` whole (a hard
//!   link of a complete temporary file: only one creator succeeds, also over NFS), holding
//!   its host, pid, a nonce no other claim has, and the job's attempt number.
//! - **Heartbeat.** While the job runs, [`Claims::heartbeat`] touches the file's
//!   modification time every quarter of the timeout, after checking that the file is still
//!   this worker's (same nonce). A worker whose claim was taken over (it was paused, or its
//!   heartbeats did not reach the file system) sees that, marks the job lost, and writes
//!   nothing for it.
//! - **Staleness** is judged by whether the heartbeat *changes*, timed on the reader's own
//!   monotonic clock: a claim whose file (nonce and modification time) stays the same for a
//!   whole timeout of watching belongs to a worker that stopped. No wall clock of one host is
//!   compared with a file time set by another host or by an NFS server, so clock skew
//!   cannot make a live claim look dead, and a claim seen for the first time is never stale.
//! - **Takeover** is decided by one atomic step: creating a takeover lock named after the
//!   stale claim's nonce, which only one worker can do. The winner reads the claim again
//!   under the lock and replaces it (an atomic rename over it) only if it is still the stale
//!   one; every other worker is told the job is held.
//! - The record is written before the claim is removed, so a job is always claimed,
//!   finished, or free.

use crate::durable::{create_new_atomic, hostname, unique_token};
use crate::error::StudyError;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

/// The environment variable that sets the claim timeout in seconds.
pub const CLAIM_TIMEOUT_ENV: &str = "STUDIES_CLAIM_TIMEOUT_S";

/// The claim timeout when [`CLAIM_TIMEOUT_ENV`] is not set: a claim whose heartbeat has not
/// changed for this long, as watched by another worker, belongs to a worker that stopped.
/// Heartbeats come every quarter of it.
pub const DEFAULT_CLAIM_TIMEOUT: Duration = Duration::from_secs(60);

/// The longest claim timeout accepted (a week): longer ones are surely a typo, and would
/// leave a dead worker's jobs untouched for the rest of a cluster allocation.
pub const MAX_CLAIM_TIMEOUT: Duration = Duration::from_secs(7 * 24 * 3600);

/// The claim timeout: [`CLAIM_TIMEOUT_ENV`] if set, else [`DEFAULT_CLAIM_TIMEOUT`].
///
/// # Errors
/// A value that is not a positive number of seconds up to [`MAX_CLAIM_TIMEOUT`].
pub fn claim_timeout_from_env() -> Result<Duration, StudyError> {
    match std::env::var(CLAIM_TIMEOUT_ENV) {
        Err(_) => Ok(DEFAULT_CLAIM_TIMEOUT),
        Ok(v) => parse_timeout(&v),
    }
}

fn parse_timeout(v: &str) -> Result<Duration, StudyError> {
    let bad = |why: &str| StudyError::setting(CLAIM_TIMEOUT_ENV, format!("must be {why}, got `{v}`"));
    match v.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => match Duration::try_from_secs_f64(s) {
            Ok(d) if d <= MAX_CLAIM_TIMEOUT && d > Duration::ZERO => Ok(d),
            _ => Err(bad(&format!("a positive number of seconds up to {}", MAX_CLAIM_TIMEOUT.as_secs()))),
        },
        _ => Err(bad("a positive number of seconds")),
    }
}

/// How long a takeover lock must stand unchanged (and at least the claim timeout) before it
/// counts as left by a worker that died while holding it. A live holder keeps it for one
/// read and one atomic write; this is far longer, so a slow file system cannot make a
/// live lock look abandoned.
const ABANDONED_LOCK: Duration = Duration::from_secs(30);

/// The outcome of trying to claim a job.
#[derive(Debug, PartialEq, Eq)]
pub enum ClaimOutcome {
    /// This worker holds the claim now.
    Claimed {
        /// The stopped worker's claim (its host and pid, how long its heartbeat had not
        /// changed), when it was taken over.
        took_over: Option<String>,
        /// How many workers have started this job under an unbroken line of takeovers,
        /// this one included (1: a fresh claim).
        attempt: u32,
    },
    /// Another live worker holds it (its host and pid).
    HeldBy(String),
}

/// What a claim file holds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct ClaimFile {
    /// `host:pid` of the worker.
    owner: String,
    /// Unique to this claim: tells it from a later claim of the same worker (empty in
    /// claims written before nonces were kept).
    #[serde(default)]
    nonce: String,
    /// The job's attempt under this line of takeovers (1: a fresh claim).
    #[serde(default = "first_attempt")]
    attempt: u32,
    /// When it was claimed, by the claimer's clock (for people; never compared).
    #[serde(default)]
    claimed_unix_s: u64,
}

fn first_attempt() -> u32 {
    1
}

/// What a reader sees of a claim: its content and its file's modification time. It changes
/// with every heartbeat, and with every new claim.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Beat {
    text: String,
    modified: Option<SystemTime>,
}

impl Beat {
    fn claim(&self) -> Option<ClaimFile> {
        serde_json::from_str(&self.text).ok()
    }
    fn owner(&self) -> String {
        self.claim().map_or_else(|| "an unknown worker".into(), |c| c.owner)
    }
}

/// Read a claim file: its content, then its modification time from the same open file
/// (on NFS, opening a file revalidates its attributes). None if it does not exist.
fn read_beat(path: &Path) -> Option<Beat> {
    let mut f = std::fs::File::open(path).ok()?;
    let mut text = String::new();
    f.read_to_string(&mut text).ok()?;
    let modified = f.metadata().and_then(|m| m.modified()).ok();
    Some(Beat { text, modified })
}

/// A claim this process holds.
struct Held {
    nonce: String,
    /// Heartbeats in a row that found no claim file (a takeover moves it away for an
    /// instant before it puts back a claim it moved by mistake).
    missing: u32,
    /// Set when the claim turns out to be another worker's.
    lost: Arc<AtomicBool>,
}

/// This process's claims in one folder, kept alive by [`Claims::heartbeat`].
pub struct Claims {
    dir: PathBuf,
    timeout: Duration,
    owner: String,
    held: Mutex<BTreeMap<String, Held>>,
    /// Other workers' claims as this worker last saw them, and since when (its own clock).
    seen: Mutex<HashMap<String, (Beat, Instant)>>,
    /// How far this worker's heartbeats set file times behind its clock (tests inject a
    /// clock skew with it; zero otherwise).
    heartbeat_skew: Duration,
}

impl Claims {
    /// Claims in `dir` whose heartbeats go stale after `timeout`.
    pub fn new(dir: &Path, timeout: Duration) -> Self {
        let owner = format!("{}:{}", hostname(), std::process::id());
        Self {
            dir: dir.to_path_buf(),
            timeout,
            owner,
            held: Mutex::new(BTreeMap::new()),
            seen: Mutex::new(HashMap::new()),
            heartbeat_skew: Duration::ZERO,
        }
    }

    /// This worker's name in claims and notes (`host:pid`).
    pub fn owner(&self) -> &str {
        &self.owner
    }

    /// The claim file of job `id`.
    pub fn path(&self, id: &str) -> PathBuf {
        self.dir.join(format!("{id}.claim"))
    }

    /// How long this worker has seen `beat` unchanged as job `id`'s claim.
    fn unchanged_for(&self, id: &str, beat: &Beat) -> Duration {
        let mut seen = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        match seen.get(id) {
            Some((b, since)) if b == beat => since.elapsed(),
            _ => {
                seen.insert(id.to_string(), (beat.clone(), Instant::now()));
                Duration::ZERO
            }
        }
    }

    /// Claim job `id`, taking over a claim whose heartbeat this worker has watched stand
    /// still for the timeout.
    ///
    /// # Errors
    /// A claim file that can be neither created nor read (a folder that is not writable).
    pub fn try_claim(&self, id: &str) -> Result<ClaimOutcome, StudyError> {
        let path = self.path(id);
        // a claim that vanishes between two looks (released), or one that another worker is
        // taking over, is looked at again
        for _ in 0..4 {
            let (nonce, text) = self.claim_text(id, 1)?;
            if create_new_atomic(&path, text.as_bytes())? {
                self.hold(id, nonce);
                return Ok(ClaimOutcome::Claimed { took_over: None, attempt: 1 });
            }
            let Some(beat) = read_beat(&path) else { continue };
            let still = self.unchanged_for(id, &beat);
            if still < self.timeout {
                return Ok(ClaimOutcome::HeldBy(beat.owner()));
            }
            let attempt = beat.claim().map_or(1, |c| c.attempt).saturating_add(1);
            let (nonce, text) = self.claim_text(id, attempt)?;
            if self.take_over(id, &path, &beat, &text)? {
                self.hold(id, nonce);
                let took_over = Some(format!("{}, heartbeat unchanged for {:.0} s", beat.owner(), still.as_secs_f64()));
                return Ok(ClaimOutcome::Claimed { took_over, attempt });
            }
        }
        Ok(ClaimOutcome::HeldBy(read_beat(&path).map_or_else(|| "an unknown worker".into(), |b| b.owner())))
    }

    /// A new claim's nonce and file text.
    fn claim_text(&self, id: &str, attempt: u32) -> Result<(String, String), StudyError> {
        let nonce = unique_token();
        let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default();
        let claim =
            ClaimFile { owner: self.owner.clone(), nonce: nonce.clone(), attempt, claimed_unix_s: now.as_secs() };
        let text = serde_json::to_string(&claim).map_err(|e| StudyError::run(format!("claim of {id}: {e}")))?;
        Ok((nonce, text))
    }

    /// Note a claim this worker now holds.
    fn hold(&self, id: &str, nonce: String) {
        self.seen.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
        let held = Held { nonce, missing: 0, lost: Arc::new(AtomicBool::new(false)) };
        self.held.lock().unwrap_or_else(|e| e.into_inner()).insert(id.to_string(), held);
    }

    /// Replace the claim file `path`, seen as `stale`, with `claim`: true if this worker
    /// did (it holds the job now), false if another worker is taking it over or has.
    ///
    /// The decision is one atomic step: creating the takeover lock named after the stale
    /// claim's nonce, which only one worker can do. Under the lock the claim is read again
    /// and replaced only if it is still the stale one, so a worker that judged it stale
    /// late (after another took it over and let go of the lock) finds the new claim and
    /// loses. A lock left by a worker that died inside those few instructions is removed
    /// once it has been seen unchanged for the timeout.
    fn take_over(&self, id: &str, path: &Path, stale: &Beat, claim: &str) -> Result<bool, StudyError> {
        let stale_nonce = stale
            .claim()
            .map(|c| c.nonce)
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| crate::durable::checksum(stale.text.as_bytes()));
        let lock = self.dir.join(format!(".{id}.claim.takeover.{stale_nonce}"));
        if !create_new_atomic(&lock, self.owner.as_bytes())? {
            if let Some(b) = read_beat(&lock) {
                if self.unchanged_for(&format!("{id} takeover"), &b) >= self.timeout.max(ABANDONED_LOCK) {
                    let _ = std::fs::remove_file(&lock);
                }
            }
            return Ok(false);
        }
        let won = read_beat(path).is_some_and(|b| b.text == stale.text);
        let replaced = if won { crate::durable::write_atomic(path, claim.as_bytes()) } else { Ok(()) };
        let _ = std::fs::remove_file(&lock);
        replaced?;
        self.seen.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
        Ok(won)
    }

    /// Whether this worker still holds the claim of job `id` (the file is there, with its
    /// nonce): checked before a record is written, so that a worker whose claim was taken
    /// over does not overwrite the new owner's record.
    pub fn holds(&self, id: &str) -> bool {
        let nonce = self.held.lock().unwrap_or_else(|e| e.into_inner()).get(id).map(|h| h.nonce.clone());
        nonce.is_some_and(|n| read_beat(&self.path(id)).and_then(|b| b.claim()).is_some_and(|c| c.nonce == n))
    }

    /// A flag the heartbeat sets once job `id`'s claim turns out to be another worker's
    /// (none if this worker does not hold it): a running job can watch it and stop.
    pub fn lost_flag(&self, id: &str) -> Option<Arc<AtomicBool>> {
        self.held.lock().unwrap_or_else(|e| e.into_inner()).get(id).map(|h| h.lost.clone())
    }

    /// How long a worker waits before it looks again at jobs that others hold: a tenth of
    /// the timeout, between 50 ms and 5 s.
    pub fn poll_interval(&self) -> Duration {
        (self.timeout / 10).clamp(Duration::from_millis(50), Duration::from_secs(5))
    }

    /// Give up the claim of job `id` (after its record is written, or after it failed). A
    /// claim that another worker holds now is left alone.
    pub fn release(&self, id: &str) {
        let held = self.held.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
        let path = self.path(id);
        if let Some(h) = held {
            if read_beat(&path).and_then(|b| b.claim()).is_some_and(|c| c.nonce == h.nonce) {
                let _ = std::fs::remove_file(&path);
            }
        }
    }

    /// One heartbeat: touch every claim this worker holds that is still its own; mark
    /// those that are another's (or gone twice in a row) as lost.
    fn beat_once(&self) {
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        let mut lost = BTreeSet::new();
        for (id, h) in held.iter_mut() {
            let path = self.path(id);
            match read_beat(&path).map(|b| b.claim()) {
                Some(Some(c)) if c.nonce == h.nonce => {
                    h.missing = 0;
                    if let Ok(f) = std::fs::OpenOptions::new().write(true).open(&path) {
                        let _ = f.set_modified(SystemTime::now() - self.heartbeat_skew);
                    }
                }
                None => {
                    h.missing += 1;
                    if h.missing >= 2 {
                        lost.insert(id.clone());
                    }
                }
                Some(_) => {
                    lost.insert(id.clone());
                }
            }
        }
        for id in lost {
            if let Some(h) = held.remove(&id) {
                h.lost.store(true, Ordering::SeqCst);
            }
        }
    }

    /// Touch every claim this process holds every quarter of the timeout until `stop` is
    /// set (run it on a thread of its own for as long as jobs run).
    pub fn heartbeat(&self, stop: &AtomicBool) {
        let beat = (self.timeout / 4).max(Duration::from_millis(20));
        let tick = beat.min(Duration::from_millis(200));
        let mut since = Duration::ZERO;
        while !stop.load(Ordering::SeqCst) {
            std::thread::sleep(tick);
            since += tick;
            if since >= beat {
                since = Duration::ZERO;
                self.beat_once();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fresh_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("claims_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn claims(dir: &Path, timeout: Duration, owner: &str) -> Claims {
        let mut c = Claims::new(dir, timeout);
        c.owner = owner.into();
        c
    }

    fn owner_of(path: &Path) -> String {
        read_beat(path).map_or_else(|| "none".into(), |b| b.owner())
    }

    #[test]
    fn a_claim_is_held_once_kept_alive_by_its_heartbeat_and_taken_over_when_it_stops() {
        let dir = fresh_dir("life");
        // long enough that a loaded machine (tests in parallel) does not delay a heartbeat
        // by a whole timeout
        let timeout = Duration::from_millis(1000);
        let a = claims(&dir, timeout, "host-a:1");
        let b = claims(&dir, timeout, "host-b:2");
        assert_eq!(a.try_claim("job").unwrap(), ClaimOutcome::Claimed { took_over: None, attempt: 1 });
        assert_eq!(b.try_claim("job").unwrap(), ClaimOutcome::HeldBy("host-a:1".into()));
        // a's heartbeat keeps the claim alive however long b watches
        let stop = AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| a.heartbeat(&stop));
            for _ in 0..12 {
                std::thread::sleep(timeout / 4);
                assert_eq!(b.try_claim("job").unwrap(), ClaimOutcome::HeldBy("host-a:1".into()));
            }
            stop.store(true, Ordering::SeqCst);
        });
        // a stops beating (as a killed worker): once b has watched the claim stand still
        // for the timeout, b takes it over; a notices and its release leaves b's alone
        let t = Instant::now();
        let outcome = loop {
            match b.try_claim("job").unwrap() {
                ClaimOutcome::HeldBy(_) => std::thread::sleep(Duration::from_millis(20)),
                other => break other,
            }
        };
        assert!(t.elapsed() >= timeout, "taken over after {:?}", t.elapsed());
        match outcome {
            ClaimOutcome::Claimed { took_over: Some(from), attempt: 2 } => {
                assert!(from.starts_with("host-a:1, heartbeat unchanged for"), "{from}")
            }
            other => panic!("{other:?}"),
        }
        assert!(!a.holds("job") && b.holds("job"));
        let lost = a.lost_flag("job").unwrap();
        a.beat_once();
        assert!(lost.load(Ordering::SeqCst), "a's heartbeat sees that its claim is b's");
        a.release("job");
        assert_eq!(owner_of(&b.path("job")), "host-b:2");
        b.release("job");
        assert!(!b.path("job").exists());
        assert_eq!(a.try_claim("job").unwrap(), ClaimOutcome::Claimed { took_over: None, attempt: 1 });
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Many workers that all judge one claim stale at the same instant: exactly one takes
    /// it over, every other one is told the job is held, and no claim file is lost.
    #[test]
    fn of_many_workers_racing_for_one_stale_claim_exactly_one_wins() {
        let dir = fresh_dir("race");
        let timeout = Duration::from_millis(2);
        let n = 6;
        let workers: Vec<Claims> = (0..n).map(|k| claims(&dir, timeout, &format!("host-{k}:{k}"))).collect();
        let dead = claims(&dir, timeout, "dead:0");
        let barrier = std::sync::Barrier::new(n);
        for round in 0..1000 {
            let id = format!("job{round}");
            assert!(matches!(dead.try_claim(&id).unwrap(), ClaimOutcome::Claimed { .. }));
            // every worker has watched the dead claim stand still for longer than the timeout
            for w in &workers {
                assert!(matches!(w.try_claim(&id).unwrap(), ClaimOutcome::HeldBy(_)));
            }
            std::thread::sleep(2 * timeout);
            let outcomes: Vec<ClaimOutcome> = std::thread::scope(|s| {
                let handles: Vec<_> = workers
                    .iter()
                    .map(|w| {
                        let (barrier, id) = (&barrier, &id);
                        s.spawn(move || {
                            barrier.wait();
                            w.try_claim(id).unwrap()
                        })
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let winners: Vec<usize> = (0..n).filter(|&k| matches!(outcomes[k], ClaimOutcome::Claimed { .. })).collect();
            assert_eq!(winners.len(), 1, "round {round}: {outcomes:?}");
            let w = winners[0];
            assert!(workers[w].holds(&id), "round {round}: the winner holds the claim");
            assert_eq!(owner_of(&workers[w].path(&id)), format!("host-{w}:{w}"));
            for (k, o) in outcomes.iter().enumerate() {
                if k != w {
                    assert!(matches!(o, ClaimOutcome::HeldBy(_)), "round {round}: {o:?}");
                }
            }
        }
        let left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "moved or temporary claim files left behind: {left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A live worker whose clock (or whose file server's) is far behind the reader's: its
    /// claim's file times are old, but they change, so nobody takes it over.
    #[test]
    fn a_live_heartbeat_from_a_skewed_clock_is_not_taken_over() {
        let dir = fresh_dir("skew");
        let timeout = Duration::from_millis(1000);
        let mut a = claims(&dir, timeout, "host-a:1");
        a.heartbeat_skew = 2 * timeout;
        let b = claims(&dir, timeout, "host-b:2");
        assert!(matches!(a.try_claim("job").unwrap(), ClaimOutcome::Claimed { .. }));
        let stop = AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| a.heartbeat(&stop));
            let t = Instant::now();
            while t.elapsed() < 3 * timeout {
                assert_eq!(b.try_claim("job").unwrap(), ClaimOutcome::HeldBy("host-a:1".into()));
                std::thread::sleep(Duration::from_millis(25));
            }
            stop.store(true, Ordering::SeqCst);
        });
        assert!(a.holds("job"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_timeout_is_a_positive_number_of_seconds_up_to_a_week() {
        assert_eq!(parse_timeout(" 2.5 ").unwrap(), Duration::from_millis(2500));
        for bad in ["0", "-1", "soon", "inf", "", "NaN"] {
            let e = parse_timeout(bad).unwrap_err().to_string();
            assert!(e.starts_with("STUDIES_CLAIM_TIMEOUT_S must be a positive number of seconds"), "{e}");
        }
        for huge in ["1e20", "1e300", "604801"] {
            let e = parse_timeout(huge).unwrap_err().to_string();
            assert!(e.contains("up to 604800"), "{e}");
        }
    }
}
