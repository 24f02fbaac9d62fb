//! Lichtwark & Wilson (2005), as in Koelewijn's code (`metabolics.md` §4.2): maintenance
//! heat H_m and shortening/lengthening heat H_s from the force–velocity factor g(ṽ), in
//! units of F_max·L_CE,opt, plus signed work.
//!
//! Smoothed variant: the two branches are joined through ṽ_L and ṽ_S (ε in L_CE,opt/s):
//! H_m = γV/G²·(0.3 + 0.7·exp(−7V(g_ecc(ṽ_L) − 1))) and H_s = −ṽ_S/G + ½·g_ecc(ṽ_L)·ṽ_L,
//! which equal the published branches away from ṽ = 0 and are C∞ (g_ecc is the
//! eccentric branch of the force–velocity curve).

use super::{velocity_parts, EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::Scalar;

/// The Lichtwark & Wilson (2005) model.
#[derive(Clone, Debug, PartialEq)]
pub struct LichtwarkWilson2005 {
    /// `None`: as published; `Some(ε)`: smoothed.
    pub smoothing: Option<f64>,
    /// Time since stimulation onset \[s\] in γ = 0.8 e^(−0.72 t) + 0.175 e^(−0.022 t)
    /// (0 inside an optimisation, as in Koelewijn's code).
    pub stim_time: f64,
}

impl Default for LichtwarkWilson2005 {
    fn default() -> Self {
        Self { smoothing: None, stim_time: 0.0 }
    }
}

const G_HEAT: f64 = 4.0;

impl EnergyModel for LichtwarkWilson2005 {
    fn name(&self) -> String {
        if self.smoothing.is_some() { "LIC05S" } else { "LIC05" }.into()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        let (vmax, arel, gmax) = (p.vmax_ft, p.arel, p.gmax);
        let gamma = 0.8 * (-0.72 * self.stim_time).exp() + 0.175 * (-0.022 * self.stim_time).exp();
        let hm0 = gamma * vmax / (G_HEAT * G_HEAT);
        let c = vmax * arel * (gmax - 1.0) / (arel + 1.0);
        let g_ecc = |v: D| (v * gmax + c) / (v + c);
        let v = s.vce_norm;
        // With the published (hard) split these are exactly the two published branches:
        // at ṽ_L = 0, g_ecc = 1 and H_m = γV/G², H_s = −ṽ/G.
        let (vs, vl) = velocity_parts(v, self.smoothing);
        let g = g_ecc(vl);
        let h_m = ((g - 1.0) * (-7.0 * vmax)).exp() * (0.7 * hm0) + 0.3 * hm0;
        let h_s = -vs / G_HEAT + g * vl * 0.5;
        let a = s.activation;
        let kw = p.k_w();
        let maintenance = (a * h_m * 0.3 + a * s.fiso * h_m * 0.7) * kw;
        let sl = a * s.fiso * h_s * kw;
        let work = -(s.fce_norm * v) * kw;
        EnergyRate::from_parts(maintenance, sl, work)
    }
}
