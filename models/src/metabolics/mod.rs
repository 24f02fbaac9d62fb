//! Muscle metabolic energy models behind one interface.
//!
//! Every model maps the state of one muscle ([`MuscleState`]) and its parameters
//! ([`MuscleEnergyParams`]) to an [`EnergyRate`] in **W per kg of muscle**, with the
//! components available separately. Models are generic over [`ad::Scalar`]; the
//! optimisation uses the continuous model, the others are evaluated on its results.
//!
//! | type | model | preset names |
//! |---|---|---|
//! | [`Umberger`] | Umberger et al. 2003, Umberger 2010, Uchida et al. 2016, Koelewijn's discontinuous code | `UMB10`, `UMB03`, `UCH16`, `KDB18` |
//! | [`Continuous2018`] | Koelewijn, Dorschky & van den Bogert 2018 (C¹; with the authors' threshold recruitment, not C¹; with that threshold smoothed, C¹) | `CONT18`, `CONT18TR`, `CONT18TRC` |
//! | [`Bhargava2004`] | Bhargava, Pandy & Anderson 2004 | `BHA04`, smoothed `BHA04S` |
//! | [`Houdijk2006`] | Houdijk, Bobbert & de Haan 2006 | `HOU06`, `HOU06S` |
//! | [`LichtwarkWilson2005`] | Lichtwark & Wilson 2005 | `LIC05`, `LIC05S` |
//! | [`Margaria1968`] | Margaria 1968 (25 % / −120 % efficiency) | `MAR68`, `MAR68S` |
//! | [`MinettiAlexander1997`] | Minetti & Alexander 1997 | `MIN97` |
//!
//! Sign convention everywhere: CE velocity positive when **lengthening**.

mod bhargava;
mod continuous;
mod houdijk;
mod lichtwark;
mod margaria;
mod minetti;
mod umberger;
mod whole_body;

pub use bhargava::Bhargava2004;
pub use continuous::{
    activation_factor as continuous_activation_factor, Continuous2018, ContinuousRecruitment, WorkForm,
    DEFAULT_RECRUITMENT_WIDTH,
};
pub use houdijk::Houdijk2006;
pub use lichtwark::LichtwarkWilson2005;
pub use margaria::Margaria1968;
pub use minetti::MinettiAlexander1997;
pub use umberger::{
    activation_factor as umberger_activation_factor, HeatFloor, Recruitment, StCap, Umberger, UmbergerSwitches,
};
pub use whole_body::{cost_of_transport, whole_body_rate, Quadrature, WholeBodyRate};

use crate::muscle::{HillMuscle, HillOutputs};
use crate::ModelError;
use ad::Scalar;

/// Specific tension σ \[Pa\] used for muscle masses (Umberger 2003; OpenSim; Koelewijn's code).
pub const SPECIFIC_TENSION: f64 = 0.25e6;
/// Muscle density ρ [kg/m³].
pub const MUSCLE_DENSITY: f64 = 1059.7;

/// The state of one muscle at one instant, as the energy models need it.
#[derive(Clone, Copy, Debug)]
pub struct MuscleState<D> {
    /// Neural excitation u (0..1).
    pub excitation: D,
    /// Activation a (0..1).
    pub activation: D,
    /// Normalised CE (fibre) length l̃ = L_CE/L_CE,opt.
    pub lce_norm: D,
    /// CE velocity [L_CE,opt/s], positive when lengthening.
    pub vce_norm: D,
    /// CE force F_CE/F_max (contractile element, no PEE).
    pub fce_norm: D,
    /// Force–length factor at full activation, F_iso(l̃) (1 at l̃ = 1).
    pub fiso: D,
}

impl<D: Scalar> MuscleState<D> {
    /// The state of a Hill muscle from its excitation, activation, CE length and velocity
    /// and its evaluated outputs.
    pub fn from_hill(u: D, a: D, lce: D, vce: D, out: &HillOutputs<D>) -> Self {
        Self {
            excitation: u,
            activation: a,
            lce_norm: lce,
            vce_norm: vce,
            fce_norm: out.ce_force,
            fiso: out.force_length,
        }
    }
}

