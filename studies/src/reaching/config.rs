//! The reaching study's settings.

use crate::error::StudyError;
use models::metabolics::AnyEnergyModel;
use std::path::PathBuf;

/// Settings of the study (command line and TOML config; unknown keys are errors).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReachingConfig {
    /// Nodes of the main solutions.
    pub nodes: usize,
    /// Movement period T \[s\].
    #[serde(rename = "duration_s")]
    pub duration: f64,
    /// ε continuation of the metabolic problem.
    pub eps_schedule: Vec<f64>,
    /// Energy model optimised in the metabolic problem.
    pub preset: String,
    /// Node counts of the extra metabolic solutions (peak acceleration vs nodes).
    pub extra_nodes: Vec<usize>,
    /// SQP iteration limit per stage.
    pub max_iter: usize,
    /// Mesh continuation: solve every stage on this many nodes first, then only the last
    /// stage on the full mesh from the interpolated coarse solution (0: off). Solutions on
    /// this many nodes or fewer are solved directly.
    pub coarse_nodes: usize,
    /// Output folder.
    pub output: PathBuf,
    /// Print the SQP iteration table (command line only).
    #[serde(skip)]
    pub verbose: bool,
    /// Let the SQP try Newton steps (`SqpSettings::newton_steps`; off only to compare).
    pub newton_steps: bool,
}

impl Default for ReachingConfig {
    fn default() -> Self {
        Self {
            nodes: 200,
            duration: 5.0,
            eps_schedule: vec![1e-2, 1e-3],
            preset: "CONT18".into(),
            extra_nodes: vec![50, 100],
            max_iter: 3000,
            coarse_nodes: 20,
            output: PathBuf::from("results/reaching"),
            verbose: false,
            newton_steps: true,
        }
    }
}

impl ReachingConfig {
    /// Read a TOML config file ([`Self::from_toml`]); its errors name the file.
    ///
    /// # Errors
    /// See [`crate::config_file::read`].
    pub fn read(path: &std::path::Path) -> Result<Self, StudyError> {
        crate::config_file::read(path, Self::from_toml)
    }

    /// Parse a TOML config; unknown keys are errors ([`crate::config_file::parse`]).
    ///
    /// # Errors
    /// The TOML error with the file named.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, StudyError> {
        crate::config_file::parse(text, file)
    }

    /// Check the settings before any work starts.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), StudyError> {
        for &n in std::iter::once(&self.nodes).chain(&self.extra_nodes) {
            if n < 4 || !n.is_multiple_of(2) {
                let reason = format!("must be even numbers ≥ 4 (the target falls on node N/2), got {n}");
                return Err(StudyError::setting("nodes and extra_nodes", reason));
            }
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(StudyError::setting("duration", format!("must be positive, got {}", self.duration)));
        }
        if self.eps_schedule.is_empty() || self.eps_schedule.iter().any(|e| !(e.is_finite() && *e > 0.0)) {
            return Err(StudyError::setting(
                "eps_schedule",
                format!("needs positive values, got {:?}", self.eps_schedule),
            ));
        }
        AnyEnergyModel::from_name(&self.preset, self.eps_schedule[0]).map_err(|e| StudyError::model("preset", e))?;
        if self.max_iter == 0 {
            return Err(StudyError::setting("max_iter", "must be at least 1"));
        }
        if self.coarse_nodes != 0 && (self.coarse_nodes < 4 || !self.coarse_nodes.is_multiple_of(2)) {
            return Err(StudyError::setting(
                "coarse_nodes",
                format!("must be 0 (off) or an even number ≥ 4, got {}", self.coarse_nodes),
            ));
        }
        Ok(())
    }
}
