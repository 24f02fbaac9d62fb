//! A small NLP written as one generic function, with dense exact derivatives from `ad`:
//! the quickest way to pose a problem of a few dozen variables (test problems, parameter
//! fits). Large structured problems should assemble sparse blocks instead.

use crate::nlp::{finite, EvalError, Nlp, NlpBounds};
use ad::{Evaluator, Pattern};

/// An NLP whose objective and constraints come from one [`VectorFn`](ad::VectorFn) (or any
/// [`Evaluator`], e.g. [`ad::SingleWidth`] for a short compile) with outputs
/// `[f, c_1, …, c_m]`.
pub struct DenseNlp<F: Evaluator> {
    f: F,
    x_lower: Vec<f64>,
    x_upper: Vec<f64>,
    g_lower: Vec<f64>,
    g_upper: Vec<f64>,
    jac: Pattern,
    hess: Pattern,
}

impl<F: Evaluator> DenseNlp<F> {
    /// Wrap `f` with bounds; the patterns are dense.
    ///
    /// # Panics
    /// If the bound vectors do not match `f`'s sizes (a programming error).
    pub fn new(f: F, x_lower: Vec<f64>, x_upper: Vec<f64>, g_lower: Vec<f64>, g_upper: Vec<f64>) -> Self {
        let (n, m) = (f.n_in(), f.n_out() - 1);
        assert!(
            x_lower.len() == n && x_upper.len() == n && g_lower.len() == m && g_upper.len() == m,
            "DenseNlp: bound sizes"
        );
        Self {
            f,
            x_lower,
            x_upper,
            g_lower,
            g_upper,
            jac: Pattern::dense(m, n),
            hess: Pattern::dense(n, n).upper_triangle(),
        }
    }
    fn jac_full(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<f64>), EvalError> {
        let (n, m1) = (self.f.n_in(), self.f.n_out());
        let mut y = vec![0.0; m1];
        let mut j = vec![0.0; m1 * n];
        self.f.jacobian(x, &mut y, &mut j);
        finite("jacobian", &j)?;
        Ok((y, j))
    }
}

impl<F: Evaluator> Nlp for DenseNlp<F> {
    fn n(&self) -> usize {
        self.f.n_in()
    }
    fn m(&self) -> usize {
        self.f.n_out() - 1
    }
    fn bounds(&self) -> NlpBounds<'_> {
        NlpBounds { x_lower: &self.x_lower, x_upper: &self.x_upper, g_lower: &self.g_lower, g_upper: &self.g_upper }
    }
    fn jacobian_pattern(&self) -> &Pattern {
        &self.jac
    }
    fn hessian_pattern(&self) -> &Pattern {
        &self.hess
    }
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError> {
        let mut y = vec![0.0; self.f.n_out()];
        self.f.values(x, &mut y);
        finite("objective", &y[..1])?;
        Ok(y[0])
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        let (_, j) = self.jac_full(x)?;
        g.copy_from_slice(&j[..self.n()]);
        Ok(())
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        let mut y = vec![0.0; self.f.n_out()];
        self.f.values(x, &mut y);
        c.copy_from_slice(&y[1..]);
        Ok(())
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        let n = self.n();
        let (_, j) = self.jac_full(x)?;
        // pattern order is column-major: (row i, col k) at k * m + i
        let m = self.m();
        for k in 0..n {
            for i in 0..m {
                v[k * m + i] = j[(i + 1) * n + k];
            }
        }
        Ok(())
    }
    fn hessian_values(&self, x: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        let n = self.n();
        let mut w = Vec::with_capacity(lambda.len() + 1);
        w.push(sigma);
        w.extend_from_slice(lambda);
        let mut h = vec![0.0; n * n];
        self.f.hessian(x, &w, &mut h);
        let mut t = 0;
        for j in 0..n {
            for i in 0..=j {
                v[t] = h[i * n + j];
                t += 1;
            }
        }
        finite("hessian", v)
    }
}