impl MuscleState<f64> {
    /// Check the state for NaN and out-of-domain values.
    ///
    /// # Errors
    /// [`ModelError::Input`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &str, value: f64, reason: &str| {
            Err(ModelError::Input { field: field.into(), value, reason: reason.into() })
        };
        for (field, v) in [("excitation", self.excitation), ("activation", self.activation)] {
            if !v.is_finite() {
                return bad(field, v, "is not a finite number");
            }
            if !(0.0..=1.0).contains(&v) {
                return bad(field, v, "must lie in [0, 1]");
            }
        }
        for (field, v) in
            [("lce_norm", self.lce_norm), ("vce_norm", self.vce_norm), ("fce_norm", self.fce_norm), ("fiso", self.fiso)]
        {
            if !v.is_finite() {
                return bad(field, v, "is not a finite number");
            }
        }
        if self.lce_norm <= 0.0 {
            return bad("lce_norm", self.lce_norm, "must be positive");
        }
        if self.fiso < 0.0 {
            return bad("fiso", self.fiso, "must be non-negative");
        }
        Ok(())
    }
}

/// The per-muscle parameters the energy models use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuscleEnergyParams {
    /// F_max \[N\].
    pub fmax: f64,
    /// L_CE,opt \[m\].
    pub lceopt: f64,
    /// Muscle mass \[kg\].
    pub mass: f64,
    /// Fast-twitch fibre fraction f_FT (0..1).
    pub fast_twitch: f64,
    /// Maximal shortening velocity of the fast-twitch fibres [L_CE,opt/s].
    pub vmax_ft: f64,
    /// Hill constant A_rel of the force–velocity curve (Lichtwark & Wilson).
    pub arel: f64,
    /// Eccentric force ratio G_max (Lichtwark & Wilson).
    pub gmax: f64,
}

impl MuscleEnergyParams {
    /// k_w = F_max·L_CE,opt/m [J/kg]: converts normalised CE power F̃·ṽ into W/kg muscle
    /// (= σ/ρ = 235.92 J/kg when the mass comes from σ and ρ).
    #[inline]
    pub fn k_w(&self) -> f64 {
        self.fmax * self.lceopt / self.mass
    }

    /// Validated parameters.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for a non-positive force, length, mass or velocity, or a
    /// fibre fraction outside [0, 1].
    pub fn validate(&self, owner: &str) -> Result<(), ModelError> {
        crate::require_positive(owner, "fmax", self.fmax)?;
        crate::require_positive(owner, "lceopt", self.lceopt)?;
        crate::require_positive(owner, "mass", self.mass)?;
        crate::require_range(owner, "fast_twitch", self.fast_twitch, 0.0, 1.0)?;
        crate::require_positive(owner, "vmax_ft", self.vmax_ft)?;
        crate::require_positive(owner, "arel", self.arel)?;
        crate::require_range(owner, "gmax", self.gmax, 1.0, f64::MAX)?;
        Ok(())
    }
}

impl From<&HillMuscle> for MuscleEnergyParams {
    fn from(m: &HillMuscle) -> Self {
        Self {
            fmax: m.fmax,
            lceopt: m.lceopt,
            mass: m.mass,
            fast_twitch: m.fast_twitch,
            vmax_ft: m.vmax,
            arel: m.arel,
            gmax: m.gmax,
        }
    }
}

/// An energy rate and its parts, all in W per kg muscle.
///
/// `total` is what the model reports; after clamps (heat floor, non-negative total) it
/// need not equal the sum of the parts. Models that do not split heat this way document
/// where their heat goes.
#[derive(Clone, Copy, Debug)]
pub struct EnergyRate<D> {
    /// Activation and maintenance heat rate ḣ_AM.
    pub activation_maintenance: D,
    /// Shortening and lengthening heat rate ḣ_SL.
    pub shortening_lengthening: D,
    /// Mechanical work rate of the CE ẇ_CE.
    pub work: D,
    /// Total rate Ė.
    pub total: D,
}

