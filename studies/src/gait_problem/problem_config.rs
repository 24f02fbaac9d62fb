//! The settings of one gait problem: mesh, homotopy stages, bounds, solver options.

use crate::error::StudyError;
use models::metabolics::AnyEnergyModel;
use serde::{Deserialize, Serialize};

/// One stage of the homotopy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitStage {
    /// Smoothing ε of the continuous energy model.
    pub epsilon: f64,
    /// Weight of the first-order regularisation (0: none).
    pub regularization: f64,
    /// Transition width y₀ of the contact model in this stage \[m\] (none: the model's,
    /// 2 mm). Why a stage may widen it: with y₀ = 2 mm a foot 5 cm above the ground feels
    /// 2 N and a gradient of 40 N/m, so from a random guess the solver has no way to find
    /// the ground and settles in a "ballistic hop" (the body's weight carried by one large
    /// dynamics violation at a single node). With y₀ of a few centimetres the ground's force
    /// and its gradient reach a foot centimetres above it; the later stages return to the
    /// model's y₀.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_y0_m: Option<f64>,
    /// SQP iterations of this stage, at most `max_iter_per_stage` (none: that).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iter: Option<usize>,
    /// Nodes of this stage's mesh, at most the problem's `nodes` (none: those; see
    /// [`GaitStage::mesh_nodes`]). Mesh continuation: a stage on a coarser mesh finds the
    /// shape of the motion at a fraction of the cost per iteration, and the next stage
    /// starts from its solution interpolated onto its own mesh
    /// ([`Transcription::refine_from`](transcription::Transcription::refine_from)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<usize>,
}

impl GaitStage {
    /// A stage with the model's contact law, the problem's mesh and the common iteration
    /// limit.
    pub fn new(epsilon: f64, regularization: f64) -> Self {
        Self { epsilon, regularization, contact_y0_m: None, max_iter: None, nodes: None }
    }
    /// This stage on a mesh of `nodes` nodes instead of the problem's.
    pub fn on_mesh(self, nodes: usize) -> Self {
        Self { nodes: Some(nodes), ..self }
    }
    /// The nodes this stage runs on in a problem of `problem_nodes`: its own, never more.
    pub fn mesh_nodes(&self, problem_nodes: usize) -> usize {
        self.nodes.map_or(problem_nodes, |n| n.min(problem_nodes))
    }
    /// This stage with the contact transition widened to `y0` \[m\] for at most
    /// `max_iter` iterations.
    pub fn with_soft_contact(self, y0: f64, max_iter: usize) -> Self {
        Self { contact_y0_m: Some(y0), max_iter: Some(max_iter), ..self }
    }
}

