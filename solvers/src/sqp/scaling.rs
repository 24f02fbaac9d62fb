//! Gradient-based scaling of the objective and constraints (IPOPT's `gradient-based`).

use crate::nlp::{finite, EvalError, Nlp};
use ad::Pattern;

/// An NLP with its objective and constraints multiplied by gradient-based factors.
pub(super) struct GradientScaled<'a, P: Nlp> {
    nlp: &'a P,
    pub(super) sf: f64,
    pub(super) sc: Vec<f64>,
    scaled_lower: Vec<f64>,
    scaled_upper: Vec<f64>,
}

impl<'a, P: Nlp> GradientScaled<'a, P> {
    pub(super) fn new(nlp: &'a P, x0: &[f64], max_grad: f64) -> Result<Self, EvalError> {
        let (n, m) = (nlp.n(), nlp.m());
        let b = nlp.bounds();
        let x: Vec<f64> = (0..n.min(x0.len())).map(|j| x0[j].clamp(b.x_lower[j], b.x_upper[j])).collect();
        if x.len() != n {
            return Err(EvalError::Length { what: "x0", len: x0.len(), expected: n });
        }
        let mut g = vec![0.0; n];
        nlp.gradient(&x, &mut g)?;
        finite("gradient", &g)?;
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let sf = if gmax > max_grad { max_grad / gmax } else { 1.0 };
        let pat = nlp.jacobian_pattern();
        let mut jv = vec![0.0; pat.nnz()];
        nlp.jacobian_values(&x, &mut jv)?;
        finite("jacobian", &jv)?;
        let mut rmax = vec![0.0f64; m];
        for (k, i) in pat.row_idx().iter().enumerate() {
            rmax[*i] = rmax[*i].max(jv[k].abs());
        }
        let sc: Vec<f64> = rmax.iter().map(|&r| if r > max_grad { max_grad / r } else { 1.0 }).collect();
        let scaled_lower = b.g_lower.iter().zip(&sc).map(|(l, s)| l * s).collect();
        let scaled_upper = b.g_upper.iter().zip(&sc).map(|(u, s)| u * s).collect();
        Ok(Self { nlp, sf, sc, scaled_lower, scaled_upper })
    }
}

impl<P: Nlp> Nlp for GradientScaled<'_, P> {
    fn n(&self) -> usize {
        self.nlp.n()
    }
    fn m(&self) -> usize {
        self.nlp.m()
    }
    fn bounds(&self) -> crate::nlp::NlpBounds<'_> {
        let b = self.nlp.bounds();
        crate::nlp::NlpBounds {
            x_lower: b.x_lower,
            x_upper: b.x_upper,
            g_lower: &self.scaled_lower,
            g_upper: &self.scaled_upper,
        }
    }
    fn jacobian_pattern(&self) -> &Pattern {
        self.nlp.jacobian_pattern()
    }
    fn hessian_pattern(&self) -> &Pattern {
        self.nlp.hessian_pattern()
    }
    fn objective(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(self.nlp.objective(x)? * self.sf)
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.gradient(x, g)?;
        g.iter_mut().for_each(|v| *v *= self.sf);
        Ok(())
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.constraints(x, c)?;
        c.iter_mut().zip(&self.sc).for_each(|(v, s)| *v *= s);
        Ok(())
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.nlp.jacobian_values(x, v)?;
        for (val, i) in v.iter_mut().zip(self.nlp.jacobian_pattern().row_idx()) {
            *val *= self.sc[*i];
        }
        Ok(())
    }
    fn hessian_values(&self, x: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        let l: Vec<f64> = lambda.iter().zip(&self.sc).map(|(l, s)| l * s).collect();
        self.nlp.hessian_values(x, sigma * self.sf, &l, v)
    }
    fn convex_hessian_values(
        &self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: f64,
        v: &mut [f64],
    ) -> Option<Result<(), EvalError>> {
        let l: Vec<f64> = lambda.iter().zip(&self.sc).map(|(l, s)| l * s).collect();
        self.nlp.convex_hessian_values(x, sigma * self.sf, &l, margin, v)
    }
}
