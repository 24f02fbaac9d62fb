//! The solver benchmark of issue 10: the reaching problems (effort and metabolic at 50,
//! 100 and 200 nodes, from the specified guess, solved as the study solves them) and the
//! first stage of the 30-node gait effort problem from seeded random guesses; per solve the
//! iterations, QPs, interior-point iterations and the time split into derivatives, trial
//! functions, QP assembly, clarabel, faer (the Newton steps' factorisations) and the rest.
//!
//! `cargo run --release -p studies --example solver_benchmark [-- --gait-seeds 3 --gait-iter 100 --no-newton --gait-qdldl --no-reaching]`
//! (`--no-newton`: without the SQP's Newton steps, for a same-run comparison;
//! `--gait-qdldl`: every gait row also with clarabel's QDLDL factorisation instead of faer)
//! (a benchmark, not a test: nothing here asserts a time).

use models::gait2d::Gait2dParams;
use solvers::{KktFactor, NoObserver, Sqp, SqpSettings, SqpStats};
use studies::gait::{build, GaitObjective, GaitProblemConfig};
use studies::reaching::{solve, ReachingConfig};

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
    let (gait_seeds, gait_iter) = (arg("--gait-seeds", 3), arg("--gait-iter", 100));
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
                    let extra = format!("objective {:.6e}, CONT18 {rate:.3} W/kg", s.objective_value);
                    row(&name, s.status.as_str(), &s.solver_stats, &extra);
                }
                Err(e) => println!("{name}: {e}"),
            }
        }
    }
    let gcfg = GaitProblemConfig::default();
    let params = Gait2dParams::recommended();
    for seed in 1..=gait_seeds as u64 {
        let name = format!("gait effort stage 1 seed {seed}");
        let t = match build(&gcfg, &params, GaitObjective::Effort, &gcfg.stages[0]) {
            Ok(t) => t,
            Err(e) => {
                println!("{name}: {e}");
                continue;
            }
        };
        let factors: &[KktFactor] =
            if flag("--gait-qdldl") { &[KktFactor::Faer, KktFactor::Qdldl] } else { &[KktFactor::Faer] };
        for &factor in factors {
            let settings = SqpSettings { max_iter: gait_iter, newton_steps: newton, ..Default::default() };
            let mut sqp = Sqp::new(settings);
            sqp.qp.factor = factor;
            let r = sqp.solve(&t, &t.random_guess(seed), &mut NoObserver);
            let extra = format!(
                "violation {:.2e}, objective {:.4e}, {:.1} ms per IP iteration ({factor:?})",
                r.stats.primal_infeasibility,
                r.objective,
                1e3 * r.stats.time_qp_solve / r.stats.qp_iterations.max(1) as f64
            );
            row(&name, r.status.as_str(), &r.stats, &extra);
        }
    }
    println!(
        "(deriv = gradient, Jacobian and Hessians; funcs = trial-point evaluations; Newton = steps without a QP; LDLᵀ = faer factorisations of Newton systems, their time under faer)"
    );
}
