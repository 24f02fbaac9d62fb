//! One start of the gait study with the SQP iteration table, then the residual rows that
//! violate most at its end (by interval and equation name): for looking into a start.
//!
//! `cargo run --release -p studies --example gait_start -- [effort|metabolic] [SEED] [STAGES] [MAX_ITER] [NODES]`
//! SEED 0 starts from the Winter data instead of a random guess.

use models::gait2d::{Gait2d, Gait2dParams};
use models::Model;
use solvers::Nlp;
use studies::gait_problem::{
    solve_start, GaitData, GaitObjective, GaitProblemConfig, InitialGuess, WINTER_WALKING_CSV,
};
use transcription::Transcription;

fn worst_rows(t: &Transcription<Gait2d>, y: &[f64], count: usize) {
    let mut c = vec![0.0; t.m()];
    if let Err(e) = t.constraints(y, &mut c) {
        eprintln!("constraints: {e}");
        return;
    }
    let layout = t.problem().model().layout();
    let per = layout.residuals.len();
    let mut idx: Vec<usize> = (0..c.len()).collect();
    idx.sort_by(|a, b| c[*b].abs().total_cmp(&c[*a].abs()));
    println!("largest residuals (scaled as in the NLP):");
    for &i in idx.iter().take(count) {
        println!("  interval {:>2} {:<28} {:>11.3e}", i / per, layout.residuals[i % per].name, c[i]);
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = studies::cli::Positional::from_env();
    let objective = GaitObjective::parse(a.text(1, "effort"))?;
    let number = |k: usize, default: usize| a.number(k, default);
    let seed = number(2, 1)? as u64;
    let mut cfg = GaitProblemConfig::default();
    cfg.stages.truncate(number(3, 3)?.max(1));
    cfg.max_iter_per_stage = number(4, 300)?;
    cfg.nodes = number(5, cfg.nodes)?;
    let guess = if seed == 0 {
        InitialGuess::Data(GaitData::parse(WINTER_WALKING_CSV, "winter_normal_walking.csv")?)
    } else {
        InitialGuess::Random(seed)
    };
    let params = Gait2dParams::recommended();
    let r = solve_start(&cfg, &params, objective, &guess, &mut |s| {
        Box::new(solvers::TablePrinter::with_prefix(format!("[stage {}] ", s + 1)))
    })?;
    worst_rows(&r.transcription, &r.y, 12);
    // where the feet are: a start stuck in a ballistic hop has every contact point in the air
    let model = r.transcription.problem().model();
    println!("collocation point: hip height, vertical hip velocity, heel/toe heights right and left [m]");
    for (k, (x, _, _)) in r.transcription.collocation_points(&r.y).iter().enumerate() {
        let p = model.stick_points(&x[..9]);
        println!(
            "  {k:>2}: {:.3} {:>6.2} | {:>7.4} {:>7.4} | {:>7.4} {:>7.4}",
            x[1], x[10], p[4][1], p[5][1], p[8][1], p[9][1]
        );
    }
    for s in &r.stages {
        println!(
            "stage ε {:e} W_reg {:e}: {} after {} iterations, {:.1} s, violation {:.2e}",
            s.epsilon,
            s.regularization,
            s.status,
            s.solver.iterations,
            s.solver.time_total,
            s.solver.primal_infeasibility
        );
    }
    Ok(())
}
