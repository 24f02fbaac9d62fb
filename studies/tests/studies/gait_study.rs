//! The gait study's machinery on a reduced problem: outputs, resume and sharding, the
//! configuration's errors and the plausibility check.

use models::gait2d::{Gait2d, Gait2dParams};
use models::Model;
use std::path::Path;
use studies::batch::Shard;
use studies::gait::{report, run, GaitStudyConfig, GuessKind};
use studies::gait_problem::{check_plausibility, FullCycle, GaitObjective, PlausibilityLimits};
use studies::StudyError;

fn reduced(dir: &str) -> GaitStudyConfig {
    let mut cfg = GaitStudyConfig { starts: 2, threads: 2, initial_guess: GuessKind::Random, ..Default::default() };
    cfg.problem.nodes = 6;
    cfg.problem.max_iter_per_stage = 2;
    cfg.problem.max_time_per_stage_s = 0.0;
    cfg.problem.restore_at_start = false;
    cfg.output = std::env::temp_dir().join(format!("gait_study_{dir}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cfg.output);
    cfg
}

/// The summary without the fields that measure time.
fn summary_without_times(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for o in ["effort", "metabolic"] {
        let summary = v["objectives"][o].as_object_mut().unwrap();
        summary.remove("median_time_per_start_s");
        // the profile's counts must agree, its times cannot
        let profile = summary.get_mut("time_profile").and_then(|p| p.as_object_mut()).expect("a time profile");
        profile.retain(|key, _| !key.ends_with("_s"));
        assert!(profile.contains_key("iterations") && profile.contains_key("qp_solves"));
    }
    v
}

#[test]
fn reduced_run_writes_every_output_and_shards_resume_to_the_same_summary() {
    let whole = reduced("whole");
    let out = run(&whole, Shard::default()).unwrap();
    assert_eq!(out.records.len(), 4);
    assert!(out.failed.is_empty(), "{:?}", out.failed);
    for f in ["summary.json", "report.md", "gait_kinematics_kinetics.svg", "gait_muscles.svg", "stick_effort.svg"] {
        assert!(whole.output.join(f).is_file(), "{f} missing");
    }
    for r in &out.records {
        assert!(whole.output.join(&r.trajectory_csv).is_file());
        assert!(!r.stages.is_empty() && r.stages[0].solver.iterations <= 2);
        // a random start begins with the contact continuation; a stage cut short names
        // the constraint it left violated most
        assert_eq!(r.stages[0].contact_y0_m, Some(0.05));
        let w = r.stages[0].worst_constraint.as_deref().unwrap_or_default();
        assert!(w.starts_with("interval ") && w.ends_with(')'), "worst constraint {w:?}");
        // every model gives a rate or says why not (after two iterations an activation
        // may lie outside [0, 1]: the NLP bounds it below 0, the energy models take [0, 1])
        for model in ["CONT18", "UMB10"] {
            let why = r.energy_model_errors.get(model);
            assert!(
                r.metabolic_rate_w_per_kg.contains_key(model) || why.is_some_and(|e| e.contains("activation")),
                "{model}: neither a rate nor a reason ({why:?})"
            );
        }
    }
    let s = summary_without_times(&whole.output);
    assert_eq!(s["study"], "gait");
    for key in ["converged", "iteration_limit", "failed", "failures", "best"] {
        assert!(s["objectives"]["effort"].get(key).is_some(), "summary lacks {key}");
    }
    // two shards into one folder, the first one interrupted after its first start
    let sharded = reduced("sharded");
    let mut first = sharded.clone();
    first.starts = 1;
    let o1 = run(&first, "1/2".parse().unwrap()).unwrap();
    assert_eq!(o1.records.len(), 1);
    let o2 = run(&sharded, "1/2".parse().unwrap()).unwrap();
    assert_eq!(o2.records.len(), 2, "shard 1/2 holds starts 1 and 3 of 4");
    let o3 = run(&sharded, "2/2".parse().unwrap()).unwrap();
    assert_eq!(o3.records.len(), 4);
    assert_eq!(summary_without_times(&whole.output), summary_without_times(&sharded.output));
    // the report rebuilt from the records alone (`--report-only`) is the same; a folder
    // without starts is an error, not an empty report
    std::fs::remove_file(sharded.output.join("summary.json")).unwrap();
    let rebuilt = report(&sharded).unwrap();
    assert_eq!(rebuilt.records.len(), 4);
    assert!(sharded.output.join("report.md").is_file());
    assert_eq!(summary_without_times(&whole.output), summary_without_times(&sharded.output));
    let empty = reduced("empty");
    let e = report(&empty).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("holds no starts"), "{e}");
    assert!(!empty.output.exists(), "a report of nothing created {}", empty.output.display());
    // a rerun of a finished batch solves nothing again
    let again = run(&sharded, Shard::default()).unwrap();
    assert_eq!(again.records.len(), 4);
    let _ = std::fs::remove_dir_all(&whole.output);
    let _ = std::fs::remove_dir_all(&sharded.output);
}

#[test]
fn a_single_start_begins_from_the_winter_data() {
    let mut cfg = reduced("winter");
    cfg.starts = 1;
    cfg.initial_guess = GuessKind::Auto;
    cfg.objectives = vec![GaitObjective::Effort];
    let out = run(&cfg, Shard::default()).unwrap();
    assert!(out.failed.is_empty(), "{:?}", out.failed);
    assert_eq!(out.records.len(), 1);
    let r = &out.records[0];
    assert_eq!((r.seed, r.trajectory_csv.as_str()), (0, "starts/effort_winter.csv"));
    assert!(cfg.output.join("starts/effort_winter.json").is_file());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cfg.output.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["initial_guess"], "winter");
    let _ = std::fs::remove_dir_all(&cfg.output);
}

