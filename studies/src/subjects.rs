//! Virtual subjects for population studies: body height and mass drawn from normal
//! distributions, the gait2d segments scaled to them, and every muscle parameter varied
//! around its nominal value, from a seeded generator so that a study draws the same
//! subjects on every machine (`studies.md` §4).

use crate::batch::write_atomic;
use crate::error::StudyError;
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
    pub fn toward(&self, to: &Subject, t: f64) -> Result<Subject, StudyError> {
        let params =
            self.params.interpolated(&to.params, t).map_err(|e| StudyError::model(format!("subject {}", to.id), e))?;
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
    /// How the muscles' factors are drawn ([`MuscleDraw`]). Not serialised when
    /// `independent`, so a folder of records drawn before this setting existed keeps
    /// matching its settings.
    #[serde(skip_serializing_if = "MuscleDraw::is_independent")]
    pub muscle_draw: MuscleDraw,
}

/// How a virtual subject's muscle parameters are drawn around the nominal ones.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MuscleDraw {
    /// One set of factors per left/right pair of muscles, and the path length L0 not
    /// drawn but set so that the fibre keeps its nominal place on the force–length curve
    /// when the tendon is at its slack length: L0 − SEEslack = (L0 − SEEslack)_nominal ·
    /// L_CE,opt / L_CE,opt,nominal.
    ///
    /// Why the pairs: the gait problem transcribes half a cycle of a left/right symmetric
    /// gait (the node after the last is the first with the sides swapped, so the right
    /// muscle's dynamics are evaluated on the left muscle's states there), which muscles
    /// that differ between the sides cannot follow without a jump in fibre length there.
    ///
    /// Why L0: L0 − SEEslack, the fibre's share of the path, is a small difference of two
    /// lengths that 5 % changes each move far: for the gastrocnemius (L0 ≈ 0.48 m,
    /// SEEslack 0.42 m, L_CE,opt 0.055 m) its SD is ~50 % of itself. Measured with both
    /// drawn (subject 9 of the independent draw, the reference's running solution moved
    /// onto it at the same tendon forces): gastrocnemius fibres at l̃ ≈ 0.27 instead of
    /// 1.05 and the tibialis anterior at its bound of 0.2, where the force–length factor
    /// is near zero; 19 of the 21 simulations of that draw that did not converge to a
    /// plausible gait were running.
    #[default]
    Mirrored,
    /// Every parameter of each of the 16 muscles drawn on its own, L0 and the moment arms
    /// included: the draw of the records made before [`MuscleDraw::Mirrored`] existed.
    Independent,
}

impl MuscleDraw {
    /// Whether this is [`MuscleDraw::Independent`].
    pub fn is_independent(&self) -> bool {
        *self == MuscleDraw::Independent
    }
}

impl Default for SubjectDistribution {
    fn default() -> Self {
        Self {
            subjects: 20,
            seed: 1,
            height_m: [1.76, 0.053],
            mass_kg: [73.5, 6.2],
            muscle_parameter_cv: 0.05,
            muscle_draw: MuscleDraw::Mirrored,
        }
    }
}

