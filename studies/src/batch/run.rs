//! How a batch runs: each job looked at on disk, claimed, run on the thread pool with its
//! heartbeat and progress bar, and its record written; failures noted, claims released.

use super::*;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// What identifies one version of a file on disk (size, modification time and, on Unix,
/// its inode), compared only for equality: whether a record was rewritten since a worker
/// began, without comparing a file time with this host's clock.
#[derive(Clone, Debug, PartialEq, Eq)]
struct FileStamp(u64, Option<std::time::SystemTime>, u64);

fn stamp(path: &Path) -> Option<FileStamp> {
    let m = std::fs::metadata(path).ok()?;
    #[cfg(unix)]
    let inode = std::os::unix::fs::MetadataExt::ino(&m);
    #[cfg(not(unix))]
    let inode = 0;
    Some(FileStamp(m.len(), m.modified().ok(), inode))
}

/// A job's state as a worker sees it before claiming it.
enum Look {
    /// Its record is on disk (and kept), or was written by another worker during this run.
    Done,
    /// Another worker gave it up as failed during this run.
    FailedElsewhere,
    /// A record this program does not touch (a newer program's, or one it cannot read).
    Refused(Unreadable),
    /// To run; with the corrupt record to set aside first, if there is one.
    Todo(Option<Unreadable>),
}

/// The message a panic carried.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Sets a flag when dropped, also while a panic unwinds (the heartbeat's stop).
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// Job ids name files: unique within a batch, not empty, no folders, not hidden.
fn check_job_ids<J>(jobs: &[(String, J)]) -> Result<(), StudyError> {
    let mut seen = std::collections::HashSet::new();
    for (id, _) in jobs {
        if id.is_empty() || id.starts_with('.') || id.contains(['/', '\\']) {
            return Err(StudyError::run(format!("`{id}` cannot name a job's files (empty, hidden or a path)")));
        }
        if !seen.insert(id.as_str()) {
            return Err(StudyError::run(format!(
                "two jobs of the batch are both named `{id}`: their records would overwrite each other"
            )));
        }
    }
    Ok(())
}

