//! Study C: does the continuous energy model agree with the original? Virtual subjects
//! (height, mass and every muscle parameter drawn around their nominal values) walk and
//! run at four speeds; each gait is solved with muscular effort plus tracking of measured
//! gait data, the speed imposed by the periodicity and the duration free
//! (`studies.md` §4). The cost of transport of every solution under the continuous and the
//! original model is then compared with a repeated-measures correlation
//! ([`crate::stats::rm_corr`]).
//!
//! The problems are those of the gait study ([`crate::gait::build_with`]: the half cycle,
//! mirror periodicity, bounds, homotopy stages) with a different objective:
//!
//! J = W_effort · mean over nodes of Σ_j a_j² + mean over nodes and tracked signals of
//! ((y − ȳ)/σ)²,
//!
//! where the tracked signals are the hip, knee and ankle angles and the horizontal and
//! vertical ground reaction forces (in body weights) of both legs, the left leg tracking
//! the right leg's data half a cycle later (the data files of the running condition have
//! the right leg only). Node k of the half cycle sits at the fraction k/(2N) of the
//! measured cycle whatever the duration, so the tracking does not depend on T.
//!
//! Where the solves start: a reference subject (the distribution's mean height and mass,
//! nominal muscles) is solved first from the data, its faster speeds from its slower
//! solutions; then each subject at each condition starts from the reference's solution
//! there ([`reference_guess`]), one batch job per simulation. The subjects differ by a few
//! per cent, so these starts are close, and all subjects start alike.

use crate::batch::{read_record, read_records, run_batch_redoing, write_atomic, JobProgress, Shard};
use crate::gait::{
    cycle_fraction, cycle_interpolation, data_guess, evaluate, solve_stages, DataTable, GaitData, GaitProblemConfig,
    GaitStage, Plausibility, PlausibilityLimits, StageOutcome, REPORTED_MODELS, WINTER_WALKING_CSV,
};
use crate::gait_study::median;
use crate::output::{ensure_dir, write_json, VERSION};
use crate::plot::{Figure, Marker, Panel, Series};
use crate::stats::{rm_corr, rms_difference};
use crate::subjects::{write_subjects, Subject, SubjectDistribution};
use ad::Scalar;
use models::gait2d::{Gait2d, Gait2dParams};
use serde::{Deserialize, Serialize};
use solvers::Observer;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use transcription::NodeGoal;

/// Running data of Dorschky et al. (2019), participant 1, 3.47 m/s (right leg).
pub const P01_RUNNING_CSV: &str = include_str!("../../data/dorschky2019_P01_running.csv");

/// Walking or running: which data are tracked and whether flight phases are plausible.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum GaitKind {
    /// Tracks `winter_normal_walking.csv`; no flight phase allowed.
    Walking,
    /// Tracks `dorschky2019_P01_running.csv`; flight phases allowed.
    Running,
}

impl GaitKind {
    /// The name used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Walking => "walking",
            Self::Running => "running",
        }
    }
    /// The tracked data file (name, text).
    pub fn data(self) -> (&'static str, &'static str) {
        match self {
            Self::Walking => ("winter_normal_walking.csv", WINTER_WALKING_CSV),
            Self::Running => ("dorschky2019_P01_running.csv", P01_RUNNING_CSV),
        }
    }
}

/// One gait condition: a kind, a speed and the initial cycle duration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// Walking or running.
    pub gait: GaitKind,
    /// Speed imposed by the periodicity \[m/s\].
    pub speed_m_per_s: f64,
    /// Initial guess of the cycle duration \[s\] (the duration is a variable).
    pub cycle_duration_s: f64,
}

impl Condition {
    /// File-name label, e.g. `walking_1.30`.
    pub fn label(&self) -> String {
        format!("{}_{:.2}", self.gait.as_str(), self.speed_m_per_s)
    }
}

/// The measured means and SDs a tracking goal follows, as periodic functions of the cycle
/// fraction: right hip, knee and ankle angle \[rad\] and GRF x, y \[body weights\].
#[derive(Clone, Debug)]
pub struct TrackingData {
    fraction: Vec<f64>,
    mean: Vec<[f64; 5]>,
    sd: Vec<[f64; 5]>,
}

/// Columns of the tracked signals in the data files.
const TRACKED: [&str; 5] = [
    "hip_flexion_r_angle_mean_rad",
    "knee_angle_r_angle_mean_rad",
    "ankle_angle_r_angle_mean_rad",
    "GRF_x_r_GRF_mean_BW",
    "GRF_y_r_GRF_mean_BW",
];

impl TrackingData {
    /// Parse a data file and floor its SDs (angles at `angle_sd_floor_rad`, forces at
    /// `grf_sd_floor_bw`: where the measured SD is zero, e.g. in flight, the term would
    /// otherwise be infinite).
    ///
    /// # Errors
    /// A missing column, a value that is not a number, a bad fraction column or a
    /// non-positive floor, naming the file.
    pub fn parse(text: &str, file: &str, angle_sd_floor_rad: f64, grf_sd_floor_bw: f64) -> Result<Self, String> {
        if !(angle_sd_floor_rad > 0.0 && grf_sd_floor_bw > 0.0) {
            return Err(format!("{file}: the SD floors must be positive"));
        }
        let table = DataTable::parse(text, file)?;
        let fraction = cycle_fraction(&table)?;
        let means: Vec<&[f64]> = TRACKED.iter().map(|c| table.column(c)).collect::<Result<_, _>>()?;
        let sds: Vec<&[f64]> =
            TRACKED.iter().map(|c| table.column(&c.replace("_mean_", "_sd_"))).collect::<Result<_, _>>()?;
        let n = fraction.len();
        let mean = (0..n).map(|k| std::array::from_fn(|j| means[j][k])).collect();
        let sd = (0..n)
            .map(|k| std::array::from_fn(|j| sds[j][k].max(if j < 3 { angle_sd_floor_rad } else { grf_sd_floor_bw })))
            .collect();
        Ok(Self { fraction, mean, sd })
    }

    /// Means and SDs at the cycle fraction `f` (period 1, linear interpolation).
    pub fn at(&self, f: f64) -> ([f64; 5], [f64; 5]) {
        let (i, j, w) = cycle_interpolation(&self.fraction, f);
        let lerp = |a: &[f64; 5], b: &[f64; 5]| std::array::from_fn(|c| (1.0 - w) * a[c] + w * b[c]);
        (lerp(&self.mean[i], &self.mean[j]), lerp(&self.sd[i], &self.sd[j]))
    }
}

/// Horizontal and vertical ground reaction force on each foot \[N\] at the state `x`
/// (right foot first), for any scalar type.
pub fn foot_grf<D: Scalar>(model: &Gait2d, x: &[D]) -> [[D; 2]; 2] {
    let zero = [D::cst(0.0); 9];
    let kin = model.kinematics(&x[..9], &x[9..18], &zero);
    let points = model.contact_points(&kin);
    let mut grf = [[D::cst(0.0); 2]; 2];
    for (i, (pos, vel)) in points.iter().enumerate() {
        let f = model.params.contact.force(pos[1], vel[0], vel[1]);
        grf[i / 2][0] += f[0];
        grf[i / 2][1] += f[1];
    }
    grf
}

/// The tracking term at a node: mean over the ten tracked signals of ((y − ȳ)/σ)².
/// Node k of N sits at the cycle fraction k/(2N); the left leg follows the data half a
/// cycle later.
pub struct TrackingGoal {
    data: Arc<TrackingData>,
}

impl TrackingGoal {
    /// Track `data`.
    pub fn new(data: TrackingData) -> Self {
        Self { data: Arc::new(data) }
    }
}

impl NodeGoal<Gait2d> for TrackingGoal {
    fn name(&self) -> &str {
        "tracking"
    }
    fn value<D: Scalar>(&self, model: &Gait2d, node: usize, nodes: usize, x: &[D], _u: &[D]) -> D {
        let f = node as f64 / (2 * nodes) as f64;
        let bw = model.params.body.1 * model.params.gravity;
        let grf = foot_grf(model, x);
        let mut sum = D::cst(0.0);
        for (side, shift) in [(0usize, 0.0), (1, 0.5)] {
            let (mean, sd) = self.data.at(f + shift);
            let sim = [x[3 + 3 * side], x[4 + 3 * side], x[5 + 3 * side], grf[side][0] / bw, grf[side][1] / bw];
            for c in 0..5 {
                let z = (sim[c] - mean[c]) / sd[c];
                sum += z * z;
            }
        }
        sum / 10.0
    }
}

/// Muscular effort Σ_j a_j² at a node.
pub struct NodeEffort;

impl NodeGoal<Gait2d> for NodeEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn value<D: Scalar>(&self, _: &Gait2d, _: usize, _: usize, x: &[D], _u: &[D]) -> D {
        (34..50).fold(D::cst(0.0), |s, i| s + x[i] * x[i])
    }
}

/// The objective weights and tracking details.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingSettings {
    /// Weight of the mean effort against the mean squared tracking z-score.
    pub effort_weight: f64,
    /// Smallest SD of a tracked angle \[deg\] (`csu-hmc/optim2d`'s floor: 2°).
    pub angle_sd_floor_deg: f64,
    /// Smallest SD of a tracked force \[body weights\] (optim2d: 0.02).
    pub grf_sd_floor_bw: f64,
}

impl Default for TrackingSettings {
    fn default() -> Self {
        Self { effort_weight: 1.0, angle_sd_floor_deg: 2.0, grf_sd_floor_bw: 0.02 }
    }
}

/// A checkpoint of [`CorrelationConfig::give_up`]: at `iteration`, a solve must have had a
/// constraint violation (max norm) of at most `violation` within its last 50 iterations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GiveUp {
    /// SQP iteration of the check.
    pub iteration: usize,
    /// Largest violation that goes on.
    pub violation: f64,
}

