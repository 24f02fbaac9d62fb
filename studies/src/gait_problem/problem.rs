//! The gait NLP: the half cycle closed by the mirror map, with its path constraints.

use super::objective::{GaitEffort, GaitMetabolic, GaitObjective};
use super::problem_config::{GaitProblemConfig, GaitStage};
use crate::error::StudyError;
use ad::Scalar;
use models::gait2d::{Gait2d, Gait2dParams};
use models::metabolics::AnyEnergyModel;
use models::Model;
use transcription::{Boundary, IntervalPoint, OcpProblem, StateMap, Transcription};

/// The mirror map that closes the half cycle: left and right swapped, hip moved forward
/// by v·T/2 (a fixed shift, or v per second of the half cycle when the duration is free).
pub fn mirror_map(model: &Gait2d, cfg: &GaitProblemConfig) -> StateMap {
    let (xs, us) = model.mirror();
    let nx = model.layout().states.len();
    let (mut shift, mut per_second) = (vec![0.0; nx], vec![0.0; nx]);
    if cfg.cycle_duration_bounds_s.is_some() {
        per_second[0] = cfg.speed_m_per_s;
    } else {
        shift[0] = cfg.speed_m_per_s * cfg.half_cycle();
    }
    StateMap { x_index: xs, x_sign: vec![1.0; nx], x_shift: shift, x_shift_per_second: per_second, u_index: us }
}

/// The shift of each state through the mirror map at a half-cycle duration.
pub(super) fn mirror_shift(map: &StateMap, half_cycle: f64) -> Vec<f64> {
    map.x_shift.iter().zip(&map.x_shift_per_second).map(|(s, p)| s + p * half_cycle).collect()
}

/// The transcribed gait problem of one stage.
///
/// # Errors
/// A message if the configuration is invalid or the problem cannot be transcribed.
pub fn build(
    cfg: &GaitProblemConfig,
    params: &Gait2dParams,
    objective: GaitObjective,
    stage: &GaitStage,
) -> Result<Transcription<Gait2d>, StudyError> {
    let goal_weight = 1.0 / cfg.half_cycle(); // mean over the half cycle = mean over the cycle
    let energy = AnyEnergyModel::from_name(&cfg.energy_model, stage.epsilon)
        .map_err(|e| StudyError::model("energy_model", e))?;
    build_with(cfg, params, stage, &mut |p| {
        match objective {
            GaitObjective::Metabolic => p.add_goal(GaitMetabolic::new(p.model(), &energy), goal_weight),
            GaitObjective::Effort => p.add_goal(GaitEffort, goal_weight),
        };
        Ok(())
    })
}

