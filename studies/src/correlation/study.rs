//! The correlation study as a batch of simulations, grouped by subject and gait.

use super::config::CorrelationConfig;
use super::continuation::retry_from_data;
use super::data::{Condition, GaitKind};
use super::figures::scatter;
use super::records::{group_id, run_id, GroupRecord, RunRecord};
use super::reference::solve_from_reference;
use super::report::{condition_of, report_markdown, summary_json, table};
use super::retries::{solve_failed_by_subject_continuation, solve_failed_from_own_speeds};
use super::simulation::run_simulation;
use super::start::{nearest_in_speed, nearest_solution, reference_subject, Solved, Start};
use super::tracking::build_tracking;
use crate::batch::{
    failures_json, failures_markdown, read_failures, read_record, read_records, set_aside_records, unreadable_json,
    unreadable_markdown, write_atomic, Batch, JobProgress, Permits, Shard,
};
use crate::error::StudyError;
use crate::gait_problem::GaitStage;
use crate::output::{ensure_dir, write_json};
use crate::subjects::{write_subjects, Subject};
use models::gait2d::Gait2dParams;
use std::sync::atomic::{AtomicBool, Ordering};

/// One batch job: a subject's conditions of one gait kind, slowest first, each faster one
/// continued from the one before (a speed continuation: measured, subject 3 running at
/// 4.3 m/s from the data guess still had a violation of 9 after 328 iterations and 600 s,
/// and subject 1 walking at 1.8 m/s one of 0.16 after 258 iterations); then each speed
/// that did not converge is solved once more from the converged one nearest in speed
/// (measured: the reference's running at 3.6 m/s from the data ended at the iteration
/// limit, at 4.3 m/s it converged).
///
/// `earlier`: this group's record from an earlier run. Its runs with a stored solution,
/// and those that did not converge, are kept instead of solved again, so a rerun only
/// adds the second pass.
///
/// # Errors
/// As [`run_simulation`].
pub fn run_group(
    cfg: &CorrelationConfig,
    subject: &Subject,
    conditions: &[&Condition],
    keep_solutions: bool,
    earlier: Option<&GroupRecord>,
    progress: &JobProgress,
) -> Result<GroupRecord, StudyError> {
    let mut sorted = conditions.to_vec();
    sorted.sort_by(|a, b| a.speed_m_per_s.total_cmp(&b.speed_m_per_s));
    let stage = cfg.problem.stages.last().copied().unwrap_or(GaitStage::new(1e-3, 0.0));
    let mut solved: Vec<Solved> = Vec::new();
    for c in &sorted {
        let kept = earlier.and_then(|g| {
            g.runs.iter().find(|r| condition_of(cfg, r) == Some(*c) && (!r.solution.is_empty() || !r.converged()))
        });
        if let Some(r) = kept {
            let transcription = build_tracking(cfg, subject, c, &stage)?;
            solved.push(Solved { record: r.clone(), transcription, y: r.solution.clone() });
            continue;
        }
        let start = solved.last().map_or(Start::Data, Start::OtherSpeed);
        solved.push(run_simulation(cfg, subject, c, start, keep_solutions, progress)?);
    }
    for i in 0..solved.len() {
        let r = &solved[i].record;
        if r.converged() || !r.earlier_attempts.is_empty() {
            continue;
        }
        let speed = r.speed_m_per_s;
        let nearest = nearest_in_speed(
            (0..solved.len()).filter(|&j| j != i && solved[j].record.converged() && !solved[j].y.is_empty()),
            speed,
            |&j| solved[j].record.speed_m_per_s,
        );
        let Some(j) = nearest else { continue };
        let mut again =
            run_simulation(cfg, subject, sorted[i], Start::OtherSpeed(&solved[j]), keep_solutions, progress)?;
        again.record = again.record.after(&solved[i].record);
        solved[i] = again;
    }
    let gait = conditions.first().map_or(GaitKind::Walking, |c| c.gait);
    Ok(GroupRecord { subject: subject.id, gait, runs: solved.into_iter().map(|s| s.record).collect() })
}

/// A group whose second pass is still to do: a speed that did not converge and was not
/// retried, beside one that converged with its solution stored.
pub(super) fn group_needs_second_pass(g: &GroupRecord) -> bool {
    g.runs.iter().any(|r| !r.converged() && r.earlier_attempts.is_empty())
        && g.runs.iter().any(|r| r.converged() && !r.solution.is_empty())
}

/// What a whole run produced.
pub type CorrelationOutcome = crate::batch::StudyOutcome<RunRecord>;

/// Run this shard's simulations (skipping finished ones), then rebuild the summary, table,
/// figure and report from all records on disk.
///
/// # Errors
/// An invalid configuration or an output folder that cannot be written.
pub fn run(cfg: &CorrelationConfig, shard: Shard) -> Result<CorrelationOutcome, StudyError> {
    run_or_report(cfg, Some(shard))
}

