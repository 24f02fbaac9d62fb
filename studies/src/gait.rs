//! Study B: predictive gait with the 9-DOF, 16-muscle gait2d model from random initial
//! guesses, minimum metabolic rate versus minimum effort (`studies.md` §3).
//!
//! The problem: one half cycle of a left/right symmetric gait on 30 backward-Euler nodes,
//! closed by the mirror map (the node after the last is the first node with left and
//! right swapped and the hip moved forward by v·T/2), solved in three stages (ε and
//! regularisation homotopy), each warm-started from the last. [`solve_start`] runs one
//! seeded start through its stages; the binary `gait` runs batches of them through
//! [`crate::batch`].

use ad::{Element, ElementSum, Scalar, VectorFn};
use models::gait2d::{Gait2d, Gait2dParams, MuscleEnergyPart};
use models::metabolics::AnyEnergyModel;
use models::{element_sum_rows, sum_parts, Model, Part};
use serde::{Deserialize, Serialize};
use solvers::{Nlp, Observer, Sqp, SqpSettings, SqpStatus};
use std::sync::Arc;
use std::time::Instant;
use transcription::{Boundary, Goal, IntervalPoint, OcpProblem, StateMap, Transcription};

/// Which objective a start minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum GaitObjective {
    /// 1/T ∫ Σ_j a_j² dt.
    Effort,
    /// 1/(T·M) ∫ Σ_j m_j Ė_j dt under the continuous model (CONT18).
    Metabolic,
}

impl GaitObjective {
    /// The name used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Effort => "effort",
            Self::Metabolic => "metabolic",
        }
    }
    /// Parse `effort` or `metabolic`.
    ///
    /// # Errors
    /// A message naming the accepted values.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "effort" => Ok(Self::Effort),
            "metabolic" => Ok(Self::Metabolic),
            other => Err(format!("unknown objective `{other}` (known: effort, metabolic)")),
        }
    }
}

/// a² of one activation: an element of the effort goal.
#[derive(Clone, Debug)]
struct Squared;

impl VectorFn for Squared {
    fn n_in(&self) -> usize {
        1
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        y[0] = x[0] * x[0];
    }
}

/// Muscular effort Σ_j a_j² (Eq. 11 of the paper summed over the 16 muscles), one element
/// per muscle.
#[derive(Clone, Debug, Default)]
pub struct GaitEffort;

impl Goal<Gait2d> for GaitEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &Gait2d, p: &IntervalPoint<'_, D>) -> D {
        (34..50).fold(D::cst(0.0), |s, i| s + p.x[i] * p.x[i])
    }
    fn elements(&self, model: &Gait2d) -> Option<Arc<ElementSum>> {
        let n_point = 2 * model.layout().states.len() + model.layout().controls.len();
        let probes = [vec![0.3], vec![0.7]];
        let el = (0..16).map(|j| Element::new(Squared, vec![34 + j], vec![0], &probes)).collect();
        Some(Arc::new(ElementSum::new(n_point, 1, el)))
    }
}

/// The whole-body metabolic rate Σ_j m_j Ė_j / M [W/kg] under an energy model, one part
/// per muscle (the same parts give the value and the structured derivatives).
pub struct GaitMetabolic {
    parts: Vec<Part<MuscleEnergyPart<AnyEnergyModel>>>,
    elements: Arc<ElementSum>,
}

impl GaitMetabolic {
    /// The goal for `model` under `energy`.
    pub fn new(model: &Gait2d, energy: &AnyEnergyModel) -> Self {
        let parts = model.metabolic_parts(energy);
        let elements = Arc::new(element_sum_rows(model.layout(), &parts, 1));
        Self { parts, elements }
    }
}

