use super::config::{CorrelationConfig, GiveUp};
use super::continuation::solve_by_subject_continuation;
use super::data::{guess_data, tracking_data, GaitKind, TrackingData, TrackingSettings};
use super::records::{run_id, Attempt, GroupRecord, RunRecord};
use super::reference::solve_from_reference;
use super::report::{condition_of, cot_rm_corr};
use super::retries::{continuation_untried, failed_twice, solve_failed_from_own_speeds};
use super::simulation::{missed_checkpoint, run_simulation, RunProgress};
use super::start::{nearest_in_speed, reference_guess, reference_subject, speed_continuation_guess, Start};
use super::study::{group_needs_second_pass, run_group};
use super::tracking::{build_tracking, foot_grf};
use crate::batch::{JobProgress, Shard};
use crate::gait_problem::{data_guess, GaitProblemConfig};
use models::gait2d::{Gait2d, Gait2dParams};
use solvers::Observer;
use solvers::SqpStatus;

/// An output folder is tied to what its records depend on: more subjects, other threads
/// or `--retry-failed` may resume it, another mesh or time limit may not.
#[test]
fn record_settings_leave_out_what_only_chooses_what_runs() {
    let base = CorrelationConfig::default();
    let mut more = base.clone();
    more.subjects.subjects = 2 * base.subjects.subjects;
    more.threads = 7;
    more.retry_failed = true;
    more.subject_continuation_steps = 5;
    more.reference_max_iter = 10;
    more.data_guess_stages.clear();
    more.original_model = "KDB18".into();
    assert_eq!(base.record_settings(), more.record_settings());
    let mut other = base.clone();
    other.problem.nodes += 2;
    assert_ne!(base.record_settings(), other.record_settings());
    let mut other = base.clone();
    other.problem.max_time_per_stage_s += 60.0;
    assert_ne!(base.record_settings(), other.record_settings());
    let dir = std::env::temp_dir().join(format!("correlation_claim_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    crate::batch::claim_settings(&dir, &base.record_settings()).unwrap();
    crate::batch::claim_settings(&dir, &more.record_settings()).unwrap();
    let e = crate::batch::claim_settings(&dir, &other.record_settings()).unwrap_err().to_string();
    assert!(e.contains("max_time_per_stage_s"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_solve_that_misses_a_checkpoint_is_given_up_there() {
    let checks = CorrelationConfig::default().give_up;
    // converging: below 1 by iteration 150, below 0.1 by 300
    assert_eq!(missed_checkpoint(&checks, 150, 0.37), None);
    assert_eq!(missed_checkpoint(&checks, 300, 0.012), None);
    // the checks apply at their iteration only, to the smallest recent violation
    assert_eq!(missed_checkpoint(&checks, 149, 5.0), None);
    let r = missed_checkpoint(&checks, 150, 1.3).expect("above 1 at 150");
    assert!(r.contains("iteration 150") && r.contains("1.30e0"), "{r}");
    assert!(missed_checkpoint(&checks, 300, 0.15).is_some());
    assert!(missed_checkpoint(&checks, 300, f64::NAN).is_some(), "a NaN violation is not progress");
    assert_eq!(missed_checkpoint(&[], 300, 10.0), None);
    // the observer stops the solve and keeps the reason
    let progress = JobProgress::quiet("t");
    let gave_up = std::cell::RefCell::new(None);
    let mut obs =
        RunProgress { progress: &progress, label: "t".into(), give_up: &checks, recent: Vec::new(), gave_up: &gave_up };
    let info = |iter, primal_inf| solvers::IterInfo {
        iter,
        objective: 1.0,
        primal_inf,
        dual_inf: 1.0,
        penalty: 10.0,
        radius: 1.0,
        step: 0.1,
        ratio: 1.0,
        qp_solves: 1,
        qp_iterations: 20,
        rejected: 0,
        soc: false,
        newton: false,
        time: 1.0,
    };
    assert!(obs.on_iter(&info(60, 0.05)).is_continue());
    assert!(obs.on_iter(&info(140, 0.5)).is_continue());
    // a jump within the last 50 iterations after a low violation does not count
    assert!(obs.on_iter(&info(150, 3.0)).is_continue());
    // the 0.05 of iteration 60 is too long ago
    assert!(obs.on_iter(&info(300, 0.5)).is_break());
    assert!(gave_up.borrow().as_deref().is_some_and(|r| r.contains("iteration 300")));
    // a config with a bad checkpoint is refused, naming it
    let cfg = CorrelationConfig { give_up: vec![GiveUp { iteration: 0, violation: 1.0 }], ..Default::default() };
    assert!(cfg.validate().unwrap_err().to_string().contains("give_up[0]"));
    let cfg = CorrelationConfig { give_up: vec![GiveUp { iteration: 10, violation: -1.0 }], ..Default::default() };
    assert!(cfg.validate().unwrap_err().to_string().contains("give_up[0]"));
    let toml = "give_up = [{ iteration = 200, violation = 0.5 }]";
    let cfg = CorrelationConfig::from_toml(toml, "t.toml").unwrap();
    assert_eq!(cfg.give_up, vec![GiveUp { iteration: 200, violation: 0.5 }]);
}

#[test]
fn tracking_data_interpolate_periodically_with_floored_sds() {
    let d = tracking_data(GaitKind::Running, &TrackingSettings::default()).unwrap();
    let (m0, s0) = d.at(0.0);
    let (m1, _) = d.at(1.0);
    assert!(m0.iter().zip(&m1).all(|(a, b)| (a - b).abs() < 1e-12));
    // flight at the start of the P01 running cycle: measured SD 0, floored to 0.02 BW
    assert_eq!(s0[4], 0.02);
    assert!(s0[0] >= 2f64.to_radians());
    let e = TrackingData::parse("fraction,x\n0,1\n0.5,2\n", "t.csv", 0.01, 0.01).unwrap_err().to_string();
    assert!(e.contains("missing column"), "{e}");
    // user data with a negative SD or a NaN: the file, line and column are named
    let text = super::data::P01_RUNNING_CSV;
    let lines: Vec<&str> = text.lines().collect();
    let header = lines.iter().position(|l| l.contains(",fraction,")).expect("a header row");
    let sd = "GRF_y_r_GRF_sd_BW";
    let column = lines[header].split(',').position(|c| c == sd).expect("an SD column");
    for (bad, reason) in [("-0.1", "-0.1 is negative"), ("NaN", "`NaN` is not a finite number")] {
        let mut rows: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        let mut cells: Vec<&str> = lines[header + 3].split(',').collect();
        cells[column] = bad;
        rows[header + 3] = cells.join(",");
        let e = TrackingData::parse(&rows.join("\n"), "mine.csv", 0.01, 0.01).unwrap_err();
        let at = format!("mine.csv, line {}, column `{sd}`: {reason}", header + 4);
        assert!(e.to_string().starts_with(&at) && e.exit_code() == 2, "{e}");
    }
}

#[test]
fn speed_continuation_scales_the_forward_motion_and_keeps_the_rest() {
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig { nodes: 6, ..CorrelationConfig::default().problem },
        ..Default::default()
    };
    let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
    let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
    let stage = cfg.problem.stages[0];
    let t1 = build_tracking(&cfg, subject, slow, &stage).unwrap();
    let t2 = build_tracking(&cfg, subject, fast, &stage).unwrap();
    let mut y1 = data_guess(&t1, &cfg.problem_for(slow), &guess_data(GaitKind::Walking).unwrap());
    // a solved duration other than the initial one is carried over
    let ti = y1.len() - 1;
    y1[ti] *= 0.95;
    let ratio = fast.speed_m_per_s / slow.speed_m_per_s;
    let y2 = speed_continuation_guess(&t2, &t1, &y1, ratio).unwrap();
    let (a, b) = (t1.unpack(&y1), t2.unpack(&y2));
    assert!((t2.duration(&y2) - t1.duration(&y1)).abs() < 1e-12);
    for (ra, rb) in a.values.iter().zip(&b.values) {
        assert!((rb[0] - ratio * ra[0]).abs() < 1e-9 && (rb[9] - ratio * ra[9]).abs() < 1e-9);
        assert!((1..66).filter(|&j| j != 9).all(|j| (ra[j] - rb[j]).abs() < 1e-9));
    }
}

#[test]
fn reference_guess_scales_the_hip_height_and_keeps_the_rest() {
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig { nodes: 6, ..CorrelationConfig::default().problem },
        ..Default::default()
    };
    let reference = reference_subject(&cfg).unwrap();
    assert_eq!((reference.id, reference.height_m, reference.mass_kg), (0, 1.76, 73.5));
    let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
    let (c, stage) = (&cfg.conditions[0], cfg.problem.stages[0]);
    let t0 = build_tracking(&cfg, &reference, c, &stage).unwrap();
    let t1 = build_tracking(&cfg, subject, c, &stage).unwrap();
    let y0 = data_guess(&t0, &cfg.problem_for(c), &guess_data(GaitKind::Walking).unwrap());
    let ratio = subject.height_m / reference.height_m;
    let y1 = reference_guess(&t1, &y0, &reference.params, ratio, 1.0).unwrap();
    let (a, b) = (t0.unpack(&y0), t1.unpack(&y1));
    // geometric similarity: lengths and the duration × the height ratio, joint angles
    // and linear velocities kept, angular velocities ÷ the ratio
    assert!((t1.duration(&y1) - ratio * t0.duration(&y0)).abs() < 1e-12);
    let (fibres, angular_velocities) = (18..34, 11..18);
    let mut kept_worst: f64 = 0.0;
    for (ra, rb) in a.values.iter().zip(&b.values) {
        assert!((rb[1] - ratio * ra[1]).abs() < 1e-12, "hip height {} from {}", rb[1], ra[1]);
        assert!((rb[0] - ratio * ra[0]).abs() < 1e-12, "hip position {} from {}", rb[0], ra[0]);
        for j in angular_velocities.clone() {
            assert!((rb[j] - ra[j] / ratio).abs() < 1e-12, "variable {j}: {} from {}", rb[j], ra[j]);
        }
        let moved = |j: &usize| *j <= 1 || fibres.contains(j) || angular_velocities.contains(j);
        assert!((0..66).filter(|j| !moved(j)).all(|j| ra[j] == rb[j]));
        // the fibre lengths move so that every tendon keeps its force in units of
        // F_max (on the quadratic branch; the linear one is 1e-5 of it), not its l̃
        for (j, (m0, m1)) in reference.params.muscles.iter().zip(&subject.params.muscles).enumerate() {
            let (l0, l1) = (m0.length(&ra[3..9]), m1.length(&rb[3..9]));
            let (f0, f1) = (m0.hill.see_force(l0, ra[18 + j]), m1.hill.see_force(l1, rb[18 + j]));
            assert!((f1 - f0).abs() < 1e-4 * (1.0 + f0.abs()), "muscle {j}: SEE force {f1} from {f0}");
            let kept = m1.hill.see_force(l1, ra[18 + j]);
            if f0 > 0.05 {
                kept_worst = kept_worst.max((kept - f0).abs() / f0);
            }
        }
    }
    // with l̃ kept instead some tendon force would be off by more than 10 %
    assert!(kept_worst > 0.1, "{kept_worst}");
    // from another speed the forward motion is scaled too
    let y2 = reference_guess(&t1, &y0, &reference.params, ratio, 1.25).unwrap();
    for (ra, rb) in a.values.iter().zip(&t1.unpack(&y2).values) {
        assert!((rb[0] - 1.25 * ratio * ra[0]).abs() < 1e-12 && (rb[9] - 1.25 * ra[9]).abs() < 1e-12);
    }
    // a solution of another problem is an error, not a guess
    let e = reference_guess(&t1, &y0[1..], &reference.params, ratio, 1.0).unwrap_err().to_string();
    assert!(e.contains("variables"), "{e}");
}

/// A solve from the data runs the coarse `data_guess_stages` first, one from a converged
/// solution only the problem's stages; a stage not coarser than the problem is left out,
/// and a bad one is named.
#[test]
fn a_start_from_the_data_begins_on_the_coarse_mesh() {
    use crate::gait_problem::GaitStage;
    let dir = std::env::temp_dir().join(format!("correlation_data_stages_{}", std::process::id()));
    let coarse = GaitStage { nodes: Some(4), max_iter: Some(1), ..GaitStage::new(1e-3, 0.0) };
    let as_fine = GaitStage { nodes: Some(6), ..coarse };
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig {
            nodes: 6,
            max_iter_per_stage: 2,
            // the next stage follows a stage that did not converge
            stage_continue_violation: 1e9,
            ..CorrelationConfig::default().problem
        },
        data_guess_stages: vec![coarse, as_fine],
        output: dir.clone(),
        ..Default::default()
    };
    cfg.validate().unwrap();
    let c = &cfg.conditions[0];
    assert_eq!(cfg.problem_from_data(c).stages, vec![coarse, cfg.problem.stages[0]]);
    let progress = crate::batch::JobProgress::quiet("test");
    let reference = reference_subject(&cfg).unwrap();
    let from_data = run_simulation(&cfg, &reference, c, Start::Data, true, &progress).unwrap();
    let nodes: Vec<_> = from_data.record.stages.iter().map(|s| (s.nodes, s.solver.iterations)).collect();
    assert_eq!(nodes, vec![(Some(4), 1), (Some(6), 2)]);
    assert_eq!(from_data.y.len(), solvers::Nlp::n(&from_data.transcription));
    let mut converged = from_data.record;
    converged.status = SqpStatus::Converged;
    let from_solution = run_simulation(&cfg, &reference, c, Start::Reference(&converged), false, &progress).unwrap();
    assert_eq!(from_solution.record.stages.iter().map(|s| s.nodes).collect::<Vec<_>>(), vec![Some(6)]);
    let bad = CorrelationConfig { data_guess_stages: vec![GaitStage { epsilon: -1.0, ..coarse }], ..cfg.clone() };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("data_guess_stages[0]") && e.contains("epsilon"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_subject_starts_from_a_converged_reference_and_else_from_the_data() {
    let dir = std::env::temp_dir().join(format!("correlation_reference_{}", std::process::id()));
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
        output: dir.clone(),
        // the continuation between the two starts has its own test
        subject_continuation_steps: 1,
        ..Default::default()
    };
    let progress = crate::batch::JobProgress::quiet("test");
    let c = &cfg.conditions[0];
    let reference = reference_subject(&cfg).unwrap();
    let solved = run_simulation(&cfg, &reference, c, Start::Data, true, &progress).unwrap();
    let mut r = solved.record;
    assert_eq!(r.solution, solved.y);
    assert_eq!(r.initial_guess, "winter_normal_walking.csv");
    let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
    // two iterations do not converge: the subject starts from the data
    let s = run_simulation(&cfg, subject, c, Start::Reference(&r), false, &progress).unwrap();
    assert_eq!(s.record.initial_guess, "winter_normal_walking.csv");
    assert!(s.record.solution.is_empty());
    r.status = SqpStatus::Converged;
    let s = run_simulation(&cfg, subject, c, Start::Reference(&r), false, &progress).unwrap();
    assert_eq!(s.record.initial_guess, "reference subject's 1.30 m/s solution");
    // a start from the reference that does not converge is followed by one from the data
    let first = s.record;
    let retried = solve_from_reference(&cfg, subject, c, Some(&r), &progress).unwrap();
    assert_eq!(retried.initial_guess, "winter_normal_walking.csv");
    assert_eq!(retried.earlier_attempts.len(), 1, "{:?}", retried.earlier_attempts);
    let a = &retried.earlier_attempts[0];
    assert_eq!((a.initial_guess.as_str(), a.status.as_str()), (first.initial_guess.as_str(), first.status.as_str()));
    assert_eq!(a.iterations, 2);
    assert!(retried.time_s > a.time_s);
    let once = CorrelationConfig { retry_from_data: false, ..cfg.clone() };
    let kept = solve_from_reference(&once, subject, c, Some(&r), &progress).unwrap();
    assert!(kept.earlier_attempts.is_empty() && kept.initial_guess == first.initial_guess);
    // the first attempt's own iteration limit
    let capped = CorrelationConfig { reference_start_max_iter: 1, retry_from_data: false, ..cfg.clone() };
    let one = solve_from_reference(&capped, subject, c, Some(&r), &progress).unwrap();
    assert_eq!(one.stages.iter().map(|s| s.solver.iterations).sum::<usize>(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every step of a subject continuation starts from the one before and is listed in
/// the record; one that does not converge ends it.
#[test]
fn a_subject_continuation_steps_from_the_reference_to_the_subject() {
    let dir = std::env::temp_dir().join(format!("correlation_continuation_{}", std::process::id()));
    // a tolerance every point meets: each step converges at once
    let loose =
        GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, tolerance: 1e12, ..CorrelationConfig::default().problem };
    let cfg = CorrelationConfig { problem: loose, output: dir.clone(), ..Default::default() };
    assert_eq!(cfg.subject_continuation_steps, 3);
    let progress = crate::batch::JobProgress::quiet("test");
    let c = &cfg.conditions[0];
    let reference = reference_subject(&cfg).unwrap();
    let r = run_simulation(&cfg, &reference, c, Start::Data, true, &progress).unwrap().record;
    assert!(r.converged(), "{}", r.status);
    let subject = &cfg.subjects.draw(&Gait2dParams::recommended()).unwrap()[0];
    let rec = solve_by_subject_continuation(&cfg, subject, c, &r, &progress).unwrap();
    let from = "reference subject's 1.30 m/s solution";
    assert_eq!(rec.initial_guess, format!("{from} (subject continuation, step 3/3)"));
    let starts: Vec<&str> = rec.earlier_attempts.iter().map(|a| a.initial_guess.as_str()).collect();
    assert_eq!(
        starts,
        [format!("{from} (subject continuation, step 1/3)"), format!("{from} (subject continuation, step 2/3)")]
    );
    // each attempt's own time, the record's with theirs
    let own = rec.time_s - rec.earlier_attempts.iter().map(|a| a.time_s).sum::<f64>();
    assert!(own > 0.0 && rec.earlier_attempts.iter().all(|a| a.time_s > 0.0), "{rec:?}");
    assert!(!continuation_untried(&rec));
    // the last step is the subject itself: its point is the one solved for it
    let t = build_tracking(&cfg, subject, c, &cfg.problem.stages[0]).unwrap();
    assert_eq!(rec.solution.len(), solvers::Nlp::n(&t));
    // with the real tolerance two iterations do not converge: the first step ends it,
    // then the start from the data follows
    let strict =
        CorrelationConfig { problem: GaitProblemConfig { tolerance: 1e-6, ..cfg.problem.clone() }, ..cfg.clone() };
    let one = solve_by_subject_continuation(&strict, subject, c, &r, &progress).unwrap();
    assert!(!one.converged() && one.earlier_attempts.is_empty());
    assert_eq!(one.initial_guess, format!("{from} (subject continuation, step 1/3)"));
    assert!(!continuation_untried(&one), "a continuation is tried once");
    let all = solve_from_reference(&strict, subject, c, Some(&r), &progress).unwrap();
    let starts: Vec<&str> = all.earlier_attempts.iter().map(|a| a.initial_guess.as_str()).collect();
    assert_eq!(starts, [from.to_string(), format!("{from} (subject continuation, step 1/3)")]);
    assert_eq!(all.initial_guess, "winter_normal_walking.csv");
    // off: the start from the data follows the reference's directly
    let off = CorrelationConfig { subject_continuation_steps: 1, ..strict.clone() };
    assert_eq!(solve_from_reference(&off, subject, c, Some(&r), &progress).unwrap().earlier_attempts.len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_nearest_speed_is_chosen_and_ties_go_to_the_first() {
    let speeds = [1.3, 1.8, 3.6, 4.3];
    assert_eq!(nearest_in_speed(speeds.iter(), 4.0, |v| **v), Some(&4.3));
    assert_eq!(nearest_in_speed([1.0, 2.0, 3.0].iter(), 1.5, |v| **v), Some(&1.0), "a tie");
    assert_eq!(nearest_in_speed(speeds.iter().filter(|v| **v > 5.0), 4.0, |v| **v), None);
}

#[test]
fn a_speed_that_failed_is_solved_again_from_the_nearest_converged_one() {
    let dir = std::env::temp_dir().join(format!("correlation_second_pass_{}", std::process::id()));
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
        output: dir.clone(),
        ..Default::default()
    };
    let progress = crate::batch::JobProgress::quiet("test");
    let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
    let reference = reference_subject(&cfg).unwrap();
    let mut done = run_simulation(&cfg, &reference, slow, Start::Data, true, &progress).unwrap().record;
    done.status = SqpStatus::Converged;
    let failed = run_simulation(&cfg, &reference, fast, Start::Data, true, &progress).unwrap().record;
    assert!(!failed.converged());
    let earlier = GroupRecord { subject: 0, gait: GaitKind::Walking, runs: vec![done.clone(), failed.clone()] };
    assert!(group_needs_second_pass(&earlier));
    let g = run_group(&cfg, &reference, &[fast, slow], true, Some(&earlier), &progress).unwrap();
    // the converged speed is kept as it was, the failed one solved from it
    assert_eq!(g.runs[0], done);
    let again = &g.runs[1];
    assert_eq!(again.initial_guess, "1.30 m/s solution");
    assert_eq!(again.earlier_attempts, vec![Attempt::of(&failed)]);
    assert!(!group_needs_second_pass(&g), "a speed is retried once");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_simulation_that_failed_twice_starts_from_the_subjects_own_solution() {
    let dir = std::env::temp_dir().join(format!("correlation_own_speed_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = CorrelationConfig {
        problem: GaitProblemConfig { nodes: 6, max_iter_per_stage: 2, ..CorrelationConfig::default().problem },
        output: dir.clone(),
        ..Default::default()
    };
    let subjects = cfg.subjects.draw(&Gait2dParams::recommended()).unwrap();
    let s = &subjects[0];
    let (slow, fast) = (&cfg.conditions[0], &cfg.conditions[1]);
    let t = build_tracking(&cfg, s, fast, &cfg.problem.stages[0]).unwrap();
    let mut plausible = record(s.id, fast.speed_m_per_s, 4.0, 4.0, true);
    plausible.solution = data_guess(&t, &cfg.problem_for(fast), &guess_data(GaitKind::Walking).unwrap());
    let mut failed = record(s.id, slow.speed_m_per_s, 4.0, 4.0, false);
    failed.status = SqpStatus::IterationLimit;
    let data = Attempt {
        initial_guess: "reference".into(),
        status: SqpStatus::IterationLimit,
        iterations: 2,
        objective_value: 1.0,
        primal_infeasibility: 1.0,
        time_s: 1.0,
    };
    failed.earlier_attempts = vec![data];
    assert!(failed_twice(&failed) && !failed_twice(&plausible));
    let runs = dir.join("runs");
    std::fs::create_dir_all(&runs).unwrap();
    for r in [&plausible, &failed] {
        let g = GroupRecord { subject: s.id, gait: GaitKind::Walking, runs: vec![r.clone()] };
        let c = condition_of(&cfg, r).unwrap();
        std::fs::write(runs.join(format!("{}.json", run_id(s.id, c))), serde_json::to_string(&g).unwrap()).unwrap();
    }
    let jobs = vec![(run_id(s.id, slow), (s, vec![slow])), (run_id(s.id, fast), (s, vec![fast]))];
    let report = solve_failed_from_own_speeds(&cfg, &jobs, &runs, Shard::default(), 1).unwrap();
    assert_eq!((report.ran, report.errors.len()), (1, 0));
    let g: GroupRecord = crate::batch::read_record(&runs, &run_id(s.id, slow)).expect("its record");
    let again = &g.runs[0];
    assert_eq!(again.initial_guess, "1.80 m/s solution of this subject");
    assert_eq!(again.earlier_attempts.len(), 2);
    assert!(!again.solution.is_empty() && !failed_twice(again), "tried once");
    // nothing left to do on a second pass
    let report = solve_failed_from_own_speeds(&cfg, &jobs, &runs, Shard::default(), 1).unwrap();
    assert_eq!(report.ran, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

fn record(subject: usize, speed: f64, original: f64, cont: f64, plausible: bool) -> RunRecord {
    serde_json::from_value(serde_json::json!({
        "subject": subject, "gait": "walking", "speed_m_per_s": speed, "status": "converged",
        "initial_guess": "test", "stages": [], "time_s": 1.0, "objective_value": 0.0, "objective_terms": {},
        "cycle_duration_s": 1.0, "metabolic_rate_w_per_kg": {},
        "cost_of_transport_j_per_kg_m": { "UMB10": original, "CONT18": cont },
        "plausibility": { "plausible": plausible, "reasons": [], "min_point_grf_y_bw": 0.0,
                          "stance_phases": [1, 1], "flight_nodes": 0, "max_penetration_m": 0.0 },
        "energy_model_errors": {}, "trajectory_csv": "x.csv",
    }))
    .unwrap()
}

#[test]
fn correlation_uses_subjects_with_two_usable_simulations() {
    let mut rs = Vec::new();
    for s in 1..=3 {
        for (k, v) in [1.3, 1.8, 3.6].into_iter().enumerate() {
            let x = 3.0 + k as f64 + 0.1 * s as f64;
            rs.push(record(s, v, x, 1.1 * x + 0.01 * (k * s) as f64, true));
        }
    }
    // subject 4: one plausible simulation only, an outlier that must not count
    rs.push(record(4, 1.3, 10.0, 0.0, true));
    rs.push(record(4, 1.8, 11.0, 50.0, false));
    let (r, rms) = cot_rm_corr(&rs, "UMB10", "CONT18").unwrap();
    assert_eq!((r.subjects, r.observations), (3, 9));
    assert!(r.r > 0.99 && (r.slope - 1.1).abs() < 0.05, "{r:?}");
    assert!(rms > 0.0);
}

#[test]
fn foot_grf_is_the_sum_of_the_contact_points() {
    let model = Gait2d::new(Gait2dParams::recommended());
    let mut x = vec![0.0; 50];
    x[1] = 0.92; // feet slightly in the ground
    let grf = foot_grf(&model, &x);
    let loads = crate::gait_problem::contact_loads(&model, &x);
    let right: f64 = loads[..2].iter().map(|l| l.0).sum();
    assert!((grf[0][1] - right).abs() < 1e-9 * right.abs().max(1.0), "{} vs {right}", grf[0][1]);
}
