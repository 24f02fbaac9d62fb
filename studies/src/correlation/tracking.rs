//! The tracking objective: effort plus the squared, SD-scaled deviation from the measured data.

use super::config::CorrelationConfig;
use super::data::{tracking_data, Condition, TrackingData};
use crate::error::StudyError;
use crate::gait_problem::GaitStage;
use crate::subjects::Subject;
use ad::Scalar;
use models::gait2d::Gait2d;
use std::sync::Arc;
use transcription::NodeGoal;

/// Horizontal and vertical ground reaction force on each foot \[N\] at the state `x`
/// (right foot first), for any scalar type.
pub fn foot_grf<D: Scalar>(model: &Gait2d, x: &[D]) -> [[D; 2]; 2] {
    let zero = [D::cst(0.0); 9];
    let kin = model.kinematics(&x[..9], &x[9..18], &zero);
    let points = model.contact_points(&kin);
    let mut grf = [[D::cst(0.0); 2]; 2];
    for (i, (pos, vel)) in points.iter().enumerate() {
        let f = model.params.contact.force(pos[1], vel[0], vel[1]);
        grf[i / 2][0] += f[0];
        grf[i / 2][1] += f[1];
    }
    grf
}

/// The tracking term at a node: mean over the ten tracked signals of ((y − ȳ)/σ)².
/// Node k of N sits at the cycle fraction k/(2N); the left leg follows the data half a
/// cycle later.
pub struct TrackingGoal {
    data: Arc<TrackingData>,
}

impl TrackingGoal {
    /// Track `data`.
    pub fn new(data: TrackingData) -> Self {
        Self { data: Arc::new(data) }
    }
}

impl NodeGoal<Gait2d> for TrackingGoal {
    fn name(&self) -> &str {
        "tracking"
    }
    fn value<D: Scalar>(&self, model: &Gait2d, node: usize, nodes: usize, x: &[D], _u: &[D]) -> D {
        let f = node as f64 / (2 * nodes) as f64;
        let bw = model.params.body.1 * model.params.gravity;
        let grf = foot_grf(model, x);
        let mut sum = D::cst(0.0);
        for (side, shift) in [(0usize, 0.0), (1, 0.5)] {
            let (mean, sd) = self.data.at(f + shift);
            let sim = [x[3 + 3 * side], x[4 + 3 * side], x[5 + 3 * side], grf[side][0] / bw, grf[side][1] / bw];
            for c in 0..5 {
                let z = (sim[c] - mean[c]) / sd[c];
                sum += z * z;
            }
        }
        sum / 10.0
    }
}

/// Muscular effort Σ_j a_j² at a node.
pub struct NodeEffort;

impl NodeGoal<Gait2d> for NodeEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn value<D: Scalar>(&self, _: &Gait2d, _: usize, _: usize, x: &[D], _u: &[D]) -> D {
        (34..50).fold(D::cst(0.0), |s, i| s + x[i] * x[i])
    }
}

/// The tracking problem of one stage for a subject and condition.
///
/// # Errors
/// Invalid settings or a problem that cannot be built.
pub fn build_tracking(
    cfg: &CorrelationConfig,
    subject: &Subject,
    condition: &Condition,
    stage: &GaitStage,
) -> Result<transcription::Transcription<Gait2d>, StudyError> {
    let problem = cfg.problem_for(condition);
    let data = tracking_data(condition.gait, &cfg.tracking)?;
    // a mean over the stage's own nodes, so that a coarse stage's objective is on the scale of the problem's
    let n = stage.mesh_nodes(problem.nodes) as f64;
    let w = cfg.tracking.effort_weight;
    crate::gait_problem::build_with(&problem, &subject.params, stage, &mut |p| {
        p.add_node_goal(TrackingGoal::new(data.clone()), 1.0 / n);
        if w > 0.0 {
            p.add_node_goal(NodeEffort, w / n);
        }
        Ok(())
    })
}
