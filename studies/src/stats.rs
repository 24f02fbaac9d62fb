//! Statistics of the correlation study: the repeated-measures correlation of Bakdash &
//! Marusich (2017), with the Student-t and Fisher-z machinery it needs.
//!
//! rm-corr is the correlation of x and y after removing each subject's mean from both
//! (an ANCOVA with subject as a factor and one common slope): with x̃, ỹ the within-subject
//! deviations, r = Σx̃ỹ / √(Σx̃²·Σỹ²), slope = Σx̃ỹ / Σx̃², df = N − k − 1 for N observations
//! of k subjects, p from t = r·√(df / (1 − r²)), and the 95 % interval from Fisher's z with
//! standard error 1/√(df − 1), as the rmcorr package computes it.

use crate::error::StudyError;
use std::collections::BTreeMap;

/// The result of a repeated-measures correlation.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RmCorr {
    /// Correlation coefficient r_rm.
    pub r: f64,
    /// Degrees of freedom N − k − 1.
    pub dof: usize,
    /// Two-sided p value of r ≠ 0.
    pub p: f64,
    /// 95 % confidence interval of r.
    pub ci95: [f64; 2],
    /// Common within-subject slope of y on x.
    pub slope: f64,
    /// Observations and subjects used.
    pub observations: usize,
    /// Subjects.
    pub subjects: usize,
}

fn statistics(function: &'static str, reason: String) -> StudyError {
    StudyError::Statistics { function, reason }
}

/// Repeated-measures correlation of `y` on `x`, observations grouped by `subject`.
///
/// # Errors
/// Unequal lengths, a non-finite value (with its index), a subject with fewer than two
/// observations (named), data without within-subject variation, or too few observations
/// for the interval (df < 2).
pub fn rm_corr<S: Ord + Clone + std::fmt::Debug>(subject: &[S], x: &[f64], y: &[f64]) -> Result<RmCorr, StudyError> {
    if subject.len() != x.len() || x.len() != y.len() {
        return Err(statistics(
            "rm_corr",
            format!("{} subjects, {} x and {} y values; they must be equal", subject.len(), x.len(), y.len()),
        ));
    }
    if let Some(i) = (0..x.len()).find(|&i| !x[i].is_finite() || !y[i].is_finite()) {
        return Err(statistics("rm_corr", format!("observation {i} is not finite (x = {}, y = {})", x[i], y[i])));
    }
    let mut groups: BTreeMap<S, Vec<usize>> = BTreeMap::new();
    for (i, s) in subject.iter().enumerate() {
        groups.entry(s.clone()).or_default().push(i);
    }
    if let Some((s, _)) = groups.iter().find(|(_, g)| g.len() < 2) {
        return Err(statistics("rm_corr", format!("subject {s:?} has fewer than two observations")));
    }
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for g in groups.values() {
        let mx = g.iter().map(|&i| x[i]).sum::<f64>() / g.len() as f64;
        let my = g.iter().map(|&i| y[i]).sum::<f64>() / g.len() as f64;
        for &i in g {
            let (dx, dy) = (x[i] - mx, y[i] - my);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return Err(statistics(
            "rm_corr",
            format!("no within-subject variation in {} (constant data)", if sxx <= 0.0 { "x" } else { "y" }),
        ));
    }
    let n = x.len();
    let k = groups.len();
    if n < k + 3 {
        return Err(statistics(
            "rm_corr",
            format!("{n} observations of {k} subjects leave df = {} < 2", n as i64 - k as i64 - 1),
        ));
    }
    let dof = n - k - 1;
    let r = (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0);
    let p = if r.abs() >= 1.0 {
        0.0
    } else {
        let t = r * (dof as f64 / (1.0 - r * r)).sqrt();
        student_t_two_sided(t, dof as f64)
    };
    let z = r.clamp(-1.0 + 1e-15, 1.0 - 1e-15).atanh();
    let half = 1.959_963_984_540_054 / ((dof - 1) as f64).sqrt();
    Ok(RmCorr {
        r,
        dof,
        p,
        ci95: [(z - half).tanh(), (z + half).tanh()],
        slope: sxy / sxx,
        observations: n,
        subjects: k,
    })
}

/// Two-sided tail probability P(|T| ≥ |t|) of Student's t with `df` degrees of freedom:
/// I_{df/(df+t²)}(df/2, 1/2).
pub fn student_t_two_sided(t: f64, df: f64) -> f64 {
    regularized_incomplete_beta(df / (df + t * t), 0.5 * df, 0.5)
}

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, nine coefficients; ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// I_x(a, b), the regularised incomplete beta function, by its continued fraction
/// (modified Lentz), using the symmetry I_x(a, b) = 1 − I_{1−x}(b, a) where it converges
/// faster.
pub fn regularized_incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - regularized_incomplete_beta(1.0 - x, b, a);
    }
    let tiny = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - (a + b) * x / (a + 1.0);
    d = if d.abs() < tiny { tiny } else { d };
    d = 1.0 / d;
    let mut f = d;
    for m in 1..500 {
        let m = m as f64;
        // even step
        let num = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
        d = 1.0 + num * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + num / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        f *= d * c;
        // odd step
        let num = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
        d = 1.0 + num * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + num / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        let delta = d * c;
        f *= delta;
        if (delta - 1.0).abs() < 1e-15 {
            break;
        }
    }
    ln_front.exp() * f / a
}