impl Goal<Gait2d> for GaitMetabolic {
    fn name(&self) -> &str {
        "metabolic"
    }
    fn integrand<D: Scalar>(&self, _: &Gait2d, p: &IntervalPoint<'_, D>) -> D {
        let mut out = [D::cst(0.0)];
        sum_parts(&self.parts, p.x, p.xdot, p.u, &mut out);
        out[0]
    }
    fn elements(&self, _: &Gait2d) -> Option<Arc<ElementSum>> {
        Some(self.elements.clone())
    }
}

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
    /// ([`Transcription::refine_from`]).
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
    /// acceptable level (213 iterations, dual infeasibility 2.4e-5). It was −0.5 until
    /// 2026-12-19, which the metabolic problem exploits from random guesses: an activation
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
    fn validate(&self) -> Result<(), String> {
        let pair = |name: &str, b: [f64; 2]| {
            if b.iter().all(|v| v.is_finite()) && b[0] < b[1] {
                Ok(())
            } else {
                Err(format!("bounds.{name} must be finite with lower < upper, got {b:?}"))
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
            return Err(format!("bounds.fibre_length must be positive, got {:?}", self.fibre_length));
        }
        if let Some(v) = self.min_vertical_grf_bw {
            if !(v.is_finite() && v <= 0.0) {
                return Err(format!("bounds.min_vertical_grf_bw must be finite and at most 0 (body weights), got {v}"));
            }
        }
        for (name, v) in [
            ("hip_x_band_m", self.hip_x_band_m),
            ("linear_velocity_m_per_s", self.linear_velocity_m_per_s),
            ("angular_velocity_rad_per_s", self.angular_velocity_rad_per_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("bounds.{name} must be positive, got {v}"));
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
    /// metabolic goals of [`build`] are integrals over the half cycle divided by the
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
    /// without it. Measured (2026-12-19, effort, seeds 1–4, 150 iterations at y₀ = 5 cm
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
    pub fn kkt_factor(&self) -> Result<solvers::KktFactor, String> {
        match self.qp_factor.as_str() {
            "faer" => Ok(solvers::KktFactor::Faer),
            "qdldl" => Ok(solvers::KktFactor::Qdldl),
            other => Err(format!("qp_factor must be faer or qdldl, got {other:?}")),
        }
    }

    /// Check every setting before work starts.
    ///
    /// # Errors
    /// A message naming the bad setting and its value.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.speed_m_per_s.is_finite() && self.speed_m_per_s > 0.0) {
            return Err(format!("speed_m_per_s must be positive, got {}", self.speed_m_per_s));
        }
        if !(self.cycle_duration_s.is_finite() && self.cycle_duration_s > 0.0) {
            return Err(format!("cycle_duration_s must be positive, got {}", self.cycle_duration_s));
        }
        if let Some([lo, hi]) = self.cycle_duration_bounds_s {
            if !(lo.is_finite()
                && hi.is_finite()
                && lo > 0.0
                && lo <= self.cycle_duration_s
                && self.cycle_duration_s <= hi)
            {
                return Err(format!(
                    "cycle_duration_bounds_s must be positive and contain cycle_duration_s = {}, got [{lo}, {hi}]",
                    self.cycle_duration_s
                ));
            }
        }
        if self.nodes < 4 {
            return Err(format!("nodes must be at least 4, got {}", self.nodes));
        }
        if self.stages.is_empty() {
            return Err("stages: at least one stage is needed".into());
        }
        let lists = [("stages", &self.stages), ("random_guess_stages", &self.random_guess_stages)];
        for (list, s, k) in lists.iter().flat_map(|(l, v)| v.iter().enumerate().map(move |(k, s)| (*l, s, k))) {
            if !(s.epsilon.is_finite() && s.epsilon > 0.0) {
                return Err(format!("{list}[{k}].epsilon must be positive, got {}", s.epsilon));
            }
            if !(s.regularization.is_finite() && s.regularization >= 0.0) {
                return Err(format!("{list}[{k}].regularization must be ≥ 0, got {}", s.regularization));
            }
            if let Some(y0) = s.contact_y0_m {
                if !(y0.is_finite() && y0 > 0.0 && y0 <= 0.2) {
                    return Err(format!("{list}[{k}].contact_y0_m must be in (0, 0.2] m, got {y0}"));
                }
            }
            if s.max_iter == Some(0) {
                return Err(format!("{list}[{k}].max_iter must be at least 1"));
            }
            if let Some(n) = s.nodes {
                if n < 4 {
                    return Err(format!("{list}[{k}].nodes must be at least 4, got {n}"));
                }
            }
        }
        AnyEnergyModel::from_name(&self.energy_model, 1e-2).map_err(|e| format!("energy_model: {e}"))?;
        if self.max_iter_per_stage == 0 {
            return Err("max_iter_per_stage must be at least 1".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(format!("tolerance must be positive, got {}", self.tolerance));
        }
        if !(self.intermediate_tolerance.is_finite() && self.intermediate_tolerance > 0.0) {
            return Err(format!("intermediate_tolerance must be positive, got {}", self.intermediate_tolerance));
        }
        if !(self.stage_continue_violation.is_finite() && self.stage_continue_violation >= 0.0) {
            return Err(format!("stage_continue_violation must be ≥ 0, got {}", self.stage_continue_violation));
        }
        self.kkt_factor()?;
        if !(self.max_time_per_stage_s.is_finite() && self.max_time_per_stage_s >= 0.0) {
            return Err(format!("max_time_per_stage_s must be ≥ 0, got {}", self.max_time_per_stage_s));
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

/// The mirror map that closes the half cycle: left and right swapped, hip moved forward
/// by v·T/2 (a fixed shift, or v per second of the half cycle when the duration is free).
pub fn mirror_map(model: &Gait2d, cfg: &GaitProblemConfig) -> StateMap {
    let (xs, us) = model.mirror();
    let nx = model.layout().states.len();
    let (mut shift, mut per_second) = (vec![0.0; nx], vec![0.0; nx]);
    if cfg.cycle_duration_bounds_s.is_some() {
        per_second[0] = cfg.speed_m_per_s;
    } else {
        shift[0] = cfg.speed_m_per_s * cfg.half_cycle();
    }
    StateMap { x_index: xs, x_sign: vec![1.0; nx], x_shift: shift, x_shift_per_second: per_second, u_index: us }
}

/// The shift of each state through the mirror map at a half-cycle duration.
fn mirror_shift(map: &StateMap, half_cycle: f64) -> Vec<f64> {
    map.x_shift.iter().zip(&map.x_shift_per_second).map(|(s, p)| s + p * half_cycle).collect()
}

/// The transcribed gait problem of one stage.
///
/// # Errors
/// A message if the configuration is invalid or the problem cannot be transcribed.
pub fn build(
    cfg: &GaitProblemConfig,
    params: &Gait2dParams,
    objective: GaitObjective,
    stage: &GaitStage,
) -> Result<Transcription<Gait2d>, String> {
    let goal_weight = 1.0 / cfg.half_cycle(); // mean over the half cycle = mean over the cycle
    let energy = AnyEnergyModel::from_name(&cfg.energy_model, stage.epsilon).map_err(|e| e.to_string())?;
    build_with(cfg, params, stage, &mut |p| {
        match objective {
            GaitObjective::Metabolic => p.add_goal(GaitMetabolic::new(p.model(), &energy), goal_weight),
            GaitObjective::Effort => p.add_goal(GaitEffort, goal_weight),
        };
        Ok(())
    })
}

/// The gait problem of one stage with the objective terms that `goals` adds: the model,
/// mesh, mirror periodicity, bounds and the stage's regularisation are those of
/// [`build`] (which adds the effort or metabolic goal through this).
///
/// # Errors
/// A message if the configuration is invalid, `goals` fails or the problem cannot be
/// transcribed.
pub fn build_with(
    cfg: &GaitProblemConfig,
    params: &Gait2dParams,
    stage: &GaitStage,
    goals: &mut dyn FnMut(&mut OcpProblem<Gait2d>) -> Result<(), String>,
) -> Result<Transcription<Gait2d>, String> {
    let mut params = params.clone();
    if let Some(y0) = stage.contact_y0_m {
        params.contact.y0 = y0;
    }
    let model = Gait2d::new(params);
    let map = mirror_map(&model, cfg);
    let half = cfg.half_cycle();
    let nodes = stage.mesh_nodes(cfg.nodes);
    let mut p = OcpProblem::new(model, nodes, half);
    p.boundary(Boundary::Periodic(map));
    if let Some([lo, hi]) = cfg.cycle_duration_bounds_s {
        p.set_duration_bounds(0.5 * lo, 0.5 * hi);
    }
    goals(&mut p)?;
    if stage.regularization > 0.0 {
        p.add_regularization(stage.regularization);
    }
    let b = &cfg.bounds;
    let e = |e: transcription::ProblemError| e.to_string();
    let deg = std::f64::consts::PI / 180.0;
    p.set_bounds("trunk_y", b.hip_y_m[0], b.hip_y_m[1]).map_err(e)?;
    p.set_bounds("trunk_angle", b.trunk_deg[0] * deg, b.trunk_deg[1] * deg).map_err(e)?;
    for side in ["r", "l"] {
        p.set_bounds(&format!("hip_{side}"), b.hip_deg[0] * deg, b.hip_deg[1] * deg).map_err(e)?;
        p.set_bounds(&format!("knee_{side}"), b.knee_deg[0] * deg, b.knee_deg[1] * deg).map_err(e)?;
        p.set_bounds(&format!("ankle_{side}"), b.ankle_deg[0] * deg, b.ankle_deg[1] * deg).map_err(e)?;
    }
    let names: Vec<String> = p.model().layout().states.iter().map(|v| v.name.clone()).collect();
    for (i, name) in names.iter().enumerate() {
        if (9..11).contains(&i) {
            p.set_bounds(name, -b.linear_velocity_m_per_s, b.linear_velocity_m_per_s).map_err(e)?;
        } else if (11..18).contains(&i) {
            p.set_bounds(name, -b.angular_velocity_rad_per_s, b.angular_velocity_rad_per_s).map_err(e)?;
        } else if (18..34).contains(&i) {
            p.set_bounds(name, b.fibre_length[0], b.fibre_length[1]).map_err(e)?;
        } else if (34..50).contains(&i) {
            p.set_bounds(name, b.activation[0], b.activation[1]).map_err(e)?;
        }
    }
    if let Some(min_bw) = b.min_vertical_grf_bw {
        let params = &p.model().params;
        let min_n = min_bw * params.body.1 * params.gravity;
        p.add_path_constraint(VerticalGroundForce { min_n });
    }
    // hip x follows v·t within a band; fixed to 0 at the first node (translation)
    let h = p.step();
    for k in 0..nodes {
        let centre = cfg.speed_m_per_s * k as f64 * h;
        let (lo, hi) = if k == 0 { (0.0, 0.0) } else { (centre - b.hip_x_band_m, centre + b.hip_x_band_m) };
        p.set_node_bounds(k, "trunk_x", lo, hi).map_err(e)?;
    }
    p.transcribe().map_err(|e| e.to_string())
}

/// F_y ≥ `min_n` for each of the four contact points (heel and toe, right and left) at
/// every collocation point: [`GaitBounds::min_vertical_grf_bw`].
pub struct VerticalGroundForce {
    /// Lower bound \[N\].
    pub min_n: f64,
}

impl VerticalGroundForce {
    /// The vertical force on each contact point at the states `x` (positions and
    /// velocities; the force does not depend on accelerations), for any scalar.
    pub fn forces<D: Scalar>(model: &Gait2d, x: &[D]) -> [D; 4] {
        Self::loads(model, x).map(|(force, _)| force)
    }

    /// The vertical force and the depth below the ground of each contact point (the one
    /// computation behind this bound and [`contact_loads`]).
    fn loads<D: Scalar>(model: &Gait2d, x: &[D]) -> [(D, D); 4] {
        let zero = [D::cst(0.0); 9];
        let kin = model.kinematics(&x[..9], &x[9..18], &zero);
        model.contact_points(&kin).map(|(pos, vel)| (model.params.contact.force(pos[1], vel[0], vel[1])[1], -pos[1]))
    }
}

impl transcription::PathConstraint<Gait2d> for VerticalGroundForce {
    fn name(&self) -> &str {
        "vertical_grf"
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(self.min_n, f64::INFINITY); 4]
    }
    fn eval<D: Scalar>(&self, model: &Gait2d, p: &IntervalPoint<'_, D>, g: &mut [D]) {
        g.copy_from_slice(&Self::forces(model, p.x));
    }
}

/// How one stage of a start ended.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StageOutcome {
    /// ε of the stage.
    pub epsilon: f64,
    /// Regularisation weight of the stage.
    pub regularization: f64,
    /// Contact transition width of the stage \[m\] (none: the model's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_y0_m: Option<f64>,
    /// Nodes of the stage's mesh (none in records made before stages could have their own
    /// mesh: the problem's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<usize>,
    /// For a stage that did not converge: the constraint that is violated most at its end
    /// and by how much (scaled as in the NLP), e.g. `interval 1: eom_trunk_y (-8.2e1)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_constraint: Option<String>,
    /// Solver status (`converged`, `iteration_limit`, …).
    pub status: String,
    /// Why it failed, if it did.
    pub message: Option<String>,
    /// SQP iterations.
    pub iterations: usize,
    /// QP subproblems.
    pub qp_solves: usize,
    /// Objective at the end of the stage (with its regularisation).
    pub objective_value: f64,
    /// Final constraint violation (max norm).
    pub primal_infeasibility: f64,
    /// Final scaled dual infeasibility.
    pub dual_infeasibility: f64,
    /// Wall time \[s\].
    pub time_s: f64,
    /// Time in derivatives (gradient, Jacobian, convexified Hessian) \[s\].
    pub time_derivatives_s: f64,
    /// Time building QPs \[s\].
    pub time_qp_assembly_s: f64,
    /// Time inside clarabel \[s\].
    pub time_qp_solve_s: f64,
    /// Time building, factorising (faer) and solving Newton systems and projections \[s\]
    /// (none in records written before 2026-12-20, which lacked it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_newton_systems_s: Option<f64>,
    /// Time evaluating trial points (objective and constraints) \[s\] (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_trial_points_s: Option<f64>,
    /// Newton steps taken (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub newton_steps: Option<usize>,
    /// Interior-point iterations over the stage's QPs (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_iterations: Option<u64>,
    /// Sparse LDLᵀ factorisations of Newton systems and projections (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factorisations: Option<usize>,
}

/// The result of one start: its stages and the final point.
pub struct StartSolution {
    /// Each stage that was run.
    pub stages: Vec<StageOutcome>,
    /// The last stage's transcription and solution vector.
    pub transcription: Transcription<Gait2d>,
    /// NLP variables at the end.
    pub y: Vec<f64>,
    /// Status of the last stage run.
    pub status: SqpStatus,
    /// Wall time of all stages \[s\].
    pub time_s: f64,
}

/// Where a start begins.
pub enum InitialGuess {
    /// Every variable drawn uniformly within its bounds by a generator with this seed.
    Random(u64),
    /// [`data_guess`] from these data.
    Data(GaitData),
}

/// Run one start: an initial guess through every stage. `observer(stage)` gives the
/// iteration observer of each stage (progress display).
///
/// # Errors
/// A message if a stage's problem cannot be built; solver failures are statuses.
pub fn solve_start<'o>(
    cfg: &GaitProblemConfig,
    params: &Gait2dParams,
    objective: GaitObjective,
    guess: &InitialGuess,
    observer: &mut dyn FnMut(usize) -> Box<dyn Observer + 'o>,
) -> Result<StartSolution, String> {
    let cfg = &GaitProblemConfig { stages: cfg.stages_for(matches!(guess, InitialGuess::Random(_))), ..cfg.clone() };
    solve_stages(
        cfg,
        &mut |stage| build(cfg, params, objective, stage),
        &|t| match guess {
            InitialGuess::Random(seed) => random_guess(t, cfg, *seed),
            InitialGuess::Data(d) => data_guess(t, cfg, d),
        },
        observer,
    )
}

/// Solve one `stage` of `cfg` alone from the point `y0`, on the transcription `t` already
/// built for it ([`build`]): as [`solve_stages`] solves a stage after a change of mesh, with
/// no multipliers and a trust radius of 1. For re-solving a kept or written solution (the
/// `gait_last_stage` and `gait_from_solution` examples).
///
/// # Errors
/// As [`solve_stages`].
pub fn solve_stage_from<'o>(
    cfg: &GaitProblemConfig,
    stage: GaitStage,
    t: Transcription<Gait2d>,
    y0: Vec<f64>,
    observer: &mut dyn FnMut(usize) -> Box<dyn Observer + 'o>,
) -> Result<StartSolution, String> {
    let only = GaitProblemConfig { stages: vec![stage], restore_at_start: false, ..cfg.clone() };
    let mut built = Some(t);
    // solve_stages builds each stage once: the one stage takes the transcription given
    let mut build_stage = |_: &GaitStage| built.take().ok_or_else(|| "the stage was built already".to_string());
    solve_stages(&only, &mut build_stage, &|_| y0.clone(), observer)
}