impl SubjectDistribution {
    /// Check the distribution.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), StudyError> {
        if self.subjects == 0 {
            return Err(StudyError::setting("subjects.subjects", "must be at least 1"));
        }
        for (name, [m, sd]) in [("height_m", self.height_m), ("mass_kg", self.mass_kg)] {
            if !(m.is_finite() && sd.is_finite() && m > 0.0 && sd >= 0.0 && sd < 0.25 * m) {
                return Err(StudyError::setting(
                    format!("subjects.{name}"),
                    format!("must be [mean > 0, 0 ≤ sd < mean/4], got [{m}, {sd}]"),
                ));
            }
        }
        if !(self.muscle_parameter_cv.is_finite() && (0.0..0.25).contains(&self.muscle_parameter_cv)) {
            return Err(StudyError::setting(
                "subjects.muscle_parameter_cv",
                format!("must be in [0, 0.25), got {}", self.muscle_parameter_cv),
            ));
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
    /// regularisations of the model, not muscle properties, and are kept. With
    /// [`MuscleDraw::Mirrored`] (the default) a left muscle gets its right twin's factors
    /// and L0 follows the drawn SEE slack and fibre lengths instead of its own factor.
    ///
    /// # Errors
    /// An invalid distribution, or a subject for which no valid set was found in 100 draws.
    pub fn draw(&self, nominal: &Gait2dParams) -> Result<Vec<Subject>, StudyError> {
        self.validate()?;
        let mut rng = NormalRng::new(self.seed);
        let cv = self.muscle_parameter_cv;
        (1..=self.subjects)
            .map(|id| {
                let height = self.height_m[0] + self.height_m[1] * rng.normal();
                let mass = self.mass_kg[0] + self.mass_kg[1] * rng.normal();
                let mirrored = self.muscle_draw == MuscleDraw::Mirrored;
                let scaled = nominal.scaled(height, mass).map_err(|e| StudyError::model(format!("subject {id}"), e))?;
                for _ in 0..100 {
                    let mut p = scaled.clone();
                    // each muscle's factors, in the order they are applied
                    let mut drawn: Vec<Vec<f64>> = Vec::with_capacity(p.muscles.len());
                    for i in 0..p.muscles.len() {
                        let partner = if mirrored { mirror_partner(&p.muscles, i) } else { None };
                        let factors = match partner {
                            Some(j) => drawn[j].clone(),
                            None => {
                                let count = 14 + joints_crossed(&p.muscles[i]);
                                (0..count).map(|_| 1.0 + cv * rng.normal()).collect()
                            }
                        };
                        let m = &mut p.muscles[i];
                        let mut next = factors.iter().copied();
                        let mut f = || next.next().unwrap_or(1.0);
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
                        // drawn in either case, so the independent draw's sequence is kept
                        let l0_factor = f();
                        m.l0 = if mirrored {
                            let nominal = &scaled.muscles[i];
                            h.see_slack + (nominal.l0 - nominal.hill.see_slack) * h.lceopt / nominal.hill.lceopt
                        } else {
                            m.l0 * l0_factor
                        };
                        for d in m.moment_arms.iter_mut().filter(|d| **d != 0.0) {
                            *d *= f();
                        }
                        drawn.push(factors);
                    }
                    let ok = p.validate().is_ok()
                        && p.muscles
                            .iter()
                            .all(|m| (0.0..1.0).contains(&m.hill.fast_twitch) && m.hill.tdeact >= m.hill.tact);
                    if ok {
                        return Ok(Subject { id, height_m: height, mass_kg: mass, params: p });
                    }
                }
                Err(StudyError::setting(
                    "subjects",
                    format!(
                        "give no valid muscle parameter set for subject {id} in 100 draws (lower muscle_parameter_cv)"
                    ),
                ))
            })
            .collect()
    }
}

/// The muscle before `i` in `muscles` that is `i`'s mirror image: the same name with the
/// side suffix `_l` swapped for `_r` (or the other way round) and as many joints crossed.
fn mirror_partner(muscles: &[models::muscle_table::PathMuscle], i: usize) -> Option<usize> {
    let name = &muscles[i].hill.name;
    let other = if let Some(stem) = name.strip_suffix("_l") {
        format!("{stem}_r")
    } else {
        format!("{}_l", name.strip_suffix("_r")?)
    };
    muscles[..i].iter().position(|m| m.hill.name == other && joints_crossed(m) == joints_crossed(&muscles[i]))
}

/// How many joints a muscle crosses (its non-zero moment arms, one factor each).
fn joints_crossed(m: &models::muscle_table::PathMuscle) -> usize {
    m.moment_arms.iter().filter(|d| **d != 0.0).count()
}

/// Write the subjects' body sizes and muscle parameters (`subjects.csv`,
/// `subject_muscles.csv`).
///
/// # Errors
/// A file that cannot be written.
pub fn write_subjects(dir: &Path, subjects: &[Subject]) -> Result<Vec<PathBuf>, StudyError> {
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
        // a muscle's parameters are the same on both sides, unless drawn independently
        for s in &a {
            let m = &s.params.muscles;
            for (r, l) in m[..8].iter().zip(&m[8..]) {
                assert_eq!(l.hill.name.strip_suffix("_l"), r.hill.name.strip_suffix("_r"));
                assert_eq!(
                    (l.hill.fmax, l.hill.see_slack, l.l0),
                    (r.hill.fmax, r.hill.see_slack, r.l0),
                    "{}",
                    l.hill.name
                );
                assert_eq!(l.moment_arms[3..], r.moment_arms[..3], "{}", l.hill.name);
            }
        }
        // the fibre's share of the path follows the drawn fibre and tendon lengths
        for (m, n) in a[0].params.muscles.iter().zip(&nominal.muscles) {
            let (share, nominal_share) =
                ((m.l0 - m.hill.see_slack) / m.hill.lceopt, (n.l0 - n.hill.see_slack) / n.hill.lceopt);
            assert!((share - nominal_share).abs() < 1e-12, "{}: {share} against {nominal_share}", m.hill.name);
        }
        let legacy = SubjectDistribution { muscle_draw: MuscleDraw::Independent, ..d.clone() };
        let independent = legacy.draw(&nominal).unwrap();
        let m = &independent[0].params.muscles;
        assert!(m[..8].iter().zip(&m[8..]).all(|(r, l)| r.hill.see_slack != l.hill.see_slack));
        assert!(m.iter().zip(&nominal.muscles).all(|(m, n)| m.l0 != n.l0));
        // only the new draw is written, so the settings files of older folders still match
        assert_eq!(serde_json::to_value(&d).unwrap()["muscle_draw"], "mirrored");
        assert!(serde_json::to_value(&legacy).unwrap().get("muscle_draw").is_none());
        let bad = SubjectDistribution { muscle_parameter_cv: -0.1, ..Default::default() };
        assert!(bad.draw(&nominal).unwrap_err().to_string().contains("muscle_parameter_cv"));
    }
}
