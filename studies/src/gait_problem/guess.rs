//! Initial guesses: seeded random trajectories and interpolated measured data.

use super::data::GaitData;
use super::problem_config::GaitProblemConfig;
use models::gait2d::Gait2d;
use transcription::Transcription;

/// A seeded random guess: every variable uniform within its bounds, except the
/// activations, which are uniform in \[0, 1\] whatever their bounds (a guess must not
/// start from negative activations just because the bounds leave room for them).
pub fn random_guess(t: &Transcription<Gait2d>, cfg: &GaitProblemConfig, seed: u64) -> Vec<f64> {
    let mut y = t.random_guess(seed);
    let b = solvers::Nlp::bounds(t);
    let [lo, hi] = cfg.bounds.activation;
    let (to_lo, to_hi) = (lo.max(0.0), hi.min(1.0));
    // per node: 50 states (activations at 34..50), then 16 excitations
    let is_activation = |j: usize| (34..50).contains(&(j % 66));
    for (j, v) in y.iter_mut().enumerate().filter(|(j, _)| is_activation(*j)) {
        // the draw's position within the bounds, mapped onto [max(lo, 0), min(hi, 1)]
        let width = b.x_upper[j] - b.x_lower[j];
        let at = (*v - b.x_lower[j]) / width;
        let scale = width / (hi - lo);
        *v = (to_lo + at * (to_hi - to_lo)) / scale;
    }
    y
}

/// A data-based initial guess: joint angles from `data` at each node's cycle fraction,
/// hip moving at v with the lowest contact point on the ground, upright trunk, speeds by
/// differences, fibres at optimal length, activations and excitations 0.1.
pub fn data_guess(t: &Transcription<Gait2d>, cfg: &GaitProblemConfig, data: &GaitData) -> Vec<f64> {
    let model = t.problem().model();
    let n = t.nodes();
    let h = cfg.half_cycle() / n as f64;
    let q_at = |time: f64| {
        let a = data.angles_at(time / cfg.cycle_duration_s);
        let mut q = [0.0; 9];
        q[0] = cfg.speed_m_per_s * time;
        q[3..9].copy_from_slice(&a);
        let pts = model.stick_points(&q);
        let lowest = [4, 5, 8, 9].iter().map(|&i| pts[i][1]).fold(f64::INFINITY, f64::min);
        q[1] = -lowest;
        q
    };
    let values: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let time = k as f64 * h;
            let (q, qp, qm) = (q_at(time), q_at(time + h), q_at(time - h));
            let mut row = vec![0.0; 66];
            row[..9].copy_from_slice(&q);
            for i in 0..9 {
                row[9 + i] = (qp[i] - qm[i]) / (2.0 * h);
            }
            row[18..34].fill(1.0);
            row[34..50].fill(0.1);
            row[50..66].fill(0.1);
            row
        })
        .collect();
    let mut y = t.pack(&values);
    let b = solvers::Nlp::bounds(t);
    for (j, v) in y.iter_mut().enumerate() {
        *v = v.clamp(b.x_lower[j], b.x_upper[j]);
    }
    y
}
