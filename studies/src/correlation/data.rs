//! The measured gait data the simulations track, by condition (walking or running, speed).

use crate::error::StudyError;
use crate::gait_problem::{cycle_fraction, cycle_interpolation, DataTable, GaitData, WINTER_WALKING_CSV};
use serde::{Deserialize, Serialize};

/// The objective weights and tracking details.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingSettings {
    /// Weight of the mean effort against the mean squared tracking z-score.
    pub effort_weight: f64,
    /// Smallest SD of a tracked angle \[deg\] (`csu-hmc/optim2d`'s floor: 2°).
    pub angle_sd_floor_deg: f64,
    /// Smallest SD of a tracked force \[body weights\] (optim2d: 0.02).
    pub grf_sd_floor_bw: f64,
}

impl Default for TrackingSettings {
    fn default() -> Self {
        Self { effort_weight: 1.0, angle_sd_floor_deg: 2.0, grf_sd_floor_bw: 0.02 }
    }
}

/// Running data of Dorschky et al. (2019), participant 1, 3.47 m/s (right leg).
pub const P01_RUNNING_CSV: &str = include_str!("../../../data/dorschky2019_P01_running.csv");

/// Walking or running: which data are tracked and whether flight phases are plausible.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum GaitKind {
    /// Tracks `winter_normal_walking.csv`; no flight phase allowed.
    Walking,
    /// Tracks `dorschky2019_P01_running.csv`; flight phases allowed.
    Running,
}

impl GaitKind {
    /// The name used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Walking => "walking",
            Self::Running => "running",
        }
    }
    /// The tracked data file (name, text).
    pub fn data(self) -> (&'static str, &'static str) {
        match self {
            Self::Walking => ("winter_normal_walking.csv", WINTER_WALKING_CSV),
            Self::Running => ("dorschky2019_P01_running.csv", P01_RUNNING_CSV),
        }
    }
}

/// One gait condition: a kind, a speed and the initial cycle duration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// Walking or running.
    pub gait: GaitKind,
    /// Speed imposed by the periodicity \[m/s\].
    pub speed_m_per_s: f64,
    /// Initial guess of the cycle duration \[s\] (the duration is a variable).
    pub cycle_duration_s: f64,
}

impl Condition {
    /// File-name label, e.g. `walking_1.30`.
    pub fn label(&self) -> String {
        format!("{}_{:.2}", self.gait.as_str(), self.speed_m_per_s)
    }
}

/// The measured means and SDs a tracking goal follows, as periodic functions of the cycle
/// fraction: right hip, knee and ankle angle \[rad\] and GRF x, y \[body weights\].
#[derive(Clone, Debug)]
pub struct TrackingData {
    fraction: Vec<f64>,
    mean: Vec<[f64; 5]>,
    sd: Vec<[f64; 5]>,
}

/// Columns of the tracked signals in the data files.
const TRACKED: [&str; 5] = [
    "hip_flexion_r_angle_mean_rad",
    "knee_angle_r_angle_mean_rad",
    "ankle_angle_r_angle_mean_rad",
    "GRF_x_r_GRF_mean_BW",
    "GRF_y_r_GRF_mean_BW",
];

impl TrackingData {
    /// Parse a data file and floor its SDs (angles at `angle_sd_floor_rad`, forces at
    /// `grf_sd_floor_bw`: where the measured SD is zero, e.g. in flight, the term would
    /// otherwise be infinite).
    ///
    /// # Errors
    /// A missing column, a value that is not a finite number, a negative SD, a bad
    /// fraction column (each naming the file, line and column), or a non-positive floor.
    pub fn parse(text: &str, file: &str, angle_sd_floor_rad: f64, grf_sd_floor_bw: f64) -> Result<Self, StudyError> {
        if !(angle_sd_floor_rad > 0.0 && grf_sd_floor_bw > 0.0) {
            return Err(StudyError::setting(
                "tracking.angle_sd_floor_deg and tracking.grf_sd_floor_bw",
                "must be positive",
            ));
        }
        let table = DataTable::parse(text, file)?;
        let fraction = cycle_fraction(&table)?;
        let means: Vec<&[f64]> = TRACKED.iter().map(|c| table.column(c)).collect::<Result<_, _>>()?;
        let sds: Vec<&[f64]> = TRACKED
            .iter()
            .map(|c| table.non_negative_column(&c.replace("_mean_", "_sd_")))
            .collect::<Result<_, _>>()?;
        let n = fraction.len();
        let mean = (0..n).map(|k| std::array::from_fn(|j| means[j][k])).collect();
        let sd = (0..n)
            .map(|k| std::array::from_fn(|j| sds[j][k].max(if j < 3 { angle_sd_floor_rad } else { grf_sd_floor_bw })))
            .collect();
        Ok(Self { fraction, mean, sd })
    }

    /// Means and SDs at the cycle fraction `f` (period 1, linear interpolation).
    pub fn at(&self, f: f64) -> ([f64; 5], [f64; 5]) {
        let (i, j, w) = cycle_interpolation(&self.fraction, f);
        let lerp = |a: &[f64; 5], b: &[f64; 5]| std::array::from_fn(|c| (1.0 - w) * a[c] + w * b[c]);
        (lerp(&self.mean[i], &self.mean[j]), lerp(&self.sd[i], &self.sd[j]))
    }
}

/// The tracking data of a condition's gait kind.
///
/// # Errors
/// A data file that does not parse.
pub fn tracking_data(kind: GaitKind, t: &TrackingSettings) -> Result<TrackingData, StudyError> {
    let (file, text) = kind.data();
    TrackingData::parse(text, file, t.angle_sd_floor_deg.to_radians(), t.grf_sd_floor_bw)
}

/// The initial guess of a condition: the data's joint angles at each node's cycle
/// fraction (see [`crate::gait_problem::data_guess`]).
///
/// # Errors
/// A data file that does not parse.
pub fn guess_data(kind: GaitKind) -> Result<GaitData, StudyError> {
    let (file, text) = kind.data();
    GaitData::parse(text, file)
}
