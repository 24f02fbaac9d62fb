//! Central finite-difference checks of Jacobians, Hessians and sparsity patterns.
//!
//! The checks are independent of automatic differentiation: they evaluate the function
//! in `f64` only. First derivatives use the central difference with step
//! h_j = `rel_step`·max(1, |x_j|) (default ε^(1/3) ≈ 6e-6, truncation and rounding error
//! both ~1e-10 relative); second derivatives use the four-point central formula with
//! ε^(1/4)-sized steps (~1e-7 relative).

use crate::{Evaluator, Pattern};

/// Step sizes and tolerances of a finite-difference check.
#[derive(Clone, Copy, Debug)]
pub struct FdOptions {
    /// Relative step for first derivatives.
    pub rel_step: f64,
    /// Relative step for second derivatives.
    pub rel_step2: f64,
    /// Relative tolerance of a comparison.
    pub rtol: f64,
    /// Absolute tolerance of a comparison.
    pub atol: f64,
}

impl Default for FdOptions {
    fn default() -> Self {
        Self { rel_step: f64::EPSILON.cbrt(), rel_step2: f64::EPSILON.powf(0.25), rtol: 1e-6, atol: 1e-8 }
    }
}

/// Result of comparing a derivative matrix with its finite-difference estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckReport {
    /// What was checked (for messages).
    pub what: String,
    /// Largest absolute difference.
    pub max_abs: f64,
    /// Largest difference relative to max(|derivative|, |estimate|, 1).
    pub max_rel: f64,
    /// The entry (row, column) with the largest tolerance-scaled error, and its two values
    /// (derivative, finite-difference estimate).
    pub worst: Option<(usize, usize, f64, f64)>,
    /// Whether every entry satisfied |d − fd| ≤ atol + rtol·max(|d|, |fd|).
    pub ok: bool,
}

impl CheckReport {
    /// Panic with a readable message unless the check passed (for tests).
    pub fn assert_ok(&self) {
        assert!(self.ok, "{self}");
    }
}

impl std::fmt::Display for CheckReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} (max abs error {:.3e}, max rel error {:.3e}",
            self.what,
            if self.ok { "ok" } else { "FAILED" },
            self.max_abs,
            self.max_rel
        )?;
        if let Some((i, j, d, e)) = self.worst {
            write!(f, ", worst entry ({i}, {j}): derivative {d:.10e} vs finite difference {e:.10e}")?;
        }
        write!(f, ")")
    }
}

/// Compare two dense row-major m×n matrices entry by entry.
pub fn compare(what: &str, derivative: &[f64], estimate: &[f64], ncols: usize, o: &FdOptions) -> CheckReport {
    assert_eq!(derivative.len(), estimate.len(), "compare: matrices differ in size");
    let mut rep = CheckReport { what: what.to_string(), max_abs: 0.0, max_rel: 0.0, worst: None, ok: true };
    let mut worst_score = -1.0;
    for (k, (&d, &e)) in derivative.iter().zip(estimate).enumerate() {
        let err = (d - e).abs();
        let scale = d.abs().max(e.abs());
        let score = if err.is_nan() { f64::INFINITY } else { err / (o.atol + o.rtol * scale) };
        rep.max_abs = rep.max_abs.max(err);
        rep.max_rel = rep.max_rel.max(err / scale.max(1.0));
        if score > 1.0 || err.is_nan() {
            rep.ok = false;
        }
        if score > worst_score {
            worst_score = score;
            rep.worst = Some((k / ncols.max(1), k % ncols.max(1), d, e));
        }
    }
    rep
}

/// Central-difference Jacobian (row-major m×n) of an `f64` closure with `m` outputs.
pub fn fd_jacobian(f: impl Fn(&[f64], &mut [f64]), x: &[f64], m: usize, o: &FdOptions) -> Vec<f64> {
    let n = x.len();
    let mut jac = vec![0.0; m * n];
    let (mut yp, mut ym) = (vec![0.0; m], vec![0.0; m]);
    let mut xp = x.to_vec();
    for j in 0..n {
        let h = o.rel_step * x[j].abs().max(1.0);
        xp[j] = x[j] + h;
        f(&xp, &mut yp);
        xp[j] = x[j] - h;
        f(&xp, &mut ym);
        xp[j] = x[j];
        for i in 0..m {
            jac[i * n + j] = (yp[i] - ym[i]) / (2.0 * h);
        }
    }
    jac
}

