//! The gait study as a batch: starts × objectives through [`crate::batch`], one record per
//! start on disk, then the summary, the table, the figures and the report, rebuilt from
//! whatever records are on disk (so shards and resumed runs give one summary).

use crate::batch::{read_records, run_batch, write_atomic, JobProgress, Shard};
use crate::gait::{
    evaluate, solve_start, DataTable, GaitData, GaitObjective, GaitProblemConfig, InitialGuess, Plausibility,
    PlausibilityLimits, StageOutcome, WINTER_WALKING_CSV,
};
use crate::output::{ensure_dir, write_json, VERSION};
use crate::plot::{Band, Figure, Panel, Series};
use models::gait2d::{Gait2d, Gait2dParams};
use serde::{Deserialize, Serialize};
use solvers::{IterInfo, Observer};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::PathBuf;

/// Measured joint moments for the figures (Dorschky et al. 2019, participant 1).
pub const DORSCHKY_WALKING_CSV: &str = include_str!("../../data/dorschky2019_P01_walking.csv");

/// Every setting of the study (TOML config; the command line overrides it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitStudyConfig {
    /// Starts per objective (seeds `first_seed`, `first_seed + 1`, …).
    pub starts: usize,
    /// Where the starts begin: `random` (seeded, uniform within the bounds: the paper's
    /// study), `winter` (the Winter mean angles; deterministic, so one start per
    /// objective) or `auto` (winter for a single start, random otherwise).
    pub initial_guess: GuessKind,
    /// Seed of the first start.
    pub first_seed: u64,
    /// Objectives solved.
    pub objectives: Vec<GaitObjective>,
    /// Starts solved at once (0: one per core).
    pub threads: usize,
    /// Output folder.
    pub output: PathBuf,
    /// The problem and solver settings of every start.
    pub problem: GaitProblemConfig,
    /// Thresholds of the plausibility check.
    pub plausibility: PlausibilityLimits,
}

impl Default for GaitStudyConfig {
    fn default() -> Self {
        Self {
            starts: 1,
            // seeded random guesses and the paper-study stages: one start per objective is
            // the demo (a few minutes), `--starts 50` the paper's study
            initial_guess: GuessKind::Random,
            first_seed: 1,
            objectives: vec![GaitObjective::Effort, GaitObjective::Metabolic],
            threads: 0,
            output: PathBuf::from("results/gait"),
            // At most 1000 iterations per stage and no time limit: the same result on every
            // machine. A config file's partial `[problem]` table keeps the rest of these
            // (`from_toml` merges it onto them).
            problem: GaitProblemConfig::paper_study(),
            plausibility: PlausibilityLimits::default(),
        }
    }
}

/// Kind of initial guess of the starts (see [`GaitStudyConfig::initial_guess`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GuessKind {
    /// Winter data for a single start, random guesses otherwise.
    Auto,
    /// Seeded random guesses.
    Random,
    /// The Winter mean joint angles.
    Winter,
}

impl GuessKind {
    /// Parse `auto`, `random` or `winter`.
    ///
    /// # Errors
    /// Any other word, named.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "random" => Ok(Self::Random),
            "winter" => Ok(Self::Winter),
            _ => Err(format!("initial guess `{s}`: expected auto, random or winter")),
        }
    }
}

