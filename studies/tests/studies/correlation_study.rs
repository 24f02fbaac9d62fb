//! The correlation study on a reduced problem: two subjects, two walking speeds and a
//! running one, a coarse mesh and few iterations. It must complete, write every output, and
//! give the same summary when rerun on the same folder (resume).

use studies::batch::Shard;
use studies::correlation::{report, run, Condition, CorrelationConfig, GaitKind};

#[test]
fn reduced_study_completes_writes_its_outputs_and_resumes() {
    let dir = std::env::temp_dir().join(format!("correlation_study_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cfg = CorrelationConfig::default();
    cfg.subjects.subjects = 2;
    cfg.conditions = vec![
        Condition { gait: GaitKind::Walking, speed_m_per_s: 1.8, cycle_duration_s: 1.0 },
        Condition { gait: GaitKind::Walking, speed_m_per_s: 1.3, cycle_duration_s: 1.14 },
        Condition { gait: GaitKind::Running, speed_m_per_s: 3.6, cycle_duration_s: 0.73 },
    ];
    cfg.problem.nodes = 6;
    cfg.problem.max_iter_per_stage = 15;
    // the reference's own limit, kept small so the test stays short
    cfg.reference_max_iter = 200;
    cfg.threads = 2;
    cfg.output = dir.clone();
    let out = run(&cfg, Shard::default()).unwrap();
    assert!(out.failed.is_empty(), "{:?}", out.failed);
    // the reference subject was solved first, its solutions kept to start the subjects
    let refs: Vec<studies::correlation::GroupRecord> = ["walking", "running"]
        .iter()
        .map(|g| {
            let text = std::fs::read_to_string(dir.join(format!("runs/reference_{g}.json"))).unwrap();
            serde_json::from_str(&text).unwrap()
        })
        .collect();
    assert_eq!(refs[0].runs.len(), 2);
    assert_eq!(refs[0].runs[0].speed_m_per_s, 1.3, "the reference's slower speed first");
    assert!(refs.iter().flat_map(|g| &g.runs).all(|r| r.subject == 0 && r.solution.len() == 6 * 66 + 1));
    for r in &out.records {
        let reference = refs.iter().flat_map(|g| &g.runs).find(|q| q.speed_m_per_s == r.speed_m_per_s).unwrap();
        // from the reference's solution where it converged, else from the data; a start
        // from the reference that fails is followed by a subject continuation (its steps
        // listed, up to the first that does not converge) and, if that fails too, by a
        // start from the data
        let first = r.earlier_attempts.first().map_or(&r.initial_guess, |a| &a.initial_guess);
        assert_eq!(first.starts_with("reference"), reference.converged(), "{first}");
        if !r.earlier_attempts.is_empty() {
            let steps = &r.earlier_attempts[1..];
            assert!(steps.iter().all(|a| a.initial_guess.contains("subject continuation")), "{r:?}");
            assert!(steps.len() <= cfg.subject_continuation_steps, "{r:?}");
            let continued = r.initial_guess.contains("subject continuation");
            assert!(continued || !r.initial_guess.starts_with("reference"), "{r:?}");
        }
        // kept: a failed speed of the same subject may start from it
        assert_eq!(r.solution.len(), 6 * 66 + 1);
    }
    // subject by subject, in the configuration's order
    let order: Vec<(usize, f64)> = out.records.iter().map(|r| (r.subject, r.speed_m_per_s)).collect();
    assert_eq!(order, vec![(1, 1.8), (1, 1.3), (1, 3.6), (2, 1.8), (2, 1.3), (2, 3.6)]);
    for r in &out.records {
        assert!(r.cycle_duration_s > 0.0 && r.time_s > 0.0);
        assert!(dir.join(&r.trajectory_csv).exists(), "{}", r.trajectory_csv);
        // an unconverged point may leave activations outside [0, 1]: then the energy models
        // say so instead of giving a number
        assert!(
            r.cost_of_transport_j_per_kg_m.contains_key("CONT18") || r.energy_model_errors.contains_key("CONT18"),
            "{r:?}"
        );
        assert!(r.objective_terms.contains_key("tracking") && r.objective_terms.contains_key("effort"));
    }
    for f in ["summary.json", "report.md", "cot_continuous_vs_original.svg", "subjects.csv", "subject_muscles.csv"] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let subjects = std::fs::read_to_string(dir.join("subjects.csv")).unwrap();
    assert_eq!(subjects.lines().count(), 3, "{subjects}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(v["study"], "correlation");
    assert_eq!(v["simulations"], 6);
    assert_eq!(v["runs"].as_array().unwrap().len(), 6);
    // unconverged runs are left out of the correlation: it is reported as an error, not a number
    assert!(v["rm_corr"].get("r").is_some() || v["rm_corr"].get("error").is_some(), "{}", v["rm_corr"]);
    // a rerun solves nothing and rebuilds the same summary
    let again = run(&cfg, Shard::default()).unwrap();
    assert_eq!(again.records, out.records);
    assert_eq!(std::fs::read_to_string(dir.join("summary.json")).unwrap(), summary);
    // and so does the report from the records alone
    assert_eq!(report(&cfg).unwrap().records, out.records);
    assert_eq!(std::fs::read_to_string(dir.join("summary.json")).unwrap(), summary);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_settings_are_errors_naming_them() {
    let e = CorrelationConfig::from_toml("subjects = 3", "c.toml").unwrap_err().to_string();
    assert!(e.contains("c.toml"), "{e}");
    let e = CorrelationConfig::from_toml("[subjects]\nsubject = 3", "c.toml").unwrap_err().to_string();
    assert!(e.contains("subject"), "{e}");
    let mut cfg = CorrelationConfig::default();
    cfg.conditions[1].speed_m_per_s = -1.0;
    assert!(cfg.validate().unwrap_err().to_string().contains("speed_m_per_s"));
    let cfg = CorrelationConfig { original_model: "UMB99".into(), ..Default::default() };
    assert!(cfg.validate().unwrap_err().to_string().contains("original_model"));
    let cfg = CorrelationConfig { duration_range: [1.2, 1.4], ..Default::default() };
    assert!(cfg.validate().unwrap_err().to_string().contains("duration_range"));
    // two speeds that print alike would share one job's files
    let mut cfg = CorrelationConfig::default();
    cfg.conditions[1] = cfg.conditions[0].clone();
    cfg.conditions[1].speed_m_per_s += 0.001;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.starts_with("conditions[1] (") && e.contains("names the same files as conditions[0]"), "{e}");
}
