//! Is a converged gait a gait? Stance, flight and ground-contact checks on a full cycle.

use super::full_cycle::FullCycle;
use super::problem::VerticalGroundForce;
use crate::error::StudyError;
use models::gait2d::Gait2d;
use serde::{Deserialize, Serialize};

/// The plausibility check of a gait (`studies.md` §3; `solver_notes.md` lists the contact
/// exploits it catches).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Plausibility {
    /// Whether every check passed.
    pub plausible: bool,
    /// One sentence per failed check.
    pub reasons: Vec<String>,
    /// Most negative vertical force of any contact point [body weights].
    pub min_point_grf_y_bw: f64,
    /// Stance phases (cyclic runs of nodes with ground contact) of the right and left foot.
    pub stance_phases: [usize; 2],
    /// Nodes with neither foot on the ground.
    pub flight_nodes: usize,
    /// Deepest contact-point penetration \[m\] (positive: below the ground).
    pub max_penetration_m: f64,
}

/// Thresholds of the plausibility check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlausibilityLimits {
    /// A contact point's vertical force below −this × body weight is a pulling ground.
    pub max_pull_bw: f64,
    /// A foot is in stance where its vertical force exceeds this × body weight (0.05, i.e.
    /// ~36 N for 73.5 kg, within the 10–50 N thresholds of force-plate gait analysis).
    /// Measured: an effort gait from the Winter guess (stage 1, 30 nodes) with one clear
    /// stance per foot whose swing foot brushes the ground at 0.020–0.022 BW for three
    /// nodes of mid-swing, which a threshold of 0.02 counted as a second stance phase.
    pub stance_threshold_bw: f64,
    /// A stance phase ends only where the foot's force falls below this × body weight
    /// (0.025; hysteresis, so that a force flickering about the threshold is one stance
    /// phase). Measured: subject 2 of the correlation study walking at 1.8 m/s lands with
    /// 40 N, 30 N, then 419 N (threshold 36 N), one landing that a single threshold
    /// counted as two stance phases.
    pub stance_release_bw: f64,
    /// A contact point deeper than this is "deep in the ground" \[m\].
    pub max_penetration_m: f64,
    /// Whether flight phases are allowed (running).
    pub allow_flight: bool,
}

impl PlausibilityLimits {
    /// Check the thresholds.
    ///
    /// # Errors
    /// A message naming the bad threshold.
    pub fn validate(&self) -> Result<(), StudyError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(StudyError::setting(format!("plausibility.{name}"), format!("must be positive, got {v}")))
            }
        };
        positive("max_pull_bw", self.max_pull_bw)?;
        positive("stance_threshold_bw", self.stance_threshold_bw)?;
        positive("stance_release_bw", self.stance_release_bw)?;
        positive("max_penetration_m", self.max_penetration_m)?;
        if self.stance_release_bw > self.stance_threshold_bw {
            return Err(StudyError::setting(
                "plausibility.stance_release_bw",
                format!(
                    "({}) must not exceed stance_threshold_bw ({})",
                    self.stance_release_bw, self.stance_threshold_bw
                ),
            ));
        }
        Ok(())
    }

    /// Stance nodes of a foot's periodic vertical force \[N\] for a body weight `bw` \[N\]
    /// ([`stance_nodes`] with these thresholds).
    pub fn stance(&self, force: &[f64], bw: f64) -> Vec<bool> {
        stance_nodes(force, self.stance_threshold_bw * bw, self.stance_release_bw * bw)
    }
}

impl Default for PlausibilityLimits {
    fn default() -> Self {
        // quiet standing compresses the ground by ~4 mm per foot (k = 1e5 N/m)
        Self {
            max_pull_bw: 0.05,
            stance_threshold_bw: 0.05,
            stance_release_bw: 0.025,
            max_penetration_m: 0.02,
            allow_flight: false,
        }
    }
}

/// Vertical ground force \[N\] and depth below the ground \[m\] of each contact point at
/// the state `x` (positions then velocities), in the model's order: two points of the
/// right foot, then two of the left (point i belongs to foot i / 2).
pub fn contact_loads(model: &Gait2d, x: &[f64]) -> Vec<(f64, f64)> {
    VerticalGroundForce::loads(model, x).into_iter().collect()
}

/// Which nodes of a periodic force sequence are in stance: a stance phase starts where
/// the force exceeds `on` and lasts until it falls below `off` (≤ `on`); in between a node
/// keeps its predecessor's state, around the cycle.
pub fn stance_nodes(force: &[f64], on: f64, off: f64) -> Vec<bool> {
    let n = force.len();
    let decided = |f: f64| {
        if f > on {
            Some(true)
        } else if f < off {
            Some(false)
        } else {
            None
        }
    };
    let Some(k0) = (0..n).find(|&k| decided(force[k]).is_some()) else {
        return vec![false; n];
    };
    let mut state = vec![false; n];
    let mut current = decided(force[k0]).unwrap_or(false);
    for j in 0..n {
        let k = (k0 + j) % n;
        current = decided(force[k]).unwrap_or(current);
        state[k] = current;
    }
    state
}

/// Check a full cycle.
pub fn check_plausibility(model: &Gait2d, cycle: &FullCycle, limits: &PlausibilityLimits) -> Plausibility {
    let bw = model.params.body.1 * model.params.gravity;
    let mut min_point = f64::INFINITY;
    let mut max_pen = f64::NEG_INFINITY;
    let mut force: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for (x, _, _) in &cycle.points {
        let mut foot = [0.0; 2];
        for (i, (f, depth)) in contact_loads(model, x).into_iter().enumerate() {
            min_point = min_point.min(f / bw);
            max_pen = max_pen.max(depth);
            foot[i / 2] += f;
        }
        for s in 0..2 {
            force[s].push(foot[s]);
        }
    }
    let on = [limits.stance(&force[0], bw), limits.stance(&force[1], bw)];
    let runs = |v: &[bool]| {
        let n = v.len();
        if v.iter().all(|&b| b) {
            return 1;
        }
        (0..n).filter(|&k| v[k] && !v[(k + n - 1) % n]).count()
    };
    let stance = [runs(&on[0]), runs(&on[1])];
    let flight = (0..cycle.points.len()).filter(|&k| !on[0][k] && !on[1][k]).count();
    let mut reasons = Vec::new();
    if min_point < -limits.max_pull_bw {
        reasons.push(format!(
            "the ground pulls on a contact point ({:.2} body weights, limit −{})",
            min_point, limits.max_pull_bw
        ));
    }
    for (s, name) in ["right", "left"].iter().enumerate() {
        if stance[s] != 1 {
            reasons.push(format!("{name} foot has {} stance phases per cycle (expected 1)", stance[s]));
        }
    }
    if flight > 0 && !limits.allow_flight {
        reasons.push(format!("flight phase: {flight} nodes with neither foot on the ground"));
    }
    if max_pen > limits.max_penetration_m {
        reasons.push(format!(
            "a contact point is {:.1} mm deep in the ground (limit {:.0} mm)",
            max_pen * 1e3,
            limits.max_penetration_m * 1e3
        ));
    }
    Plausibility {
        plausible: reasons.is_empty(),
        reasons,
        min_point_grf_y_bw: min_point,
        stance_phases: stance,
        flight_nodes: flight,
        max_penetration_m: max_pen,
    }
}
