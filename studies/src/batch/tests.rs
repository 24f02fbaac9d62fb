//! The batch layer: order, gates, shards, resumes, and the faults a cluster meets.

use super::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

#[test]
fn a_folder_refuses_jobs_solved_with_other_settings() {
    let dir = std::env::temp_dir().join(format!("claim_settings_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let a = serde_json::json!({ "problem": { "nodes": 30, "stages": [{ "epsilon": 0.01 }, { "epsilon": 0.001 }] } });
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
    Batch::new(&jobs, &dir).run(note).unwrap();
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
        let a = s.spawn(|| Batch::new(&first, &dir).threads(2).permits(&permits).run(|v, _| work(*v)));

        let run = |k: &u32, _: &JobProgress| {
            if !first_done() {
                started_early.lock().unwrap().push(*k);
            }
            work(*k)
        };
        let b = Batch::new(&later, &dir).threads(2).ready_when(&ready).permits(&permits).run(run).unwrap();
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
    let r1 = Batch::new(&jobs, &dir).shard("1/2".parse().unwrap()).threads(2).run(square).unwrap();
    assert_eq!((r1.in_shard, r1.ran, r1.resumed), (4, 4, 0));
    let r2 = Batch::new(&jobs, &dir).shard("2/2".parse().unwrap()).threads(2).run(square).unwrap();
    assert_eq!((r2.in_shard, r2.ran), (3, 3));
    let failed: Vec<(&str, FailureKind, &str)> =
        r2.errors.iter().map(|f| (f.job.as_str(), f.kind, f.message.as_str())).collect();
    assert_eq!(failed, [("job_05", FailureKind::Error, "five fails")]);
    assert_eq!(read_failure(&dir, "job_05").map(|f| f.message), Some("five fails".to_string()));
    // a full rerun only does the failed job again
    let r3 = Batch::new(&jobs, &dir).run(square).unwrap();
    assert_eq!((r3.resumed, r3.ran), (6, 1));
    let (records, bad) = read_records::<u32>(&dir);
    assert!(bad.is_empty());
    let values: Vec<u32> = records.iter().map(|(_, v)| *v).collect();
    assert_eq!(values, vec![0, 1, 4, 9, 16, 36]);
    // records the caller rejects are run again, the others kept
    let plus_one = |j: &u32, _: &JobProgress| Ok(j * j + 1);
    let r4 = Batch::new(&jobs, &dir).threads(2).redo(|v: &u32| *v >= 16).run(plus_one).unwrap();
    assert_eq!((r4.resumed, r4.ran), (4, 3));
    let values: Vec<u32> = read_records::<u32>(&dir).0.iter().map(|(_, v)| *v).collect();
    assert_eq!(values, vec![0, 1, 4, 9, 17, 26, 37]);
    let _ = std::fs::remove_dir_all(&dir);
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("batch_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    n.sort();
    n
}

/// A job that panics ends as a failed job (its message in the report and in its note),
/// its claim is released, and the batch goes on to the other jobs and returns.
#[test]
fn a_panicking_job_ends_as_a_failed_job_and_the_worker_goes_on() {
    let dir = fresh_dir("panic");
    let jobs: Vec<(String, u32)> = (0..3).map(|k| (format!("job_{k}"), k)).collect();
    let (send, receive) = std::sync::mpsc::channel();
    let d = dir.clone();
    std::thread::spawn(move || {
        let run = |j: &u32, _: &JobProgress| -> Result<u32, StudyError> {
            assert!(*j != 1, "job one's model hit a bug");
            Ok(*j)
        };
        let _ = send.send(Batch::new(&jobs, &d).threads(2).run(run));
    });
    let report =
        receive.recv_timeout(Duration::from_secs(60)).expect("the batch returns after a panicking job").unwrap();
    assert_eq!(report.ran, 3);
    assert_eq!(report.errors.len(), 1);
    let f = &report.errors[0];
    assert_eq!((f.job.as_str(), f.kind), ("job_1", FailureKind::Panic));
    assert!(f.message.contains("job one's model hit a bug"), "{}", f.message);
    assert!(!dir.join("job_1.claim").exists(), "the panicking job's claim is released");
    assert_eq!(read_failure(&dir, "job_1").map(|f| f.kind), Some(FailureKind::Panic));
    assert_eq!(read_records::<u32>(&dir).0.len(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Measured {
    objective: f64,
    rates: std::collections::BTreeMap<String, f64>,
    violation: Option<f64>,
}

/// A record with NaN and ±∞ is read back as it was written, and a second run resumes it
/// instead of setting it aside and solving it again.
#[test]
fn a_record_with_nan_is_read_back_and_its_job_not_solved_again() {
    let dir = fresh_dir("nan");
    let jobs = vec![("start".to_string(), ())];
    let solves = AtomicUsize::new(0);
    let run = |_: &(), _: &JobProgress| {
        solves.fetch_add(1, Ordering::SeqCst);
        let rates = [("CONT18".to_string(), f64::INFINITY), ("UMB10".to_string(), f64::NEG_INFINITY)];
        Ok(Measured { objective: f64::NAN, rates: rates.into_iter().collect(), violation: Some(f64::NAN) })
    };
    let first = Batch::new(&jobs, &dir).run(run).unwrap();
    let second = Batch::new(&jobs, &dir).run(run).unwrap();
    assert_eq!((first.ran, second.ran, second.resumed), (1, 0, 1));
    assert_eq!(solves.load(Ordering::SeqCst), 1);
    let (records, unreadable) = read_records::<Measured>(&dir);
    assert!(unreadable.is_empty(), "{unreadable:?}");
    let r = &records[0].1;
    assert!(r.objective.is_nan() && r.violation.is_some_and(f64::is_nan));
    assert_eq!((r.rates["CONT18"], r.rates["UMB10"]), (f64::INFINITY, f64::NEG_INFINITY));
    assert!(set_aside_records(&dir).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A record a newer program wrote, and one that cannot be read at all, are left in place
/// untouched and their jobs not run; a corrupt one is set aside and its job run again.
#[test]
fn newer_and_unreadable_records_are_left_in_place_and_corrupt_ones_set_aside() {
    let dir = fresh_dir("refused");
    let jobs: Vec<(String, u32)> =
        ["newer", "unreadable", "corrupt", "fresh"].iter().map(|n| (n.to_string(), 7)).collect();
    let newer = r#"{"value": 1, "schema_version": 99}"#;
    std::fs::write(record_path(&dir, "newer"), newer).unwrap();
    // a folder where the record should be: reading it fails with an I/O error (EISDIR),
    // as a record without read permission, on a stale NFS handle or with no file handles
    // left does (root may read any file, so permissions cannot stand in for it here)
    std::fs::create_dir_all(record_path(&dir, "unreadable")).unwrap();
    std::fs::write(record_path(&dir, "corrupt"), "{\"value\": 1").unwrap();
    let ran = Mutex::new(Vec::new());
    let run = |j: &u32, p: &JobProgress| {
        ran.lock().unwrap().push(p.label.clone());
        Ok(*j)
    };
    let r = Batch::new(&jobs, &dir).run(run).unwrap();
    assert_eq!(*ran.lock().unwrap(), ["corrupt", "fresh"]);
    assert_eq!((r.in_shard, r.ran, r.resumed), (4, 2, 0));
    assert_eq!(std::fs::read_to_string(record_path(&dir, "newer")).unwrap(), newer, "left untouched");
    assert!(record_path(&dir, "unreadable").is_dir());
    assert_eq!(set_aside_records(&dir), [dir.join("corrupt.json.corrupt")]);
    let (ok, bad) = read_records::<u32>(&dir);
    assert_eq!(ok.iter().map(|(id, _)| id.as_str()).collect::<Vec<_>>(), ["corrupt", "fresh"]);
    let reasons: Vec<String> = bad.iter().map(ToString::to_string).collect();
    assert!(reasons.iter().any(|r| r.contains("newer.json: schema version 99")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("unreadable.json: cannot read")), "{reasons:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A record and the trajectory written with it are one unit: a zeroed or missing CSV makes
/// the record corrupt (named with the sizes), and its job is solved again.
#[test]
fn a_record_whose_trajectory_changed_is_corrupt_and_solved_again() {
    let dir = fresh_dir("attached");
    let jobs = vec![("start".to_string(), ())];
    let run = |_: &(), p: &JobProgress| {
        let csv = dir.join("start.csv");
        write_atomic(&csv, b"time,q\n0,1\n0.5,2\n")?;
        p.attach(&csv);
        Ok(serde_json::json!({ "value": 1 }))
    };
    Batch::new(&jobs, &dir).run(run).unwrap();
    assert!(matches!(record_state::<serde_json::Value>(&dir, "start"), RecordState::Read(_)));
    std::fs::write(dir.join("start.csv"), vec![0u8; 19]).unwrap();
    match record_state::<serde_json::Value>(&dir, "start") {
        RecordState::Corrupt(u) => {
            assert!(u.reason.contains("its file start.csv does not match it (19 bytes"), "{}", u.reason)
        }
        other => panic!("{other:?}"),
    }
    let again = Batch::new(&jobs, &dir).run(run).unwrap();
    assert_eq!(again.ran, 1);
    assert!(matches!(record_state::<serde_json::Value>(&dir, "start"), RecordState::Read(_)));
    std::fs::remove_file(dir.join("start.csv")).unwrap();
    match record_state::<serde_json::Value>(&dir, "start") {
        RecordState::Corrupt(u) => assert!(u.reason.contains("its file start.csv is missing"), "{}", u.reason),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A job whose workers keep dying (a claim left behind, taken over, left behind again) is
/// given up as failed after [`MAX_JOB_ATTEMPTS`] instead of killing every worker.
#[test]
fn a_job_that_kills_its_workers_is_given_up_after_the_attempt_limit() {
    let dir = fresh_dir("attempts");
    let jobs = vec![("oom".to_string(), ()), ("fine".to_string(), ())];
    let claim = serde_json::json!({ "owner": "node7:4242", "nonce": "n1", "attempt": MAX_JOB_ATTEMPTS });
    std::fs::write(dir.join("oom.claim"), claim.to_string()).unwrap();
    let ran = Mutex::new(Vec::new());
    let run = |_: &(), p: &JobProgress| {
        ran.lock().unwrap().push(p.label.clone());
        Ok(0u32)
    };
    let r = Batch::new(&jobs, &dir).claim_timeout(Duration::from_millis(200)).run(run).unwrap();
    assert_eq!(*ran.lock().unwrap(), ["fine"]);
    let f = read_failure(&dir, "oom").expect("a failure note");
    assert_eq!((f.kind, f.attempts), (FailureKind::WorkerDied, MAX_JOB_ATTEMPTS));
    assert!(f.message.contains("3 workers stopped while running it (the last: node7:4242"), "{}", f.message);
    assert_eq!(r.errors.len(), 1);
    assert!(!dir.join("oom.claim").exists());
    // a rerun tries it again (the limit is per line of takeovers), and a record clears the note
    let r = Batch::new(&jobs, &dir).run(run).unwrap();
    assert_eq!((r.ran, r.errors.len()), (1, 0));
    assert!(read_failure(&dir, "oom").is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Job ids name files: two jobs of one id, or an id that is a path, are refused by name.
#[test]
fn job_ids_must_be_unique_file_names() {
    let dir = fresh_dir("ids");
    let run = |_: &(), _: &JobProgress| Ok(0u32);
    let twice = vec![("walking_1.30".to_string(), ()), ("walking_1.30".to_string(), ())];
    let e = Batch::new(&twice, &dir).run(run).unwrap_err().to_string();
    assert!(e.contains("two jobs of the batch are both named `walking_1.30`"), "{e}");
    for bad in ["", ".hidden", "../up", "a/b"] {
        let e = Batch::new(&[(bad.to_string(), ())], &dir).run(run).unwrap_err();
        assert!(e.to_string().contains("cannot name a job's files"), "{bad}: {e}");
    }
    assert!(names_in(&dir).is_empty(), "nothing was run");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two workers with different settings starting on one fresh folder: exactly one may
/// use it, the other is refused (a read-then-write let both pass).
#[test]
fn of_two_workers_with_other_settings_on_a_fresh_folder_one_is_refused() {
    for round in 0..50 {
        let dir = fresh_dir(&format!("settings_race{round}"));
        let barrier = std::sync::Barrier::new(2);
        let results: Vec<bool> = std::thread::scope(|s| {
            let handles: Vec<_> = [0.01, 0.02]
                .iter()
                .map(|eps| {
                    let (dir, barrier) = (&dir, &barrier);
                    s.spawn(move || {
                        barrier.wait();
                        claim_settings(dir, &serde_json::json!({ "epsilon": eps })).is_ok()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(results.iter().filter(|ok| **ok).count(), 1, "round {round}: {results:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_path_a_record_names_must_lie_inside_its_folder() {
    let dir = Path::new("/data/out");
    assert_eq!(path_inside(dir, "starts/effort_seed001.csv").unwrap(), dir.join("starts/effort_seed001.csv"));
    for bad in ["/etc/passwd", "../other/x.csv", "starts/../../x.csv", ""] {
        let e = path_inside(dir, bad).unwrap_err();
        assert!(e.contains("is not a file inside the output folder /data/out"), "{bad}: {e}");
    }
}

/// A worker whose claim another worker took over while the job ran (it was paused, say)
/// sees that during the job, and writes nothing: the new owner's record is not overwritten.
#[test]
fn a_worker_that_lost_its_claim_writes_nothing() {
    let dir = fresh_dir("lost");
    let jobs = vec![("start".to_string(), ())];
    let saw_loss = AtomicBool::new(false);
    let run = |_: &(), p: &JobProgress| {
        // another worker takes the claim over (as after a pause longer than the timeout)
        let other = serde_json::json!({ "owner": "node2:77", "nonce": "theirs", "attempt": 2 });
        write_atomic(&dir.join("start.claim"), other.to_string().as_bytes())?;
        let t = Instant::now();
        while !p.claim_lost() && t.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(10));
        }
        saw_loss.store(p.claim_lost(), Ordering::SeqCst);
        Ok(1u32)
    };
    let r = Batch::new(&jobs, &dir).claim_timeout(Duration::from_millis(200)).run(run).unwrap();
    assert!(saw_loss.load(Ordering::SeqCst), "the heartbeat tells the job its claim is lost");
    assert_eq!((r.ran, r.errors.len()), (1, 0));
    assert!(!record_path(&dir, "start").exists(), "no record written over the new owner's");
    let claim = std::fs::read_to_string(dir.join("start.claim")).unwrap();
    assert!(claim.contains("node2:77"), "the new owner's claim is left alone: {claim}");
    std::fs::remove_dir_all(&dir).unwrap();
}
