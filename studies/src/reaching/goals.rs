//! The two objectives of the reaching task: effort and the metabolic rate of an energy model.

use ad::Scalar;
use models::arm::TwoMuscleArm;
use models::metabolics::{AnyEnergyModel, EnergyModel};
use transcription::{Goal, IntervalPoint};

/// Minimum effort: the squared activations.
pub struct ArmEffort;

impl Goal<TwoMuscleArm> for ArmEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &TwoMuscleArm, p: &IntervalPoint<'_, D>) -> D {
        p.x[2] * p.x[2] + p.x[3] * p.x[3]
    }
}

/// Minimum metabolic rate: Σ_j m_j Ė_j / m_arm with an energy model (CONT18 in the study).
pub struct ArmMetabolic {
    /// The energy model.
    pub model: AnyEnergyModel,
}

impl Goal<TwoMuscleArm> for ArmMetabolic {
    fn name(&self) -> &str {
        "metabolic"
    }
    fn integrand<D: Scalar>(&self, arm: &TwoMuscleArm, p: &IntervalPoint<'_, D>) -> D {
        let states = arm.muscle_states(p.x, p.xdot, p.u);
        let params = arm.energy_params();
        let mut s = D::cst(0.0);
        for j in 0..2 {
            s += self.model.rate(&params[j], &states[j]).total * params[j].mass;
        }
        s / arm.mass
    }
}
