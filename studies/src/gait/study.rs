//! The gait study as a batch of starts × objectives, resumable and shardable.

use super::figures::figures;
use super::records::{job_id, StartRecord, WINTER_SEED};
use super::report::{lowest_minima, report_markdown, summary_json, table};
use super::study_config::GaitStudyConfig;
use crate::batch::{
    failures_json, failures_markdown, read_failures, read_records, set_aside_records, unreadable_json,
    unreadable_markdown, write_atomic, Batch, JobProgress, Shard,
};
use crate::error::StudyError;
use crate::gait_problem::evaluate;
use crate::gait_problem::GaitObjective;
use crate::gait_problem::{solve_start, InitialGuess};
use crate::gait_problem::{GaitData, WINTER_WALKING_CSV};
use crate::output::{ensure_dir, write_json};
use models::gait2d::Gait2dParams;
use solvers::{IterInfo, Observer};
use std::ops::ControlFlow;

/// Shows stage and iteration of a running start.
struct StartProgress<'a> {
    progress: &'a JobProgress,
    stage: usize,
    stages: usize,
}

impl Observer for StartProgress<'_> {
    fn on_iter(&mut self, i: &IterInfo) -> ControlFlow<()> {
        // taken over by another worker: this start's result would not be written
        if self.progress.claim_lost() {
            return ControlFlow::Break(());
        }
        self.progress.set(&format!(
            "stage {}/{}, iteration {}, objective {:.4e}, infeasibility {:.1e}, {:.0} s",
            self.stage + 1,
            self.stages,
            i.iter,
            i.objective,
            i.primal_inf,
            i.time
        ));
        ControlFlow::Continue(())
    }
}

/// Solve one start and write its trajectory; the record is written by the batch.
///
/// # Errors
/// A problem that cannot be built or a file that cannot be written.
pub fn run_start(
    cfg: &GaitStudyConfig,
    params: &Gait2dParams,
    objective: GaitObjective,
    seed: u64,
    progress: &JobProgress,
) -> Result<StartRecord, StudyError> {
    let stages = cfg.problem.stages_for(seed != WINTER_SEED).len();
    let mut observer = |stage: usize| -> Box<dyn Observer + '_> { Box::new(StartProgress { progress, stage, stages }) };
    let guess = if seed == WINTER_SEED {
        InitialGuess::Data(GaitData::parse(WINTER_WALKING_CSV, "winter_normal_walking.csv")?)
    } else {
        InitialGuess::Random(seed)
    };
    let sol = solve_start(&cfg.problem, params, objective, &guess, &mut observer)?;
    // stages stop early only after one that is neither converged nor nearly feasible, so
    // the last stage's status is converged only if the final stage ran and converged
    let status = sol.status;
    let eps = sol.stages.last().map_or(1e-3, |s| s.epsilon);
    let m = evaluate(&sol.transcription, &sol.y, &cfg.problem, eps, &cfg.plausibility)?;
    let dir = cfg.output.join("starts");
    let csv = format!("{}.csv", job_id(objective, seed));
    crate::batch::write_trajectory_atomic(&dir, &csv, &m.trajectory)?;
    progress.attach(&dir.join(&csv));
    Ok(StartRecord {
        objective,
        seed,
        status,
        objective_value: sol.stages.last().map_or(f64::NAN, |s| s.objective_value),
        stages: sol.stages,
        time_s: sol.time_s,
        metabolic_rate_w_per_kg: m.metabolic_rate.into_iter().collect(),
        cost_of_transport_j_per_kg_m: m.cost_of_transport.into_iter().collect(),
        plausibility: m.plausibility,
        energy_model_errors: m.energy_errors.into_iter().collect(),
        trajectory_csv: format!("starts/{csv}"),
    })
}

/// What a whole run produced.
pub type StudyOutcome = crate::batch::StudyOutcome<StartRecord>;

/// Run this shard's starts (skipping finished ones), then rebuild the summary, figures and
/// report from all records on disk.
///
/// # Errors
/// An invalid configuration or an output folder that cannot be written.
pub fn run(cfg: &GaitStudyConfig, shard: Shard) -> Result<StudyOutcome, StudyError> {
    run_or_report(cfg, Some(shard))
}