/// Every setting of the study (TOML config; the command line overrides it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CorrelationConfig {
    /// The virtual subjects.
    pub subjects: SubjectDistribution,
    /// The gait conditions solved for every subject.
    pub conditions: Vec<Condition>,
    /// The cycle duration may range over these factors of each condition's initial one
    /// (`[1, 1]`: fixed at the initial duration).
    pub duration_range: [f64; 2],
    /// Objective weights and SD floors.
    pub tracking: TrackingSettings,
    /// The model compared with CONT18: UMB10, the canonical original (Umberger 2010, as
    /// in OpenSim; `metabolics.md` §2.10). The summary also correlates CONT18 with every
    /// other model, KDB18 (the authors' discontinuous code, with threshold recruitment)
    /// among them.
    pub original_model: String,
    /// Problem and solver settings shared by all simulations (speed, duration and its
    /// bounds are set per condition).
    pub problem: GaitProblemConfig,
    /// Plausibility thresholds (flight phases are allowed for running only).
    pub plausibility: PlausibilityLimits,
    /// Deepest contact-point penetration accepted in running \[m\] (30 mm). Running loads
    /// one contact point with up to ~2.5 body weights, which the contact stiffness of
    /// 1e5 N/m carries at ~18 mm for a 74 kg subject; measured: converged running gaits of
    /// subject 3 (3.6 and 4.3 m/s, peak vertical force ~2.4 BW) reach 20.5 and 22.5 mm,
    /// the walking limit being 20 mm. Deeper is still a contact exploit.
    pub running_max_penetration_m: f64,
    /// Start every subject from the reference subject's converged solution of the same
    /// gait nearest in speed (mean height and mass, nominal muscles; solved first from the
    /// data, its faster speeds continued from its slower ones) instead of from the data. Measured (walking
    /// 1.3 m/s, 30 nodes): subject 1 from the reference in 119 iterations and 126 s, to
    /// the same minimum (objective 0.4653) as from the data in 181 iterations.
    pub reference_start: bool,
    /// Iteration limit of a solve from the reference's solution, at most `problem`'s
    /// `max_iter_per_stage` (0: that one). Measured: from the reference, converged subjects took 82–275
    /// iterations; the one that did not (subject 20, running 4.3 m/s) ended at the limit of
    /// 1000 after 32 min at an objective of 60.8 (subject 1: 7.86).
    pub reference_start_max_iter: usize,
    /// Iteration limit of the reference subject's own solves, which replaces `problem`'s
    /// `max_iter_per_stage` for them (0: that one). Not part of the settings a folder is
    /// tied to: it decides how long the one reference is tried, and a reference solution
    /// that converged is a solution of the same problem whatever the limit. Measured
    /// (2026-12-20, from the data, no give-up): the reference's running at 3.6 m/s
    /// converged in 1103 iterations (at 1000 it had a violation of ~1e-2 and a falling
    /// objective), 4.3 m/s from it in 303; walking 1.3 m/s in 824.
    pub reference_max_iter: usize,
    /// Solve a subject again from the data when its solve from the reference's solution
    /// does not converge (the record lists the earlier attempt).
    pub retry_from_data: bool,
    /// Steps of the subject continuation that follows a failed start from the reference's
    /// solution, before the start from the data: the subject solved at k/steps of the way
    /// from the reference subject for k = 1, …, steps ([`Subject::toward`]), each step from
    /// the solution of the one before. 0 or 1: none. It chooses how a failed simulation is
    /// solved again, not the problem, so an output folder is not tied to it; a run also
    /// gives the continuation to the failed simulations on disk that have not had one.
    pub subject_continuation_steps: usize,
    /// Checkpoints at which a solve is given up (status `interrupted`, the reason in its
    /// stage's message) when the smallest constraint violation (max norm) of its last 50
    /// iterations is still above the checkpoint's: it goes on to the next start. Default: above 1 by
    /// iteration 150 or above 0.1 by iteration 300. Measured on the full run's first 24
    /// simulations (progress lines of every attempt): every attempt that converged was
    /// below 0.37 at iteration 150 and below 0.012 at 300; 11 of the 15 that ended at
    /// their iteration limit (500 from the reference, 1000 from the data, 10–60 min each)
    /// were above 1 at 150 and 13 above 0.15 at 300. Empty: never. The reference subject's
    /// solves are never given up (every subject starts from them).
    pub give_up: Vec<GiveUp>,
    /// Solve again from the data the simulations on disk that started from the
    /// reference's solution and did not converge to a plausible gait, unless already
    /// retried (records of a run before `retry_from_data` existed).
    #[serde(skip)]
    pub retry_failed: bool,
    /// Simulations solved at once (0: one per core).
    pub threads: usize,
    /// Output folder.
    pub output: PathBuf,
}

impl Default for CorrelationConfig {
    fn default() -> Self {
        let cond = |gait, speed_m_per_s, cycle_duration_s| Condition { gait, speed_m_per_s, cycle_duration_s };
        Self {
            subjects: SubjectDistribution::default(),
            conditions: vec![
                cond(GaitKind::Walking, 1.3, 1.14),
                cond(GaitKind::Walking, 1.8, 1.0),
                cond(GaitKind::Running, 3.6, 0.73),
                cond(GaitKind::Running, 4.3, 0.70),
            ],
            duration_range: [0.7, 1.4],
            tracking: TrackingSettings::default(),
            original_model: "UMB10".into(),
            problem: GaitProblemConfig {
                stages: vec![GaitStage::new(1e-3, 0.0)],
                max_iter_per_stage: 1000,
                // the hip's band follows v·t at the initial duration; a free duration
                // moves the hip up to (1.4 − 1)·v·T/2 ≈ 0.6 m from it at 4.3 m/s;
                // activations down to −0.5, as in the records of the run in progress
                // when the gait study's default became −0.01 (the tracking goal gives
                // negative activations no reward through an energy model)
                bounds: crate::gait::GaitBounds { hip_x_band_m: 1.0, activation: [-0.5, 1.0], ..Default::default() },
                ..Default::default()
            },
            // A tracked swing foot brushes the ground: the measured swing GRF is 0 with an SD
            // floored at 0.02 BW, so 0.01–0.02 BW of toe contact costs little. Measured
            // (subject 1, walking 1.3 m/s, 30 nodes): a clean stance of 60 % of the cycle,
            // and 0.01–0.02 BW during late swing, which a threshold of 0.02 BW counted as a
            // second stance phase; the gait study's default of 0.05 BW does not.
            plausibility: PlausibilityLimits::default(),
            running_max_penetration_m: 0.03,
            reference_start: true,
            reference_start_max_iter: 500,
            reference_max_iter: 3000,
            retry_from_data: true,
            subject_continuation_steps: 3,
            give_up: vec![GiveUp { iteration: 150, violation: 1.0 }, GiveUp { iteration: 300, violation: 0.1 }],
            retry_failed: false,
            threads: 0,
            output: PathBuf::from("results/correlation"),
        }
    }
}

impl CorrelationConfig {
    /// The settings a simulation's record depends on, which an output folder is tied to
    /// ([`crate::batch::claim_settings`]): not the number of subjects (subject k is the
    /// same draw for any count), the model compared, threads, output or `retry_failed`,
    /// which choose what runs or what the summary shows.
    pub fn record_settings(&self) -> serde_json::Value {
        let mut subjects = serde_json::json!(self.subjects);
        if let Some(o) = subjects.as_object_mut() {
            o.remove("subjects");
        }
        serde_json::json!({
            "subjects": subjects,
            "conditions": self.conditions,
            "duration_range": self.duration_range,
            "tracking": self.tracking,
            "problem": self.problem,
            "plausibility": self.plausibility,
            "running_max_penetration_m": self.running_max_penetration_m,
            "reference_start": self.reference_start,
            "reference_start_max_iter": self.reference_start_max_iter,
            "retry_from_data": self.retry_from_data,
            "give_up": self.give_up,
        })
    }

    /// Parse a TOML config (unknown keys are errors).
    ///
    /// # Errors
    /// The TOML error with the file named.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| format!("config {file}: {e}"))
    }

    /// Check every setting.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), String> {
        self.subjects.validate()?;
        if self.conditions.is_empty() {
            return Err("conditions: at least one is needed".into());
        }
        let [lo, hi] = self.duration_range;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= 1.0 && 1.0 <= hi) {
            return Err(format!("duration_range must be [lo, hi] with 0 < lo ≤ 1 ≤ hi, got [{lo}, {hi}]"));
        }
        for (k, c) in self.conditions.iter().enumerate() {
            self.problem_for(c).validate().map_err(|e| format!("conditions[{k}] ({}): {e}", c.label()))?;
        }
        let t = &self.tracking;
        if !(t.effort_weight.is_finite() && t.effort_weight >= 0.0) {
            return Err(format!("tracking.effort_weight must be ≥ 0, got {}", t.effort_weight));
        }
        if !(t.angle_sd_floor_deg > 0.0 && t.grf_sd_floor_bw > 0.0) {
            return Err("tracking: the SD floors must be positive".into());
        }
        self.plausibility.validate()?;
        if !(self.running_max_penetration_m.is_finite() && self.running_max_penetration_m > 0.0) {
            return Err(format!("running_max_penetration_m must be positive, got {}", self.running_max_penetration_m));
        }
        models::metabolics::AnyEnergyModel::from_name(&self.original_model, 1e-3)
            .map_err(|e| format!("original_model: {e}"))?;
        for (k, g) in self.give_up.iter().enumerate() {
            if g.iteration == 0 || !(g.violation.is_finite() && g.violation > 0.0) {
                return Err(format!(
                    "give_up[{k}]: iteration must be positive and violation a positive number, got iteration {} and violation {}",
                    g.iteration, g.violation
                ));
            }
        }
        Ok(())
    }

    /// The gait problem of a condition: its speed, initial duration and duration bounds.
    pub fn problem_for(&self, c: &Condition) -> GaitProblemConfig {
        let [lo, hi] = self.duration_range;
        GaitProblemConfig {
            speed_m_per_s: c.speed_m_per_s,
            cycle_duration_s: c.cycle_duration_s,
            cycle_duration_bounds_s: (lo < hi).then_some([lo * c.cycle_duration_s, hi * c.cycle_duration_s]),
            ..self.problem.clone()
        }
    }

    /// Plausibility thresholds of a condition.
    pub fn limits_for(&self, c: &Condition) -> PlausibilityLimits {
        match c.gait {
            GaitKind::Walking => self.plausibility,
            GaitKind::Running => PlausibilityLimits {
                allow_flight: true,
                max_penetration_m: self.running_max_penetration_m,
                ..self.plausibility
            },
        }
    }
}

/// The tracking data of a condition's gait kind.
///
/// # Errors
/// A data file that does not parse.
pub fn tracking_data(kind: GaitKind, t: &TrackingSettings) -> Result<TrackingData, String> {
    let (file, text) = kind.data();
    TrackingData::parse(text, file, t.angle_sd_floor_deg.to_radians(), t.grf_sd_floor_bw)
}

/// The initial guess of a condition: the data's joint angles at each node's cycle
/// fraction (see [`crate::gait::data_guess`]).
///
/// # Errors
/// A data file that does not parse.
pub fn guess_data(kind: GaitKind) -> Result<GaitData, String> {
    let (file, text) = kind.data();
    GaitData::parse(text, file)
}

/// The tracking problem of one stage for a subject and condition.
///
/// # Errors
/// Invalid settings or a problem that cannot be built.
pub fn build_tracking(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    stage: &GaitStage,
) -> Result<transcription::Transcription<Gait2d>, String> {
    let problem = cfg.problem_for(condition);
    let data = tracking_data(condition.gait, &cfg.tracking)?;
    let n = problem.nodes as f64;
    let w = cfg.tracking.effort_weight;
    crate::gait::build_with(&problem, &subject.params, stage, &mut |p| {
        p.add_node_goal(TrackingGoal::new(data.clone()), 1.0 / n);
        if w > 0.0 {
            p.add_node_goal(NodeEffort, w / n);
        }
        Ok(())
    })
}

/// The record of one simulation, `runs/s<NN>_<condition>.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunRecord {
    /// Subject number (1-based).
    pub subject: usize,
    /// Walking or running.
    pub gait: GaitKind,
    /// Imposed speed \[m/s\].
    pub speed_m_per_s: f64,
    /// Status of the last stage (`converged`, `acceptable`, `iteration_limit`, …).
    pub status: String,
    /// Where the solve started: the data file, or the solution at a slower speed.
    pub initial_guess: String,
    /// Each stage.
    pub stages: Vec<StageOutcome>,
    /// Wall time \[s\], earlier attempts included.
    pub time_s: f64,
    /// Objective value.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub objective_value: f64,
    /// The objective's terms (tracking, effort).
    pub objective_terms: BTreeMap<String, f64>,
    /// The solved cycle duration \[s\].
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub cycle_duration_s: f64,
    /// Metabolic rate [W/kg] under each energy model.
    pub metabolic_rate_w_per_kg: BTreeMap<String, f64>,
    /// Cost of transport [J/kg/m] under each energy model.
    pub cost_of_transport_j_per_kg_m: BTreeMap<String, f64>,
    /// The plausibility check (flight allowed for running).
    pub plausibility: Plausibility,
    /// Energy models that could not be evaluated, with the reason.
    pub energy_model_errors: BTreeMap<String, String>,
    /// The full-cycle trajectory, relative to the output folder.
    pub trajectory_csv: String,
    /// The NLP solution: the reference subject's start the other subjects, a subject's
    /// start its own speeds that failed from the reference and from the data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub solution: Vec<f64>,
    /// Solves of this simulation that did not converge before the one recorded (a start
    /// from the reference's solution, then one from the data); `time_s` includes them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub earlier_attempts: Vec<Attempt>,
}

