//! The gait study's half cycle, as the transcription benchmarks set it up: 1.325 m/s over
//! a 1.1396 s cycle, closed by gait2d's mirror map with the forward shift of half a cycle.

use models::gait2d::Gait2d;
use transcription::StateMap;

/// Cycle duration \[s\].
pub const CYCLE_S: f64 = 1.1396;

/// The periodicity map of the half cycle (mirrored sides, the pelvis moved forward).
pub fn mirror_map(gait: &Gait2d) -> StateMap {
    let (xs, us) = gait.mirror();
    let mut shift = vec![0.0; 50];
    shift[0] = 0.5 * 1.325 * CYCLE_S;
    StateMap { x_index: xs, x_sign: vec![1.0; 50], x_shift: shift, x_shift_per_second: vec![0.0; 50], u_index: us }
}