impl GaitStudyConfig {
    /// Whether the starts begin from the Winter data (else from seeded random guesses).
    pub fn winter_guess(&self) -> bool {
        match self.initial_guess {
            GuessKind::Auto => self.starts == 1,
            GuessKind::Random => false,
            GuessKind::Winter => true,
        }
    }
    /// The seeds of the starts of each objective ([`WINTER_SEED`] for the Winter guess).
    pub fn seeds(&self) -> Vec<u64> {
        if self.winter_guess() {
            vec![WINTER_SEED]
        } else {
            (0..self.starts as u64).map(|k| self.first_seed + k).collect()
        }
    }
    /// Read a TOML config file ([`GaitStudyConfig::from_toml`]).
    ///
    /// # Errors
    /// The file cannot be read, or its TOML error, with the file named.
    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("config {}: {e}", path.display()))?;
        Self::from_toml(&text, &path.display().to_string())
    }
    /// Parse a TOML config (unknown keys are errors).
    ///
    /// # Errors
    /// The TOML error with the file named.
    ///
    /// Every key the file leaves out keeps the study's default, also inside a table it
    /// sets in part (`[problem]` with only `nodes` keeps the paper-study stages and bounds
    /// of [`GaitProblemConfig::paper_study`]). TOML has no "none": `min_vertical_grf_bw =
    /// -inf` in `[problem.bounds]` removes the default bound on the ground's pull
    /// ([`crate::gait::GaitBounds::min_vertical_grf_bw`]).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, String> {
        let err = |e: &dyn std::fmt::Display| format!("config {file}: {e}");
        // a plain parse first: its errors name the line, the key and the expected type
        toml::from_str::<Self>(text).map_err(|e| err(&e))?;
        let given: toml::Table = text.parse().map_err(|e: toml::de::Error| err(&e))?;
        let mut merged = match toml::Value::try_from(Self::default()).map_err(|e| err(&e))? {
            toml::Value::Table(t) => t,
            _ => return Err(err(&"the default settings are not a table")),
        };
        merge_tables(&mut merged, given);
        toml::Value::Table(merged).try_into().map_err(|e: toml::de::Error| err(&e))
    }
    /// Check every setting.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), String> {
        if self.starts == 0 {
            return Err("starts must be at least 1".into());
        }
        if !self.winter_guess() && self.first_seed == WINTER_SEED {
            return Err("first_seed must be at least 1 (seed 0 names the Winter-data start)".into());
        }
        if self.initial_guess == GuessKind::Winter && self.starts > 1 {
            return Err(format!(
                "initial_guess = winter is deterministic: starts must be 1, got {} (use random or auto)",
                self.starts
            ));
        }
        if self.objectives.is_empty() {
            return Err("objectives: at least one of effort, metabolic".into());
        }
        self.plausibility.validate()?;
        self.problem.validate()
    }
}

/// `over`'s keys into `base`, tables key by key (arrays and values replace).
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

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
    pub status: String,
    /// Each stage.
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
    /// acceptable level (`"acceptable"`, IPOPT's "solved to acceptable level").
    pub fn converged(&self) -> bool {
        self.status == "converged" || self.status == "acceptable"
    }
}

fn job_id(objective: GaitObjective, seed: u64) -> String {
    if seed == WINTER_SEED {
        format!("{}_winter", objective.as_str())
    } else {
        format!("{}_seed{seed:03}", objective.as_str())
    }
}

/// The seed recorded for a start from the Winter-data guess.
pub const WINTER_SEED: u64 = 0;

/// How the table and the figures name a start: `seed 7` or `winter`.
fn start_label(seed: u64) -> String {
    if seed == WINTER_SEED {
        "winter".to_string()
    } else {
        format!("seed {seed}")
    }
}

/// Shows stage and iteration of a running start.
struct StartProgress<'a> {
    progress: &'a JobProgress,
    stage: usize,
    stages: usize,
}