/// Run the homotopy of `cfg.stages` on the problems `build_stage` makes, from the guess
/// `first_guess` gives on the first stage's transcription, each stage warm-started from
/// the last (point, multipliers, trust radius). [`solve_start`] is this with the effort
/// or metabolic problem; other objectives (tracking) use it directly.
///
/// # Errors
/// A message if a stage's problem cannot be built; solver failures are statuses.
pub fn solve_stages<'o>(
    cfg: &GaitProblemConfig,
    build_stage: &mut dyn FnMut(&GaitStage) -> Result<Transcription<Gait2d>, String>,
    first_guess: &dyn Fn(&Transcription<Gait2d>) -> Vec<f64>,
    observer: &mut dyn FnMut(usize) -> Box<dyn Observer + 'o>,
) -> Result<StartSolution, String> {
    cfg.validate()?;
    let start = Instant::now();
    let mut stages = Vec::new();
    let mut y: Option<Vec<f64>> = None;
    let mut lambda: Option<Vec<f64>> = None;
    let mut last: Option<(Transcription<Gait2d>, solvers::SqpResult)> = None;
    let mut radius: Option<f64> = None;
    for (s, stage) in cfg.stages.iter().enumerate() {
        let t = build_stage(stage)?;
        let y0 = match (y.take(), &last) {
            // mesh continuation: the last stage's solution interpolated onto this mesh; its
            // multipliers belong to the other mesh
            (Some(y), Some((prev, _))) if prev.nodes() != t.nodes() => {
                lambda = None;
                radius = None;
                t.refine_from(prev, &y).map_err(|e| format!("stage {}: {e}", s + 1))?
            }
            (Some(y), _) => y,
            (None, _) => first_guess(&t),
        };
        let tolerance = if s + 1 == cfg.stages.len() { cfg.tolerance } else { cfg.intermediate_tolerance };
        let settings = SqpSettings {
            max_iter: stage.max_iter.map_or(cfg.max_iter_per_stage, |m| m.min(cfg.max_iter_per_stage)),
            max_time_s: (cfg.max_time_per_stage_s > 0.0).then_some(cfg.max_time_per_stage_s),
            tol_primal: tolerance,
            tol_dual: tolerance,
            tol_compl: tolerance,
            restore_at_start: cfg.restore_at_start && s == 0,
            stall_window: cfg.penalty_stall_window,
            // Projections from any violation: measured from the Winter guess, effort
            // stage 1 ends at the acceptable level after 213 iterations (objective
            // 0.519947) instead of ~450 (0.520465) with the library's limit of 1e-2.
            projection_max_violation: f64::INFINITY,
            // A later stage starts near the radius the last one ended with: its solution
            // is feasible, and from a radius of 1 the first step of stage 2 took 13 trial
            // steps (25 QPs, 11.8 s) to shrink to an acceptable 4e-5 (measured from the
            // Winter guess, effort; the carry-over itself was not timed apart).
            initial_radius: radius.map_or(1.0, |r| (4.0 * r).min(1.0)),
            ..Default::default()
        };
        let mut obs = observer(s);
        let mut sqp = Sqp::new(settings.clone());
        sqp.qp.factor = cfg.kkt_factor()?;
        let r = sqp.solve_warm(&t, &y0, lambda.as_deref(), obs.as_mut());
        let message = match &r.status {
            SqpStatus::QpFailed(m) | SqpStatus::EvaluationError(m) => Some(m.clone()),
            _ => None,
        };
        stages.push(StageOutcome {
            epsilon: stage.epsilon,
            regularization: stage.regularization,
            contact_y0_m: stage.contact_y0_m,
            nodes: Some(t.nodes()),
            worst_constraint: (!r.status.is_solved()).then(|| worst_constraint(&t, &r.x)).flatten(),
            status: r.status.as_str().into(),
            message,
            iterations: r.stats.iterations,
            qp_solves: r.stats.qp_solves,
            objective_value: r.objective,
            primal_infeasibility: r.stats.primal_infeasibility,
            dual_infeasibility: r.stats.dual_infeasibility,
            time_s: r.stats.time_total,
            time_derivatives_s: r.stats.time_derivatives + r.stats.time_convexify,
            time_qp_assembly_s: r.stats.time_qp_assembly,
            time_qp_solve_s: r.stats.time_qp_solve,
            time_newton_systems_s: Some(r.stats.time_kkt),
            time_trial_points_s: Some(r.stats.time_functions),
            newton_steps: Some(r.stats.newton_steps),
            qp_iterations: Some(r.stats.qp_iterations),
            factorisations: Some(r.stats.factorisations),
        });
        // an earlier stage only gives the next one its guess: nearly feasible is enough; a
        // widened contact is another model, whose violation says little about the next
        // stage's, so its point is always handed on
        let usable = r.status.is_solved()
            || r.stats.primal_infeasibility <= cfg.stage_continue_violation
            || stage.contact_y0_m.is_some();
        y = Some(r.x.clone());
        // after a widened contact the next stage starts afresh from the point (as measured
        // in `random_guess_stages`' note): the multipliers and the trust radius belong to
        // the other model
        let soft = stage.contact_y0_m.is_some();
        lambda = (!soft).then(|| r.lambda.clone());
        radius = (!soft).then_some(r.stats.final_radius);
        let done = s + 1 == cfg.stages.len() || !usable;
        last = Some((t, r));
        if done {
            break;
        }
    }
    let (transcription, r) = last.ok_or("no stage was run")?;
    Ok(StartSolution { stages, transcription, y: r.x, status: r.status, time_s: start.elapsed().as_secs_f64() })
}