#[test]
fn bad_configuration_is_a_clear_error() {
    let e = GaitStudyConfig::from_toml("starts = 2\nspeed = 3", "c.toml").unwrap_err();
    assert!(matches!(&e, StudyError::Config { file, .. } if file == "c.toml") && e.exit_code() == 2, "{e:?}");
    let e = e.to_string();
    assert!(e.contains("c.toml") && e.contains("speed"), "{e}");
    let e = GaitStudyConfig::from_toml("[problem]\nnodes = \"many\"", "c.toml").unwrap_err().to_string();
    assert!(e.contains("nodes"), "{e}");
    let mut cfg = GaitStudyConfig::from_toml("objectives = [\"effort\"]\n[problem]\nnodes = 10", "c.toml").unwrap();
    assert_eq!(cfg.objectives, vec![GaitObjective::Effort]);
    cfg.problem.stages[1].epsilon = -1.0;
    let e = cfg.validate().unwrap_err();
    assert!(matches!(&e, StudyError::Setting { field, .. } if field == "stages[1].epsilon"), "{e:?}");
    assert_eq!((e.to_string().as_str(), e.exit_code()), ("stages[1].epsilon must be positive, got -1", 2));
    cfg.problem.stages[1].epsilon = 1e-2;
    cfg.problem.stages[0].contact_y0_m = Some(0.0);
    assert!(cfg.validate().unwrap_err().to_string().contains("stages[0].contact_y0_m"));
    cfg.problem.stages[0].contact_y0_m = Some(0.02);
    cfg.problem.random_guess_stages[1].nodes = Some(2);
    assert!(cfg.validate().unwrap_err().to_string().contains("random_guess_stages[1].nodes"));
    cfg.problem.random_guess_stages[1].nodes = None;
    cfg.problem.tolerance = 0.0;
    assert!(cfg.validate().unwrap_err().to_string().contains("tolerance"));
    cfg.problem.tolerance = 1e-6;
    cfg.problem.intermediate_tolerance = f64::NAN;
    assert!(cfg.validate().unwrap_err().to_string().contains("intermediate_tolerance"));
    cfg.problem.intermediate_tolerance = 1e-3;
    cfg.problem.bounds.knee_deg = [10.0, -10.0];
    assert!(cfg.validate().unwrap_err().to_string().contains("knee_deg"));
    cfg.problem.bounds.knee_deg = GaitStudyConfig::default().problem.bounds.knee_deg;
    cfg.problem.qp_factor = "mumps".into();
    assert!(cfg.validate().unwrap_err().to_string().contains("qp_factor"));
    cfg.problem.qp_factor = "qdldl".into();
    assert!(cfg.validate().is_ok());
    assert_eq!(cfg.problem.kkt_factor().unwrap(), solvers::KktFactor::Qdldl);
    assert!(GaitObjective::parse("speed").unwrap_err().to_string().contains("effort, metabolic"));
    // the Winter guess is one deterministic start; seed 0 is its name
    let mut cfg = GaitStudyConfig::from_toml("initial_guess = \"winter\"\nstarts = 3", "c.toml").unwrap();
    assert!(cfg.validate().unwrap_err().to_string().contains("initial_guess = winter"));
    cfg.initial_guess = GuessKind::Auto;
    assert!(cfg.validate().is_ok() && !cfg.winter_guess(), "auto with 3 starts is random");
    cfg.starts = 1;
    assert!(cfg.winter_guess(), "auto with one start is the Winter guess");
    cfg.initial_guess = GuessKind::Random;
    cfg.first_seed = 0;
    assert!(cfg.validate().unwrap_err().to_string().contains("first_seed"));
    // seeds past the largest would wrap to 0, the Winter start
    (cfg.first_seed, cfg.starts) = (u64::MAX, 2);
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.starts_with("first_seed (18446744073709551615) plus 2 starts runs past the largest seed"), "{e}");
    (cfg.first_seed, cfg.starts) = (u64::MAX, 1);
    assert!(cfg.validate().is_ok());
    cfg.objectives = vec![GaitObjective::Effort, GaitObjective::Metabolic, GaitObjective::Effort];
    let e = cfg.validate().unwrap_err().to_string();
    assert_eq!(e, "objectives[2] lists effort twice (each objective's starts run once)");
    assert!(GaitStudyConfig::from_toml("initial_guess = \"data\"", "c.toml")
        .unwrap_err()
        .to_string()
        .contains("initial_guess"));
    assert!(GuessKind::parse("data").unwrap_err().to_string().contains("auto, random, winter"));
    // a stance cannot end above the force that starts it
    let e = GaitStudyConfig::from_toml("[plausibility]\nstance_release_bw = 0.2", "c.toml").unwrap().validate();
    assert!(e.unwrap_err().to_string().contains("stance_release_bw"));
    let e = GaitStudyConfig::from_toml("[plausibility]\nmax_penetration_m = -1", "c.toml").unwrap().validate();
    assert!(e.unwrap_err().to_string().contains("max_penetration_m"));
}

