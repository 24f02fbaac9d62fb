//! # models — muscles, muscle energy models and musculoskeletal models
//!
//! Every function here is generic over [`ad::Scalar`], so the same code gives values
//! (`f64`) and exact derivatives (dual numbers). Parameters are plain data, loaded and
//! validated once ([`muscle_table`]); evaluation never fails, validation does, with an
//! error that names the muscle and the field ([`ModelError`]).
//!
//! * [`arm`]: the single-joint, two-muscle reaching arm.
//! * [`planar`] and [`gait2d`]: a planar multibody layer and the 9-DOF, 16-muscle gait model.
//! * [`model`]: the [`Model`] trait — implicit dynamics 0 = f(x, ẋ, u) with names, bounds
//!   and scales — that the transcription turns into an NLP.
//! * [`muscle`]: the three-element Hill muscle of gait2d (activation dynamics and the
//!   implicit contraction residual F_SEE − F_CE − F_PEE = 0).
//! * [`metabolics`]: muscle energy models behind one trait — Umberger (2003/2010, with the
//!   switches and presets of the literature), the continuous model of Koelewijn, Dorschky
//!   & van den Bogert (2018), and Bhargava, Houdijk, Lichtwark & Wilson, Margaria,
//!   Minetti & Alexander — and whole-body rates of a trajectory.
//!
//! The continuous energy model's rate of one muscle and its exact derivative with respect
//! to the fibre velocity, from the same generic code (a dual number carries the
//! derivative):
//!
//! ```
//! use ad::Dual64;
//! use models::metabolics::{AnyEnergyModel, EnergyModel, MuscleEnergyParams, MuscleState};
//!
//! let model = AnyEnergyModel::from_name("CONT18", 1e-3).unwrap();
//! let p = MuscleEnergyParams {
//!     fmax: 1000.0, lceopt: 0.1, mass: 0.4, fast_twitch: 0.5, vmax_ft: 12.0, arel: 0.25, gmax: 1.5,
//! };
//! let state = |v: Dual64| MuscleState {
//!     excitation: Dual64::from(0.6), activation: Dual64::from(0.5), lce_norm: Dual64::from(1.0),
//!     vce_norm: v, fce_norm: Dual64::from(0.4), fiso: Dual64::from(1.0),
//! };
//! // shortening at 2 L_CE,opt/s, with dv/dv = 1 in the dual part
//! let rate = model.rate(&p, &state(Dual64::new(-2.0, 1.0))).total;
//! assert!(rate.re > 0.0, "W per kg muscle");
//! let h = 1e-6;
//! let fd = (model.rate(&p, &state(Dual64::from(-2.0 + h))).total.re
//!     - model.rate(&p, &state(Dual64::from(-2.0 - h))).total.re) / (2.0 * h);
//! assert!((rate.eps - fd).abs() < 1e-5 * fd.abs().max(1.0));
//! ```
#![warn(missing_docs)]
// Index loops mirror the equations (joint k, muscle j) in the model code.
#![allow(clippy::needless_range_loop)]

pub use model::{element_sum, element_sum_rows, sum_parts, Layout, Model, Part, VarInfo};

pub mod arm;
pub mod gait2d;
pub mod metabolics;
pub mod model;
pub mod muscle;
pub mod muscle_table;
pub mod planar;

/// Errors of parameter loading and input validation in this crate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter is missing, not a number, or outside its physical range.
    #[error("parameter `{field}` of {owner}: {reason}")]
    Parameter {
        /// Which muscle, segment or model the parameter belongs to.
        owner: String,
        /// The parameter's name as in the file.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file could not be read or parsed.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What went wrong (with the line where known).
        reason: String,
    },
    /// An input value (state, control) is NaN or outside its domain.
    #[error("input `{field}` = {value} {reason}")]
    Input {
        /// Which input.
        field: String,
        /// Its value.
        value: f64,
        /// What domain it violates.
        reason: String,
    },
    /// A name (preset, model, option) is not known.
    #[error("unknown {kind} `{name}`; known: {known}")]
    UnknownName {
        /// What kind of name.
        kind: String,
        /// The name given.
        name: String,
        /// The names that are accepted.
        known: String,
    },
}

/// Check that a parameter is finite and positive.
pub(crate) fn require_positive(owner: &str, field: &str, v: f64) -> Result<f64, ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ModelError::Parameter {
            owner: owner.into(),
            field: field.into(),
            reason: format!("must be a finite positive number, got {v}"),
        })
    }
}

/// Check that a parameter is finite and within [lo, hi].
pub(crate) fn require_range(owner: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ModelError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(ModelError::Parameter {
            owner: owner.into(),
            field: field.into(),
            reason: format!("must lie in [{lo}, {hi}], got {v}"),
        })
    }
}
