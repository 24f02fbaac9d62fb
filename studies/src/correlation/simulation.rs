//! One simulation of one subject at one condition, from its starting trajectory, with its give-up checkpoints.

use super::config::{CorrelationConfig, GiveUp};
use super::data::{guess_data, Condition};
use super::records::{run_id, GroupRecord, RunRecord};
use super::start::{nearest_solution, reference_subject, Solved, Start};
use super::tracking::build_tracking;
use crate::batch::{read_record, JobProgress};
use crate::error::StudyError;
use crate::gait_problem::{data_guess, evaluate, solve_stages};
use crate::subjects::Subject;
use models::gait2d::{Gait2d, Gait2dParams};
use solvers::Observer;

/// Shows which speed of a job is being solved, and gives the solve up at a
/// [`GiveUp`] checkpoint it misses (the reason goes to `gave_up`).
pub(super) struct RunProgress<'a> {
    pub(super) progress: &'a JobProgress,
    pub(super) label: String,
    pub(super) give_up: &'a [GiveUp],
    /// (iteration, violation) of this stage's last [`GIVE_UP_WINDOW`] iterations.
    pub(super) recent: Vec<(usize, f64)>,
    pub(super) gave_up: &'a std::cell::RefCell<Option<String>>,
}

impl Observer for RunProgress<'_> {
    fn on_iter(&mut self, i: &solvers::IterInfo) -> std::ops::ControlFlow<()> {
        // taken over by another worker: this result would not be written
        if self.progress.claim_lost() {
            return std::ops::ControlFlow::Break(());
        }
        self.progress.set(&format!(
            "{}, iteration {}, objective {:.4e}, infeasibility {:.1e}, {:.0} s",
            self.label, i.iter, i.objective, i.primal_inf, i.time
        ));
        self.recent.retain(|(k, _)| k + GIVE_UP_WINDOW > i.iter);
        self.recent.push((i.iter, i.primal_inf));
        let recent = self.recent.iter().fold(f64::INFINITY, |m, &(_, v)| m.min(v));
        match missed_checkpoint(self.give_up, i.iter, recent) {
            Some(reason) => {
                *self.gave_up.borrow_mut() = Some(reason);
                std::ops::ControlFlow::Break(())
            }
            None => std::ops::ControlFlow::Continue(()),
        }
    }
}

/// A [`GiveUp`] checkpoint compares the smallest violation of the last this many
/// iterations: near convergence the violation can jump for a few iterations (measured:
/// 1.3e-5 at iteration 150, 0.33 at 170, converged at 181), and a solve that was nearly
/// feasible once and has diverged since must not pass on that (measured: 0.075 at
/// iteration 62, 21 from iteration 95 on).
const GIVE_UP_WINDOW: usize = 50;

/// Why a solve at `iter` whose smallest violation over the last [`GIVE_UP_WINDOW`]
/// iterations is `recent` misses a checkpoint (`None`: it goes on).
pub(super) fn missed_checkpoint(give_up: &[GiveUp], iter: usize, recent: f64) -> Option<String> {
    give_up.iter().find(|g| iter == g.iteration && (recent > g.violation || recent.is_nan())).map(|g| {
        format!(
            "given up at iteration {iter}: smallest constraint violation of the last {GIVE_UP_WINDOW} iterations {recent:.2e} > {:e} (give_up)",
            g.violation
        )
    })
}

