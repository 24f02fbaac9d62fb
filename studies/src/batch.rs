//! Batches of independent jobs (the starts of the gait study, the simulations of the
//! correlation study, a user's parameter sweep): run in parallel, with live progress,
//! every finished job's record written atomically to disk, resumable and shardable.
//!
//! A job's record is `DIR/<job id>.json`. It is written last, through a temporary file
//! and a rename, so it exists only when everything the job wrote is complete: a rerun
//! skips every job whose record exists and parses, and an interrupted run loses at most
//! the jobs that were running. `--shard I/N` runs only jobs I, I+N, I+2N, … (1-based), so
//! N machines sharing one output folder cover the batch once; the summary is rebuilt
//! from whatever records are on disk.

use crate::error::StudyError;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Which part of a batch this process runs: jobs `index`, `index + count`, … (1-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 1..=count.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Self { index: 1, count: 1 }
    }
}

impl FromStr for Shard {
    type Err = StudyError;
    /// `I/N` with 1 ≤ I ≤ N.
    fn from_str(s: &str) -> Result<Self, StudyError> {
        let bad = || StudyError::setting("shard", format!("must be I/N with 1 ≤ I ≤ N (e.g. 2/4), got `{s}`"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    /// Whether the job at `position` (0-based, in batch order) belongs to this shard.
    pub fn contains(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }
}

/// Write `bytes` to `path` atomically (temporary file in the same folder, then rename).
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let dir = path
        .parent()
        .ok_or_else(|| StudyError::OutputFolder { dir: path.to_path_buf(), reason: "has no parent folder".into() })?;
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("record");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| StudyError::io("write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| StudyError::io("replace", path, e))
}

/// Tie a batch's output folder to the settings its jobs are solved with: the first run
/// writes them to `dir/settings.json`; a later run (a resume, another shard) with other
/// settings is refused, because its records would be mixed with the folder's into one
/// summary as if they came from one study.
///
/// # Errors
/// Settings that differ from the folder's (the first differing key is named), an
/// unreadable settings file, or one that cannot be written.
pub fn claim_settings(dir: &Path, settings: &serde_json::Value) -> Result<(), StudyError> {
    let path = dir.join("settings.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let on_disk: serde_json::Value = serde_json::from_str(&text).map_err(|e| json_error(&path, &e))?;
            match first_difference(&on_disk, settings, "") {
                None => Ok(()),
                Some(key) => Err(StudyError::OutputFolder {
                    dir: dir.to_path_buf(),
                    reason: format!(
                        "holds jobs solved with other settings ({key} differs, see {}): use another output folder \
                         or remove this one",
                        path.display()
                    ),
                }),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            write_atomic(&path, crate::output::json_text(settings).as_bytes())
        }
        Err(e) => Err(StudyError::io("read", &path, e)),
    }
}

/// A JSON file that does not parse, with serde's line and column.
pub(crate) fn json_error(path: &Path, e: &serde_json::Error) -> StudyError {
    StudyError::data(path.display().to_string(), Some(e.line()), None, format!("not valid JSON ({e})"))
}

/// The path of the first key at which two JSON values differ (none if equal).
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value;
    let name = |k: &str| if at.is_empty() { k.to_string() } else { format!("{at}.{k}") };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &name(k)),
                _ => Some(name(k)),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            x.iter().zip(y).enumerate().find_map(|(i, (u, v))| first_difference(u, v, &format!("{at}[{i}]")))
        }
        _ => (a != b).then(|| if at.is_empty() { "the settings".to_string() } else { at.to_string() }),
    }
}

/// Write a trajectory as `dir/name` atomically (a temporary file, then a rename), so a
/// job's CSV is either complete or absent.
///
/// # Errors
/// The I/O error, with the file named.
pub fn write_trajectory_atomic(dir: &Path, name: &str, t: &transcription::Trajectory) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    t.write_csv(&tmp)?;
    let path = dir.join(name);
    std::fs::rename(&tmp, &path).map_err(|e| StudyError::io("replace", &path, e))
}

/// What a whole study run produced (the gait and correlation studies alike).
pub struct StudyOutcome<R> {
    /// Every record of this configuration on disk.
    pub records: Vec<R>,
    /// Record files that could not be read.
    pub unreadable: Vec<String>,
    /// Jobs whose run failed with an error (no record).
    pub errors: Vec<(String, String)>,
    /// Files written (summary, figures, report).
    pub files: Vec<PathBuf>,
    /// Wall time of this run \[s\].
    pub time_s: f64,
}

