//! One start solved through its homotopy stages, each warm-started from the last.

use super::data::GaitData;
use super::guess::{data_guess, random_guess};
use super::objective::GaitObjective;
use super::problem::build;
use super::problem_config::{GaitProblemConfig, GaitStage};
use crate::error::StudyError;
use models::gait2d::{Gait2d, Gait2dParams};
use serde::{Deserialize, Serialize};
use solvers::{Nlp, Observer, Sqp, SqpSettings, SqpStats, SqpStatus};
use std::time::Instant;
use transcription::Transcription;

/// How one stage of a start ended: the stage, the solver's status (and why, for a
/// failure), the objective, and the solver's own statistics (`solver`: `iterations`,
/// `qp_solves`, `time_total`, … as [`SqpStats`] names them). A record's stages are read
/// with [`read_stages`], which also reads the layout of schema version 2 and before.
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
    #[serde(default)]
    pub message: Option<String>,
    /// Objective at the end of the stage (with its regularisation).
    pub objective_value: f64,
    /// The solver's counters and timings. In records of schema version 2 and before
    /// without the Newton-system timings, `time_kkt` and `time_functions` are NaN (not
    /// measured).
    pub solver: SqpStats,
}

impl StageOutcome {
    /// Whether the stage's record has every phase's timing (records of schema version 2
    /// and before may lack the Newton systems' and trial points').
    pub fn has_phase_timings(&self) -> bool {
        self.solver.time_kkt.is_finite() && self.solver.time_functions.is_finite()
    }
}

/// The statistics a stage record of schema version 2 and before kept beside its other
/// fields, under the solver's names.
const SCHEMA_2_STATS: [&str; 21] = [
    "iterations",
    "qp_solves",
    "primal_infeasibility",
    "dual_infeasibility",
    "newton_steps",
    "qp_iterations",
    "factorisations",
    "symbolic_analyses",
    "qp_kkt_dim",
    "qp_factor_nnz",
    "qp_retries",
    "qp_tight",
    "qp_tight_failed",
    "qp_tight_iterations",
    "feasibility_lps",
    "feasibility_lps_skipped",
    "newton_stalls",
    "projected_backtracks",
    "soc_tries",
    "soc_accepted",
    "soc_skipped",
];

/// The timings of schema version 2 and before, and the solver's names for them
/// (`time_derivatives_s` counted derivatives and convexification together).
const SCHEMA_2_TIMES: [(&str, &str); 7] = [
    ("time_s", "time_total"),
    ("time_derivatives_s", "time_derivatives"),
    ("time_qp_assembly_s", "time_qp_assembly"),
    ("time_qp_solve_s", "time_qp_solve"),
    ("time_newton_systems_s", "time_kkt"),
    ("time_trial_points_s", "time_functions"),
    ("time_qp_tight_s", "time_qp_tight"),
];

/// A stage record in the layout of schema version 2 and before (the statistics beside
/// the other fields, the timings named `time_s`, …) moved into today's (`solver`); the
/// oldest, without the Newton-step counters, get NaN for the timings they did not
/// measure.
fn upgrade_schema_2(stage: &mut serde_json::Map<String, serde_json::Value>) {
    use serde_json::Value;
    let mut solver = serde_json::Map::new();
    for key in SCHEMA_2_STATS {
        if let Some(v) = stage.remove(key) {
            solver.insert(key.to_string(), v);
        }
    }
    let timed = solver.contains_key("newton_steps");
    for (old, new) in SCHEMA_2_TIMES {
        if let Some(v) = stage.remove(old) {
            solver.insert(new.to_string(), v);
        }
    }
    for key in ["time_kkt", "time_functions"] {
        if !timed || !solver.contains_key(key) {
            solver.insert(key.to_string(), Value::String("NaN".into()));
        }
    }
    stage.insert("solver".into(), Value::Object(solver));
}

