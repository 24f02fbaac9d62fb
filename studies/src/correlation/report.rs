//! The study's result: the repeated-measures correlations, `summary.json`, the table and `report.md`.

use super::config::CorrelationConfig;
use super::data::Condition;
use super::records::RunRecord;
use crate::error::StudyError;
use crate::gait::median;
use crate::gait_problem::REPORTED_MODELS;
use crate::output::VERSION;
use crate::stats::{rm_corr, rms_difference};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The repeated-measures correlation of CoT under `model` (y) on the original model (x)
/// over the included simulations of the subjects with at least two of them, with the RMS
/// difference.
///
/// # Errors
/// Too few simulations or subjects, or no within-subject variation (from
/// [`crate::stats::rm_corr`]).
pub fn cot_rm_corr(
    records: &[RunRecord],
    original: &str,
    model: &str,
) -> Result<(crate::stats::RmCorr, f64), StudyError> {
    let pairs: Vec<(usize, f64, f64)> = records
        .iter()
        .filter(|r| r.included())
        .filter_map(|r| {
            let x = r.cost_of_transport_j_per_kg_m.get(original)?;
            let y = r.cost_of_transport_j_per_kg_m.get(model)?;
            Some((r.subject, *x, *y))
        })
        .collect();
    // a subject with a single usable simulation has no within-subject variation to add
    let mut count: BTreeMap<usize, usize> = BTreeMap::new();
    for p in &pairs {
        *count.entry(p.0).or_default() += 1;
    }
    let pairs: Vec<(usize, f64, f64)> = pairs.into_iter().filter(|p| count[&p.0] >= 2).collect();
    let subject: Vec<usize> = pairs.iter().map(|p| p.0).collect();
    let x: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    let y: Vec<f64> = pairs.iter().map(|p| p.2).collect();
    let r = rm_corr(&subject, &x, &y)?;
    let rms = rms_difference(&x, &y)?;
    Ok((r, rms))
}

fn rm_corr_json(r: &Result<(crate::stats::RmCorr, f64), StudyError>) -> serde_json::Value {
    match r {
        Ok((c, rms)) => serde_json::json!({
            "r": c.r, "ci95": c.ci95, "dof": c.dof, "p": c.p, "slope": c.slope,
            "rms_difference_J_per_kg_m": rms, "observations": c.observations, "subjects": c.subjects,
        }),
        Err(e) => serde_json::json!({ "error": e.to_string() }),
    }
}

/// `summary.json` (`studies.md` §6 fields and more).
pub fn summary_json(cfg: &CorrelationConfig, records: &[RunRecord]) -> serde_json::Value {
    let original = cfg.original_model.as_str();
    let others: serde_json::Map<String, serde_json::Value> = REPORTED_MODELS
        .iter()
        .filter(|m| **m != "CONT18")
        .map(|m| (m.to_string(), rm_corr_json(&cot_rm_corr(records, m, "CONT18"))))
        .collect();
    let runs: Vec<serde_json::Value> = records
        .iter()
        .map(|r| {
            serde_json::json!({
                "subject": r.subject, "gait": r.gait, "speed_m_per_s": r.speed_m_per_s, "status": r.status,
                "plausible": r.plausibility.plausible, "plausibility_reasons": r.plausibility.reasons,
                "cycle_duration_s": r.cycle_duration_s, "time_s": r.time_s,
                "iterations": r.stages.iter().map(|s| s.solver.iterations).sum::<usize>(),
                "objective_value": r.objective_value, "objective_terms": r.objective_terms,
                "cost_of_transport_J_per_kg_m": r.cost_of_transport_j_per_kg_m,
                "initial_guess": r.initial_guess, "earlier_attempts": r.earlier_attempts,
                "trajectory_csv": r.trajectory_csv,
            })
        })
        .collect();
    serde_json::json!({
        "study": "correlation", "version": VERSION,
        "subjects": cfg.subjects.subjects, "subject_seed": cfg.subjects.seed,
        "speeds_m_per_s": cfg.conditions.iter().map(|c| c.speed_m_per_s).collect::<Vec<_>>(),
        "conditions": cfg.conditions,
        "simulations": records.len(),
        "converged": records.iter().filter(|r| r.converged()).count(),
        "converged_plausible": records.iter().filter(|r| r.included()).count(),
        "solved_again_from_data": records.iter().filter(|r| !r.earlier_attempts.is_empty()).count(),
        "median_time_per_simulation_s": median(records.iter().map(|r| r.time_s).collect()),
        "total_solve_time_s": records.iter().map(|r| r.time_s).sum::<f64>(),
        "continuous_model": "CONT18", "original_model": original,
        "rm_corr": rm_corr_json(&cot_rm_corr(records, original, "CONT18")),
        "rm_corr_cont18_against": others,
        "nodes_per_half_cycle": cfg.problem.nodes, "stages": cfg.problem.stages,
        "data_guess_stages": cfg.data_guess_stages,
        "effort_weight": cfg.tracking.effort_weight,
        "tolerance": cfg.problem.tolerance, "max_iter_per_stage": cfg.problem.max_iter_per_stage,
        "runs": runs,
    })
}

pub(super) fn condition_of<'a>(cfg: &'a CorrelationConfig, r: &RunRecord) -> Option<&'a Condition> {
    cfg.conditions.iter().find(|c| c.gait == r.gait && c.speed_m_per_s == r.speed_m_per_s)
}