/// A solve that did not converge and was followed by another from a different start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Where it started.
    pub initial_guess: String,
    /// Its final status.
    pub status: String,
    /// SQP iterations over its stages.
    pub iterations: usize,
    /// Its final objective value.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub objective_value: f64,
    /// Its final constraint violation.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub primal_infeasibility: f64,
    /// Its own wall time \[s\], without the attempts before it.
    #[serde(deserialize_with = "crate::output::f64_or_nan")]
    pub time_s: f64,
}

impl Attempt {
    /// The attempt a record describes.
    pub fn of(r: &RunRecord) -> Self {
        Attempt {
            initial_guess: r.initial_guess.clone(),
            status: r.status.clone(),
            iterations: r.stages.iter().map(|s| s.iterations).sum(),
            objective_value: r.objective_value,
            primal_infeasibility: r.stages.last().map_or(f64::NAN, |s| s.primal_infeasibility),
            // its own time: a record's time includes its earlier attempts'
            time_s: r.time_s - r.earlier_attempts.iter().map(|a| a.time_s).sum::<f64>(),
        }
    }
}

impl RunRecord {
    /// This record as the solve that followed `first`: `first` and its own earlier
    /// attempts listed, their time added.
    pub fn after(mut self, first: &RunRecord) -> Self {
        self.time_s += first.time_s;
        let mut earlier = first.earlier_attempts.clone();
        earlier.push(Attempt::of(first));
        earlier.append(&mut self.earlier_attempts);
        self.earlier_attempts = earlier;
        self
    }

    /// Converged (to the tolerances or the acceptable level).
    pub fn converged(&self) -> bool {
        self.status == "converged" || self.status == "acceptable"
    }
    /// Converged and plausible: the simulations the correlation uses.
    pub fn included(&self) -> bool {
        self.converged() && self.plausibility.plausible
    }
}

fn run_id(subject: usize, c: &Condition) -> String {
    format!("s{subject:02}_{}", c.label())
}

fn group_id(subject: usize, gait: GaitKind) -> String {
    format!("s{subject:02}_{}", gait.as_str())
}

/// The record of one batch job: one subject's conditions of one gait kind, solved in
/// order of speed (`runs/s<NN>_<gait>.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GroupRecord {
    /// Subject number.
    pub subject: usize,
    /// Walking or running.
    pub gait: GaitKind,
    /// One record per speed, slowest first.
    pub runs: Vec<RunRecord>,
}

/// Shows which speed of a job is being solved, and gives the solve up at a
/// [`GiveUp`] checkpoint it misses (the reason goes to `gave_up`).
struct RunProgress<'a> {
    progress: &'a JobProgress,
    label: String,
    give_up: &'a [GiveUp],
    /// (iteration, violation) of this stage's last [`GIVE_UP_WINDOW`] iterations.
    recent: Vec<(usize, f64)>,
    gave_up: &'a std::cell::RefCell<Option<String>>,
}

impl Observer for RunProgress<'_> {
    fn on_iter(&mut self, i: &solvers::IterInfo) -> std::ops::ControlFlow<()> {
        self.progress.set(&format!(
            "{}, iteration {}, objective {:.4e}, infeasibility {:.1e}, {:.0} s",
            self.label, i.iter, i.objective, i.primal_inf, i.time
        ));
        self.recent.retain(|(k, _)| k + GIVE_UP_WINDOW > i.iter);
        self.recent.push((i.iter, i.primal_inf));
        let recent = self.recent.iter().fold(f64::INFINITY, |m, &(_, v)| m.min(v));
        match missed_checkpoint(self.give_up, i.iter, recent) {
            Some(reason) => {
                *self.gave_up.borrow_mut() = Some(reason);
                std::ops::ControlFlow::Break(())
            }
            None => std::ops::ControlFlow::Continue(()),
        }
    }
}

/// A [`GiveUp`] checkpoint compares the smallest violation of the last this many
/// iterations: near convergence the violation can jump for a few iterations (measured:
/// 1.3e-5 at iteration 150, 0.33 at 170, converged at 181), and a solve that was nearly
/// feasible once and has diverged since must not pass on that (measured: 0.075 at
/// iteration 62, 21 from iteration 95 on).
const GIVE_UP_WINDOW: usize = 50;

/// Why a solve at `iter` whose smallest violation over the last [`GIVE_UP_WINDOW`]
/// iterations is `recent` misses a checkpoint (`None`: it goes on).
fn missed_checkpoint(give_up: &[GiveUp], iter: usize, recent: f64) -> Option<String> {
    give_up.iter().find(|g| iter == g.iteration && (recent > g.violation || recent.is_nan())).map(|g| {
        format!(
            "given up at iteration {iter}: smallest constraint violation of the last {GIVE_UP_WINDOW} iterations {recent:.2e} > {:e} (give_up)",
            g.violation
        )
    })
}

/// A solved simulation: its record and the point, to continue from at the next speed.
pub struct Solved {
    /// The record.
    pub record: RunRecord,
    transcription: transcription::Transcription<Gait2d>,
    y: Vec<f64>,
}

/// The guess at a new speed from a solution at another: the same nodes and duration, the
/// hip's forward position and velocity scaled by the ratio of the speeds (every other
/// variable kept), clamped into the new bounds.
///
/// # Errors
/// Problems with different variables (from `Transcription::refine_from`).
pub fn speed_continuation_guess(
    t: &transcription::Transcription<Gait2d>,
    from: &transcription::Transcription<Gait2d>,
    y_from: &[f64],
    speed_ratio: f64,
) -> Result<Vec<f64>, String> {
    let y = t.refine_from(from, y_from).map_err(|e| e.to_string())?;
    Ok(scaled_hip_motion(t, y, speed_ratio, 1.0))
}

/// `y` with the hip's forward position and velocity × `speed_ratio`, then moved onto a
/// body `height_ratio` times as tall, clamped into `t`'s bounds. For another height the
/// motion is scaled geometrically when the duration is free: the hip's position and the
/// duration × `height_ratio`, the joint angles and the hip's linear velocities kept, the
/// angular velocities ÷ `height_ratio`, so the feet of the longer legs do not slide during
/// stance. With a fixed duration only the hip height is scaled.
fn scaled_hip_motion(
    t: &transcription::Transcription<Gait2d>,
    mut y: Vec<f64>,
    speed_ratio: f64,
    height_ratio: f64,
) -> Vec<f64> {
    let nv = t.variable_names().len();
    let nodes_end = t.nodes() * nv;
    let free_duration = y.len() > nodes_end;
    let (position, angular_velocity) = if free_duration { (height_ratio, 1.0 / height_ratio) } else { (1.0, 1.0) };
    for k in 0..t.nodes() {
        y[k * nv] *= speed_ratio * position; // trunk_x
        y[k * nv + 1] *= height_ratio; // trunk_y
        y[k * nv + 9] *= speed_ratio; // trunk_x velocity
        for v in &mut y[k * nv + 11..k * nv + 18] {
            *v *= angular_velocity; // trunk angle and the six joints
        }
    }
    if free_duration {
        for d in &mut y[nodes_end..] {
            *d *= height_ratio;
        }
    }
    let b = solvers::Nlp::bounds(t);
    for (j, v) in y.iter_mut().enumerate() {
        *v = v.clamp(b.x_lower[j], b.x_upper[j]);
    }
    y
}