/// A record's stages, in any schema version: each stage without a `solver` object (the
/// layout of version 2 and before) moved into today's layout first.
///
/// # Errors
/// A stage that is not a stage record.
pub fn read_stages<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<StageOutcome>, D::Error> {
    use serde::de::Error as _;
    let stages = Vec::<serde_json::Value>::deserialize(d)?;
    stages
        .into_iter()
        .map(|mut stage| {
            if let serde_json::Value::Object(map) = &mut stage {
                if !map.contains_key("solver") {
                    upgrade_schema_2(map);
                }
            }
            crate::json_nonfinite::from_value(stage).map_err(D::Error::custom)
        })
        .collect()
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
        let defaults = SqpSettings::default();
        let settings = SqpSettings {
            termination: solvers::Termination {
                max_iter: stage.max_iter.map_or(cfg.max_iter_per_stage, |m| m.min(cfg.max_iter_per_stage)),
                max_time_s: (cfg.max_time_per_stage_s > 0.0).then_some(cfg.max_time_per_stage_s),
                tol_primal: tolerance,
                tol_dual: tolerance,
                tol_compl: tolerance,
                ..defaults.termination
            },
            restoration: solvers::Restoration { at_start: cfg.restore_at_start && s == 0, ..defaults.restoration },
            experimental: solvers::Experimental {
                penalty_watchdog_window: cfg.penalty_stall_window,
                ..defaults.experimental
            },
            // Projections from any violation: measured from the Winter guess, effort
            // stage 1 ends at the acceptable level after 213 iterations (objective
            // 0.519947) instead of ~450 (0.520465) with the library's limit of 1e-2.
            acceptance: solvers::Acceptance { projection_max_violation: f64::INFINITY, ..defaults.acceptance },
            // A later stage starts near the radius the last one ended with: its solution
            // is feasible, and from a radius of 1 the first step of stage 2 took 13 trial
            // steps (25 QPs, 11.8 s) to shrink to an acceptable 4e-5 (measured from the
            // Winter guess, effort; the carry-over itself was not timed apart).
            trust_region: solvers::TrustRegion {
                initial_radius: radius.map_or(1.0, |r| (4.0 * r).min(1.0)),
                ..defaults.trust_region
            },
            ..defaults
        };
        let mut obs = observer(s);
        let mut sqp = Sqp::new(settings.clone());
        sqp.qp.factor = cfg.kkt_factor()?;
        let r = sqp.solve_warm(&t, &y0, lambda.as_deref(), obs.as_mut());
        stages.push(StageOutcome {
            epsilon: stage.epsilon,
            regularization: stage.regularization,
            contact_y0_m: stage.contact_y0_m,
            nodes: Some(t.nodes()),
            worst_constraint: (!r.status.is_solved()).then(|| worst_constraint(&t, &r.x)).flatten(),
            status: r.status,
            message: r.message.clone(),
            objective_value: r.objective,
            solver: r.stats.clone(),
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

#[cfg(test)]
mod tests {
    use super::StageOutcome;
    use solvers::{SqpStats, SqpStatus};

    /// A record's `stages`, read as the records read them.
    #[derive(serde::Deserialize)]
    struct Stages {
        #[serde(deserialize_with = "super::read_stages")]
        stages: Vec<StageOutcome>,
    }

    fn read(stage: &str) -> StageOutcome {
        let text = format!(r#"{{"stages": [{stage}]}}"#);
        crate::json_nonfinite::from_str::<Stages>(&text).unwrap().stages.remove(0)
    }

    #[test]
    fn a_stage_reads_back_as_written_and_a_schema_2_stage_reads_with_its_timings_renamed() {
        let stage = StageOutcome {
            epsilon: 0.01,
            regularization: 0.012,
            contact_y0_m: None,
            nodes: Some(30),
            worst_constraint: None,
            status: SqpStatus::Acceptable,
            message: None,
            objective_value: 0.158,
            solver: SqpStats {
                iterations: 150,
                qp_solves: 90,
                time_total: 12.5,
                dual_infeasibility: f64::NAN,
                ..Default::default()
            },
        };
        let text = serde_json::to_string(&crate::json_nonfinite::to_value(&stage).unwrap()).unwrap();
        assert!(text.contains(r#""status":"acceptable""#) && text.contains(r#""time_total":12.5"#), "{text}");
        assert!(text.contains(r#""dual_infeasibility":"NaN""#), "{text}");
        let back = read(&text);
        assert!(back.solver.dual_infeasibility.is_nan());
        assert_eq!(
            StageOutcome { solver: SqpStats { dual_infeasibility: 0.0, ..back.solver.clone() }, ..back },
            StageOutcome { solver: SqpStats { dual_infeasibility: 0.0, ..stage.solver.clone() }, ..stage.clone() }
        );
        let old = r#"{"epsilon": 0.01, "regularization": 0.012, "nodes": 30, "status": "iteration_limit",
            "message": null, "iterations": 150, "qp_solves": 224, "objective_value": 1.9,
            "primal_infeasibility": null, "dual_infeasibility": 2e-7, "time_s": 30.0, "time_derivatives_s": 13.0,
            "time_qp_assembly_s": 0.5, "time_qp_solve_s": 10.0, "time_newton_systems_s": 4.0,
            "time_trial_points_s": 1.5, "newton_steps": 90, "qp_iterations": 1000}"#;
        let s = read(old);
        assert_eq!(
            (s.status, s.solver.iterations, s.solver.qp_solves, s.solver.newton_steps),
            (SqpStatus::IterationLimit, 150, 224, 90)
        );
        assert_eq!(
            (s.solver.time_total, s.solver.time_derivatives, s.solver.time_kkt, s.solver.time_functions),
            (30.0, 13.0, 4.0, 1.5)
        );
        assert_eq!((s.solver.qp_iterations, s.solver.dual_infeasibility), (1000, 2e-7));
        assert!(s.solver.primal_infeasibility.is_nan(), "null, written before NaN was kept, reads as NaN");
        assert!(s.has_phase_timings());
        // the oldest: no Newton-step counters, so no phase timings
        let s = read(&old.replace(r#", "newton_steps": 90"#, ""));
        assert!(!s.has_phase_timings() && s.solver.time_kkt.is_nan());
    }
}
