//! The three-element Hill muscle of gait2d (van den Bogert's gait2d, `gait2d.md` §8.3–8.4):
//! a contractile element (CE) in parallel with a passive elastic element (PEE), both in
//! series with a tendon (SEE).
//!
//! The CE length is a state, normalised by the optimal fibre length (l̃ = L_CE/L_CE,opt),
//! and the contraction dynamics are *implicit*: the residual
//! `g = F_SEE − F_CE − F_PEE` (in units of F_max) must vanish. Velocities are in
//! L_CE,opt/s, positive when lengthening.
//!
//! Smoothness (as in the original code, deliberately not "improved" so that results stay
//! comparable): force–length C∞; force–velocity C¹ at ṽ = 0 (second derivative jumps);
//! PEE and SEE piecewise quadratic, C¹ at their slack lengths.

use crate::{require_positive, require_range, ModelError};
use ad::Scalar;

/// max(x, 0) that keeps the dependency on x visible to structural sparsity detection on
/// both sides of the switch (x·0 rather than a constant), so that a Hessian pattern
/// detected at a slack point still contains the entries of the taut branch.
#[inline]
pub fn positive_part<D: Scalar>(x: D) -> D {
    if x.value() > 0.0 {
        x
    } else {
        x * 0.0
    }
}

/// Parameters of one Hill muscle. Lengths in m, forces in N, times in s.
#[derive(Clone, Debug, PartialEq)]
pub struct HillMuscle {
    /// Name (for messages and output columns).
    pub name: String,
    /// Maximal isometric force F_max \[N\].
    pub fmax: f64,
    /// Optimal CE length L_CE,opt \[m\].
    pub lceopt: f64,
    /// Width W of the Gaussian force–length curve (relative to L_CE,opt).
    pub width: f64,
    /// PEE slack length, relative to L_CE,opt.
    pub pee_slack: f64,
    /// SEE (tendon) slack length \[m\].
    pub see_slack: f64,
    /// PEE stiffness k_PEE [F_max / L_CE,opt²].
    pub kpee: f64,
    /// SEE strain at F_max (u_max); k_SEE = 1/(u_max·SEE slack)² [F_max/m²].
    pub umax: f64,
    /// Maximal shortening velocity V_max [L_CE,opt/s].
    pub vmax: f64,
    /// Activation time constant \[s\].
    pub tact: f64,
    /// Deactivation time constant \[s\] (≥ `tact`).
    pub tdeact: f64,
    /// Maximal eccentric force G_max \[F_max\].
    pub gmax: f64,
    /// Hill constant A_rel.
    pub arel: f64,
    /// Linear stiffness of the PEE at all lengths [F_max/m].
    pub pee_linear: f64,
    /// Linear stiffness of the SEE at all lengths [F_max/m].
    pub see_linear: f64,
    /// CE damping β [F_max per L_CE,opt/s].
    pub damping: f64,
    /// Fast-twitch fibre fraction (0..1), for the energy models.
    pub fast_twitch: f64,
    /// Muscle mass \[kg\], for the energy models.
    pub mass: f64,
}

/// Everything the muscle computes at one instant (forces in units of F_max unless named `_n`).
#[derive(Clone, Copy, Debug)]
pub struct HillOutputs<D> {
    /// Force–length factor F1(l̃) at full activation (the energy models' F_iso).
    pub force_length: D,
    /// Force–velocity factor F2(ṽ).
    pub force_velocity: D,
    /// CE force a·F1·F2 + β·ṽ \[F_max\].
    pub ce_force: D,
    /// PEE force \[F_max\].
    pub pee_force: D,
    /// SEE (tendon) force \[F_max\]; the force on the skeleton is `fmax * see_force`.
    pub see_force: D,
    /// Contraction residual F_SEE − F_CE − F_PEE \[F_max\] (zero on a solution).
    pub residual: D,
    /// Muscle (SEE) force \[N\].
    pub force_n: D,
    /// CE power −F_CE·v_CE \[W\], positive when shortening under load.
    pub ce_power_w: D,
}

impl HillMuscle {
    /// Validate every parameter; an error names this muscle and the field.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for a non-finite, negative or zero value where a positive
    /// one is needed, or T_deact < T_act.
    pub fn validate(&self) -> Result<(), ModelError> {
        let o = &self.name;
        require_positive(o, "Fmax_N", self.fmax)?;
        require_positive(o, "Lceopt_m", self.lceopt)?;
        require_positive(o, "width", self.width)?;
        require_positive(o, "PEEslack", self.pee_slack)?;
        require_positive(o, "SEEslack_m", self.see_slack)?;
        require_range(o, "kPEE", self.kpee, 0.0, f64::MAX)?;
        require_positive(o, "umax", self.umax)?;
        require_positive(o, "Vmax_Lceopt_per_s", self.vmax)?;
        require_positive(o, "Tact_s", self.tact)?;
        require_positive(o, "Tdeact_s", self.tdeact)?;
        if self.tdeact < self.tact {
            return Err(ModelError::Parameter {
                owner: o.clone(),
                field: "Tdeact_s".into(),
                reason: format!("must be ≥ Tact_s = {} (activation dynamics), got {}", self.tact, self.tdeact),
            });
        }
        require_range(o, "Gmax", self.gmax, 1.0, f64::MAX)?;
        require_positive(o, "Arel", self.arel)?;
        require_range(o, "pee_linear", self.pee_linear, 0.0, f64::MAX)?;
        require_range(o, "see_linear", self.see_linear, 0.0, f64::MAX)?;
        require_range(o, "damping", self.damping, 0.0, f64::MAX)?;
        require_range(o, "fast_twitch_fraction", self.fast_twitch, 0.0, 1.0)?;
        require_positive(o, "mass_kg", self.mass)?;
        Ok(())
    }

