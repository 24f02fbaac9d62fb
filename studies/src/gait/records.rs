//! One record per start on disk: what was solved, how, and what it measured.

use crate::gait_problem::GaitObjective;
use crate::gait_problem::Plausibility;
use crate::gait_problem::StageOutcome;
use serde::{Deserialize, Serialize};
use solvers::SqpStatus;
use std::collections::BTreeMap;

/// The record of one start, written as `starts/<objective>_seed<NNN>.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StartRecord {
    /// Objective.
    pub objective: GaitObjective,
    /// Seed of the random initial guess (0: the Winter-data guess).
    pub seed: u64,
    /// Status of the last stage run: `converged` (or `acceptable`, converged to the
    /// solver's acceptable level) only if the final stage ran and converged (earlier
    /// stages only supply its guess and may stop at their iteration limit).
    pub status: SqpStatus,
    /// Each stage.
    #[serde(deserialize_with = "crate::gait_problem::read_stages")]
    pub stages: Vec<StageOutcome>,
    /// Wall time of all stages \[s\].
    pub time_s: f64,
    /// Objective value of the last stage.
    pub objective_value: f64,
    /// Metabolic rate [W/kg] under each reported energy model.
    pub metabolic_rate_w_per_kg: BTreeMap<String, f64>,
    /// Cost of transport [J/kg/m] under each reported energy model.
    pub cost_of_transport_j_per_kg_m: BTreeMap<String, f64>,
    /// The plausibility check.
    pub plausibility: Plausibility,
    /// Energy models that could not be evaluated on this solution, with the reason.
    #[serde(default)]
    pub energy_model_errors: BTreeMap<String, String>,
    /// The trajectory file (full cycle), relative to the output folder.
    pub trajectory_csv: String,
}

impl StartRecord {
    /// Converged through every stage, the last one to the tolerances or to the
    /// acceptable level (`Acceptable`, IPOPT's "solved to acceptable level").
    pub fn converged(&self) -> bool {
        self.status.is_solved()
    }
}

pub(super) fn job_id(objective: GaitObjective, seed: u64) -> String {
    if seed == WINTER_SEED {
        format!("{}_winter", objective.as_str())
    } else {
        format!("{}_seed{seed:03}", objective.as_str())
    }
}

/// The seed recorded for a start from the Winter-data guess.
pub const WINTER_SEED: u64 = 0;

/// How the table and the figures name a start: `seed 7` or `winter`.
pub(super) fn start_label(seed: u64) -> String {
    if seed == WINTER_SEED {
        "winter".to_string()
    } else {
        format!("seed {seed}")
    }
}