/// One simulation of `cfg`'s study, for looking into it outside a run (the examples):
/// subject `number` (1-based) of `cfg`'s draw, condition `index` of `cfg`'s conditions, and
/// the reference's converged solution of that gait nearest in speed among the records in
/// `folder` (a study's output folder).
///
/// # Errors
/// A subject or condition that `cfg` does not have, or no reference solution on disk.
pub fn simulation_on_disk(
    cfg: &CorrelationConfig,
    number: usize,
    index: usize,
    folder: &std::path::Path,
) -> Result<(Subject, Condition, RunRecord), StudyError> {
    let c = cfg.conditions.get(index).ok_or_else(|| {
        StudyError::setting("condition", format!("{index} is not one of the configuration's {}", cfg.conditions.len()))
    })?;
    let subjects = cfg.subjects.draw(&Gait2dParams::recommended())?;
    let s = subjects.get(number.wrapping_sub(1)).ok_or_else(|| {
        StudyError::setting("subject", format!("{number}: numbered from 1, the configuration draws {}", subjects.len()))
    })?;
    let runs = folder.join("runs");
    let id = format!("reference_{}", c.gait.as_str());
    let group: GroupRecord = read_record(&runs, &id).ok_or_else(|| StudyError::OutputFolder {
        dir: runs.clone(),
        reason: format!("has no readable {id}.json (run the study first)"),
    })?;
    let r = nearest_solution(group.runs, c.speed_m_per_s).ok_or_else(|| StudyError::OutputFolder {
        dir: runs.clone(),
        reason: format!("{id}: no converged solution with its point stored"),
    })?;
    Ok((s.clone(), c.clone(), r))
}

/// Solve one subject at one condition from `start` (from the data when that start did
/// not converge or does not fit) and write its trajectory. `keep_solution` stores the
/// NLP solution in the record (for the reference subject).
///
/// # Errors
/// A problem that cannot be built or a file that cannot be written.
pub fn run_simulation(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    start: Start<'_>,
    keep_solution: bool,
    progress: &JobProgress,
) -> Result<Solved, StudyError> {
    // a start whose solution did not converge starts from the data
    let from_data = start.needs_data();
    let problem = if from_data { cfg.problem_from_data(condition) } else { cfg.problem_for(condition) };
    let data = guess_data(condition.gait)?;
    let reference = reference_subject(cfg)?;
    let label = format!("{:.2} m/s", condition.speed_m_per_s);
    let gave_up = std::cell::RefCell::new(None);
    let mut observer = |_stage: usize| -> Box<dyn Observer + '_> {
        Box::new(RunProgress {
            progress,
            label: label.clone(),
            give_up: &cfg.give_up,
            recent: Vec::new(),
            gave_up: &gave_up,
        })
    };
    let used = std::cell::RefCell::new(condition.gait.data().0.to_string());
    let guess = |t: &transcription::Transcription<Gait2d>| match start.guess(t, subject, condition, &reference) {
        Some((y, what)) => {
            *used.borrow_mut() = what;
            y
        }
        None => data_guess(t, &problem, &data),
    };
    let mut sol =
        solve_stages(&problem, &mut |stage| build_tracking(cfg, subject, condition, stage), &guess, &mut observer)?;
    if let (Some(reason), Some(stage)) = (gave_up.into_inner(), sol.stages.last_mut()) {
        stage.message = Some(reason);
    }
    let eps = sol.stages.last().map_or(1e-3, |s| s.epsilon);
    let m = evaluate(&sol.transcription, &sol.y, &problem, eps, &cfg.limits_for(condition))?;
    let id = run_id(subject.id, condition);
    let csv = format!("{id}.csv");
    let runs = cfg.output.join("runs");
    crate::batch::write_trajectory_atomic(&runs, &csv, &m.trajectory)?;
    progress.attach(&runs.join(&csv));
    let record = RunRecord {
        subject: subject.id,
        gait: condition.gait,
        speed_m_per_s: condition.speed_m_per_s,
        status: sol.status,
        initial_guess: used.into_inner(),
        objective_value: sol.stages.last().map_or(f64::NAN, |s| s.objective_value),
        objective_terms: sol.transcription.goal_values(&sol.y).into_iter().collect(),
        cycle_duration_s: 2.0 * sol.transcription.duration(&sol.y),
        stages: sol.stages,
        time_s: sol.time_s,
        metabolic_rate_w_per_kg: m.metabolic_rate.into_iter().collect(),
        cost_of_transport_j_per_kg_m: m.cost_of_transport.into_iter().collect(),
        plausibility: m.plausibility,
        energy_model_errors: m.energy_errors.into_iter().collect(),
        trajectory_csv: format!("runs/{csv}"),
        solution: if keep_solution { sol.y.clone() } else { Vec::new() },
        earlier_attempts: Vec::new(),
    };
    Ok(Solved { record, transcription: sol.transcription, y: sol.y })
}
