//! The second chances of simulations that failed: other speeds' solutions, subject continuation.

use super::config::CorrelationConfig;
use super::continuation::solve_by_subject_continuation;
use super::data::Condition;
use super::records::{run_id, GroupRecord, RunRecord};
use super::simulation::run_simulation;
use super::start::Start;
use super::start::{nearest_in_speed, OWN_SOLUTION, SUBJECT_CONTINUATION};
use crate::batch::{read_records, Batch, JobProgress, Shard};
use crate::error::StudyError;
use crate::subjects::Subject;
use std::collections::BTreeMap;

/// A simulation that failed from the reference and from the data, and was not yet started
/// from the subject's own solution at another speed.
pub(super) fn failed_twice(r: &RunRecord) -> bool {
    !r.included()
        && !r.earlier_attempts.is_empty()
        && !r.initial_guess.contains(OWN_SOLUTION)
        && !r.earlier_attempts.iter().any(|a| a.initial_guess.contains(OWN_SOLUTION))
}

/// The last pass of a run: each simulation of this shard that failed from both starts is
/// solved once more from the same subject's plausible solution of the same gait nearest in
/// speed (the speed continuation of the per-subject path), where there is one on disk.
pub(super) fn solve_failed_from_own_speeds(
    cfg: &CorrelationConfig,
    jobs: &[(String, (&Subject, Vec<&Condition>))],
    dir: &std::path::Path,
    shard: Shard,
    threads: usize,
) -> Result<crate::batch::BatchReport, StudyError> {
    let on_disk = first_runs_on_disk(dir);
    let own = |s: &Subject, c: &Condition| {
        nearest_in_speed(
            on_disk
                .values()
                .filter(|r| r.subject == s.id && r.gait == c.gait && r.speed_m_per_s != c.speed_m_per_s)
                .filter(|r| r.included() && !r.solution.is_empty()),
            c.speed_m_per_s,
            |r| r.speed_m_per_s,
        )
    };
    retry_pass(
        RetryPass {
            jobs,
            dir,
            shard,
            threads,
            what: "failed from the reference and from the data; solving them from the same subject's solution at \
                   another speed",
        },
        &on_disk,
        failed_twice,
        |s, c| own(s, c).is_some(),
        |s, c, first, p| {
            let from = own(s, c)
                .ok_or_else(|| StudyError::run(format!("{}: its neighbour changed during the run", run_id(s.id, c))))?;
            Ok(run_simulation(cfg, s, c, Start::OwnSpeed(from), true, p)?.record.after(first))
        },
    )
}

/// Each simulation's (first) record on disk, by job id.
fn first_runs_on_disk(dir: &std::path::Path) -> BTreeMap<String, RunRecord> {
    read_records::<GroupRecord>(dir)
        .0
        .into_iter()
        .filter_map(|(id, g)| g.runs.into_iter().next().map(|r| (id, r)))
        .collect()
}

/// Where a retry pass runs and what it tells the user it does.
struct RetryPass<'a, 'j> {
    jobs: &'a [(String, (&'j Subject, Vec<&'j Condition>))],
    dir: &'a std::path::Path,
    shard: Shard,
    threads: usize,
    what: &'a str,
}

/// A pass over the records on disk (`on_disk`) that solves again each simulation of this
/// shard whose record `needs` a retry and that `can` be retried, by `solve` (from the
/// record it replaces); the new record is written over the old one.
fn retry_pass(
    pass: RetryPass<'_, '_>,
    on_disk: &BTreeMap<String, RunRecord>,
    needs: fn(&RunRecord) -> bool,
    can: impl Fn(&Subject, &Condition) -> bool,
    solve: impl Fn(&Subject, &Condition, &RunRecord, &JobProgress) -> Result<RunRecord, StudyError> + Sync,
) -> Result<crate::batch::BatchReport, StudyError> {
    // this shard's jobs, chosen by their position in the whole list like the main pass
    let todo: Vec<(String, (&Subject, Vec<&Condition>))> = pass
        .jobs
        .iter()
        .enumerate()
        .filter(|(k, (id, (s, cs)))| pass.shard.contains(*k) && on_disk.get(id).is_some_and(needs) && can(s, cs[0]))
        .map(|(_, j)| j.clone())
        .collect();
    if todo.is_empty() {
        return Ok(crate::batch::BatchReport::default());
    }
    eprintln!("correlation: {} simulations {}", todo.len(), pass.what);
    Batch::new(&todo, pass.dir)
        .threads(pass.threads)
        .success(|g: &GroupRecord| g.runs.iter().all(RunRecord::included))
        .redo(|g: &GroupRecord| g.runs.iter().any(needs))
        .run(|(s, cs), p| {
            let id = run_id(s.id, cs[0]);
            let first =
                on_disk.get(&id).ok_or_else(|| StudyError::run(format!("{id}: its record changed during the run")))?;
            let again = solve(s, cs[0], first, p)?;
            Ok(GroupRecord { subject: s.id, gait: cs[0].gait, runs: vec![again] })
        })
}

/// A simulation that did not converge to a plausible gait and has not been through a
/// subject continuation.
pub(super) fn continuation_untried(r: &RunRecord) -> bool {
    !r.included()
        && !r.initial_guess.contains(SUBJECT_CONTINUATION)
        && !r.earlier_attempts.iter().any(|a| a.initial_guess.contains(SUBJECT_CONTINUATION))
}

/// A pass for the records on disk from before [`CorrelationConfig::subject_continuation_steps`]
/// (or a run with it off): each simulation of this shard that failed and has not been
/// through a subject continuation gets one, from the reference's solution
/// `reference_for` gives; the record lists every attempt.
pub(super) fn solve_failed_by_subject_continuation<'r>(
    cfg: &CorrelationConfig,
    jobs: &[(String, (&Subject, Vec<&Condition>))],
    dir: &std::path::Path,
    shard: Shard,
    threads: usize,
    reference_for: &(dyn Fn(&Condition) -> Option<&'r RunRecord> + Sync),
) -> Result<crate::batch::BatchReport, StudyError> {
    let what = format!(
        "failed without a subject continuation; solving them through {} subjects from the reference subject",
        cfg.subject_continuation_steps
    );
    retry_pass(
        RetryPass { jobs, dir, shard, threads, what: &what },
        &first_runs_on_disk(dir),
        continuation_untried,
        |_, c| reference_for(c).is_some(),
        |s, c, first, p| {
            let reference = reference_for(c)
                .ok_or_else(|| StudyError::run(format!("{}: the reference changed during the run", run_id(s.id, c))))?;
            Ok(solve_by_subject_continuation(cfg, s, c, reference, p)?.after(first))
        },
    )
}
