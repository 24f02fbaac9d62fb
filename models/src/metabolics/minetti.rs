//! Minetti & Alexander (1997): Ė = a·F_max·v_max·φ(x), x = −v_CE/v_max, with the rational
//! fit φ(x) = (0.054 + 0.506x + 2.46x²)/(1 − 1.13x + 12.8x² − 1.64x³) (applied per muscle,
//! as in Koelewijn's code). It has no switches, so there is no smoothed variant. The CE work
//! rate goes in `work`, the rest of Ė in `shortening_lengthening`.

use super::{EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::Scalar;

/// The Minetti & Alexander (1997) model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct MinettiAlexander1997;

impl EnergyModel for MinettiAlexander1997 {
    fn name(&self) -> String {
        "MIN97".into()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        let x = -s.vce_norm / p.vmax_ft;
        let phi = (x * 0.506 + x * x * 2.46 + 0.054) / (-x * 1.13 + x * x * 12.8 - x * x * x * 1.64 + 1.0);
        let total = s.activation * phi * (p.k_w() * p.vmax_ft);
        let work = -(s.fce_norm * s.vce_norm) * p.k_w();
        EnergyRate { activation_maintenance: D::cst(0.0), shortening_lengthening: total - work, work, total }
    }
}
