//! The study's summary (`summary.json`), table and `report.md`, rebuilt from the records on disk.

use super::cycle::{aligned_to_heel_strike, read_trajectory};
use super::records::{start_label, StartRecord};
use super::study_config::GaitStudyConfig;
use crate::gait_problem::GaitObjective;
use crate::gait_problem::StageOutcome;
use crate::output::VERSION;
use models::gait2d::Gait2dParams;
use serde::Serialize;
use solvers::SqpStatus;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// Where the starts' time went, summed over every start whose record has all the timings
/// (older records may lack the Newton-system and trial-point times).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TimeProfile {
    /// Starts counted.
    pub starts: usize,
    /// Wall time of those starts \[s\].
    pub total_s: f64,
    /// Derivatives: gradient, Jacobian, exact and convexified Hessians \[s\].
    pub derivatives_s: f64,
    /// Building the QPs and solving them with clarabel \[s\].
    pub qp_s: f64,
    /// Newton systems and projections (faer's LDLᵀ) \[s\].
    pub newton_systems_s: f64,
    /// Trial points (objective and constraints) \[s\].
    pub trial_points_s: f64,
    /// SQP iterations of those starts.
    pub iterations: usize,
    /// QP subproblems solved.
    pub qp_solves: usize,
    /// Newton steps taken.
    pub newton_steps: usize,
    /// Interior-point iterations over all QPs, and those of the QPs tried without their
    /// elastic slacks, with their time \[s\] (zero in records without them).
    pub qp_iterations: u64,
    /// See `qp_iterations`.
    pub qp_tight_iterations: u64,
    /// See `qp_iterations`.
    pub qp_tight_s: f64,
    /// QPs solved without their elastic slacks.
    pub qp_tight: usize,
    /// Factorisations of Newton systems and projections.
    pub factorisations: usize,
}

impl TimeProfile {
    /// The profile of `records` (none if no record has all the timings).
    pub fn of(records: &[&StartRecord]) -> Option<Self> {
        let mut p = Self::default();
        for r in records {
            let complete = r.stages.iter().all(StageOutcome::has_phase_timings);
            if !complete || r.stages.is_empty() {
                continue;
            }
            p.starts += 1;
            for s in r.stages.iter().map(|s| &s.solver) {
                p.total_s += s.time_total;
                p.derivatives_s += s.time_derivatives + s.time_convexify;
                p.qp_s += s.time_qp_assembly + s.time_qp_solve;
                p.newton_systems_s += s.time_kkt;
                p.trial_points_s += s.time_functions;
                p.iterations += s.iterations;
                p.qp_solves += s.qp_solves;
                p.newton_steps += s.newton_steps;
                p.qp_iterations += s.qp_iterations;
                p.qp_tight_iterations += s.qp_tight_iterations;
                p.qp_tight_s += s.time_qp_tight;
                p.qp_tight += s.qp_tight;
                p.factorisations += s.factorisations;
            }
        }
        (p.starts > 0).then_some(p)
    }

    /// The time not in a measured phase \[s\].
    pub fn other_s(&self) -> f64 {
        (self.total_s - self.derivatives_s - self.qp_s - self.newton_systems_s - self.trial_points_s).max(0.0)
    }

    /// The unit costs: ms per interior-point iteration of the QPs solved without their
    /// slacks and of the others, and ms per Newton-system factorisation (its solves
    /// included); none where nothing was counted.
    pub fn unit_costs_ms(&self) -> (Option<f64>, Option<f64>, Option<f64>) {
        let per = |t: f64, k: u64| (k > 0).then(|| 1e3 * t / k as f64);
        let elastic_its = self.qp_iterations.saturating_sub(self.qp_tight_iterations);
        (
            per(self.qp_tight_s, self.qp_tight_iterations),
            per(self.qp_s - self.qp_tight_s, elastic_its),
            per(self.newton_systems_s, self.factorisations as u64),
        )
    }

    /// One line: the shares of the phases and the counts per start.
    pub fn line(&self) -> String {
        let pct = |v: f64| 100.0 * v / self.total_s.max(1e-300);
        let per = |v: usize| v as f64 / self.starts as f64;
        format!(
            "time over {} start{}: derivatives {:.0} %, QPs (clarabel) {:.0} %, Newton systems (faer) {:.0} %, trial \
             points {:.0} %, other {:.0} %; per start {:.0} iterations, {:.0} QPs, {:.0} Newton steps, {:.2} s per \
             iteration",
            self.starts,
            if self.starts == 1 { "" } else { "s" },
            pct(self.derivatives_s),
            pct(self.qp_s),
            pct(self.newton_systems_s),
            pct(self.trial_points_s),
            pct(self.other_s()),
            per(self.iterations),
            per(self.qp_solves),
            per(self.newton_steps),
            self.total_s / self.iterations.max(1) as f64,
        ) + &self.unit_cost_clause()
    }