impl Observer for StartProgress<'_> {
    fn on_iter(&mut self, i: &IterInfo) -> ControlFlow<()> {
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
) -> Result<StartRecord, String> {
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
    let status = sol.status.as_str().to_string();
    let eps = sol.stages.last().map_or(1e-3, |s| s.epsilon);
    let m = evaluate(&sol.transcription, &sol.y, &cfg.problem, eps, &cfg.plausibility)?;
    let dir = cfg.output.join("starts");
    let csv = format!("{}.csv", job_id(objective, seed));
    crate::batch::write_trajectory_atomic(&dir, &csv, &m.trajectory)?;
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
pub fn run(cfg: &GaitStudyConfig, shard: Shard) -> Result<StudyOutcome, String> {
    run_or_report(cfg, Some(shard))
}

/// Rebuild the summary, table, figures and report from the starts on disk without solving
/// anything: after shards on several machines, or to look at a long batch while it runs.
/// The folder's settings must be this configuration's (as for [`run`]).
///
/// # Errors
/// An invalid configuration, a folder holding starts of other settings, or an output folder
/// that cannot be written.
pub fn report(cfg: &GaitStudyConfig) -> Result<StudyOutcome, String> {
    run_or_report(cfg, None)
}

fn run_or_report(cfg: &GaitStudyConfig, shard: Option<Shard>) -> Result<StudyOutcome, String> {
    cfg.validate()?;
    if shard.is_none() && !cfg.output.join("starts").is_dir() {
        return Err(format!("{} holds no starts to report on", cfg.output.display()));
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
    let (errors, time_s) = match shard {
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
            let report = run_batch(
                &jobs,
                &cfg.output.join("starts"),
                shard,
                threads,
                |&(o, s), p| run_start(cfg, &params, o, s, p),
                |r: &StartRecord| r.converged(),
            )?;
            (report.errors, report.time_s)
        }
        None => (Vec::new(), 0.0),
    };
    let (records, unreadable) = read_records::<StartRecord>(&cfg.output.join("starts"));
    // only the records of this configuration's jobs
    let wanted: std::collections::HashSet<&String> = jobs.iter().map(|j| &j.0).collect();
    let records: Vec<StartRecord> = records.into_iter().filter(|(id, _)| wanted.contains(id)).map(|(_, r)| r).collect();
    let mut files = Vec::new();
    let minima = lowest_minima(cfg, &params, &records);
    let mut summary = summary_json(cfg, &records);
    for (o, m) in &minima {
        summary["objectives"][o.as_str()]["lowest_minima"] = serde_json::json!(m);
    }
    let path = cfg.output.join("summary.json");
    write_json(&path, &summary)?;
    files.push(path);
    files.extend(figures(cfg, &params, &records)?);
    let table = table(cfg, &records);
    let path = cfg.output.join("report.md");
    write_atomic(&path, report_markdown(cfg, &records, &table, &minima, &files).as_bytes())?;
    files.push(path);
    Ok(StudyOutcome { records, unreadable, errors, files, time_s })
}

pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// Where the starts' time went, summed over every start whose record has all the timings
/// (records written before 2026-12-20 lack the Newton-system and trial-point times).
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
}

impl TimeProfile {
    /// The profile of `records` (none if no record has all the timings).
    pub fn of(records: &[&StartRecord]) -> Option<Self> {
        let mut p = Self::default();
        for r in records {
            let complete = r.stages.iter().all(|s| {
                s.time_newton_systems_s.is_some() && s.time_trial_points_s.is_some() && s.newton_steps.is_some()
            });
            if !complete || r.stages.is_empty() {
                continue;
            }
            p.starts += 1;
            for s in &r.stages {
                p.total_s += s.time_s;
                p.derivatives_s += s.time_derivatives_s;
                p.qp_s += s.time_qp_assembly_s + s.time_qp_solve_s;
                p.newton_systems_s += s.time_newton_systems_s.unwrap_or(0.0);
                p.trial_points_s += s.time_trial_points_s.unwrap_or(0.0);
                p.iterations += s.iterations;
                p.qp_solves += s.qp_solves;
                p.newton_steps += s.newton_steps.unwrap_or(0);
            }
        }
        (p.starts > 0).then_some(p)
    }

    /// The time not in a measured phase \[s\].
    pub fn other_s(&self) -> f64 {
        (self.total_s - self.derivatives_s - self.qp_s - self.newton_systems_s - self.trial_points_s).max(0.0)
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
        )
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
fn shown(records: &[StartRecord], objective: GaitObjective) -> Option<(&StartRecord, bool)> {
    best(records, objective).map(|r| (r, true)).or_else(|| {
        records
            .iter()
            .filter(|r| r.objective == objective)
            .filter_map(|r| r.stages.last().map(|s| (r, s.primal_infeasibility)))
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
        let iteration_limit = rs.iter().filter(|r| r.status == "iteration_limit").count();
        let mut failures: BTreeMap<String, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| !r.converged() && r.status != "iteration_limit") {
            *failures.entry(r.status.clone()).or_default() += 1;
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
                "converged_to_acceptable_level": rs.iter().filter(|r| r.status == "acceptable").count(),
                "failed": rs.len() - converged - iteration_limit, "failures": failures,
                "converged_plausible": rs.iter().filter(|r| r.converged() && r.plausibility.plausible).count(),
                "converged_implausible_reasons": implausible,
                "median_time_per_start_s": median(rs.iter().map(|r| r.time_s).collect()),
                "median_iterations_per_start": median(rs.iter().map(|r| r.stages.iter().map(|s| s.iterations).sum::<usize>() as f64).collect()),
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
            "acceptable_dual": solvers::SqpSettings::default().acceptable_tol_dual,
            "acceptable_iterations": solvers::SqpSettings::default().acceptable_iter,
        },
        "objectives": objectives,
    })
}

