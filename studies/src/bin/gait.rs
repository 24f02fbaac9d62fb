//! Study B, the main job: predictive gait from random initial guesses, minimum metabolic
//! rate versus minimum effort (`studies.md` §3). `cargo run --release -p studies --bin gait -- --help`

use clap::Parser;
use studies::cli::{or_exit, print_config, BatchArgs, StudyArgs};
use studies::gait::{objectives_without_success, report, run, GaitStudyConfig, GuessKind};
use studies::gait_problem::GaitObjective;
use studies::StudyError;

const EXIT_STATUS: &str = "Exit status: 0 when at least one start of every objective converged \
(among the starts on disk, this run's and earlier ones) and no start failed; 1 when an objective has none, or the \
run could not be completed; 2 for bad input (a config, a setting, an output folder of other settings); 3 when starts \
failed (an error, a panic, workers that died running them: listed in summary.json and report.md), which a rerun \
tries again.

Workers: any number of gait processes may run on one --output folder at once (one machine or a cluster on a shared \
file system): each start is claimed before it is solved, so none is solved twice, and a worker that dies leaves its \
start to the others once another worker has watched its heartbeat stand still for STUDIES_CLAIM_TIMEOUT_S seconds \
(default 60).";

/// Predictive gait with gait2d (Koelewijn et al. 2018): minimum effort and minimum metabolic
/// rate from seeded random initial guesses. The defaults are the paper's study as solved
/// best so far (contact and mesh continuation, a bound on the ground's pull): with no
/// options one start per objective (a few minutes), with `--starts 50` the paper's
/// 50-start study (resumable; see docs/studies.md). Every option can also be set in a TOML
/// config (`--config`); the command line overrides it.
#[derive(Parser, Debug)]
#[command(name = "gait", version, after_help = EXIT_STATUS)]
struct Args {
    #[command(flatten)]
    study: StudyArgs,
    #[command(flatten)]
    batch: BatchArgs,
    /// Random starts per objective (the paper: 50).
    #[arg(long)]
    starts: Option<usize>,
    /// Seed of the first start.
    #[arg(long)]
    first_seed: Option<u64>,
    /// Initial guess: random (the default: seeded random guesses, the paper's study),
    /// winter (the Winter mean joint angles; with studies/configs/gait_winter_guess.toml),
    /// or auto (winter for one start, random for several).
    #[arg(long, value_parser = GuessKind::parse)]
    guess: Option<GuessKind>,
    /// Objectives, comma-separated: effort, metabolic.
    #[arg(long, value_delimiter = ',', value_parser = GaitObjective::parse)]
    objectives: Option<Vec<GaitObjective>>,
}

fn config(a: &Args) -> Result<GaitStudyConfig, StudyError> {
    let mut cfg = a.study.read(GaitStudyConfig::read, |c| &mut c.output)?;
    if let Some(v) = a.starts {
        cfg.starts = v;
    }
    if let Some(v) = a.first_seed {
        cfg.first_seed = v;
    }
    if let Some(v) = a.guess {
        cfg.initial_guess = v;
    }
    if let Some(v) = &a.objectives {
        cfg.objectives = v.clone();
    }
    if let Some(v) = a.batch.threads {
        cfg.threads = v;
    }
    a.batch.apply_to(&mut cfg.problem);
    cfg.validate()?;
    Ok(cfg)
}

fn main() {
    let args = Args::parse();
    let cfg = or_exit("gait", config(&args));
    if args.study.print_config {
        print_config("gait", &cfg);
        return;
    }
    let out = or_exit("gait", if args.batch.report_only { report(&cfg) } else { run(&cfg, args.batch.shard) });
    println!("\n{}", studies::gait::table(&cfg, &out.records));
    out.print_files(&format!("{}/starts/ (one JSON record and CSV trajectory per start)", cfg.output.display()));
    if !out.failed.is_empty() {
        eprintln!(
            "gait: {} start(s) failed without a record (see summary.json's failed_jobs); run again to retry them",
            out.failed.len()
        );
        std::process::exit(out.exit_status());
    }
    let failed = objectives_without_success(&cfg, &out.records);
    if !failed.is_empty() {
        let names: Vec<&str> = failed.iter().map(|o| o.as_str()).collect();
        eprintln!("gait: no start of {} converged", names.join(" or "));
        std::process::exit(1);
    }
}