/// The most violated constraint row at `y`, named, with its signed excess over its bounds
/// (none if every row holds or the constraints cannot be evaluated).
pub fn worst_constraint(t: &Transcription<Gait2d>, y: &[f64]) -> Option<String> {
    let mut c = vec![0.0; t.m()];
    t.constraints(y, &mut c).ok()?;
    let b = t.bounds();
    let excess = |i: usize| -> f64 {
        if c[i] > b.g_upper[i] {
            c[i] - b.g_upper[i]
        } else if c[i] < b.g_lower[i] {
            c[i] - b.g_lower[i]
        } else {
            0.0
        }
    };
    let worst = (0..c.len()).max_by(|&i, &j| excess(i).abs().total_cmp(&excess(j).abs()))?;
    (excess(worst) != 0.0).then(|| format!("{} ({:.1e})", t.constraint_name(worst), excess(worst)))
}

/// The mean joint angles of a gait data file (`winter_normal_walking.csv` layout: a
/// `fraction` column over one cycle and `<joint>_angle_mean_rad` columns), as functions of
/// the cycle fraction, for the data-based initial guess.
pub struct GaitData {
    fraction: Vec<f64>,
    /// hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l.
    angles: Vec<[f64; 6]>,
}

/// The Winter (2009) normal-walking data shipped with the studies.
pub const WINTER_WALKING_CSV: &str = include_str!("../../data/winter_normal_walking.csv");

