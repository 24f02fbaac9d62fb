//! The gait study's settings (TOML file merged onto the defaults, then the command line).

use super::records::WINTER_SEED;
use crate::error::StudyError;
use crate::gait_problem::GaitObjective;
use crate::gait_problem::GaitProblemConfig;
use crate::gait_problem::PlausibilityLimits;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Every setting of the study (TOML config; the command line overrides it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitStudyConfig {
    /// Starts per objective (seeds `first_seed`, `first_seed + 1`, …).
    pub starts: usize,
    /// Where the starts begin: `random` (seeded, uniform within the bounds: the paper's
    /// study), `winter` (the Winter mean angles; deterministic, so one start per
    /// objective) or `auto` (winter for a single start, random otherwise).
    pub initial_guess: GuessKind,
    /// Seed of the first start.
    pub first_seed: u64,
    /// Objectives solved.
    pub objectives: Vec<GaitObjective>,
    /// Starts solved at once (0: one per core).
    pub threads: usize,
    /// Output folder.
    pub output: PathBuf,
    /// The problem and solver settings of every start.
    pub problem: GaitProblemConfig,
    /// Thresholds of the plausibility check.
    pub plausibility: PlausibilityLimits,
}

impl Default for GaitStudyConfig {
    fn default() -> Self {
        Self {
            starts: 1,
            // seeded random guesses and the paper-study stages: one start per objective is
            // the demo (a few minutes), `--starts 50` the paper's study
            initial_guess: GuessKind::Random,
            first_seed: 1,
            objectives: vec![GaitObjective::Effort, GaitObjective::Metabolic],
            threads: 0,
            output: PathBuf::from("results/gait"),
            // At most 1000 iterations per stage and no time limit: the same result on every
            // machine. A config file's partial `[problem]` table keeps the rest of these
            // (`from_toml` merges it onto them).
            problem: GaitProblemConfig::paper_study(),
            plausibility: PlausibilityLimits::default(),
        }
    }
}

/// Kind of initial guess of the starts (see [`GaitStudyConfig::initial_guess`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GuessKind {
    /// Winter data for a single start, random guesses otherwise.
    Auto,
    /// Seeded random guesses.
    Random,
    /// The Winter mean joint angles.
    Winter,
}

impl GuessKind {
    /// Parse `auto`, `random` or `winter`.
    ///
    /// # Errors
    /// Any other word, named.
    pub fn parse(s: &str) -> Result<Self, StudyError> {
        match s {
            "auto" => Ok(Self::Auto),
            "random" => Ok(Self::Random),
            "winter" => Ok(Self::Winter),
            _ => Err(StudyError::setting("initial_guess", format!("`{s}` is not known (known: auto, random, winter)"))),
        }
    }
}

impl GaitStudyConfig {
    /// Whether the starts begin from the Winter data (else from seeded random guesses).
    pub fn winter_guess(&self) -> bool {
        match self.initial_guess {
            GuessKind::Auto => self.starts == 1,
            GuessKind::Random => false,
            GuessKind::Winter => true,
        }
    }
    /// The seeds of the starts of each objective ([`WINTER_SEED`] for the Winter guess).
    pub fn seeds(&self) -> Vec<u64> {
        if self.winter_guess() {
            vec![WINTER_SEED]
        } else {
            (0..self.starts as u64).map(|k| self.first_seed + k).collect()
        }
    }
    /// Read a TOML config file ([`Self::from_toml`]); its errors name the file.
    ///
    /// # Errors
    /// See [`crate::config_file::read`].
    pub fn read(path: &std::path::Path) -> Result<Self, StudyError> {
        crate::config_file::read(path, Self::from_toml)
    }
    /// Parse a TOML config (unknown keys are errors).
    ///
    /// # Errors
    /// The TOML error with the file named.
    ///
    /// Every key the file leaves out keeps the study's default, also inside a table it
    /// sets in part (`[problem]` with only `nodes` keeps the paper-study stages and bounds
    /// of [`GaitProblemConfig::paper_study`]). TOML has no "none": `min_vertical_grf_bw =
    /// -inf` in `[problem.bounds]` removes the default bound on the ground's pull
    /// ([`crate::gait_problem::GaitBounds::min_vertical_grf_bw`]).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, StudyError> {
        let err = |e: &dyn std::fmt::Display| crate::config_file::toml_error(file, e);
        // a plain parse first: its errors name the line, the key and the expected type
        toml::from_str::<Self>(text).map_err(|e| err(&e))?;
        let given: toml::Table = text.parse().map_err(|e: toml::de::Error| err(&e))?;
        let mut merged = match toml::Value::try_from(Self::default()).map_err(|e| err(&e))? {
            toml::Value::Table(t) => t,
            _ => return Err(err(&"the default settings are not a table")),
        };
        merge_tables(&mut merged, given);
        toml::Value::Table(merged).try_into().map_err(|e: toml::de::Error| err(&e))
    }
    /// Check every setting.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), StudyError> {
        if self.starts == 0 {
            return Err(StudyError::setting("starts", "must be at least 1"));
        }
        if !self.winter_guess() && self.first_seed == WINTER_SEED {
            return Err(StudyError::setting("first_seed", "must be at least 1 (seed 0 names the Winter-data start)"));
        }
        if self.initial_guess == GuessKind::Winter && self.starts > 1 {
            return Err(StudyError::setting(
                "starts",
                format!(
                    "must be 1 with initial_guess = winter (a deterministic guess), got {} (use random or auto)",
                    self.starts
                ),
            ));
        }
        if self.objectives.is_empty() {
            return Err(StudyError::setting("objectives", "needs at least one of effort, metabolic"));
        }
        if let Some((k, o)) = self.objectives.iter().enumerate().find(|(k, o)| self.objectives[..*k].contains(o)) {
            return Err(StudyError::setting(
                format!("objectives[{k}]"),
                format!("lists {} twice (each objective's starts run once)", o.as_str()),
            ));
        }
        if !self.winter_guess() && self.first_seed.checked_add(self.starts as u64 - 1).is_none() {
            return Err(StudyError::setting(
                "first_seed",
                format!(
                    "({}) plus {} starts runs past the largest seed, {} (seeds would wrap to 0, the Winter-data \
                     start)",
                    self.first_seed,
                    self.starts,
                    u64::MAX
                ),
            ));
        }
        self.plausibility.validate()?;
        self.problem.validate()
    }
}

/// `over`'s keys into `base`, tables key by key (arrays and values replace).
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}