impl<R> StudyOutcome<R> {
    /// The lines a study binary prints after its table: failed jobs, unreadable records,
    /// the time and every file written (`records` describes the per-job folder).
    pub fn print_files(&self, records: &str) {
        for (id, e) in &self.errors {
            println!("error in {id}: {e}");
        }
        for f in &self.unreadable {
            println!("could not read record {f}");
        }
        println!("this run: {:.1} s; wrote {records} and", self.time_s);
        for f in &self.files {
            println!("  {}", f.display());
        }
    }
}

/// Every record `DIR/*.json` that parses as `R`, sorted by file name; files that do not
/// parse are reported by name in the second list (not silently dropped).
pub fn read_records<R: DeserializeOwned>(dir: &Path) -> (Vec<(String, R)>, Vec<String>) {
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return (ok, bad);
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    for p in paths {
        let id = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        match std::fs::read_to_string(&p).ok().and_then(|t| serde_json::from_str::<R>(&t).ok()) {
            Some(r) => ok.push((id, r)),
            None => bad.push(p.display().to_string()),
        }
    }
    (ok, bad)
}

/// What a running job reports to the progress display.
pub struct JobProgress {
    bar: Option<ProgressBar>,
    label: String,
    last_print: Mutex<Instant>,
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

/// How a batch went.
#[derive(Clone, Debug, Default)]
pub struct BatchReport {
    /// Jobs in this shard.
    pub in_shard: usize,
    /// Jobs skipped because their record was already on disk.
    pub resumed: usize,
    /// Jobs run now.
    pub ran: usize,
    /// Jobs whose run returned an error (message per job id); their records are absent.
    pub errors: Vec<(String, String)>,
    /// Wall time \[s\].
    pub time_s: f64,
}

/// The record `DIR/<id>.json`, if it exists and parses.
pub fn read_record<R: DeserializeOwned>(dir: &Path, id: &str) -> Option<R> {
    std::fs::read_to_string(dir.join(format!("{id}.json"))).ok().and_then(|t| serde_json::from_str(&t).ok())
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
    redo: impl Fn(&R) -> bool,
) -> Result<BatchReport, StudyError>
where
    J: Sync,
    R: Serialize + DeserializeOwned + Send,
{
    let start = Instant::now();
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create", dir, e))?;
    let record_path = |id: &str| dir.join(format!("{id}.json"));
    let mine: Vec<&(String, J)> = jobs.iter().enumerate().filter(|(k, _)| shard.contains(*k)).map(|(_, j)| j).collect();
    let done = |id: &str| read_record::<R>(dir, id).is_some_and(|r| !redo(&r));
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
    overall.set_message("0 successful");
    let errors = Mutex::new(Vec::new());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| StudyError::run(format!("cannot start {threads} worker threads: {e}")))?;
    // FIFO: the jobs start in the order given (rayon's plain scope runs a thread's spawned
    // jobs last-in first-out, so a one-thread `--starts 50` began with seed 50, and an
    // interrupted batch held the last seeds instead of the first)
    pool.scope_fifo(|s| {
        for (id, job) in todo.iter().map(|j| (&j.0, &j.1)) {
            let (multi, overall, successes, finished, errors) = (&multi, &overall, &successes, &finished, &errors);
            let (run, success, record_path) = (&run, &success, &record_path);
            s.spawn_fifo(move |_| {
                let bar = tty.then(|| {
                    let b = multi.add(ProgressBar::new_spinner());
                    b.enable_steady_tick(Duration::from_millis(500));
                    b
                });
                let progress = JobProgress { bar, label: id.clone(), last_print: Mutex::new(Instant::now()) };
                let t = Instant::now();
                let outcome = run(job, &progress).and_then(|r| {
                    let path = record_path(id);
                    let text = serde_json::to_string_pretty(&r)
                        .map_err(|e| StudyError::run(format!("cannot serialise {}: {e}", path.display())))?;
                    write_atomic(&path, text.as_bytes())?;
                    Ok(r)
                });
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
                if tty {
                    overall.println(&line);
                } else {
                    eprintln!("{line}");
                }
                overall.inc(1);
                overall.set_message(format!("{} successful", successes.load(Ordering::SeqCst)));
            });
        }
    });
    overall.finish_and_clear();
    report.ran = total;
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