/// A CSV table of named numeric columns (the layout of the data files in `data/`:
/// one header row, `#` comment lines allowed). The one reader of those files.
pub struct DataTable {
    file: String,
    header: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl DataTable {
    /// Parse the CSV text of `file` (the name is for messages).
    ///
    /// # Errors
    /// An empty file, or a cell that is not a finite number, naming the file, row and column.
    pub fn parse(text: &str, file: &str) -> Result<Self, String> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
        let header: Vec<String> =
            lines.next().ok_or(format!("{file}: empty"))?.split(',').map(|h| h.trim().to_string()).collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (row, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').collect();
            for (c, col) in columns.iter_mut().enumerate() {
                let v = cells.get(c).and_then(|s| s.trim().parse::<f64>().ok()).filter(|x| x.is_finite());
                col.push(v.ok_or(format!("{file}: row {}: column `{}` is not a number", row + 2, header[c]))?);
            }
        }
        Ok(Self { file: file.into(), header, columns })
    }

    /// The values of a column.
    ///
    /// # Errors
    /// A missing column, naming the file.
    pub fn column(&self, name: &str) -> Result<&[f64], String> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|c| self.columns[c].as_slice())
            .ok_or(format!("{}: missing column `{name}`", self.file))
    }
}

impl GaitData {
    /// Parse the CSV text.
    ///
    /// # Errors
    /// A missing column or a value that is not a number, naming the file and row.
    pub fn parse(text: &str, file: &str) -> Result<Self, String> {
        let table = DataTable::parse(text, file)?;
        let fraction = cycle_fraction(&table)?;
        let joints = ["hip_flexion", "knee_angle", "ankle_angle"];
        let side = |s: &str| -> Result<Vec<&[f64]>, String> {
            joints.iter().map(|j| table.column(&format!("{j}_{s}_angle_mean_rad"))).collect()
        };
        let right = side("r")?;
        let angles = match side("l") {
            Ok(left) => (0..fraction.len())
                .map(|k| std::array::from_fn(|j| if j < 3 { right[j][k] } else { left[j - 3][k] }))
                .collect(),
            // right leg only (the P01 files): the left leg is the right half a cycle later
            Err(_) => {
                let r = Self {
                    fraction: fraction.clone(),
                    angles: (0..fraction.len()).map(|k| std::array::from_fn(|j| right[j % 3][k])).collect(),
                };
                fraction
                    .iter()
                    .map(|&f| {
                        let (now, later) = (r.angles_at(f), r.angles_at(f + 0.5));
                        std::array::from_fn(|j| if j < 3 { now[j] } else { later[j - 3] })
                    })
                    .collect()
            }
        };
        Ok(Self { fraction, angles })
    }

