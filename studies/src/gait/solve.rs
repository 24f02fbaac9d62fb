//! One start solved through its homotopy stages, each warm-started from the last.

use super::data::GaitData;
use super::guess::{data_guess, random_guess};
use super::objective::GaitObjective;
use super::problem::build;
use super::problem_config::{GaitProblemConfig, GaitStage};
use crate::error::StudyError;
use models::gait2d::{Gait2d, Gait2dParams};
use serde::{Deserialize, Serialize};
use solvers::{Nlp, Observer, Sqp, SqpSettings, SqpStatus};
use std::time::Instant;
use transcription::Transcription;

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
    /// Solver status (written `converged`, `iteration_limit`, …).
    pub status: SqpStatus,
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
    /// (none in older records, which lack it).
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
    /// Newton and projection systems built (ordering and symbolic factorisation; none in
    /// older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symbolic_analyses: Option<usize>,
    /// Rows of the QPs' KKT matrix in clarabel (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_kkt_dim: Option<usize>,
    /// Non-zeros of the factor L of that matrix (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_factor_nnz: Option<usize>,
    /// QPs solved a second time with iterative refinement (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_retries: Option<usize>,
    /// QPs solved without their elastic slacks, the attempts that fell back to the
    /// elastic QP, and the attempts' interior-point iterations and time \[s\]
    /// (`solvers::Experimental::tight_qps`; none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_tight: Option<usize>,
    /// See `qp_tight`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_tight_failed: Option<usize>,
    /// See `qp_tight`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_tight_iterations: Option<u64>,
    /// See `qp_tight`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_qp_tight_s: Option<f64>,
    /// Feasibility LPs of penalty steering solved (also in `qp_solves`), and those a
    /// bound showed to be redundant and left unsolved (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feasibility_lps: Option<usize>,
    /// See `feasibility_lps`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feasibility_lps_skipped: Option<usize>,
    /// Windows of Newton steps that did not halve the dual infeasibility and were
    /// followed by QP steps (`solvers::NewtonSteps::stall_window`; none in older
    /// records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub newton_stalls: Option<usize>,
    /// Rejected QP steps taken shortened and projected instead of solving a new QP
    /// (`solvers::Acceptance::projected_backtracking_trials`; none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projected_backtracks: Option<usize>,
    /// Second-order corrections tried (each a QP) and the steps they made acceptable
    /// (none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_tries: Option<usize>,
    /// See `soc_tries`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_accepted: Option<usize>,
    /// Corrections left out because the last ones failed
    /// (`solvers::Experimental::soc_skip_after_failures`; none in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_skipped: Option<usize>,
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
) -> Result<StartSolution, StudyError> {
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
) -> Result<StartSolution, StudyError> {
    let only = GaitProblemConfig { stages: vec![stage], restore_at_start: false, ..cfg.clone() };
    let mut built = Some(t);
    // solve_stages builds each stage once: the one stage takes the transcription given
    let mut build_stage = |_: &GaitStage| built.take().ok_or_else(|| StudyError::run("the stage was built already"));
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
    build_stage: &mut dyn FnMut(&GaitStage) -> Result<Transcription<Gait2d>, StudyError>,
    first_guess: &dyn Fn(&Transcription<Gait2d>) -> Vec<f64>,
    observer: &mut dyn FnMut(usize) -> Box<dyn Observer + 'o>,
) -> Result<StartSolution, StudyError> {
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
                t.refine_from(prev, &y).map_err(|e| StudyError::problem(format!("stage {}", s + 1), e))?
            }
            (Some(y), _) => y,
            (None, _) => first_guess(&t),
        };
        let tolerance = if s + 1 == cfg.stages.len() { cfg.tolerance } else { cfg.intermediate_tolerance };
        let mut settings = SqpSettings::default();
        settings.termination = solvers::Termination {
            max_iter: stage.max_iter.map_or(cfg.max_iter_per_stage, |m| m.min(cfg.max_iter_per_stage)),
            max_time_s: (cfg.max_time_per_stage_s > 0.0).then_some(cfg.max_time_per_stage_s),
            tol_primal: tolerance,
            tol_dual: tolerance,
            tol_compl: tolerance,
            ..Default::default()
        };
        settings.restoration.at_start = cfg.restore_at_start && s == 0;
        settings.experimental.penalty_watchdog_window = cfg.penalty_stall_window;
        // Projections from any violation: measured from the Winter guess, effort
        // stage 1 ends at the acceptable level after 213 iterations (objective
        // 0.519947) instead of ~450 (0.520465) with the library's limit of 1e-2.
        settings.acceptance.projection_max_violation = f64::INFINITY;
        // A later stage starts near the radius the last one ended with: its solution
        // is feasible, and from a radius of 1 the first step of stage 2 took 13 trial
        // steps (25 QPs, 11.8 s) to shrink to an acceptable 4e-5 (measured from the
        // Winter guess, effort; the carry-over itself was not timed apart).
        settings.trust_region.initial_radius = radius.map_or(1.0, |r| (4.0 * r).min(1.0));
        let mut obs = observer(s);
        let mut sqp = Sqp::new(settings.clone());
        sqp.qp.factor = cfg.kkt_factor()?;
        let r = sqp.solve_warm(&t, &y0, lambda.as_deref(), obs.as_mut());
        let message = r.message.clone();
        stages.push(StageOutcome {
            epsilon: stage.epsilon,
            regularization: stage.regularization,
            contact_y0_m: stage.contact_y0_m,
            nodes: Some(t.nodes()),
            worst_constraint: (!r.status.is_solved()).then(|| worst_constraint(&t, &r.x)).flatten(),
            status: r.status,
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
            symbolic_analyses: Some(r.stats.symbolic_analyses),
            qp_kkt_dim: Some(r.stats.qp_kkt_dim),
            qp_factor_nnz: Some(r.stats.qp_factor_nnz),
            qp_retries: Some(r.stats.qp_retries),
            qp_tight: Some(r.stats.qp_tight),
            qp_tight_failed: Some(r.stats.qp_tight_failed),
            qp_tight_iterations: Some(r.stats.qp_tight_iterations),
            time_qp_tight_s: Some(r.stats.time_qp_tight),
            feasibility_lps: Some(r.stats.feasibility_lps),
            feasibility_lps_skipped: Some(r.stats.feasibility_lps_skipped),
            newton_stalls: Some(r.stats.newton_stalls),
            projected_backtracks: Some(r.stats.projected_backtracks),
            soc_tries: Some(r.stats.soc_tries),
            soc_accepted: Some(r.stats.soc_accepted),
            soc_skipped: Some(r.stats.soc_skipped),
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
    let (transcription, r) = last.ok_or_else(|| StudyError::run("no stage was run"))?;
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
