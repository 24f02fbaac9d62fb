//! The original Umberger model (Umberger, Gerritsen & Martin 2003; Umberger 2010) with
//! every switch on which the published implementations differ (`metabolics.md` §2).
//!
//! Presets:
//! * `UMB10` — canonical "original": 2010 revision = OpenSim's
//!   `Umberger2010MuscleMetabolicsProbe` with its three revision flags off (α_L = 0.3 α_S,ST,
//!   no negative work, constant fibre fractions, ST cap before weighting, 1 W/kg heat floor);
//! * `UMB03` — 2003 paper (α_L = 4 α_S,ST, negative work counted);
//! * `UCH16` — Uchida et al. 2016 = OpenSim's defaults (Bhargava recruitment, negative
//!   work, total ≥ 0);
//! * `KDB18` — the authors' own discontinuous code (threshold recruitment, cap after ST
//!   weighting, no floor): use it to reproduce their numbers.
//!
//! This model has kinks (u = a, ṽ = 0, the ST cap, the floor) and an infinite slope of
//! A^0.6 at A = 0: evaluate it on solutions, do not optimise it.

use super::{EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::Scalar;
use std::f64::consts::FRAC_PI_2;

/// Fibre-type recruitment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Recruitment {
    /// Fibre fractions are the composition at every activation (Umberger 2003/2010).
    Constant,
    /// Bhargava et al. (2004) recruitment by excitation (OpenSim default, Uchida 2016).
    Bhargava,
    /// Koelewijn's threshold: no fast-twitch contribution while a ≤ 1 − f_FT (a jump).
    Threshold,
}

/// Where the 100 W/kg cap on the slow-twitch shortening heat is applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StCap {
    /// Cap the unweighted ST term, then weight by f_ST (OpenSim, Umberger's Fortran).
    BeforeWeighting,
    /// Cap after weighting by f_ST (Koelewijn's code).
    AfterWeighting,
    /// No cap.
    None,
}

/// The 1 W/kg minimum heat rate of Umberger 2003 (p. 104), as the codes apply it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeatFloor {
    /// No floor.
    None,
    /// ḣ_AM + ḣ_SL ≥ 1 (OpenSim).
    Heat,
    /// ḣ_AM / S ≥ 1 on the activation–maintenance heat only (Umberger's Fortran).
    AmOnlyFortran,
    /// Total including work ≥ 1 (Koelewijn's 2015 code).
    TotalInclWork,
}

/// The switches that distinguish the published versions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UmbergerSwitches {
    /// α_L / α_S,ST: 0.3 (2010) or 4 (2003).
    pub alpha_l_factor: f64,
    /// Whether negative CE work (lengthening) subtracts from the total.
    pub negative_work: bool,
    /// Fibre-type recruitment.
    pub recruitment: Recruitment,
    /// Placement of the slow-twitch cap.
    pub st_cap: StCap,
    /// The heat floor.
    pub heat_floor: HeatFloor,
    /// Raise ḣ_SL so that the total is never negative (Uchida 2016).
    pub forbid_negative_total: bool,
    /// v_max,FT / v_max,ST: 2.5 (OpenSim, "clarification from Brian Umberger") or
    /// 1/0.05^0.3 = 2.456 (Umberger's Fortran).
    pub vmax_ratio: f64,
    /// Aerobic scaling factor S: 1.5 aerobic, 1.0 anaerobic.
    pub aerobic_s: f64,
    /// Lengthening heat ∝ A² instead of A (the continuous model's change; off in every
    /// published original, on for the ε → 0 limit of `CONT18`).
    pub lengthening_a_squared: bool,
}

/// The Umberger model with a set of switches; see the module docs for the presets.
#[derive(Clone, Debug, PartialEq)]
pub struct Umberger {
    /// Preset name used in reports.
    pub name: String,
    /// The switches.
    pub switches: UmbergerSwitches,
}

impl Umberger {
    /// Umberger 2010, the canonical original model.
    pub fn umb10() -> Self {
        Self {
            name: "UMB10".into(),
            switches: UmbergerSwitches {
                alpha_l_factor: 0.3,
                negative_work: false,
                recruitment: Recruitment::Constant,
                st_cap: StCap::BeforeWeighting,
                heat_floor: HeatFloor::Heat,
                forbid_negative_total: false,
                vmax_ratio: 2.5,
                aerobic_s: 1.5,
                lengthening_a_squared: false,
            },
        }
    }
    /// Umberger et al. 2003.
    pub fn umb03() -> Self {
        let mut m = Self::umb10();
        m.name = "UMB03".into();
        m.switches.alpha_l_factor = 4.0;
        m.switches.negative_work = true;
        m
    }
    /// Uchida et al. 2016 (OpenSim's default configuration of the probe).
    pub fn uch16() -> Self {
        let mut m = Self::umb03();
        m.name = "UCH16".into();
        m.switches.recruitment = Recruitment::Bhargava;
        m.switches.forbid_negative_total = true;
        m
    }
    /// Koelewijn, Dorschky & van den Bogert's discontinuous implementation.
    pub fn kdb18() -> Self {
        let mut m = Self::umb10();
        m.name = "KDB18".into();
        m.switches.recruitment = Recruitment::Threshold;
        m.switches.st_cap = StCap::AfterWeighting;
        m.switches.heat_floor = HeatFloor::None;
        m
    }
    /// The limit of the continuous model as ε → 0 with constant fibre fractions: KDB18's
    /// cap placement and no floor, no threshold, lengthening heat ∝ A².
    pub fn continuous_limit() -> Self {
        let mut m = Self::kdb18();
        m.name = "CONT18_LIMIT".into();
        m.switches.recruitment = Recruitment::Constant;
        m.switches.lengthening_a_squared = true;
        m
    }
    /// The same model with another aerobic factor S (and the same name).
    pub fn with_aerobic_s(mut self, s: f64) -> Self {
        self.switches.aerobic_s = s;
        self
    }
}