/// Rebuild the summary, table, figure and report from the records on disk without
/// solving anything (e.g. after shards on several machines, or to look at a run that
/// is still going).
///
/// # Errors
/// An invalid configuration or an output folder that cannot be written.
pub fn report(cfg: &CorrelationConfig) -> Result<CorrelationOutcome, StudyError> {
    run_or_report(cfg, None)
}

fn run_or_report(cfg: &CorrelationConfig, shard: Option<Shard>) -> Result<CorrelationOutcome, StudyError> {
    // the run's wall time, measured here: the references' and the simulations' batches
    // run at the same time, so the sum of their times would count the overlap twice
    let started = std::time::Instant::now();
    cfg.validate()?;
    ensure_dir(&cfg.output)?;
    crate::batch::claim_settings(&cfg.output, &cfg.record_settings())?;
    let subjects = cfg.subjects.draw(&Gait2dParams::recommended())?;
    let mut files = write_subjects(&cfg.output, &subjects)?;
    let mut kinds: Vec<GaitKind> = cfg.conditions.iter().map(|c| c.gait).collect();
    kinds.sort();
    kinds.dedup();
    let of_kind = |k: GaitKind| cfg.conditions.iter().filter(|c| c.gait == k).collect::<Vec<_>>();
    // with reference starts a job is one simulation; otherwise a subject's speeds of one gait
    let jobs: Vec<(String, (&Subject, Vec<&Condition>))> = subjects
        .iter()
        .flat_map(|s| {
            if cfg.reference_start {
                cfg.conditions.iter().map(|c| (run_id(s.id, c), (s, vec![c]))).collect::<Vec<_>>()
            } else {
                kinds.iter().map(|&k| (group_id(s.id, k), (s, of_kind(k)))).collect()
            }
        })
        .collect();
    let dir = cfg.output.join("runs");
    let reference = reference_subject(cfg)?;
    let reference_jobs: Vec<(String, (&Subject, Vec<&Condition>))> = if cfg.reference_start {
        kinds.iter().map(|&k| (format!("reference_{}", k.as_str()), (&reference, of_kind(k)))).collect()
    } else {
        Vec::new()
    };
    let threads =
        if cfg.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { cfg.threads };
    let reference_id = |k: GaitKind| format!("reference_{}", k.as_str());
    // The reference's solves are not given up at the checkpoints: every subject starts
    // from them, and the checkpoints were measured on subjects. Measured (this solver,
    // from the data): the reference's running at 4.3 m/s was given up at iteration 150
    // with a violation above 1, and without a running reference every running
    // simulation starts from the data.
    let mut reference_cfg = CorrelationConfig { give_up: Vec::new(), ..cfg.clone() };
    if cfg.reference_max_iter > 0 {
        reference_cfg.problem.max_iter_per_stage = cfg.reference_max_iter;
    }
    let solve_references = shard.is_some() && !reference_jobs.is_empty();
    let references_over = AtomicBool::new(!solve_references);
    // at most `threads` solves at once over both batches
    let permits = Permits::new(threads);
    // a simulation starts once its gait's reference is final (or the references' batch
    // has ended without it: it then starts from the data)
    let reference_final =
        |k: GaitKind| read_record::<GroupRecord>(&dir, &reference_id(k)).is_some_and(|g| !group_needs_second_pass(&g));
    let ready = |(_, cs): &(&Subject, Vec<&Condition>)| {
        !cfg.reference_start
            || references_over.load(Ordering::SeqCst)
            || cs.first().is_none_or(|c| reference_final(c.gait))
    };
    // the reference's converged solution of the same gait nearest in speed, as on disk
    // when the simulation starts (measured: its running at 3.6 m/s from the data ended at
    // the iteration limit, at 4.3 m/s it converged)
    let reference_now = |c: &Condition| {
        let runs = read_record::<GroupRecord>(&dir, &reference_id(c.gait)).map_or_else(Vec::new, |g| g.runs);
        nearest_solution(runs, c.speed_m_per_s)
    };
    let (reference_report, simulations_report) = std::thread::scope(|scope| {
        // The references and the simulations run side by side, sharing `threads`
        // permits: a core that a finished reference frees takes up that gait's
        // simulations while the other gait's reference is still solving.
        let references = solve_references.then(|| {
            scope.spawn(|| {
                // every shard needs the references; one that finds them on disk skips them
                eprintln!(
                    "correlation: the reference subject (height {:.3} m, mass {:.1} kg, nominal muscles) first, {} jobs",
                    reference.height_m,
                    reference.mass_kg,
                    reference_jobs.len()
                );
                let earlier = |cs: &[&Condition]| {
                    read_record::<GroupRecord>(&dir, &reference_id(cs.first().map_or(GaitKind::Walking, |c| c.gait)))
                };
                let run = |(s, cs): &(&Subject, Vec<&Condition>), p: &JobProgress| {
                    run_group(&reference_cfg, s, cs, true, earlier(cs).as_ref(), p)
                };
                let r = Batch::new(&reference_jobs, &dir)
                    .threads(threads)
                    .success(|g: &GroupRecord| g.runs.iter().all(RunRecord::converged))
                    .redo(group_needs_second_pass)
                    .permits(&permits)
                    .run(run);
                references_over.store(true, Ordering::SeqCst);
                r
            })
        });
        let simulations = shard.map(|shard| {
            eprintln!(
                "correlation: {} simulations ({} subjects × {} conditions) in {} jobs ({}), shard {}/{}, {threads} at \
                 a time; records in {}",
                subjects.len() * cfg.conditions.len(),
                subjects.len(),
                cfg.conditions.len(),
                jobs.len(),
                if cfg.reference_start {
                    "one simulation each, from the reference subject's solution once it is solved"
                } else {
                    "a subject's speeds of one gait in turn"
                },
                shard.index,
                shard.count,
                dir.display()
            );
            let run = |(s, cs): &(&Subject, Vec<&Condition>), p: &JobProgress| {
                if cfg.reference_start {
                    // a record from the reference that failed (what --retry-failed reruns):
                    // its start is not tried again
                    let failed = cfg
                        .retry_failed
                        .then(|| read_record::<GroupRecord>(&dir, &run_id(s.id, cs[0])))
                        .flatten()
                        .and_then(|g| g.runs.into_iter().next())
                        .filter(|r| !r.included() && r.earlier_attempts.is_empty());
                    let record = match failed {
                        Some(first) => retry_from_data(cfg, s, cs[0], first, p)?,
                        None => solve_from_reference(cfg, s, cs[0], reference_now(cs[0]).as_ref(), p)?,
                    };
                    Ok(GroupRecord { subject: s.id, gait: cs[0].gait, runs: vec![record] })
                } else {
                    run_group(cfg, s, cs, false, None, p)
                }
            };
            Batch::new(&jobs, &dir)
                .shard(shard)
                .threads(threads)
                .success(|g: &GroupRecord| g.runs.iter().all(RunRecord::included))
                // solved again: a record started from the reference that failed and was not retried
                .redo(|g: &GroupRecord| {
                    cfg.retry_failed
                        && g.runs.iter().any(|r| {
                            !r.included() && r.earlier_attempts.is_empty() && r.initial_guess != r.gait.data().0
                        })
                })
                .ready_when(&ready)
                .permits(&permits)
                .run(run)
        });
        let references =
            references.map(|h| h.join().unwrap_or_else(|_| Err(StudyError::run("the references' batch panicked"))));
        (references, simulations)
    });
    for r in [reference_report, simulations_report].into_iter().flatten() {
        r?;
    }
    let reference_ids: std::collections::HashSet<&String> = reference_jobs.iter().map(|j| &j.0).collect();
    let references: Vec<RunRecord> = read_records::<GroupRecord>(&dir)
        .0
        .into_iter()
        .filter(|(id, _)| reference_ids.contains(id))
        .flat_map(|(_, g)| g.runs)
        .collect();
    let reference_for =
        |c: &Condition| nearest_solution(references.iter().filter(|r| r.gait == c.gait), c.speed_m_per_s);
    if let (Some(shard), true) = (shard, cfg.reference_start && cfg.retry_from_data) {
        solve_failed_from_own_speeds(cfg, &jobs, &dir, shard, threads)?;
    }
    if let (Some(shard), true) = (shard, cfg.reference_start && cfg.subject_continuation_steps >= 2) {
        solve_failed_by_subject_continuation(cfg, &jobs, &dir, shard, threads, &reference_for)?;
    }
    let (groups, unreadable) = read_records::<GroupRecord>(&dir);
    let set_aside = set_aside_records(&dir);
    let wanted: std::collections::HashSet<&String> = jobs.iter().map(|j| &j.0).collect();
    let mut records: Vec<RunRecord> =
        groups.into_iter().filter(|(id, _)| wanted.contains(id)).flat_map(|(_, g)| g.runs).collect();
    // only this configuration's conditions, in subject then condition order
    records.retain(|r| condition_of(cfg, r).is_some());
    let position = |r: &RunRecord| cfg.conditions.iter().position(|c| Some(c) == condition_of(cfg, r));
    records.sort_by_key(|r| (r.subject, position(r)));
    let path = cfg.output.join("summary.json");
    let failed = read_failures(&dir, reference_jobs.iter().chain(&jobs).map(|j| &j.0));
    let mut summary = summary_json(cfg, &records);
    summary["unreadable_records"] = unreadable_json(&unreadable, &set_aside);
    summary["failed_jobs"] = failures_json(&failed);
    write_json(&path, &summary)?;
    files.push(path);
    let path = cfg.output.join("cot_continuous_vs_original.svg");
    files.extend(scatter(cfg, &records).save(&path)?);
    let table = table(cfg, &records);
    let path = cfg.output.join("report.md");
    let text = report_markdown(cfg, &records, &table)
        + &unreadable_markdown(&unreadable, &set_aside)
        + &failures_markdown(&failed);
    write_atomic(&path, text.as_bytes())?;
    files.push(path);
    Ok(CorrelationOutcome { records, unreadable, set_aside, failed, files, time_s: started.elapsed().as_secs_f64() })
}