/// The five lowest distinct minima of each objective among its converged, plausible
/// starts, compared with the lowest ([`crate::gait_minima`]).
fn lowest_minima(
    cfg: &GaitStudyConfig,
    params: &Gait2dParams,
    records: &[StartRecord],
) -> Vec<(GaitObjective, Vec<crate::gait_minima::MinimumLikeness>)> {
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
            (o, crate::gait_minima::lowest_minima(&refs, 5, bw))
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
        let acceptable = rs.iter().filter(|r| r.status == "acceptable").count();
        let conv_cell = if acceptable > 0 { format!("{conv} ({acceptable} acc.)") } else { conv.to_string() };
        let lim = rs.iter().filter(|r| r.status == "iteration_limit").count();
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
                last.map_or(f64::NAN, |l| l.primal_infeasibility),
                last.and_then(|l| l.worst_constraint.as_deref()).map_or(String::new(), |w| format!(", worst {w}"))
            );
            let _ = writeln!(s, "    {:<8}: {why}", start_label(r.seed));
            *reasons.entry(r.status.clone()).or_default() += 1;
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

/// Mean ± SD of a data column over the cycle in percent (none if the file lacks it).
fn data_band(text: &str, mean_col: &str, scale: f64) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let table = DataTable::parse(text, "data").ok()?;
    let f = table.column("fraction").ok()?;
    let m = table.column(mean_col).ok()?;
    let sd = table.column(&mean_col.replace("_mean_", "_sd_")).ok()?;
    let x = f.iter().map(|v| 100.0 * v).collect();
    let lo = m.iter().zip(sd).map(|(m, s)| scale * (m - s)).collect();
    let hi = m.iter().zip(sd).map(|(m, s)| scale * (m + s)).collect();
    Some((x, lo, hi))
}

/// The cycle duration of a full-cycle trajectory (nodes at k·h, k < n, cover n·h).
fn cycle_period(t: &transcription::Trajectory) -> f64 {
    let n = t.time.len();
    t.time.last().copied().unwrap_or(1.0) * n as f64 / (n.max(2) - 1) as f64
}

fn read_trajectory(cfg: &GaitStudyConfig, r: &StartRecord) -> Option<transcription::Trajectory> {
    transcription::Trajectory::read_csv(&cfg.output.join(&r.trajectory_csv)).ok()
}