/// Standing still with both feet flat on the ground: one (whole-cycle) stance per foot,
/// no flight, plausible. The same with a toe moving up fast inside the ground (the
/// damping term then makes the ground pull): implausible, and the reason says so.
#[test]
fn plausibility_check_accepts_standing_and_rejects_a_pulling_ground() {
    let model = Gait2d::new(Gait2dParams::recommended());
    let mut x = vec![0.0; 50];
    // hip height such that the contact points sit 4 mm in the ground
    let pts = model.stick_points(&x[..9]);
    x[1] = -pts[4][1] - 0.004;
    let cycle = |x: &Vec<f64>| FullCycle {
        time: (0..10).map(|k| 0.1 * k as f64).collect(),
        points: (0..10).map(|_| (x.clone(), vec![0.0; 50], vec![0.0; 16])).collect(),
    };
    let limits = PlausibilityLimits::default();
    let p = check_plausibility(&model, &cycle(&x), &limits);
    assert!(p.plausible, "{:?}", p.reasons);
    assert_eq!((p.stance_phases, p.flight_nodes), ([1, 1], 0));
    // everything moving up at 3 m/s while in the ground: F_y = k d (1 − b ẏ) < 0
    let mut up = x.clone();
    up[10] = 3.0;
    let p = check_plausibility(&model, &cycle(&up), &limits);
    assert!(!p.plausible);
    assert!(p.reasons.iter().any(|r| r.contains("pulls")), "{:?}", p.reasons);
    // lifted 10 cm: a flight phase at every node
    let mut air = x.clone();
    air[1] += 0.1;
    let p = check_plausibility(&model, &cycle(&air), &limits);
    assert!(p.reasons.iter().any(|r| r.contains("flight")), "{:?}", p.reasons);
}

