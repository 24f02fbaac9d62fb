//! Re-solve the gait problem from a solution on disk, e.g. under another energy model: the
//! last homotopy stage of a configuration, started from the first half cycle of a start's
//! full-cycle CSV (as the gait study writes them, `starts/<objective>_seedNNN.csv`).
//!
//! `cargo run --release -p studies --example gait_from_solution -- CSV OBJECTIVE [CONFIG]`
//!
//! What it is for: `docs/reproduction.md` re-solves the best metabolic solution with the
//! authors' threshold recruitment (`energy_model = "CONT18TR"` in CONFIG's `[problem]`),
//! to see how far the optimum moves when the model is the authors' code rather than the
//! paper's text. It prints the stage's outcome, the metabolic rate under every reported
//! model and the plausibility check, and writes the new solution's full cycle to
//! `results/gait_from_solution/<csv name>`.

use models::gait2d::Gait2dParams;
use studies::gait::GaitStudyConfig;
use studies::gait_problem::{build, evaluate, solve_stage_from, GaitObjective};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [csv, objective, rest @ ..] = &args[..] else {
        return Err("usage: gait_from_solution CSV OBJECTIVE [CONFIG]".into());
    };
    let objective = GaitObjective::parse(objective)?;
    let study = match rest.first() {
        Some(path) => GaitStudyConfig::read(std::path::Path::new(path))?,
        None => GaitStudyConfig::default(),
    };
    let GaitStudyConfig { problem: cfg, plausibility, .. } = study;
    cfg.validate()?;
    let last = *cfg.stages.last().ok_or("the configuration has no stage")?;
    let params = Gait2dParams::recommended();
    let trajectory =
        transcription::Trajectory::read_csv(std::path::Path::new(csv)).map_err(|e| format!("{csv}: {e}"))?;
    let t = build(&cfg, &params, objective, &last)?;
    let y0 = t.guess_from(&trajectory).map_err(|e| format!("{csv}: {e}"))?;
    println!("solving the last stage (ε {}, energy model {}) from {csv} ...", last.epsilon, cfg.energy_model);
    let r = solve_stage_from(&cfg, last, t, y0, &mut |_| Box::new(solvers::NoObserver))?;
    let s = &r.stages[0];
    println!(
        "{} after {} iterations, {:.1} s: objective {:.6}, violation {:.2e}, scaled dual infeasibility {:.2e}",
        s.status,
        s.solver.iterations,
        s.solver.time_total,
        s.objective_value,
        s.solver.primal_infeasibility,
        s.solver.dual_infeasibility
    );
    let m = evaluate(&r.transcription, &r.y, &cfg, last.epsilon, &plausibility)?;
    let rates: Vec<String> = m.metabolic_rate.iter().map(|(n, w)| format!("{n} {w:.4}")).collect();
    println!("metabolic rate [W/kg]: {}", rates.join(", "));
    println!(
        "plausible: {} (stance phases {:?}, flight nodes {}) {:?}",
        m.plausibility.plausible, m.plausibility.stance_phases, m.plausibility.flight_nodes, m.plausibility.reasons
    );
    let dir = std::path::Path::new("results/gait_from_solution");
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let name = std::path::Path::new(csv).file_name().ok_or("CSV has no file name")?;
    let out = dir.join(name);
    m.trajectory.write_csv(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