    /// The unit costs as a clause of [`TimeProfile::line`] (empty without counts): ms
    /// per interior-point iteration (split into the QPs solved without their slacks and
    /// the others when there were any) and per Newton factorisation.
    fn unit_cost_clause(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.1}"));
        let (tight, elastic, factor) = self.unit_costs_ms();
        if tight.is_none() && elastic.is_none() && factor.is_none() {
            return String::new();
        }
        let qp = if tight.is_some() {
            format!(
                "{:.0} QPs per start without their slacks; ms per interior-point iteration {} without slacks, {} with",
                self.qp_tight as f64 / self.starts as f64,
                ms(tight),
                ms(elastic)
            )
        } else {
            format!("{} ms per interior-point iteration", ms(elastic))
        };
        format!("; {qp}; {} ms per Newton factorisation", ms(factor))
    }
}

/// The best start of an objective: lowest objective among converged, plausible starts.
pub fn best(records: &[StartRecord], objective: GaitObjective) -> Option<&StartRecord> {
    records
        .iter()
        .filter(|r| r.objective == objective && r.converged() && r.plausibility.plausible)
        .min_by(|a, b| a.objective_value.total_cmp(&b.objective_value))
}

/// The start shown in the figures: the best one, else (marked as such) the start that got
/// closest to feasibility.
pub(super) fn shown(records: &[StartRecord], objective: GaitObjective) -> Option<(&StartRecord, bool)> {
    best(records, objective).map(|r| (r, true)).or_else(|| {
        records
            .iter()
            .filter(|r| r.objective == objective)
            .filter_map(|r| r.stages.last().map(|s| (r, s.solver.primal_infeasibility)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, _)| (r, false))
    })
}

fn map_json(m: &BTreeMap<String, f64>) -> serde_json::Value {
    serde_json::Value::Object(m.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect())
}

/// `summary.json` (`studies.md` §6 fields and more).
pub fn summary_json(cfg: &GaitStudyConfig, records: &[StartRecord]) -> serde_json::Value {
    let mut objectives = serde_json::Map::new();
    for &o in &cfg.objectives {
        let rs: Vec<&StartRecord> = records.iter().filter(|r| r.objective == o).collect();
        let converged = rs.iter().filter(|r| r.converged()).count();
        let iteration_limit = rs.iter().filter(|r| r.status == SqpStatus::IterationLimit).count();
        let mut failures: BTreeMap<String, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| !r.converged() && r.status != SqpStatus::IterationLimit) {
            *failures.entry(r.status.to_string()).or_default() += 1;
        }
        let mut implausible: BTreeMap<String, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| r.converged() && !r.plausibility.plausible) {
            for reason in &r.plausibility.reasons {
                let key = reason.split(" (").next().unwrap_or(reason).to_string();
                *implausible.entry(key).or_default() += 1;
            }
        }
        let best = best(records, o).map(|b| {
            serde_json::json!({
                "seed": b.seed, "objective_value": b.objective_value,
                "metabolic_rate_W_per_kg": map_json(&b.metabolic_rate_w_per_kg),
                "cost_of_transport_J_per_kg_m": map_json(&b.cost_of_transport_j_per_kg_m),
                "trajectory_csv": b.trajectory_csv,
            })
        });
        let rate_of = |model: &str| -> Vec<f64> {
            rs.iter().filter(|r| r.converged()).filter_map(|r| r.metabolic_rate_w_per_kg.get(model).copied()).collect()
        };
        objectives.insert(
            o.as_str().into(),
            serde_json::json!({
                "starts_on_disk": rs.len(),
                "converged": converged, "iteration_limit": iteration_limit,
                "converged_to_acceptable_level": rs.iter().filter(|r| r.status == SqpStatus::Acceptable).count(),
                "failed": rs.len() - converged - iteration_limit, "failures": failures,
                "converged_plausible": rs.iter().filter(|r| r.converged() && r.plausibility.plausible).count(),
                "converged_implausible_reasons": implausible,
                "median_time_per_start_s": median(rs.iter().map(|r| r.time_s).collect()),
                "median_iterations_per_start": median(rs.iter().map(|r| r.stages.iter().map(|s| s.solver.iterations).sum::<usize>() as f64).collect()),
                "time_profile": TimeProfile::of(&rs),
                "best": best,
                "converged_metabolic_rate_W_per_kg": { "CONT18": rate_of("CONT18"), "UMB10": rate_of("UMB10") },
            }),
        );
    }
    serde_json::json!({
        "study": "gait", "version": VERSION, "starts": cfg.starts, "first_seed": cfg.first_seed,
        "initial_guess": if cfg.winter_guess() { "winter" } else { "random" },
        "speed_m_per_s": cfg.problem.speed_m_per_s, "cycle_duration_s": cfg.problem.cycle_duration_s,
        "nodes_per_half_cycle": cfg.problem.nodes, "scheme": "backward_euler",
        "stages": cfg.problem.stages, "random_guess_stages": cfg.problem.random_guess_stages,
        "energy_model": cfg.problem.energy_model,
        "max_iter_per_stage": cfg.problem.max_iter_per_stage,
        "max_time_per_stage_s": cfg.problem.max_time_per_stage_s,
        "tolerances": {
            "primal": cfg.problem.tolerance, "dual": cfg.problem.tolerance,
            "intermediate_stages": cfg.problem.intermediate_tolerance,
            "acceptable_dual": solvers::Termination::default().acceptable_tol_dual,
            "acceptable_iterations": solvers::Termination::default().acceptable_iter,
        },
        "objectives": objectives,
    })
}

