//! One simulation of the correlation study, solved from the reference subject's solution in
//! an output folder, directly or through a subject continuation: for looking into a
//! simulation that failed, without the rest of the study. It writes into a scratch folder
//! (`results/correlation_simulation/`), never into the study's records.
//!
//! `cargo run --release -p studies --example correlation_simulation -- SUBJECT CONDITION [STEPS] [FOLDER]`
//!
//! CONDITION is the condition's index in the default configuration (0: walking 1.3 m/s,
//! 1: walking 1.8, 2: running 3.6, 3: running 4.3); STEPS the subject continuation's steps
//! (1: directly from the reference's solution; default 3); FOLDER the study's output
//! folder holding `runs/reference_<gait>.json` (default `results/correlation`).

use studies::batch::JobProgress;
use studies::correlation::{simulation_on_disk, solve_by_subject_continuation, CorrelationConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = studies::cli::Positional::from_env();
    let number = |k: usize, default: usize| a.number(k, default);
    let (subject, condition, steps) = (number(1, 1)?, number(2, 2)?, number(3, 3)?);
    let folder = std::path::PathBuf::from(a.text(4, "results/correlation"));
    let cfg = CorrelationConfig {
        subjects: studies::subjects::SubjectDistribution {
            subjects: subject.max(1),
            ..CorrelationConfig::default().subjects
        },
        subject_continuation_steps: steps.max(1),
        output: std::path::PathBuf::from("results/correlation_simulation"),
        ..Default::default()
    };
    cfg.validate()?;
    let (s, c, reference) = simulation_on_disk(&cfg, subject, condition, &folder)?;
    let (s, c, reference) = (&s, &c, &reference);
    std::fs::create_dir_all(cfg.output.join("runs")).map_err(|e| format!("{}: {e}", cfg.output.display()))?;
    eprintln!("subject {subject} ({:.3} m, {:.1} kg), {}, {steps} steps", s.height_m, s.mass_kg, c.label());
    let progress = JobProgress::quiet(&c.label());
    let r = solve_by_subject_continuation(&cfg, s, c, reference, &progress)?;
    for at in &r.earlier_attempts {
        println!(
            "{:<70} {:<12} {:>5} iterations {:>7.1} s, violation {:.1e}",
            at.initial_guess, at.status, at.iterations, at.time_s, at.primal_infeasibility
        );
    }
    println!(
        "{:<70} {:<12} {:>5} iterations, {:.1} s in all, cycle {:.3} s, objective {:.4}, plausible: {} {}",
        r.initial_guess,
        r.status,
        r.stages.iter().map(|s| s.solver.iterations).sum::<usize>(),
        r.time_s,
        r.cycle_duration_s,
        r.objective_value,
        r.plausibility.plausible,
        r.plausibility.reasons.join("; ")
    );
    Ok(())
}
