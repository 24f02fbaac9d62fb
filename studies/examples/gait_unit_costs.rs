//! The unit costs of one gait start, stage by stage: QPs per SQP iteration,
//! interior-point iterations per QP, milliseconds per interior-point iteration, per Newton
//! factorisation and of derivatives per iteration, and the size of clarabel's KKT matrix
//! and of its factor. The start is the gait study's (its stages, the paper's settings).
//!
//! `cargo run --release -p studies --example gait_unit_costs -- [effort|metabolic] [SEED] [NODES]`

use studies::gait_problem::{solve_start, GaitObjective, InitialGuess};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = studies::cli::Positional::from_env();
    let objective = GaitObjective::parse(a.text(1, "effort"))?;
    let number = |k: usize, default: usize| a.number(k, default);
    let seed = number(2, 1)? as u64;
    let mut cfg = studies::gait::GaitStudyConfig::default().problem;
    cfg.nodes = number(3, cfg.nodes)?;
    let params = models::gait2d::Gait2dParams::recommended();
    let sol =
        solve_start(&cfg, &params, objective, &InitialGuess::Random(seed), &mut |_| Box::new(solvers::NoObserver))?;
    println!("{} seed {seed}, {} nodes: {} after {:.1} s", objective.as_str(), cfg.nodes, sol.status, sol.time_s);
    println!(
        "{:>5} {:>5} {:>6} {:>7} {:>8} {:>9} {:>8} {:>9} {:>9} {:>9} {:>8} {:>10} {:>8}",
        "stage",
        "nodes",
        "iter",
        "QP/iter",
        "IP/QP",
        "ms/IP it",
        "Newton",
        "ms/fact",
        "ms deriv",
        "ms/iter",
        "time[s]",
        "QP KKT",
        "nnz(L)/1e3"
    );
    let mut total = solvers::SqpStats::default();
    for (k, stage) in sol.stages.iter().enumerate() {
        let s = &stage.solver;
        total += s;
        row(&format!("{}", k + 1), stage.nodes.map_or("?".into(), |n| n.to_string()), s);
    }
    total.time_total = sol.time_s;
    row("all", String::new(), &total);
    Ok(())
}

/// One line of the table: the unit costs of `s`.
fn row(label: &str, nodes: String, s: &solvers::SqpStats) {
    let per = |x: f64, n: f64| if n > 0.0 { x / n } else { f64::NAN };
    println!(
        "{:>5} {:>5} {:>6} {:>7.2} {:>8.1} {:>9.2} {:>8} {:>9.2} {:>9.2} {:>9.1} {:>8.1} {:>10} {:>8.0}",
        label,
        nodes,
        s.iterations,
        per(s.qp_solves as f64, s.iterations as f64),
        per(s.qp_iterations as f64, s.qp_solves as f64),
        per(1e3 * s.time_qp_solve, s.qp_iterations as f64),
        s.newton_steps,
        per(1e3 * s.time_kkt, s.factorisations as f64),
        per(1e3 * (s.time_derivatives + s.time_convexify), s.iterations as f64),
        per(1e3 * s.time_total, s.iterations as f64),
        s.time_total,
        s.qp_kkt_dim,
        s.qp_factor_nnz as f64 * 1e-3
    );
}
