//! A solution's gait cycle as the report and the figures use it: read from the output
//! folder, rotated to start at the right heel strike, its stance phases, and the paper's
//! sign convention.

use super::records::StartRecord;
use super::study_config::GaitStudyConfig;
use crate::gait_problem::PlausibilityLimits;

/// The cycle duration of a full-cycle trajectory (nodes at k·h, k < n, cover n·h).
pub(super) fn cycle_period(t: &transcription::Trajectory) -> f64 {
    let n = t.time.len();
    t.time.last().copied().unwrap_or(1.0) * n as f64 / (n.max(2) - 1) as f64
}

/// A start's trajectory, read from the output folder (a record whose `trajectory_csv` is
/// not a path inside the folder is named and its trajectory left out).
pub(super) fn read_trajectory(cfg: &GaitStudyConfig, r: &StartRecord) -> Option<transcription::Trajectory> {
    match crate::batch::path_inside(&cfg.output, &r.trajectory_csv) {
        Ok(path) => transcription::Trajectory::read_csv(&path).ok(),
        Err(e) => {
            eprintln!("gait: the record of {} seed {}: {e}", r.objective.as_str(), r.seed);
            None
        }
    }
}

/// Stance phases of the right foot (cyclic runs above the threshold) in percent of the cycle.
pub(super) fn stance_spans(t: &transcription::Trajectory, limits: &PlausibilityLimits, bw: f64) -> Vec<(f64, f64)> {
    let Some(c) = t.column("grf_y_r_N") else { return Vec::new() };
    let on = limits.stance(&t.column_values(c), bw);
    let n = on.len();
    let period = cycle_period(t);
    let pct = |k: usize| 100.0 * t.time[k.min(n - 1)] / period;
    let mut spans = Vec::new();
    let mut start = None;
    for (k, &s) in on.iter().enumerate() {
        match (s, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                spans.push((pct(s), pct(k)));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push((pct(s), 100.0));
    }
    spans
}

/// `t` with its nodes rotated so that the cycle starts where the right foot's first stance
/// phase starts (heel strike, as the measured data's cycle does), the times kept; `t`
/// itself if the foot never leaves or never touches the ground. Why: a periodic solution
/// from a random guess starts its cycle anywhere (measured: effort and metabolic best
/// solutions with right heel strike at 57 % and 66 % of their cycles), so unaligned curves
/// cannot be compared with the data or with each other. Only for plotting periodic
/// quantities: the forward position `trunk_x` is not made continuous across the seam.
pub fn aligned_to_heel_strike(
    t: &transcription::Trajectory,
    limits: &PlausibilityLimits,
    bw: f64,
) -> transcription::Trajectory {
    let Some(c) = t.column("grf_y_r_N") else { return t.clone() };
    let on = limits.stance(&t.column_values(c), bw);
    let n = on.len();
    let Some(k0) = (0..n).find(|&k| on[k] && !on[(k + n - 1) % n]) else { return t.clone() };
    let mut values = t.values.clone();
    values.rotate_left(k0);
    transcription::Trajectory { time: t.time.clone(), names: t.names.clone(), values }
}

/// The sign that turns a gait2d column of the right leg into the paper's convention
/// (flexion and dorsiflexion angles, extension and plantarflexion moments positive): gait2d
/// measures the knee angle positive in extension and every moment positive in the direction
/// of its angle, so the knee angle and the hip and ankle moments change sign. The measured
/// data files use gait2d's signs (`data/README_gait2d.md`), so the same sign applies to them.
pub fn paper_sign(column: &str) -> f64 {
    match column {
        "knee_r" | "moment_hip_r_Nm" | "moment_ankle_r_Nm" => -1.0,
        _ => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures' cycles start at the right heel strike; a foot that never lands leaves
    /// the trajectory as it is.
    #[test]
    fn a_cycle_is_plotted_from_the_right_heel_strike() {
        let bw = 700.0;
        // stance on nodes 7..=10 of 12 (and the wrap-around node 11 in flight)
        let grf: Vec<f64> = (0..12).map(|k| if (7..=10).contains(&k) { 1.2 * bw } else { 0.0 }).collect();
        let t = transcription::Trajectory {
            time: (0..12).map(|k| 0.1 * k as f64).collect(),
            names: vec!["hip_r".into(), "grf_y_r_N".into()],
            values: (0..12).map(|k| vec![k as f64, grf[k]]).collect(),
        };
        let limits = PlausibilityLimits::default();
        let a = aligned_to_heel_strike(&t, &limits, bw);
        assert_eq!(a.time, t.time);
        assert_eq!(a.column_values(0), [7.0, 8.0, 9.0, 10.0, 11.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(stance_spans(&a, &limits, bw).first().map(|s| s.0), Some(0.0));
        let mut flight = t.clone();
        flight.values.iter_mut().for_each(|r| r[1] = 0.0);
        assert_eq!(aligned_to_heel_strike(&flight, &limits, bw).values, flight.values);
    }
}
