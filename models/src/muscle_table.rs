//! Loading a muscle table (the CSV layout of `data/gait2d_muscles.csv`): one row per
//! muscle, one named column per parameter. Every value is validated; an error names the
//! file, the muscle and the field.

use crate::muscle::HillMuscle;
use crate::ModelError;

/// A muscle of a model with constant moment arms: the Hill muscle plus its path,
/// L_mt = L0 − Σ_k d_k φ_k over the model's joints.
#[derive(Clone, Debug, PartialEq)]
pub struct PathMuscle {
    /// The muscle.
    pub hill: HillMuscle,
    /// Muscle–tendon length with all joint angles zero \[m\].
    pub l0: f64,
    /// Moment arms \[m\] about each joint of the model (positive: the muscle force produces
    /// a counter-clockwise moment on the distal segment).
    pub moment_arms: Vec<f64>,
}

impl PathMuscle {
    /// Muscle–tendon length L0 − Σ_k d_k φ_k \[m\] at the joint angles `angles` \[rad\] (one
    /// per joint of the model, in the order of the moment arms); for tables and guesses, the
    /// NLP's own residuals compute it in their generic scalar. Joints beyond the shorter
    /// of `angles` and the moment arms are left out.
    pub fn length(&self, angles: &[f64]) -> f64 {
        self.moment_arms.iter().zip(angles).fold(self.l0, |l, (d, phi)| l - d * phi)
    }
}

/// Columns every muscle row must have, besides `name` and the moment arms.
const REQUIRED: [&str; 16] = [
    "Fmax_N",
    "Lceopt_m",
    "width",
    "PEEslack",
    "SEEslack_m",
    "L0_m",
    "kPEE",
    "umax",
    "Vmax_Lceopt_per_s",
    "Tact_s",
    "Tdeact_s",
    "Gmax",
    "Arel",
    "fast_twitch_fraction",
    "mass_kg",
    "name",
];

/// Common values not in the table (gait2d's C code): linear PEE and SEE stiffness
/// 0.01 F_max/m, CE damping 0.001 F_max per L_CE,opt/s.
pub const PEE_LINEAR: f64 = 0.01;
/// See [`PEE_LINEAR`].
pub const SEE_LINEAR: f64 = 0.01;
/// See [`PEE_LINEAR`].
pub const CE_DAMPING: f64 = 0.001;