/// Variable bounds of the gait problem (`studies.md` §3), in SI units and degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitBounds {
    /// Hip x within ± this of v·t at each node \[m\].
    pub hip_x_band_m: f64,
    /// Hip height \[m\].
    pub hip_y_m: [f64; 2],
    /// Trunk angle \[deg\].
    pub trunk_deg: [f64; 2],
    /// Hip angles \[deg\].
    pub hip_deg: [f64; 2],
    /// Knee angles \[deg\].
    pub knee_deg: [f64; 2],
    /// Ankle angles \[deg\].
    pub ankle_deg: [f64; 2],
    /// |horizontal and vertical velocity| \[m/s\].
    pub linear_velocity_m_per_s: f64,
    /// |angular velocity| \[rad/s\].
    pub angular_velocity_rad_per_s: f64,
    /// Normalised fibre length.
    pub fibre_length: [f64; 2],
    /// Activations. The default lower bound is −0.01, not 0: with excitations in \[0, 1\]
    /// the backward-Euler activation dynamics and the periodicity already keep every
    /// feasible activation in \[0, 1\] (each node's activation is a convex combination of
    /// the previous one and the excitation), so the feasible set is the same, but a bound
    /// of 0 is active wherever a muscle is off and makes those bounds degenerate (their
    /// gradients and the activation rows are dependent): measured from the Winter guess,
    /// effort stage 1 then never settles its active set for Newton steps and stops at the
    /// acceptable level (213 iterations, dual infeasibility 2.4e-5). At −0.5 the
    /// metabolic problem exploits it from random guesses: an activation
    /// jumps from −0.03 to −0.22 in one interval with the excitation at 0 (the muscle then
    /// pushes, and its negative heat rate lowers the objective while it decays back), one
    /// activation-dynamics row pays for it in the ℓ1 merit, and the start stalls at a
    /// violation of 1.8 (seeds 1 and 2, 600 iterations in the paper's stage 1). With −0.01
    /// seed 2 converged its three paper stages to violations ≤ 3e-5 (objective 2.867 W/kg).
    /// Random guesses draw activations in \[0, 1\].
    pub activation: [f64; 2],
    /// Lower bound on the vertical ground reaction force of every contact point at every
    /// collocation point, in body weights (e.g. −0.05), as a path constraint; none (the
    /// default, the paper's problem): unbounded. The contact model pulls (F_y < 0) where a
    /// point in the ground rises faster than 1/b = 1 m/s, and converged random starts use
    /// that (measured, effort with `gait_effort_coarse_mesh.toml`: 3 of seeds 1 and 46–50
    /// pull with −1.55 to −1.90 body weights); the plausibility check rejects them after
    /// the fact, this keeps the solver out of them. A config file writes "none" as `-inf`
    /// (TOML has no null), which reads as `None`.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "neg_infinity_is_none")]
    pub min_vertical_grf_bw: Option<f64>,
}

/// An optional lower bound where −∞ (the only way to write "no bound" in TOML) is none.
fn neg_infinity_is_none<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let v = Option::<f64>::deserialize(d)?;
    Ok(v.filter(|v| *v != f64::NEG_INFINITY))
}

impl Default for GaitBounds {
    fn default() -> Self {
        Self {
            hip_x_band_m: 0.5,
            hip_y_m: [0.6, 1.2],
            trunk_deg: [-30.0, 30.0],
            hip_deg: [-60.0, 90.0],
            knee_deg: [-150.0, 0.0],
            ankle_deg: [-60.0, 60.0],
            linear_velocity_m_per_s: 5.0,
            angular_velocity_rad_per_s: 20.0,
            fibre_length: [0.2, 2.0],
            activation: [-0.01, 1.0],
            min_vertical_grf_bw: None,
        }
    }
}