/// Root mean square of the differences a − b.
///
/// # Errors
/// Unequal lengths, no values, or a non-finite value.
pub fn rms_difference(a: &[f64], b: &[f64]) -> Result<f64, StudyError> {
    if a.len() != b.len() || a.is_empty() {
        return Err(statistics("rms_difference", format!("{} and {} values", a.len(), b.len())));
    }
    if let Some(i) = (0..a.len()).find(|&i| !a[i].is_finite() || !b[i].is_finite()) {
        return Err(statistics("rms_difference", format!("value {i} is not finite")));
    }
    Ok((a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bland() -> (Vec<u32>, Vec<f64>, Vec<f64>) {
        let text = include_str!("../../data/bland1995_rm_corr.csv");
        let (mut s, mut x, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
            let v: Vec<&str> = line.split(',').collect();
            s.push(v[0].trim().parse().unwrap());
            x.push(v[1].trim().parse().unwrap());
            y.push(v[2].trim().parse().unwrap());
        }
        (s, x, y)
    }

    /// The published example: r = −0.507, df = 38, p = 0.000847, 95 % CI [−0.71, −0.23].
    #[test]
    fn reproduces_bland_altman_1995() {
        let (s, x, y) = bland();
        let r = rm_corr(&s, &x, &y).unwrap();
        eprintln!("Bland & Altman 1995: {r:?}");
        assert_eq!((r.observations, r.subjects, r.dof), (47, 8, 38));
        assert!((r.r - (-0.507)).abs() < 5e-4, "r = {}", r.r);
        assert!((r.p - 0.000847).abs() < 5e-6, "p = {}", r.p);
        assert!((r.ci95[0] - (-0.71)).abs() < 5e-3 && (r.ci95[1] - (-0.23)).abs() < 5e-3, "{:?}", r.ci95);
        // swapping x and y keeps r and p
        let q = rm_corr(&s, &y, &x).unwrap();
        assert!((q.r - r.r).abs() < 1e-12 && (q.p - r.p).abs() < 1e-12);
    }

    #[test]
    fn t_distribution_matches_known_values() {
        // P(|T| > 2.0) with 10 df = 0.07338803; with 1 df (Cauchy) = 1 − 2 atan(2)/π
        assert!((student_t_two_sided(2.0, 10.0) - 0.073_388_03).abs() < 1e-8);
        let cauchy = 1.0 - 2.0 * 2.0f64.atan() / std::f64::consts::PI;
        assert!((student_t_two_sided(2.0, 1.0) - cauchy).abs() < 1e-12);
        assert!((student_t_two_sided(0.0, 5.0) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let (s, x, mut y) = bland();
        let e = rm_corr(&s[..46], &x, &y).unwrap_err().to_string();
        assert!(e.contains("equal"), "{e}");
        y[3] = f64::NAN;
        assert!(rm_corr(&s, &x, &y).unwrap_err().to_string().contains("observation 3"));
        let e = rm_corr(&[1, 1, 2], &[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]).unwrap_err().to_string();
        assert!(e.contains("subject 2") && e.contains("fewer than two"), "{e}");
        let e = rm_corr(&[1, 1, 2, 2, 3, 3], &[1.0; 6], &[1.0, 2.0, 3.0, 1.0, 2.0, 5.0]).unwrap_err().to_string();
        assert!(e.contains("constant"), "{e}");
        assert!(rms_difference(&[1.0], &[f64::NAN]).is_err());
        assert!((rms_difference(&[1.0, 3.0], &[2.0, 1.0]).unwrap() - 2.5f64.sqrt()).abs() < 1e-15);
    }
}