/// The gait problem of one stage with the objective terms that `goals` adds: the model,
/// mesh, mirror periodicity, bounds and the stage's regularisation are those of
/// [`build`] (which adds the effort or metabolic goal through this).
///
/// # Errors
/// A message if the configuration is invalid, `goals` fails or the problem cannot be
/// transcribed.
pub fn build_with(
    cfg: &GaitProblemConfig,
    params: &Gait2dParams,
    stage: &GaitStage,
    goals: &mut dyn FnMut(&mut OcpProblem<Gait2d>) -> Result<(), StudyError>,
) -> Result<Transcription<Gait2d>, StudyError> {
    let mut params = params.clone();
    if let Some(y0) = stage.contact_y0_m {
        params.contact.y0 = y0;
    }
    let model = Gait2d::new(params);
    let map = mirror_map(&model, cfg);
    let half = cfg.half_cycle();
    let nodes = stage.mesh_nodes(cfg.nodes);
    let mut p = OcpProblem::new(model, nodes, half);
    p.boundary(Boundary::Periodic(map));
    if let Some([lo, hi]) = cfg.cycle_duration_bounds_s {
        p.set_duration_bounds(0.5 * lo, 0.5 * hi);
    }
    goals(&mut p)?;
    if stage.regularization > 0.0 {
        p.add_regularization(stage.regularization);
    }
    let b = &cfg.bounds;
    let e = |e| StudyError::problem("the gait problem's bounds", e);
    let deg = std::f64::consts::PI / 180.0;
    p.set_bounds("trunk_y", b.hip_y_m[0], b.hip_y_m[1]).map_err(e)?;
    p.set_bounds("trunk_angle", b.trunk_deg[0] * deg, b.trunk_deg[1] * deg).map_err(e)?;
    for side in ["r", "l"] {
        p.set_bounds(&format!("hip_{side}"), b.hip_deg[0] * deg, b.hip_deg[1] * deg).map_err(e)?;
        p.set_bounds(&format!("knee_{side}"), b.knee_deg[0] * deg, b.knee_deg[1] * deg).map_err(e)?;
        p.set_bounds(&format!("ankle_{side}"), b.ankle_deg[0] * deg, b.ankle_deg[1] * deg).map_err(e)?;
    }
    let names: Vec<String> = p.model().layout().states.iter().map(|v| v.name.clone()).collect();
    for (i, name) in names.iter().enumerate() {
        if (9..11).contains(&i) {
            p.set_bounds(name, -b.linear_velocity_m_per_s, b.linear_velocity_m_per_s).map_err(e)?;
        } else if (11..18).contains(&i) {
            p.set_bounds(name, -b.angular_velocity_rad_per_s, b.angular_velocity_rad_per_s).map_err(e)?;
        } else if (18..34).contains(&i) {
            p.set_bounds(name, b.fibre_length[0], b.fibre_length[1]).map_err(e)?;
        } else if (34..50).contains(&i) {
            p.set_bounds(name, b.activation[0], b.activation[1]).map_err(e)?;
        }
    }
    if let Some(min_bw) = b.min_vertical_grf_bw {
        let params = &p.model().params;
        let min_n = min_bw * params.body.1 * params.gravity;
        p.add_path_constraint(VerticalGroundForce { min_n });
    }
    // hip x follows v·t within a band; fixed to 0 at the first node (translation)
    let h = p.step();
    for k in 0..nodes {
        let centre = cfg.speed_m_per_s * k as f64 * h;
        let (lo, hi) = if k == 0 { (0.0, 0.0) } else { (centre - b.hip_x_band_m, centre + b.hip_x_band_m) };
        p.set_node_bounds(k, "trunk_x", lo, hi).map_err(e)?;
    }
    p.transcribe().map_err(|e| StudyError::problem("the gait problem", e))
}

/// F_y ≥ `min_n` for each of the four contact points (heel and toe, right and left) at
/// every collocation point: [`GaitBounds::min_vertical_grf_bw`](super::GaitBounds::min_vertical_grf_bw).
pub struct VerticalGroundForce {
    /// Lower bound \[N\].
    pub min_n: f64,
}

impl VerticalGroundForce {
    /// The vertical force on each contact point at the states `x` (positions and
    /// velocities; the force does not depend on accelerations), for any scalar.
    pub fn forces<D: Scalar>(model: &Gait2d, x: &[D]) -> [D; 4] {
        Self::loads(model, x).map(|(force, _)| force)
    }

    /// The vertical force and the depth below the ground of each contact point (the one
    /// computation behind this bound and [`contact_loads`]).
    pub(super) fn loads<D: Scalar>(model: &Gait2d, x: &[D]) -> [(D, D); 4] {
        let zero = [D::cst(0.0); 9];
        let kin = model.kinematics(&x[..9], &x[9..18], &zero);
        model.contact_points(&kin).map(|(pos, vel)| (model.params.contact.force(pos[1], vel[0], vel[1])[1], -pos[1]))
    }
}

impl transcription::PathConstraint<Gait2d> for VerticalGroundForce {
    fn name(&self) -> &str {
        "vertical_grf"
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(self.min_n, f64::INFINITY); 4]
    }
    fn eval<D: Scalar>(&self, model: &Gait2d, p: &IntervalPoint<'_, D>, g: &mut [D]) {
        g.copy_from_slice(&Self::forces(model, p.x));
    }
}
