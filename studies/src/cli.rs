//! What the study binaries share: the arguments of every study (a config file, an output
//! folder, printing the effective configuration), those of the batch studies (threads,
//! shard, the per-stage limits and the mesh of the gait problem, report only), and the
//! handling of an error or of `--print-config` in `main`.

use crate::error::StudyError;
use crate::gait_problem::GaitProblemConfig;
use serde::Serialize;
use std::path::PathBuf;

/// The arguments every study has.
#[derive(clap::Args, Debug, Clone)]
pub struct StudyArgs {
    /// TOML file with any of the study's settings (keys as in the summary's `settings`;
    /// see README).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
}

impl StudyArgs {
    /// The configuration: `--config`'s file, else the defaults; `--output` applied.
    ///
    /// # Errors
    /// A file that cannot be read or parsed.
    pub fn read<C: Default>(
        &self,
        read: impl FnOnce(&std::path::Path) -> Result<C, StudyError>,
        output: impl FnOnce(&mut C) -> &mut PathBuf,
    ) -> Result<C, StudyError> {
        let mut cfg = match &self.config {
            Some(p) => read(p)?,
            None => C::default(),
        };
        if let Some(o) = &self.output {
            *output(&mut cfg) = o.clone();
        }
        Ok(cfg)
    }
}

/// The arguments of a batch study of the gait problem (the gait and correlation studies).
#[derive(clap::Args, Debug, Clone)]
pub struct BatchArgs {
    /// Jobs solved at once (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only every N-th job: I/N (1-based), for several machines sharing one folder.
    #[arg(long, default_value = "1/1")]
    pub shard: crate::batch::Shard,
    /// SQP iterations per stage.
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// Wall-time limit per stage in seconds (0: none).
    #[arg(long)]
    pub max_time: Option<f64>,
    /// Nodes per half cycle.
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Solve nothing: rebuild the summary, table, figures and report from the records on
    /// disk (after shards, or while a batch is going).
    #[arg(long)]
    pub report_only: bool,
}

impl BatchArgs {
    /// The per-stage limits and the mesh given on the command line, applied to `problem`.
    pub fn apply_to(&self, problem: &mut GaitProblemConfig) {
        if let Some(v) = self.max_iter {
            problem.max_iter_per_stage = v;
        }
        if let Some(v) = self.max_time {
            problem.max_time_per_stage_s = v;
        }
        if let Some(v) = self.nodes {
            problem.nodes = v;
        }
    }
}

/// `result`'s value, or its error printed as `program: error` and the process ended with
/// the error's exit code (2 for bad input, 1 otherwise).
pub fn or_exit<T>(program: &str, result: Result<T, StudyError>) -> T {
    match result {
        Ok(v) => v,
        Err(e) => {
            eprintln!("{program}: {e}");
            std::process::exit(e.exit_code());
        }
    }
}

/// Print `cfg` as TOML (`--print-config`).
pub fn print_config(program: &str, cfg: &impl Serialize) {
    match toml::to_string_pretty(cfg) {
        Ok(t) => print!("{t}"),
        Err(e) => eprintln!("{program}: {e}"),
    }
}

/// The positional arguments of a small program (the examples): `text(k, default)` and
/// `number(k, default)` for argument `k` (1-based), the default where it is absent.
pub struct Positional(Vec<String>);

impl Positional {
    /// The process's arguments.
    pub fn from_env() -> Self {
        Self(std::env::args().collect())
    }

    /// Argument `k`, or `default`.
    pub fn text<'a>(&'a self, k: usize, default: &'a str) -> &'a str {
        self.0.get(k).map_or(default, String::as_str)
    }

    /// Argument `k` as a whole number, or `default`.
    ///
    /// # Errors
    /// An argument that is not a whole number, named by its position.
    pub fn number(&self, k: usize, default: usize) -> Result<usize, String> {
        self.0
            .get(k)
            .map_or(Ok(default), |s| s.parse().map_err(|_| format!("argument {k}: `{s}` is not a whole number")))
    }
}