/// A running pattern (right stance, flight, left stance, flight) passes when flight is
/// allowed and fails when it is not; a foot that lands twice per cycle fails either way.
#[test]
fn plausibility_check_allows_flight_for_running_only() {
    let model = Gait2d::new(Gait2dParams::recommended());
    let upright = vec![0.0; 50];
    let pts = model.stick_points(&upright[..9]);
    let ground = -pts[4][1] - 0.004; // contact points 4 mm in the ground
                                     // one leg's knee flexed 60° lifts that foot; hip up 10 cm: flight
    let state = |phase: &str| {
        let mut x = upright.clone();
        x[1] = ground;
        match phase {
            "right" => x[7] = -60f64.to_radians(),
            "left" => x[4] = -60f64.to_radians(),
            _ => x[1] = ground + 0.1,
        }
        x
    };
    let cycle = |phases: &[&str]| FullCycle {
        time: (0..phases.len()).map(|k| 0.05 * k as f64).collect(),
        points: phases.iter().map(|p| (state(p), vec![0.0; 50], vec![0.0; 16])).collect(),
    };
    let running: Vec<&str> = ["right"; 4].into_iter().chain(["air"; 2]).chain(["left"; 4]).chain(["air"; 2]).collect();
    let allow = PlausibilityLimits { allow_flight: true, ..Default::default() };
    let p = check_plausibility(&model, &cycle(&running), &allow);
    assert!(p.plausible, "{:?}", p.reasons);
    assert_eq!((p.stance_phases, p.flight_nodes), ([1, 1], 4));
    let p = check_plausibility(&model, &cycle(&running), &PlausibilityLimits::default());
    assert!(p.reasons.iter().any(|r| r.contains("flight")), "{:?}", p.reasons);
    // hopping on the right foot twice per cycle
    let hopping: Vec<&str> = ["right"; 2]
        .into_iter()
        .chain(["air"; 2])
        .chain(["right"; 2])
        .chain(["air"; 2])
        .chain(["left"; 4])
        .chain(["air"])
        .collect();
    let p = check_plausibility(&model, &cycle(&hopping), &allow);
    assert!(!p.plausible && p.reasons.iter().any(|r| r.contains("right foot has 2 stance")), "{:?}", p.reasons);
}