/// Parse a muscle table. Moment-arm columns are those whose names start with `d_`, in
/// file order (`d_hip_r_m, d_knee_r_m, …`); `source` names the text in error messages.
///
/// # Errors
/// [`ModelError::File`] for a malformed row or missing column, [`ModelError::Parameter`]
/// for a value that is not a number or physically impossible.
pub fn parse_muscle_csv(text: &str, source: &str) -> Result<Vec<PathMuscle>, ModelError> {
    let file_err = |reason: String| ModelError::File { path: source.to_string(), reason };
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines.next().ok_or_else(|| file_err("empty file: no header row".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    for req in REQUIRED {
        if !cols.contains(&req) {
            return Err(file_err(format!("missing column `{req}`")));
        }
    }
    let arm_cols: Vec<usize> = (0..cols.len()).filter(|&i| cols[i].starts_with("d_")).collect();
    let mut muscles = Vec::new();
    for (lineno, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != cols.len() {
            return Err(file_err(format!(
                "line {}: {} fields, the header has {}",
                lineno + 1,
                cells.len(),
                cols.len()
            )));
        }
        let name = cells[cols.iter().position(|c| *c == "name").unwrap_or(0)].to_string();
        let owner = format!("muscle `{name}` ({source}, line {})", lineno + 1);
        let get = |field: &str| -> Result<f64, ModelError> {
            let i = cols.iter().position(|c| *c == field).expect("required column checked above");
            cells[i].parse::<f64>().map_err(|_| ModelError::Parameter {
                owner: owner.clone(),
                field: field.into(),
                reason: format!("`{}` is not a number", cells[i]),
            })
        };
        let hill = HillMuscle {
            name: name.clone(),
            fmax: get("Fmax_N")?,
            lceopt: get("Lceopt_m")?,
            width: get("width")?,
            pee_slack: get("PEEslack")?,
            see_slack: get("SEEslack_m")?,
            kpee: get("kPEE")?,
            umax: get("umax")?,
            vmax: get("Vmax_Lceopt_per_s")?,
            tact: get("Tact_s")?,
            tdeact: get("Tdeact_s")?,
            gmax: get("Gmax")?,
            arel: get("Arel")?,
            pee_linear: PEE_LINEAR,
            see_linear: SEE_LINEAR,
            damping: CE_DAMPING,
            fast_twitch: get("fast_twitch_fraction")?,
            mass: get("mass_kg")?,
        };
        hill.validate().map_err(|e| match e {
            ModelError::Parameter { field, reason, .. } => {
                ModelError::Parameter { owner: owner.clone(), field, reason }
            }
            other => other,
        })?;
        let l0 = crate::require_positive(&owner, "L0_m", get("L0_m")?)?;
        let moment_arms = arm_cols
            .iter()
            .map(|&i| {
                let v: f64 = cells[i].parse().map_err(|_| ModelError::Parameter {
                    owner: owner.clone(),
                    field: cols[i].into(),
                    reason: format!("`{}` is not a number", cells[i]),
                })?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(ModelError::Parameter {
                        owner: owner.clone(),
                        field: cols[i].into(),
                        reason: "must be finite".into(),
                    })
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        muscles.push(PathMuscle { hill, l0, moment_arms });
    }
    if muscles.is_empty() {
        return Err(file_err("no muscle rows".into()));
    }
    Ok(muscles)
}

/// Read and parse a muscle table file.
///
/// # Errors
/// As [`parse_muscle_csv`], plus [`ModelError::File`] if the file cannot be read.
pub fn load_muscle_csv(path: &std::path::Path) -> Result<Vec<PathMuscle>, ModelError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ModelError::File { path: path.display().to_string(), reason: e.to_string() })?;
    parse_muscle_csv(&text, &path.display().to_string())
}

/// The gait2d muscle table shipped with this crate (16 muscles, `data/gait2d_muscles.csv`).
pub fn gait2d_muscles() -> Vec<PathMuscle> {
    parse_muscle_csv(include_str!("../../data/gait2d_muscles.csv"), "data/gait2d_muscles.csv")
        .expect("the shipped muscle table is valid (tested)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_table_loads() {
        let m = gait2d_muscles();
        assert_eq!(m.len(), 16);
        assert_eq!(m[0].hill.name, "iliopsoas_r");
        assert_eq!(m[0].moment_arms.len(), 6);
        assert_eq!(m[3].moment_arms[..2], [0.034, 0.05]);
    }

    /// The path length is L0 − Σ d·φ, and moving a fibre onto a muscle with other
    /// parameters keeps its tendon force in units of F_max (identity for the same muscle).
    #[test]
    fn path_length_and_fibre_length_at_the_same_tendon_strain() {
        let m = &gait2d_muscles()[5]; // gastrocnemius_r: knee and ankle
        let angles = [0.3, -0.4, 0.2, 0.0, 0.0, 0.0];
        let expected = m.l0 - m.moment_arms.iter().zip(&angles).map(|(d, q)| d * q).sum::<f64>();
        assert!((m.length(&angles) - expected).abs() < 1e-15);
        assert_ne!(m.length(&angles), m.l0);
        let lmt = m.length(&angles);
        let taut = (lmt - m.hill.see_slack * (1.0 + 0.5 * m.hill.umax)) / m.hill.lceopt;
        assert!((m.hill.fibre_length_for_same_tendon_strain(lmt, &m.hill, lmt, taut) - taut).abs() < 1e-12);
        let mut other = m.clone();
        other.hill.see_slack *= 1.05;
        other.hill.lceopt *= 0.96;
        other.hill.umax *= 1.03;
        other.l0 *= 1.02;
        let lmt_other = other.length(&angles);
        let lce = other.hill.fibre_length_for_same_tendon_strain(lmt_other, &m.hill, lmt, taut);
        let (f, f_other) = (m.hill.see_force(lmt, taut), other.hill.see_force(lmt_other, lce));
        assert!(f > 0.1 && (f_other - f).abs() < 1e-3 * f, "{f_other} against {f}");
        // keeping l̃ instead would change the force by more than half
        let kept = other.hill.see_force(lmt_other, taut);
        assert!((kept - f).abs() > 0.5 * f, "{kept} against {f}");
    }

    #[test]
    fn bad_values_name_muscle_and_field() {
        let text = include_str!("../../data/gait2d_muscles.csv");
        let bad = text.replacen("iliopsoas_r,1500.0,0.102", "iliopsoas_r,1500.0,0.0", 1);
        let e = parse_muscle_csv(&bad, "t.csv").unwrap_err().to_string();
        assert!(e.contains("iliopsoas_r") && e.contains("Lceopt_m"), "{e}");
        let bad = text.replacen("iliopsoas_r,1500.0", "iliopsoas_r,-3", 1);
        let e = parse_muscle_csv(&bad, "t.csv").unwrap_err().to_string();
        assert!(e.contains("Fmax_N") && e.contains("positive"), "{e}");
        let bad = text.replacen("iliopsoas_r,1500.0", "iliopsoas_r,abc", 1);
        assert!(parse_muscle_csv(&bad, "t.csv").unwrap_err().to_string().contains("not a number"));
        let bad = text.replacen(",mass_kg", ",massX", 1);
        assert!(parse_muscle_csv(&bad, "t.csv").unwrap_err().to_string().contains("missing column `mass_kg`"));
        let bad = format!("{text}99,extra,1\n");
        assert!(parse_muscle_csv(&bad, "t.csv").unwrap_err().to_string().contains("fields"));
    }
}