    /// The six joint angles at cycle fraction `f` (period 1, linear interpolation; past
    /// the last row the curve closes onto the first row one cycle later).
    pub fn angles_at(&self, f: f64) -> [f64; 6] {
        let (i, j, w) = cycle_interpolation(&self.fraction, f);
        std::array::from_fn(|c| (1.0 - w) * self.angles[i][c] + w * self.angles[j][c])
    }
}

/// The `fraction` column of a data file over one cycle.
///
/// # Errors
/// A missing column, or fractions that do not increase within one cycle.
pub(crate) fn cycle_fraction(table: &DataTable) -> Result<Vec<f64>, String> {
    let fraction = table.column("fraction")?.to_vec();
    if fraction.len() < 2
        || fraction.windows(2).any(|w| w[1] <= w[0])
        || fraction[fraction.len() - 1] >= fraction[0] + 1.0
    {
        return Err(format!("{}: `fraction` must increase over at least two rows within one cycle", table.file));
    }
    Ok(fraction)
}

/// Rows i, j and weight w such that a periodic (period 1) curve sampled at `fraction` is
/// (1 − w)·row i + w·row j at the cycle fraction `f`; past the last row it closes onto
/// the first one a cycle later.
pub(crate) fn cycle_interpolation(fraction: &[f64], f: f64) -> (usize, usize, f64) {
    let n = fraction.len();
    let f0 = fraction[0];
    let x = f0 + (f - f0).rem_euclid(1.0);
    let k = fraction.partition_point(|&v| v <= x);
    let (i, j, xi, xj) =
        if k >= n { (n - 1, 0, fraction[n - 1], f0 + 1.0) } else { (k - 1, k, fraction[k - 1], fraction[k]) };
    (i, j, (x - xi) / (xj - xi))
}

/// A seeded random guess: every variable uniform within its bounds, except the
/// activations, which are uniform in \[0, 1\] whatever their bounds (a guess must not
/// start from negative activations just because the bounds leave room for them).
pub fn random_guess(t: &Transcription<Gait2d>, cfg: &GaitProblemConfig, seed: u64) -> Vec<f64> {
    let mut y = t.random_guess(seed);
    let b = solvers::Nlp::bounds(t);
    let [lo, hi] = cfg.bounds.activation;
    let (to_lo, to_hi) = (lo.max(0.0), hi.min(1.0));
    // per node: 50 states (activations at 34..50), then 16 excitations
    let is_activation = |j: usize| (34..50).contains(&(j % 66));
    for (j, v) in y.iter_mut().enumerate().filter(|(j, _)| is_activation(*j)) {
        // the draw's position within the bounds, mapped onto [max(lo, 0), min(hi, 1)]
        let width = b.x_upper[j] - b.x_lower[j];
        let at = (*v - b.x_lower[j]) / width;
        let scale = width / (hi - lo);
        *v = (to_lo + at * (to_hi - to_lo)) / scale;
    }
    y
}