/// The work of [`Batch::run`].
pub(super) fn run_jobs<J, R>(
    batch: Batch<'_, J, R>,
    run: impl Fn(&J, &JobProgress) -> Result<R, StudyError> + Sync,
) -> Result<BatchReport, StudyError>
where
    J: Sync,
    R: Serialize + DeserializeOwned + Send,
{
    let Batch { jobs, dir, shard, threads, success, redo, ready, permits, claim_timeout } = batch;
    let start = Instant::now();
    check_job_ids(jobs)?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let timeout = match claim_timeout {
        Some(t) => t,
        None => claim_timeout_from_env()?,
    };
    let claims = Claims::new(dir, timeout);
    let worker = claims.owner().to_string();
    let mine: Vec<&(String, J)> = jobs.iter().enumerate().filter(|(k, _)| shard.contains(*k)).map(|(_, j)| j).collect();
    // what was on disk when this run began: a record or failure note that differs later
    // was written by another worker during this run (so a job `redo` rejects, or one that
    // failed, is not run once more by every worker)
    let records_then: std::collections::HashMap<&str, Option<FileStamp>> =
        mine.iter().map(|(id, _)| (id.as_str(), stamp(&record_path(dir, id)))).collect();
    let failures_then: std::collections::HashMap<&str, Option<String>> =
        mine.iter().map(|(id, _)| (id.as_str(), read_failure(dir, id).map(|f| f.token))).collect();
    let look = |id: &str| -> Look {
        let changed = || records_then.get(id).is_some_and(|then| *then != stamp(&record_path(dir, id)));
        let failed_since = || {
            let now = read_failure(dir, id).map(|f| f.token);
            now.is_some() && failures_then.get(id).is_some_and(|then| *then != now)
        };
        match record_state::<R>(dir, id) {
            RecordState::Read(r) if !redo(&r) || changed() => Look::Done,
            RecordState::Refused(u) => Look::Refused(u),
            _ if failed_since() => Look::FailedElsewhere,
            RecordState::Corrupt(u) => Look::Todo(Some(u)),
            RecordState::Read(_) | RecordState::Missing => Look::Todo(None),
        }
    };
    let mut refused = 0;
    let mut todo: Vec<&(String, J)> = Vec::new();
    for job in &mine {
        match look(&job.0) {
            Look::Done | Look::FailedElsewhere => {}
            Look::Refused(u) => {
                refused += 1;
                eprintln!("{u}\n  left in place; {} is not solved again", job.0);
            }
            Look::Todo(corrupt) => {
                if let Some(u) = corrupt {
                    eprintln!("{u}\n  it is set aside and {} solved again once claimed", job.0);
                }
                todo.push(*job);
            }
        }
    }
    let resumed = mine.len() - todo.len() - refused;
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
    // a job that ends without a record: its note for every worker and the summary
    let fail = |id: &str, kind: FailureKind, message: String, attempts: u32| {
        let failure = JobFailure::new(id, kind, message, &worker, attempts);
        if claims.holds(id) {
            if let Err(e) = write_failure(dir, &failure) {
                say(&format!("{id}: {e}"));
            }
        }
        errors.lock().unwrap_or_else(|e| e.into_inner()).push(failure);
    };
    let stop = AtomicBool::new(false);
    std::thread::scope(|beat| {
        beat.spawn(|| claims.heartbeat(&stop));
        // the heartbeat stops however this scope ends, a panic included
        let _stop_heartbeat = SetOnDrop(&stop);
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
                    let (multi, overall, successes, finished) = (&multi, &overall, &successes, &finished);
                    let (run, success, claims, held, say, look) = (&run, &success, &claims, &held, &say, &look);
                    let (ran, by_others, waiting, fail) = (&ran, &by_others, &waiting, &fail);
                    s.spawn_fifo(move |_| {
                        let finished_elsewhere = || {
                            by_others.fetch_add(1, Ordering::SeqCst);
                            finished.fetch_add(1, Ordering::SeqCst);
                            overall.inc(1);
                        };
                        // another worker may have finished it since the list was made
                        if !matches!(look(id), Look::Todo(_)) {
                            return finished_elsewhere();
                        }
                        if ready.is_some_and(|ready| !ready(work)) {
                            waiting.lock().unwrap_or_else(|e| e.into_inner()).push(*job);
                            return;
                        }
                        let attempt = match claims.try_claim(id) {
                            Ok(ClaimOutcome::HeldBy(owner)) => {
                                held.lock().unwrap_or_else(|e| e.into_inner()).push((*job, owner));
                                return;
                            }
                            Ok(ClaimOutcome::Claimed { took_over, attempt }) => {
                                if let Some(from) = &took_over {
                                    say(&format!("{id}: taking over from {from} (attempt {attempt})"));
                                }
                                if attempt > MAX_JOB_ATTEMPTS {
                                    let why = format!(
                                        "{} workers stopped while running it (the last: {}); given up",
                                        attempt - 1,
                                        took_over.unwrap_or_default()
                                    );
                                    say(&format!("{id}: failed: {why}"));
                                    fail(id, FailureKind::WorkerDied, why, attempt - 1);
                                    claims.release(id);
                                    finished.fetch_add(1, Ordering::SeqCst);
                                    overall.inc(1);
                                    return;
                                }
                                attempt
                            }
                            Err(e) => {
                                say(&format!("{id}: error: {e}"));
                                fail(id, FailureKind::Error, e.to_string(), 0);
                                return;
                            }
                        };
                        // finished by a worker that released its claim after the look above;
                        // a corrupt record is set aside now, under the claim
                        match look(id) {
                            Look::Todo(None) => {}
                            Look::Todo(Some(u)) => match set_aside(&u.file) {
                                Ok(to) => say(&format!("{id}: its record was set aside as {}", to.display())),
                                Err(e) => say(&format!("{id}: {e}")),
                            },
                            _ => {
                                claims.release(id);
                                return finished_elsewhere();
                            }
                        }
                        let bar = tty.then(|| {
                            let b = multi.add(ProgressBar::new_spinner());
                            b.enable_steady_tick(Duration::from_millis(500));
                            b
                        });
                        let progress = JobProgress::new(bar, id, claims.lost_flag(id));
                        let permit = permits.map(Permits::acquire);
                        let t = Instant::now();
                        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(work, &progress)));
                        drop(permit);
                        let outcome = match outcome {
                            Ok(Ok(r)) => Ok(r),
                            Ok(Err(e)) => Err((FailureKind::Error, e.to_string())),
                            Err(payload) => {
                                Err((FailureKind::Panic, format!("panicked: {}", panic_message(&*payload))))
                            }
                        };
                        let outcome = match outcome {
                            // taken over meanwhile: the new owner's record is not overwritten
                            Ok(_) if !claims.holds(id) => None,
                            Ok(r) => Some(
                                write_record(dir, id, &r, &progress)
                                    .map(|()| r)
                                    .map_err(|e| (FailureKind::Error, e.to_string())),
                            ),
                            Err(e) => Some(Err(e)),
                        };
                        if let Some(Err((kind, message))) = &outcome {
                            fail(id, *kind, message.clone(), attempt);
                        }
                        claims.release(id);
                        ran.fetch_add(1, Ordering::SeqCst);
                        if let Some(b) = &progress.bar {
                            b.finish_and_clear();
                            multi.remove(b);
                        }
                        let done = finished.fetch_add(1, Ordering::SeqCst) + 1;
                        let line = match &outcome {
                            Some(Ok(r)) => {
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
                            Some(Err((kind, e))) => format!("[{done}/{total}] {id}: {}: {e}", kind.as_str()),
                            None => format!(
                                "[{done}/{total}] {id}: taken over by another worker while it ran; its result is not \
                                 written"
                            ),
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
    });
    overall.finish_and_clear();
    report.ran = ran.into_inner();
    report.by_others = by_others.into_inner();
    report.errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    report.time_s = start.elapsed().as_secs_f64();
    Ok(report)
}

/// Write job `id`'s record `r` with the files the job attached, and remove an earlier
/// failure note of it.
fn write_record<R: Serialize>(dir: &Path, id: &str, r: &R, progress: &JobProgress) -> Result<(), StudyError> {
    let path = record_path(dir, id);
    let attached = progress.attached.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let files = attached.iter().map(|f| Attachment::of(dir, f)).collect::<Result<Vec<_>, _>>()?;
    write_atomic(&path, record_text(r, &path, &files)?.as_bytes())?;
    clear_failure(dir, id);
    Ok(())
}