/// The printed table: per condition the outcomes and mean cost of transport under each
/// energy model, then the repeated-measures correlation.
pub fn table(cfg: &CorrelationConfig, records: &[RunRecord]) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{:<14} {:>5} {:>9} {:>9} {:>11} {:>9}",
        "condition", "runs", "converged", "plausible", "median [s]", "T [s]"
    );
    for m in REPORTED_MODELS {
        let _ = write!(s, " {m:>9}");
    }
    s.push('\n');
    for c in &cfg.conditions {
        let rs: Vec<&RunRecord> = records.iter().filter(|r| condition_of(cfg, r) == Some(c)).collect();
        let inc: Vec<&&RunRecord> = rs.iter().filter(|r| r.included()).collect();
        let mean = |v: Vec<f64>| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let _ = write!(
            s,
            "{:<14} {:>5} {:>9} {:>9} {:>11} {:>9.3}",
            c.label(),
            rs.len(),
            rs.iter().filter(|r| r.converged()).count(),
            inc.len(),
            median(rs.iter().map(|r| r.time_s).collect()).map_or("—".into(), |m| format!("{m:.1}")),
            mean(inc.iter().map(|r| r.cycle_duration_s).collect()),
        );
        for m in REPORTED_MODELS {
            let v = mean(inc.iter().filter_map(|r| r.cost_of_transport_j_per_kg_m.get(m).copied()).collect());
            let _ = write!(s, " {v:>9.3}");
        }
        s.push('\n');
    }
    let _ =
        writeln!(s, "(mean cost of transport in J/kg/m over the converged, plausible simulations; T = cycle duration)");
    match cot_rm_corr(records, &cfg.original_model, "CONT18") {
        Ok((r, rms)) => {
            let _ = writeln!(
                s,
                "CONT18 vs {}: r_rm = {:.3} (95 % CI [{:.3}, {:.3}], df {}, p = {:.3e}), common slope {:.3}, RMS difference {:.3} J/kg/m, {} simulations of {} subjects",
                cfg.original_model, r.r, r.ci95[0], r.ci95[1], r.dof, r.p, r.slope, rms, r.observations, r.subjects
            );
        }
        Err(e) => {
            let _ = writeln!(s, "CONT18 vs {}: no repeated-measures correlation: {e}", cfg.original_model);
        }
    }
    for r in records.iter().filter(|r| !r.included()) {
        let why = if r.converged() {
            format!("converged but implausible: {}", r.plausibility.reasons.join("; "))
        } else {
            format!(
                "{} (violation {:.1e})",
                r.status,
                r.stages.last().map_or(f64::NAN, |l| l.solver.primal_infeasibility)
            )
        };
        let _ = writeln!(s, "    subject {:>2} {:<9} {:.2} m/s: {why}", r.subject, r.gait.as_str(), r.speed_m_per_s);
    }
    s
}

/// The one-page report.
pub(super) fn report_markdown(cfg: &CorrelationConfig, records: &[RunRecord], table: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Does the continuous energy model agree with the original?\n");
    let _ = writeln!(
        s,
        "{} virtual subjects (seed {}), conditions {}; effort (weight {}) plus tracking of measured angles and \
         ground reaction forces, duration free, {} backward-Euler nodes per half cycle. CONT18 against {}. \
         Version {VERSION}.\n",
        cfg.subjects.subjects,
        cfg.subjects.seed,
        cfg.conditions.iter().map(Condition::label).collect::<Vec<_>>().join(", "),
        cfg.tracking.effort_weight,
        cfg.problem.nodes,
        cfg.original_model
    );
    let _ = writeln!(s, "```text\n{table}```\n");
    let _ = writeln!(s, "![cost of transport](cot_continuous_vs_original.svg)\n");
    let _ = writeln!(
        s,
        "## Simulations\n\n| subject | condition | start | status | plausible | iterations | time [s] | T [s] | CoT CONT18 \
         | CoT {} |",
        cfg.original_model
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in records {
        let cot = |k: &str| r.cost_of_transport_j_per_kg_m.get(k).map_or("—".into(), |v| format!("{v:.3}"));
        let _ = writeln!(
            s,
            "| {} | {} {:.2} | {} | {} | {} | {} | {:.1} | {:.3} | {} | {} |",
            r.subject,
            r.gait.as_str(),
            r.speed_m_per_s,
            r.earlier_attempts.iter().fold(r.initial_guess.clone(), |s, a| format!(
                "{s} (after {} from the {} after {} iterations)",
                a.status, a.initial_guess, a.iterations
            )),
            r.status,
            if r.plausibility.plausible { "yes".to_string() } else { r.plausibility.reasons.join("; ") },
            r.stages.iter().map(|s| s.solver.iterations).sum::<usize>(),
            r.time_s,
            r.cycle_duration_s,
            cot("CONT18"),
            cot(&cfg.original_model)
        );
    }
    let _ = writeln!(
        s,
        "\nRecords and full-cycle trajectories: [`runs/`](runs/); subjects: [`subjects.csv`](subjects.csv), \
         [`subject_muscles.csv`](subject_muscles.csv); summary: [`summary.json`](summary.json)."
    );
    s
}