/// Where a simulation starts.
#[derive(Clone, Copy)]
pub enum Start<'a> {
    /// From the tracked data ([`data_guess`]).
    Data,
    /// From the same subject's solution at another speed of the same gait
    /// ([`speed_continuation_guess`]).
    OtherSpeed(&'a Solved),
    /// From the reference subject's solution of the same gait, at this or another speed
    /// ([`reference_guess`]).
    Reference(&'a RunRecord),
    /// From the same subject's stored solution at another speed of the same gait.
    OwnSpeed(&'a RunRecord),
    /// From the previous step of a subject continuation: the same condition solved for a
    /// subject nearby, the hip height scaled by the ratio of the heights.
    Continued(&'a Solved, f64),
}

/// One simulation of `cfg`'s study, for looking into it outside a run (the examples):
/// subject `number` (1-based) of `cfg`'s draw, condition `index` of `cfg`'s conditions, and
/// the reference's converged solution of that gait nearest in speed among the records in
/// `folder` (a study's output folder).
///
/// # Errors
/// A subject or condition that `cfg` does not have, or no reference solution on disk.
pub fn simulation_on_disk(
    cfg: &CorrelationConfig,
    number: usize,
    index: usize,
    folder: &std::path::Path,
) -> Result<(Subject, Condition, RunRecord), String> {
    let c = cfg
        .conditions
        .get(index)
        .ok_or_else(|| format!("condition {index}: the configuration has {}", cfg.conditions.len()))?;
    let subjects = cfg.subjects.draw(&Gait2dParams::recommended())?;
    let s = subjects
        .get(number.wrapping_sub(1))
        .ok_or_else(|| format!("subject {number}: numbered from 1, the configuration draws {}", subjects.len()))?;
    let runs = folder.join("runs");
    let id = format!("reference_{}", c.gait.as_str());
    let group: GroupRecord = read_record(&runs, &id)
        .ok_or_else(|| format!("{}: no readable {id}.json (run the study first)", runs.display()))?;
    let r = nearest_in_speed(
        group.runs.into_iter().filter(|r| r.converged() && !r.solution.is_empty()),
        c.speed_m_per_s,
        |r| r.speed_m_per_s,
    )
    .ok_or_else(|| format!("{id}: no converged solution with its point stored"))?;
    Ok((s.clone(), c.clone(), r))
}

/// The reference subject: mean height and mass of the distribution, segments scaled,
/// nominal muscles (number 0).
///
/// # Errors
/// A distribution whose mean height or mass is not positive.
pub fn reference_subject(cfg: &CorrelationConfig) -> Result<Subject, String> {
    let (height_m, mass_kg) = (cfg.subjects.height_m[0], cfg.subjects.mass_kg[0]);
    let params =
        Gait2dParams::recommended().scaled(height_m, mass_kg).map_err(|e| format!("reference subject: {e}"))?;
    Ok(Subject { id: 0, height_m, mass_kg, params })
}

/// The guess for a subject from a solution `y_ref`, for the muscles of `from`, of a
/// problem with the same variables (the reference subject's, or a nearby subject's in a
/// subject continuation): the fibre lengths moved to keep every tendon's strain
/// ([`with_tendon_strains_kept`]), the motion scaled geometrically by the ratio of the
/// heights and the hip's forward position and velocity by the ratio of the speeds (when
/// the solution is of another speed of the same gait) (`scaled_hip_motion`), every
/// other variable kept, clamped into the subject's bounds. Measured (running 3.6 m/s,
/// subject 9 of the mirrored draw, `correlation_guess 9 2`): an initial violation (l1) of
/// 3.0e3 with the motion scaled but the fibres not moved, 4.1e2 with both.
///
/// # Errors
/// A solution of another size than the problem's, or for another number of muscles.
pub fn reference_guess(
    t: &transcription::Transcription<Gait2d>,
    y_ref: &[f64],
    from: &Gait2dParams,
    height_ratio: f64,
    speed_ratio: f64,
) -> Result<Vec<f64>, String> {
    let n = solvers::Nlp::n(t);
    if y_ref.len() != n {
        return Err(format!("reference solution has {} variables, the problem {n}", y_ref.len()));
    }
    let y = with_tendon_strains_kept(t, y_ref, from)?;
    Ok(scaled_hip_motion(t, y, speed_ratio, height_ratio))
}

/// `y`, a point solved for the muscles of `from`, with every fibre length moved so that
/// each of `t`'s muscles has the tendon strain (relative to its strain at F_max) that the
/// muscle of `from` had at the same joint angles
/// ([`models::muscle::HillMuscle::fibre_length_for_same_tendon_strain`]); every other
/// variable kept. Why: a virtual subject's SEE slack length (and so its L0) differs from
/// the reference's by 5 % SD, which exceeds the tendon's whole elongation at F_max, so the
/// same normalised fibre lengths put the tendon forces off by several F_max. Measured
/// (running 3.6 m/s from the reference subject's solution, `correlation_guess 9 2`):
/// subject 9 of the independent draw 2.4e5 (l1) with the fibre lengths kept, 1.8e4 moved;
/// of the mirrored draw 3.0e3 kept, 4.1e2 moved (the motion scaled in both).
///
/// # Errors
/// `from` with another number of muscles than `t`'s model, or a point of another size.
pub fn with_tendon_strains_kept(
    t: &transcription::Transcription<Gait2d>,
    y: &[f64],
    from: &Gait2dParams,
) -> Result<Vec<f64>, String> {
    let to = &t.problem().model().params;
    if from.muscles.len() != to.muscles.len() {
        return Err(format!(
            "a solution for {} muscles cannot start a model of {}",
            from.muscles.len(),
            to.muscles.len()
        ));
    }
    let names = t.variable_names();
    let column = |name: &str| names.iter().position(|n| n == name).ok_or_else(|| format!("no variable {name}"));
    let angles: Vec<usize> = ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
        .iter()
        .map(|n| column(n))
        .collect::<Result<_, _>>()?;
    let fibres: Vec<usize> =
        to.muscles.iter().map(|m| column(&format!("lce_{}", m.hill.name))).collect::<Result<_, _>>()?;
    let mut trajectory = t.unpack(y);
    for row in &mut trajectory.values {
        let phi: Vec<f64> = angles.iter().map(|&i| row[i]).collect();
        for ((m_to, m_from), &i) in to.muscles.iter().zip(&from.muscles).zip(&fibres) {
            row[i] = m_to.hill.fibre_length_for_same_tendon_strain(
                m_to.length(&phi),
                &m_from.hill,
                m_from.length(&phi),
                row[i],
            );
        }
    }
    let mut moved = t.pack(&trajectory.values);
    // the duration (after the node variables) as it was: `pack` puts it at its initial value
    let nodes_end = t.nodes() * names.len();
    moved[nodes_end..].copy_from_slice(&y[nodes_end..]);
    Ok(moved)
}

/// Solve one subject at one condition from `start` (from the data when that start did
/// not converge or does not fit) and write its trajectory. `keep_solution` stores the
/// NLP solution in the record (for the reference subject).
///
/// # Errors
/// A problem that cannot be built or a file that cannot be written.
pub fn run_simulation(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    start: Start<'_>,
    keep_solution: bool,
    progress: &JobProgress,
) -> Result<Solved, String> {
    let problem = cfg.problem_for(condition);
    let data = guess_data(condition.gait)?;
    let reference = reference_subject(cfg)?;
    let label = format!("{:.2} m/s", condition.speed_m_per_s);
    let gave_up = std::cell::RefCell::new(None);
    let mut observer = |_stage: usize| -> Box<dyn Observer + '_> {
        Box::new(RunProgress {
            progress,
            label: label.clone(),
            give_up: &cfg.give_up,
            recent: Vec::new(),
            gave_up: &gave_up,
        })
    };
    let used = std::cell::RefCell::new(condition.gait.data().0.to_string());
    let guess = |t: &transcription::Transcription<Gait2d>| {
        let from = match start {
            Start::Data => None,
            Start::OtherSpeed(p) if p.record.converged() => {
                let ratio = condition.speed_m_per_s / p.record.speed_m_per_s;
                speed_continuation_guess(t, &p.transcription, &p.y, ratio)
                    .ok()
                    .map(|y| (y, format!("{:.2} m/s solution", p.record.speed_m_per_s)))
            }
            Start::Reference(r) if r.converged() => {
                let (height_ratio, speed_ratio) =
                    (subject.height_m / reference.height_m, condition.speed_m_per_s / r.speed_m_per_s);
                reference_guess(t, &r.solution, &reference.params, height_ratio, speed_ratio)
                    .ok()
                    .map(|y| (y, format!("reference subject's {:.2} m/s solution", r.speed_m_per_s)))
            }
            Start::OwnSpeed(r) if r.converged() => {
                reference_guess(t, &r.solution, &subject.params, 1.0, condition.speed_m_per_s / r.speed_m_per_s)
                    .ok()
                    .map(|y| (y, format!("{:.2} m/s solution {OWN_SOLUTION}", r.speed_m_per_s)))
            }
            Start::Continued(p, height_ratio) if p.record.converged() => {
                reference_guess(t, &p.y, &p.transcription.problem().model().params, height_ratio, 1.0)
                    .ok()
                    .map(|y| (y, CONTINUED.to_string()))
            }
            _ => None,
        };
        match from {
            Some((y, what)) => {
                *used.borrow_mut() = what;
                y
            }
            None => data_guess(t, &problem, &data),
        }
    };
    let mut sol =
        solve_stages(&problem, &mut |stage| build_tracking(cfg, subject, condition, stage), &guess, &mut observer)?;
    if let (Some(reason), Some(stage)) = (gave_up.into_inner(), sol.stages.last_mut()) {
        stage.message = Some(reason);
    }
    let eps = sol.stages.last().map_or(1e-3, |s| s.epsilon);
    let m = evaluate(&sol.transcription, &sol.y, &problem, eps, &cfg.limits_for(condition))?;
    let id = run_id(subject.id, condition);
    let csv = format!("{id}.csv");
    crate::batch::write_trajectory_atomic(&cfg.output.join("runs"), &csv, &m.trajectory)?;
    let record = RunRecord {
        subject: subject.id,
        gait: condition.gait,
        speed_m_per_s: condition.speed_m_per_s,
        status: sol.status.as_str().to_string(),
        initial_guess: used.into_inner(),
        objective_value: sol.stages.last().map_or(f64::NAN, |s| s.objective_value),
        objective_terms: sol.transcription.goal_values(&sol.y).into_iter().collect(),
        cycle_duration_s: 2.0 * sol.transcription.duration(&sol.y),
        stages: sol.stages,
        time_s: sol.time_s,
        metabolic_rate_w_per_kg: m.metabolic_rate.into_iter().collect(),
        cost_of_transport_j_per_kg_m: m.cost_of_transport.into_iter().collect(),
        plausibility: m.plausibility,
        energy_model_errors: m.energy_errors.into_iter().collect(),
        trajectory_csv: format!("runs/{csv}"),
        solution: if keep_solution { sol.y.clone() } else { Vec::new() },
        earlier_attempts: Vec::new(),
    };
    Ok(Solved { record, transcription: sol.transcription, y: sol.y })
}

/// How a start from the subject's own solution at another speed is labelled.
const OWN_SOLUTION: &str = "of this subject";

/// One simulation started from the reference's solution `reference` (from the data when
/// there is none), within [`CorrelationConfig::reference_start_max_iter`] iterations, and
/// solved again from the data when that does not converge to a plausible gait and
/// [`CorrelationConfig::retry_from_data`] is set. The record is of the last solve (its
/// trajectory is the one on disk), listing the earlier one.
///
/// # Errors
/// As [`run_simulation`].
pub fn solve_from_reference(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    reference: Option<&RunRecord>,
    progress: &JobProgress,
) -> Result<RunRecord, String> {
    let Some(r) = reference else {
        return Ok(run_simulation(cfg, subject, condition, Start::Data, true, progress)?.record);
    };
    // solutions are kept: a failed speed of the same subject may start from them
    let first =
        run_simulation(&capped_for_reference(cfg), subject, condition, Start::Reference(r), true, progress)?.record;
    if first.included() {
        return Ok(first);
    }
    let last = if cfg.subject_continuation_steps >= 2 {
        let continued = solve_by_subject_continuation(cfg, subject, condition, r, progress)?.after(&first);
        if continued.included() {
            return Ok(continued);
        }
        continued
    } else {
        first
    };
    if !cfg.retry_from_data {
        return Ok(last);
    }
    retry_from_data(cfg, subject, condition, last, progress)
}

/// `cfg` with the iteration limit of a start from the reference's solution.
fn capped_for_reference(cfg: &CorrelationConfig) -> CorrelationConfig {
    let mut capped = cfg.clone();
    if cfg.reference_start_max_iter > 0 {
        capped.problem.max_iter_per_stage = cfg.reference_start_max_iter.min(cfg.problem.max_iter_per_stage);
    }
    capped
}

/// How the steps of a subject continuation are labelled.
const SUBJECT_CONTINUATION: &str = "subject continuation";

/// The start of a subject continuation's step after the first.
const CONTINUED: &str = "the solution of the subject continuation's step before";

/// The subject continuation of one simulation
/// ([`CorrelationConfig::subject_continuation_steps`]): from the reference's solution
/// `reference` through subjects between the reference subject and `subject`, each step
/// within the iteration limit of a start from the reference. It stops at a step that does
/// not converge. The record is of the last step solved, the steps
/// before it listed as earlier attempts (their time included), and its start names the
/// continuation.
///
/// Why: a virtual subject differs from the reference in its size and in every muscle
/// parameter (5 % SD each); measured in the full run, 22 of the 33 running simulations on disk started
/// from the reference's solution were given up with violations of 1.7–240, while the
/// reference's solution is a converged gait of a subject close to each of them.
///
/// # Errors
/// As [`run_simulation`], and parameter sets that cannot be interpolated.
pub fn solve_by_subject_continuation(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    reference: &RunRecord,
    progress: &JobProgress,
) -> Result<RunRecord, String> {
    let steps = cfg.subject_continuation_steps.max(1);
    let capped = capped_for_reference(cfg);
    let from = reference_subject(cfg)?;
    let mut previous: Option<(Solved, f64)> = None;
    // where the continuation started (the first step's start), which labels every step
    let mut origin: Option<String> = None;
    let mut k = 1;
    loop {
        let step = from.toward(subject, k as f64 / steps as f64)?;
        let start = match &previous {
            None => Start::Reference(reference),
            Some((p, height)) => Start::Continued(p, step.height_m / height),
        };
        let mut solved = run_simulation(&capped, &step, condition, start, true, progress)?;
        let start_label = match &origin {
            Some(o) if solved.record.initial_guess == CONTINUED => o.clone(),
            _ => solved.record.initial_guess.clone(),
        };
        origin.get_or_insert_with(|| start_label.clone());
        solved.record.initial_guess = format!("{start_label} ({SUBJECT_CONTINUATION}, step {k}/{steps})");
        if let Some((p, _)) = &previous {
            solved.record = solved.record.after(&p.record);
        }
        if !solved.record.converged() || k == steps {
            return Ok(solved.record);
        }
        previous = Some((solved, step.height_m));
        k += 1;
    }
}

/// Solve a simulation from the data after `first` failed; the record lists `first`.
///
/// # Errors
/// As [`run_simulation`].
fn retry_from_data(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    first: RunRecord,
    progress: &JobProgress,
) -> Result<RunRecord, String> {
    Ok(run_simulation(cfg, subject, condition, Start::Data, true, progress)?.record.after(&first))
}

/// The candidate whose speed is nearest `speed_m_per_s` (the first of equally near ones), or
/// `None` when there is none. Every "start from the nearest solved speed" choice of the study
/// goes through here, so they all break ties the same way.
pub fn nearest_in_speed<T>(
    candidates: impl IntoIterator<Item = T>,
    speed_m_per_s: f64,
    speed_of: impl Fn(&T) -> f64,
) -> Option<T> {
    candidates
        .into_iter()
        .min_by(|a, b| (speed_of(a) - speed_m_per_s).abs().total_cmp(&(speed_of(b) - speed_m_per_s).abs()))
}

/// One batch job: a subject's conditions of one gait kind, slowest first, each faster one
/// continued from the one before (a speed continuation: measured, subject 3 running at
/// 4.3 m/s from the data guess still had a violation of 9 after 328 iterations and 600 s,
/// and subject 1 walking at 1.8 m/s one of 0.16 after 258 iterations); then each speed
/// that did not converge is solved once more from the converged one nearest in speed
/// (measured: the reference's running at 3.6 m/s from the data ended at the iteration
/// limit, at 4.3 m/s it converged).
///
/// `earlier`: this group's record from an earlier run. Its runs with a stored solution,
/// and those that did not converge, are kept instead of solved again, so a rerun only
/// adds the second pass.
///
/// # Errors
/// As [`run_simulation`].
pub fn run_group(
    cfg: &CorrelationConfig,
    subject: &Subject,
    conditions: &[&Condition],
    keep_solutions: bool,
    earlier: Option<&GroupRecord>,
    progress: &JobProgress,
) -> Result<GroupRecord, String> {
    let mut sorted = conditions.to_vec();
    sorted.sort_by(|a, b| a.speed_m_per_s.total_cmp(&b.speed_m_per_s));
    let stage = cfg.problem.stages.last().copied().unwrap_or(GaitStage::new(1e-3, 0.0));
    let mut solved: Vec<Solved> = Vec::new();
    for c in &sorted {
        let kept = earlier.and_then(|g| {
            g.runs.iter().find(|r| condition_of(cfg, r) == Some(*c) && (!r.solution.is_empty() || !r.converged()))
        });
        if let Some(r) = kept {
            let transcription = build_tracking(cfg, subject, c, &stage)?;
            solved.push(Solved { record: r.clone(), transcription, y: r.solution.clone() });
            continue;
        }
        let start = solved.last().map_or(Start::Data, Start::OtherSpeed);
        solved.push(run_simulation(cfg, subject, c, start, keep_solutions, progress)?);
    }
    for i in 0..solved.len() {
        let r = &solved[i].record;
        if r.converged() || !r.earlier_attempts.is_empty() {
            continue;
        }
        let speed = r.speed_m_per_s;
        let nearest = nearest_in_speed(
            (0..solved.len()).filter(|&j| j != i && solved[j].record.converged() && !solved[j].y.is_empty()),
            speed,
            |&j| solved[j].record.speed_m_per_s,
        );
        let Some(j) = nearest else { continue };
        let mut again =
            run_simulation(cfg, subject, sorted[i], Start::OtherSpeed(&solved[j]), keep_solutions, progress)?;
        again.record = again.record.after(&solved[i].record);
        solved[i] = again;
    }
    let gait = conditions.first().map_or(GaitKind::Walking, |c| c.gait);
    Ok(GroupRecord { subject: subject.id, gait, runs: solved.into_iter().map(|s| s.record).collect() })
}

/// A group whose second pass is still to do: a speed that did not converge and was not
/// retried, beside one that converged with its solution stored.
fn group_needs_second_pass(g: &GroupRecord) -> bool {
    g.runs.iter().any(|r| !r.converged() && r.earlier_attempts.is_empty())
        && g.runs.iter().any(|r| r.converged() && !r.solution.is_empty())
}

/// What a whole run produced.
pub type CorrelationOutcome = crate::batch::StudyOutcome<RunRecord>;

/// Run this shard's simulations (skipping finished ones), then rebuild the summary, table,
/// figure and report from all records on disk.
///
/// # Errors
/// An invalid configuration or an output folder that cannot be written.
pub fn run(cfg: &CorrelationConfig, shard: Shard) -> Result<CorrelationOutcome, String> {
    run_or_report(cfg, Some(shard))
}

/// Rebuild the summary, table, figure and report from the records on disk without
/// solving anything (e.g. after shards on several machines, or to look at a run that
/// is still going).
///
/// # Errors
/// An invalid configuration or an output folder that cannot be written.
pub fn report(cfg: &CorrelationConfig) -> Result<CorrelationOutcome, String> {
    run_or_report(cfg, None)
}

fn run_or_report(cfg: &CorrelationConfig, shard: Option<Shard>) -> Result<CorrelationOutcome, String> {
    cfg.validate()?;
    ensure_dir(&cfg.output)?;
    crate::batch::claim_settings(&cfg.output, &cfg.record_settings())?;
    let subjects = cfg.subjects.draw(&Gait2dParams::recommended())?;
    let mut files = write_subjects(&cfg.output, &subjects)?;
    let mut kinds: Vec<GaitKind> = cfg.conditions.iter().map(|c| c.gait).collect();
    kinds.sort();
    kinds.dedup();
    let of_kind = |k: GaitKind| cfg.conditions.iter().filter(|c| c.gait == k).collect::<Vec<_>>();
    // with reference starts a job is one simulation; otherwise a subject's speeds of one gait
    let jobs: Vec<(String, (&Subject, Vec<&Condition>))> = subjects
        .iter()
        .flat_map(|s| {
            if cfg.reference_start {
                cfg.conditions.iter().map(|c| (run_id(s.id, c), (s, vec![c]))).collect::<Vec<_>>()
            } else {
                kinds.iter().map(|&k| (group_id(s.id, k), (s, of_kind(k)))).collect()
            }
        })
        .collect();
    let dir = cfg.output.join("runs");
    let reference = reference_subject(cfg)?;
    let reference_jobs: Vec<(String, (&Subject, Vec<&Condition>))> = if cfg.reference_start {
        kinds.iter().map(|&k| (format!("reference_{}", k.as_str()), (&reference, of_kind(k)))).collect()
    } else {
        Vec::new()
    };
    let threads =
        if cfg.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { cfg.threads };
    let mut batch = crate::batch::BatchReport::default();
    if shard.is_some() && !reference_jobs.is_empty() {
        // every shard needs the references; one that finds them on disk skips them
        eprintln!(
            "correlation: the reference subject (height {:.3} m, mass {:.1} kg, nominal muscles) first, {} jobs",
            reference.height_m,
            reference.mass_kg,
            reference_jobs.len()
        );
        // The reference's solves are not given up at the checkpoints: every subject starts
        // from them, and the checkpoints were measured on subjects. Measured (this solver,
        // from the data): the reference's running at 4.3 m/s was given up at iteration 150
        // with a violation above 1, and without a running reference every running
        // simulation starts from the data.
        let mut reference_cfg = CorrelationConfig { give_up: Vec::new(), ..cfg.clone() };
        if cfg.reference_max_iter > 0 {
            reference_cfg.problem.max_iter_per_stage = cfg.reference_max_iter;
        }
        let earlier = |cs: &[&Condition]| {
            let id = format!("reference_{}", cs.first().map_or(GaitKind::Walking, |c| c.gait).as_str());
            read_record::<GroupRecord>(&dir, &id)
        };
        let r = run_batch_redoing(
            &reference_jobs,
            &dir,
            Shard::default(),
            threads,
            |(s, cs), p| run_group(&reference_cfg, s, cs, true, earlier(cs).as_ref(), p),
            |g: &GroupRecord| g.runs.iter().all(RunRecord::converged),
            group_needs_second_pass,
        )?;
        batch.errors.extend(r.errors);
        batch.time_s += r.time_s;
    }
    let reference_ids: std::collections::HashSet<&String> = reference_jobs.iter().map(|j| &j.0).collect();
    let references: Vec<RunRecord> = read_records::<GroupRecord>(&dir)
        .0
        .into_iter()
        .filter(|(id, _)| reference_ids.contains(id))
        .flat_map(|(_, g)| g.runs)
        .collect();
    // the reference's converged solution of the same gait nearest in speed (measured: its
    // running at 3.6 m/s from the data ended at the iteration limit, at 4.3 m/s it converged)
    let reference_for = |c: &Condition| {
        nearest_in_speed(
            references.iter().filter(|r| r.gait == c.gait && r.converged() && !r.solution.is_empty()),
            c.speed_m_per_s,
            |r| r.speed_m_per_s,
        )
    };
    if let Some(shard) = shard {
        eprintln!(
            "correlation: {} simulations ({} subjects × {} conditions) in {} jobs ({}), shard {}/{}, {threads} at \
             a time; records in {}",
            subjects.len() * cfg.conditions.len(),
            subjects.len(),
            cfg.conditions.len(),
            jobs.len(),
            if cfg.reference_start {
                "one simulation each, from the reference subject's solution"
            } else {
                "a subject's speeds of one gait in turn"
            },
            shard.index,
            shard.count,
            dir.display()
        );
        let r = run_batch_redoing(
            &jobs,
            &dir,
            shard,
            threads,
            |(s, cs), p| {
                if cfg.reference_start {
                    // a record from the reference that failed (what --retry-failed reruns):
                    // its start is not tried again
                    let failed = cfg
                        .retry_failed
                        .then(|| read_record::<GroupRecord>(&dir, &run_id(s.id, cs[0])))
                        .flatten()
                        .and_then(|g| g.runs.into_iter().next())
                        .filter(|r| !r.included() && r.earlier_attempts.is_empty());
                    let record = match failed {
                        Some(first) => retry_from_data(cfg, s, cs[0], first, p)?,
                        None => solve_from_reference(cfg, s, cs[0], reference_for(cs[0]), p)?,
                    };
                    Ok(GroupRecord { subject: s.id, gait: cs[0].gait, runs: vec![record] })
                } else {
                    run_group(cfg, s, cs, false, None, p)
                }
            },
            |g: &GroupRecord| g.runs.iter().all(RunRecord::included),
            // solved again: a record started from the reference that failed and was not retried
            |g: &GroupRecord| {
                cfg.retry_failed
                    && g.runs
                        .iter()
                        .any(|r| !r.included() && r.earlier_attempts.is_empty() && r.initial_guess != r.gait.data().0)
            },
        )?;
        batch.errors.extend(r.errors);
        batch.time_s += r.time_s;
    }
    if let (Some(shard), true) = (shard, cfg.reference_start && cfg.retry_from_data) {
        let r = solve_failed_from_own_speeds(cfg, &jobs, &dir, shard, threads)?;
        batch.errors.extend(r.errors);
        batch.time_s += r.time_s;
    }
    if let (Some(shard), true) = (shard, cfg.reference_start && cfg.subject_continuation_steps >= 2) {
        let r = solve_failed_by_subject_continuation(cfg, &jobs, &dir, shard, threads, &reference_for)?;
        batch.errors.extend(r.errors);
        batch.time_s += r.time_s;
    }
    let (groups, unreadable) = read_records::<GroupRecord>(&dir);
    let wanted: std::collections::HashSet<&String> = jobs.iter().map(|j| &j.0).collect();
    let mut records: Vec<RunRecord> =
        groups.into_iter().filter(|(id, _)| wanted.contains(id)).flat_map(|(_, g)| g.runs).collect();
    // only this configuration's conditions, in subject then condition order
    records.retain(|r| condition_of(cfg, r).is_some());
    let position = |r: &RunRecord| cfg.conditions.iter().position(|c| Some(c) == condition_of(cfg, r));
    records.sort_by_key(|r| (r.subject, position(r)));
    let path = cfg.output.join("summary.json");
    write_json(&path, &summary_json(cfg, &records))?;
    files.push(path);
    let path = cfg.output.join("cot_continuous_vs_original.svg");
    files.extend(scatter(cfg, &records).save(&path)?);
    let table = table(cfg, &records);
    let path = cfg.output.join("report.md");
    write_atomic(&path, report_markdown(cfg, &records, &table).as_bytes())?;
    files.push(path);
    Ok(CorrelationOutcome { records, unreadable, errors: batch.errors, files, time_s: batch.time_s })
}

/// A simulation that failed from the reference and from the data, and was not yet started
/// from the subject's own solution at another speed.
fn failed_twice(r: &RunRecord) -> bool {
    !r.included()
        && !r.earlier_attempts.is_empty()
        && !r.initial_guess.contains(OWN_SOLUTION)
        && !r.earlier_attempts.iter().any(|a| a.initial_guess.contains(OWN_SOLUTION))
}

/// The last pass of a run: each simulation of this shard that failed from both starts is
/// solved once more from the same subject's plausible solution of the same gait nearest in
/// speed (the speed continuation of the per-subject path), where there is one on disk.
fn solve_failed_from_own_speeds(
    cfg: &CorrelationConfig,
    jobs: &[(String, (&Subject, Vec<&Condition>))],
    dir: &std::path::Path,
    shard: Shard,
    threads: usize,
) -> Result<crate::batch::BatchReport, String> {
    let on_disk = first_runs_on_disk(dir);
    let own = |s: &Subject, c: &Condition| {
        nearest_in_speed(
            on_disk
                .values()
                .filter(|r| r.subject == s.id && r.gait == c.gait && r.speed_m_per_s != c.speed_m_per_s)
                .filter(|r| r.included() && !r.solution.is_empty()),
            c.speed_m_per_s,
            |r| r.speed_m_per_s,
        )
    };
    retry_pass(
        RetryPass {
            jobs,
            dir,
            shard,
            threads,
            what: "failed from the reference and from the data; solving them from the same subject's solution at \
                   another speed",
        },
        &on_disk,
        failed_twice,
        |s, c| own(s, c).is_some(),
        |s, c, first, p| {
            let from = own(s, c).ok_or_else(|| format!("{}: its neighbour changed during the run", run_id(s.id, c)))?;
            Ok(run_simulation(cfg, s, c, Start::OwnSpeed(from), true, p)?.record.after(first))
        },
    )
}

/// Each simulation's (first) record on disk, by job id.
fn first_runs_on_disk(dir: &std::path::Path) -> BTreeMap<String, RunRecord> {
    read_records::<GroupRecord>(dir)
        .0
        .into_iter()
        .filter_map(|(id, g)| g.runs.into_iter().next().map(|r| (id, r)))
        .collect()
}

/// Where a retry pass runs and what it tells the user it does.
struct RetryPass<'a, 'j> {
    jobs: &'a [(String, (&'j Subject, Vec<&'j Condition>))],
    dir: &'a std::path::Path,
    shard: Shard,
    threads: usize,
    what: &'a str,
}

/// A pass over the records on disk (`on_disk`) that solves again each simulation of this
/// shard whose record `needs` a retry and that `can` be retried, by `solve` (from the
/// record it replaces); the new record is written over the old one.
fn retry_pass(
    pass: RetryPass<'_, '_>,
    on_disk: &BTreeMap<String, RunRecord>,
    needs: fn(&RunRecord) -> bool,
    can: impl Fn(&Subject, &Condition) -> bool,
    solve: impl Fn(&Subject, &Condition, &RunRecord, &JobProgress) -> Result<RunRecord, String> + Sync,
) -> Result<crate::batch::BatchReport, String> {
    // this shard's jobs, chosen by their position in the whole list like the main pass
    let todo: Vec<(String, (&Subject, Vec<&Condition>))> = pass
        .jobs
        .iter()
        .enumerate()
        .filter(|(k, (id, (s, cs)))| pass.shard.contains(*k) && on_disk.get(id).is_some_and(needs) && can(s, cs[0]))
        .map(|(_, j)| j.clone())
        .collect();
    if todo.is_empty() {
        return Ok(crate::batch::BatchReport::default());
    }
    eprintln!("correlation: {} simulations {}", todo.len(), pass.what);
    run_batch_redoing(
        &todo,
        pass.dir,
        Shard::default(),
        pass.threads,
        |(s, cs), p| {
            let id = run_id(s.id, cs[0]);
            let first = on_disk.get(&id).ok_or_else(|| format!("{id}: its record changed during the run"))?;
            let again = solve(s, cs[0], first, p)?;
            Ok(GroupRecord { subject: s.id, gait: cs[0].gait, runs: vec![again] })
        },
        |g: &GroupRecord| g.runs.iter().all(RunRecord::included),
        |g: &GroupRecord| g.runs.iter().any(needs),
    )
}

/// A simulation that did not converge to a plausible gait and has not been through a
/// subject continuation.
fn continuation_untried(r: &RunRecord) -> bool {
    !r.included()
        && !r.initial_guess.contains(SUBJECT_CONTINUATION)
        && !r.earlier_attempts.iter().any(|a| a.initial_guess.contains(SUBJECT_CONTINUATION))
}

/// A pass for the records on disk from before [`CorrelationConfig::subject_continuation_steps`]
/// (or a run with it off): each simulation of this shard that failed and has not been
/// through a subject continuation gets one, from the reference's solution
/// `reference_for` gives; the record lists every attempt.
fn solve_failed_by_subject_continuation<'r>(
    cfg: &CorrelationConfig,
    jobs: &[(String, (&Subject, Vec<&Condition>))],
    dir: &std::path::Path,
    shard: Shard,
    threads: usize,
    reference_for: &(dyn Fn(&Condition) -> Option<&'r RunRecord> + Sync),
) -> Result<crate::batch::BatchReport, String> {
    let what = format!(
        "failed without a subject continuation; solving them through {} subjects from the reference subject",
        cfg.subject_continuation_steps
    );
    retry_pass(
        RetryPass { jobs, dir, shard, threads, what: &what },
        &first_runs_on_disk(dir),
        continuation_untried,
        |_, c| reference_for(c).is_some(),
        |s, c, first, p| {
            let reference =
                reference_for(c).ok_or_else(|| format!("{}: the reference changed during the run", run_id(s.id, c)))?;
            Ok(solve_by_subject_continuation(cfg, s, c, reference, p)?.after(first))
        },
    )
}

/// The repeated-measures correlation of CoT under `model` (y) on the original model (x)
/// over the included simulations of the subjects with at least two of them, with the RMS
/// difference.
///
/// # Errors
/// Too few simulations or subjects, or no within-subject variation (from
/// [`crate::stats::rm_corr`]).
pub fn cot_rm_corr(records: &[RunRecord], original: &str, model: &str) -> Result<(crate::stats::RmCorr, f64), String> {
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

fn rm_corr_json(r: &Result<(crate::stats::RmCorr, f64), String>) -> serde_json::Value {
    match r {
        Ok((c, rms)) => serde_json::json!({
            "r": c.r, "ci95": c.ci95, "dof": c.dof, "p": c.p, "slope": c.slope,
            "rms_difference_J_per_kg_m": rms, "observations": c.observations, "subjects": c.subjects,
        }),
        Err(e) => serde_json::json!({ "error": e }),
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
                "iterations": r.stages.iter().map(|s| s.iterations).sum::<usize>(),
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
        "effort_weight": cfg.tracking.effort_weight,
        "tolerance": cfg.problem.tolerance, "max_iter_per_stage": cfg.problem.max_iter_per_stage,
        "runs": runs,
    })
}

fn condition_of<'a>(cfg: &'a CorrelationConfig, r: &RunRecord) -> Option<&'a Condition> {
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
        let _ = write!(s, " {m:>7}");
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
            let _ = write!(s, " {v:>7.3}");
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
            format!("{} (violation {:.1e})", r.status, r.stages.last().map_or(f64::NAN, |l| l.primal_infeasibility))
        };
        let _ = writeln!(s, "    subject {:>2} {:<9} {:.2} m/s: {why}", r.subject, r.gait.as_str(), r.speed_m_per_s);
    }
    s
}

