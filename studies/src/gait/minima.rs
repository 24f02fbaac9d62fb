//! How alike the lowest minima of one objective are. The paper compares its five lowest
//! solutions of each objective by their joint angles, moments and forces (four of its five
//! lowest metabolic ones alike, its five lowest effort ones dissimilar); this gives the
//! numbers behind such a statement: the RMS difference of each of the lowest *distinct*
//! minima from the lowest one, over the cycle aligned to the right heel strike.

use serde::Serialize;
use transcription::Trajectory;

/// Relative difference of two objective values below which two starts count as having
/// reached the same minimum (converged objectives of one minimum agree to ~1e-7).
pub const SAME_MINIMUM_REL: f64 = 1e-5;

/// One minimum against the lowest one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MinimumLikeness {
    /// The seed of the first (lowest-objective) start that reached it.
    pub seed: u64,
    /// Its objective value.
    pub objective_value: f64,
    /// Starts that reached it (objective within [`SAME_MINIMUM_REL`]).
    pub starts: usize,
    /// RMS difference from the lowest minimum of the right hip, knee and ankle angles \[deg\].
    pub rms_angle_deg: f64,
    /// The same for the three joint moments \[N m\].
    pub rms_moment_nm: f64,
    /// The same for the horizontal and vertical ground reaction force \[body weights\].
    pub rms_grf_bw: f64,
}

/// The lowest `k` distinct minima among `solutions` (seed, objective value, full-cycle
/// trajectory aligned to the right heel strike), each compared with the lowest; `bw` is the
/// body weight \[N\]. Solutions whose trajectories lack a column or have another number of
/// samples than the lowest get NaN differences (the report prints them as such).
pub fn lowest_minima(solutions: &[(u64, f64, &Trajectory)], k: usize, bw: f64) -> Vec<MinimumLikeness> {
    let mut sorted: Vec<&(u64, f64, &Trajectory)> = solutions.iter().collect();
    sorted.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let mut groups: Vec<(&(u64, f64, &Trajectory), usize)> = Vec::new();
    for s in sorted {
        match groups.last_mut() {
            Some((first, n)) if (s.1 - first.1).abs() <= SAME_MINIMUM_REL * first.1.abs().max(1e-12) => *n += 1,
            _ => groups.push((s, 1)),
        }
    }
    let Some(&(lowest, _)) = groups.first() else { return Vec::new() };
    groups
        .iter()
        .take(k)
        .map(|&(s, starts)| {
            let rms = |cols: &[&str], scale: f64| rms_difference(s.2, lowest.2, cols) * scale;
            MinimumLikeness {
                seed: s.0,
                objective_value: s.1,
                starts,
                rms_angle_deg: rms(&["hip_r", "knee_r", "ankle_r"], 180.0 / std::f64::consts::PI),
                rms_moment_nm: rms(&["moment_hip_r_Nm", "moment_knee_r_Nm", "moment_ankle_r_Nm"], 1.0),
                rms_grf_bw: rms(&["grf_x_r_N", "grf_y_r_N"], 1.0 / bw),
            }
        })
        .collect()
}

/// RMS over every sample and column of `a − b` (NaN if a column is missing or the lengths
/// differ).
fn rms_difference(a: &Trajectory, b: &Trajectory, cols: &[&str]) -> f64 {
    if a.values.len() != b.values.len() || a.values.is_empty() {
        return f64::NAN;
    }
    let mut sum = 0.0;
    for name in cols {
        let (Some(ca), Some(cb)) = (a.column(name), b.column(name)) else { return f64::NAN };
        sum += a.values.iter().zip(&b.values).map(|(ra, rb)| (ra[ca] - rb[cb]).powi(2)).sum::<f64>();
    }
    (sum / (cols.len() * a.values.len()) as f64).sqrt()
}

/// The minima as a Markdown table.
pub fn markdown(objective: &str, minima: &[MinimumLikeness]) -> String {
    let mut s = format!(
        "| {objective}: minimum | seed | starts | objective | RMS Δ angles [deg] | RMS Δ moments [N m] | RMS Δ GRF [BW] |\n|---|---|---|---|---|---|---|\n"
    );
    for (i, m) in minima.iter().enumerate() {
        s += &format!(
            "| {} | {} | {} | {:.6} | {:.2} | {:.2} | {:.3} |\n",
            i + 1,
            m.seed,
            m.starts,
            m.objective_value,
            m.rms_angle_deg,
            m.rms_moment_nm,
            m.rms_grf_bw
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cycle(offset: f64) -> Trajectory {
        let names = [
            "hip_r",
            "knee_r",
            "ankle_r",
            "moment_hip_r_Nm",
            "moment_knee_r_Nm",
            "moment_ankle_r_Nm",
            "grf_x_r_N",
            "grf_y_r_N",
        ];
        Trajectory {
            time: vec![0.0, 0.5],
            names: names.iter().map(|n| n.to_string()).collect(),
            values: vec![vec![offset; 8], vec![-offset; 8]],
        }
    }

    /// Starts at one minimum are counted together; each distinct minimum's differences are
    /// the RMS of its offset from the lowest one, in the reported units.
    #[test]
    fn minima_are_grouped_and_compared_with_the_lowest() {
        let (a, b, c) = (cycle(0.0), cycle(0.1), cycle(1.0));
        let solutions = [(3, 2.0, &b), (1, 1.0, &a), (2, 1.0 + 1e-7, &a), (4, 3.0, &c), (5, 4.0, &c)];
        let m = lowest_minima(&solutions, 3, 100.0);
        assert_eq!(m.len(), 3);
        assert_eq!((m[0].seed, m[0].starts, m[0].rms_angle_deg), (1, 2, 0.0));
        assert_eq!((m[1].seed, m[1].starts), (3, 1));
        assert!((m[1].rms_angle_deg - 0.1 * 180.0 / std::f64::consts::PI).abs() < 1e-12);
        assert!((m[1].rms_moment_nm - 0.1).abs() < 1e-12 && (m[1].rms_grf_bw - 0.001).abs() < 1e-12);
        assert_eq!(m[2].seed, 4);
        let short = Trajectory { values: vec![vec![0.0; 8]], time: vec![0.0], ..cycle(0.0) };
        assert!(lowest_minima(&[(1, 1.0, &a), (2, 2.0, &short)], 2, 1.0)[1].rms_angle_deg.is_nan());
        assert!(lowest_minima(&[], 5, 1.0).is_empty());
    }
}
