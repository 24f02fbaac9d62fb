//! Batches of independent jobs (the starts of the gait study, the simulations of the
//! correlation study, a user's parameter sweep): run in parallel, with live progress,
//! every finished job's record written atomically to disk, resumable, and split between
//! any number of worker processes on one folder.
//!
//! A job's record is `DIR/<job id>.json` ([`records`]). It is written last, through a
//! temporary file and a rename, so it exists only when everything the job wrote is
//! complete: a rerun skips every job whose record exists and can be read, and an
//! interrupted run loses at most the jobs that were running. A record that cannot be read
//! is named with the reason, set aside as `*.json.corrupt`, and its job runs again.
//!
//! Workers: each job is claimed before it runs ([`claims`]), so processes started on one
//! folder at any time (no count known in advance) share the jobs, and the jobs of a worker
//! that dies are taken over once its heartbeat is older than the timeout. `--shard I/N`
//! still restricts a process to jobs I, I+N, I+2N, … (1-based). The summary is rebuilt
//! from whatever records are on disk.

pub mod claims;
pub mod files;
pub mod progress;
pub mod records;
pub mod settings;
pub mod shard;

pub use claims::{claim_timeout_from_env, ClaimOutcome, Claims, CLAIM_TIMEOUT_ENV, DEFAULT_CLAIM_TIMEOUT};
pub use files::{write_atomic, write_trajectory_atomic};
pub use progress::JobProgress;
pub use records::{
    read_record, read_records, record_path, record_state, record_text, set_aside, set_aside_records, RecordState,
    Unreadable, RECORD_SCHEMA_VERSION,
};
pub use settings::claim_settings;
pub use shard::Shard;

use crate::error::StudyError;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// What a whole study run produced (the gait and correlation studies alike).
pub struct StudyOutcome<R> {
    /// Every record of this configuration on disk.
    pub records: Vec<R>,
    /// Record files that could not be read, with the reasons.
    pub unreadable: Vec<Unreadable>,
    /// Records set aside (`*.json.corrupt`) by a run that solved their jobs again.
    pub set_aside: Vec<PathBuf>,
    /// Jobs whose run failed with an error (no record).
    pub errors: Vec<(String, String)>,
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
        for (id, e) in &self.errors {
            println!("error in {id}: {e}");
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
}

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
    /// Jobs whose run returned an error (message per job id); their records are absent.
    pub errors: Vec<(String, String)>,
    /// Wall time \[s\].
    pub time_s: f64,
}

/// Run `jobs` (id, job) of this shard on `threads` threads, skipping those whose record
/// `DIR/<id>.json` exists. `run` does the work and returns the record, which is then
/// written atomically; `success` says whether a record counts as a success for the
/// progress display.
///
/// # Errors
/// Only for a folder that cannot be created; a job's failure is listed in the report.
pub fn run_batch<J, R>(
    jobs: &[(String, J)],
    dir: &Path,
    shard: Shard,
    threads: usize,
    run: impl Fn(&J, &JobProgress) -> Result<R, StudyError> + Sync,
    success: impl Fn(&R) -> bool + Sync,
) -> Result<BatchReport, StudyError>
where
    J: Sync,
    R: Serialize + DeserializeOwned + Send,
{
    run_batch_redoing(jobs, dir, shard, threads, run, success, |_| false)
}

/// [`run_batch`], which also runs again the jobs whose record on disk `redo` rejects
/// (e.g. simulations that did not converge, after the way they start has changed); the
/// new record replaces the old one only once it is complete.
///
/// # Errors
/// As [`run_batch`].
pub fn run_batch_redoing<J, R>(
    jobs: &[(String, J)],
    dir: &Path,
    shard: Shard,
    threads: usize,
    run: impl Fn(&J, &JobProgress) -> Result<R, StudyError> + Sync,
    success: impl Fn(&R) -> bool + Sync,
    redo: impl Fn(&R) -> bool + Sync,
) -> Result<BatchReport, StudyError>
where
    J: Sync,
    R: Serialize + DeserializeOwned + Send,
{
    run_batch_gated(jobs, dir, shard, threads, run, success, redo, Gate::default())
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

/// When a job of [`run_batch_gated`] may start, beyond its claim: `ready` (none: always)
/// says whether what it starts from exists yet (a job that is not ready waits, without
/// its claim, and is looked at again after the others), and `permits` (none: the batch's
/// own threads) limits the jobs running at once together with other batches.
pub struct Gate<'a, J> {
    /// Whether a job can start now.
    pub ready: Option<&'a (dyn Fn(&J) -> bool + Sync)>,
    /// Permits shared with other batches.
    pub permits: Option<&'a Permits>,
}

impl<J> Default for Gate<'_, J> {
    fn default() -> Self {
        Self { ready: None, permits: None }
    }
}

