//! Study A: the single-joint reaching task, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). The binary `reaching` is a thin command line over [`run`].

use crate::output::{ensure_dir, write_json, VERSION};
use ad::Scalar;
use models::arm::TwoMuscleArm;
use models::metabolics::{whole_body_rate, AnyEnergyModel, EnergyModel, MuscleState, Quadrature};
use models::Model;
use solvers::{Observer, Sqp, SqpSettings, SqpStatus};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use transcription::{Boundary, Goal, IntervalPoint, OcpProblem, StateMap, Trajectory, Transcription};

/// Minimum effort: the squared activations.
pub struct ArmEffort;

impl Goal<TwoMuscleArm> for ArmEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &TwoMuscleArm, p: &IntervalPoint<'_, D>) -> D {
        p.x[2] * p.x[2] + p.x[3] * p.x[3]
    }
}

/// Minimum metabolic rate: Σ_j m_j Ė_j / m_arm with an energy model (CONT18 in the study).
pub struct ArmMetabolic {
    /// The energy model.
    pub model: AnyEnergyModel,
}

impl Goal<TwoMuscleArm> for ArmMetabolic {
    fn name(&self) -> &str {
        "metabolic"
    }
    fn integrand<D: Scalar>(&self, arm: &TwoMuscleArm, p: &IntervalPoint<'_, D>) -> D {
        let states = arm.muscle_states(p.x, p.xdot, p.u);
        let params = arm.energy_params();
        let mut s = D::cst(0.0);
        for j in 0..2 {
            s += self.model.rate(&params[j], &states[j]).total * params[j].mass;
        }
        s / arm.mass
    }
}

/// Settings of the study (command line and TOML config; unknown keys are errors).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReachingConfig {
    /// Nodes of the main solutions.
    pub nodes: usize,
    /// Movement period T \[s\].
    #[serde(rename = "duration_s")]
    pub duration: f64,
    /// ε continuation of the metabolic problem.
    pub eps_schedule: Vec<f64>,
    /// Energy model optimised in the metabolic problem.
    pub preset: String,
    /// Node counts of the extra metabolic solutions (peak acceleration vs nodes).
    pub extra_nodes: Vec<usize>,
    /// SQP iteration limit per stage.
    pub max_iter: usize,
    /// Mesh continuation: solve every stage on this many nodes first, then only the last
    /// stage on the full mesh from the interpolated coarse solution (0: off). Solutions on
    /// this many nodes or fewer are solved directly.
    pub coarse_nodes: usize,
    /// Output folder.
    pub output: PathBuf,
    /// Print the SQP iteration table (command line only).
    #[serde(skip)]
    pub verbose: bool,
    /// Let the SQP try Newton steps (`SqpSettings::newton_steps`; off only to compare).
    pub newton_steps: bool,
}

impl Default for ReachingConfig {
    fn default() -> Self {
        Self {
            nodes: 200,
            duration: 5.0,
            eps_schedule: vec![1e-2, 1e-3],
            preset: "CONT18".into(),
            extra_nodes: vec![50, 100],
            max_iter: 3000,
            coarse_nodes: 20,
            output: PathBuf::from("results/reaching"),
            verbose: false,
            newton_steps: true,
        }
    }
}

impl ReachingConfig {
    /// Parse a TOML config (unknown keys are errors).
    ///
    /// # Errors
    /// The TOML error with the file named.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| format!("config {file}: {e}"))
    }

    /// Check the settings before any work starts.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), String> {
        for &n in std::iter::once(&self.nodes).chain(&self.extra_nodes) {
            if n < 4 || !n.is_multiple_of(2) {
                return Err(format!("node counts must be even numbers ≥ 4 (the target falls on node N/2), got {n}"));
            }
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(format!("duration must be positive, got {}", self.duration));
        }
        if self.eps_schedule.is_empty() || self.eps_schedule.iter().any(|e| !(e.is_finite() && *e > 0.0)) {
            return Err(format!("the epsilon schedule needs positive values, got {:?}", self.eps_schedule));
        }
        AnyEnergyModel::from_name(&self.preset, self.eps_schedule[0]).map_err(|e| e.to_string())?;
        if self.max_iter == 0 {
            return Err("max_iter must be at least 1".into());
        }
        if self.coarse_nodes != 0 && (self.coarse_nodes < 4 || !self.coarse_nodes.is_multiple_of(2)) {
            return Err(format!("coarse_nodes must be 0 (off) or an even number ≥ 4, got {}", self.coarse_nodes));
        }
        Ok(())
    }
}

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

