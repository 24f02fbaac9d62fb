//! One record per simulation (and per subject's group of conditions) on disk.

use super::data::{Condition, GaitKind};
use crate::gait_problem::{Plausibility, StageOutcome};
use serde::{Deserialize, Serialize};
use solvers::SqpStatus;
use std::collections::BTreeMap;

/// The record of one simulation, `runs/s<NN>_<condition>.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunRecord {
    /// Subject number (1-based).
    pub subject: usize,
    /// Walking or running.
    pub gait: GaitKind,
    /// Imposed speed \[m/s\].
    pub speed_m_per_s: f64,
    /// Status of the last stage (`converged`, `acceptable`, `iteration_limit`, …).
    pub status: SqpStatus,
    /// Where the solve started: the data file, or the solution at a slower speed.
    pub initial_guess: String,
    /// Each stage.
    #[serde(deserialize_with = "crate::gait_problem::read_stages")]
    pub stages: Vec<StageOutcome>,
    /// Wall time \[s\], earlier attempts included.
    pub time_s: f64,
    /// Objective value.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub objective_value: f64,
    /// The objective's terms (tracking, effort).
    pub objective_terms: BTreeMap<String, f64>,
    /// The solved cycle duration \[s\].
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub cycle_duration_s: f64,
    /// Metabolic rate [W/kg] under each energy model.
    pub metabolic_rate_w_per_kg: BTreeMap<String, f64>,
    /// Cost of transport [J/kg/m] under each energy model.
    pub cost_of_transport_j_per_kg_m: BTreeMap<String, f64>,
    /// The plausibility check (flight allowed for running).
    pub plausibility: Plausibility,
    /// Energy models that could not be evaluated, with the reason.
    pub energy_model_errors: BTreeMap<String, String>,
    /// The full-cycle trajectory, relative to the output folder.
    pub trajectory_csv: String,
    /// The NLP solution: the reference subject's start the other subjects, a subject's
    /// start its own speeds that failed from the reference and from the data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub solution: Vec<f64>,
    /// Solves of this simulation that did not converge before the one recorded (a start
    /// from the reference's solution, then one from the data); `time_s` includes them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub earlier_attempts: Vec<Attempt>,
}

/// A solve that did not converge and was followed by another from a different start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Where it started.
    pub initial_guess: String,
    /// Its final status.
    pub status: SqpStatus,
    /// SQP iterations over its stages.
    pub iterations: usize,
    /// Its final objective value.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub objective_value: f64,
    /// Its final constraint violation.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub primal_infeasibility: f64,
    /// Its own wall time \[s\], without the attempts before it.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub time_s: f64,
}

impl Attempt {
    /// The attempt a record describes.
    pub fn of(r: &RunRecord) -> Self {
        Attempt {
            initial_guess: r.initial_guess.clone(),
            status: r.status,
            iterations: r.stages.iter().map(|s| s.solver.iterations).sum(),
            objective_value: r.objective_value,
            primal_infeasibility: r.stages.last().map_or(f64::NAN, |s| s.solver.primal_infeasibility),
            // its own time: a record's time includes its earlier attempts'
            time_s: r.time_s - r.earlier_attempts.iter().map(|a| a.time_s).sum::<f64>(),
        }
    }
}

impl RunRecord {
    /// This record as the solve that followed `first`: `first` and its own earlier
    /// attempts listed, their time added.
    pub fn after(mut self, first: &RunRecord) -> Self {
        self.time_s += first.time_s;
        let mut earlier = first.earlier_attempts.clone();
        earlier.push(Attempt::of(first));
        earlier.append(&mut self.earlier_attempts);
        self.earlier_attempts = earlier;
        self
    }

    /// Converged (to the tolerances or the acceptable level).
    pub fn converged(&self) -> bool {
        self.status.is_solved()
    }
    /// Converged and plausible: the simulations the correlation uses.
    pub fn included(&self) -> bool {
        self.converged() && self.plausibility.plausible
    }
}

pub(super) fn run_id(subject: usize, c: &Condition) -> String {
    format!("s{subject:02}_{}", c.label())
}

pub(super) fn group_id(subject: usize, gait: GaitKind) -> String {
    format!("s{subject:02}_{}", gait.as_str())
}

/// The record of one batch job: one subject's conditions of one gait kind, solved in
/// order of speed (`runs/s<NN>_<gait>.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GroupRecord {
    /// Subject number.
    pub subject: usize,
    /// Walking or running.
    pub gait: GaitKind,
    /// One record per speed, slowest first.
    pub runs: Vec<RunRecord>,
}