/// [`run_batch_redoing`] whose jobs also pass a [`Gate`] before they start.
///
/// # Errors
/// As [`run_batch`].
#[allow(clippy::too_many_arguments)]
pub fn run_batch_gated<J, R>(
    jobs: &[(String, J)],
    dir: &Path,
    shard: Shard,
    threads: usize,
    run: impl Fn(&J, &JobProgress) -> Result<R, StudyError> + Sync,
    success: impl Fn(&R) -> bool + Sync,
    redo: impl Fn(&R) -> bool + Sync,
    gate: Gate<'_, J>,
) -> Result<BatchReport, StudyError>
where
    J: Sync,
    R: Serialize + DeserializeOwned + Send,
{
    let start = Instant::now();
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let claims = Claims::new(dir, claim_timeout_from_env()?);
    let mine: Vec<&(String, J)> = jobs.iter().enumerate().filter(|(k, _)| shard.contains(*k)).map(|(_, j)| j).collect();
    // a job is done when its record can be read (and `redo` keeps it); an unreadable
    // record is set aside, named, and its job runs again
    let started = std::time::SystemTime::now();
    // a record written since this run began is done whatever `redo` says: another worker
    // has just solved the job again (else each worker would redo it once more)
    let fresh =
        |id: &str| std::fs::metadata(record_path(dir, id)).and_then(|m| m.modified()).is_ok_and(|t| t >= started);
    let done = |id: &str| match record_state::<R>(dir, id) {
        RecordState::Read(r) => !redo(&r) || fresh(id),
        RecordState::Missing => false,
        RecordState::Unreadable(u) => {
            match set_aside(&u.file) {
                Ok(to) => eprintln!("{u}\n  kept as {}; solving {id} again", to.display()),
                Err(e) => eprintln!("{u}\n  ({e}); solving {id} again"),
            }
            false
        }
    };
    let todo: Vec<&(String, J)> = mine.iter().copied().filter(|(id, _)| !done(id)).collect();
    let resumed = mine.len() - todo.len();
    let mut report = BatchReport { in_shard: mine.len(), resumed, ..Default::default() };
    if resumed > 0 {
        eprintln!("{resumed} of {} jobs already done in {} (resuming)", mine.len(), dir.display());
    }
    let tty = std::io::stderr().is_terminal();
    let multi =
        MultiProgress::with_draw_target(if tty { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() });
    let total = todo.len();
    let overall = multi.add(ProgressBar::new(total as u64));
    overall.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} done, {msg} [{elapsed_precise}, about {eta} left]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let successes = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let ran = AtomicUsize::new(0);
    let by_others = AtomicUsize::new(0);
    overall.set_message("0 successful");
    let errors = Mutex::new(Vec::new());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| StudyError::run(format!("cannot start {threads} worker threads: {e}")))?;
    let say = |line: &str| if tty { overall.println(line) } else { eprintln!("{line}") };
    let stop = AtomicBool::new(false);
    std::thread::scope(|beat| {
        beat.spawn(|| claims.heartbeat(&stop));
        let mut pending = todo;
        loop {
            // jobs another live worker holds, and jobs not ready: looked at again after this round
            let held = Mutex::new(Vec::new());
            let waiting = Mutex::new(Vec::new());
            // FIFO: the jobs start in the order given (rayon's plain scope runs a thread's
            // spawned jobs last-in first-out, so a one-thread `--starts 50` began with seed
            // 50, and an interrupted batch held the last seeds instead of the first)
            pool.scope_fifo(|s| {
                for job in &pending {
                    let (id, work) = (&job.0, &job.1);
                    let (multi, overall, successes, finished, errors) =
                        (&multi, &overall, &successes, &finished, &errors);
                    let (run, success, claims, held, say, done) = (&run, &success, &claims, &held, &say, &done);
                    let (ran, by_others, waiting, gate) = (&ran, &by_others, &waiting, &gate);
                    s.spawn_fifo(move |_| {
                        let finished_elsewhere = || {
                            by_others.fetch_add(1, Ordering::SeqCst);
                            finished.fetch_add(1, Ordering::SeqCst);
                            overall.inc(1);
                        };
                        // another worker may have finished it since the list was made
                        if done(id) {
                            return finished_elsewhere();
                        }
                        if gate.ready.is_some_and(|ready| !ready(work)) {
                            waiting.lock().unwrap_or_else(|e| e.into_inner()).push(*job);
                            return;
                        }
                        match claims.try_claim(id) {
                            Ok(ClaimOutcome::HeldBy(owner)) => {
                                held.lock().unwrap_or_else(|e| e.into_inner()).push((*job, owner));
                                return;
                            }
                            Ok(ClaimOutcome::Claimed { took_over: Some(from) }) => {
                                say(&format!("{id}: taking over from {from}"));
                            }
                            Ok(ClaimOutcome::Claimed { took_over: None }) => {}
                            Err(e) => {
                                errors.lock().unwrap_or_else(|e| e.into_inner()).push((id.clone(), e.to_string()));
                                say(&format!("{id}: error: {e}"));
                                return;
                            }
                        }
                        // finished by a worker that released its claim after the look above
                        if done(id) {
                            claims.release(id);
                            return finished_elsewhere();
                        }
                        let bar = tty.then(|| {
                            let b = multi.add(ProgressBar::new_spinner());
                            b.enable_steady_tick(Duration::from_millis(500));
                            b
                        });
                        let progress = JobProgress { bar, label: id.clone(), last_print: Mutex::new(Instant::now()) };
                        let permit = gate.permits.map(Permits::acquire);
                        let t = Instant::now();
                        let outcome = run(work, &progress).and_then(|r| {
                            let path = record_path(dir, id);
                            write_atomic(&path, record_text(&r, &path)?.as_bytes())?;
                            Ok(r)
                        });
                        drop(permit);
                        claims.release(id);
                        ran.fetch_add(1, Ordering::SeqCst);
                        if let Some(b) = &progress.bar {
                            b.finish_and_clear();
                            multi.remove(b);
                        }
                        let done = finished.fetch_add(1, Ordering::SeqCst) + 1;
                        let line = match &outcome {
                            Ok(r) => {
                                let ok = success(r);
                                if ok {
                                    successes.fetch_add(1, Ordering::SeqCst);
                                }
                                format!(
                                    "[{done}/{total}] {id}: {} in {:.1} s",
                                    if ok { "success" } else { "no success" },
                                    t.elapsed().as_secs_f64()
                                )
                            }
                            Err(e) => {
                                errors.lock().unwrap_or_else(|e| e.into_inner()).push((id.clone(), e.to_string()));
                                format!("[{done}/{total}] {id}: error: {e}")
                            }
                        };
                        say(&line);
                        overall.inc(1);
                        overall.set_message(format!("{} successful", successes.load(Ordering::SeqCst)));
                    });
                }
            });
            let held = held.into_inner().unwrap_or_else(|e| e.into_inner());
            let waiting = waiting.into_inner().unwrap_or_else(|e| e.into_inner());
            if held.is_empty() && waiting.is_empty() {
                break;
            }
            let owners: std::collections::BTreeSet<&str> = held.iter().map(|(_, o)| o.as_str()).collect();
            let mut message = format!("{} successful", successes.load(Ordering::SeqCst));
            if !held.is_empty() {
                message += &format!("; {} held by {}", held.len(), owners.into_iter().collect::<Vec<_>>().join(", "));
            }
            if !waiting.is_empty() {
                message += &format!("; {} waiting for what they start from", waiting.len());
            }
            overall.set_message(message);
            // wait for the other workers (their jobs finish, or their heartbeats stop) and
            // for what the waiting jobs start from
            let pause = if held.is_empty() {
                claims.poll_interval().min(Duration::from_secs(1))
            } else {
                claims.poll_interval()
            };
            std::thread::sleep(pause);
            // in the order given
            let mut next: Vec<&(String, J)> = held.into_iter().map(|(j, _)| j).chain(waiting).collect();
            next.sort_by_key(|j| jobs.iter().position(|k| std::ptr::eq(k, *j)));
            pending = next;
        }
        stop.store(true, Ordering::SeqCst);
    });
    overall.finish_and_clear();
    report.ran = ran.into_inner();
    report.by_others = by_others.into_inner();
    report.errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    report.time_s = start.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_refuses_jobs_solved_with_other_settings() {
        let dir = std::env::temp_dir().join(format!("claim_settings_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let a =
            serde_json::json!({ "problem": { "nodes": 30, "stages": [{ "epsilon": 0.01 }, { "epsilon": 0.001 }] } });
        claim_settings(&dir, &a).unwrap();
        claim_settings(&dir, &a).unwrap();
        let mut b = a.clone();
        b["problem"]["stages"][1]["epsilon"] = serde_json::json!(0.002);
        let e = claim_settings(&dir, &b).unwrap_err().to_string();
        assert!(e.contains("problem.stages[1].epsilon differs"), "{e}");
        let mut c = a.clone();
        c["problem"]["max_iter"] = serde_json::json!(5);
        assert!(claim_settings(&dir, &c).unwrap_err().to_string().contains("problem.max_iter differs"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn jobs_start_in_the_order_given() {
        let dir = std::env::temp_dir().join(format!("batch_order_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let jobs: Vec<(String, u32)> = (0..6).map(|k| (format!("job_{k:02}"), k)).collect();
        let started = Mutex::new(Vec::new());
        let note = |j: &u32, _: &JobProgress| {
            started.lock().unwrap().push(*j);
            Ok(*j)
        };
        run_batch(&jobs, &dir, Shard::default(), 1, note, |_| true).unwrap();
        assert_eq!(*started.lock().unwrap(), vec![0, 1, 2, 3, 4, 5]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Jobs that are not ready wait without blocking the others, start once ready, and two
    /// batches side by side never run more jobs at once than their shared permits.
    #[test]
    fn gated_jobs_wait_for_what_they_start_from_and_share_permits() {
        let dir = std::env::temp_dir().join(format!("batch_gate_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let permits = Permits::new(1);
        let (running, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let work = |v: u32| {
            let now = running.fetch_add(1, Ordering::SeqCst) + 1;
            most.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(20));
            running.fetch_sub(1, Ordering::SeqCst);
            Ok::<u32, StudyError>(v)
        };
        let first: Vec<(String, u32)> = vec![("first".into(), 100)];
        let later: Vec<(String, u32)> = (0..4).map(|k| (format!("later_{k}"), k)).collect();
        let first_done = || record_path(&dir, "first").exists();
        // job 3 does not need the first batch: it may run before it
        let ready = |k: &u32| *k == 3 || first_done();
        let started_early = Mutex::new(Vec::new());
        std::thread::scope(|s| {
            let a = s.spawn(|| {
                let gate = Gate { ready: None, permits: Some(&permits) };
                run_batch_gated(&first, &dir, Shard::default(), 2, |v, _| work(*v), |_| true, |_| false, gate)
            });
            let gate = Gate { ready: Some(&ready), permits: Some(&permits) };
            let run = |k: &u32, _: &JobProgress| {
                if !first_done() {
                    started_early.lock().unwrap().push(*k);
                }
                work(*k)
            };
            let b = run_batch_gated(&later, &dir, Shard::default(), 2, run, |_| true, |_| false, gate).unwrap();
            assert_eq!((b.ran, b.errors.len()), (4, 0));
            assert_eq!(a.join().unwrap().unwrap().ran, 1);
        });
        let early = started_early.into_inner().unwrap();
        assert!(early.iter().all(|&k| k == 3), "{early:?}");
        assert_eq!(most.load(Ordering::SeqCst), 1, "one permit: one job at a time");
        let values: Vec<u32> = read_records::<u32>(&dir).0.iter().map(|(_, v)| *v).collect();
        assert_eq!(values, vec![100, 0, 1, 2, 3]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn shard_parses_and_partitions() {
        assert_eq!("2/4".parse::<Shard>().unwrap(), Shard { index: 2, count: 4 });
        for bad in ["0/4", "5/4", "1/0", "x", "1/2/3", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let s: Vec<Shard> = (1..=3).map(|i| Shard { index: i, count: 3 }).collect();
        for k in 0..10 {
            assert_eq!(s.iter().filter(|s| s.contains(k)).count(), 1);
        }
    }

    #[test]
    fn batch_resumes_and_shards_into_one_folder() {
        let dir = std::env::temp_dir().join(format!("batch_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let jobs: Vec<(String, u32)> = (0..7).map(|k| (format!("job_{k:02}"), k)).collect();
        let square = |j: &u32, _: &JobProgress| if *j == 5 { Err(StudyError::run("five fails")) } else { Ok(j * j) };
        let r1 = run_batch(&jobs, &dir, "1/2".parse().unwrap(), 2, square, |_| true).unwrap();
        assert_eq!((r1.in_shard, r1.ran, r1.resumed), (4, 4, 0));
        let r2 = run_batch(&jobs, &dir, "2/2".parse().unwrap(), 2, square, |_| true).unwrap();
        assert_eq!((r2.in_shard, r2.ran), (3, 3));
        assert_eq!(r2.errors, vec![("job_05".to_string(), "five fails".to_string())]);
        // a full rerun only does the failed job again
        let r3 = run_batch(&jobs, &dir, Shard::default(), 1, square, |_| true).unwrap();
        assert_eq!((r3.resumed, r3.ran), (6, 1));
        let (records, bad) = read_records::<u32>(&dir);
        assert!(bad.is_empty());
        let values: Vec<u32> = records.iter().map(|(_, v)| *v).collect();
        assert_eq!(values, vec![0, 1, 4, 9, 16, 36]);
        // records the caller rejects are run again, the others kept
        let plus_one = |j: &u32, _: &JobProgress| Ok(j * j + 1);
        let r4 = run_batch_redoing(&jobs, &dir, Shard::default(), 2, plus_one, |_| true, |v: &u32| *v >= 16).unwrap();
        assert_eq!((r4.resumed, r4.ran), (4, 3));
        let values: Vec<u32> = read_records::<u32>(&dir).0.iter().map(|(_, v)| *v).collect();
        assert_eq!(values, vec![0, 1, 4, 9, 17, 26, 37]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
