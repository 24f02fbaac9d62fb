//! The reaching study end to end on a small mesh (20 nodes, and 16 for the node-count
//! comparison), from the specified initial guess: every solve converges (studies.md §5),
//! files are written with the documented fields, the task constraints and periodicity
//! hold to 1e-6, and the dynamics re-evaluated from the written CSV satisfy the collocation
//! equations to 1e-6.

use studies::reaching::{dynamics_residual_of, run, solve, ReachingConfig};
use transcription::Trajectory;

#[test]
fn reduced_reaching_study_writes_consistent_results() {
    let out = std::env::temp_dir().join(format!("reaching_test_{}", std::process::id()));
    let cfg =
        ReachingConfig { nodes: 20, extra_nodes: vec![16], max_iter: 2000, output: out.clone(), ..Default::default() };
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
        for model in ["CONT18", "UMB10", "KDB18", "CONT18TR"] {
            assert!(js["metabolic_rate_W_per_kg"][model].as_f64().is_some_and(f64::is_finite));
        }
        assert_eq!(js["status"], "converged", "{} did not converge: {:?}", s.name, s.status);
        assert!(s.status.is_converged());
        assert!(s.infeasibility.0 <= 1e-6 && s.infeasibility.1 <= 1e-6, "{}: {:?}", s.name, s.infeasibility);
        let traj = Trajectory::read_csv(&out.join(format!("{}.csv", s.name))).unwrap();
        assert_eq!(traj.time.len(), s.nodes);
        let theta = traj.column("theta").unwrap();
        let omega = traj.column("omega").unwrap();
        let half = s.nodes / 2;
        assert!(traj.values[0][theta].abs() < 1e-12 && traj.values[0][omega].abs() < 1e-12);
        assert!((traj.values[half][theta] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(traj.values[half][omega].abs() < 1e-12);
        // periodicity is built into the collocation (node 0 follows node N−1), so it is
        // part of the dynamics residual below, which wraps around
        let r = dynamics_residual_of(&traj, cfg.duration).unwrap();
        assert!(r <= 1e-6, "{}: dynamics residual from the CSV {r:e}", s.name);
        // and it reproduces the solver's own report of the constraint violation
        let reported = s.infeasibility.0;
        assert!(
            (r - reported).abs() <= 1e-6 * (1.0 + reported),
            "{}: residual from CSV {r:e} vs reported {reported:e}",
            s.name
        );
        assert_eq!(js["stages"].as_array().map(Vec::len), Some(s.stages.len()));
        // the minimum-metabolic solution spends less energy (CONT18) than the effort one
        if s.objective == "metabolic" && s.nodes == cfg.nodes {
            let rate = |n: &str| {
                let sol = sols.iter().find(|x| x.name == n).unwrap();
                sol.metabolic_rate.iter().find(|(m, _)| m == "CONT18").unwrap().1
            };
            assert!(rate("metabolic") < rate("effort"), "metabolic {} vs effort {}", rate("metabolic"), rate("effort"));
        }
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn later_metabolic_solves_reuse_the_coarse_stages_and_end_where_a_fresh_solve_ends() {
    let out = std::env::temp_dir().join(format!("reaching_reuse_test_{}", std::process::id()));
    let cfg = ReachingConfig {
        nodes: 24,
        extra_nodes: vec![28],
        coarse_nodes: 12,
        max_iter: 2000,
        output: out.clone(),
        ..Default::default()
    };
    let sols = run(&cfg).unwrap();
    let (first, later) = (&sols[1], &sols[2]);
    assert_eq!((first.objective.as_str(), later.objective.as_str(), later.nodes), ("metabolic", "metabolic", 28));
    let coarse = cfg.eps_schedule.len();
    assert_eq!(later.stages.len(), coarse + 1);
    for (a, b) in first.stages[..coarse].iter().zip(&later.stages[..coarse]) {
        assert!(!a.reused && b.reused, "the first solve runs the coarse stages, the later one reuses them");
        assert_eq!((a.nodes, a.iterations, a.objective_value), (b.nodes, b.iterations, b.objective_value));
    }
    assert!(!later.stages[coarse].reused);
    assert_eq!(later.iterations, later.stages[coarse].iterations, "only the stage it ran is counted");
    let fresh = solve(&cfg, "metabolic", 28, "fresh").unwrap();
    assert!(fresh.stages.iter().all(|s| !s.reused));
    for s in &fresh.stages {
        let m = s.median_iteration_s;
        assert!(
            s.iterations == 0 || (m > 0.0 && m <= s.solve_time_s),
            "median iteration {m} s of a {} s stage",
            s.solve_time_s
        );
    }
    assert_eq!(fresh.stages[coarse].iterations, later.stages[coarse].iterations);
    assert_eq!(fresh.objective_value, later.objective_value, "the same path to the same point");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn bad_settings_are_errors() {
    let bad = |c: ReachingConfig| c.validate().unwrap_err().to_string();
    assert!(bad(ReachingConfig { nodes: 7, ..Default::default() }).contains("even"));
    assert!(bad(ReachingConfig { eps_schedule: vec![], ..Default::default() }).contains("eps_schedule"));
    assert!(bad(ReachingConfig { preset: "NOPE".into(), ..Default::default() }).contains("NOPE"));
    assert!(bad(ReachingConfig { duration: -1.0, ..Default::default() }).contains("duration"));
}

#[test]
fn the_toml_config_round_trips_and_names_bad_keys() {
    let text = toml::to_string_pretty(&ReachingConfig::default()).unwrap();
    assert!(text.contains("duration_s") && !text.contains("verbose"), "{text}");
    assert_eq!(ReachingConfig::from_toml(&text, "c.toml").unwrap(), ReachingConfig::default());
    let c = ReachingConfig::from_toml("nodes = 50\neps_schedule = [1e-2]", "c.toml").unwrap();
    assert_eq!((c.nodes, c.eps_schedule.clone(), c.max_iter), (50, vec![1e-2], ReachingConfig::default().max_iter));
    let e = ReachingConfig::from_toml("node = 50", "c.toml").unwrap_err().to_string();
    assert!(e.contains("c.toml") && e.contains("node"), "{e}");
    let e = ReachingConfig::from_toml("nodes = \"many\"", "c.toml").unwrap_err().to_string();
    assert!(e.contains("nodes"), "{e}");
}