    /// Muscle mass from F_max, L_CE,opt, specific tension σ \[Pa\] and density ρ [kg/m³]:
    /// m = F_max/σ · ρ · L_CE,opt (σ = 0.25 MPa, ρ = 1059.7 kg/m³ in the energy models).
    pub fn mass_from_tension(fmax: f64, lceopt: f64, sigma: f64, rho: f64) -> f64 {
        fmax / sigma * rho * lceopt
    }

    /// Activation dynamics (He et al. 1991): ȧ = (u − a)(u/T_act + (1 − u)/T_deact).
    #[inline]
    pub fn activation_rate<D: Scalar>(&self, u: D, a: D) -> D {
        let c2 = 1.0 / self.tdeact;
        let c1 = 1.0 / self.tact - c2;
        (u - a) * (u * c1 + c2)
    }

    /// Gaussian force–length factor F1(l̃) = exp(−((l̃ − 1)/W)²).
    #[inline]
    pub fn force_length<D: Scalar>(&self, lce: D) -> D {
        let x = (lce - 1.0) / self.width;
        (-(x * x)).exp()
    }

    /// Hill/Katz force–velocity factor F2(ṽ) with an eccentric branch (McLean et al. 2003);
    /// C¹ at ṽ = 0, F2 → −A_rel for fast shortening.
    #[inline]
    pub fn force_velocity<D: Scalar>(&self, vce: D) -> D {
        let (v, a, g) = (self.vmax, self.arel, self.gmax);
        if vce.value() < 0.0 {
            (vce + v) / (-vce / a + v)
        } else {
            let c3 = v * a * (g - 1.0) / (a + 1.0);
            (vce * g + c3) / (vce + c3)
        }
    }

    /// PEE force \[F_max\] at normalised CE length l̃.
    #[inline]
    pub fn pee_force<D: Scalar>(&self, lce: D) -> D {
        let x = lce - self.pee_slack;
        x * (self.pee_linear * self.lceopt) + positive_part(x) * positive_part(x) * self.kpee
    }

    /// SEE force \[F_max\] at tendon elongation from muscle–tendon length `lmt` \[m\] and l̃.
    #[inline]
    pub fn see_force<D: Scalar>(&self, lmt: D, lce: D) -> D {
        let x = lmt - lce * self.lceopt - self.see_slack;
        let ksee = 1.0 / (self.umax * self.see_slack).powi(2);
        x * self.see_linear + positive_part(x) * positive_part(x) * ksee
    }

    /// Evaluate the muscle at activation `a`, normalised CE length `lce`, normalised CE
    /// velocity `vce` [L_CE,opt/s] and muscle–tendon length `lmt` \[m\].
    #[inline]
    pub fn eval<D: Scalar>(&self, a: D, lce: D, vce: D, lmt: D) -> HillOutputs<D> {
        let force_length = self.force_length(lce);
        let force_velocity = self.force_velocity(vce);
        let ce_force = a * force_length * force_velocity + vce * self.damping;
        let pee_force = self.pee_force(lce);
        let see_force = self.see_force(lmt, lce);
        HillOutputs {
            force_length,
            force_velocity,
            ce_force,
            pee_force,
            see_force,
            residual: see_force - ce_force - pee_force,
            force_n: see_force * self.fmax,
            ce_power_w: -(ce_force * vce) * (self.fmax * self.lceopt),
        }
    }

    /// The normalised CE length that gives this muscle, at muscle–tendon length `lmt` \[m\],
    /// the tendon strain relative to its strain at F_max that `from` has at `lmt_from` with
    /// normalised CE length `lce_from`: the same SEE force in units of F_max (exactly on the
    /// quadratic branch). Used to move a solved trajectory onto a muscle with other
    /// parameters: keeping l̃ instead moves the tendon's elongation by the change in L0 and
    /// in SEE slack length, which for 5 % changes is more than its whole elongation at F_max
    /// (u_max ≈ 4 % of the slack length), so the tendon forces of such a guess are off by
    /// several F_max.
    pub fn fibre_length_for_same_tendon_strain(
        &self,
        lmt: f64,
        from: &HillMuscle,
        lmt_from: f64,
        lce_from: f64,
    ) -> f64 {
        let elongation_from = lmt_from - lce_from * from.lceopt - from.see_slack;
        let elongation = elongation_from * (self.umax * self.see_slack) / (from.umax * from.see_slack);
        (lmt - self.see_slack - elongation) / self.lceopt
    }

    /// Normalised CE length at which the muscle is in static equilibrium (ṽ = 0) for
    /// activation `a` and muscle–tendon length `lmt` (bisection on the residual, which
    /// decreases monotonically in l̃). Used for initial guesses and sanity tables.
    pub fn static_equilibrium(&self, a: f64, lmt: f64) -> f64 {
        let g = |l: f64| self.eval(a, l, 0.0, lmt).residual;
        let (mut lo, mut hi) = (1e-3, 4.0);
        if g(lo) < 0.0 {
            return lo;
        }
        if g(hi) > 0.0 {
            return hi;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(mid) > 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    }
}