/// The data reader behind the data-based guess and the figures' bands.
#[test]
fn gait_data_reads_the_winter_file_and_names_what_is_missing() {
    use studies::gait_problem::{DataTable, GaitData, WINTER_WALKING_CSV};
    let table = DataTable::parse(WINTER_WALKING_CSV, "winter.csv").unwrap();
    let hip = table.column("hip_flexion_r_angle_mean_rad").unwrap()[0];
    let d = GaitData::parse(WINTER_WALKING_CSV, "winter.csv").unwrap();
    assert!((d.angles_at(0.0)[0] - hip).abs() < 1e-12);
    // periodic: one cycle later is the same posture
    let (a, b) = (d.angles_at(0.3), d.angles_at(1.3));
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9));
    // the file ends at 0.98: between it and 1.0 the curve closes onto the first row
    let hips = table.column("hip_flexion_r_angle_mean_rad").unwrap();
    let mid = 0.5 * (hips[hips.len() - 1] + hips[0]);
    assert!((d.angles_at(0.99)[0] - mid).abs() < 1e-9);
    let e = table.column("pelvis_tilt").unwrap_err().to_string();
    assert!(e.contains("winter.csv") && e.contains("pelvis_tilt"), "{e}");
    // a right-leg-only file (the P01 running data): the left leg is the right one half a
    // cycle later
    let run = GaitData::parse(studies::correlation::P01_RUNNING_CSV, "p01.csv").unwrap();
    let (now, later) = (run.angles_at(0.1), run.angles_at(0.6));
    assert!((0..3).all(|j| (now[3 + j] - later[j]).abs() < 1e-12), "{now:?} {later:?}");
    let e = DataTable::parse("fraction,x\n0,1\n0.5,oops\n", "t.csv").err().unwrap();
    assert!(matches!(&e, StudyError::Data { line: Some(3), column: Some(c), .. } if c == "x"), "{e:?}");
    assert_eq!(e.to_string(), "t.csv, line 3, column `x`: `oops` is not a finite number");
    // comment lines count: the line is the file's
    let e = DataTable::parse("# measured\nfraction,x\n0,1\n\n0.5,NaN\n", "t.csv").err().unwrap();
    assert!(e.to_string().starts_with("t.csv, line 5, column `x`: `NaN`"), "{e}");
    let e = DataTable::parse("fraction,x\n0,1\n0.5\n", "t.csv").err().unwrap();
    assert!(e.to_string().contains("line 3: 1 cells, the header has 2"), "{e}");
}

/// The unfolded cycle starts at node 0 itself and reaches its mirror image at T/2 (the
/// seam the backward-Euler intervals do not hold as a collocation point).
#[test]
fn full_cycle_starts_at_node_zero_and_mirrors_it_at_half_cycle() {
    let cfg = studies::gait_problem::GaitProblemConfig { nodes: 6, ..Default::default() };
    let t = studies::gait_problem::build(&cfg, &Gait2dParams::recommended(), GaitObjective::Effort, &cfg.stages[0])
        .unwrap();
    let y = t.random_guess(3);
    let nodes = t.unpack(&y);
    let cycle = studies::gait_problem::full_cycle(&t, &y, &cfg);
    let col = |name: &str| nodes.column_values(nodes.column(name).unwrap());
    let model = t.problem().model();
    let state = |name: &str| model.layout().states.iter().position(|v| v.name == name).unwrap();
    let (hip_r, hip_l, trunk_x) = (col("hip_r"), col("hip_l"), col("trunk_x"));
    let n = cfg.nodes;
    assert_eq!(cycle.points.len(), 2 * n);
    for k in 0..n {
        let x = &cycle.points[k].0;
        assert!((x[state("hip_r")] - hip_r[k]).abs() < 1e-12, "node {k}: hip_r");
        assert!((x[state("hip_l")] - hip_l[k]).abs() < 1e-12, "node {k}: hip_l");
    }
    let half = &cycle.points[n].0;
    assert!((half[state("hip_r")] - hip_l[0]).abs() < 1e-12, "T/2: right hip = node 0's left hip");
    assert!((half[state("hip_l")] - hip_r[0]).abs() < 1e-12);
    let shift = cfg.speed_m_per_s * cfg.half_cycle();
    assert!((half[state("trunk_x")] - trunk_x[0] - shift).abs() < 1e-12);
}

