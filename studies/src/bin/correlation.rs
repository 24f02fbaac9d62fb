//! Study C: the continuous against the original energy model over virtual subjects walking
//! and running at four speeds (`studies.md` §4).
//! `cargo run --release -p studies --bin correlation -- --help`

use clap::Parser;
use studies::cli::{or_exit, print_config, BatchArgs, StudyArgs};
use studies::correlation::{cot_rm_corr, report, run, table, CorrelationConfig};
use studies::StudyError;

const EXIT_STATUS: &str = "Exit status: 0 when the repeated-measures correlation of the two models' costs of \
transport could be computed from the simulations on disk; 1 when it could not (too few converged simulations) or \
the run could not be completed; 2 for bad input (a config, a setting, an output folder of other settings); 3 when \
jobs failed (an error, a panic, workers that died running them: listed in summary.json and report.md), which a \
rerun tries again.

Workers: any number of correlation processes may run on one --output folder at once: each simulation is claimed \
before it is solved, and a stopped worker's claims are taken over once another worker has watched their heartbeat \
stand still for STUDIES_CLAIM_TIMEOUT_S seconds (default 60).";

/// Tracking simulations of virtual subjects; the cost of transport under the continuous
/// and the original Umberger model compared by a repeated-measures correlation. Every
/// option can also be set in a TOML config (`--config`); the command line overrides it.
#[derive(Parser, Debug)]
#[command(name = "correlation", version, after_help = EXIT_STATUS)]
struct Args {
    #[command(flatten)]
    study: StudyArgs,
    #[command(flatten)]
    batch: BatchArgs,
    /// Number of virtual subjects (the paper: 20).
    #[arg(long)]
    subjects: Option<usize>,
    /// Seed of the subjects' generator.
    #[arg(long)]
    subject_seed: Option<u64>,
    /// Solve again from the data the simulations on disk that started from the reference
    /// subject's solution and did not converge to a plausible gait (unless already retried).
    #[arg(long)]
    retry_failed: bool,
}

fn config(a: &Args) -> Result<CorrelationConfig, StudyError> {
    let mut cfg = a.study.read(CorrelationConfig::read, |c| &mut c.output)?;
    if let Some(v) = a.subjects {
        cfg.subjects.subjects = v;
    }
    if let Some(v) = a.subject_seed {
        cfg.subjects.seed = v;
    }
    if let Some(v) = a.batch.threads {
        cfg.threads = v;
    }
    a.batch.apply_to(&mut cfg.problem);
    cfg.retry_failed = a.retry_failed;
    cfg.validate()?;
    Ok(cfg)
}

fn main() {
    let args = Args::parse();
    let cfg = or_exit("correlation", config(&args));
    if args.study.print_config {
        print_config("correlation", &cfg);
        return;
    }
    let out = or_exit("correlation", if args.batch.report_only { report(&cfg) } else { run(&cfg, args.batch.shard) });
    println!("\n{}", table(&cfg, &out.records));
    let correlation = cot_rm_corr(&out.records, &cfg.original_model, "CONT18");
    out.print_files(&format!(
        "{}/runs/ (a JSON record per job, the reference subject's included, and a CSV trajectory per simulation)",
        cfg.output.display()
    ));
    if !out.failed.is_empty() {
        eprintln!(
            "correlation: {} job(s) failed without a record (see summary.json's failed_jobs); run again to retry them",
            out.failed.len()
        );
        std::process::exit(out.exit_status());
    }
    if let Err(e) = correlation {
        eprintln!("correlation: no correlation of the two models: {e}");
        std::process::exit(1);
    }
}
