//! Step acceptance and the trust region: the filter, the radius update and the
//! infeasibility watchdog that raises the penalty.

use super::SqpSettings;

/// The penalty after the infeasibility watchdog (see [`SqpSettings::stall_window`]):
/// ×10 when the violation of the last `stall_window` iterations stayed above 90 % of the
/// value before them, at most once per window.
pub(super) fn stalled_penalty(history: &[f64], last_raise: &mut usize, penalty: f64, set: &SqpSettings) -> f64 {
    let w = set.experimental.penalty_watchdog_window;
    let iter = history.len().saturating_sub(1);
    if w == 0 || iter < w || iter < *last_raise + w {
        return penalty;
    }
    let now = history[iter];
    if now <= set.termination.tol_primal {
        return penalty;
    }
    let before = history[iter - w];
    let best = history[iter - w + 1..].iter().copied().fold(f64::INFINITY, f64::min);
    if best > 0.9 * before {
        *last_raise = iter;
        return (penalty * 10.0).min(set.penalty.max);
    }
    penalty
}

/// How the filter accepted a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum StepKind {
    /// The model predicts enough objective decrease for the violation: an Armijo test on
    /// the objective alone (the filter is not augmented).
    Objective,
    /// Sufficient decrease of the violation or the objective relative to the violation
    /// (the current point enters the filter).
    Feasibility,
}

/// The filter of (ℓ1 violation, objective) pairs, with IPOPT's constants.
pub(super) struct Filter {
    entries: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
}

impl Filter {
    const GAMMA_THETA: f64 = 1e-5;
    const GAMMA_F: f64 = 1e-5;
    const ETA_F: f64 = 1e-4;
    const S_THETA: f64 = 1.1;
    const S_F: f64 = 2.3;
    const GROWTH: f64 = 10.0;

    pub(super) fn new(theta0: f64) -> Self {
        Self { entries: Vec::new(), theta_max: 1e4 * theta0.max(1.0), theta_min: 1e-4 * theta0.max(1.0) }
    }

    /// Whether (θ⁺, f⁺) is acceptable from (θ, f) with predicted objective decrease `pred_f`.
    pub(super) fn accepts(&self, f: f64, theta: f64, f_new: f64, theta_new: f64, pred_f: f64) -> Option<StepKind> {
        // A trust-region step is not a Newton step: bound the growth of the violation
        // per step (measured: with IPOPT's θ_max alone, the reaching metabolic problem
        // cycles through violations from 1e-2 to 4e2).
        let theta_cap = self.theta_max.min((Self::GROWTH * theta).max(self.theta_min));
        // (a NaN violation is never acceptable)
        let within_cap = theta_new <= theta_cap;
        if !within_cap || self.entries.iter().any(|&(t, fj)| theta_new >= t && f_new >= fj) {
            return None;
        }
        let switching = pred_f > 0.0 && pred_f.powf(Self::S_F) > theta.powf(Self::S_THETA);
        if switching && theta <= self.theta_min {
            return (f - f_new >= Self::ETA_F * pred_f).then_some(StepKind::Objective);
        }
        let progress = theta_new <= (1.0 - Self::GAMMA_THETA) * theta || f_new <= f - Self::GAMMA_F * theta;
        progress.then_some(StepKind::Feasibility)
    }

    /// Augment the filter by the current point (with its margins).
    pub(super) fn add(&mut self, f: f64, theta: f64) {
        let (t, fj) = ((1.0 - Self::GAMMA_THETA) * theta, f - Self::GAMMA_F * theta);
        self.entries.retain(|&(te, fe)| !(te >= t && fe >= fj));
        self.entries.push((t, fj));
    }
}

/// Trust-region update after an accepted step with reduction ratio `ratio`.
pub(super) fn update_radius(radius: f64, ratio: f64, step: f64, set: &SqpSettings) -> f64 {
    if ratio > set.trust_region.expand_ratio && step >= 0.8 * radius {
        (set.trust_region.expand_factor * radius).min(set.trust_region.max_radius)
    } else if ratio < set.trust_region.shrink_ratio {
        0.5 * step.max(radius * 0.1)
    } else {
        radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn filter_accepts_progress_and_rejects_dominated_points() {
        // θ0 = 1: θ_min = 1e-4, θ_max = 1e4
        let mut f = Filter::new(1.0);
        // nearly feasible with a good objective prediction: an objective step, judged by
        // the objective alone (Armijo), the violation may grow up to the cap
        assert_eq!(f.accepts(1.0, 1e-6, 0.99, 1e-5, 0.01), Some(StepKind::Objective));
        assert_eq!(f.accepts(1.0, 1e-6, 1.0 - 1e-7, 1e-5, 0.01), None, "no sufficient decrease");
        assert_eq!(f.accepts(1.0, 1e-6, 0.99, 2e-4, 0.01), None, "violation above the growth cap");
        // infeasible: less violation is progress, an objective increase is allowed
        assert_eq!(f.accepts(1.0, 0.5, 1.2, 0.4, 0.0), Some(StepKind::Feasibility));
        assert_eq!(f.accepts(1.0, 0.5, 1.2, 0.6, 0.0), None);
        // an entry blocks every point that is worse in both measures
        f.add(1.0, 0.5);
        assert_eq!(f.accepts(0.9, 0.6, 1.1, 0.55, 0.0), None, "dominated by the entry (0.5, 1.0)");
        assert_eq!(f.accepts(0.9, 0.6, 0.95, 0.55, 0.0), Some(StepKind::Feasibility));
        // a dominated entry is dropped when a better one is added
        f.add(0.8, 0.3);
        assert_eq!(f.entries.len(), 1);
    }

    #[test]
    pub(super) fn watchdog_raises_the_penalty_only_on_a_stall() {
        let mut set = SqpSettings::default();
        set.experimental.penalty_watchdog_window = 3;
        let mut last = 0;
        // falling violation: no change
        let falling = [10.0, 5.0, 2.0, 1.0, 0.5];
        assert_eq!(stalled_penalty(&falling, &mut last, 10.0, &set), 10.0);
        // flat for a window: ×10, then not again within the next window
        let mut flat = vec![1.0; 4];
        assert_eq!(stalled_penalty(&flat, &mut last, 10.0, &set), 100.0);
        flat.push(1.0);
        assert_eq!(stalled_penalty(&flat, &mut last, 100.0, &set), 100.0);
        // feasible: no change; off: no change
        let mut last = 0;
        assert_eq!(stalled_penalty(&[1e-9; 5], &mut last, 10.0, &set), 10.0);
        let off = SqpSettings::default();
        assert_eq!(stalled_penalty(&[1.0; 20], &mut last, 10.0, &off), 10.0);
    }
}
