//! Bhargava, Pandy & Anderson (2004): activation, maintenance, shortening and work rates
//! with excitation-dependent fibre recruitment (`metabolics.md` §4.1, after Koelewijn's
//! discontinuous code and OpenSim's probe).
//!
//! Smoothed variant (`smoothing = Some(ε)`): the velocity switch of the shortening heat
//! uses ṽ_S/ṽ_L of [`ad::smooth`] (ε in L_CE,opt/s) and the piecewise-linear
//! fibre-length factor L(l̃) is built from smooth max/min (ε in units of l̃) — the same
//! square-root family as the continuous Umberger model, so that comparisons are like with
//! like (OpenSim's smoothed probe uses tanh instead).

use super::{velocity_parts, EnergyModel, EnergyRate, MuscleEnergyParams, MuscleState};
use ad::smooth::{smooth_max, smooth_max0, smooth_min};
use ad::Scalar;
use std::f64::consts::FRAC_PI_2;

/// The Bhargava et al. (2004) model.
#[derive(Clone, Debug, PartialEq)]
pub struct Bhargava2004 {
    /// `None`: as published; `Some(ε)`: smoothed.
    pub smoothing: Option<f64>,
    /// Activation-heat decay φ (the published φ = 0.06 + exp(−t_stim u/τ_φ) needs the time
    /// since stimulation; 1.0 as in OpenSim's probe).
    pub activation_decay: f64,
}

impl Default for Bhargava2004 {
    fn default() -> Self {
        Self { smoothing: None, activation_decay: 1.0 }
    }
}

/// Fibre-length dependence of the maintenance heat: piecewise linear through (0, 0.5),
/// (0.5, 0.5), (1, 1), (1.5, 0), 0 beyond = max(0, min(max(l̃, 0.5), 3 − 2 l̃)).
fn length_factor<D: Scalar>(l: D, smoothing: Option<f64>) -> D {
    match smoothing {
        None => {
            let lv = l.value();
            if lv <= 0.5 {
                D::cst(0.5)
            } else if lv <= 1.0 {
                l
            } else if lv <= 1.5 {
                -(l - 1.0) * 2.0 + 1.0
            } else {
                D::cst(0.0)
            }
        }
        Some(eps) => {
            let rising = smooth_max(l, D::cst(0.5), eps);
            smooth_max0(smooth_min(rising, -l * 2.0 + 3.0, eps), eps)
        }
    }
}

impl EnergyModel for Bhargava2004 {
    fn name(&self) -> String {
        if self.smoothing.is_some() { "BHA04S" } else { "BHA04" }.into()
    }

    fn rate<D: Scalar>(&self, p: &MuscleEnergyParams, s: &MuscleState<D>) -> EnergyRate<D> {
        let (f_ft, f_st) = (p.fast_twitch, 1.0 - p.fast_twitch);
        let (sn, cs) = (s.excitation * FRAC_PI_2).sin_cos();
        let (u_st, u_ft) = (sn, -cs + 1.0);
        let activation = (u_ft * (133.0 * f_ft) + u_st * (40.0 * f_st)) * self.activation_decay;
        let maintenance = length_factor(s.lce_norm, self.smoothing) * (u_ft * (111.0 * f_ft) + u_st * (74.0 * f_st));
        // Forces in N, velocities in m/s; shortening heat in W, then per kg.
        let f = s.fce_norm * p.fmax;
        let f_iso = s.activation * s.fiso * p.fmax;
        let alpha_short = f_iso * 0.16 + f * 0.18;
        let alpha_len = f * 0.157;
        let v = s.vce_norm;
        let (v_s, v_l) = velocity_parts(v, self.smoothing);
        let shortening_w = (-(alpha_short * v_s) - alpha_len * v_l) * p.lceopt;
        let shortening = shortening_w / p.mass;
        let work = -(s.fce_norm * v) * p.k_w();
        EnergyRate::from_parts(activation + maintenance, shortening, work)
    }
}
