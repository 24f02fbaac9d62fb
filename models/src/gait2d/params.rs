//! gait2d's parameters: segments, contact, passive joints and muscles, read from
//! `data/gait2d_parameters.toml` and `data/gait2d_muscles.csv` and checked on load.

use crate::muscle_table::{parse_muscle_csv, PathMuscle};
use crate::ModelError;
use ad::Scalar;

/// Mass, inertia and geometry of a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Mass \[kg\].
    pub mass: f64,
    /// Inertia about the centre of mass [kg m²].
    pub inertia: f64,
    /// Centre of mass in the segment frame \[m\].
    pub com: [f64; 2],
    /// Joint-to-joint length (trunk: hip to shoulder; foot: heel to toe) \[m\].
    pub length: f64,
}

/// The two-point contact model (`gait2d.md` §6.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Stiffness k [N/m].
    pub stiffness: f64,
    /// Damping b [s/m] (F_y = k d (1 − b ẏ)).
    pub damping: f64,
    /// Smoothing width y₀ of the penetration \[m\].
    pub y0: f64,
    /// Friction coefficient μ.
    pub friction: f64,
    /// Friction smoothing velocity v₀ [m/s].
    pub v0: f64,
    /// Weak bidirectional linear stiffness [N/m].
    pub linear: f64,
    /// Belt velocity along +x [m/s] (0 for overground).
    pub belt_speed: f64,
}

impl Contact {
    /// Ground reaction force (F_x, F_y) on a point at height y with velocity (ẋ, ẏ).
    pub fn force<D: Scalar>(&self, y: D, xd: D, yd: D) -> [D; 2] {
        let d = ((y * y + self.y0 * self.y0).sqrt() - y) * 0.5;
        let fy = d * self.stiffness * (-(yd * self.damping) + 1.0) - y * self.linear;
        let vx = xd - self.belt_speed;
        let fx = -(fy * self.friction * vx / (vx * vx + self.v0 * self.v0).sqrt());
        [fx, fy]
    }
}

/// Passive moment of one joint (`gait2d.md` §7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassiveJoint {
    /// Range of motion \[rad\].
    pub min: f64,
    /// Range of motion \[rad\].
    pub max: f64,
    /// Stiffness outside the range [N m/rad].
    pub k_outside: f64,
    /// Transition width φ_d \[rad\].
    pub transition: f64,
    /// Damping [N m s/rad].
    pub damping: f64,
    /// Linear stiffness K₁ [N m/rad] about `setpoint`.
    pub k_linear: f64,
    /// Set point of the linear spring \[rad\].
    pub setpoint: f64,
}

impl PassiveJoint {
    /// M = −K₂[f⁺(φ − φ_max) − f⁺(φ_min − φ)] − B φ̇ − K₁(φ − φ₀), f⁺(x) = ½(x + √(x² + φ_d²)).
    pub fn moment<D: Scalar>(&self, phi: D, phid: D) -> D {
        let fp = |x: D| (x + (x * x + self.transition * self.transition).sqrt()) * 0.5;
        -((fp(phi - self.max) - fp(-phi + self.min)) * self.k_outside)
            - phid * self.damping
            - (phi - self.setpoint) * self.k_linear
    }
}

/// All gait2d parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Gait2dParams {
    /// Trunk (head, arms, trunk).
    pub trunk: Segment,
    /// Thigh (each side).
    pub thigh: Segment,
    /// Shank.
    pub shank: Segment,
    /// Foot (`length` = foot length).
    pub foot: Segment,
    /// Contact points in the foot frame: heel x, toe x, common y \[m\].
    pub contact_points: [f64; 3],
    /// Contact model.
    pub contact: Contact,
    /// Passive joints hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l.
    pub passive: [PassiveJoint; 6],
    /// The 16 muscles (0–7 right, 8–15 left).
    pub muscles: Vec<PathMuscle>,
    /// Gravity [m/s²].
    pub gravity: f64,
    /// Body height and mass the segments were made for [m, kg].
    pub body: (f64, f64),
}

/// The value at a dotted path of a TOML document, or an error naming the file and path.
fn toml_get<'a>(v: &'a toml::Value, path: &[&str], file: &str) -> Result<&'a toml::Value, ModelError> {
    path.iter().try_fold(v, |cur, p| {
        cur.get(p).ok_or_else(|| ModelError::Parameter {
            owner: file.into(),
            field: path.join("."),
            reason: "missing".into(),
        })
    })
}