/// A data-based initial guess: joint angles from `data` at each node's cycle fraction,
/// hip moving at v with the lowest contact point on the ground, upright trunk, speeds by
/// differences, fibres at optimal length, activations and excitations 0.1.
pub fn data_guess(t: &Transcription<Gait2d>, cfg: &GaitProblemConfig, data: &GaitData) -> Vec<f64> {
    let model = t.problem().model();
    let n = t.nodes();
    let h = cfg.half_cycle() / n as f64;
    let q_at = |time: f64| {
        let a = data.angles_at(time / cfg.cycle_duration_s);
        let mut q = [0.0; 9];
        q[0] = cfg.speed_m_per_s * time;
        q[3..9].copy_from_slice(&a);
        let pts = model.stick_points(&q);
        let lowest = [4, 5, 8, 9].iter().map(|&i| pts[i][1]).fold(f64::INFINITY, f64::min);
        q[1] = -lowest;
        q
    };
    let values: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let time = k as f64 * h;
            let (q, qp, qm) = (q_at(time), q_at(time + h), q_at(time - h));
            let mut row = vec![0.0; 66];
            row[..9].copy_from_slice(&q);
            for i in 0..9 {
                row[9 + i] = (qp[i] - qm[i]) / (2.0 * h);
            }
            row[18..34].fill(1.0);
            row[34..50].fill(0.1);
            row[50..66].fill(0.1);
            row
        })
        .collect();
    let mut y = t.pack(&values);
    let b = solvers::Nlp::bounds(t);
    for (j, v) in y.iter_mut().enumerate() {
        *v = v.clamp(b.x_lower[j], b.x_upper[j]);
    }
    y
}

/// How far outside [0, 1] an activation may lie and still count as round-off of the
/// solver's feasibility tolerance when the energy models are evaluated on a solution.
const ACTIVATION_ROUNDOFF: f64 = 1e-3;

/// Energy models evaluated on every solution (the optimised one first).
pub const REPORTED_MODELS: [&str; 6] = ["CONT18", "UMB10", "UMB03", "KDB18", "BHA04", "MIN97"];

/// The full gait cycle of a half-cycle solution: the nodes, then the same nodes mirrored
/// (left and right swapped, hip moved by v·T/2), with collocation-point derivatives.
pub struct FullCycle {
    /// Time of each node over the cycle \[s\].
    pub time: Vec<f64>,
    /// (x, ẋ, u) at each node.
    pub points: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

/// Unfold a half-cycle solution into the whole cycle.
pub fn full_cycle(t: &Transcription<Gait2d>, y: &[f64], cfg: &GaitProblemConfig) -> FullCycle {
    let n = t.nodes();
    let points = t.collocation_points(y);
    let map = mirror_map(t.problem().model(), cfg);
    // Node k ≥ 1 is the collocation point of the interval ending at it (backward Euler).
    // The last interval ends at the mirrored node 0, i.e. at T/2: node 0 itself (at t = 0)
    // is that point mirrored back (ẋ and u too: the gait is symmetric).
    let half_cycle = t.duration(y);
    let shift = mirror_shift(&map, half_cycle);
    let (xe, xde, ue) = &points[n - 1];
    let mut node0 = (vec![0.0; xe.len()], vec![0.0; xde.len()], vec![0.0; ue.len()]);
    for i in 0..xe.len() {
        node0.0[map.x_index[i]] = xe[i] - shift[i];
        node0.1[map.x_index[i]] = xde[i];
    }
    for (i, &u) in ue.iter().enumerate() {
        node0.2[map.u_index[i]] = u;
    }
    let half: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> =
        std::iter::once(node0).chain((1..n).map(|k| points[k - 1].clone())).collect();
    let mut all = half.clone();
    for (x, xd, u) in &half {
        let xm: Vec<f64> = (0..x.len()).map(|i| x[map.x_index[i]] + shift[i]).collect();
        let xdm: Vec<f64> = (0..xd.len()).map(|i| xd[map.x_index[i]]).collect();
        let um: Vec<f64> = (0..u.len()).map(|i| u[map.u_index[i]]).collect();
        all.push((xm, xdm, um));
    }
    let h = half_cycle / n as f64;
    FullCycle { time: (0..2 * n).map(|k| k as f64 * h).collect(), points: all }
}

/// The plausibility check of a gait (`studies.md` §3; `solver_notes.md` lists the contact
/// exploits it catches).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Plausibility {
    /// Whether every check passed.
    pub plausible: bool,
    /// One sentence per failed check.
    pub reasons: Vec<String>,
    /// Most negative vertical force of any contact point [body weights].
    pub min_point_grf_y_bw: f64,
    /// Stance phases (cyclic runs of nodes with ground contact) of the right and left foot.
    pub stance_phases: [usize; 2],
    /// Nodes with neither foot on the ground.
    pub flight_nodes: usize,
    /// Deepest contact-point penetration \[m\] (positive: below the ground).
    pub max_penetration_m: f64,
}

/// Thresholds of the plausibility check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlausibilityLimits {
    /// A contact point's vertical force below −this × body weight is a pulling ground.
    pub max_pull_bw: f64,
    /// A foot is in stance where its vertical force exceeds this × body weight (0.05, i.e.
    /// ~36 N for 73.5 kg, within the 10–50 N thresholds of force-plate gait analysis).
    /// Measured: an effort gait from the Winter guess (stage 1, 30 nodes) with one clear
    /// stance per foot whose swing foot brushes the ground at 0.020–0.022 BW for three
    /// nodes of mid-swing, which a threshold of 0.02 counted as a second stance phase.
    pub stance_threshold_bw: f64,
    /// A stance phase ends only where the foot's force falls below this × body weight
    /// (0.025; hysteresis, so that a force flickering about the threshold is one stance
    /// phase). Measured: subject 2 of the correlation study walking at 1.8 m/s lands with
    /// 40 N, 30 N, then 419 N (threshold 36 N), one landing that a single threshold
    /// counted as two stance phases.
    pub stance_release_bw: f64,
    /// A contact point deeper than this is "deep in the ground" \[m\].
    pub max_penetration_m: f64,
    /// Whether flight phases are allowed (running).
    pub allow_flight: bool,
}