impl<D: Scalar> EnergyRate<D> {
    /// A rate whose total is the sum of its parts (every model without clamps).
    #[inline]
    pub fn from_parts(activation_maintenance: D, shortening_lengthening: D, work: D) -> Self {
        Self {
            activation_maintenance,
            shortening_lengthening,
            work,
            total: activation_maintenance + shortening_lengthening + work,
        }
    }
}

/// A muscle energy model.
pub trait EnergyModel: Send + Sync {
    /// The preset name (`"UMB10"`, `"CONT18"`, …) under which results are reported.
    fn name(&self) -> String;

    /// Energy rate of one muscle, in W per kg muscle.
    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D>;

    /// [`EnergyModel::rate`] for checked `f64` input: NaN or out-of-range states and
    /// parameters are errors, and so is a non-finite result.
    ///
    /// # Errors
    /// [`ModelError::Input`] or [`ModelError::Parameter`].
    fn rate_checked(&self, p: &MuscleEnergyParams, s: &MuscleState<f64>) -> Result<EnergyRate<f64>, ModelError> {
        p.validate(&self.name())?;
        s.validate()?;
        let r = self.rate(p, s);
        if !r.total.is_finite() {
            return Err(ModelError::Input {
                field: "energy rate".into(),
                value: r.total,
                reason: format!("is not finite for model {} at {s:?}", self.name()),
            });
        }
        Ok(r)
    }
}

impl<M: EnergyModel> EnergyModel for &M {
    fn name(&self) -> String {
        (*self).name()
    }
    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        (*self).rate(p, s)
    }
}

/// The shortening and lengthening parts (ṽ_S ≤ 0, ṽ_L ≥ 0, ṽ_S + ṽ_L = ṽ) of a fibre
/// velocity: min/max with zero as published (`None`), or the square-root smoothing with
/// width ε (`Some(ε)`, as in the continuous Umberger model). Every model that switches on
/// the direction of the velocity goes through this one place.
#[inline]
pub fn velocity_parts<D: Scalar>(v: D, smoothing: Option<f64>) -> (D, D) {
    match smoothing {
        None => {
            if v.value() <= 0.0 {
                (v, v * 0.0)
            } else {
                (v * 0.0, v)
            }
        }
        Some(eps) => (ad::smooth::smooth_min0(v, eps), ad::smooth::smooth_max0(v, eps)),
    }
}

/// Any of the energy models, chosen by preset name at run time (configs, command lines).
#[derive(Clone, Debug, PartialEq)]
pub enum AnyEnergyModel {
    /// An Umberger-family preset.
    Umberger(Umberger),
    /// The continuous model.
    Continuous(Continuous2018),
    /// Bhargava et al. 2004.
    Bhargava(Bhargava2004),
    /// Houdijk et al. 2006.
    Houdijk(Houdijk2006),
    /// Lichtwark & Wilson 2005.
    Lichtwark(LichtwarkWilson2005),
    /// Margaria 1968.
    Margaria(Margaria1968),
    /// Minetti & Alexander 1997.
    Minetti(MinettiAlexander1997),
}

/// Every preset name [`AnyEnergyModel::from_name`] accepts.
pub const PRESET_NAMES: [&str; 15] = [
    "UMB10",
    "UMB03",
    "UCH16",
    "KDB18",
    "CONT18",
    "CONT18TR",
    "CONT18TRC",
    "BHA04",
    "BHA04S",
    "HOU06",
    "HOU06S",
    "LIC05",
    "LIC05S",
    "MAR68",
    "MAR68S",
];

/// Default smoothing ε of the smoothed variants of the other models.
pub const DEFAULT_OTHER_EPS: f64 = 1e-2;