fn as_number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

fn toml_f(v: &toml::Value, path: &[&str], file: &str) -> Result<f64, ModelError> {
    let cur = toml_get(v, path, file)?;
    as_number(cur).ok_or_else(|| ModelError::Parameter {
        owner: file.into(),
        field: path.join("."),
        reason: format!("`{cur}` is not a number"),
    })
}

fn toml_arr(v: &toml::Value, path: &[&str], file: &str) -> Result<Vec<f64>, ModelError> {
    let bad = |reason: &str| ModelError::Parameter { owner: file.into(), field: path.join("."), reason: reason.into() };
    let a = toml_get(v, path, file)?.as_array().ok_or_else(|| bad("not an array"))?;
    a.iter().map(as_number).collect::<Option<Vec<f64>>>().ok_or_else(|| bad("not an array of numbers"))
}

impl Gait2dParams {
    /// The recommended parameter set shipped with this crate (75 kg, 1.8 m).
    pub fn recommended() -> Self {
        Self::from_toml_and_csv(
            include_str!("../../../data/gait2d_parameters.toml"),
            include_str!("../../../data/gait2d_muscles.csv"),
            "data/gait2d_parameters.toml",
        )
        .expect("the shipped gait2d parameters are valid (tested)")
    }

    /// Parse the parameter TOML (segments, contact, passive joints: `[… .recommended]`
    /// sections) and the muscle table CSV.
    ///
    /// # Errors
    /// A missing or non-numeric field, or a physically impossible value, naming the file
    /// and the field.
    pub fn from_toml_and_csv(toml_text: &str, muscle_csv: &str, file: &str) -> Result<Self, ModelError> {
        let v: toml::Value = toml_text
            .parse()
            .map_err(|e: toml::de::Error| ModelError::File { path: file.into(), reason: e.to_string() })?;
        let seg = |name: &str| -> Result<Segment, ModelError> {
            Ok(Segment {
                mass: toml_f(&v, &["segments", name, "mass_kg"], file)?,
                inertia: toml_f(&v, &["segments", name, "inertia_about_com_kg_m2"], file)?,
                com: [
                    toml_f(&v, &["segments", name, "com_x_m"], file)?,
                    toml_f(&v, &["segments", name, "com_y_m"], file)?,
                ],
                length: toml_f(&v, &["segments", name, "length_m"], file)?,
            })
        };
        let c = &["contact", "recommended"];
        let cf = |k: &str| toml_f(&v, &[c[0], c[1], k], file);
        let contact = Contact {
            stiffness: cf("stiffness_N_per_m")?,
            damping: cf("damping_s_per_m")?,
            y0: cf("transition_y0_m")?,
            friction: cf("friction_coefficient")?,
            v0: cf("friction_v0_m_per_s")?,
            linear: cf("bidirectional_linear_N_per_m")?,
            belt_speed: 0.0,
        };
        let pj = |k: &str| toml_arr(&v, &["passive_joints", "recommended", k], file);
        let (mn, mx, k2, tr, b, k1, sp) = (
            pj("min_angle_deg")?,
            pj("max_angle_deg")?,
            pj("k_outside_rom_Nm_per_rad")?,
            pj("transition_deg")?,
            pj("damping_Nms_per_rad")?,
            pj("k_linear_Nm_per_rad")?,
            pj("linear_setpoint_deg")?,
        );
        for (name, a) in [
            ("min_angle_deg", &mn),
            ("max_angle_deg", &mx),
            ("k_outside_rom_Nm_per_rad", &k2),
            ("transition_deg", &tr),
            ("damping_Nms_per_rad", &b),
        ] {
            if a.len() != 6 {
                return Err(ModelError::Parameter {
                    owner: file.into(),
                    field: format!("passive_joints.recommended.{name}"),
                    reason: format!("needs 6 values, has {}", a.len()),
                });
            }
        }
        let rad = std::f64::consts::PI / 180.0;
        let passive = std::array::from_fn(|i| PassiveJoint {
            min: mn[i] * rad,
            max: mx[i] * rad,
            k_outside: k2[i],
            transition: tr[i] * rad,
            damping: b[i],
            k_linear: k1.get(i).copied().unwrap_or(0.0),
            setpoint: sp.get(i).copied().unwrap_or(0.0) * rad,
        });
        let p = Self {
            trunk: seg("trunk")?,
            thigh: seg("thigh")?,
            shank: seg("shank")?,
            foot: seg("foot")?,
            contact_points: [
                toml_f(&v, &["contact_points", "heel_x_m"], file)?,
                toml_f(&v, &["contact_points", "toe_x_m"], file)?,
                toml_f(&v, &["contact_points", "y_m"], file)?,
            ],
            contact,
            passive,
            muscles: parse_muscle_csv(muscle_csv, &format!("the muscle table of {file}"))?,
            gravity: toml_f(&v, &["model", "gravity_m_s2"], file)?,
            body: (toml_f(&v, &["body", "height_m"], file)?, toml_f(&v, &["body", "mass_kg"], file)?),
        };
        p.validate()?;
        Ok(p)
    }