/// Stance phases of the right foot (cyclic runs above the threshold) in percent of the cycle.
fn stance_spans(t: &transcription::Trajectory, limits: &PlausibilityLimits, bw: f64) -> Vec<(f64, f64)> {
    let Some(c) = t.column("grf_y_r_N") else { return Vec::new() };
    let on = limits.stance(&t.column_values(c), bw);
    let n = on.len();
    let period = cycle_period(t);
    let pct = |k: usize| 100.0 * t.time[k.min(n - 1)] / period;
    let mut spans = Vec::new();
    let mut start = None;
    for (k, &s) in on.iter().enumerate() {
        match (s, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                spans.push((pct(s), pct(k)));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push((pct(s), 100.0));
    }
    spans
}

/// `t` with its nodes rotated so that the cycle starts where the right foot's first stance
/// phase starts (heel strike, as the measured data's cycle does), the times kept; `t`
/// itself if the foot never leaves or never touches the ground. Why: a periodic solution
/// from a random guess starts its cycle anywhere (measured: effort and metabolic best
/// solutions with right heel strike at 57 % and 66 % of their cycles), so unaligned curves
/// cannot be compared with the data or with each other. Only for plotting periodic
/// quantities: the forward position `trunk_x` is not made continuous across the seam.
fn aligned_to_heel_strike(
    t: &transcription::Trajectory,
    limits: &PlausibilityLimits,
    bw: f64,
) -> transcription::Trajectory {
    let Some(c) = t.column("grf_y_r_N") else { return t.clone() };
    let on = limits.stance(&t.column_values(c), bw);
    let n = on.len();
    let Some(k0) = (0..n).find(|&k| on[k] && !on[(k + n - 1) % n]) else { return t.clone() };
    let mut values = t.values.clone();
    values.rotate_left(k0);
    transcription::Trajectory { time: t.time.clone(), names: t.names.clone(), values }
}

/// The paper's Figure 6 for the shown start of each objective (each cycle from its right
/// heel strike, [`aligned_to_heel_strike`]), and a stick-figure animation of each.
fn figures(cfg: &GaitStudyConfig, params: &Gait2dParams, records: &[StartRecord]) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    let shown: Vec<(GaitObjective, &StartRecord, bool, transcription::Trajectory)> = cfg
        .objectives
        .iter()
        .filter_map(|&o| shown(records, o).and_then(|(r, ok)| read_trajectory(cfg, r).map(|t| (o, r, ok, t))))
        .collect();
    if shown.is_empty() {
        return Ok(files);
    }
    let bw = params.body.1 * params.gravity;
    let aligned: Vec<transcription::Trajectory> =
        shown.iter().map(|(_, _, _, t)| aligned_to_heel_strike(t, &cfg.plausibility, bw)).collect();
    let label = |o: GaitObjective, r: &StartRecord, ok: bool| {
        format!("{} ({}{})", o.as_str(), start_label(r.seed), if ok { "" } else { ", NOT converged" })
    };
    let pct = |t: &transcription::Trajectory| {
        let period = cycle_period(t);
        t.time.iter().map(|x| 100.0 * x / period).collect::<Vec<f64>>()
    };
    let col = |t: &transcription::Trajectory, name: &str| t.column(name).map(|c| t.column_values(c));
    let spans = stance_spans(&aligned[0], &cfg.plausibility, bw);
    let mut fig = Figure::new("Predicted gait (right leg) against measured data (mean ± SD)", 3);
    let deg = 180.0 / std::f64::consts::PI;
    let kinematics = [
        ("hip angle", "hip_r", "hip_flexion_r_angle_mean_rad", WINTER_WALKING_CSV, deg, "angle [deg]"),
        ("knee angle", "knee_r", "knee_angle_r_angle_mean_rad", WINTER_WALKING_CSV, deg, "angle [deg]"),
        ("ankle angle", "ankle_r", "ankle_angle_r_angle_mean_rad", WINTER_WALKING_CSV, deg, "angle [deg]"),
        ("hip moment", "moment_hip_r_Nm", "hip_flexion_r_moment_mean_Nm", DORSCHKY_WALKING_CSV, 1.0, "moment [N m]"),
        ("knee moment", "moment_knee_r_Nm", "knee_angle_r_moment_mean_Nm", DORSCHKY_WALKING_CSV, 1.0, "moment [N m]"),
        (
            "ankle moment",
            "moment_ankle_r_Nm",
            "ankle_angle_r_moment_mean_Nm",
            DORSCHKY_WALKING_CSV,
            1.0,
            "moment [N m]",
        ),
        ("horizontal GRF", "grf_x_r_N", "GRF_x_r_GRF_mean_BW", WINTER_WALKING_CSV, 1.0, "force [BW]"),
        ("vertical GRF", "grf_y_r_N", "GRF_y_r_GRF_mean_BW", WINTER_WALKING_CSV, 1.0, "force [BW]"),
    ];
    for (title, sim_col, data_col, data, scale, unit) in kinematics {
        let mut p = Panel::new(title, "gait cycle [%]", unit);
        p.spans = spans.clone();
        if let Some((x, lo, hi)) = data_band(data, data_col, scale) {
            p = p.band(Band { label: "measured".into(), x, lower: lo, upper: hi });
        }
        let sim_scale = if sim_col.starts_with("grf") {
            1.0 / bw
        } else if unit.starts_with("angle") {
            deg
        } else {
            1.0
        };
        for (k, ((o, r, ok, _), t)) in shown.iter().zip(&aligned).enumerate() {
            if let Some(v) = col(t, sim_col) {
                p = p.line(Series::new(label(*o, r, *ok), pct(t), v.iter().map(|x| x * sim_scale).collect(), k));
            }
        }
        fig = fig.panel(p);
    }
    files.extend(fig.save(&cfg.output.join("gait_kinematics_kinetics.svg"))?);
    // muscle forces and activations of the 8 right-leg muscles
    let mut fig = Figure::new("Right-leg muscle forces and activations", 4);
    for m in params.muscles.iter().take(8) {
        for (what, prefix, unit) in [("force", "force_", "force [N]"), ("activation", "a_", "[-]")] {
            let name = if prefix == "a_" { format!("a_{}", m.hill.name) } else { format!("force_{}_N", m.hill.name) };
            let mut p = Panel::new(format!("{} {what}", m.hill.name.trim_end_matches("_r")), "gait cycle [%]", unit);
            p.spans = spans.clone();
            for (k, ((o, r, ok, _), t)) in shown.iter().zip(&aligned).enumerate() {
                if let Some(v) = col(t, &name) {
                    p = p.line(Series::new(label(*o, r, *ok), pct(t), v, k));
                }
            }
            fig = fig.panel(p);
        }
    }
    files.extend(fig.save(&cfg.output.join("gait_muscles.svg"))?);
    let model = Gait2d::new(params.clone());
    for ((o, r, ok, t), cycle) in shown.iter().zip(&aligned) {
        let path = cfg.output.join(format!("stick_{}.svg", o.as_str()));
        write_atomic(&path, stick_animation(&model, t, &label(*o, r, *ok)).as_bytes())?;
        files.push(path);
        let strip = stick_strip(&model, cycle, &label(*o, r, *ok));
        files.extend(crate::render::write_svg_and_png(
            &cfg.output.join(format!("stick_strip_{}.svg", o.as_str())),
            &strip,
        )?);
    }
    Ok(files)
}