/// The activations' lower bound is below 0 (see `GaitBounds::activation`), but a random
/// guess still draws them in [0, 1], and every other variable within its bounds.
#[test]
fn random_guess_draws_activations_in_the_unit_interval() {
    let cfg = studies::gait_problem::GaitProblemConfig { nodes: 6, ..Default::default() };
    assert!(cfg.bounds.activation[0] < 0.0);
    let t = studies::gait_problem::build(&cfg, &Gait2dParams::recommended(), GaitObjective::Effort, &cfg.stages[0])
        .unwrap();
    let y = studies::gait_problem::random_guess(&t, &cfg, 7);
    let nodes = t.unpack(&y);
    let b = solvers::Nlp::bounds(&t);
    assert!(y.iter().enumerate().all(|(j, v)| *v >= b.x_lower[j] && *v <= b.x_upper[j]));
    let layout = t.problem().model().layout();
    let mut activations = Vec::new();
    for v in layout.states.iter().filter(|v| v.name.starts_with("a_")) {
        activations.extend(nodes.column_values(nodes.column(&v.name).unwrap()));
    }
    assert_eq!(activations.len(), 16 * cfg.nodes);
    assert!(activations.iter().all(|a| (0.0..=1.0).contains(a)), "{activations:?}");
    // spread over the interval, not squeezed against one end
    let mean = activations.iter().sum::<f64>() / activations.len() as f64;
    assert!((0.35..0.65).contains(&mean), "mean activation {mean}");
    // the same seed gives the same guess
    assert_eq!(studies::gait_problem::random_guess(&t, &cfg, 7), y);
}

#[test]
fn a_force_flickering_about_the_stance_threshold_is_one_stance_phase() {
    use studies::gait_problem::stance_nodes;
    // the landing of subject 2 at 1.8 m/s (N; threshold 36, release 18): 25, 40, 30, 419
    let landing = [17.0, 25.0, 40.0, 30.0, 419.0, 900.0, 600.0, 84.0, 30.0, 10.0, 0.0, 5.0];
    let on = stance_nodes(&landing, 36.0, 18.0);
    assert_eq!(on, [false, false, true, true, true, true, true, true, true, false, false, false]);
    // around the cycle: a stance that spans the cycle's end keeps its state across it
    let wrapped = [30.0, 500.0, 10.0, 0.0, 0.0, 40.0];
    assert_eq!(stance_nodes(&wrapped, 36.0, 18.0), [true, true, false, false, false, true]);
    // a real second stance (the force down to zero in between) stays two
    let two = [0.0, 100.0, 100.0, 0.0, 100.0, 0.0];
    assert_eq!(stance_nodes(&two, 36.0, 18.0), [false, true, true, false, true, false]);
    // a swing foot brushing the ground below the threshold is never in stance
    assert!(stance_nodes(&[16.0, 16.0, 10.0], 36.0, 18.0).iter().all(|&s| !s));
}

/// A stage's contact transition width reaches the model of that stage only.
#[test]
fn a_stage_can_widen_the_contact_transition() {
    use studies::gait_problem::{build, GaitProblemConfig, GaitStage};
    let cfg = GaitProblemConfig { nodes: 6, ..Default::default() };
    let params = Gait2dParams::recommended();
    let soft = GaitStage { contact_y0_m: Some(0.05), ..GaitStage::new(1e-2, 0.012) };
    let t = build(&cfg, &params, GaitObjective::Effort, &soft).unwrap();
    assert_eq!(t.problem().model().params.contact.y0, 0.05);
    let t = build(&cfg, &params, GaitObjective::Effort, &GaitStage::new(1e-2, 0.012)).unwrap();
    assert_eq!(t.problem().model().params.contact.y0, params.contact.y0);
}