/// Umberger's activation factor: A = u if u > a, else (u + a)/2.
#[inline]
pub fn activation_factor<D: Scalar>(u: D, a: D) -> D {
    if u.value() > a.value() {
        u
    } else {
        (u + a) * 0.5
    }
}

impl EnergyModel for Umberger {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, st: &MuscleState<D>) -> EnergyRate<D> {
        let sw = &self.switches;
        let s = sw.aerobic_s;
        let (u, a) = (st.excitation, st.activation);
        let big_a = activation_factor(u, a);
        // Fibre fractions (possibly recruitment-dependent).
        let f_ft0 = p.fast_twitch;
        let (f_ft, threshold_off): (D, bool) = match sw.recruitment {
            Recruitment::Constant => (D::cst(f_ft0), false),
            Recruitment::Threshold => (D::cst(f_ft0), a.value() <= 1.0 - f_ft0),
            Recruitment::Bhargava => {
                if u.value() == 0.0 {
                    (D::cst(0.0), false)
                } else {
                    let (sn, cs) = (u * FRAC_PI_2).sin_cos();
                    let st_part = sn * (1.0 - f_ft0);
                    let f_st = st_part / (st_part + (-cs + 1.0) * f_ft0);
                    (-f_st + 1.0, false)
                }
            }
        };
        let f_st = -f_ft + 1.0;
        let vmax_st = p.vmax_ft / sw.vmax_ratio;
        let alpha_st = 100.0 / vmax_st;
        let alpha_ft = if threshold_off { 0.0 } else { 153.0 / p.vmax_ft };
        let alpha_l = sw.alpha_l_factor * alpha_st;
        let h0 = if threshold_off { D::cst(25.0) } else { f_ft * 128.0 + 25.0 };
        let fiso1 = if st.lce_norm.value() > 1.0 { st.fiso } else { D::cst(1.0) };

        let mut h_am = h0 * (fiso1 * 0.6 + 0.4) * big_a.powf(0.6) * s;
        let v = st.vce_norm;
        let mut h_sl = if v.value() <= 0.0 {
            let st_raw = -v * alpha_st;
            let st_term = match sw.st_cap {
                StCap::BeforeWeighting => min_cst(st_raw, 100.0) * f_st,
                StCap::AfterWeighting => min_cst(st_raw * f_st, 100.0),
                StCap::None => st_raw * f_st,
            };
            (st_term - v * f_ft * alpha_ft) * big_a * big_a * s
        } else {
            let a_len = if sw.lengthening_a_squared { big_a * big_a } else { big_a };
            v * alpha_l * a_len * s
        } * fiso1;
        // Work of the active fibre force (clamped at 0, as OpenSim does).
        let f = if st.fce_norm.value() > 0.0 { st.fce_norm } else { D::cst(0.0) };
        let w_signed = -(f * v) * p.k_w();
        let w = if sw.negative_work || w_signed.value() >= 0.0 { w_signed } else { D::cst(0.0) };

        if sw.forbid_negative_total {
            let tot = h_am + h_sl + w;
            if tot.value() < 0.0 {
                h_sl -= tot;
            }
        }
        let total = match sw.heat_floor {
            HeatFloor::None => h_am + h_sl + w,
            HeatFloor::Heat => max_cst(h_am + h_sl, 1.0) + w,
            HeatFloor::AmOnlyFortran => {
                h_am = max_cst(h_am / s, 1.0) * s;
                h_am + h_sl + w
            }
            HeatFloor::TotalInclWork => max_cst(h_am + h_sl + w, 1.0),
        };
        EnergyRate { activation_maintenance: h_am, shortening_lengthening: h_sl, work: w, total }
    }
}

/// min(x, c) with a constant bound (a hard switch, as published).
#[inline]
fn min_cst<D: Scalar>(x: D, c: f64) -> D {
    if x.value() < c {
        x
    } else {
        D::cst(c)
    }
}

/// max(x, c) with a constant bound.
#[inline]
fn max_cst<D: Scalar>(x: D, c: f64) -> D {
    if x.value() > c {
        x
    } else {
        D::cst(c)
    }
}