/// Poses of a stick figure in points of [`Gait2d::stick_points`] at every row of `t`.
fn stick_frames(model: &Gait2d, t: &transcription::Trajectory) -> Vec<Vec<[f64; 2]>> {
    let q_cols: Vec<Option<usize>> =
        ["trunk_x", "trunk_y", "trunk_angle", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
            .iter()
            .map(|n| t.column(n))
            .collect();
    t.values
        .iter()
        .map(|row| {
            let q: Vec<f64> = q_cols.iter().map(|c| c.map_or(0.0, |c| row[c])).collect();
            model.stick_points(&q)
        })
        .collect()
}

/// The stick figure's segments: trunk, right leg (red), left leg (blue), as chains of
/// [`Gait2d::stick_points`] indices (0 trunk COM, 1 hip, 2 knee r, 3 ankle r, 4 heel r, 5
/// toe r, 6 knee l, 7 ankle l, 8 heel l, 9 toe l, 10 shoulder).
const STICK_CHAINS: [(&[usize], &str); 3] =
    [(&[10, 1], "#333"), (&[1, 2, 3, 4, 5, 3], "#d62728"), (&[1, 6, 7, 8, 9, 7], "#1f77b4")];

/// One pose as SVG polylines, `map` taking model coordinates \[m\] to the page.
fn stick_polylines(out: &mut String, pose: &[[f64; 2]], map: &dyn Fn(&[f64; 2]) -> (f64, f64)) {
    for (chain, color) in STICK_CHAINS {
        let pts: Vec<String> = chain.iter().map(|&i| map(&pose[i])).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = write!(
            out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"4\" stroke-linejoin=\"round\"/>",
            pts.join(" ")
        );
    }
}

/// A static strip of stick figures over one cycle (from the right heel strike when `t` is
/// aligned), each pose moved back by its hip's forward travel and set at even spacing, so
/// that the poses do not overlap: what the animation shows, on one page and in a PNG.
pub fn stick_strip(model: &Gait2d, t: &transcription::Trajectory, title: &str) -> String {
    const POSES: usize = 10;
    let frames = stick_frames(model, t);
    let n = frames.len();
    let period = cycle_period(t);
    // 150 px per metre; poses 0.9 m apart (a leg reaches ~0.45 m either side of the hip)
    let (s, spacing, h) = (150.0, 0.9, 360.0);
    let w = POSES as f64 * spacing * s + 40.0;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h}\" viewBox=\"0 0 {w:.0} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"20\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">{title}: one gait cycle ({period:.2} s) from the right heel strike, every {:.0} % (right leg red, left leg blue)</text>\n<line x1=\"0\" y1=\"{}\" x2=\"{w:.0}\" y2=\"{}\" stroke=\"#555\" stroke-width=\"2\"/>\n",
        100.0 / POSES as f64,
        h - 30.0,
        h - 30.0
    );
    if n == 0 {
        out.push_str("</svg>\n");
        return out;
    }
    for j in 0..POSES {
        let k = (j * n) / POSES;
        let f = &frames[k];
        let ox = 20.0 + (j as f64 + 0.5) * spacing * s - f[1][0] * s;
        let map = |p: &[f64; 2]| (ox + p[0] * s, h - 30.0 - p[1] * s);
        stick_polylines(&mut out, f, &map);
        let _ = writeln!(
            out,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"12\">{:.0} %</text>",
            ox + f[1][0] * s,
            h - 10.0,
            100.0 * t.time[k] / period
        );
    }
    out.push_str("</svg>\n");
    out
}

