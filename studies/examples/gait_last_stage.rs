//! The last homotopy stage of one random gait start, alone: a profiling harness for the
//! solver's end phase, where a start spends most of its time (e.g. ~90 of ~130 s of an
//! effort start with `studies/configs/gait_effort_coarse_mesh.toml`).
//!
//! `cargo run --release -p studies --example gait_last_stage -- OBJECTIVE SEED [CONFIG] [--table]`
//!
//! CONFIG is a gait study configuration (as for `--bin gait -- --config`; default: the
//! study's defaults). The first run solves every stage but the last from the random guess
//! SEED and keeps the point in `results/gait_last_stage/` (keyed by objective, seed and the
//! problem settings); later runs start from that file, so a solver change can be measured on
//! the same last stage in ~1–2 minutes instead of a whole start. The stage is solved by
//! [`solve_stage_from`], as a whole start solves a stage after a change of mesh: from the
//! point (interpolated if the meshes differ), without multipliers, from a trust radius of 1. A later stage on the
//! same mesh would carry multipliers and radius over in a whole start, so there the numbers
//! differ from a start's. Caveat, measured: a solver change that speeds this stage up can
//! slow whole starts down, because it changes the earlier stages' paths too (12 instead of 6
//! Newton line-search trials: this stage from seed 1's point 97 → 52 s; whole starts, seed 1
//! 1139 instead of 1018 iterations, seed 2's last stage at the iteration limit instead of
//! converged, seed 50 1251 instead of 764 iterations to an implausible instead of a
//! plausible gait: the contact stages took tiny Newton steps where QP steps did better).
//! Confirm on whole starts (`--bin gait`) with several seeds.

use std::hash::{Hash, Hasher};

use models::gait2d::Gait2dParams;
use solvers::Nlp;
use studies::gait::GaitStudyConfig;
use studies::gait_problem::{
    build, check_plausibility, full_cycle, solve_stage_from, GaitObjective, GaitProblemConfig, InitialGuess,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let table = args.iter().any(|a| a == "--table");
    let positional: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let objective = GaitObjective::parse(positional.first().map_or("effort", |s| s))?;
    let seed: u64 = match positional.get(1) {
        Some(s) => s.parse().map_err(|_| format!("SEED: `{s}` is not a whole number"))?,
        None => 1,
    };
    let study = match positional.get(2) {
        Some(path) => GaitStudyConfig::read(std::path::Path::new(path))?,
        None => GaitStudyConfig::default(),
    };
    let GaitStudyConfig { problem: cfg, plausibility, .. } = study;
    cfg.validate()?;
    let stages = cfg.stages_for(true);
    if stages.len() < 2 {
        return Err("the configuration has a single stage: run the whole start instead".into());
    }
    let (last, before) = (stages[stages.len() - 1], stages[stages.len() - 2]);
    let params = Gait2dParams::recommended();

    // the point the last stage starts from, cached per objective, seed and settings
    let key = {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        toml::to_string(&cfg).map_err(|e| e.to_string())?.hash(&mut h);
        h.finish()
    };
    let dir = std::path::Path::new("results/gait_last_stage");
    let cache = dir.join(format!("{}_seed{seed:03}_{key:016x}.json", objective.as_str()));
    let y: Vec<f64> = match std::fs::read_to_string(&cache) {
        Ok(text) => {
            println!("starting from {}", cache.display());
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", cache.display()))?
        }
        Err(_) => {
            // the earlier stages as in a whole start, to the intermediate tolerance (with
            // the last one popped, the one before would otherwise be solved to the final one)
            let mut earlier = GaitProblemConfig { tolerance: cfg.intermediate_tolerance, ..cfg.clone() };
            earlier.stages.pop();
            println!("solving the {} stages before the last (seed {seed}) ...", stages.len() - 1);
            let r = studies::gait_problem::solve_start(
                &earlier,
                &params,
                objective,
                &InitialGuess::Random(seed),
                &mut |_| Box::new(solvers::NoObserver),
            )?;
            for s in &r.stages {
                println!(
                    "  earlier stage on {:?} nodes: {} after {} iterations, {:.1} s, objective {:.6}",
                    s.nodes, s.status, s.solver.iterations, s.solver.time_total, s.objective_value
                );
            }
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            std::fs::write(&cache, serde_json::to_string(&r.y).map_err(|e| e.to_string())?)
                .map_err(|e| format!("{}: {e}", cache.display()))?;
            println!("kept the point in {}", cache.display());
            r.y
        }
    };
    let previous = build(&cfg, &params, objective, &before)?;
    if y.len() != previous.n() {
        return Err(format!("{} does not fit this configuration's stages", cache.display()).into());
    }
    let t = build(&cfg, &params, objective, &last)?;
    let y0 = if previous.nodes() != t.nodes() { t.refine_from(&previous, &y).map_err(|e| e.to_string())? } else { y };
    let r = solve_stage_from(&cfg, last, t, y0, &mut |_| {
        if table {
            Box::new(solvers::TablePrinter::with_prefix("[last stage] ".to_string()))
        } else {
            Box::new(solvers::NoObserver)
        }
    })?;
    let (stage, s) = (&r.stages[0], &r.stages[0].solver);
    println!(
        "last stage on {:?} nodes: {} after {} iterations, {} QPs, {} Newton steps, {:.1} s (derivatives {:.1}, QP assembly {:.1}, QP solve {:.1}, Newton systems {:.1}, trial points {:.1}), objective {:.7}, violation {:.2e}",
        stage.nodes,
        stage.status,
        s.iterations,
        s.qp_solves,
        s.newton_steps,
        s.time_total,
        s.time_derivatives + s.time_convexify,
        s.time_qp_assembly,
        s.time_qp_solve,
        s.time_kkt,
        s.time_functions,
        stage.objective_value,
        s.primal_infeasibility
    );
    let (qp_its, factorisations) = (s.qp_iterations, s.factorisations);
    println!(
        "  unit costs: {qp_its} interior-point iterations, {:.1} ms each (clarabel's KKT {} rows, nnz(L) {}; \
         {} QPs solved again with refinement); {factorisations} Newton-system factorisations and {} symbolic analyses, {:.1} ms per factorisation (solves included)",
        1e3 * s.time_qp_solve / qp_its.max(1) as f64,
        s.qp_kkt_dim,
        s.qp_factor_nnz,
        s.qp_retries,
        s.symbolic_analyses,
        1e3 * s.time_kkt / factorisations.max(1) as f64
    );
    let (tight_its, tight_s) = (s.qp_tight_iterations, s.time_qp_tight);
    let elastic_its = qp_its.saturating_sub(tight_its);
    if s.qp_tight + s.qp_tight_failed > 0 {
        println!(
            "  QPs without their elastic slacks: {} solved, {} fell back to the elastic QP; {tight_its} interior-point \
             iterations at {:.1} ms, the other {elastic_its} (elastic) at {:.1} ms",
            s.qp_tight,
            s.qp_tight_failed,
            1e3 * tight_s / tight_its.max(1) as f64,
            1e3 * (s.time_qp_solve - tight_s) / elastic_its.max(1) as f64
        );
    }
    let cycle = full_cycle(&r.transcription, &r.y, &cfg);
    let p = check_plausibility(r.transcription.problem().model(), &cycle, &plausibility);
    println!(
        "plausible: {} (stance phases {:?}, flight nodes {}) {:?}",
        p.plausible, p.stance_phases, p.flight_nodes, p.reasons
    );
    Ok(())
}
