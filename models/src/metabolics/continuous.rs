//! The continuous (C¹) muscle energy model of Koelewijn, Dorschky & van den Bogert (2018),
//! the Umberger 2010 model with its switches replaced by the square-root smoothing
//! ½(x ± √(x² + ε²)) (`metabolics.md` §3):
//!
//! * A = u + ½(d + √(d² + ε²)), d = (a − u)/2 — smooth version of A = u (u > a), (u + a)/2;
//! * ṽ_L = smooth max(ṽ, 0), ṽ_S = smooth min(ṽ, 0), ṽ_L + ṽ_S = ṽ;
//! * ḣ_SL = [α_L ṽ_L + min(−α_S,ST ṽ_S f_ST, 100) − α_S,FT ṽ_S f_FT] A² S F_iso,1 —
//!   lengthening heat now ∝ A² like the shortening heat (a model change, not smoothing);
//! * no heat floor; no negative work.
//!
//! Defaults follow this project's decisions (`studies.md` §0): constant fibre-type
//! fractions (threshold recruitment **off**, so the model really is C¹) and the
//! [`WorkForm::ShorteningVelocity`] work term. The remaining non-smooth points are the ST
//! cap (inactive for |ṽ| below ~9 L_CE,opt/s) and l̃ = 1 in F_iso,1 (C¹ for the flat-peaked
//! Gaussian force–length curve, not C²).

use super::{EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::smooth::{smooth_max0, smooth_min0};
use ad::Scalar;

/// How the "no negative work" rule of the 2010 model is smoothed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorkForm {
    /// ẇ = −F̃ ṽ_S k_w: work of the shortening part of the velocity only, smoothed by the
    /// same ṽ_S (ε in L_CE,opt/s) as the heat terms. The default: its curvature is that of
    /// the heat terms.
    ShorteningVelocity,
    /// ẇ = ½(w̄ + √(w̄² + ε²)), w̄ = −F̃ ṽ k_w: a smooth max of the power with ε in W/kg, as
    /// in the authors' later toolbox. Its curvature reaches ~1/ε (W/kg)⁻¹, which stalls
    /// NLP solvers for small ε.
    PowerMax,
}

/// The continuous model with smoothing ε and its switches.
#[derive(Clone, Debug, PartialEq)]
pub struct Continuous2018 {
    /// Smoothing parameter ε (activation units in A, L_CE,opt/s in ṽ_L/ṽ_S, W/kg in the
    /// `PowerMax` work term).
    pub eps: f64,
    /// Koelewijn's threshold recruitment (no fast-twitch heat while a ≤ 1 − f_FT): a jump
    /// discontinuity in a, off by default; on only to reproduce the authors' numbers (the
    /// preset `CONT18TR`).
    pub threshold_recruitment: bool,
    /// Smooth form of the work term.
    pub work_form: WorkForm,
    /// Aerobic scaling factor S.
    pub aerobic_s: f64,
}

impl Continuous2018 {
    /// The studies' default: threshold off, `ShorteningVelocity` work, S = 1.5.
    pub fn new(eps: f64) -> Self {
        Self { eps, threshold_recruitment: false, work_form: WorkForm::ShorteningVelocity, aerobic_s: 1.5 }
    }
}

/// The smooth activation factor A(u, a; ε).
#[inline]
pub fn activation_factor<D: Scalar>(u: D, a: D, eps: f64) -> D {
    u + smooth_max0((a - u) * 0.5, eps)
}

impl EnergyModel for Continuous2018 {
    fn name(&self) -> String {
        if self.threshold_recruitment {
            "CONT18TR".into()
        } else {
            "CONT18".into()
        }
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, st: &MuscleState<D>) -> EnergyRate<D> {
        let (eps, s) = (self.eps, self.aerobic_s);
        let big_a = activation_factor(st.excitation, st.activation, eps);
        let f_ft = p.fast_twitch;
        let f_st = 1.0 - f_ft;
        let off = self.threshold_recruitment && st.activation.value() <= 1.0 - f_ft;
        let h0 = if off { 25.0 } else { 128.0 * f_ft + 25.0 };
        let alpha_st = 100.0 / (p.vmax_ft / 2.5);
        let alpha_ft = if off { 0.0 } else { 153.0 / p.vmax_ft };
        let alpha_l = 0.3 * alpha_st;
        // switches written so that both sides depend on the same inputs (structurally)
        let fiso1 = if st.lce_norm.value() > 1.0 { st.fiso } else { st.fiso * 0.0 + 1.0 };

        let h_am = (fiso1 * 0.6 + 0.4) * big_a.powf(0.6) * (h0 * s);
        let v_l = smooth_max0(st.vce_norm, eps);
        let v_s = smooth_min0(st.vce_norm, eps);
        let st_term = -v_s * (alpha_st * f_st);
        let st_term = if st_term.value() < 100.0 { st_term } else { st_term * 0.0 + 100.0 };
        let h_sl = (v_l * alpha_l + st_term - v_s * (alpha_ft * f_ft)) * big_a * big_a * fiso1 * s;
        let w = match self.work_form {
            WorkForm::ShorteningVelocity => -(st.fce_norm * v_s) * p.k_w(),
            WorkForm::PowerMax => smooth_max0(-(st.fce_norm * st.vce_norm) * p.k_w(), eps),
        };
        EnergyRate::from_parts(h_am, h_sl, w)
    }
}