impl AnyEnergyModel {
    /// A model by preset name (case-insensitive); `eps` is the smoothing of `CONT18` and of
    /// the smoothed (`…S`) variants. `CONT18TRC` takes the width of its recruitment switch
    /// after a colon (`CONT18TRC:0.01`; [`DEFAULT_RECRUITMENT_WIDTH`] without one).
    ///
    /// # Errors
    /// [`ModelError::UnknownName`] listing the accepted names, or [`ModelError::Parameter`]
    /// for a non-positive ε or width.
    pub fn from_name(name: &str, eps: f64) -> Result<Self, ModelError> {
        let up = name.trim().to_ascii_uppercase();
        if let Some(width) = up.strip_prefix("CONT18TRC") {
            let width = match width.strip_prefix(':') {
                None if width.is_empty() => DEFAULT_RECRUITMENT_WIDTH,
                Some(w) => w.trim().parse::<f64>().map_err(|_| ModelError::Parameter {
                    owner: name.into(),
                    field: "recruitment width".into(),
                    reason: format!("`{w}` is not a number"),
                })?,
                None => {
                    return Err(ModelError::UnknownName {
                        kind: "energy model preset".into(),
                        name: name.into(),
                        known: format!("{}, MIN97 (CONT18TRC:<width>)", PRESET_NAMES.join(", ")),
                    })
                }
            };
            let width = crate::require_positive(name, "recruitment width", width)?;
            return Ok(Self::Continuous(Continuous2018 {
                recruitment: ContinuousRecruitment::Smooth { width },
                ..Continuous2018::new(crate::require_positive(name, "eps", eps)?)
            }));
        }
        let smooth =
            if up.ends_with('S') && up.len() == 6 { Some(crate::require_positive(name, "eps", eps)?) } else { None };
        Ok(match up.as_str() {
            "UMB10" => Self::Umberger(Umberger::umb10()),
            "UMB03" => Self::Umberger(Umberger::umb03()),
            "UCH16" => Self::Umberger(Umberger::uch16()),
            "KDB18" => Self::Umberger(Umberger::kdb18()),
            "CONT18" => Self::Continuous(Continuous2018::new(crate::require_positive(name, "eps", eps)?)),
            "CONT18TR" => Self::Continuous(Continuous2018 {
                recruitment: ContinuousRecruitment::Threshold,
                ..Continuous2018::new(crate::require_positive(name, "eps", eps)?)
            }),
            "BHA04" | "BHA04S" => Self::Bhargava(Bhargava2004 { smoothing: smooth, ..Default::default() }),
            "HOU06" | "HOU06S" => Self::Houdijk(Houdijk2006 { smoothing: smooth }),
            "LIC05" | "LIC05S" => Self::Lichtwark(LichtwarkWilson2005 { smoothing: smooth, ..Default::default() }),
            "MAR68" | "MAR68S" => Self::Margaria(Margaria1968 { smoothing: smooth }),
            "MIN97" => Self::Minetti(MinettiAlexander1997),
            _ => {
                return Err(ModelError::UnknownName {
                    kind: "energy model preset".into(),
                    name: name.into(),
                    known: format!("{}, MIN97", PRESET_NAMES.join(", ")),
                })
            }
        })
    }
}

impl EnergyModel for AnyEnergyModel {
    fn name(&self) -> String {
        match self {
            Self::Umberger(m) => m.name(),
            Self::Continuous(m) => m.name(),
            Self::Bhargava(m) => m.name(),
            Self::Houdijk(m) => m.name(),
            Self::Lichtwark(m) => m.name(),
            Self::Margaria(m) => m.name(),
            Self::Minetti(m) => m.name(),
        }
    }
    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        match self {
            Self::Umberger(m) => m.rate(p, s),
            Self::Continuous(m) => m.rate(p, s),
            Self::Bhargava(m) => m.rate(p, s),
            Self::Houdijk(m) => m.rate(p, s),
            Self::Lichtwark(m) => m.rate(p, s),
            Self::Margaria(m) => m.rate(p, s),
            Self::Minetti(m) => m.rate(p, s),
        }
    }
}
