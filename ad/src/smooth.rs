//! Smooth replacements for the switches (max, min, abs, step) that muscle and contact
//! models contain, in one vocabulary so that every model smooths the same way.
//!
//! The square-root family is the one of Koelewijn, Dorschky & van den Bogert (2018):
//! `smooth_max0(x, ε) = ½(x + √(x² + ε²))` is C∞, tends to `max(x, 0)` with an error of
//! at most ε/2 (attained at x = 0) and has slope ½ at x = 0. ε carries the unit of `x`.

use crate::Scalar;

/// ½(x + √(x² + ε²)): smooth `max(x, 0)`; `> 0` everywhere, `= ε/2` at x = 0.
#[inline]
pub fn smooth_max0<D: Scalar>(x: D, eps: f64) -> D {
    (x + (x * x + eps * eps).sqrt()) * 0.5
}

/// ½(x − √(x² + ε²)): smooth `min(x, 0)`; `< 0` everywhere, `= −ε/2` at x = 0.
/// `smooth_max0(x) + smooth_min0(x) = x` exactly.
#[inline]
pub fn smooth_min0<D: Scalar>(x: D, eps: f64) -> D {
    (x - (x * x + eps * eps).sqrt()) * 0.5
}

/// Smooth `max(a, b)` = b + smooth_max0(a − b).
#[inline]
pub fn smooth_max<D: Scalar>(a: D, b: D, eps: f64) -> D {
    b + smooth_max0(a - b, eps)
}

/// Smooth `min(a, b)` = b + smooth_min0(a − b).
#[inline]
pub fn smooth_min<D: Scalar>(a: D, b: D, eps: f64) -> D {
    b + smooth_min0(a - b, eps)
}

/// √(x² + ε²): smooth `|x|`, `= ε` at x = 0.
#[inline]
pub fn smooth_abs<D: Scalar>(x: D, eps: f64) -> D {
    (x * x + eps * eps).sqrt()
}

/// ε·ln(1 + exp(x/ε)): the logistic soft-plus, a smooth `max(x, 0)` with exponential
/// tails (evaluated without overflow for large |x/ε|).
#[inline]
pub fn soft_plus<D: Scalar>(x: D, eps: f64) -> D {
    let z = x / eps;
    if z.value() > 0.0 {
        // ln(1 + e^z) = z + ln(1 + e^-z)
        x + (-z).exp().ln_1p() * eps
    } else {
        z.exp().ln_1p() * eps
    }
}

/// ½(1 + x/√(x² + ε²)): the smooth unit step of the square-root family (the slope of
/// [`smooth_max0`] in x), ½ at x = 0, within ε²/(4x²) of the step away from it. C∞.
#[inline]
pub fn sqrt_step<D: Scalar>(x: D, eps: f64) -> D {
    (x / (x * x + eps * eps).sqrt() + 1.0) * 0.5
}

/// ½(1 + tanh(x/ε)): a smooth unit step, 0 for x ≪ −ε and 1 for x ≫ ε.
#[inline]
pub fn smooth_step<D: Scalar>(x: D, eps: f64) -> D {
    ((x / eps).tanh() + 1.0) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_and_identities() {
        let eps = 1e-3;
        assert!((smooth_max0(0.0f64, eps) - eps / 2.0).abs() < 1e-15);
        assert!((smooth_min0(0.0f64, eps) + eps / 2.0).abs() < 1e-15);
        for &x in &[-3.0f64, -1e-4, 0.0, 2e-4, 5.0] {
            assert!((smooth_max0(x, eps) + smooth_min0(x, eps) - x).abs() < 1e-14);
            assert!((smooth_max0(x, eps) - f64::max(x, 0.0)).abs() <= eps / 2.0 + 1e-15);
            assert!((smooth_abs(x, eps) - x.abs()).abs() <= eps + 1e-15);
            assert!((soft_plus(x, eps) - f64::max(x, 0.0)).abs() <= eps * 2f64.ln() + 1e-15);
        }
        assert!((smooth_max(3.0f64, 1.0, 1e-6) - 3.0).abs() < 1e-6);
        assert!((smooth_min(3.0f64, 1.0, 1e-6) - 1.0).abs() < 1e-6);
        assert!((smooth_step(0.0f64, 0.1) - 0.5).abs() < 1e-15);
        assert_eq!(sqrt_step(0.0f64, 0.1), 0.5);
        for &x in &[-0.5f64, -0.05, 0.05, 0.5] {
            let step = if x > 0.0 { 1.0 } else { 0.0 };
            assert!((sqrt_step(x, eps) - step).abs() <= eps * eps / (4.0 * x * x));
            // the slope of smooth_max0
            let h = 1e-6;
            let slope = (smooth_max0(x + h, eps) - smooth_max0(x - h, eps)) / (2.0 * h);
            assert!((sqrt_step(x, eps) - slope).abs() < 1e-8);
        }
        assert!(soft_plus(1e6f64, 1e-3).is_finite());
        assert!(soft_plus(-1e6f64, 1e-3) >= 0.0);
    }
}
