//! Virtual subjects for population studies: body height and mass drawn from normal
//! distributions, the gait2d segments scaled to them, and every muscle parameter varied
//! around its nominal value, from a seeded generator so that a study draws the same
//! subjects on every machine (`studies.md` §4).

use crate::batch::write_atomic;
use models::gait2d::Gait2dParams;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A virtual subject: body size and a full parameter set.
#[derive(Clone, Debug)]
pub struct Subject {
    /// 1-based number.
    pub id: usize,
    /// Height \[m\].
    pub height_m: f64,
    /// Body mass \[kg\].
    pub mass_kg: f64,
    /// The model parameters (segments scaled, muscles varied).
    pub params: Gait2dParams,
}

impl Subject {
    /// The subject `t` of the way from `self` (`t = 0`) to `to` (`t = 1`): height, mass and
    /// every model parameter interpolated ([`Gait2dParams::interpolated`]); it carries
    /// `to`'s number, as a step of `to`'s subject continuation.
    ///
    /// # Errors
    /// `t` outside [0, 1] or parameter sets of different muscles.
    pub fn toward(&self, to: &Subject, t: f64) -> Result<Subject, String> {
        let params = self.params.interpolated(&to.params, t).map_err(|e| format!("subject {}: {e}", to.id))?;
        let mix = |a: f64, b: f64| (1.0 - t) * a + t * b;
        Ok(Subject {
            id: to.id,
            height_m: mix(self.height_m, to.height_m),
            mass_kg: mix(self.mass_kg, to.mass_kg),
            params,
        })
    }
}

/// A seeded generator of standard normal numbers (SplitMix64 and Box–Muller), so the
/// subjects are the same on every machine without another dependency.
pub struct NormalRng {
    state: u64,
    spare: Option<f64>,
}

impl NormalRng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed ^ 0x5DEE_CE66_D1CE_4E5B, spare: None }
    }
    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u, v) = (self.uniform(), self.uniform());
        let r = (-2.0 * u.ln()).sqrt();
        let t = std::f64::consts::TAU * v;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

/// How the virtual subjects are drawn (`studies.md` §4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SubjectDistribution {
    /// Number of subjects.
    pub subjects: usize,
    /// Seed of the generator.
    pub seed: u64,
    /// Height mean and SD \[m\].
    pub height_m: [f64; 2],
    /// Body mass mean and SD \[kg\].
    pub mass_kg: [f64; 2],
    /// SD of every muscle parameter relative to its nominal value.
    pub muscle_parameter_cv: f64,
}

impl Default for SubjectDistribution {
    fn default() -> Self {
        Self { subjects: 20, seed: 1, height_m: [1.76, 0.053], mass_kg: [73.5, 6.2], muscle_parameter_cv: 0.05 }
    }
}

impl SubjectDistribution {
    /// Check the distribution.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), String> {
        if self.subjects == 0 {
            return Err("subjects.subjects must be at least 1".into());
        }
        for (name, [m, sd]) in [("height_m", self.height_m), ("mass_kg", self.mass_kg)] {
            if !(m.is_finite() && sd.is_finite() && m > 0.0 && sd >= 0.0 && sd < 0.25 * m) {
                return Err(format!("subjects.{name} must be [mean > 0, 0 ≤ sd < mean/4], got [{m}, {sd}]"));
            }
        }
        if !(self.muscle_parameter_cv.is_finite() && (0.0..0.25).contains(&self.muscle_parameter_cv)) {
            return Err(format!("subjects.muscle_parameter_cv must be in [0, 0.25), got {}", self.muscle_parameter_cv));
        }
        Ok(())
    }

    /// Draw the subjects from `nominal` (the 1.8 m, 75 kg parameter set).
    ///
    /// Each subject's segments are scaled to its height and mass (`Gait2dParams::scaled`);
    /// then every muscle parameter — F_max, L_CE,opt, width, PEE slack, SEE slack, L0,
    /// k_PEE, u_max, V_max, the activation and deactivation times, G_max, A_rel, the
    /// fast-twitch fraction and each non-zero moment arm — is multiplied by
    /// 1 + cv·z with z standard normal (drawn again in the rare case the set is invalid,
    /// e.g. a deactivation faster than the activation). The muscle mass, which the energy
    /// models take as F_max·L_CE,opt·ρ/σ, follows F_max and L_CE,opt instead of being
    /// drawn on its own. The linear stiffnesses and the damping are numerical
    /// regularisations of the model, not muscle properties, and are kept.
    ///
    /// # Errors
    /// An invalid distribution, or a subject for which no valid set was found in 100 draws.
    pub fn draw(&self, nominal: &Gait2dParams) -> Result<Vec<Subject>, String> {
        self.validate()?;
        let mut rng = NormalRng::new(self.seed);
        let cv = self.muscle_parameter_cv;
        (1..=self.subjects)
            .map(|id| {
                let height = self.height_m[0] + self.height_m[1] * rng.normal();
                let mass = self.mass_kg[0] + self.mass_kg[1] * rng.normal();
                let scaled = nominal.scaled(height, mass).map_err(|e| format!("subject {id}: {e}"))?;
                for _ in 0..100 {
                    let mut p = scaled.clone();
                    for m in &mut p.muscles {
                        let mut f = || 1.0 + cv * rng.normal();
                        let h = &mut m.hill;
                        let (fmax0, lceopt0) = (h.fmax, h.lceopt);
                        for v in [
                            &mut h.fmax,
                            &mut h.lceopt,
                            &mut h.width,
                            &mut h.pee_slack,
                            &mut h.see_slack,
                            &mut h.kpee,
                            &mut h.umax,
                            &mut h.vmax,
                            &mut h.tact,
                            &mut h.tdeact,
                            &mut h.gmax,
                            &mut h.arel,
                            &mut h.fast_twitch,
                        ] {
                            *v *= f();
                        }
                        h.mass *= (h.fmax * h.lceopt) / (fmax0 * lceopt0);
                        m.l0 *= f();
                        for d in m.moment_arms.iter_mut().filter(|d| **d != 0.0) {
                            *d *= f();
                        }
                    }
                    let ok = p.validate().is_ok()
                        && p.muscles
                            .iter()
                            .all(|m| (0.0..1.0).contains(&m.hill.fast_twitch) && m.hill.tdeact >= m.hill.tact);
                    if ok {
                        return Ok(Subject { id, height_m: height, mass_kg: mass, params: p });
                    }
                }
                Err(format!("subject {id}: no valid muscle parameter set in 100 draws"))
            })
            .collect()
    }
}

