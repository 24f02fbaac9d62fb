//! The correlation study's settings.

use super::data::{Condition, GaitKind, TrackingSettings};
use crate::error::StudyError;
use crate::gait_problem::{GaitProblemConfig, GaitStage, PlausibilityLimits};
use crate::subjects::SubjectDistribution;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
    /// (from the data, no give-up): the reference's running at 3.6 m/s
    /// converged in 1103 iterations (at 1000 it had a violation of ~1e-2 and a falling
    /// objective), 4.3 m/s from it in 303; walking 1.3 m/s in 824.
    pub reference_max_iter: usize,
    /// Stages on coarser meshes run before `problem.stages` when a simulation starts from
    /// the tracked data (the reference subject's first speed of each gait, and a subject's
    /// retry from the data), each from the solution of the one before
    /// ([`GaitStage::nodes`]). A stage on a mesh at least as fine as the problem's is left
    /// out. Not part of the settings a folder is tied to: the last stage is the problem's,
    /// so a converged solution is a solution of the same problem whatever came before.
    /// Measured (reference subject, from the data, the 30-node problem's one stage alone
    /// against this default): walking 1.3 m/s 1 549 iterations and 1 172.8 s against
    /// 133 + 58 iterations and 29.2 s (objective 0.38490 against 0.38541); running 3.6 m/s
    /// 825 iterations and 290.9 s against 628 + 35 and 210.0 s (4.0722 against 4.1337),
    /// all plausible.
    pub data_guess_stages: Vec<GaitStage>,
    /// Solve a subject again from the data when its solve from the reference's solution
    /// does not converge (the record lists the earlier attempt).
    pub retry_from_data: bool,
    /// Steps of the subject continuation that follows a failed start from the reference's
    /// solution, before the start from the data: the subject solved at k/steps of the way
    /// from the reference subject for k = 1, …, steps ([`Subject::toward`](crate::subjects::Subject::toward)), each step from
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
                bounds: crate::gait_problem::GaitBounds {
                    hip_x_band_m: 1.0,
                    activation: [-0.5, 1.0],
                    ..Default::default()
                },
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
            data_guess_stages: vec![GaitStage { nodes: Some(15), ..GaitStage::new(1e-3, 0.0) }],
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

    /// Read a TOML config file ([`Self::from_toml`]); its errors name the file.
    ///
    /// # Errors
    /// See [`crate::config_file::read`].
    pub fn read(path: &std::path::Path) -> Result<Self, StudyError> {
        crate::config_file::read(path, Self::from_toml)
    }

    /// Parse a TOML config; unknown keys are errors ([`crate::config_file::parse`]).
    ///
    /// # Errors
    /// The TOML error with the file named.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, StudyError> {
        crate::config_file::parse(text, file)
    }

    /// Check every setting.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), StudyError> {
        self.subjects.validate()?;
        if self.conditions.is_empty() {
            return Err(StudyError::setting("conditions", "needs at least one condition"));
        }
        let [lo, hi] = self.duration_range;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= 1.0 && 1.0 <= hi) {
            return Err(StudyError::setting(
                "duration_range",
                format!("must be [lo, hi] with 0 < lo ≤ 1 ≤ hi, got [{lo}, {hi}]"),
            ));
        }
        for (k, s) in self.data_guess_stages.iter().enumerate() {
            GaitProblemConfig { stages: vec![*s], ..self.problem.clone() }
                .validate()
                .map_err(|e| e.within(format!("data_guess_stages[{k}]")))?;
        }
        for (k, c) in self.conditions.iter().enumerate() {
            self.problem_from_data(c).validate().map_err(|e| e.within(format!("conditions[{k}] ({})", c.label())))?;
            // a condition's label names its files: two that print alike would share them
            if let Some(j) = self.conditions[..k].iter().position(|d| d.label() == c.label()) {
                return Err(StudyError::setting(
                    format!("conditions[{k}]"),
                    format!(
                        "({} m/s) names the same files as conditions[{j}] ({} m/s): `{}` (speeds are told apart \
                         to 0.01 m/s)",
                        c.speed_m_per_s,
                        self.conditions[j].speed_m_per_s,
                        c.label()
                    ),
                ));
            }
        }
        let t = &self.tracking;
        if !(t.effort_weight.is_finite() && t.effort_weight >= 0.0) {
            return Err(StudyError::setting("tracking.effort_weight", format!("must be ≥ 0, got {}", t.effort_weight)));
        }
        if !(t.angle_sd_floor_deg > 0.0 && t.grf_sd_floor_bw > 0.0) {
            return Err(StudyError::setting(
                "tracking.angle_sd_floor_deg and tracking.grf_sd_floor_bw",
                "must be positive",
            ));
        }
        self.plausibility.validate()?;
        if !(self.running_max_penetration_m.is_finite() && self.running_max_penetration_m > 0.0) {
            return Err(StudyError::setting(
                "running_max_penetration_m",
                format!("must be positive, got {}", self.running_max_penetration_m),
            ));
        }
        models::metabolics::AnyEnergyModel::from_name(&self.original_model, 1e-3)
            .map_err(|e| StudyError::model("original_model", e))?;
        for (k, g) in self.give_up.iter().enumerate() {
            if g.iteration == 0 || !(g.violation.is_finite() && g.violation > 0.0) {
                return Err(StudyError::setting(
                    format!("give_up[{k}]"),
                    format!(
                        "needs a positive iteration and a positive violation, got iteration {} and violation {}",
                        g.iteration, g.violation
                    ),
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

    /// The problem of a condition ([`Self::problem_for`]) as a solve from the tracked data
    /// runs it: the [`Self::data_guess_stages`] on meshes coarser than the problem's, then
    /// the problem's stages.
    pub fn problem_from_data(&self, c: &Condition) -> GaitProblemConfig {
        let mut p = self.problem_for(c);
        let coarse = self.data_guess_stages.iter().filter(|s| s.mesh_nodes(p.nodes) < p.nodes);
        p.stages = coarse.chain(&p.stages).copied().collect();
        p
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

impl CorrelationConfig {
    /// This configuration with the iteration limit of a start from the reference's solution.
    pub(super) fn capped_for_reference(&self) -> CorrelationConfig {
        let mut capped = self.clone();
        if self.reference_start_max_iter > 0 {
            capped.problem.max_iter_per_stage = self.reference_start_max_iter.min(self.problem.max_iter_per_stage);
        }
        capped
    }
}
