//! One reaching solve, and the coarse-to-fine sequence that reuses coarser solutions.

use super::config::ReachingConfig;
use super::goals::{ArmEffort, ArmMetabolic};
use super::problem::{build, evaluate, initial_guess};
use super::solution::{ReachingSolution, StageRecord};
use crate::error::StudyError;
use models::arm::TwoMuscleArm;
use models::metabolics::AnyEnergyModel;
use solvers::{ClarabelQp, Observer, Refinement, Sqp, SqpSettings};
use std::time::Instant;
use transcription::Transcription;

/// Observer that prints the iteration table with a prefix when verbose, else one line
/// every 100 iterations (solves take hundreds of iterations).
struct Progress {
    table: solvers::TablePrinter,
    verbose: bool,
    /// Time of each iteration's report since the solve began \[s\].
    times: Vec<f64>,
}

impl Progress {
    /// Median time from one iteration's report to the next \[s\] (NaN with none).
    fn median_iteration_s(&self) -> f64 {
        crate::gait::median(self.times.windows(2).map(|w| w[1] - w[0]).collect()).unwrap_or(f64::NAN)
    }
}

impl Observer for Progress {
    fn on_iter(&mut self, i: &solvers::IterInfo) -> std::ops::ControlFlow<()> {
        self.times.push(i.time);
        if self.verbose {
            return self.table.on_iter(i);
        }
        if i.iter > 0 && i.iter.is_multiple_of(100) {
            eprintln!(
                "    {}iteration {:>5}: objective {:.6e}, infeasibility {:.1e} (primal) {:.1e} (dual), {:.1} s",
                self.table.prefix, i.iter, i.objective, i.primal_inf, i.dual_inf, i.time
            );
        }
        std::ops::ControlFlow::Continue(())
    }
}

/// Solve one objective through its stages (ε schedule for the metabolic problem).
pub fn solve(cfg: &ReachingConfig, objective: &str, nodes: usize, name: &str) -> Result<ReachingSolution, StudyError> {
    solve_reusing(cfg, objective, nodes, name, &mut None)
}

/// The coarse-mesh stages of a solve. Every solve of one objective solves the same coarse
/// stages from the same guess, so a study's later solves of that objective start from these
/// instead of solving them again (measured: 3.1 s of each metabolic solve's 3.8–6.1 s).
#[derive(Clone, Debug)]
pub struct CoarseStages {
    objective: String,
    nodes: usize,
    /// The last coarse stage's result and ε.
    last: (solvers::SqpResult, Option<f64>),
    records: Vec<StageRecord>,
}

