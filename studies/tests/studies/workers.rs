//! Worker processes on one output folder, as on a cluster: the `gait` binary started twice
//! on one folder splits the starts (each solved once, the summary as one process's), a
//! killed worker's start is finished by another, and a batch in which no start converges
//! exits with status 1.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A reduced gait study of `starts` effort starts in a fresh folder (a TOML config, as a
/// user would write): two SQP iterations per stage on small meshes, a start in seconds.
fn study(name: &str, starts: usize) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("workers_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("study.toml");
    let text = format!(
        "starts = {starts}\nobjectives = [\"effort\"]\nthreads = 1\noutput = {:?}\n[problem]\nnodes = 6\n\
         max_iter_per_stage = 2\nmax_time_per_stage_s = 0.0\nrestore_at_start = false\n",
        dir.join("out")
    );
    std::fs::write(&config, text).unwrap();
    (config, dir.join("out"))
}

fn worker(config: &Path, claim_timeout_s: f64) -> Child {
    Command::new(env!("CARGO_BIN_EXE_gait"))
        .arg("--config")
        .arg(config)
        .env("STUDIES_CLAIM_TIMEOUT_S", claim_timeout_s.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the gait binary starts")
}

/// The starts a worker's output says it solved (`[k/n] <id>: success|no success in …`).
fn solved_by(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter_map(|l| l.strip_prefix('[').and_then(|l| l.split_once("] ")).map(|(_, rest)| rest))
        .filter(|rest| rest.contains(": success in") || rest.contains(": no success in"))
        .filter_map(|rest| rest.split(':').next().map(str::to_string))
        .collect()
}

/// The effort objective's summary without the fields that measure time (counts, the time
/// profile's iteration and QP counts, the best start).
fn summary_counts(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let e = v["objectives"]["effort"].as_object_mut().expect("an effort summary");
    e.remove("median_time_per_start_s");
    if let Some(p) = e.get_mut("time_profile").and_then(|p| p.as_object_mut()) {
        p.retain(|key, _| !key.ends_with("_s"));
    }
    v["objectives"]["effort"].take()
}

/// (status, objective value) of each start's record.
fn outcomes(out: &Path) -> BTreeMap<String, (String, f64)> {
    (1..=4)
        .map(|s| {
            let id = format!("effort_seed{s:03}");
            let text = std::fs::read_to_string(out.join(format!("starts/{id}.json"))).unwrap();
            let r: serde_json::Value = serde_json::from_str(&text).unwrap();
            (id, (r["status"].as_str().unwrap().to_string(), r["objective_value"].as_f64().unwrap()))
        })
        .collect()
}

#[test]
fn two_workers_on_one_folder_solve_each_start_once_and_summarise_as_one() {
    let (config, out) = study("two", 4);
    let a = worker(&config, 60.0);
    let b = worker(&config, 60.0);
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let log = |o: &Output| String::from_utf8_lossy(&o.stderr).to_string();
    assert!(a.status.code().is_some() && b.status.code().is_some(), "{}\n{}", log(&a), log(&b));
    let (by_a, by_b) = (solved_by(&a), solved_by(&b));
    let mut all: Vec<&String> = by_a.iter().chain(&by_b).collect();
    all.sort();
    let expected: Vec<String> = (1..=4).map(|s| format!("effort_seed{s:03}")).collect();
    assert_eq!(all, expected.iter().collect::<Vec<_>>(), "a: {by_a:?}, b: {by_b:?}\n{}\n{}", log(&a), log(&b));
    for id in &expected {
        assert!(out.join(format!("starts/{id}.json")).is_file());
        assert!(!out.join(format!("starts/{id}.claim")).exists(), "{id}'s claim was left behind");
    }
    // one process on its own folder: the same counts and the same best objective
    let (config_one, out_one) = study("one", 4);
    let one = worker(&config_one, 60.0).wait_with_output().unwrap();
    assert_eq!(solved_by(&one).len(), 4, "{}", log(&one));
    assert_eq!(summary_counts(&out), summary_counts(&out_one));
    assert_eq!(outcomes(&out), outcomes(&out_one), "the starts are deterministic: the same wherever solved");
    assert_eq!(a.status.code(), one.status.code());
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
    let _ = std::fs::remove_dir_all(out_one.parent().unwrap());
}

#[test]
fn a_killed_workers_start_is_finished_by_another() {
    let (config, out) = study("killed", 3);
    let mut a = worker(&config, 1.5);
    // kill the worker as soon as it holds a claim (in the middle of its first start)
    let starts = out.join("starts");
    let t0 = Instant::now();
    let claimed = loop {
        let claim = std::fs::read_dir(&starts).ok().and_then(|entries| {
            entries.filter_map(|e| e.ok().map(|e| e.path())).find(|p| p.extension().is_some_and(|x| x == "claim"))
        });
        if let Some(c) = claim {
            break c;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "worker a never claimed a start");
        std::thread::sleep(Duration::from_millis(10));
    };
    a.kill().unwrap();
    a.wait().unwrap();
    let id = claimed.file_stem().unwrap().to_str().unwrap().to_string();
    assert!(claimed.exists(), "a killed worker leaves its claim");
    assert!(!starts.join(format!("{id}.json")).exists(), "{id} was finished before the kill");
    let b = worker(&config, 1.5).wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&b.stderr).to_string();
    assert!(log.contains(&format!("{id}: taking over from")) && log.contains(&format!(":{}", a.id())), "{log}");
    let mut by_b = solved_by(&b);
    by_b.sort();
    assert_eq!(by_b, ["effort_seed001", "effort_seed002", "effort_seed003"], "{log}");
    assert!(starts.join(format!("{id}.json")).is_file() && !claimed.exists());
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn a_batch_without_a_converged_start_exits_with_status_1() {
    let (config, out) = study("none", 1);
    let text = std::fs::read_to_string(&config).unwrap().replace("max_iter_per_stage = 2", "max_iter_per_stage = 1");
    std::fs::write(&config, text).unwrap();
    let o = worker(&config, 60.0).wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{log}");
    assert!(log.contains("no start of effort converged"), "{log}");
    assert!(out.join("summary.json").is_file(), "the summary is written all the same");
    // bad input is status 2
    let o = Command::new(env!("CARGO_BIN_EXE_gait")).args(["--starts", "0", "--output"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A start that fails with an error is counted and named in `summary.json` and
/// `report.md`, the exit status is 3 (a scheduler can requeue), also for `--report-only`,
/// and a rerun solves it once the cause is gone.
#[test]
fn a_failed_start_is_counted_named_and_in_the_exit_status() {
    let (config, out) = study("fails", 2);
    // start 2's trajectory cannot be written: a folder stands where its file goes
    let obstacle = out.join("starts/effort_seed002.csv");
    std::fs::create_dir_all(obstacle.join("x")).unwrap();
    let o = worker(&config, 60.0).wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(3), "{log}");
    assert!(log.contains("1 start(s) failed without a record"), "{log}");
    let failed = &summary(&out)["failed_jobs"];
    assert_eq!(failed["count"], 1, "{failed}");
    assert_eq!(failed["jobs"][0]["job"], "effort_seed002");
    assert_eq!(failed["jobs"][0]["kind"], "error");
    assert!(failed["jobs"][0]["message"].as_str().unwrap().contains("effort_seed002.csv"), "{failed}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Failed jobs") && report.contains("`effort_seed002` (error"), "{report}");
    let again = Command::new(env!("CARGO_BIN_EXE_gait")).arg("--config").arg(&config).arg("--report-only").output();
    assert_eq!(again.unwrap().status.code(), Some(3), "--report-only sees the failure on disk");
    std::fs::remove_dir_all(&obstacle).unwrap();
    let o = worker(&config, 60.0).wait_with_output().unwrap();
    // no failed start now; with two SQP iterations a stage, no start converges either
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(solved_by(&o), ["effort_seed002"], "only the failed start runs again");
    assert_eq!(summary(&out)["failed_jobs"]["count"], 0);
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// Settings a user can get wrong are refused with exit status 2 and a message, never a
/// panic or a silently different study.
#[test]
fn out_of_range_settings_are_refused_by_name() {
    let (_, out) = study("bad_settings", 1);
    let gait = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_gait"));
        c.args(["--objectives", "effort", "--nodes", "6", "--max-iter", "1", "--output"]).arg(&out);
        c
    };
    let o = gait().env("STUDIES_CLAIM_TIMEOUT_S", "1e20").output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{log}");
    assert!(log.contains("STUDIES_CLAIM_TIMEOUT_S must be a positive number of seconds up to 604800"), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    let o = gait().args(["--first-seed", "18446744073709551615", "--starts", "2"]).output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{log}");
    assert!(log.contains("runs past the largest seed"), "{log}");
    let o = gait().args(["--objectives", "effort,effort"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("lists effort twice"));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// The Slurm recipe in docs/studies.md is `scripts/gait_array.sbatch`, the file the Slurm
/// check runs (its directives and commands, line for line; the docs leave out its comments).
#[test]
fn the_docs_slurm_recipe_is_the_script_the_slurm_check_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = std::fs::read_to_string(root.join("scripts/gait_array.sbatch")).unwrap();
    let docs = std::fs::read_to_string(root.join("docs/studies.md")).unwrap();
    let lines: Vec<&str> =
        script.lines().filter(|l| !l.is_empty() && (!l.starts_with('#') || l.starts_with("#SBATCH"))).collect();
    assert!(lines.len() >= 6, "{lines:?}");
    assert!(
        docs.contains(&format!("```bash\n{}\n```", lines.join("\n"))),
        "docs/studies.md lacks:\n{}",
        lines.join("\n")
    );
    let check = std::fs::read_to_string(root.join("scripts/slurm_check.sh")).unwrap();
    assert!(check.contains("scripts/gait_array.sbatch"));
}

/// Every archived record still reads (the reference runs the docs quote, the other
/// archived studies, and records older programs wrote, kept as fixtures), with the reader
/// that batches use.
#[test]
fn every_archived_record_still_reads() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut batches: Vec<std::path::PathBuf> =
        std::fs::read_dir(here.join("../archive")).unwrap().map(|e| e.unwrap().path()).collect();
    batches.push(here.join("tests/fixtures/older_records"));
    let mut read = 0;
    let mut files = 0;
    for batch in batches {
        for (folder, gait) in [("starts", true), ("runs", false)] {
            let dir = batch.join(folder);
            if !dir.is_dir() {
                continue;
            }
            files += std::fs::read_dir(&dir)
                .unwrap()
                .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "json"))
                .count();
            let unreadable = if gait {
                let (ok, bad) = studies::batch::read_records::<studies::gait::StartRecord>(&dir);
                read += ok.len();
                bad
            } else {
                let (ok, bad) = studies::batch::read_records::<studies::correlation::GroupRecord>(&dir);
                read += ok.len();
                bad
            };
            assert!(unreadable.is_empty(), "{}: {unreadable:?}", dir.display());
        }
    }
    assert!(read >= 150 && read == files, "{read} archived records read of {files}");
}