    /// Segments, inertias and contact points of a subject of `height` \[m\] and `mass` \[kg\]
    /// by Winter's (2005) rules (`gait2d.md` §3); muscles and the rest unchanged.
    ///
    /// # Errors
    /// A non-positive height or mass.
    pub fn scaled(&self, height: f64, mass: f64) -> Result<Self, ModelError> {
        crate::require_positive("subject", "height_m", height)?;
        crate::require_positive("subject", "mass_kg", mass)?;
        let (h, m) = (height, mass);
        let lt = 0.28 * h;
        let lth = 0.245 * h;
        let lsh = 0.246 * h;
        let lf = 0.152 * h;
        let ha = 0.039 * h;
        let hx = 6.0 / 180.0 * h;
        let seg = |frac: f64, len: f64, com: [f64; 2], k: f64, klen: f64| Segment {
            mass: frac * m,
            inertia: frac * m * (k * klen).powi(2),
            com,
            length: len,
        };
        let mut p = self.clone();
        p.trunk = seg(0.678, lt, [0.0, 0.626 * lt], 0.496, lt);
        p.thigh = seg(0.100, lth, [0.0, -0.433 * lth], 0.323, lth);
        p.shank = seg(0.0465, lsh, [0.0, -0.433 * lsh], 0.302, lsh);
        p.foot = seg(0.0145, lf, [0.5 * lf - hx, -0.5 * ha], 0.475, lf);
        p.contact_points = [-hx, lf - hx - 0.05, -ha];
        p.body = (h, m);
        p.validate()?;
        Ok(p)
    }

