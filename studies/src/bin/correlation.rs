//! Study C: the continuous against the original energy model over virtual subjects walking
//! and running at four speeds (`studies.md` §4).
//! `cargo run --release -p studies --bin correlation -- --help`

use clap::Parser;
use std::path::PathBuf;
use studies::batch::Shard;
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
    /// TOML file with any of the study's settings (`--print-config` shows them all).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Number of virtual subjects (the paper: 20).
    #[arg(long)]
    subjects: Option<usize>,
    /// Seed of the subjects' generator.
    #[arg(long)]
    subject_seed: Option<u64>,
    /// Simulations solved at once (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Run only every N-th simulation: I/N (1-based), for several machines sharing one folder.
    #[arg(long, default_value = "1/1")]
    shard: Shard,
    /// SQP iterations per stage.
    #[arg(long)]
    max_iter: Option<usize>,
    /// Wall-time limit per stage in seconds (0: none).
    #[arg(long)]
    max_time: Option<f64>,
    /// Nodes per half cycle.
    #[arg(long)]
    nodes: Option<usize>,
    /// Output folder.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
    /// Solve again from the data the simulations on disk that started from the reference
    /// subject's solution and did not converge to a plausible gait (unless already retried).
    #[arg(long)]
    retry_failed: bool,
    /// Solve nothing: rebuild the summary, table, figure and report from the records on
    /// disk (after shards, or while a run is going).
    #[arg(long)]
    report_only: bool,
}

fn config(a: &Args) -> Result<CorrelationConfig, StudyError> {
    let mut cfg = match &a.config {
        Some(p) => CorrelationConfig::read(p)?,
        None => CorrelationConfig::default(),
    };
    if let Some(v) = a.subjects {
        cfg.subjects.subjects = v;
    }
    if let Some(v) = a.subject_seed {
        cfg.subjects.seed = v;
    }
    if let Some(v) = a.threads {
        cfg.threads = v;
    }
    if let Some(v) = a.max_iter {
        cfg.problem.max_iter_per_stage = v;
    }
    if let Some(v) = a.max_time {
        cfg.problem.max_time_per_stage_s = v;
    }
    if let Some(v) = a.nodes {
        cfg.problem.nodes = v;
    }
    if let Some(v) = &a.output {
        cfg.output = v.clone();
    }
    cfg.retry_failed = a.retry_failed;
    cfg.validate()?;
    Ok(cfg)
}

fn main() {
    let args = Args::parse();
    let cfg = match config(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("correlation: {e}");
            std::process::exit(e.exit_code());
        }
    };
    if args.print_config {
        match toml::to_string_pretty(&cfg) {
            Ok(t) => print!("{t}"),
            Err(e) => eprintln!("correlation: {e}"),
        }
        return;
    }
    let out = match if args.report_only { report(&cfg) } else { run(&cfg, args.shard) } {
        Ok(o) => o,
        Err(e) => {
            eprintln!("correlation: {e}");
            std::process::exit(e.exit_code());
        }
    };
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