/// Mesh continuation inside a start: each stage runs on its own mesh (never finer than the
/// problem's), and the next stage starts from its solution interpolated onto its mesh.
#[test]
fn stages_on_coarser_meshes_hand_on_their_solution_interpolated() {
    use studies::gait_problem::{solve_start, GaitProblemConfig, GaitStage, InitialGuess};
    let cfg = GaitProblemConfig {
        nodes: 8,
        max_iter_per_stage: 2,
        stage_continue_violation: 1e9,
        random_guess_stages: vec![GaitStage::new(1e-2, 0.012).with_soft_contact(0.05, 2).on_mesh(5)],
        stages: vec![GaitStage::new(1e-2, 0.012).on_mesh(6), GaitStage::new(1e-2, 0.012).on_mesh(20)],
        ..Default::default()
    };
    let params = Gait2dParams::recommended();
    let r = solve_start(&cfg, &params, GaitObjective::Effort, &InitialGuess::Random(1), &mut |_| {
        Box::new(solvers::NoObserver)
    })
    .unwrap();
    let nodes: Vec<Option<usize>> = r.stages.iter().map(|s| s.nodes).collect();
    assert_eq!(nodes, [Some(5), Some(6), Some(8)]);
    assert_eq!(r.transcription.nodes(), 8);
    assert_eq!(r.y.len(), solvers::Nlp::n(&r.transcription));
    assert!(r.y.iter().all(|v| v.is_finite()));
}

/// The example configurations shipped with the study parse and validate.
#[test]
fn shipped_configurations_are_valid() {
    let text = include_str!("../../configs/gait_effort_coarse_mesh.toml");
    let cfg = GaitStudyConfig::from_toml(text, "gait_effort_coarse_mesh.toml").unwrap();
    cfg.validate().unwrap();
    assert_eq!(cfg.objectives, vec![GaitObjective::Effort]);
    let nodes: Vec<Option<usize>> = cfg.problem.stages_for(true).iter().map(|s| s.nodes).collect();
    assert_eq!(nodes, [Some(10), Some(10), Some(10), Some(15), None]);
    assert_eq!(cfg.problem.bounds.min_vertical_grf_bw, Some(-0.05));
    // the other bounds are the defaults
    let bounds = studies::gait_problem::GaitBounds { min_vertical_grf_bw: None, ..cfg.problem.bounds };
    assert_eq!(bounds, studies::gait_problem::GaitBounds::default());
    // the metabolic batch: the same problem and stages, its own objective and folder
    let text = include_str!("../../configs/gait_metabolic_coarse_mesh.toml");
    let metabolic = GaitStudyConfig::from_toml(text, "gait_metabolic_coarse_mesh.toml").unwrap();
    metabolic.validate().unwrap();
    assert_eq!(metabolic.objectives, vec![GaitObjective::Metabolic]);
    assert_eq!(metabolic.problem, cfg.problem);
    assert_ne!(metabolic.output, cfg.output);
    // both are the study's defaults written out: `--starts 50` runs the same study
    let default = GaitStudyConfig::default();
    assert_eq!(cfg.problem, default.problem);
    assert_eq!((default.initial_guess, default.starts), (GuessKind::Random, 1));
    // the Winter-guess configuration: the problem's single-mesh stages, no bound on the pull
    let text = include_str!("../../configs/gait_winter_guess.toml");
    let winter = GaitStudyConfig::from_toml(text, "gait_winter_guess.toml").unwrap();
    winter.validate().unwrap();
    assert!(winter.winter_guess());
    assert_eq!(winter.problem.stages, studies::gait_problem::GaitProblemConfig::default().stages);
    assert_eq!(winter.problem.bounds.min_vertical_grf_bw, None);
    // the threshold-recruitment configuration changes the energy model alone
    let text = include_str!("../../configs/gait_metabolic_threshold_recruitment.toml");
    let tr = GaitStudyConfig::from_toml(text, "gait_metabolic_threshold_recruitment.toml").unwrap();
    tr.validate().unwrap();
    assert_eq!(
        tr.problem,
        studies::gait_problem::GaitProblemConfig { energy_model: "CONT18TR".into(), ..default.problem }
    );
}