/// Central-difference Hessian (row-major n×n) of a scalar `f64` closure.
pub fn fd_hessian(f: impl Fn(&[f64]) -> f64, x: &[f64], o: &FdOptions) -> Vec<f64> {
    let n = x.len();
    let mut hess = vec![0.0; n * n];
    let mut xp = x.to_vec();
    let h: Vec<f64> = x.iter().map(|v| o.rel_step2 * v.abs().max(1.0)).collect();
    for i in 0..n {
        for j in i..n {
            let mut eval = |si: f64, sj: f64| {
                xp[i] += si * h[i];
                xp[j] += sj * h[j];
                let v = f(&xp);
                xp[i] = x[i];
                xp[j] = x[j];
                v
            };
            let v = if i == j {
                let f0 = f(x);
                (eval(1.0, 1.0) - 2.0 * f0 + eval(-1.0, -1.0)) / (4.0 * h[i] * h[i])
            } else {
                (eval(1.0, 1.0) - eval(1.0, -1.0) - eval(-1.0, 1.0) + eval(-1.0, -1.0)) / (4.0 * h[i] * h[j])
            };
            hess[i * n + j] = v;
            hess[j * n + i] = v;
        }
    }
    hess
}

/// Check the Jacobian an [`Evaluator`] computes against central differences of its values.
pub fn check_jacobian<E: Evaluator + ?Sized>(f: &E, x: &[f64], o: &FdOptions) -> CheckReport {
    let (n, m) = (f.n_in(), f.n_out());
    let mut y = vec![0.0; m];
    let mut jac = vec![0.0; m * n];
    f.jacobian(x, &mut y, &mut jac);
    let est = fd_jacobian(|x, y| f.values(x, y), x, m, o);
    compare("jacobian", &jac, &est, n, o)
}

/// Check the Hessian of wᵀf an [`Evaluator`] computes against second differences of its values.
pub fn check_hessian<E: Evaluator + ?Sized>(f: &E, x: &[f64], w: &[f64], o: &FdOptions) -> CheckReport {
    let (n, m) = (f.n_in(), f.n_out());
    let mut hess = vec![0.0; n * n];
    f.hessian(x, w, &mut hess);
    let mut y = vec![0.0; m];
    let est = fd_hessian(
        |x| {
            let mut y = y.clone();
            f.values(x, &mut y);
            y.iter().zip(w).map(|(a, b)| a * b).sum()
        },
        x,
        o,
    );
    y.clear();
    compare("hessian", &hess, &est, n, o)
}

/// Every entry that central differences of `f` see as nonzero (|entry| > `threshold`) at
/// `x` must be inside `pattern` (m×n Jacobian pattern). Returns the entries outside.
pub fn check_jacobian_pattern(
    f: impl Fn(&[f64], &mut [f64]),
    pattern: &Pattern,
    x: &[f64],
    threshold: f64,
) -> Result<(), Vec<(usize, usize)>> {
    let n = x.len();
    let est = fd_jacobian(f, x, pattern.nrows(), &FdOptions::default());
    let missing: Vec<_> = (0..est.len())
        .filter(|&k| est[k].abs() > threshold && !pattern.contains(k / n, k % n))
        .map(|k| (k / n, k % n))
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(missing)
    }
}

/// Every entry of the Hessian of the scalar `f` that second differences see as nonzero
/// must be inside the upper-triangular `pattern` (checked as (min, max) of the indices).
pub fn check_hessian_pattern(
    f: impl Fn(&[f64]) -> f64,
    pattern: &Pattern,
    x: &[f64],
    threshold: f64,
) -> Result<(), Vec<(usize, usize)>> {
    let n = x.len();
    let est = fd_hessian(f, x, &FdOptions::default());
    let missing: Vec<_> = (0..n * n)
        .map(|k| (k / n, k % n))
        .filter(|&(i, j)| i <= j && est[i * n + j].abs() > threshold && !pattern.contains(i, j))
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(missing)
    }
}