/// An animated SVG stick figure (SMIL, loops over the cycle; opens in any browser).
pub fn stick_animation(model: &Gait2d, t: &transcription::Trajectory, title: &str) -> String {
    let frames = stick_frames(model, t);
    let n = frames.len().max(1);
    let period = cycle_period(t);
    let (xmin, xmax) =
        frames.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (w, h, s): (f64, f64, f64) = (900.0, 420.0, 220.0);
    let ox = 40.0 - xmin * s;
    let map = |p: &[f64; 2]| (ox + p[0] * s, h - 40.0 - p[1] * s);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{h}\" viewBox=\"0 0 {} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"20\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">{title}: one gait cycle, {period:.2} s, looping (right leg red, left leg blue)</text>\n<line x1=\"0\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#555\" stroke-width=\"2\"/>\n",
        w.max(ox + xmax * s + 40.0),
        w.max(ox + xmax * s + 40.0),
        h - 40.0,
        w.max(ox + xmax * s + 40.0),
        h - 40.0
    );
    for (k, f) in frames.iter().enumerate() {
        let values: Vec<&str> = (0..n).map(|j| if j == k { "visible" } else { "hidden" }).collect();
        let _ = write!(out, "<g visibility=\"{}\">", if k == 0 { "visible" } else { "hidden" });
        stick_polylines(&mut out, f, &map);
        let _ = writeln!(
            out,
            "<animate attributeName=\"visibility\" values=\"{}\" dur=\"{period:.3}s\" calcMode=\"discrete\" repeatCount=\"indefinite\"/></g>",
            values.join(";")
        );
    }
    out.push_str("</svg>\n");
    out
}

/// The one-page report: the table and links to every figure and file.
fn report_markdown(
    cfg: &GaitStudyConfig,
    records: &[StartRecord],
    table: &str,
    minima: &[(GaitObjective, Vec<crate::gait_minima::MinimumLikeness>)],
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
            let _ = writeln!(s, "{}", crate::gait_minima::markdown(o.as_str(), m));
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
            r.stages.iter().map(|s| s.iterations).sum::<usize>(),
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
            (s.time_newton_systems_s, s.time_trial_points_s, s.newton_steps) = (Some(4.0), Some(1.5), Some(90));
        }
        let p = TimeProfile::of(&[&old, &new, &new]).expect("two records have every timing");
        assert_eq!((p.starts, p.iterations, p.qp_solves, p.newton_steps), (2, 300, 448, 180));
        assert!((p.total_s - 60.0).abs() < 1e-12 && (p.qp_s - 21.0).abs() < 1e-12);
        assert!((p.other_s() - 2.0 * (30.0 - 13.0 - 10.5 - 4.0 - 1.5)).abs() < 1e-12);
        assert!(p.line().contains("time over 2 starts: derivatives 43 %"), "{}", p.line());
    }

    /// The figures' cycles start at the right heel strike; a foot that never lands leaves
    /// the trajectory as it is.
    #[test]
    fn a_cycle_is_plotted_from_the_right_heel_strike() {
        let bw = 700.0;
        // stance on nodes 7..=10 of 12 (and the wrap-around node 11 in flight)
        let grf: Vec<f64> = (0..12).map(|k| if (7..=10).contains(&k) { 1.2 * bw } else { 0.0 }).collect();
        let t = transcription::Trajectory {
            time: (0..12).map(|k| 0.1 * k as f64).collect(),
            names: vec!["hip_r".into(), "grf_y_r_N".into()],
            values: (0..12).map(|k| vec![k as f64, grf[k]]).collect(),
        };
        let limits = PlausibilityLimits::default();
        let a = aligned_to_heel_strike(&t, &limits, bw);
        assert_eq!(a.time, t.time);
        assert_eq!(a.column_values(0), [7.0, 8.0, 9.0, 10.0, 11.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(stance_spans(&a, &limits, bw).first().map(|s| s.0), Some(0.0));
        let mut flight = t.clone();
        flight.values.iter_mut().for_each(|r| r[1] = 0.0);
        assert_eq!(aligned_to_heel_strike(&flight, &limits, bw).values, flight.values);
    }
}