/// Rebuild the summary, table, figures and report from the starts on disk without solving
/// anything: after shards on several machines, or to look at a long batch while it runs.
/// The folder's settings must be this configuration's (as for [`run`]).
///
/// # Errors
/// An invalid configuration, a folder holding starts of other settings, or an output folder
/// that cannot be written.
pub fn report(cfg: &GaitStudyConfig) -> Result<StudyOutcome, StudyError> {
    run_or_report(cfg, None)
}

/// The objectives of `cfg` none of whose starts among `records` converged: the batch
/// failed for them (the `gait` binary then exits with status 1).
pub fn objectives_without_success(cfg: &GaitStudyConfig, records: &[StartRecord]) -> Vec<GaitObjective> {
    cfg.objectives.iter().copied().filter(|&o| !records.iter().any(|r| r.objective == o && r.converged())).collect()
}

fn run_or_report(cfg: &GaitStudyConfig, shard: Option<Shard>) -> Result<StudyOutcome, StudyError> {
    cfg.validate()?;
    if shard.is_none() && !cfg.output.join("starts").is_dir() {
        return Err(StudyError::OutputFolder {
            dir: cfg.output.clone(),
            reason: "holds no starts to report on".into(),
        });
    }
    let params = Gait2dParams::recommended();
    ensure_dir(&cfg.output)?;
    // what a start's record depends on; the number of starts, threads and objectives only
    // choose which starts run
    let settings = serde_json::json!({ "problem": cfg.problem, "plausibility": cfg.plausibility });
    crate::batch::claim_settings(&cfg.output, &settings)?;
    let jobs: Vec<(String, (GaitObjective, u64))> = cfg
        .objectives
        .iter()
        .flat_map(|&o| cfg.seeds().into_iter().map(move |s| (o, s)))
        .map(|(o, s)| (job_id(o, s), (o, s)))
        .collect();
    let threads =
        if cfg.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { cfg.threads };
    let time_s = match shard {
        Some(shard) => {
            eprintln!(
                "gait: {} starts ({} per objective × {}), shard {}/{}, {threads} at a time; records in {}",
                jobs.len(),
                cfg.starts,
                cfg.objectives.iter().map(|o| o.as_str()).collect::<Vec<_>>().join(" and "),
                shard.index,
                shard.count,
                cfg.output.join("starts").display()
            );
            let starts = cfg.output.join("starts");
            let report = Batch::new(&jobs, &starts)
                .shard(shard)
                .threads(threads)
                .success(|r: &StartRecord| r.converged())
                .run(|&(o, s), p| run_start(cfg, &params, o, s, p))?;
            report.time_s
        }
        None => 0.0,
    };
    let starts = cfg.output.join("starts");
    let (records, unreadable) = read_records::<StartRecord>(&starts);
    let set_aside = set_aside_records(&starts);
    // only the records of this configuration's jobs
    let wanted: std::collections::HashSet<&String> = jobs.iter().map(|j| &j.0).collect();
    let records: Vec<StartRecord> = records.into_iter().filter(|(id, _)| wanted.contains(id)).map(|(_, r)| r).collect();
    let mut files = Vec::new();
    let minima = lowest_minima(cfg, &params, &records);
    let failed = read_failures(&starts, jobs.iter().map(|j| &j.0));
    let mut summary = summary_json(cfg, &records);
    summary["unreadable_records"] = unreadable_json(&unreadable, &set_aside);
    summary["failed_jobs"] = failures_json(&failed);
    for (o, m) in &minima {
        summary["objectives"][o.as_str()]["lowest_minima"] = serde_json::json!(m);
    }
    let path = cfg.output.join("summary.json");
    write_json(&path, &summary)?;
    files.push(path);
    files.extend(figures(cfg, &params, &records)?);
    let table = table(cfg, &records);
    let path = cfg.output.join("report.md");
    let text = report_markdown(cfg, &records, &table, &minima, &files)
        + &unreadable_markdown(&unreadable, &set_aside)
        + &failures_markdown(&failed);
    write_atomic(&path, text.as_bytes())?;
    files.push(path);
    Ok(StudyOutcome { records, unreadable, set_aside, failed, files, time_s })
}
