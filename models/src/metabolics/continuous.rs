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
//! fractions (threshold recruitment **off**, so the model really is C¹; [`ContinuousRecruitment`]
//! also has the authors' threshold and the threshold smoothed the model's way) and the
//! [`WorkForm::ShorteningVelocity`] work term. The remaining non-smooth points are the ST
//! cap (inactive for |ṽ| below ~9 L_CE,opt/s) and l̃ = 1 in F_iso,1 (C¹ for the flat-peaked
//! Gaussian force–length curve, not C²).

use super::{EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::smooth::{smooth_max0, smooth_min0, sqrt_step};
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

/// How the fast-twitch fibres take part in the heat rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContinuousRecruitment {
    /// Constant fibre-type fractions at every activation (the default: the model is C¹).
    Constant,
    /// Koelewijn's threshold recruitment, as the authors' code has it: no fast-twitch heat
    /// (activation-maintenance and shortening) while a ≤ 1 − f_FT. A jump in a (the
    /// preset `CONT18TR`).
    Threshold,
    /// The threshold smoothed as the model smooths its other switches: the fast-twitch
    /// terms are weighted by w = ½(1 + x/√(x² + ε_r²)), x = a − (1 − f_FT), the slope of
    /// the smooth max ½(x + √(x² + ε_r²)). C∞ in a; within ε_r²/(4x²) of the threshold's
    /// weight away from the switch (the preset `CONT18TRC`).
    Smooth {
        /// The width ε_r, in activation units.
        width: f64,
    },
}

/// The width ε_r of `CONT18TRC` when none is given: the smallest of the widths measured
/// with which the paper's minimum-metabolic gait starts still converge
/// ([docs/reproduction.md](../../docs/reproduction.md), "A C¹ threshold recruitment").
pub const DEFAULT_RECRUITMENT_WIDTH: f64 = 0.01;

/// The continuous model with smoothing ε and its switches.
#[derive(Clone, Debug, PartialEq)]
pub struct Continuous2018 {
    /// Smoothing parameter ε (activation units in A, L_CE,opt/s in ṽ_L/ṽ_S, W/kg in the
    /// `PowerMax` work term).
    pub eps: f64,
    /// How the fast-twitch fibres are recruited: constant fractions by default; the
    /// authors' threshold (not C¹) only to reproduce their numbers.
    pub recruitment: ContinuousRecruitment,
    /// Smooth form of the work term.
    pub work_form: WorkForm,
    /// Aerobic scaling factor S.
    pub aerobic_s: f64,
}

impl Continuous2018 {
    /// The studies' default: threshold off, `ShorteningVelocity` work, S = 1.5.
    pub fn new(eps: f64) -> Self {
        Self {
            eps,
            recruitment: ContinuousRecruitment::Constant,
            work_form: WorkForm::ShorteningVelocity,
            aerobic_s: 1.5,
        }
    }
}

/// The smooth activation factor A(u, a; ε).
#[inline]
pub fn activation_factor<D: Scalar>(u: D, a: D, eps: f64) -> D {
    u + smooth_max0((a - u) * 0.5, eps)
}

impl EnergyModel for Continuous2018 {
    fn name(&self) -> String {
        match self.recruitment {
            ContinuousRecruitment::Constant => "CONT18".into(),
            ContinuousRecruitment::Threshold => "CONT18TR".into(),
            ContinuousRecruitment::Smooth { .. } => "CONT18TRC".into(),
        }
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, st: &MuscleState<D>) -> EnergyRate<D> {
        let (eps, s) = (self.eps, self.aerobic_s);
        let big_a = activation_factor(st.excitation, st.activation, eps);
        let f_ft = p.fast_twitch;
        let f_st = 1.0 - f_ft;
        let off = self.recruitment == ContinuousRecruitment::Threshold && st.activation.value() <= 1.0 - f_ft;
        // the smooth threshold's weight of the fast-twitch terms
        let ft_weight = match self.recruitment {
            ContinuousRecruitment::Smooth { width } => Some(sqrt_step(st.activation - (1.0 - f_ft), width)),
            ContinuousRecruitment::Constant | ContinuousRecruitment::Threshold => None,
        };
        let h0 = if off { 25.0 } else { 128.0 * f_ft + 25.0 };
        let alpha_st = 100.0 / (p.vmax_ft / 2.5);
        let alpha_ft = if off { 0.0 } else { 153.0 / p.vmax_ft };
        let alpha_l = 0.3 * alpha_st;
        // switches written so that both sides depend on the same inputs (structurally)
        let fiso1 = if st.lce_norm.value() > 1.0 { st.fiso } else { st.fiso * 0.0 + 1.0 };

        let h_am = match ft_weight {
            Some(w) => (fiso1 * 0.6 + 0.4) * big_a.powf(0.6) * ((w * (128.0 * f_ft) + 25.0) * s),
            None => (fiso1 * 0.6 + 0.4) * big_a.powf(0.6) * (h0 * s),
        };
        let v_l = smooth_max0(st.vce_norm, eps);
        let v_s = smooth_min0(st.vce_norm, eps);
        let st_term = -v_s * (alpha_st * f_st);
        let st_term = if st_term.value() < 100.0 { st_term } else { st_term * 0.0 + 100.0 };
        let ft_term = match ft_weight {
            Some(w) => v_s * w * (alpha_ft * f_ft),
            None => v_s * (alpha_ft * f_ft),
        };
        let h_sl = (v_l * alpha_l + st_term - ft_term) * big_a * big_a * fiso1 * s;
        let w = match self.work_form {
            WorkForm::ShorteningVelocity => -(st.fce_norm * v_s) * p.k_w(),
            WorkForm::PowerMax => smooth_max0(-(st.fce_norm * st.vce_norm) * p.k_w(), eps),
        };
        EnergyRate::from_parts(h_am, h_sl, w)
    }
}
