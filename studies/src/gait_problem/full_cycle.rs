//! A half-cycle solution unfolded into the whole gait cycle.

use super::problem::{mirror_map, mirror_shift};
use super::problem_config::GaitProblemConfig;
use models::gait2d::Gait2d;
use transcription::Transcription;

/// The full gait cycle of a half-cycle solution: the nodes, then the same nodes mirrored
/// (left and right swapped, hip moved by v·T/2), with collocation-point derivatives.
pub struct FullCycle {
    /// Time of each node over the cycle \[s\].
    pub time: Vec<f64>,
    /// (x, ẋ, u) at each node.
    pub points: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

/// Unfold a half-cycle solution into the whole cycle.
pub fn full_cycle(t: &Transcription<Gait2d>, y: &[f64], cfg: &GaitProblemConfig) -> FullCycle {
    let n = t.nodes();
    let points = t.collocation_points(y);
    let map = mirror_map(t.problem().model(), cfg);
    // Node k ≥ 1 is the collocation point of the interval ending at it (backward Euler).
    // The last interval ends at the mirrored node 0, i.e. at T/2: node 0 itself (at t = 0)
    // is that point mirrored back (ẋ and u too: the gait is symmetric).
    let half_cycle = t.duration(y);
    let shift = mirror_shift(&map, half_cycle);
    let (xe, xde, ue) = &points[n - 1];
    let mut node0 = (vec![0.0; xe.len()], vec![0.0; xde.len()], vec![0.0; ue.len()]);
    for i in 0..xe.len() {
        node0.0[map.x_index[i]] = xe[i] - shift[i];
        node0.1[map.x_index[i]] = xde[i];
    }
    for (i, &u) in ue.iter().enumerate() {
        node0.2[map.u_index[i]] = u;
    }
    let half: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> =
        std::iter::once(node0).chain((1..n).map(|k| points[k - 1].clone())).collect();
    let mut all = half.clone();
    for (x, xd, u) in &half {
        let xm: Vec<f64> = (0..x.len()).map(|i| x[map.x_index[i]] + shift[i]).collect();
        let xdm: Vec<f64> = (0..xd.len()).map(|i| xd[map.x_index[i]]).collect();
        let um: Vec<f64> = (0..u.len()).map(|i| u[map.u_index[i]]).collect();
        all.push((xm, xdm, um));
    }
    let h = half_cycle / n as f64;
    FullCycle { time: (0..2 * n).map(|k| k as f64 * h).collect(), points: all }
}