/// The five lowest distinct minima of each objective among its converged, plausible
/// starts, compared with the lowest ([`minima`](super::minima)).
pub(super) fn lowest_minima(
    cfg: &GaitStudyConfig,
    params: &Gait2dParams,
    records: &[StartRecord],
) -> Vec<(GaitObjective, Vec<super::minima::MinimumLikeness>)> {
    let bw = params.body.1 * params.gravity;
    cfg.objectives
        .iter()
        .map(|&o| {
            let cycles: Vec<(u64, f64, transcription::Trajectory)> = records
                .iter()
                .filter(|r| r.objective == o && r.converged() && r.plausibility.plausible)
                .filter_map(|r| {
                    read_trajectory(cfg, r)
                        .map(|t| (r.seed, r.objective_value, aligned_to_heel_strike(&t, &cfg.plausibility, bw)))
                })
                .collect();
            let refs: Vec<(u64, f64, &transcription::Trajectory)> =
                cycles.iter().map(|(s, v, t)| (*s, *v, t)).collect();
            (o, super::minima::lowest_minima(&refs, 5, bw))
        })
        .collect()
}

/// The printed table, one block per objective.
pub fn table(cfg: &GaitStudyConfig, records: &[StartRecord]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<10} {:>6} {:>9} {:>9} {:>7} {:>10} {:>11} {:>13} {:>12} {:>12}",
        "objective",
        "starts",
        "converged",
        "iter lim",
        "failed",
        "plausible",
        "median [s]",
        "best objective",
        "best CONT18",
        "best UMB10"
    );
    for &o in &cfg.objectives {
        let rs: Vec<&StartRecord> = records.iter().filter(|r| r.objective == o).collect();
        let conv = rs.iter().filter(|r| r.converged()).count();
        let acceptable = rs.iter().filter(|r| r.status == SqpStatus::Acceptable).count();
        let conv_cell = if acceptable > 0 { format!("{conv} ({acceptable} acc.)") } else { conv.to_string() };
        let lim = rs.iter().filter(|r| r.status == SqpStatus::IterationLimit).count();
        let plaus = rs.iter().filter(|r| r.converged() && r.plausibility.plausible).count();
        let b = best(records, o);
        let rate =
            |k: &str| b.and_then(|b| b.metabolic_rate_w_per_kg.get(k)).map_or("—".to_string(), |v| format!("{v:.3}"));
        let _ = writeln!(
            s,
            "{:<10} {:>6} {:>9} {:>9} {:>7} {:>10} {:>11} {:>13} {:>12} {:>12}",
            o.as_str(),
            rs.len(),
            conv_cell,
            lim,
            rs.len() - conv - lim,
            plaus,
            median(rs.iter().map(|r| r.time_s).collect()).map_or("—".into(), |m| format!("{m:.1}")),
            b.map_or("—".into(), |b| format!("{:.5e}", b.objective_value)),
            rate("CONT18"),
            rate("UMB10"),
        );
        let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| !r.converged()) {
            let last = r.stages.last();
            let why = format!(
                "{} in stage {} (violation {:.1e}{})",
                r.status,
                r.stages.len(),
                last.map_or(f64::NAN, |l| l.solver.primal_infeasibility),
                last.and_then(|l| l.worst_constraint.as_deref()).map_or(String::new(), |w| format!(", worst {w}"))
            );
            let _ = writeln!(s, "    {:<8}: {why}", start_label(r.seed));
            *reasons.entry(r.status.to_string()).or_default() += 1;
        }
        for r in rs.iter().filter(|r| r.converged() && !r.plausibility.plausible) {
            let _ = writeln!(
                s,
                "    {:<8}: converged but implausible: {}",
                start_label(r.seed),
                r.plausibility.reasons.join("; ")
            );
        }
        if let Some(p) = TimeProfile::of(&rs) {
            let _ = writeln!(s, "    {}", p.line());
        }
    }
    if cfg.objectives.contains(&GaitObjective::Effort) {
        let rates: Vec<f64> = records
            .iter()
            .filter(|r| r.objective == GaitObjective::Effort && r.converged())
            .filter_map(|r| r.metabolic_rate_w_per_kg.get("UMB10").copied())
            .collect();
        if !rates.is_empty() {
            let _ = writeln!(
                s,
                "metabolic rate of the converged effort solutions (UMB10, W/kg): {}",
                rates.iter().map(|r| format!("{r:.3}")).collect::<Vec<_>>().join(", ")
            );
        }
    }
    s.push_str("(metabolic rates in W/kg body mass over the gait cycle; best = lowest objective among converged, plausible starts; acc. = converged to the acceptable level)\n");
    s
}

