//! What one reaching solve returns and records.

use solvers::SqpStatus;
use transcription::Trajectory;

/// One solution and everything reported about it.
#[derive(Clone, Debug)]
pub struct ReachingSolution {
    /// Name (`effort`, `metabolic`, `metabolic_50_nodes`, …).
    pub name: String,
    /// `effort` or `metabolic`.
    pub objective: String,
    /// Nodes.
    pub nodes: usize,
    /// Final ε (metabolic) or none.
    pub epsilon: Option<f64>,
    /// Status of the last stage.
    pub status: SqpStatus,
    /// SQP iterations over the stages this solve ran (not those reused, see [`StageRecord::reused`]).
    pub iterations: usize,
    /// QP subproblems over the stages this solve ran.
    pub qp_solves: usize,
    /// The solver's counters and per-phase timings summed over the stages this solve ran.
    pub solver_stats: solvers::SqpStats,
    /// Wall time of the solve \[s\].
    pub solve_time_s: f64,
    /// Objective value of the last stage.
    pub objective_value: f64,
    /// Metabolic rate [W/kg arm] under each evaluated model.
    pub metabolic_rate: Vec<(String, f64)>,
    /// Peak activation of each muscle.
    pub peak_activation: [f64; 2],
    /// Peak |ω̇| [rad/s²].
    pub peak_angular_acceleration: f64,
    /// Final scaled primal and dual infeasibility.
    pub infeasibility: (f64, f64),
    /// Nodes, states, controls and derived columns.
    pub trajectory: Trajectory,
    /// Each stage of the ε continuation (one for effort).
    pub stages: Vec<StageRecord>,
}

/// How one stage of a solve ended.
#[derive(Clone, Debug)]
pub struct StageRecord {
    /// Nodes of the stage's mesh (smaller than the solution's on a coarse stage).
    pub nodes: usize,
    /// ε of the energy model (none for effort).
    pub epsilon: Option<f64>,
    /// Solver status.
    pub status: SqpStatus,
    /// SQP iterations.
    pub iterations: usize,
    /// Objective at the end of the stage.
    pub objective_value: f64,
    /// Wall time of the stage's solve \[s\].
    pub solve_time_s: f64,
    /// Median wall time of one SQP iteration of the stage, from one iteration's report to
    /// the next \[s\] (NaN without iterations). Unlike `solve_time_s / iterations` it leaves
    /// out the setup before the first iteration (sparsity analysis, first derivatives).
    pub median_iteration_s: f64,
    /// Taken from an earlier solve of the study with the same coarse stages instead of
    /// solved again (its time is that solve's; [`ReachingSolution::solve_time_s`] does not
    /// count it).
    pub reused: bool,
}
