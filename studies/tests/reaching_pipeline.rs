//! The reaching study end to end on a small mesh: files are written with the documented
//! fields, the task constraints hold, and the dynamics re-evaluated from the written CSV
//! agree with the solver's own report of the constraint violation. (Convergence of the
//! full problem is not asserted: see the README's status section.)

use studies::reaching::{dynamics_residual_of, run, ReachingConfig};
use transcription::Trajectory;

#[test]
fn reduced_reaching_study_writes_consistent_results() {
    let out = std::env::temp_dir().join(format!("reaching_test_{}", std::process::id()));
    let cfg =
        ReachingConfig { nodes: 12, extra_nodes: vec![8], max_iter: 25, output: out.clone(), ..Default::default() };
    let sols = run(&cfg).unwrap();
    assert_eq!(sols.len(), 3);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["study"], "reaching");
    for (s, js) in sols.iter().zip(summary["solutions"].as_array().unwrap()) {
        for key in [
            "name",
            "objective",
            "nodes",
            "epsilon",
            "status",
            "iterations",
            "solve_time_s",
            "objective_value",
            "metabolic_rate_W_per_kg",
            "peak_activation",
            "peak_angular_acceleration_rad_per_s2",
        ] {
            assert!(js.get(key).is_some(), "summary of {} lacks `{key}`", s.name);
        }
        for model in ["CONT18", "UMB10", "KDB18"] {
            assert!(js["metabolic_rate_W_per_kg"][model].as_f64().is_some_and(f64::is_finite));
        }
        let traj = Trajectory::read_csv(&out.join(format!("{}.csv", s.name))).unwrap();
        assert_eq!(traj.time.len(), s.nodes);
        let theta = traj.column("theta").unwrap();
        let omega = traj.column("omega").unwrap();
        assert!(traj.values[0][theta].abs() < 1e-12 && traj.values[0][omega].abs() < 1e-12);
        assert!((traj.values[s.nodes / 2][theta] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // the written trajectory reproduces the solver's constraint violation (scaled rows)
        let r = dynamics_residual_of(&traj, cfg.duration).unwrap();
        let reported = s.infeasibility.0;
        assert!(
            (r - reported).abs() <= 1e-6 * (1.0 + reported),
            "{}: residual from CSV {r:e} vs reported {reported:e}",
            s.name
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn bad_settings_are_errors() {
    let bad = |c: ReachingConfig| c.validate().unwrap_err();
    assert!(bad(ReachingConfig { nodes: 7, ..Default::default() }).contains("even"));
    assert!(bad(ReachingConfig { eps_schedule: vec![], ..Default::default() }).contains("epsilon"));
    assert!(bad(ReachingConfig { preset: "NOPE".into(), ..Default::default() }).contains("NOPE"));
    assert!(bad(ReachingConfig { duration: -1.0, ..Default::default() }).contains("duration"));
}