/// A colour per subject, spread around the hue circle.
fn subject_color(k: usize, n: usize) -> String {
    let h = 360.0 * k as f64 / n.max(1) as f64;
    let (s, l) = (0.65, if k.is_multiple_of(2) { 0.42 } else { 0.55 });
    let c = (1.0 - (2.0 * l - 1.0_f64).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as usize {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

/// The paper's Figure 3: CoT under CONT18 against the original model, one colour per
/// subject, one marker per condition, the identity line dashed.
pub fn scatter(cfg: &CorrelationConfig, records: &[RunRecord]) -> Figure {
    let original = cfg.original_model.as_str();
    let shown = records.iter().filter(|r| r.included()).count();
    let title = match cot_rm_corr(records, original, "CONT18") {
        Ok((r, _)) => format!(
            "Cost of transport, {shown} simulations (r_rm = {:.3} over {} of {} subjects)",
            r.r, r.subjects, cfg.subjects.subjects
        ),
        Err(_) => format!("Cost of transport, {shown} simulations"),
    };
    let mut p = Panel::new(title, format!("{original} [J/kg/m]"), "CONT18 [J/kg/m]");
    let n = cfg.subjects.subjects;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (ci, c) in cfg.conditions.iter().enumerate() {
        for subject in 1..=n {
            let pts: Vec<(f64, f64)> = records
                .iter()
                .filter(|r| r.included() && r.subject == subject && condition_of(cfg, r) == Some(c))
                .filter_map(|r| {
                    Some((
                        *r.cost_of_transport_j_per_kg_m.get(original)?,
                        *r.cost_of_transport_j_per_kg_m.get("CONT18")?,
                    ))
                })
                .collect();
            for &(x, y) in &pts {
                lo = lo.min(x.min(y));
                hi = hi.max(x.max(y));
            }
            if !pts.is_empty() {
                let (x, y) = pts.into_iter().unzip();
                p = p.line(Series::points("", x, y, 0, Marker::nth(ci)).color(&subject_color(subject - 1, n)));
            }
        }
        // legend entry of the condition's marker
        p = p.line(
            Series::points(
                format!("{} {:.1} m/s", c.gait.as_str(), c.speed_m_per_s),
                vec![],
                vec![],
                10,
                Marker::nth(ci),
            )
            .color("#444444"),
        );
    }
    if lo < hi {
        p = p.line(Series::new("identity", vec![lo, hi], vec![lo, hi], 7).dashed());
        // the same range on both axes, with room for the markers at the ends
        let pad = 0.06 * (hi - lo);
        p.xlim = Some((lo - pad, hi + pad));
        p.ylim = Some((lo - pad, hi + pad));
    }
    let mut fig = Figure::new("Continuous versus original energy model, one colour per subject", 1).panel(p);
    fig.panel_w = 640.0;
    fig.panel_h = 500.0;
    fig
}

/// The one-page report.
fn report_markdown(cfg: &CorrelationConfig, records: &[RunRecord], table: &str) -> String {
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
            r.stages.iter().map(|s| s.iterations).sum::<usize>(),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An output folder is tied to what its records depend on: more subjects, other threads
    /// or `--retry-failed` may resume it, another mesh or time limit may not.
    #[test]
    fn record_settings_leave_out_what_only_chooses_what_runs() {
        let base = CorrelationConfig::default();
        let mut more = base.clone();
        more.subjects.subjects = 2 * base.subjects.subjects;
        more.threads = 7;
        more.retry_failed = true;
        more.subject_continuation_steps = 5;
        more.reference_max_iter = 10;
        more.original_model = "KDB18".into();
        assert_eq!(base.record_settings(), more.record_settings());
        let mut other = base.clone();
        other.problem.nodes += 2;
        assert_ne!(base.record_settings(), other.record_settings());
        let mut other = base.clone();
        other.problem.max_time_per_stage_s += 60.0;
        assert_ne!(base.record_settings(), other.record_settings());
        let dir = std::env::temp_dir().join(format!("correlation_claim_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        crate::batch::claim_settings(&dir, &base.record_settings()).unwrap();
        crate::batch::claim_settings(&dir, &more.record_settings()).unwrap();
        let e = crate::batch::claim_settings(&dir, &other.record_settings()).unwrap_err();
        assert!(e.contains("max_time_per_stage_s"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_solve_that_misses_a_checkpoint_is_given_up_there() {
        let checks = CorrelationConfig::default().give_up;
        // converging: below 1 by iteration 150, below 0.1 by 300
        assert_eq!(missed_checkpoint(&checks, 150, 0.37), None);
        assert_eq!(missed_checkpoint(&checks, 300, 0.012), None);
        // the checks apply at their iteration only, to the smallest recent violation
        assert_eq!(missed_checkpoint(&checks, 149, 5.0), None);
        let r = missed_checkpoint(&checks, 150, 1.3).expect("above 1 at 150");
        assert!(r.contains("iteration 150") && r.contains("1.30e0"), "{r}");
        assert!(missed_checkpoint(&checks, 300, 0.15).is_some());
        assert!(missed_checkpoint(&checks, 300, f64::NAN).is_some(), "a NaN violation is not progress");
        assert_eq!(missed_checkpoint(&[], 300, 10.0), None);
        // the observer stops the solve and keeps the reason
        let progress = JobProgress::quiet("t");
        let gave_up = std::cell::RefCell::new(None);
        let mut obs = RunProgress {
            progress: &progress,
            label: "t".into(),
            give_up: &checks,
            recent: Vec::new(),
            gave_up: &gave_up,
        };
        let info = |iter, primal_inf| solvers::IterInfo {
            iter,
            objective: 1.0,
            primal_inf,
            dual_inf: 1.0,
            penalty: 10.0,
            radius: 1.0,
            step: 0.1,
            ratio: 1.0,
            qp_solves: 1,
            qp_iterations: 20,
            rejected: 0,
            soc: false,
            newton: false,
            time: 1.0,
        };
        assert!(obs.on_iter(&info(60, 0.05)).is_continue());
        assert!(obs.on_iter(&info(140, 0.5)).is_continue());
        // a jump within the last 50 iterations after a low violation does not count
        assert!(obs.on_iter(&info(150, 3.0)).is_continue());
        // the 0.05 of iteration 60 is too long ago
        assert!(obs.on_iter(&info(300, 0.5)).is_break());
        assert!(gave_up.borrow().as_deref().is_some_and(|r| r.contains("iteration 300")));
        // a config with a bad checkpoint is refused, naming it
        let cfg = CorrelationConfig { give_up: vec![GiveUp { iteration: 0, violation: 1.0 }], ..Default::default() };
        assert!(cfg.validate().unwrap_err().contains("give_up[0]"));
        let cfg = CorrelationConfig { give_up: vec![GiveUp { iteration: 10, violation: -1.0 }], ..Default::default() };
        assert!(cfg.validate().unwrap_err().contains("give_up[0]"));
        let toml = "give_up = [{ iteration = 200, violation = 0.5 }]";
        let cfg = CorrelationConfig::from_toml(toml, "t.toml").unwrap();
        assert_eq!(cfg.give_up, vec![GiveUp { iteration: 200, violation: 0.5 }]);
    }

    #[test]
    fn tracking_data_interpolate_periodically_with_floored_sds() {
        let d = tracking_data(GaitKind::Running, &TrackingSettings::default()).unwrap();
        let (m0, s0) = d.at(0.0);
        let (m1, _) = d.at(1.0);
        assert!(m0.iter().zip(&m1).all(|(a, b)| (a - b).abs() < 1e-12));
        // flight at the start of the P01 running cycle: measured SD 0, floored to 0.02 BW
        assert_eq!(s0[4], 0.02);
        assert!(s0[0] >= 2f64.to_radians());
        let e = TrackingData::parse("fraction,x\n0,1\n0.5,2\n", "t.csv", 0.01, 0.01).unwrap_err();
        assert!(e.contains("missing column"), "{e}");
    }

    #[test]
    fn speed_continuation_scales_the_forward_motion_and_keeps_the_rest() {
        let cfg = CorrelationConfig {
            problem: GaitProblemConfig { nodes: 6, ..CorrelationConfig::default().problem },
            ..Default::default()
        };
        let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
        let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
        let stage = cfg.problem.stages[0];
        let t1 = build_tracking(&cfg, subject, slow, &stage).unwrap();
        let t2 = build_tracking(&cfg, subject, fast, &stage).unwrap();
        let mut y1 = data_guess(&t1, &cfg.problem_for(slow), &guess_data(GaitKind::Walking).unwrap());
        // a solved duration other than the initial one is carried over
        let ti = y1.len() - 1;
        y1[ti] *= 0.95;
        let ratio = fast.speed_m_per_s / slow.speed_m_per_s;
        let y2 = speed_continuation_guess(&t2, &t1, &y1, ratio).unwrap();
        let (a, b) = (t1.unpack(&y1), t2.unpack(&y2));
        assert!((t2.duration(&y2) - t1.duration(&y1)).abs() < 1e-12);
        for (ra, rb) in a.values.iter().zip(&b.values) {
            assert!((rb[0] - ratio * ra[0]).abs() < 1e-9 && (rb[9] - ratio * ra[9]).abs() < 1e-9);
            assert!((1..66).filter(|&j| j != 9).all(|j| (ra[j] - rb[j]).abs() < 1e-9));
        }
    }

    #[test]
    fn reference_guess_scales_the_hip_height_and_keeps_the_rest() {
        let cfg = CorrelationConfig {
            problem: GaitProblemConfig { nodes: 6, ..CorrelationConfig::default().problem },
            ..Default::default()
        };
        let reference = reference_subject(&cfg).unwrap();
        assert_eq!((reference.id, reference.height_m, reference.mass_kg), (0, 1.76, 73.5));
        let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
        let (c, stage) = (&cfg.conditions[0], cfg.problem.stages[0]);
        let t0 = build_tracking(&cfg, &reference, c, &stage).unwrap();
        let t1 = build_tracking(&cfg, subject, c, &stage).unwrap();
        let y0 = data_guess(&t0, &cfg.problem_for(c), &guess_data(GaitKind::Walking).unwrap());
        let ratio = subject.height_m / reference.height_m;
        let y1 = reference_guess(&t1, &y0, &reference.params, ratio, 1.0).unwrap();
        let (a, b) = (t0.unpack(&y0), t1.unpack(&y1));
        // geometric similarity: lengths and the duration × the height ratio, joint angles
        // and linear velocities kept, angular velocities ÷ the ratio
        assert!((t1.duration(&y1) - ratio * t0.duration(&y0)).abs() < 1e-12);
        let (fibres, angular_velocities) = (18..34, 11..18);
        let mut kept_worst: f64 = 0.0;
        for (ra, rb) in a.values.iter().zip(&b.values) {
            assert!((rb[1] - ratio * ra[1]).abs() < 1e-12, "hip height {} from {}", rb[1], ra[1]);
            assert!((rb[0] - ratio * ra[0]).abs() < 1e-12, "hip position {} from {}", rb[0], ra[0]);
            for j in angular_velocities.clone() {
                assert!((rb[j] - ra[j] / ratio).abs() < 1e-12, "variable {j}: {} from {}", rb[j], ra[j]);
            }
            let moved = |j: &usize| *j <= 1 || fibres.contains(j) || angular_velocities.contains(j);
            assert!((0..66).filter(|j| !moved(j)).all(|j| ra[j] == rb[j]));
            // the fibre lengths move so that every tendon keeps its force in units of
            // F_max (on the quadratic branch; the linear one is 1e-5 of it), not its l̃
            for (j, (m0, m1)) in reference.params.muscles.iter().zip(&subject.params.muscles).enumerate() {
                let (l0, l1) = (m0.length(&ra[3..9]), m1.length(&rb[3..9]));
                let (f0, f1) = (m0.hill.see_force(l0, ra[18 + j]), m1.hill.see_force(l1, rb[18 + j]));
                assert!((f1 - f0).abs() < 1e-4 * (1.0 + f0.abs()), "muscle {j}: SEE force {f1} from {f0}");
                let kept = m1.hill.see_force(l1, ra[18 + j]);
                if f0 > 0.05 {
                    kept_worst = kept_worst.max((kept - f0).abs() / f0);
                }
            }
        }
        // with l̃ kept instead some tendon force would be off by more than 10 %
        assert!(kept_worst > 0.1, "{kept_worst}");
        // from another speed the forward motion is scaled too
        let y2 = reference_guess(&t1, &y0, &reference.params, ratio, 1.25).unwrap();
        for (ra, rb) in a.values.iter().zip(&t1.unpack(&y2).values) {
            assert!((rb[0] - 1.25 * ratio * ra[0]).abs() < 1e-12 && (rb[9] - 1.25 * ra[9]).abs() < 1e-12);
        }
        // a solution of another problem is an error, not a guess
        let e = reference_guess(&t1, &y0[1..], &reference.params, ratio, 1.0).unwrap_err();
        assert!(e.contains("variables"), "{e}");
    }

    #[test]
    fn a_subject_starts_from_a_converged_reference_and_else_from_the_data() {
        let dir = std::env::temp_dir().join(format!("correlation_reference_{}", std::process::id()));
        let cfg = CorrelationConfig {
            problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
            output: dir.clone(),
            // the continuation between the two starts has its own test
            subject_continuation_steps: 1,
            ..Default::default()
        };
        let progress = crate::batch::JobProgress::quiet("test");
        let c = &cfg.conditions[0];
        let reference = reference_subject(&cfg).unwrap();
        let solved = run_simulation(&cfg, &reference, c, Start::Data, true, &progress).unwrap();
        let mut r = solved.record;
        assert_eq!(r.solution, solved.y);
        assert_eq!(r.initial_guess, "winter_normal_walking.csv");
        let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
        // two iterations do not converge: the subject starts from the data
        let s = run_simulation(&cfg, subject, c, Start::Reference(&r), false, &progress).unwrap();
        assert_eq!(s.record.initial_guess, "winter_normal_walking.csv");
        assert!(s.record.solution.is_empty());
        r.status = "converged".into();
        let s = run_simulation(&cfg, subject, c, Start::Reference(&r), false, &progress).unwrap();
        assert_eq!(s.record.initial_guess, "reference subject's 1.30 m/s solution");
        // a start from the reference that does not converge is followed by one from the data
        let first = s.record;
        let retried = solve_from_reference(&cfg, subject, c, Some(&r), &progress).unwrap();
        assert_eq!(retried.initial_guess, "winter_normal_walking.csv");
        assert_eq!(retried.earlier_attempts.len(), 1, "{:?}", retried.earlier_attempts);
        let a = &retried.earlier_attempts[0];
        assert_eq!(
            (a.initial_guess.as_str(), a.status.as_str()),
            (first.initial_guess.as_str(), first.status.as_str())
        );
        assert_eq!(a.iterations, 2);
        assert!(retried.time_s > a.time_s);
        let once = CorrelationConfig { retry_from_data: false, ..cfg.clone() };
        let kept = solve_from_reference(&once, subject, c, Some(&r), &progress).unwrap();
        assert!(kept.earlier_attempts.is_empty() && kept.initial_guess == first.initial_guess);
        // the first attempt's own iteration limit
        let capped = CorrelationConfig { reference_start_max_iter: 1, retry_from_data: false, ..cfg.clone() };
        let one = solve_from_reference(&capped, subject, c, Some(&r), &progress).unwrap();
        assert_eq!(one.stages.iter().map(|s| s.iterations).sum::<usize>(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Every step of a subject continuation starts from the one before and is listed in
    /// the record; one that does not converge ends it.
    #[test]
    fn a_subject_continuation_steps_from_the_reference_to_the_subject() {
        let dir = std::env::temp_dir().join(format!("correlation_continuation_{}", std::process::id()));
        // a tolerance every point meets: each step converges at once
        let loose = GaitProblemConfig {
            nodes: 6,
            max_iter_per_stage: 2,
            tolerance: 1e12,
            ..CorrelationConfig::default().problem
        };
        let cfg = CorrelationConfig { problem: loose, output: dir.clone(), ..Default::default() };
        assert_eq!(cfg.subject_continuation_steps, 3);
        let progress = crate::batch::JobProgress::quiet("test");
        let c = &cfg.conditions[0];
        let reference = reference_subject(&cfg).unwrap();
        let r = run_simulation(&cfg, &reference, c, Start::Data, true, &progress).unwrap().record;
        assert!(r.converged(), "{}", r.status);
        let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
        let rec = solve_by_subject_continuation(&cfg, subject, c, &r, &progress).unwrap();
        let from = "reference subject's 1.30 m/s solution";
        assert_eq!(rec.initial_guess, format!("{from} (subject continuation, step 3/3)"));
        let starts: Vec<&str> = rec.earlier_attempts.iter().map(|a| a.initial_guess.as_str()).collect();
        assert_eq!(
            starts,
            [format!("{from} (subject continuation, step 1/3)"), format!("{from} (subject continuation, step 2/3)")]
        );
        // each attempt's own time, the record's with theirs
        let own = rec.time_s - rec.earlier_attempts.iter().map(|a| a.time_s).sum::<f64>();
        assert!(own > 0.0 && rec.earlier_attempts.iter().all(|a| a.time_s > 0.0), "{rec:?}");
        assert!(!continuation_untried(&rec));
        // the last step is the subject itself: its point is the one solved for it
        let t = build_tracking(&cfg, subject, c, &cfg.problem.stages[0]).unwrap();
        assert_eq!(rec.solution.len(), solvers::Nlp::n(&t));
        // with the real tolerance two iterations do not converge: the first step ends it,
        // then the start from the data follows
        let strict =
            CorrelationConfig { problem: GaitProblemConfig { tolerance: 1e-6, ..cfg.problem.clone() }, ..cfg.clone() };
        let one = solve_by_subject_continuation(&strict, subject, c, &r, &progress).unwrap();
        assert!(!one.converged() && one.earlier_attempts.is_empty());
        assert_eq!(one.initial_guess, format!("{from} (subject continuation, step 1/3)"));
        assert!(!continuation_untried(&one), "a continuation is tried once");
        let all = solve_from_reference(&strict, subject, c, Some(&r), &progress).unwrap();
        let starts: Vec<&str> = all.earlier_attempts.iter().map(|a| a.initial_guess.as_str()).collect();
        assert_eq!(starts, [from.to_string(), format!("{from} (subject continuation, step 1/3)")]);
        assert_eq!(all.initial_guess, "winter_normal_walking.csv");
        // off: the start from the data follows the reference's directly
        let off = CorrelationConfig { subject_continuation_steps: 1, ..strict.clone() };
        assert_eq!(solve_from_reference(&off, subject, c, Some(&r), &progress).unwrap().earlier_attempts.len(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_nearest_speed_is_chosen_and_ties_go_to_the_first() {
        let speeds = [1.3, 1.8, 3.6, 4.3];
        assert_eq!(nearest_in_speed(speeds.iter(), 4.0, |v| **v), Some(&4.3));
        assert_eq!(nearest_in_speed([1.0, 2.0, 3.0].iter(), 1.5, |v| **v), Some(&1.0), "a tie");
        assert_eq!(nearest_in_speed(speeds.iter().filter(|v| **v > 5.0), 4.0, |v| **v), None);
    }

    #[test]
    fn a_speed_that_failed_is_solved_again_from_the_nearest_converged_one() {
        let dir = std::env::temp_dir().join(format!("correlation_second_pass_{}", std::process::id()));
        let cfg = CorrelationConfig {
            problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
            output: dir.clone(),
            ..Default::default()
        };
        let progress = crate::batch::JobProgress::quiet("test");
        let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
        let reference = reference_subject(&cfg).unwrap();
        let mut done = run_simulation(&cfg, &reference, slow, Start::Data, true, &progress).unwrap().record;
        done.status = "converged".into();
        let failed = run_simulation(&cfg, &reference, fast, Start::Data, true, &progress).unwrap().record;
        assert!(!failed.converged());
        let earlier = GroupRecord { subject: 0, gait: GaitKind::Walking, runs: vec![done.clone(), failed.clone()] };
        assert!(group_needs_second_pass(&earlier));
        let g = run_group(&cfg, &reference, &[fast, slow], true, Some(&earlier), &progress).unwrap();
        // the converged speed is kept as it was, the failed one solved from it
        assert_eq!(g.runs[0], done);
        let again = &g.runs[1];
        assert_eq!(again.initial_guess, "1.30 m/s solution");
        assert_eq!(again.earlier_attempts, vec![Attempt::of(&failed)]);
        assert!(!group_needs_second_pass(&g), "a speed is retried once");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_simulation_that_failed_twice_starts_from_the_subjects_own_solution() {
        let dir = std::env::temp_dir().join(format!("correlation_own_speed_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = CorrelationConfig {
            problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
            output: dir.clone(),
            ..Default::default()
        };
        let subjects = cfg.subjects.draw(&Gait2dParams::recommended()).unwrap();
        let s = &subjects[0];
        let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
        let t = build_tracking(&cfg, s, fast, &cfg.problem.stages[0]).unwrap();
        let mut plausible = record(s.id, fast.speed_m_per_s, 4.0, 4.0, true);
        plausible.solution = data_guess(&t, &cfg.problem_for(fast), &guess_data(GaitKind::Walking).unwrap());
        let mut failed = record(s.id, slow.speed_m_per_s, 4.0, 4.0, false);
        failed.status = "iteration_limit".into();
        let data = Attempt {
            initial_guess: "reference".into(),
            status: "iteration_limit".into(),
            iterations: 2,
            objective_value: 1.0,
            primal_infeasibility: 1.0,
            time_s: 1.0,
        };
        failed.earlier_attempts = vec![data];
        assert!(failed_twice(&failed) && !failed_twice(&plausible));
        let runs = dir.join("runs");
        std::fs::create_dir_all(&runs).unwrap();
        for r in [&plausible, &failed] {
            let g = GroupRecord { subject: s.id, gait: GaitKind::Walking, runs: vec![r.clone()] };
            let c = condition_of(&cfg, r).unwrap();
            std::fs::write(runs.join(format!("{}.json", run_id(s.id, c))), serde_json::to_string(&g).unwrap()).unwrap();
        }
        let jobs = vec![(run_id(s.id, slow), (s, vec![slow])), (run_id(s.id, fast), (s, vec![fast]))];
        let report = solve_failed_from_own_speeds(&cfg, &jobs, &runs, Shard::default(), 1).unwrap();
        assert_eq!((report.ran, report.errors.len()), (1, 0));
        let g: GroupRecord =
            serde_json::from_str(&std::fs::read_to_string(runs.join(format!("{}.json", run_id(s.id, slow)))).unwrap())
                .unwrap();
        let again = &g.runs[0];
        assert_eq!(again.initial_guess, "1.80 m/s solution of this subject");
        assert_eq!(again.earlier_attempts.len(), 2);
        assert!(!again.solution.is_empty() && !failed_twice(again), "tried once");
        // nothing left to do on a second pass
        let report = solve_failed_from_own_speeds(&cfg, &jobs, &runs, Shard::default(), 1).unwrap();
        assert_eq!(report.ran, 0);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn record(subject: usize, speed: f64, original: f64, cont: f64, plausible: bool) -> RunRecord {
        serde_json::from_value(serde_json::json!({
            "subject": subject, "gait": "walking", "speed_m_per_s": speed, "status": "converged",
            "initial_guess": "test", "stages": [], "time_s": 1.0, "objective_value": 0.0, "objective_terms": {},
            "cycle_duration_s": 1.0, "metabolic_rate_w_per_kg": {},
            "cost_of_transport_j_per_kg_m": { "UMB10": original, "CONT18": cont },
            "plausibility": { "plausible": plausible, "reasons": [], "min_point_grf_y_bw": 0.0,
                              "stance_phases": [1, 1], "flight_nodes": 0, "max_penetration_m": 0.0 },
            "energy_model_errors": {}, "trajectory_csv": "x.csv",
        }))
        .unwrap()
    }

    #[test]
    fn correlation_uses_subjects_with_two_usable_simulations() {
        let mut rs = Vec::new();
        for s in 1..=3 {
            for (k, v) in [1.3, 1.8, 3.6].into_iter().enumerate() {
                let x = 3.0 + k as f64 + 0.1 * s as f64;
                rs.push(record(s, v, x, 1.1 * x + 0.01 * (k * s) as f64, true));
            }
        }
        // subject 4: one plausible simulation only, an outlier that must not count
        rs.push(record(4, 1.3, 10.0, 0.0, true));
        rs.push(record(4, 1.8, 11.0, 50.0, false));
        let (r, rms) = cot_rm_corr(&rs, "UMB10", "CONT18").unwrap();
        assert_eq!((r.subjects, r.observations), (3, 9));
        assert!(r.r > 0.99 && (r.slope - 1.1).abs() < 0.05, "{r:?}");
        assert!(rms > 0.0);
    }

    #[test]
    fn foot_grf_is_the_sum_of_the_contact_points() {
        let model = Gait2d::new(Gait2dParams::recommended());
        let mut x = vec![0.0; 50];
        x[1] = 0.92; // feet slightly in the ground
        let grf = foot_grf(&model, &x);
        let loads = crate::gait::contact_loads(&model, &x);
        let right: f64 = loads[..2].iter().map(|l| l.0).sum();
        assert!((grf[0][1] - right).abs() < 1e-9 * right.abs().max(1.0), "{} vs {right}", grf[0][1]);
    }
}
