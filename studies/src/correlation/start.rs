//! Where a simulation starts: the data, a solution at another speed, the reference
//! subject's solution, or the step before in a subject continuation; and the guess each
//! start gives on a subject's problem. The one place that knows how a start becomes a guess.

use super::config::CorrelationConfig;
use super::data::Condition;
use super::records::RunRecord;
use crate::error::StudyError;
use crate::subjects::Subject;
use models::gait2d::{Gait2d, Gait2dParams};

/// A solved simulation: its record and the point, to continue from at the next speed.
pub struct Solved {
    /// The record.
    pub record: RunRecord,
    pub(super) transcription: transcription::Transcription<Gait2d>,
    pub(super) y: Vec<f64>,
}

/// The guess at a new speed from a solution at another: the same nodes and duration, the
/// hip's forward position and velocity scaled by the ratio of the speeds (every other
/// variable kept), clamped into the new bounds.
///
/// # Errors
/// Problems with different variables (from `Transcription::refine_from`).
pub fn speed_continuation_guess(
    t: &transcription::Transcription<Gait2d>,
    from: &transcription::Transcription<Gait2d>,
    y_from: &[f64],
    speed_ratio: f64,
) -> Result<Vec<f64>, StudyError> {
    let y = t.refine_from(from, y_from).map_err(|e| StudyError::problem("the other speed's solution", e))?;
    Ok(scaled_hip_motion(t, y, speed_ratio, 1.0))
}

/// `y` with the hip's forward position and velocity × `speed_ratio`, then moved onto a
/// body `height_ratio` times as tall, clamped into `t`'s bounds. For another height the
/// motion is scaled geometrically when the duration is free: the hip's position and the
/// duration × `height_ratio`, the joint angles and the hip's linear velocities kept, the
/// angular velocities ÷ `height_ratio`, so the feet of the longer legs do not slide during
/// stance. With a fixed duration only the hip height is scaled.
pub(super) fn scaled_hip_motion(
    t: &transcription::Transcription<Gait2d>,
    mut y: Vec<f64>,
    speed_ratio: f64,
    height_ratio: f64,
) -> Vec<f64> {
    let nv = t.variable_names().len();
    let nodes_end = t.nodes() * nv;
    let free_duration = y.len() > nodes_end;
    let (position, angular_velocity) = if free_duration { (height_ratio, 1.0 / height_ratio) } else { (1.0, 1.0) };
    for k in 0..t.nodes() {
        y[k * nv] *= speed_ratio * position; // trunk_x
        y[k * nv + 1] *= height_ratio; // trunk_y
        y[k * nv + 9] *= speed_ratio; // trunk_x velocity
        for v in &mut y[k * nv + 11..k * nv + 18] {
            *v *= angular_velocity; // trunk angle and the six joints
        }
    }
    if free_duration {
        for d in &mut y[nodes_end..] {
            *d *= height_ratio;
        }
    }
    let b = solvers::Nlp::bounds(t);
    for (j, v) in y.iter_mut().enumerate() {
        *v = v.clamp(b.x_lower[j], b.x_upper[j]);
    }
    y
}

/// Where a simulation starts.
#[derive(Clone, Copy)]
pub enum Start<'a> {
    /// From the tracked data ([`data_guess`](crate::gait_problem::data_guess)).
    Data,
    /// From the same subject's solution at another speed of the same gait
    /// ([`speed_continuation_guess`]).
    OtherSpeed(&'a Solved),
    /// From the reference subject's solution of the same gait, at this or another speed
    /// ([`reference_guess`]).
    Reference(&'a RunRecord),
    /// From the same subject's stored solution at another speed of the same gait.
    OwnSpeed(&'a RunRecord),
    /// From the previous step of a subject continuation: the same condition solved for a
    /// subject nearby, the hip height scaled by the ratio of the heights.
    Continued(&'a Solved, f64),
}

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

/// How the steps of a subject continuation are labelled.
pub(super) const SUBJECT_CONTINUATION: &str = "subject continuation";

/// The start of a subject continuation's step after the first.
pub(super) const CONTINUED: &str = "the solution of the subject continuation's step before";

/// Among `runs`, the converged one with its solution stored (what another simulation can
/// start from) whose speed is nearest `speed_m_per_s` ([`nearest_in_speed`]).
pub(super) fn nearest_solution<T: std::borrow::Borrow<RunRecord>>(
    runs: impl IntoIterator<Item = T>,
    speed_m_per_s: f64,
) -> Option<T> {
    let usable = runs.into_iter().filter(|r| r.borrow().converged() && !r.borrow().solution.is_empty());
    nearest_in_speed(usable, speed_m_per_s, |r| r.borrow().speed_m_per_s)
}

/// The candidate whose speed is nearest `speed_m_per_s` (the first of equally near ones), or
/// `None` when there is none. Every "start from the nearest solved speed" choice of the study
/// goes through here, so they all break ties the same way.
pub fn nearest_in_speed<T>(
    candidates: impl IntoIterator<Item = T>,
    speed_m_per_s: f64,
    speed_of: impl Fn(&T) -> f64,
) -> Option<T> {
    candidates
        .into_iter()
        .min_by(|a, b| (speed_of(a) - speed_m_per_s).abs().total_cmp(&(speed_of(b) - speed_m_per_s).abs()))
}

impl Start<'_> {
    /// Whether the simulation starts from the data: asked for, or the start's solution did
    /// not converge.
    pub(super) fn needs_data(&self) -> bool {
        match self {
            Start::Data => true,
            Start::OtherSpeed(p) | Start::Continued(p, _) => !p.record.converged(),
            Start::Reference(r) | Start::OwnSpeed(r) => !r.converged(),
        }
    }

    /// The guess this start gives on `t`, the problem of `subject` at `condition`
    /// (`reference`: the reference subject), and how the record names it; `None` for the
    /// data, or when the start does not fit the problem.
    pub(super) fn guess(
        &self,
        t: &transcription::Transcription<Gait2d>,
        subject: &Subject,
        condition: &Condition,
        reference: &Subject,
    ) -> Option<(Vec<f64>, String)> {
        match *self {
            _ if self.needs_data() => None,
            Start::Data => None,
            Start::OtherSpeed(p) => {
                let ratio = condition.speed_m_per_s / p.record.speed_m_per_s;
                speed_continuation_guess(t, &p.transcription, &p.y, ratio)
                    .ok()
                    .map(|y| (y, format!("{:.2} m/s solution", p.record.speed_m_per_s)))
            }
            Start::Reference(r) => {
                let (height_ratio, speed_ratio) =
                    (subject.height_m / reference.height_m, condition.speed_m_per_s / r.speed_m_per_s);
                reference_guess(t, &r.solution, &reference.params, height_ratio, speed_ratio)
                    .ok()
                    .map(|y| (y, format!("reference subject's {:.2} m/s solution", r.speed_m_per_s)))
            }
            Start::OwnSpeed(r) => {
                reference_guess(t, &r.solution, &subject.params, 1.0, condition.speed_m_per_s / r.speed_m_per_s)
                    .ok()
                    .map(|y| (y, format!("{:.2} m/s solution {OWN_SOLUTION}", r.speed_m_per_s)))
            }
            Start::Continued(p, height_ratio) => {
                reference_guess(t, &p.y, &p.transcription.problem().model().params, height_ratio, 1.0)
                    .ok()
                    .map(|y| (y, CONTINUED.to_string()))
            }
        }
    }
}
