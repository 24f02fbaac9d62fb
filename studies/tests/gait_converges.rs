//! A reduced gait problem solved to convergence: the whole chain (gait2d, the transcription
//! with mirror periodicity, the SQP) must give a walking gait, not only run.
//!
//! Reduced: the first homotopy stage only (ε = 1e-2, regularisation 0.012), effort, from
//! the Winter data, tolerances 1e-3, on the study's 30 nodes per half cycle. Measured
//! (release, 2026-12-18): 507 iterations, 211 s; with clarabel's KKT systems factorised by
//! faer, 309 iterations, 268 s (two other processes on the two cores), objective 0.5452,
//! its swing foot brushing the ground at up to 0.022 body weights (not a stance phase at
//! the check's 0.05). 10 nodes did not converge in 1500
//! iterations (violation 9e-3): the coarse mesh is the harder problem.

use models::gait2d::Gait2dParams;
use solvers::{Nlp, NoObserver, Observer};
use studies::gait::{
    check_plausibility, contact_loads, full_cycle, solve_start, GaitData, GaitObjective, GaitProblemConfig, GaitStage,
    InitialGuess, PlausibilityLimits, WINTER_WALKING_CSV,
};

#[test]
fn a_reduced_gait_converges_to_walking_with_each_foot_in_stance_in_turn() {
    let cfg = GaitProblemConfig {
        stages: vec![GaitStage::new(1e-2, 0.012)],
        max_iter_per_stage: 1000,
        tolerance: 1e-3,
        ..Default::default()
    };
    let params = Gait2dParams::recommended();
    let data = GaitData::parse(WINTER_WALKING_CSV, "winter").unwrap();
    let mut observer = |_| Box::new(NoObserver) as Box<dyn Observer>;
    let s = solve_start(&cfg, &params, GaitObjective::Effort, &InitialGuess::Data(data), &mut observer).unwrap();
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
