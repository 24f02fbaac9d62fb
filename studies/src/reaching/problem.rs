//! The reaching NLP, its specified initial guess, and what is evaluated on a solution.

use crate::error::StudyError;
use models::arm::TwoMuscleArm;
use models::metabolics::{whole_body_rate, AnyEnergyModel, EnergyModel, MuscleState, Quadrature};
use transcription::{Boundary, Goal, OcpProblem, StateMap, Trajectory, Transcription};

/// The transcribed reaching problem with a goal.
pub fn build<G: Goal<TwoMuscleArm>>(
    nodes: usize,
    duration: f64,
    goal: G,
    weight: f64,
) -> Result<Transcription<TwoMuscleArm>, StudyError> {
    if nodes < 4 || !nodes.is_multiple_of(2) {
        return Err(StudyError::setting(
            "nodes",
            format!("must be an even number ≥ 4 (the target falls on node N/2), got {nodes}"),
        ));
    }
    let arm = TwoMuscleArm::paper();
    let mut p = OcpProblem::new(arm, nodes, duration);
    p.boundary(Boundary::Periodic(StateMap::identity(6, 2))).add_goal(goal, weight);
    let half = nodes / 2;
    let e = |e| StudyError::problem("the reaching problem's bounds", e);
    p.set_node_bounds(0, "theta", 0.0, 0.0).map_err(e)?;
    p.set_node_bounds(0, "omega", 0.0, 0.0).map_err(e)?;
    p.set_node_bounds(half, "theta", std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2).map_err(e)?;
    p.set_node_bounds(half, "omega", 0.0, 0.0).map_err(e)?;
    p.transcribe().map_err(|e| StudyError::problem("the reaching problem", e))
}

/// The specified initial guess: bound midpoints for the states (with the task values at
/// the constrained nodes, which the bounds force anyway), 10⁻⁴ for the controls.
pub fn initial_guess(t: &Transcription<TwoMuscleArm>) -> Vec<f64> {
    let mut y = t.midpoint_guess();
    let nv = 8;
    for k in 0..t.nodes() {
        y[k * nv + 6] = 1e-4;
        y[k * nv + 7] = 1e-4;
    }
    y
}

/// What [`evaluate`] reports: the trajectory with derived columns, the metabolic rate per
/// model [W/kg arm], peak activations and peak |ω̇| [rad/s²].
pub type Evaluation = (Trajectory, Vec<(String, f64)>, [f64; 2], f64);

/// Metrics of a solution: trajectory with muscle forces and energy rates, rates per model.
pub fn evaluate(t: &Transcription<TwoMuscleArm>, y: &[f64], eps: f64) -> Result<Evaluation, StudyError> {
    let arm = t.problem().model();
    let n = t.nodes();
    let points = t.collocation_points(y);
    let mut traj = t.unpack(y);
    // node k is the collocation point of the interval ending at it (backward Euler)
    let at_node: Vec<&(Vec<f64>, Vec<f64>, Vec<f64>)> = (0..n).map(|k| &points[(k + n - 1) % n]).collect();
    let states: Vec<Vec<MuscleState<f64>>> =
        at_node.iter().map(|(x, xd, u)| arm.muscle_states(x, xd, u).to_vec()).collect();
    let outs: Vec<_> = at_node.iter().map(|(x, xd, _)| arm.muscle_outputs(x, xd)).collect();
    traj.push_column("F_flexor_N", &outs.iter().map(|o| o[0].force_n).collect::<Vec<_>>());
    traj.push_column("F_extensor_N", &outs.iter().map(|o| o[1].force_n).collect::<Vec<_>>());
    traj.push_column("omega_dot_rad_per_s2", &at_node.iter().map(|(_, xd, _)| xd[1]).collect::<Vec<_>>());
    let params = arm.energy_params().to_vec();
    let q = Quadrature::uniform_periodic(n, t.step() * n as f64);
    let mut rates = Vec::new();
    // every preset (the table shows the paper's and the recruitment variants)
    for name in models::metabolics::PRESET_NAMES.iter().copied().chain(["MIN97"]) {
        let m = AnyEnergyModel::from_name(name, eps).map_err(|e| StudyError::model(name, e))?;
        let r = whole_body_rate(&m, &params, &states, &q, arm.mass).map_err(|e| StudyError::model(name, e))?;
        if name == "CONT18" {
            for (j, muscle) in ["flexor", "extensor"].iter().enumerate() {
                let w: Vec<f64> = states.iter().map(|s| m.rate(&params[j], &s[j]).total * params[j].mass).collect();
                traj.push_column(format!("Edot_{muscle}_CONT18_W"), &w);
            }
            traj.push_column(
                "Edot_total_CONT18_W_per_kg",
                &r.per_node_w.iter().map(|w| w / arm.mass).collect::<Vec<_>>(),
            );
        }
        rates.push((name.to_string(), r.rate_w_per_kg));
    }
    let col = |name: &str| traj.column_values(traj.column(name).expect("column"));
    let peak = |v: Vec<f64>| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let peak_a = [peak(col("a_flexor")), peak(col("a_extensor"))];
    let peak_acc = peak(col("omega_dot_rad_per_s2"));
    Ok((traj, rates, peak_a, peak_acc))
}
