//! Subject continuation: a failed subject reached in steps from the reference subject's parameters.

use super::config::CorrelationConfig;
use super::data::Condition;
use super::records::RunRecord;
use super::simulation::run_simulation;
use super::start::{reference_subject, Solved, Start, CONTINUED, SUBJECT_CONTINUATION};
use crate::batch::JobProgress;
use crate::error::StudyError;
use crate::subjects::Subject;

/// The subject continuation of one simulation
/// ([`CorrelationConfig::subject_continuation_steps`]): from the reference's solution
/// `reference` through subjects between the reference subject and `subject`, each step
/// within the iteration limit of a start from the reference. It stops at a step that does
/// not converge. The record is of the last step solved, the steps
/// before it listed as earlier attempts (their time included), and its start names the
/// continuation.
///
/// Why: a virtual subject differs from the reference in its size and in every muscle
/// parameter (5 % SD each); measured in the full run, 22 of the 33 running simulations on disk started
/// from the reference's solution were given up with violations of 1.7–240, while the
/// reference's solution is a converged gait of a subject close to each of them.
///
/// # Errors
/// As [`run_simulation`], and parameter sets that cannot be interpolated.
pub fn solve_by_subject_continuation(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    reference: &RunRecord,
    progress: &JobProgress,
) -> Result<RunRecord, StudyError> {
    let steps = cfg.subject_continuation_steps.max(1);
    let capped = cfg.capped_for_reference();
    let from = reference_subject(cfg)?;
    let mut previous: Option<(Solved, f64)> = None;
    // where the continuation started (the first step's start), which labels every step
    let mut origin: Option<String> = None;
    let mut k = 1;
    loop {
        let step = from.toward(subject, k as f64 / steps as f64)?;
        let start = match &previous {
            None => Start::Reference(reference),
            Some((p, height)) => Start::Continued(p, step.height_m / height),
        };
        let mut solved = run_simulation(&capped, &step, condition, start, true, progress)?;
        let start_label = match &origin {
            Some(o) if solved.record.initial_guess == CONTINUED => o.clone(),
            _ => solved.record.initial_guess.clone(),
        };
        origin.get_or_insert_with(|| start_label.clone());
        solved.record.initial_guess = format!("{start_label} ({SUBJECT_CONTINUATION}, step {k}/{steps})");
        if let Some((p, _)) = &previous {
            solved.record = solved.record.after(&p.record);
        }
        if !solved.record.converged() || k == steps {
            return Ok(solved.record);
        }
        previous = Some((solved, step.height_m));
        k += 1;
    }
}

/// Solve a simulation from the data after `first` failed; the record lists `first`.
///
/// # Errors
/// As [`run_simulation`].
pub(super) fn retry_from_data(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    first: RunRecord,
    progress: &JobProgress,
) -> Result<RunRecord, StudyError> {
    Ok(run_simulation(cfg, subject, condition, Start::Data, true, progress)?.record.after(&first))
}
