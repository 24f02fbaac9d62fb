//! The solver benchmark of issue 10: the reaching problems (effort and metabolic at 50,
//! 100 and 200 nodes, from the specified guess, solved as the study solves them) and the
//! gait effort problem from seeded random guesses along the gait study's own path (the
//! shipped `gait_effort_coarse_mesh.toml`: the contact continuation, 5 cm then 1 cm, and
//! stage 1, all on 10 nodes; `--gait-stages 5` adds stage 2 on 15 nodes and the last stage
//! on 30, i.e. a whole start). Per solve (per gait stage) the iterations, QPs,
//! interior-point iterations, Newton steps, factorisations and the time split into
//! derivatives, trial functions, QP assembly, clarabel, faer (Newton systems and
//! projections) and the rest.
//!
//! `cargo run --release -p studies --example solver_benchmark [-- --gait-seeds 3 --gait-stages 3 --no-newton --no-reaching]`
//! (`--no-newton`: the reaching solves without the SQP's Newton steps, for a same-run
//! comparison) (a benchmark, not a test: nothing here asserts a time).

use solvers::{NoObserver, SqpStats};
use studies::gait::GaitStudyConfig;
use studies::gait_problem::{solve_start, GaitObjective, InitialGuess};
use studies::reaching::{solve, ReachingConfig};

/// The gait configuration whose path the gait rows follow.
const GAIT_CONFIG: &str = include_str!("../configs/gait_effort_coarse_mesh.toml");

fn row(name: &str, status: &str, s: &SqpStats, extra: &str) {
    println!(
        "{name:<26} {status:<16} {:>6} {:>6} {:>7} {:>6} {:>6} {:>9.2} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>8.2} {:>8.2} {:>8.1}  {extra}",
        s.iterations,
        s.qp_solves,
        s.qp_iterations,
        s.newton_steps,
        s.factorisations,
        s.time_total,
        s.time_derivatives + s.time_convexify,
        s.time_functions,
        s.time_qp_assembly,
        s.time_qp_solve,
        s.time_kkt,
        s.time_other(),
        1e3 * s.time_total / s.iterations.max(1) as f64,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let gait_seeds = arg("--gait-seeds", 3);
    let flag = |name: &str| args.iter().any(|a| a == name);
    let newton = !flag("--no-newton");
    println!(
        "{:<26} {:<16} {:>6} {:>6} {:>7} {:>6} {:>6} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8}  result",
        "solve",
        "status",
        "iter",
        "QPs",
        "IP it",
        "Newton",
        "LDLᵀ",
        "total[s]",
        "deriv",
        "funcs",
        "assembly",
        "clarabel",
        "faer",
        "other",
        "ms/iter"
    );
    let cfg = ReachingConfig { newton_steps: newton, ..ReachingConfig::default() };
    let reaching_nodes: &[usize] = if flag("--no-reaching") { &[] } else { &[50, 100, 200] };
    for &nodes in reaching_nodes {
        for objective in ["effort", "metabolic"] {
            let name = format!("reaching {objective} {nodes}");
            match solve(&cfg, objective, nodes, &name) {
                Ok(s) => {
                    let rate = s.metabolic_rate.iter().find(|(k, _)| k == "CONT18").map_or(f64::NAN, |r| r.1);
                    // the stages on the solution's own mesh, apart from the coarse ones
                    let fine: Vec<_> = s.stages.iter().filter(|st| st.nodes == nodes && !st.reused).collect();
                    let its: usize = fine.iter().map(|st| st.iterations).sum();
                    let time: f64 = fine.iter().map(|st| st.solve_time_s).sum();
                    let median = fine.last().map_or(f64::NAN, |st| st.median_iteration_s);
                    let extra = format!(
                        "objective {:.6e}, CONT18 {rate:.3} W/kg; on {nodes} nodes {its} iterations in {time:.2} s, median {:.1} ms",
                        s.objective_value,
                        1e3 * median
                    );
                    row(&name, s.status.as_str(), &s.solver_stats, &extra);
                }
                Err(e) => println!("{name}: {e}"),
            }
        }
    }
    let study = match GaitStudyConfig::from_toml(GAIT_CONFIG, "gait_effort_coarse_mesh.toml") {
        Ok(c) => c,
        Err(e) => {
            println!("{e}");
            return;
        }
    };
    let mut problem = study.problem.clone();
    let path = problem.stages_for(true);
    let keep = arg("--gait-stages", 3).clamp(1, path.len());
    if keep < path.len() {
        // the study's stages up to `keep`, the last of them to its intermediate tolerance
        problem.tolerance = problem.intermediate_tolerance;
    }
    problem.random_guess_stages.clear();
    problem.stages = path[..keep].to_vec();
    let params = models::gait2d::Gait2dParams::recommended();
    for seed in 1..=gait_seeds as u64 {
        let name = format!("gait effort seed {seed}");
        match solve_start(&problem, &params, GaitObjective::Effort, &InitialGuess::Random(seed), &mut |_| {
            Box::new(NoObserver)
        }) {
            Ok(sol) => {
                let mut total = SqpStats::default();
                for (k, s) in sol.stages.iter().enumerate() {
                    let stats = &s.solver;
                    total += stats;
                    let label = match s.contact_y0_m {
                        Some(y0) => format!("contact {:.0} cm", 100.0 * y0),
                        None => format!("stage {}", k + 1 - study.problem.random_guess_stages.len().min(k)),
                    };
                    let extra = format!(
                        "{label}, {} nodes: violation {:.2e}, objective {:.6e}, {:.1} ms per IP iteration (KKT {} rows, nnz(L) {}, {} QPs solved again)",
                        s.nodes.unwrap_or(problem.nodes),
                        s.solver.primal_infeasibility,
                        s.objective_value,
                        1e3 * stats.time_qp_solve / stats.qp_iterations.max(1) as f64,
                        stats.qp_kkt_dim,
                        stats.qp_factor_nnz,
                        stats.qp_retries
                    );
                    row(&format!("{name} [{}]", k + 1), s.status.as_str(), stats, &extra);
                }
                // `+=` keeps the last stage's final values; the time is the start's
                total.time_total = sol.time_s;
                row(&format!("{name} (all)"), sol.status.as_str(), &total, "");
            }
            Err(e) => println!("{name}: {e}"),
        }
    }
    println!(
        "(deriv = gradient, Jacobian and Hessians; funcs = trial-point evaluations; Newton = steps without a QP; LDLᵀ = faer factorisations of Newton systems, their time under faer)"
    );
}