/// The one-page report: the table and links to every figure and file.
pub(super) fn report_markdown(
    cfg: &GaitStudyConfig,
    records: &[StartRecord],
    table: &str,
    minima: &[(GaitObjective, Vec<super::minima::MinimumLikeness>)],
    files: &[PathBuf],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Predictive gait: minimum metabolic rate versus minimum effort\n");
    let _ = writeln!(
        s,
        "gait2d (9 DOF, 16 muscles), {} m/s, cycle {} s, {} backward-Euler nodes per half cycle, mirror symmetry; \
         {}; stages (ε, W_reg[, contact y₀][, nodes]): {}. Version {VERSION}.\n",
        cfg.problem.speed_m_per_s,
        cfg.problem.cycle_duration_s,
        cfg.problem.nodes,
        if cfg.winter_guess() {
            "one start per objective from the Winter mean joint angles".to_string()
        } else {
            format!("{} random starts per objective from seed {}", cfg.starts, cfg.first_seed)
        },
        cfg.problem
            .stages_for(!cfg.winter_guess())
            .iter()
            .map(|s| {
                let y0 = s.contact_y0_m.map_or(String::new(), |y0| format!(", y₀ {y0} m"));
                let n = s.mesh_nodes(cfg.problem.nodes);
                let nodes = if n == cfg.problem.nodes { String::new() } else { format!(", {n} nodes") };
                format!("({:e}, {:e}{y0}{nodes})", s.epsilon, s.regularization)
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(s, "```text\n{table}```\n");
    if minima.iter().any(|(_, m)| !m.is_empty()) {
        let _ = writeln!(
            s,
            "## The lowest minima\n\nThe five lowest distinct minima of each objective (converged, plausible starts; \
             starts whose objectives agree to 1e-5 count as one minimum), each against the lowest: RMS differences \
             of the right leg's joint angles, joint moments and ground reaction forces over the cycle from the \
             right heel strike.\n"
        );
        for (o, m) in minima.iter().filter(|(_, m)| !m.is_empty()) {
            let _ = writeln!(s, "{}", super::minima::markdown(o.as_str(), m));
        }
    }
    let _ = writeln!(s, "## Figures\n");
    for f in files {
        if let Some(name) = f.file_name().and_then(|n| n.to_str()) {
            if name.ends_with(".svg") {
                let _ = writeln!(s, "![{name}]({name})\n");
            }
        }
    }
    let _ = writeln!(s, "## Starts\n\n| objective | seed | status | stages | iterations | time [s] | objective | CONT18 [W/kg] | UMB10 [W/kg] | plausible |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in records {
        let rate = |k: &str| r.metabolic_rate_w_per_kg.get(k).map_or("—".into(), |v| format!("{v:.3}"));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.1} | {:.5e} | {} | {} | {} |",
            r.objective.as_str(),
            r.seed,
            r.status,
            r.stages.len(),
            r.stages.iter().map(|s| s.solver.iterations).sum::<usize>(),
            r.time_s,
            r.objective_value,
            rate("CONT18"),
            rate("UMB10"),
            if r.plausibility.plausible { "yes".to_string() } else { r.plausibility.reasons.join("; ") }
        );
    }
    let _ = writeln!(s, "\nPer-start records and full-cycle trajectories: [`starts/`](starts/). Summary: [`summary.json`](summary.json).");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_profile_counts_only_records_with_every_timing() {
        // a record as written before the Newton-system and trial-point times were kept
        let old = r#"{"objective": "effort", "seed": 1, "status": "converged", "stages": [{"epsilon": 0.01,
            "regularization": 0.012, "nodes": 10, "status": "converged", "message": null, "iterations": 150,
            "qp_solves": 224, "objective_value": 1.9, "primal_infeasibility": 1e-7, "dual_infeasibility": 1e-7,
            "time_s": 30.0, "time_derivatives_s": 13.0, "time_qp_assembly_s": 0.5, "time_qp_solve_s": 10.0}],
            "time_s": 30.0, "objective_value": 0.158, "metabolic_rate_w_per_kg": {}, "cost_of_transport_j_per_kg_m": {},
            "plausibility": {"plausible": true, "reasons": [], "min_point_grf_y_bw": 0.0, "stance_phases": [1, 1],
            "flight_nodes": 0, "max_penetration_m": 0.0}, "trajectory_csv": "starts/effort_seed001.csv"}"#;
        let old: StartRecord = serde_json::from_str(old).expect("an older record parses");
        assert_eq!(TimeProfile::of(&[&old]), None);
        let mut new = old.clone();
        for s in &mut new.stages {
            (s.solver.time_kkt, s.solver.time_functions, s.solver.newton_steps) = (4.0, 1.5, 90);
        }
        let p = TimeProfile::of(&[&old, &new, &new]).expect("two records have every timing");
        assert_eq!((p.starts, p.iterations, p.qp_solves, p.newton_steps), (2, 300, 448, 180));
        assert!((p.total_s - 60.0).abs() < 1e-12 && (p.qp_s - 21.0).abs() < 1e-12);
        assert!((p.other_s() - 2.0 * (30.0 - 13.0 - 10.5 - 4.0 - 1.5)).abs() < 1e-12);
        assert!(p.line().contains("time over 2 starts: derivatives 43 %"), "{}", p.line());
        assert!(!p.line().contains("interior-point"), "no unit costs without counts: {}", p.line());
        // with the QP and factorisation counts: 2 × 100 interior-point iterations, 60 of
        // them tight in 2 × 0.3 s, the rest in 2 × 10.5 − 0.6 s; 2 × 50 factorisations in 8 s
        for s in &mut new.stages {
            (s.solver.qp_iterations, s.solver.qp_tight_iterations, s.solver.time_qp_tight) = (100, 30, 0.3);
            (s.solver.qp_tight, s.solver.factorisations) = (5, 50);
        }
        let p = TimeProfile::of(&[&new, &new]).expect("both records count");
        let (tight, elastic, factor) = p.unit_costs_ms();
        assert!((tight.unwrap() - 10.0).abs() < 1e-9, "{tight:?}");
        assert!((elastic.unwrap() - 1e3 * 20.4 / 140.0).abs() < 1e-9, "{elastic:?}");
        assert!((factor.unwrap() - 80.0).abs() < 1e-9, "{factor:?}");
        assert!(
            p.line()
                .contains("5 QPs per start without their slacks; ms per interior-point iteration 10.0 without slacks"),
            "{}",
            p.line()
        );
        // without tight QPs: one interior-point cost
        for s in &mut new.stages {
            (s.solver.qp_tight_iterations, s.solver.time_qp_tight, s.solver.qp_tight) = (0, 0.0, 0);
        }
        let p = TimeProfile::of(&[&new]).expect("counts");
        assert!(
            p.line().ends_with("; 105.0 ms per interior-point iteration; 80.0 ms per Newton factorisation"),
            "{}",
            p.line()
        );
    }
}
