use solvers::TablePrinter;
use studies::correlation::*;
use studies::gait::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ci: usize = args.get(1).map_or(0, |s| s.parse().unwrap());
    let iters: usize = args.get(2).map_or(300, |s| s.parse().unwrap());
    let reg: f64 = std::env::var("REG").ok().map_or(0.0, |s| s.parse().unwrap());
    let w: f64 = std::env::var("W").ok().map_or(1.0, |s| s.parse().unwrap());
    let mut cfg = CorrelationConfig::default();
    cfg.tracking.effort_weight = w;
    cfg.problem.max_iter_per_stage = iters;
    cfg.problem.stages = vec![GaitStage { epsilon: 1e-3, regularization: reg }];
    if let Ok(n) = std::env::var("NODES") {
        cfg.problem.nodes = n.parse().unwrap();
    }
    let subjects = cfg.subjects.draw(&models::gait2d::Gait2dParams::recommended()).unwrap();
    let s = &subjects[0];
    let c = cfg.conditions[ci].clone();
    let mut pc = cfg.problem_for(&c);
    if std::env::var("FIXED").is_ok() {
        cfg.duration_range = [1.0, 1.0];
        pc = cfg.problem_for(&c);
    }
    let data = guess_data(c.gait).unwrap();
    let t0 = std::time::Instant::now();
    let mut obs = |_s: usize| -> Box<dyn solvers::Observer> { Box::new(TablePrinter::with_prefix("")) };
    let sol =
        solve_stages(&pc, &mut |st| build_tracking(&cfg, s, &c, st), &|t| data_guess(t, &pc, &data), &mut obs).unwrap();
    println!("status {:?} time {:.1}", sol.status, t0.elapsed().as_secs_f64());
    for st in &sol.stages {
        println!(
            "stage: its {} qps {} time {:.1} deriv {:.1} asm {:.1} qp {:.1}",
            st.iterations, st.qp_solves, st.time_s, st.time_derivatives_s, st.time_qp_assembly_s, st.time_qp_solve_s
        );
    }
    println!("goals {:?}", sol.transcription.goal_values(&sol.y));
    println!("duration {}", 2.0 * sol.transcription.duration(&sol.y));
    let m = evaluate(&sol.transcription, &sol.y, &pc, 1e-3, &cfg.limits_for(&c)).unwrap();
    println!("cot {:?}\nplaus {:?}", m.cost_of_transport, m.plausibility);
    m.trajectory.write_csv(std::path::Path::new(&format!("/tmp/corr_{ci}.csv"))).unwrap();
}
