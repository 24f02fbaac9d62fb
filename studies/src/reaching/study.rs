//! The reaching study: every solve, its summary and the dynamics check.

use super::config::ReachingConfig;
use super::solution::ReachingSolution;
use super::solve::{solve_reusing, CoarseStages};
use crate::error::StudyError;
use crate::output::{ensure_dir, write_json, VERSION};
use models::arm::TwoMuscleArm;
use models::Model;
use std::collections::BTreeMap;
use transcription::Trajectory;

/// Summary JSON of all solutions (`studies.md` §6).
pub fn summary_json(cfg: &ReachingConfig, sols: &[ReachingSolution]) -> serde_json::Value {
    serde_json::json!({
        "study": "reaching",
        "version": VERSION,
        "settings": {
            "nodes": cfg.nodes, "duration_s": cfg.duration, "eps_schedule": cfg.eps_schedule,
            "objective_model": cfg.preset, "scheme": "backward_euler", "extra_nodes": cfg.extra_nodes,
            "max_iter_per_stage": cfg.max_iter, "random_seed": null,
            "energy_model": "CONT18: threshold recruitment off, ShorteningVelocity work term",
            "tolerances": { "primal": 1e-6, "dual": 1e-6 },
        },
        "solutions": sols.iter().map(|s| serde_json::json!({
            "name": s.name, "objective": s.objective, "nodes": s.nodes, "epsilon": s.epsilon,
            "status": s.status.as_str(), "iterations": s.iterations, "qp_solves": s.qp_solves,
            "solve_time_s": s.solve_time_s, "objective_value": s.objective_value,
            "metabolic_rate_W_per_kg": s.metabolic_rate.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            // the same rates per 1 kg, i.e. the two muscles' power in W
            "metabolic_rate_W": s.metabolic_rate.iter().map(|(k, v)| (k.clone(), serde_json::json!(v * models::arm::TwoMuscleArm::paper().mass))).collect::<serde_json::Map<_, _>>(),
            "peak_activation": s.peak_activation,
            "peak_angular_acceleration_rad_per_s2": s.peak_angular_acceleration,
            "final_infeasibility": { "primal": s.infeasibility.0, "dual": s.infeasibility.1 },
            "stages": s.stages.iter().map(|st| serde_json::json!({
                "nodes": st.nodes, "epsilon": st.epsilon, "status": st.status.as_str(), "iterations": st.iterations,
                "objective_value": st.objective_value, "solve_time_s": st.solve_time_s,
                "median_iteration_s": st.median_iteration_s, "reused": st.reused,
            })).collect::<Vec<_>>(),
            "scheme": "backward_euler", "model_preset": if s.objective == "metabolic" { cfg.preset.as_str() } else { "none" },
        })).collect::<Vec<_>>(),
    })
}

/// Run the whole study: effort and metabolic solutions, the extra node counts, files.
pub fn run(cfg: &ReachingConfig) -> Result<Vec<ReachingSolution>, StudyError> {
    cfg.validate()?;
    let dir = ensure_dir(&cfg.output)?;
    let mut jobs: Vec<(String, &str, usize)> =
        vec![("effort".into(), "effort", cfg.nodes), ("metabolic".into(), "metabolic", cfg.nodes)];
    for &n in &cfg.extra_nodes {
        jobs.push((format!("metabolic_{n}_nodes"), "metabolic", n));
    }
    let mut sols = Vec::new();
    // the metabolic solves share their coarse stages
    let mut coarse: BTreeMap<&str, Option<CoarseStages>> = BTreeMap::new();
    for (k, (name, obj, n)) in jobs.iter().enumerate() {
        eprintln!("reaching [{}/{}] {name} ({n} nodes)", k + 1, jobs.len());
        let s = solve_reusing(cfg, obj, *n, name, coarse.entry(obj).or_default())?;
        s.trajectory.write_csv(&dir.join(format!("{name}.csv")))?;
        sols.push(s);
    }
    write_json(&dir.join("summary.json"), &summary_json(cfg, &sols))?;
    Ok(sols)
}

/// The residual of the arm dynamics at every node of a written CSV (backward Euler with
/// periodic wrap), max norm per row scaled as in the NLP — for checking a solution file.
pub fn dynamics_residual_of(traj: &Trajectory, duration: f64) -> Result<f64, StudyError> {
    let arm = TwoMuscleArm::paper();
    let names: Vec<String> = arm.layout().states.iter().chain(&arm.layout().controls).map(|v| v.name.clone()).collect();
    let cols: Vec<usize> = names
        .iter()
        .map(|n| traj.column(n).ok_or_else(|| StudyError::data("the trajectory", None, Some(n), "missing column")))
        .collect::<Result<_, _>>()?;
    let n = traj.time.len();
    let h = duration / n as f64;
    let scales: Vec<f64> = arm.layout().residuals.iter().map(|v| v.scale).collect();
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let prev = (k + n - 1) % n;
        let x: Vec<f64> = (0..6).map(|i| traj.values[k][cols[i]]).collect();
        let xp: Vec<f64> = (0..6).map(|i| traj.values[prev][cols[i]]).collect();
        let u: Vec<f64> = (6..8).map(|i| traj.values[k][cols[i]]).collect();
        let xd: Vec<f64> = (0..6).map(|i| (x[i] - xp[i]) / h).collect();
        let mut f = [0.0; 6];
        arm.residual(&x, &xd, &u, &mut f);
        for i in 0..6 {
            worst = worst.max((f[i] / scales[i]).abs());
        }
    }
    Ok(worst)
}