    /// The parameter set `t` of the way from `self` (`t = 0`) to `other` (`t = 1`): every
    /// number linearly interpolated. A subject continuation solves a virtual subject from
    /// a solution of the reference subject through such intermediate subjects, each close
    /// to the one before (the correlation study).
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for `t` outside [0, 1], for sets whose muscles differ in
    /// number, name or which joints they cross, and for an interpolated set that is not
    /// valid.
    pub fn interpolated(&self, other: &Self, t: f64) -> Result<Self, ModelError> {
        let bad = |field: &str, reason: String| ModelError::Parameter {
            owner: "interpolated gait2d".into(),
            field: field.into(),
            reason,
        };
        if !(0.0..=1.0).contains(&t) {
            return Err(bad("t", format!("must be in [0, 1], got {t}")));
        }
        if self.muscles.len() != other.muscles.len() {
            return Err(bad("muscles", format!("{} muscles against {}", self.muscles.len(), other.muscles.len())));
        }
        let mix = |a: f64, b: f64| (1.0 - t) * a + t * b;
        let segment = |a: &Segment, b: &Segment| Segment {
            mass: mix(a.mass, b.mass),
            inertia: mix(a.inertia, b.inertia),
            com: [mix(a.com[0], b.com[0]), mix(a.com[1], b.com[1])],
            length: mix(a.length, b.length),
        };
        let (c, d) = (&self.contact, &other.contact);
        let contact = Contact {
            stiffness: mix(c.stiffness, d.stiffness),
            damping: mix(c.damping, d.damping),
            y0: mix(c.y0, d.y0),
            friction: mix(c.friction, d.friction),
            v0: mix(c.v0, d.v0),
            linear: mix(c.linear, d.linear),
            belt_speed: mix(c.belt_speed, d.belt_speed),
        };
        let passive = std::array::from_fn(|i| {
            let (a, b) = (&self.passive[i], &other.passive[i]);
            PassiveJoint {
                min: mix(a.min, b.min),
                max: mix(a.max, b.max),
                k_outside: mix(a.k_outside, b.k_outside),
                transition: mix(a.transition, b.transition),
                damping: mix(a.damping, b.damping),
                k_linear: mix(a.k_linear, b.k_linear),
                setpoint: mix(a.setpoint, b.setpoint),
            }
        });
        let mut muscles = Vec::with_capacity(self.muscles.len());
        for (a, b) in self.muscles.iter().zip(&other.muscles) {
            let (ha, hb) = (&a.hill, &b.hill);
            let crossed = |m: &PathMuscle| m.moment_arms.iter().map(|d| *d != 0.0).collect::<Vec<_>>();
            if ha.name != hb.name || crossed(a) != crossed(b) {
                return Err(bad(
                    &format!("muscles.{}", ha.name),
                    format!("is not the same muscle as {} (name or joints crossed differ)", hb.name),
                ));
            }
            let hill = crate::muscle::HillMuscle {
                name: ha.name.clone(),
                fmax: mix(ha.fmax, hb.fmax),
                lceopt: mix(ha.lceopt, hb.lceopt),
                width: mix(ha.width, hb.width),
                pee_slack: mix(ha.pee_slack, hb.pee_slack),
                see_slack: mix(ha.see_slack, hb.see_slack),
                kpee: mix(ha.kpee, hb.kpee),
                umax: mix(ha.umax, hb.umax),
                vmax: mix(ha.vmax, hb.vmax),
                tact: mix(ha.tact, hb.tact),
                tdeact: mix(ha.tdeact, hb.tdeact),
                gmax: mix(ha.gmax, hb.gmax),
                arel: mix(ha.arel, hb.arel),
                pee_linear: mix(ha.pee_linear, hb.pee_linear),
                see_linear: mix(ha.see_linear, hb.see_linear),
                damping: mix(ha.damping, hb.damping),
                fast_twitch: mix(ha.fast_twitch, hb.fast_twitch),
                mass: mix(ha.mass, hb.mass),
            };
            let moment_arms = a.moment_arms.iter().zip(&b.moment_arms).map(|(x, y)| mix(*x, *y)).collect();
            muscles.push(PathMuscle { hill, l0: mix(a.l0, b.l0), moment_arms });
        }
        let p = Self {
            trunk: segment(&self.trunk, &other.trunk),
            thigh: segment(&self.thigh, &other.thigh),
            shank: segment(&self.shank, &other.shank),
            foot: segment(&self.foot, &other.foot),
            contact_points: std::array::from_fn(|i| mix(self.contact_points[i], other.contact_points[i])),
            contact,
            passive,
            muscles,
            gravity: mix(self.gravity, other.gravity),
            body: (mix(self.body.0, other.body.0), mix(self.body.1, other.body.1)),
        };
        p.validate()?;
        Ok(p)
    }

    /// Check every parameter.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] naming the segment, joint or muscle and the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, s) in [("trunk", &self.trunk), ("thigh", &self.thigh), ("shank", &self.shank), ("foot", &self.foot)]
        {
            crate::require_positive(&format!("segment {name}"), "mass_kg", s.mass)?;
            crate::require_positive(&format!("segment {name}"), "inertia_about_com_kg_m2", s.inertia)?;
            crate::require_positive(&format!("segment {name}"), "length_m", s.length)?;
        }
        if self.muscles.len() != 16 {
            return Err(ModelError::Parameter {
                owner: "gait2d".into(),
                field: "muscles".into(),
                reason: format!("needs 16 muscles, has {}", self.muscles.len()),
            });
        }
        for m in &self.muscles {
            m.hill.validate()?;
            if m.moment_arms.len() != 6 {
                return Err(ModelError::Parameter {
                    owner: m.hill.name.clone(),
                    field: "moment arms".into(),
                    reason: format!("needs 6, has {}", m.moment_arms.len()),
                });
            }
        }
        crate::require_positive("contact", "stiffness_N_per_m", self.contact.stiffness)?;
        crate::require_positive("contact", "transition_y0_m", self.contact.y0)?;
        crate::require_positive("contact", "friction_v0_m_per_s", self.contact.v0)?;
        for (i, j) in self.passive.iter().enumerate() {
            if j.min.is_nan() || j.max.is_nan() || j.min >= j.max {
                return Err(ModelError::Parameter {
                    owner: format!("passive joint {i}"),
                    field: "min/max angle".into(),
                    reason: format!("min {} ≥ max {}", j.min, j.max),
                });
            }
            crate::require_positive(&format!("passive joint {i}"), "transition_deg", j.transition)?;
        }
        crate::require_positive("gait2d", "gravity_m_s2", self.gravity)?;
        Ok(())
    }
}
