//! A reduced gait problem solved to convergence: the whole chain (gait2d, the transcription
//! with mirror periodicity, the SQP) must give a walking gait, not only run.
//!
//! Reduced: the paper study's coarse mesh (10 nodes per half cycle) and its first stage
//! there (ε = 1e-2, regularisation 0.012), effort, tolerances 1e-3, from a point that is
//! not a solution: 90 % of a converged 10-node walking solution
//! (`tests/data/gait_effort_10_nodes_seed001.csv`, random start 1 of the `gait` binary with
//! `stages = [{ epsilon = 0.01, regularization = 0.012, nodes = 10 }]`) and 10 % of random
//! guess 7, so that the solve has to find its way back to a gait. The earlier version of
//! this test solved the same stage on 30 nodes from the Winter data (~260 s in the test
//! profile); from a random guess alone the 10-node stage needs the contact continuation
//! of the paper study (~90 s).

use models::gait2d::Gait2dParams;
use solvers::{Nlp, NoObserver, Observer};
use studies::gait_problem::{
    build, check_plausibility, contact_loads, full_cycle, random_guess, solve_stage_from, GaitObjective,
    GaitProblemConfig, GaitStage, PlausibilityLimits,
};

#[test]
fn a_reduced_gait_converges_to_walking_with_each_foot_in_stance_in_turn() {
    let stage = GaitStage::new(1e-2, 0.012);
    let cfg = GaitProblemConfig {
        nodes: 10,
        stages: vec![stage],
        max_iter_per_stage: 1000,
        tolerance: 1e-3,
        ..Default::default()
    };
    let params = Gait2dParams::recommended();
    let t = build(&cfg, &params, GaitObjective::Effort, &stage).unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gait_effort_10_nodes_seed001.csv");
    let walking = transcription::Trajectory::read_csv(&path).unwrap();
    let y_walk = t.guess_from(&walking).unwrap();
    let y_random = random_guess(&t, &cfg, 7);
    let y0: Vec<f64> = y_walk.iter().zip(&y_random).map(|(w, r)| 0.9 * w + 0.1 * r).collect();
    let mut observer = |_| Box::new(NoObserver) as Box<dyn Observer>;
    let s = solve_stage_from(&cfg, stage, t, y0, &mut observer).unwrap();
    let r = &s.stages[0];
    eprintln!(
        "{}: {} iterations, {:.1} s, objective {:.6}",
        r.status, r.solver.iterations, r.solver.time_total, r.objective_value
    );
    assert!(s.status.is_solved(), "status {:?} after {:?}", s.status, s.stages);

    // Every constraint (dynamics, the mirror periodicity of the last interval, the speed
    // through the forward shift) holds at the solution, evaluated afresh.
    let t = &s.transcription;
    let mut c = vec![0.0; t.m()];
    t.constraints(&s.y, &mut c).unwrap();
    let b = t.bounds();
    let worst = (0..c.len()).map(|i| (b.g_lower[i] - c[i]).max(c[i] - b.g_upper[i]).max(0.0)).fold(0.0, f64::max);
    assert!(worst <= 1e-3, "largest constraint violation {worst:.2e}");

    // The speed: backward Euler makes Σ h·ẋ_pelvis the forward shift of the half cycle, so
    // the mean forward velocity of the collocation points is the prescribed speed.
    let points = t.collocation_points(&s.y);
    let mean_vx = points.iter().map(|p| p.0[9]).sum::<f64>() / points.len() as f64;
    assert!((mean_vx - cfg.speed_m_per_s).abs() <= 1e-3 * cfg.speed_m_per_s, "mean speed {mean_vx} m/s");

    // Walking: one stance phase per foot, no flight, no pulling or deep ground, and the
    // feet take turns (a node where only the right foot bears weight, and one where only
    // the left does).
    let model = t.problem().model();
    let cycle = full_cycle(t, &s.y, &cfg);
    let p = check_plausibility(model, &cycle, &PlausibilityLimits::default());
    assert!(p.plausible, "{:?}", p.reasons);
    assert_eq!((p.stance_phases, p.flight_nodes), ([1, 1], 0));
    let bw = model.params.body.1 * model.params.gravity;
    let (mut right_only, mut left_only) = (false, false);
    for (x, _, _) in &cycle.points {
        let mut foot = [0.0; 2];
        for (i, (force, _)) in contact_loads(model, x).into_iter().enumerate() {
            foot[i / 2] += force;
        }
        let on = foot.map(|f| f > 0.05 * bw);
        right_only |= on[0] && !on[1];
        left_only |= on[1] && !on[0];
    }
    assert!(right_only && left_only, "the feet do not take turns (right alone {right_only}, left alone {left_only})");
}