/// A config file that sets part of `[problem]` changes only what it names: every other
/// problem setting is the study's default (before, a `[problem]` table brought the problem's
/// 1000 iterations per stage back where the command line's default run had 600).
#[test]
fn a_partial_problem_table_keeps_the_other_defaults() {
    let cfg = GaitStudyConfig::from_toml("[problem]\nnodes = 20\n", "partial.toml").unwrap();
    let default = GaitStudyConfig::default();
    assert_eq!(cfg.problem.nodes, 20);
    let mut expected = default.problem.clone();
    expected.nodes = 20;
    assert_eq!(cfg.problem, expected);
    assert_eq!(cfg, GaitStudyConfig { problem: expected, ..default });
}

/// The optional bound on the contact points' vertical force: its values are the
/// plausibility check's forces, its derivatives match central finite differences (in
/// contact, moving), and the problem gets four rows per collocation point.
#[test]
fn vertical_force_bound_matches_the_contact_model_and_finite_differences() {
    use ad::check::{check_hessian, check_jacobian, FdOptions};
    use ad::{Evaluator, Scalar, VectorFn};
    use solvers::Nlp;
    use studies::gait_problem::{build, contact_loads, GaitProblemConfig, GaitStage, VerticalGroundForce};
    struct Forces(Gait2d);
    impl VectorFn for Forces {
        fn n_in(&self) -> usize {
            18
        }
        fn n_out(&self) -> usize {
            4
        }
        fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
            y.copy_from_slice(&VerticalGroundForce::forces(&self.0, x));
        }
    }
    let model = Gait2d::new(Gait2dParams::recommended());
    let mut x = vec![0.0; 50];
    let pts = model.stick_points(&x[..9]);
    x[1] = -pts[4][1] - 0.004; // contact points 4 mm in the ground
    for (j, v) in x.iter_mut().enumerate().take(18).skip(2) {
        *v += 0.05 * ((j * 7 % 5) as f64 - 2.0); // a pose and velocities off symmetry
    }
    x[10] = 0.8; // rising at 0.8 m/s: the damping term is at work
    let f = Forces(model.clone());
    let mut y = [0.0; 4];
    f.values(&x[..18], &mut y);
    let loads: Vec<f64> = contact_loads(&model, &x).iter().map(|l| l.0).collect();
    assert_eq!(y.to_vec(), loads);
    assert!(y.iter().any(|v| v.abs() > 10.0), "no point in contact: {y:?}");
    let o = FdOptions { rtol: 1e-5, atol: 1e-5, ..Default::default() };
    let rep = check_jacobian(&f, &x[..18], &o);
    assert!(rep.ok, "{rep}");
    // second differences on a step well below the contact's 2 mm smoothing width
    let o2 = FdOptions { rel_step2: 1e-5, rtol: 1e-4, atol: 1e-2, ..o };
    let rep = check_hessian(&f, &x[..18], &[1.0, -0.5, 0.25, 2.0], &o2);
    assert!(rep.ok, "{rep}");
    // four rows per collocation point, bounded below by the weight fraction
    let mut cfg = GaitProblemConfig { nodes: 6, ..Default::default() };
    let stage = GaitStage::new(1e-2, 0.0);
    let without = build(&cfg, &Gait2dParams::recommended(), GaitObjective::Effort, &stage).unwrap();
    cfg.bounds.min_vertical_grf_bw = Some(-0.05);
    let with = build(&cfg, &Gait2dParams::recommended(), GaitObjective::Effort, &stage).unwrap();
    assert_eq!(with.m(), without.m() + 4 * 6);
    let bw = model.params.body.1 * model.params.gravity;
    let lower = with.bounds().g_lower;
    assert!(lower.iter().any(|&l| (l + 0.05 * bw).abs() < 1e-9));
    cfg.bounds.min_vertical_grf_bw = Some(0.1);
    assert!(cfg.validate().unwrap_err().to_string().contains("min_vertical_grf_bw"));
}