impl PlausibilityLimits {
    /// Check the thresholds.
    ///
    /// # Errors
    /// A message naming the bad threshold.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("plausibility.{name} must be positive, got {v}"))
            }
        };
        positive("max_pull_bw", self.max_pull_bw)?;
        positive("stance_threshold_bw", self.stance_threshold_bw)?;
        positive("stance_release_bw", self.stance_release_bw)?;
        positive("max_penetration_m", self.max_penetration_m)?;
        if self.stance_release_bw > self.stance_threshold_bw {
            return Err(format!(
                "plausibility.stance_release_bw ({}) must not exceed stance_threshold_bw ({})",
                self.stance_release_bw, self.stance_threshold_bw
            ));
        }
        Ok(())
    }

    /// Stance nodes of a foot's periodic vertical force \[N\] for a body weight `bw` \[N\]
    /// ([`stance_nodes`] with these thresholds).
    pub fn stance(&self, force: &[f64], bw: f64) -> Vec<bool> {
        stance_nodes(force, self.stance_threshold_bw * bw, self.stance_release_bw * bw)
    }
}

impl Default for PlausibilityLimits {
    fn default() -> Self {
        // quiet standing compresses the ground by ~4 mm per foot (k = 1e5 N/m)
        Self {
            max_pull_bw: 0.05,
            stance_threshold_bw: 0.05,
            stance_release_bw: 0.025,
            max_penetration_m: 0.02,
            allow_flight: false,
        }
    }
}

/// Vertical ground force \[N\] and depth below the ground \[m\] of each contact point at
/// the state `x` (positions then velocities), in the model's order: two points of the
/// right foot, then two of the left (point i belongs to foot i / 2).
pub fn contact_loads(model: &Gait2d, x: &[f64]) -> Vec<(f64, f64)> {
    VerticalGroundForce::loads(model, x).into_iter().collect()
}

/// Which nodes of a periodic force sequence are in stance: a stance phase starts where
/// the force exceeds `on` and lasts until it falls below `off` (≤ `on`); in between a node
/// keeps its predecessor's state, around the cycle.
pub fn stance_nodes(force: &[f64], on: f64, off: f64) -> Vec<bool> {
    let n = force.len();
    let decided = |f: f64| {
        if f > on {
            Some(true)
        } else if f < off {
            Some(false)
        } else {
            None
        }
    };
    let Some(k0) = (0..n).find(|&k| decided(force[k]).is_some()) else {
        return vec![false; n];
    };
    let mut state = vec![false; n];
    let mut current = decided(force[k0]).unwrap_or(false);
    for j in 0..n {
        let k = (k0 + j) % n;
        current = decided(force[k]).unwrap_or(current);
        state[k] = current;
    }
    state
}

/// Check a full cycle.
pub fn check_plausibility(model: &Gait2d, cycle: &FullCycle, limits: &PlausibilityLimits) -> Plausibility {
    let bw = model.params.body.1 * model.params.gravity;
    let mut min_point = f64::INFINITY;
    let mut max_pen = f64::NEG_INFINITY;
    let mut force: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for (x, _, _) in &cycle.points {
        let mut foot = [0.0; 2];
        for (i, (f, depth)) in contact_loads(model, x).into_iter().enumerate() {
            min_point = min_point.min(f / bw);
            max_pen = max_pen.max(depth);
            foot[i / 2] += f;
        }
        for s in 0..2 {
            force[s].push(foot[s]);
        }
    }
    let on = [limits.stance(&force[0], bw), limits.stance(&force[1], bw)];
    let runs = |v: &[bool]| {
        let n = v.len();
        if v.iter().all(|&b| b) {
            return 1;
        }
        (0..n).filter(|&k| v[k] && !v[(k + n - 1) % n]).count()
    };
    let stance = [runs(&on[0]), runs(&on[1])];
    let flight = (0..cycle.points.len()).filter(|&k| !on[0][k] && !on[1][k]).count();
    let mut reasons = Vec::new();
    if min_point < -limits.max_pull_bw {
        reasons.push(format!(
            "the ground pulls on a contact point ({:.2} body weights, limit −{})",
            min_point, limits.max_pull_bw
        ));
    }
    for (s, name) in ["right", "left"].iter().enumerate() {
        if stance[s] != 1 {
            reasons.push(format!("{name} foot has {} stance phases per cycle (expected 1)", stance[s]));
        }
    }
    if flight > 0 && !limits.allow_flight {
        reasons.push(format!("flight phase: {flight} nodes with neither foot on the ground"));
    }
    if max_pen > limits.max_penetration_m {
        reasons.push(format!(
            "a contact point is {:.1} mm deep in the ground (limit {:.0} mm)",
            max_pen * 1e3,
            limits.max_penetration_m * 1e3
        ));
    }
    Plausibility {
        plausible: reasons.is_empty(),
        reasons,
        min_point_grf_y_bw: min_point,
        stance_phases: stance,
        flight_nodes: flight,
        max_penetration_m: max_pen,
    }
}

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
) -> Result<GaitMetrics, String> {
    if let Some(j) = y.iter().position(|v| !v.is_finite()) {
        return Err(format!("the solution has a non-finite value at NLP variable {j}"));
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