/// [`solve`], taking the coarse stages from `coarse` when it holds this objective's (their
/// records are then marked `reused` and their time is not counted again), and keeping
/// them there otherwise.
///
/// # Errors
/// As [`solve`].
pub fn solve_reusing(
    cfg: &ReachingConfig,
    objective: &str,
    nodes: usize,
    name: &str,
    coarse: &mut Option<CoarseStages>,
) -> Result<ReachingSolution, StudyError> {
    let defaults = SqpSettings::default();
    let settings = SqpSettings {
        termination: solvers::Termination { max_iter: cfg.max_iter, ..defaults.termination },
        newton: solvers::NewtonSteps { enabled: cfg.newton_steps, ..defaults.newton },
        ..defaults
    };
    let start = Instant::now();
    let eps_stages: Vec<Option<f64>> =
        if objective == "effort" { vec![None] } else { cfg.eps_schedule.iter().map(|&e| Some(e)).collect() };
    // every stage on the coarse mesh, then the last one on the full mesh
    let stages: Vec<(usize, Option<f64>)> = if cfg.coarse_nodes > 0 && cfg.coarse_nodes < nodes {
        let last = *eps_stages.last().expect("at least one stage");
        eps_stages.iter().map(|e| (cfg.coarse_nodes, *e)).chain([(nodes, last)]).collect()
    } else {
        eps_stages.iter().map(|e| (nodes, *e)).collect()
    };
    let build_stage = |n: usize, eps: Option<f64>| -> Result<Transcription<TwoMuscleArm>, StudyError> {
        match eps {
            None => build(n, cfg.duration, ArmEffort, 1.0 / cfg.duration),
            Some(e) => {
                let model = AnyEnergyModel::from_name(&cfg.preset, e).map_err(|e| StudyError::model("preset", e))?;
                build(n, cfg.duration, ArmMetabolic { model }, 1.0 / cfg.duration)
            }
        }
    };
    // An earlier stage only provides the next stage's initial guess: a feasible end short of
    // the dual tolerance is good enough for that (the final stage decides the status). An
    // infeasible end stops the continuation.
    let usable = |r: &solvers::SqpResult| {
        r.status.is_converged() || r.stats.primal_infeasibility <= settings.termination.tol_primal
    };
    let mut last: Option<(Transcription<TwoMuscleArm>, solvers::SqpResult, Option<f64>)> = None;
    let (mut iterations, mut qps) = (0, 0);
    let mut solver_stats = solvers::SqpStats::default();
    let mut records = Vec::new();
    let coarse_count = stages.iter().take_while(|(n, _)| *n != nodes).count();
    let mut first = 0;
    if let Some(c) = coarse.as_ref().filter(|c| coarse_count > 0 && c.objective == objective && c.nodes == stages[0].0)
    {
        let (r, eps) = c.last.clone();
        last = Some((build_stage(c.nodes, eps)?, r, eps));
        records = c.records.iter().map(|r| StageRecord { reused: true, ..r.clone() }).collect();
        first = coarse_count;
        if !last.as_ref().is_some_and(|(_, r, _)| usable(r)) {
            first = stages.len();
        }
    }
    for (s, &(n, eps)) in stages.iter().enumerate().skip(first) {
        let t = build_stage(n, eps)?;
        // the previous stage's solution: as it is on the same mesh (with its multipliers),
        // interpolated onto this mesh otherwise
        let (y0, lambda0) = match &last {
            None => (initial_guess(&t), None),
            Some((pt, pr, _)) if pt.nodes() == n => (pr.x.clone(), Some(pr.lambda.clone())),
            Some((pt, pr, _)) => {
                (t.refine_from(pt, &pr.x).map_err(|e| StudyError::problem(format!("{n} nodes"), e))?, None)
            }
        };
        let mut obs = Progress {
            table: solvers::TablePrinter::with_prefix(format!("[{name} stage {}] ", s + 1)),
            verbose: cfg.verbose,
            times: Vec::new(),
        };
        // clarabel refines every KKT solve here: the reaching QPs carry elastic penalties up
        // to 1e8 and are worse conditioned than the gait's. Measured with refinement only
        // on a retry (the solver's default), run after run: the 200-node effort solve took
        // 23.6 s and 392 iterations instead of 5.0 s and 263, and the 20-node metabolic
        // solve of the test pipeline stopped at the acceptable level instead of converging.
        let qp = ClarabelQp { refinement: Refinement::Always, ..ClarabelQp::default() };
        let r = Sqp { settings: settings.clone(), qp }.solve_warm(&t, &y0, lambda0.as_deref(), &mut obs);
        eprintln!(
            "  {name}: stage {}/{} ({n} nodes, {}): {} after {} iterations, {} QPs, objective {:.6}, {:.2} s",
            s + 1,
            stages.len(),
            eps.map_or("effort".to_string(), |e| format!("eps = {e:e}")),
            r.status.as_str(),
            r.stats.iterations,
            r.stats.qp_solves,
            r.objective,
            r.stats.time_total
        );
        iterations += r.stats.iterations;
        qps += r.stats.qp_solves;
        solver_stats += &r.stats;
        records.push(StageRecord {
            nodes: n,
            epsilon: eps,
            status: r.status,
            iterations: r.stats.iterations,
            objective_value: r.objective,
            solve_time_s: r.stats.time_total,
            median_iteration_s: obs.median_iteration_s(),
            reused: false,
        });
        let usable = usable(&r);
        if s + 1 == coarse_count {
            *coarse = Some(CoarseStages {
                objective: objective.into(),
                nodes: n,
                last: (r.clone(), eps),
                records: records.clone(),
            });
        }
        last = Some((t, r, eps));
        if !usable {
            break;
        }
    }
    let (t, r, eps) = last.ok_or_else(|| StudyError::run("no stage was run"))?;
    let eps_eval = eps.unwrap_or(*cfg.eps_schedule.last().unwrap_or(&1e-3));
    let (trajectory, metabolic_rate, peak_activation, peak_angular_acceleration) = evaluate(&t, &r.x, eps_eval)?;
    Ok(ReachingSolution {
        name: name.into(),
        objective: objective.into(),
        nodes,
        epsilon: eps,
        status: r.status,
        iterations,
        qp_solves: qps,
        solver_stats,
        solve_time_s: start.elapsed().as_secs_f64(),
        objective_value: r.objective,
        metabolic_rate,
        peak_activation,
        peak_angular_acceleration,
        infeasibility: (r.stats.primal_infeasibility, r.stats.dual_infeasibility),
        trajectory,
        stages: records,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(times: &[f64]) -> Progress {
        Progress { table: solvers::TablePrinter::with_prefix(String::new()), verbose: false, times: times.to_vec() }
    }

    #[test]
    fn the_median_iteration_leaves_out_the_setup_before_the_first_report() {
        // setup 5 s before iteration 0, then iterations of 1, 3 and 2 s
        assert_eq!(progress(&[5.0, 6.0, 9.0, 11.0]).median_iteration_s(), 2.0);
        assert_eq!(progress(&[5.0, 6.0, 9.0]).median_iteration_s(), 2.0);
        assert!(progress(&[5.0]).median_iteration_s().is_nan());
    }
}