impl GaitBounds {
    fn validate(&self) -> Result<(), StudyError> {
        let pair = |name: &str, b: [f64; 2]| {
            if b.iter().all(|v| v.is_finite()) && b[0] < b[1] {
                Ok(())
            } else {
                Err(StudyError::setting(
                    format!("bounds.{name}"),
                    format!("must be finite with lower < upper, got {b:?}"),
                ))
            }
        };
        pair("hip_y_m", self.hip_y_m)?;
        pair("trunk_deg", self.trunk_deg)?;
        pair("hip_deg", self.hip_deg)?;
        pair("knee_deg", self.knee_deg)?;
        pair("ankle_deg", self.ankle_deg)?;
        pair("fibre_length", self.fibre_length)?;
        pair("activation", self.activation)?;
        if self.fibre_length[0] <= 0.0 {
            return Err(StudyError::setting(
                "bounds.fibre_length",
                format!("must be positive, got {:?}", self.fibre_length),
            ));
        }
        if let Some(v) = self.min_vertical_grf_bw {
            if !(v.is_finite() && v <= 0.0) {
                return Err(StudyError::setting(
                    "bounds.min_vertical_grf_bw",
                    format!("must be finite and at most 0 (body weights), got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("hip_x_band_m", self.hip_x_band_m),
            ("linear_velocity_m_per_s", self.linear_velocity_m_per_s),
            ("angular_velocity_rad_per_s", self.angular_velocity_rad_per_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StudyError::setting(format!("bounds.{name}"), format!("must be positive, got {v}")));
            }
        }
        Ok(())
    }
}

/// Everything one start needs: the problem and the solver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitProblemConfig {
    /// Walking speed v \[m/s\].
    pub speed_m_per_s: f64,
    /// Gait cycle duration T \[s\] (the half cycle lasts T/2); with
    /// `cycle_duration_bounds_s`, the initial duration.
    pub cycle_duration_s: f64,
    /// Make the cycle duration a variable within these bounds \[s\] (none: fixed). The
    /// speed is then imposed through the periodicity alone (the hip moves v·T/2 per half
    /// cycle for whatever T), as the correlation study needs. Note that the effort and
    /// metabolic goals of [`build`](super::build) are integrals over the half cycle divided by the
    /// *initial* half-cycle duration, so with a free duration they are (T/T₀) times the
    /// mean rate, not the mean; the correlation study's goals are node means and do not
    /// depend on T.
    pub cycle_duration_bounds_s: Option<[f64; 2]>,
    /// Backward-Euler nodes per half cycle.
    pub nodes: usize,
    /// Energy model of the metabolic objective.
    pub energy_model: String,
    /// The homotopy.
    pub stages: Vec<GaitStage>,
    /// Stages run before `stages` when a start begins from a random guess (none from a
    /// data guess): a contact continuation, the ground's reach widened and then narrowed
    /// ([`GaitStage::contact_y0_m`]). Not in the paper, whose IPOPT found the ground
    /// without it. Measured (effort, seeds 1–4, 150 iterations at y₀ = 5 cm
    /// then 150 at 1 cm then 150 at the model's 2 mm): without it no seed got below a
    /// violation of ~100 (a ballistic hop, every foot in the air at the end); with it
    /// seeds 1 and 3 reached violations of 1e-4 and 1e-3 with one stance phase per foot;
    /// starting at y₀ = 2 cm instead of 5 cm, seeds 1 and 2 stayed at 93 and 22 after 300
    /// iterations.
    pub random_guess_stages: Vec<GaitStage>,
    /// SQP iterations per stage.
    pub max_iter_per_stage: usize,
    /// Wall-time limit per stage \[s\] (0: none).
    pub max_time_per_stage_s: f64,
    /// Convergence tolerance of the last stage: constraint violation, scaled dual
    /// infeasibility and complementarity (1e-6, the paper's IPOPT tolerance).
    pub tolerance: f64,
    /// The same tolerance for the earlier stages (1e-3), whose solutions are only the next
    /// stage's starting point. Measured from the Winter guess, effort stage 1: converged
    /// at 1e-3 after 507 iterations (211 s); at 1e-6 the objective is the same to five
    /// digits from iteration ~420 on and the stage needs ~750 iterations.
    pub intermediate_tolerance: f64,
    /// Run a feasibility restoration (Levenberg–Marquardt) before the first stage.
    pub restore_at_start: bool,
    /// The SQP's penalty watchdog (`SqpSettings::stall_window`): ν rises tenfold when the
    /// violation has not fallen by 10 % over this many iterations (0: off).
    pub penalty_stall_window: usize,
    /// An earlier stage that stops short of convergence still hands its point to the next
    /// stage when its constraint violation (max norm) is at most this (1e-2). Measured: from
    /// the Winter guess stage 1 ends its 200 iterations at violations between 2e-5 and 1e-3
    /// with the objective still falling; 1e-6 would end the start there.
    pub stage_continue_violation: f64,
    /// Factorisation of clarabel's KKT systems: `faer` or `qdldl`. Measured per
    /// interior-point iteration: on this problem's stage 1 (40 iterations) faer 18.0–19.2 ms,
    /// QDLDL 15.9–18.1 ms; on the correlation study's tracking problem faer 20.6 ms, QDLDL
    /// 36.6 ms. Either changes the path the solves take (rounding), so results depend on it.
    pub qp_factor: String,
    /// Variable bounds.
    pub bounds: GaitBounds,
}

impl Default for GaitProblemConfig {
    fn default() -> Self {
        Self {
            speed_m_per_s: 1.325,
            cycle_duration_s: 1.1396,
            cycle_duration_bounds_s: None,
            nodes: 30,
            energy_model: "CONT18".into(),
            stages: vec![GaitStage::new(1e-2, 0.012), GaitStage::new(1e-2, 1.2e-4), GaitStage::new(1e-3, 0.0)],
            random_guess_stages: vec![
                GaitStage::new(1e-2, 0.012).with_soft_contact(0.05, 150),
                GaitStage::new(1e-2, 0.012).with_soft_contact(0.01, 300),
            ],
            max_iter_per_stage: 1000,
            max_time_per_stage_s: 0.0,
            tolerance: 1e-6,
            intermediate_tolerance: 1e-3,
            restore_at_start: false,
            penalty_stall_window: 0,
            stage_continue_violation: 1e-2,
            qp_factor: "faer".into(),
            bounds: GaitBounds::default(),
        }
    }
}

impl GaitProblemConfig {
    /// The settings with which the paper's 50-start study is solved best so far, the gait
    /// study's defaults (`GaitStudyConfig::default`): the problem's, plus **mesh
    /// continuation** (the contact continuation and stage 1 on 10 nodes, stage 2 on 15, the
    /// last stage on the problem's 30) and a bound of −0.05 body weights on every contact
    /// point's vertical ground force (`GaitBounds::min_vertical_grf_bw`), neither of which
    /// is in the paper. Measured over 50 random starts per objective: effort 50 converged
    /// (49 plausible), metabolic 40 (all plausible); without the bound 3 of the first 6
    /// converged effort starts let the ground pull on a foot, and on the single 30-node
    /// mesh a start took 2–3× as long (`docs/studies.md`).
    pub fn paper_study() -> Self {
        let coarse = |s: GaitStage| s.on_mesh(10);
        Self {
            random_guess_stages: vec![
                coarse(GaitStage::new(1e-2, 0.012).with_soft_contact(0.05, 150)),
                coarse(GaitStage::new(1e-2, 0.012).with_soft_contact(0.01, 300)),
            ],
            stages: vec![
                coarse(GaitStage::new(1e-2, 0.012)),
                GaitStage::new(1e-2, 1.2e-4).on_mesh(15),
                GaitStage::new(1e-3, 0.0),
            ],
            bounds: GaitBounds { min_vertical_grf_bw: Some(-0.05), ..GaitBounds::default() },
            ..Self::default()
        }
    }

    /// The QP factorisation `qp_factor` names.
    ///
    /// # Errors
    /// A name other than `faer` or `qdldl`.
    pub fn kkt_factor(&self) -> Result<solvers::KktFactor, StudyError> {
        match self.qp_factor.as_str() {
            "faer" => Ok(solvers::KktFactor::Faer),
            "qdldl" => Ok(solvers::KktFactor::Qdldl),
            other => Err(StudyError::setting("qp_factor", format!("must be faer or qdldl, got {other:?}"))),
        }
    }

    /// Check every setting before work starts.
    ///
    /// # Errors
    /// A message naming the bad setting and its value.
    pub fn validate(&self) -> Result<(), StudyError> {
        if !(self.speed_m_per_s.is_finite() && self.speed_m_per_s > 0.0) {
            return Err(StudyError::setting("speed_m_per_s", format!("must be positive, got {}", self.speed_m_per_s)));
        }
        if !(self.cycle_duration_s.is_finite() && self.cycle_duration_s > 0.0) {
            return Err(StudyError::setting(
                "cycle_duration_s",
                format!("must be positive, got {}", self.cycle_duration_s),
            ));
        }
        if let Some([lo, hi]) = self.cycle_duration_bounds_s {
            if !(lo.is_finite()
                && hi.is_finite()
                && lo > 0.0
                && lo <= self.cycle_duration_s
                && self.cycle_duration_s <= hi)
            {
                return Err(StudyError::setting(
                    "cycle_duration_bounds_s",
                    format!(
                        "must be positive and contain cycle_duration_s = {}, got [{lo}, {hi}]",
                        self.cycle_duration_s
                    ),
                ));
            }
        }
        if self.nodes < 4 {
            return Err(StudyError::setting("nodes", format!("must be at least 4, got {}", self.nodes)));
        }
        if self.stages.is_empty() {
            return Err(StudyError::setting("stages", "needs at least one stage"));
        }
        let lists = [("stages", &self.stages), ("random_guess_stages", &self.random_guess_stages)];
        for (list, s, k) in lists.iter().flat_map(|(l, v)| v.iter().enumerate().map(move |(k, s)| (*l, s, k))) {
            if !(s.epsilon.is_finite() && s.epsilon > 0.0) {
                return Err(StudyError::setting(
                    format!("{list}[{k}].epsilon"),
                    format!("must be positive, got {}", s.epsilon),
                ));
            }
            if !(s.regularization.is_finite() && s.regularization >= 0.0) {
                return Err(StudyError::setting(
                    format!("{list}[{k}].regularization"),
                    format!("must be ≥ 0, got {}", s.regularization),
                ));
            }
            if let Some(y0) = s.contact_y0_m {
                if !(y0.is_finite() && y0 > 0.0 && y0 <= 0.2) {
                    return Err(StudyError::setting(
                        format!("{list}[{k}].contact_y0_m"),
                        format!("must be in (0, 0.2] m, got {y0}"),
                    ));
                }
            }
            if s.max_iter == Some(0) {
                return Err(StudyError::setting(format!("{list}[{k}].max_iter"), "must be at least 1"));
            }
            if let Some(n) = s.nodes {
                if n < 4 {
                    return Err(StudyError::setting(
                        format!("{list}[{k}].nodes"),
                        format!("must be at least 4, got {n}"),
                    ));
                }
            }
        }
        AnyEnergyModel::from_name(&self.energy_model, 1e-2).map_err(|e| StudyError::model("energy_model", e))?;
        if self.max_iter_per_stage == 0 {
            return Err(StudyError::setting("max_iter_per_stage", "must be at least 1"));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(StudyError::setting("tolerance", format!("must be positive, got {}", self.tolerance)));
        }
        if !(self.intermediate_tolerance.is_finite() && self.intermediate_tolerance > 0.0) {
            return Err(StudyError::setting(
                "intermediate_tolerance",
                format!("must be positive, got {}", self.intermediate_tolerance),
            ));
        }
        if !(self.stage_continue_violation.is_finite() && self.stage_continue_violation >= 0.0) {
            return Err(StudyError::setting(
                "stage_continue_violation",
                format!("must be ≥ 0, got {}", self.stage_continue_violation),
            ));
        }
        self.kkt_factor()?;
        if !(self.max_time_per_stage_s.is_finite() && self.max_time_per_stage_s >= 0.0) {
            return Err(StudyError::setting(
                "max_time_per_stage_s",
                format!("must be ≥ 0, got {}", self.max_time_per_stage_s),
            ));
        }
        self.bounds.validate()
    }

    /// The stages a start runs: `random_guess_stages` then `stages` from a random guess,
    /// `stages` from a data guess.
    pub fn stages_for(&self, random_guess: bool) -> Vec<GaitStage> {
        let first = if random_guess { &self.random_guess_stages[..] } else { &[] };
        first.iter().chain(&self.stages).copied().collect()
    }

    /// Duration of the transcribed half cycle.
    pub fn half_cycle(&self) -> f64 {
        0.5 * self.cycle_duration_s
    }
}
