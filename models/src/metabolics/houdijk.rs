//! Houdijk, Bobbert & de Haan (2006), as in Koelewijn's code (`metabolics.md` §4.3): a
//! labile-heat term Ġ, a stable-heat term Ḣ, shortening heat Ṡ and work.
//!
//! The published Ġ divides by ν·ν_max = a²(k₃ + k₄a), which is zero at rest; its exact
//! limit there is Ġ = 0 with zero derivative, so below ν·ν_max = 10⁻³ (where the
//! exponential underflows to 0 in double precision anyway) the factor is taken as the
//! constant 1. Smoothed variant: |ṽ| of the shortening branch becomes −ṽ_S (ε in
//! L_CE,opt/s). Ḣ is negative where F_iso < ḡ/(ḡ + h̄), as published.

use super::{velocity_parts, EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::Scalar;

/// The Houdijk et al. (2006) model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Houdijk2006 {
    /// `None`: as published; `Some(ε)`: smoothed.
    pub smoothing: Option<f64>,
}

impl EnergyModel for Houdijk2006 {
    fn name(&self) -> String {
        if self.smoothing.is_some() { "HOU06S" } else { "HOU06" }.into()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        let (f_ft, f_st) = (p.fast_twitch, 1.0 - p.fast_twitch);
        let (g_s, g_f) = (0.45 * 24.4, 0.35 * 150.0);
        let (h_s, h_f) = (24.4 - g_s, 150.0 - g_f);
        let g_bar = g_s * f_st + g_f * f_ft;
        let h_bar = h_s * f_st + h_f * f_ft;
        let (k3, k4) = (6.0 * f_st + 12.0 * f_ft, 8.0 * f_st + 14.0 * f_ft);
        let a_bar = (0.16 * f_st + 0.28 * f_ft) * p.fmax;
        let a = s.activation;
        let nu = a * a;
        let nu_max = a * k4 + k3;
        let prod = nu * nu_max;
        // 1 − exp(−0.25 − 18.2/x) for x = ν·ν_max (numerator) and x = ν_max (denominator).
        let factor = |x: D| -(-(x.recip() * 18.2 + 0.25)).exp() + 1.0;
        let num = if prod.value() < 1e-3 { D::cst(1.0) } else { factor(prod) };
        let den = factor(nu_max);
        let labile = nu * g_bar * num / den;
        let stable = a * (g_bar + h_bar) * (s.fiso - g_bar / (g_bar + h_bar));
        let v = s.vce_norm;
        let speed = -velocity_parts(v, self.smoothing).0;
        let shortening = a * s.fiso * speed * (a_bar * p.lceopt / p.mass);
        let work = -(s.fce_norm * v) * p.k_w();
        EnergyRate::from_parts(labile + stable, shortening, work)
    }
}
