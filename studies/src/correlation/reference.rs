//! The reference subject, solved first; every subject's simulations start from its solutions.

use super::config::CorrelationConfig;
use super::continuation::{retry_from_data, solve_by_subject_continuation};
use super::data::Condition;
use super::records::RunRecord;
use super::simulation::run_simulation;
use super::start::Start;
use crate::batch::JobProgress;
use crate::error::StudyError;
use crate::subjects::Subject;

/// One simulation started from the reference's solution `reference` (from the data when
/// there is none), within [`CorrelationConfig::reference_start_max_iter`] iterations, and
/// solved again from the data when that does not converge to a plausible gait and
/// [`CorrelationConfig::retry_from_data`] is set. The record is of the last solve (its
/// trajectory is the one on disk), listing the earlier one.
///
/// # Errors
/// As [`run_simulation`].
pub fn solve_from_reference(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    reference: Option<&RunRecord>,
    progress: &JobProgress,
) -> Result<RunRecord, StudyError> {
    let Some(r) = reference else {
        return Ok(run_simulation(cfg, subject, condition, Start::Data, true, progress)?.record);
    };
    // solutions are kept: a failed speed of the same subject may start from them
    let first =
        run_simulation(&cfg.capped_for_reference(), subject, condition, Start::Reference(r), true, progress)?.record;
    if first.included() {
        return Ok(first);
    }
    let last = if cfg.subject_continuation_steps >= 2 {
        let continued = solve_by_subject_continuation(cfg, subject, condition, r, progress)?.after(&first);
        if continued.included() {
            return Ok(continued);
        }
        continued
    } else {
        first
    };
    if !cfg.retry_from_data {
        return Ok(last);
    }
    retry_from_data(cfg, subject, condition, last, progress)
}
