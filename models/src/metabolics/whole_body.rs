//! Whole-body metabolic rate of a trajectory: W̄ = 1/(T·M) Σ_j ∫ Ė_j m_j dt [W/kg body
//! mass], and cost of transport W̄ / speed [J/(kg·m)]. No basal term and no offset is added.

use super::{EnergyModel, MuscleEnergyParams, MuscleState};
use crate::ModelError;

/// Quadrature weights (time step per node) for ∫ · dt over a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Quadrature(pub Vec<f64>);

impl Quadrature {
    /// `n` nodes of a periodic cycle of duration `duration`, one backward-Euler interval
    /// each (weight T/n at every node), as in the studies' transcription.
    pub fn uniform_periodic(n: usize, duration: f64) -> Self {
        Self(vec![duration / n as f64; n])
    }
    /// Trapezoidal weights on the (increasing) time grid `times`.
    pub fn trapezoid(times: &[f64]) -> Self {
        let n = times.len();
        let mut w = vec![0.0; n];
        for k in 1..n {
            let h = times[k] - times[k - 1];
            w[k - 1] += 0.5 * h;
            w[k] += 0.5 * h;
        }
        Self(w)
    }
    /// Σ weights: the duration integrated over.
    pub fn duration(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// Whole-body energy rate of a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct WholeBodyRate {
    /// The model's preset name.
    pub model: String,
    /// W̄ [W/kg body mass].
    pub rate_w_per_kg: f64,
    /// Mean rate of each muscle over the trajectory \[W\].
    pub per_muscle_w: Vec<f64>,
    /// Rate of all muscles at each node \[W\] (for plots over time).
    pub per_node_w: Vec<f64>,
}

/// Whole-body rate of `model` over `states[node][muscle]`, muscles described by `params`.
///
/// # Errors
/// [`ModelError::Input`] for a NaN or out-of-range state (naming node and muscle),
/// mismatched sizes, negative weights or a non-positive body mass or duration.
pub fn whole_body_rate<M: EnergyModel>(
    model: &M,
    params: &[MuscleEnergyParams],
    states: &[Vec<MuscleState<f64>>],
    quadrature: &Quadrature,
    body_mass: f64,
) -> Result<WholeBodyRate, ModelError> {
    let input = |field: String, value: f64, reason: &str| ModelError::Input { field, value, reason: reason.into() };
    if states.len() != quadrature.0.len() {
        return Err(input(
            "quadrature weights".into(),
            quadrature.0.len() as f64,
            &format!("count differs from the {} nodes", states.len()),
        ));
    }
    if !(body_mass.is_finite() && body_mass > 0.0) {
        return Err(input("body_mass".into(), body_mass, "must be a finite positive mass in kg"));
    }
    if let Some((k, &w)) = quadrature.0.iter().enumerate().find(|(_, w)| !(w.is_finite() && **w >= 0.0)) {
        return Err(input(format!("quadrature weight at node {k}"), w, "must be finite and non-negative"));
    }
    let duration = quadrature.duration();
    if duration <= 0.0 {
        return Err(input("duration".into(), duration, "must be positive"));
    }
    let mut per_muscle = vec![0.0; params.len()];
    let mut per_node = Vec::with_capacity(states.len());
    for (k, (node, &w)) in states.iter().zip(&quadrature.0).enumerate() {
        if node.len() != params.len() {
            return Err(input(
                format!("muscle count at node {k}"),
                node.len() as f64,
                &format!("differs from the {} muscles", params.len()),
            ));
        }
        let mut node_w = 0.0;
        for (j, (s, p)) in node.iter().zip(params).enumerate() {
            let r = model.rate_checked(p, s).map_err(|e| match e {
                ModelError::Input { field, value, reason } => {
                    ModelError::Input { field: format!("{field} of muscle {j} at node {k}"), value, reason }
                }
                other => other,
            })?;
            let watts = r.total * p.mass;
            per_muscle[j] += watts * w;
            node_w += watts;
        }
        per_node.push(node_w);
    }
    let total: f64 = per_muscle.iter().sum();
    per_muscle.iter_mut().for_each(|v| *v /= duration);
    Ok(WholeBodyRate {
        model: model.name(),
        rate_w_per_kg: total / (duration * body_mass),
        per_muscle_w: per_muscle,
        per_node_w: per_node,
    })
}

/// Cost of transport [J/(kg·m)] of a whole-body rate at `speed` [m/s].
///
/// # Errors
/// [`ModelError::Input`] for a non-positive speed.
pub fn cost_of_transport(rate_w_per_kg: f64, speed: f64) -> Result<f64, ModelError> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(ModelError::Input {
            field: "speed".into(),
            value: speed,
            reason: "must be positive to define a cost of transport".into(),
        });
    }
    Ok(rate_w_per_kg / speed)
}