/// The transcribed reaching problem with a goal.
pub fn build<G: Goal<TwoMuscleArm>>(
    nodes: usize,
    duration: f64,
    goal: G,
    weight: f64,
) -> Result<Transcription<TwoMuscleArm>, String> {
    if nodes < 4 || !nodes.is_multiple_of(2) {
        return Err(format!("nodes must be an even number ≥ 4 (the target falls on node N/2), got {nodes}"));
    }
    let arm = TwoMuscleArm::paper();
    let mut p = OcpProblem::new(arm, nodes, duration);
    p.boundary(Boundary::Periodic(StateMap::identity(6, 2))).add_goal(goal, weight);
    let half = nodes / 2;
    let e = |e: transcription::ProblemError| e.to_string();
    p.set_node_bounds(0, "theta", 0.0, 0.0).map_err(e)?;
    p.set_node_bounds(0, "omega", 0.0, 0.0).map_err(e)?;
    p.set_node_bounds(half, "theta", std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2).map_err(e)?;
    p.set_node_bounds(half, "omega", 0.0, 0.0).map_err(e)?;
    p.transcribe().map_err(|e| e.to_string())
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
pub fn evaluate(t: &Transcription<TwoMuscleArm>, y: &[f64], eps: f64) -> Result<Evaluation, String> {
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
    for name in ["CONT18", "UMB10", "KDB18", "CONT18TR"] {
        let m = AnyEnergyModel::from_name(name, eps).map_err(|e| e.to_string())?;
        let r = whole_body_rate(&m, &params, &states, &q, arm.mass).map_err(|e| format!("{name}: {e}"))?;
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

/// Observer that prints the iteration table with a prefix when verbose, else one line
/// every 100 iterations (solves take hundreds of iterations).
struct Progress {
    table: solvers::TablePrinter,
    verbose: bool,
    /// Time of each iteration's report since the solve began \[s\].
    times: Vec<f64>,
}

impl Progress {
    /// Median time from one iteration's report to the next \[s\] (NaN with none).
    fn median_iteration_s(&self) -> f64 {
        crate::gait_study::median(self.times.windows(2).map(|w| w[1] - w[0]).collect()).unwrap_or(f64::NAN)
    }
}

impl Observer for Progress {
    fn on_iter(&mut self, i: &solvers::IterInfo) -> std::ops::ControlFlow<()> {
        self.times.push(i.time);
        if self.verbose {
            return self.table.on_iter(i);
        }
        if i.iter > 0 && i.iter.is_multiple_of(100) {
            eprintln!(
                "    {}iteration {:>5}: objective {:.6e}, infeasibility {:.1e} (primal) {:.1e} (dual), {:.1} s",
                self.table.prefix, i.iter, i.objective, i.primal_inf, i.dual_inf, i.time
            );
        }
        std::ops::ControlFlow::Continue(())
    }
}

/// Solve one objective through its stages (ε schedule for the metabolic problem).
pub fn solve(cfg: &ReachingConfig, objective: &str, nodes: usize, name: &str) -> Result<ReachingSolution, String> {
    solve_reusing(cfg, objective, nodes, name, &mut None)
}

/// The coarse-mesh stages of a solve. Every solve of one objective solves the same coarse
/// stages from the same guess, so a study's later solves of that objective start from these
/// instead of solving them again (measured: 3.1 s of each metabolic solve's 3.8–6.1 s).
#[derive(Clone, Debug)]
pub struct CoarseStages {
    objective: String,
    nodes: usize,
    /// The last coarse stage's result and ε.
    last: (solvers::SqpResult, Option<f64>),
    records: Vec<StageRecord>,
}

/// [`solve`], taking the coarse stages from `coarse` when it holds this objective's (their
/// records are then marked `reused` and their time is not counted again), and keeping
/// them there otherwise.
///
/// # Errors
/// As [`solve`].
pub fn solve_reusing(
    cfg: &ReachingConfig,
    objective: &str,
    nodes: usize,
    name: &str,
    coarse: &mut Option<CoarseStages>,
) -> Result<ReachingSolution, String> {
    let settings = SqpSettings { max_iter: cfg.max_iter, newton_steps: cfg.newton_steps, ..Default::default() };
    let start = Instant::now();
    let eps_stages: Vec<Option<f64>> =
        if objective == "effort" { vec![None] } else { cfg.eps_schedule.iter().map(|&e| Some(e)).collect() };
    // every stage on the coarse mesh, then the last one on the full mesh
    let stages: Vec<(usize, Option<f64>)> = if cfg.coarse_nodes > 0 && cfg.coarse_nodes < nodes {
        let last = *eps_stages.last().expect("at least one stage");
        eps_stages.iter().map(|e| (cfg.coarse_nodes, *e)).chain([(nodes, last)]).collect()
    } else {
        eps_stages.iter().map(|e| (nodes, *e)).collect()
    };
    let build_stage = |n: usize, eps: Option<f64>| -> Result<Transcription<TwoMuscleArm>, String> {
        match eps {
            None => build(n, cfg.duration, ArmEffort, 1.0 / cfg.duration),
            Some(e) => {
                let model = AnyEnergyModel::from_name(&cfg.preset, e).map_err(|e| e.to_string())?;
                build(n, cfg.duration, ArmMetabolic { model }, 1.0 / cfg.duration)
            }
        }
    };
    // An earlier stage only provides the next stage's initial guess: a feasible end short of
    // the dual tolerance is good enough for that (the final stage decides the status). An
    // infeasible end stops the continuation.
    let usable =
        |r: &solvers::SqpResult| r.status.is_converged() || r.stats.primal_infeasibility <= settings.tol_primal;
    let mut last: Option<(Transcription<TwoMuscleArm>, solvers::SqpResult, Option<f64>)> = None;
    let (mut iterations, mut qps) = (0, 0);
    let mut solver_stats = solvers::SqpStats::default();
    let mut records = Vec::new();
    let coarse_count = stages.iter().take_while(|(n, _)| *n != nodes).count();
    let mut first = 0;
    if let Some(c) = coarse.as_ref().filter(|c| coarse_count > 0 && c.objective == objective && c.nodes == stages[0].0)
    {
        let (r, eps) = c.last.clone();
        last = Some((build_stage(c.nodes, eps)?, r, eps));
        records = c.records.iter().map(|r| StageRecord { reused: true, ..r.clone() }).collect();
        first = coarse_count;
        if !last.as_ref().is_some_and(|(_, r, _)| usable(r)) {
            first = stages.len();
        }
    }
    for (s, &(n, eps)) in stages.iter().enumerate().skip(first) {
        let t = build_stage(n, eps)?;
        // the previous stage's solution: as it is on the same mesh (with its multipliers),
        // interpolated onto this mesh otherwise
        let (y0, lambda0) = match &last {
            None => (initial_guess(&t), None),
            Some((pt, pr, _)) if pt.nodes() == n => (pr.x.clone(), Some(pr.lambda.clone())),
            Some((pt, pr, _)) => (t.refine_from(pt, &pr.x).map_err(|e| e.to_string())?, None),
        };
        let mut obs = Progress {
            table: solvers::TablePrinter::with_prefix(format!("[{name} stage {}] ", s + 1)),
            verbose: cfg.verbose,
            times: Vec::new(),
        };
        let r = Sqp::new(settings.clone()).solve_warm(&t, &y0, lambda0.as_deref(), &mut obs);
        eprintln!(
            "  {name}: stage {}/{} ({n} nodes, {}): {} after {} iterations, {} QPs, objective {:.6}, {:.2} s",
            s + 1,
            stages.len(),
            eps.map_or("effort".to_string(), |e| format!("eps = {e:e}")),
            r.status.as_str(),
            r.stats.iterations,
            r.stats.qp_solves,
            r.objective,
            r.stats.time_total
        );
        iterations += r.stats.iterations;
        qps += r.stats.qp_solves;
        solver_stats.accumulate(&r.stats);
        records.push(StageRecord {
            nodes: n,
            epsilon: eps,
            status: r.status.clone(),
            iterations: r.stats.iterations,
            objective_value: r.objective,
            solve_time_s: r.stats.time_total,
            median_iteration_s: obs.median_iteration_s(),
            reused: false,
        });
        let usable = usable(&r);
        if s + 1 == coarse_count {
            *coarse = Some(CoarseStages {
                objective: objective.into(),
                nodes: n,
                last: (r.clone(), eps),
                records: records.clone(),
            });
        }
        last = Some((t, r, eps));
        if !usable {
            break;
        }
    }
    let (t, r, eps) = last.ok_or("no stage was run")?;
    let eps_eval = eps.unwrap_or(*cfg.eps_schedule.last().unwrap_or(&1e-3));
    let (trajectory, metabolic_rate, peak_activation, peak_angular_acceleration) = evaluate(&t, &r.x, eps_eval)?;
    Ok(ReachingSolution {
        name: name.into(),
        objective: objective.into(),
        nodes,
        epsilon: eps,
        status: r.status.clone(),
        iterations,
        qp_solves: qps,
        solver_stats,
        solve_time_s: start.elapsed().as_secs_f64(),
        objective_value: r.objective,
        metabolic_rate,
        peak_activation,
        peak_angular_acceleration,
        infeasibility: (r.stats.primal_infeasibility, r.stats.dual_infeasibility),
        trajectory,
        stages: records,
    })
}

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
pub fn run(cfg: &ReachingConfig) -> Result<Vec<ReachingSolution>, String> {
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
        s.trajectory.write_csv(&dir.join(format!("{name}.csv"))).map_err(|e| e.to_string())?;
        sols.push(s);
    }
    write_json(&dir.join("summary.json"), &summary_json(cfg, &sols))?;
    Ok(sols)
}

/// The residual of the arm dynamics at every node of a written CSV (backward Euler with
/// periodic wrap), max norm per row scaled as in the NLP — for checking a solution file.
pub fn dynamics_residual_of(traj: &Trajectory, duration: f64) -> Result<f64, String> {
    let arm = TwoMuscleArm::paper();
    let names: Vec<String> = arm.layout().states.iter().chain(&arm.layout().controls).map(|v| v.name.clone()).collect();
    let cols: Vec<usize> =
        names.iter().map(|n| traj.column(n).ok_or(format!("column {n} missing"))).collect::<Result<_, _>>()?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(times: &[f64]) -> Progress {
        Progress { table: solvers::TablePrinter::with_prefix(String::new()), verbose: false, times: times.to_vec() }
    }

    #[test]
    fn the_median_iteration_leaves_out_the_setup_before_the_first_report() {
        // setup 5 s before iteration 0, then iterations of 1, 3 and 2 s
        assert_eq!(progress(&[5.0, 6.0, 9.0, 11.0]).median_iteration_s(), 2.0);
        assert_eq!(progress(&[5.0, 6.0, 9.0]).median_iteration_s(), 2.0);
        assert!(progress(&[5.0]).median_iteration_s().is_nan());
    }
}