/// Write the subjects' body sizes and muscle parameters (`subjects.csv`,
/// `subject_muscles.csv`).
///
/// # Errors
/// A file that cannot be written.
pub fn write_subjects(dir: &Path, subjects: &[Subject]) -> Result<Vec<PathBuf>, String> {
    let mut body = String::from("subject,height_m,mass_kg\n");
    let mut muscles = String::from(
        "subject,muscle,Fmax_N,Lceopt_m,width,PEEslack,SEEslack_m,L0_m,kPEE,umax,Vmax_Lceopt_per_s,Tact_s,Tdeact_s,gmax,arel,FT_fraction,mass_kg,moment_arms_m\n",
    );
    for s in subjects {
        let _ = writeln!(body, "{},{:.6},{:.6}", s.id, s.height_m, s.mass_kg);
        for m in &s.params.muscles {
            let h = &m.hill;
            let arms: Vec<String> = m.moment_arms.iter().map(|d| format!("{d:.6}")).collect();
            let _ = writeln!(
                muscles,
                "{},{},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
                s.id,
                h.name,
                h.fmax,
                h.lceopt,
                h.width,
                h.pee_slack,
                h.see_slack,
                m.l0,
                h.kpee,
                h.umax,
                h.vmax,
                h.tact,
                h.tdeact,
                h.gmax,
                h.arel,
                h.fast_twitch,
                h.mass,
                arms.join(" ")
            );
        }
    }
    let (a, b) = (dir.join("subjects.csv"), dir.join("subject_muscles.csv"));
    write_atomic(&a, body.as_bytes())?;
    write_atomic(&b, muscles.as_bytes())?;
    Ok(vec![a, b])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subjects_are_reproducible_and_vary_around_nominal() {
        let nominal = Gait2dParams::recommended();
        let d = SubjectDistribution::default();
        let a = d.draw(&nominal).unwrap();
        let b = d.draw(&nominal).unwrap();
        assert_eq!(a.len(), 20);
        assert!(a.iter().zip(&b).all(|(a, b)| a.params == b.params && a.height_m == b.height_m));
        let heights: Vec<f64> = a.iter().map(|s| s.height_m).collect();
        let mean = heights.iter().sum::<f64>() / 20.0;
        assert!((mean - 1.76).abs() < 0.03, "mean height {mean}");
        // F_max of the first muscle: relative spread near the 5 % asked for
        let rel: Vec<f64> =
            a.iter().map(|s| s.params.muscles[0].hill.fmax / nominal.muscles[0].hill.fmax - 1.0).collect();
        let sd = (rel.iter().map(|r| r * r).sum::<f64>() / 20.0).sqrt();
        assert!((0.025..0.08).contains(&sd), "relative SD of F_max {sd}");
        let bad = SubjectDistribution { muscle_parameter_cv: -0.1, ..Default::default() };
        assert!(bad.draw(&nominal).unwrap_err().contains("muscle_parameter_cv"));
    }
}
