//! A single-joint arm in the horizontal plane driven by two antagonistic Hill muscles —
//! the reaching model of Koelewijn, Dorschky & van den Bogert (2018), parameters as in
//! `studies.md` §2 (their Table 1, with gait2d's constants where the paper is silent).
//!
//! States x = [θ, ω, a₁, a₂, l̃₁, l̃₂], controls u = [u₁, u₂]. Muscle–tendon lengths
//! L₁ = l₀ − dθ (flexor), L₂ = l₀ + dθ (extensor); joint moment M = d(F_SEE,1 − F_SEE,2);
//! J ω̇ = M. Residual rows: θ̇ − ω, (Jω̇ − M)/J, ȧ − (u − a)(…), and the two contraction
//! residuals F_SEE − F_CE − F_PEE \[F_max\].

use crate::metabolics::{MuscleEnergyParams, MuscleState, MUSCLE_DENSITY, SPECIFIC_TENSION};
use crate::muscle::{HillMuscle, HillOutputs};
use crate::{Layout, Model, VarInfo};
use ad::Scalar;

/// The two-muscle arm.
#[derive(Clone, Debug)]
pub struct TwoMuscleArm {
    /// Flexor (index 0) and extensor (index 1).
    pub muscles: [HillMuscle; 2],
    /// Muscle–tendon length at θ = 0 \[m\].
    pub l0: f64,
    /// Moment arm \[m\].
    pub moment_arm: f64,
    /// Moment of inertia about the joint [kg m²].
    pub inertia: f64,
    /// Arm mass \[kg\] (normalises the metabolic rate).
    pub mass: f64,
    layout: Layout,
}

impl Default for TwoMuscleArm {
    fn default() -> Self {
        Self::paper()
    }
}

impl TwoMuscleArm {
    /// The parameters of `studies.md` §2.
    pub fn paper() -> Self {
        let (fmax, lopt) = (1100.0, 0.07);
        let muscle = |name: &str| HillMuscle {
            name: name.into(),
            fmax,
            lceopt: lopt,
            width: 0.56,
            pee_slack: 1.2,
            see_slack: 0.05,
            // PEE F = 77 N/m² · ΔL² in metres = k_PEE·F_max·(ΔL/L_opt)²
            kpee: 77.0 * lopt * lopt / fmax,
            // SEE F = 1.76e8 N/m² · ΔL² = F_max/(u_max·slack)² · ΔL² with u_max = 0.05
            umax: 0.05,
            vmax: 12.0,
            tact: 0.012,
            tdeact: 0.0476,
            gmax: 1.5,
            arel: 0.25,
            pee_linear: crate::muscle_table::PEE_LINEAR,
            see_linear: crate::muscle_table::SEE_LINEAR,
            damping: 0.001,
            fast_twitch: 0.45,
            mass: HillMuscle::mass_from_tension(fmax, lopt, SPECIFIC_TENSION, MUSCLE_DENSITY),
        };
        Self::new([muscle("flexor"), muscle("extensor")], 0.12, 0.02, 0.236, 1.65)
    }

    /// An arm from its parts.
    pub fn new(muscles: [HillMuscle; 2], l0: f64, moment_arm: f64, inertia: f64, mass: f64) -> Self {
        let two_pi = 2.0 * std::f64::consts::PI;
        let layout = Layout {
            states: vec![
                VarInfo::new("theta", -5.0 * std::f64::consts::PI, 6.0 * std::f64::consts::PI, 1.0),
                VarInfo::new("omega", -1000.0, 1000.0, two_pi),
                VarInfo::new("a_flexor", 0.0, 1.0, 1.0),
                VarInfo::new("a_extensor", 0.0, 1.0, 1.0),
                VarInfo::new("lce_flexor", 0.0, 4.0, 1.0),
                VarInfo::new("lce_extensor", 0.0, 4.0, 1.0),
            ],
            controls: vec![VarInfo::new("u_flexor", 0.0, 1.0, 1.0), VarInfo::new("u_extensor", 0.0, 1.0, 1.0)],
            residuals: vec![
                VarInfo::new("kinematics", 0.0, 0.0, 1.0),
                VarInfo::new("equation_of_motion", 0.0, 0.0, 10.0),
                VarInfo::new("activation_flexor", 0.0, 0.0, 10.0),
                VarInfo::new("activation_extensor", 0.0, 0.0, 10.0),
                // Contraction residuals in units of F_max/100: with F_max units their
                // violations (~1e-3) are negligible beside the kinematic rows and the SQP
                // settles in a locally infeasible basin with slack fibres (measured).
                VarInfo::new("contraction_flexor", 0.0, 0.0, 0.01),
                VarInfo::new("contraction_extensor", 0.0, 0.0, 0.01),
            ],
        };
        Self { muscles, l0, moment_arm, inertia, mass, layout }
    }

    /// Muscle–tendon lengths \[m\] at joint angle θ.
    pub fn mt_lengths<D: Scalar>(&self, theta: D) -> [D; 2] {
        [-(theta * self.moment_arm) + self.l0, theta * self.moment_arm + self.l0]
    }

    /// Both muscles evaluated at a state and its derivative.
    pub fn muscle_outputs<D: Scalar>(&self, x: &[D], xdot: &[D]) -> [HillOutputs<D>; 2] {
        let lmt = self.mt_lengths(x[0]);
        [self.muscles[0].eval(x[2], x[4], xdot[4], lmt[0]), self.muscles[1].eval(x[3], x[5], xdot[5], lmt[1])]
    }

    /// The energy-model state of each muscle.
    pub fn muscle_states<D: Scalar>(&self, x: &[D], xdot: &[D], u: &[D]) -> [MuscleState<D>; 2] {
        let o = self.muscle_outputs(x, xdot);
        [
            MuscleState::from_hill(u[0], x[2], x[4], xdot[4], &o[0]),
            MuscleState::from_hill(u[1], x[3], x[5], xdot[5], &o[1]),
        ]
    }

    /// Energy-model parameters of each muscle.
    pub fn energy_params(&self) -> [MuscleEnergyParams; 2] {
        [(&self.muscles[0]).into(), (&self.muscles[1]).into()]
    }
}

impl Model for TwoMuscleArm {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        let o = self.muscle_outputs(x, xd);
        let moment = (o[0].force_n - o[1].force_n) * self.moment_arm;
        f[0] = xd[0] - x[1];
        f[1] = xd[1] - moment / self.inertia;
        f[2] = xd[2] - self.muscles[0].activation_rate(u[0], x[2]);
        f[3] = xd[3] - self.muscles[1].activation_rate(u[1], x[3]);
        f[4] = o[0].residual;
        f[5] = o[1].residual;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_match_the_paper_table() {
        let arm = TwoMuscleArm::paper();
        let m = &arm.muscles[0];
        // SEE: 1.76e8 N/m² and PEE: 77 N/m² in absolute units
        let ksee = m.fmax / (m.umax * m.see_slack).powi(2);
        assert!((ksee - 1.76e8).abs() < 1e-3 * 1.76e8);
        assert!((m.kpee * m.fmax / (m.lceopt * m.lceopt) - 77.0).abs() < 1e-9);
        assert!(m.validate().is_ok());
        // equilibrium at θ = 0 with both muscles relaxed: zero net moment by symmetry
        let l = m.static_equilibrium(0.0, arm.l0);
        let x = [0.0, 0.0, 0.0, 0.0, l, l];
        let mut f = [0.0; 6];
        arm.residual(&x, &[0.0; 6], &[0.0, 0.0], &mut f);
        assert!(f.iter().all(|v| v.abs() < 1e-9), "{f:?}");
    }
}
