//! Margaria (1968): metabolic cost as mechanical CE work at 25 % efficiency when
//! shortening and −120 % when lengthening. The work rate P = −F_CE·v_CE goes in `work`
//! and the rest of Ė in `shortening_lengthening`; there is no activation heat.
//! Smoothed variant: the velocity switch through ṽ_S/ṽ_L (ε in L_CE,opt/s).

use super::{velocity_parts, EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::Scalar;

/// The Margaria (1968) efficiency model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Margaria1968 {
    /// `None`: as published; `Some(ε)`: smoothed.
    pub smoothing: Option<f64>,
}

impl EnergyModel for Margaria1968 {
    fn name(&self) -> String {
        if self.smoothing.is_some() { "MAR68S" } else { "MAR68" }.into()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        let kw = p.k_w();
        let v = s.vce_norm;
        let power = -(s.fce_norm * v) * kw;
        let (v_s, v_l) = velocity_parts(v, self.smoothing);
        let (p_short, p_len) = (-(s.fce_norm * v_s) * kw, -(s.fce_norm * v_l) * kw);
        let total = p_short / 0.25 - p_len / 1.2;
        EnergyRate { activation_maintenance: D::cst(0.0), shortening_lengthening: total - power, work: power, total }
    }
}
