//! What is measured on a solution: the full cycle, energy rates under every reported model.

use super::full_cycle::full_cycle;
use super::plausibility::{check_plausibility, Plausibility, PlausibilityLimits};
use super::problem_config::GaitProblemConfig;
use crate::error::StudyError;
use models::gait2d::Gait2d;
use models::metabolics::AnyEnergyModel;
use models::Model;
use transcription::Transcription;

/// How far outside [0, 1] an activation may lie and still count as round-off of the
/// solver's feasibility tolerance when the energy models are evaluated on a solution.
const ACTIVATION_ROUNDOFF: f64 = 1e-3;

/// Energy models evaluated on every solution (the optimised one first).
pub const REPORTED_MODELS: [&str; 8] = ["CONT18", "UMB10", "UMB03", "KDB18", "CONT18TR", "CONT18TRC", "BHA04", "MIN97"];

/// Everything derived from a solution over the full cycle: a trajectory table (states,
/// controls, joint moments, ground reaction forces, muscle forces) and the metabolic rate
/// and cost of transport under each reported energy model.
pub struct GaitMetrics {
    /// Time and named columns over the full cycle.
    pub trajectory: transcription::Trajectory,
    /// (model, W/kg) for each of [`REPORTED_MODELS`] that evaluated.
    pub metabolic_rate: Vec<(String, f64)>,
    /// (model, J/kg/m).
    pub cost_of_transport: Vec<(String, f64)>,
    /// Energy models that could not be evaluated, with the reason.
    pub energy_errors: Vec<(String, String)>,
    /// The plausibility check.
    pub plausibility: Plausibility,
}

/// Evaluate a solution: see [`GaitMetrics`]. `epsilon` is the CONT18 smoothing reported.
///
/// # Errors
/// A message if the cycle contains a non-finite value.
pub fn evaluate(
    t: &Transcription<Gait2d>,
    y: &[f64],
    cfg: &GaitProblemConfig,
    epsilon: f64,
    limits: &PlausibilityLimits,
) -> Result<GaitMetrics, StudyError> {
    if let Some(j) = y.iter().position(|v| !v.is_finite()) {
        return Err(StudyError::run(format!("the solution has a non-finite value at NLP variable {j}")));
    }
    let model = t.problem().model();
    let cycle = full_cycle(t, y, cfg);
    let layout = model.layout();
    let mut names: Vec<String> = layout.states.iter().chain(&layout.controls).map(|v| v.name.clone()).collect();
    let mut values: Vec<Vec<f64>> = Vec::new();
    let mut states = Vec::new();
    let joints = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"];
    for (x, xd, u) in &cycle.points {
        let mut f = vec![0.0; layout.residuals.len()];
        let o = model.evaluate(x, xd, u, &mut f);
        let mut row: Vec<f64> = x.iter().chain(u).copied().collect();
        row.extend(o.joint_moments);
        row.extend(o.grf);
        row.extend(&o.muscle_forces);
        values.push(row);
        let mut ms = model.muscle_states(x, xd, u);
        for m in &mut ms {
            // The NLP bounds activations below 0 (`GaitBounds::activation`); at a
            // solution they lie in [0, 1] up to the solver's tolerance (measured: −5e-8).
            // The energy models take [0, 1] only, so such round-off is clamped; anything
            // farther out is left for them to report.
            if (-ACTIVATION_ROUNDOFF..0.0).contains(&m.activation) {
                m.activation = 0.0;
            } else if m.activation > 1.0 && m.activation <= 1.0 + ACTIVATION_ROUNDOFF {
                m.activation = 1.0;
            }
        }
        states.push(ms);
    }
    names.extend(joints.iter().map(|j| format!("moment_{j}_Nm")));
    names.extend(["grf_x_r_N", "grf_y_r_N", "grf_x_l_N", "grf_y_l_N"].map(String::from));
    names.extend(model.params.muscles.iter().map(|m| format!("force_{}_N", m.hill.name)));
    let params: Vec<models::metabolics::MuscleEnergyParams> =
        model.params.muscles.iter().map(|m| (&m.hill).into()).collect();
    let q = models::metabolics::Quadrature::uniform_periodic(cycle.points.len(), 2.0 * t.duration(y));
    let (mut rates, mut cots, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    let body_mass = model.params.body.1;
    for name in REPORTED_MODELS {
        let r = AnyEnergyModel::from_name(name, epsilon)
            .and_then(|m| models::metabolics::whole_body_rate(&m, &params, &states, &q, body_mass));
        match r {
            Ok(r) => {
                if name == "CONT18" {
                    names.push("Edot_total_CONT18_W_per_kg".into());
                    for (row, w) in values.iter_mut().zip(&r.per_node_w) {
                        row.push(w / body_mass);
                    }
                }
                rates.push((name.to_string(), r.rate_w_per_kg));
                if let Ok(c) = models::metabolics::cost_of_transport(r.rate_w_per_kg, cfg.speed_m_per_s) {
                    cots.push((name.to_string(), c));
                }
            }
            Err(e) => errors.push((name.to_string(), e.to_string())),
        }
    }
    let plausibility = check_plausibility(model, &cycle, limits);
    let trajectory = transcription::Trajectory { time: cycle.time, names, values };
    Ok(GaitMetrics { trajectory, metabolic_rate: rates, cost_of_transport: cots, energy_errors: errors, plausibility })
}
