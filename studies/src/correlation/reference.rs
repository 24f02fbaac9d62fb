//! The reference subject, solved first; every subject's simulations start from its solutions.

use super::config::CorrelationConfig;
use super::continuation::{retry_from_data, solve_by_subject_continuation};
use super::data::Condition;
use super::records::RunRecord;
use super::simulation::{run_simulation, scaled_hip_motion, Start};
use crate::batch::JobProgress;
use crate::error::StudyError;
use crate::subjects::Subject;
use models::gait2d::{Gait2d, Gait2dParams};

/// The reference subject: mean height and mass of the distribution, segments scaled,
/// nominal muscles (number 0).
///
/// # Errors
/// A distribution whose mean height or mass is not positive.
pub fn reference_subject(cfg: &CorrelationConfig) -> Result<Subject, StudyError> {
    let (height_m, mass_kg) = (cfg.subjects.height_m[0], cfg.subjects.mass_kg[0]);
    let params = Gait2dParams::recommended()
        .scaled(height_m, mass_kg)
        .map_err(|e| StudyError::model("the reference subject", e))?;
    Ok(Subject { id: 0, height_m, mass_kg, params })
}

/// The guess for a subject from a solution `y_ref`, for the muscles of `from`, of a
/// problem with the same variables (the reference subject's, or a nearby subject's in a
/// subject continuation): the fibre lengths moved to keep every tendon's strain
/// ([`with_tendon_strains_kept`]), the motion scaled geometrically by the ratio of the
/// heights and the hip's forward position and velocity by the ratio of the speeds (when
/// the solution is of another speed of the same gait) (`scaled_hip_motion`), every
/// other variable kept, clamped into the subject's bounds. Measured (running 3.6 m/s,
/// subject 9 of the mirrored draw, `correlation_guess 9 2`): an initial violation (l1) of
/// 3.0e3 with the motion scaled but the fibres not moved, 4.1e2 with both.
///
/// # Errors
/// A solution of another size than the problem's, or for another number of muscles.
pub fn reference_guess(
    t: &transcription::Transcription<Gait2d>,
    y_ref: &[f64],
    from: &Gait2dParams,
    height_ratio: f64,
    speed_ratio: f64,
) -> Result<Vec<f64>, StudyError> {
    let n = solvers::Nlp::n(t);
    if y_ref.len() != n {
        return Err(StudyError::run(format!("the reference solution has {} variables, the problem {n}", y_ref.len())));
    }
    let y = with_tendon_strains_kept(t, y_ref, from)?;
    Ok(scaled_hip_motion(t, y, speed_ratio, height_ratio))
}

/// `y`, a point solved for the muscles of `from`, with every fibre length moved so that
/// each of `t`'s muscles has the tendon strain (relative to its strain at F_max) that the
/// muscle of `from` had at the same joint angles
/// ([`models::muscle::HillMuscle::fibre_length_for_same_tendon_strain`]); every other
/// variable kept. Why: a virtual subject's SEE slack length (and so its L0) differs from
/// the reference's by 5 % SD, which exceeds the tendon's whole elongation at F_max, so the
/// same normalised fibre lengths put the tendon forces off by several F_max. Measured
/// (running 3.6 m/s from the reference subject's solution, `correlation_guess 9 2`):
/// subject 9 of the independent draw 2.4e5 (l1) with the fibre lengths kept, 1.8e4 moved;
/// of the mirrored draw 3.0e3 kept, 4.1e2 moved (the motion scaled in both).
///
/// # Errors
/// `from` with another number of muscles than `t`'s model, or a point of another size.
pub fn with_tendon_strains_kept(
    t: &transcription::Transcription<Gait2d>,
    y: &[f64],
    from: &Gait2dParams,
) -> Result<Vec<f64>, StudyError> {
    let to = &t.problem().model().params;
    if from.muscles.len() != to.muscles.len() {
        return Err(StudyError::run(format!(
            "a solution for {} muscles cannot start a model of {}",
            from.muscles.len(),
            to.muscles.len()
        )));
    }
    let names = t.variable_names();
    let column = |name: &str| {
        names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| StudyError::run(format!("the gait problem has no variable {name}")))
    };
    let angles: Vec<usize> = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
        .iter()
        .map(|n| column(n))
        .collect::<Result<_, _>>()?;
    let fibres: Vec<usize> =
        to.muscles.iter().map(|m| column(&format!("lce_{}", m.hill.name))).collect::<Result<_, _>>()?;
    let mut trajectory = t.unpack(y);
    for row in &mut trajectory.values {
        let phi: Vec<f64> = angles.iter().map(|&i| row[i]).collect();
        for ((m_to, m_from), &i) in to.muscles.iter().zip(&from.muscles).zip(&fibres) {
            row[i] = m_to.hill.fibre_length_for_same_tendon_strain(
                m_to.length(&phi),
                &m_from.hill,
                m_from.length(&phi),
                row[i],
            );
        }
    }
    let mut moved = t.pack(&trajectory.values);
    // the duration (after the node variables) as it was: `pack` puts it at its initial value
    let nodes_end = t.nodes() * names.len();
    moved[nodes_end..].copy_from_slice(&y[nodes_end..]);
    Ok(moved)
}

/// How a start from the subject's own solution at another speed is labelled.
pub(super) const OWN_SOLUTION: &str = "of this subject";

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
        run_simulation(&capped_for_reference(cfg), subject, condition, Start::Reference(r), true, progress)?.record;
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

/// `cfg` with the iteration limit of a start from the reference's solution.
pub(super) fn capped_for_reference(cfg: &CorrelationConfig) -> CorrelationConfig {
    let mut capped = cfg.clone();
    if cfg.reference_start_max_iter > 0 {
        capped.problem.max_iter_per_stage = cfg.reference_start_max_iter.min(cfg.problem.max_iter_per_stage);
    }
    capped
}
