//! Functions assembled from small additive elements, differentiated element by element.
//!
//! A model residual such as gait2d's (116 inputs, 50 outputs) is mostly a sum of small
//! pieces: a muscle reads five inputs, a contact point twelve, a passive joint two. Dense
//! forward-mode duals over all 116 inputs pay for every input in every operation; an
//! [`ElementSum`] instead differentiates each piece with duals of exactly its own width and
//! composes the results by the chain rule:
//!
//! y = Σ_e S_e g_e(G_e p),   p = A z + c,
//!
//! where G_e gathers the element's inputs from the "point" p, S_e scatters (adds) its
//! outputs, and the optional [`Affine`] map A, c gives p from the caller's variables z
//! (for a collocation interval: x = x_b, ẋ = (x_b − x_a)/h, …). Then
//!
//! * J = Σ_e S_e J_e G_e A — each local entry lands on at most a few global ones;
//! * ∇²(wᵀy) = Σ_e Aᵀ G_eᵀ H_e(w_e) G_e A, a sum of small blocks.
//!
//! Because the Hessian is a sum of element blocks, a positive-semidefinite version with
//! the same sparsity is obtained by clipping each element's small Hessian before it is
//! composed ([`Evaluator::hessian_psd`]): a sum of PSD terms is PSD, and no
//! eigen-decomposition of a large block fills the pattern.
//!
//! The element functions are ordinary [`VectorFn`]s written once for every scalar type, so
//! a model can define its plain residual as the same sum (see `models::gait2d`), which
//! keeps exactly one place per equation.

use crate::derivatives::clip_psd;
use crate::{detect, Evaluator, Pattern, VectorFn};
use std::sync::Arc;

/// One additive piece of an [`ElementSum`].
#[derive(Clone)]
pub struct Element {
    f: Arc<dyn Evaluator>,
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    jac_pattern: Pattern,
    hess_pattern: Pattern,
}

impl std::fmt::Debug for Element {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Element").field("inputs", &self.inputs).field("outputs", &self.outputs).finish()
    }
}

impl Element {
    /// An element that reads `inputs` (indices into the point) and adds its outputs to the
    /// rows `outputs`. Its local sparsity is detected at `probes` (points in the element's
    /// own input space).
    ///
    /// # Panics
    /// If the index lists do not match the function's sizes (a construction error in code).
    pub fn new<F: VectorFn + 'static>(f: F, inputs: Vec<usize>, outputs: Vec<usize>, probes: &[Vec<f64>]) -> Self {
        assert_eq!(inputs.len(), f.n_in(), "element: {} input indices for {} inputs", inputs.len(), f.n_in());
        assert_eq!(outputs.len(), f.n_out(), "element: {} output rows for {} outputs", outputs.len(), f.n_out());
        let jac_pattern = detect::jacobian_pattern(&f, probes);
        let hess_pattern = detect::hessian_pattern(&f, probes);
        Self { f: Arc::new(f), inputs, outputs, jac_pattern, hess_pattern }
    }
    /// Indices of the point entries the element reads.
    pub fn inputs(&self) -> &[usize] {
        &self.inputs
    }
    /// Rows the element adds to.
    pub fn outputs(&self) -> &[usize] {
        &self.outputs
    }
    /// Whether the element has any second derivative (linear elements are skipped in
    /// Hessian evaluations).
    pub fn is_nonlinear(&self) -> bool {
        self.hess_pattern.nnz() > 0
    }
}

/// A function of the point p given as a sum of elements.
#[derive(Clone, Debug)]
pub struct ElementSum {
    n_in: usize,
    n_out: usize,
    elements: Vec<Element>,
}

impl ElementSum {
    /// A sum of `elements` over a point of `n_in` entries with `n_out` outputs.
    ///
    /// # Panics
    /// If an element reads or writes outside those sizes (a construction error in code).
    pub fn new(n_in: usize, n_out: usize, elements: Vec<Element>) -> Self {
        for e in &elements {
            assert!(e.inputs.iter().all(|&i| i < n_in), "element input outside the point of {n_in}");
            assert!(e.outputs.iter().all(|&r| r < n_out), "element output outside the {n_out} rows");
        }
        Self { n_in, n_out, elements }
    }
    /// Point size.
    pub fn n_in(&self) -> usize {
        self.n_in
    }
    /// Output size.
    pub fn n_out(&self) -> usize {
        self.n_out
    }
    /// The elements.
    pub fn elements(&self) -> &[Element] {
        &self.elements
    }
}

impl ElementSum {
    /// The same sum over a point whose rate entries are given as differences over a free
    /// duration: in the new point every entry i with `rates[i]` holds a difference Δ_i
    /// (e.g. x_b − x_a of a collocation interval) and one entry T is appended; the
    /// elements see the rate Δ_i·`intervals`/T. The new point is affine in an interval's
    /// variables and T even though the rates are not, so a structured model keeps its
    /// element-wise derivatives (and its sparse PSD Hessian) when the duration is a
    /// variable: each element is differentiated through the small map (Δ, T) → Δ·c/T by
    /// the chain rule ([`RateScaled`]).
    ///
    /// # Panics
    /// If `rates` does not have one entry per point entry (a construction error in code).
    pub fn with_rates_over_duration(&self, rates: &[bool], intervals: f64) -> ElementSum {
        assert_eq!(rates.len(), self.n_in, "rates: {} flags for a point of {}", rates.len(), self.n_in);
        let t_index = self.n_in;
        let elements = self
            .elements
            .iter()
            .map(|e| {
                let rate: Vec<bool> = e.inputs.iter().map(|&i| rates[i]).collect();
                if !rate.iter().any(|&r| r) {
                    return e.clone();
                }
                let k = e.inputs.len();
                let mut jac = Vec::new();
                for (r, c) in e.jac_pattern.entries() {
                    jac.push((r, c));
                    if rate[c] {
                        jac.push((r, k));
                    }
                }
                let mut hess = Vec::new();
                let mut t_coupled = false;
                for (a, b) in e.hess_pattern.entries().flat_map(|(a, b)| [(a, b), (b, a)]) {
                    hess.push((a.min(b), a.max(b)));
                    if rate[b] {
                        hess.push((a, k));
                        t_coupled = true;
                    }
                }
                // first-derivative terms: ∂²(Δ·c/T)/∂Δ∂T and /∂T²
                for (_, c) in e.jac_pattern.entries() {
                    if rate[c] {
                        hess.push((c, k));
                        t_coupled = true;
                    }
                }
                if t_coupled {
                    hess.push((k, k));
                }
                let f = RateScaled { inner: e.f.clone(), inner_hess: e.hess_pattern.clone(), rate, intervals };
                let mut inputs = e.inputs.clone();
                inputs.push(t_index);
                Element {
                    f: Arc::new(f),
                    inputs,
                    outputs: e.outputs.clone(),
                    jac_pattern: Pattern::from_entries(e.outputs.len(), k + 1, jac),
                    hess_pattern: Pattern::from_entries(k + 1, k + 1, hess),
                }
            })
            .collect();
        ElementSum { n_in: self.n_in + 1, n_out: self.n_out, elements }
    }
}

/// An element seen through v ↦ (v with each rate entry Δ_i replaced by Δ_i·c/T), T being
/// the last input: g(Δ, T) = f(P(Δ, T)). Derivatives by the chain rule from the inner
/// element's Jacobian and Hessian: J_g = J_f J_P and
/// ∇²(wᵀg) = J_Pᵀ ∇²(wᵀf) J_P + Σ_i (J_fᵀw)_i ∇²P_i, where only the rate entries have a
/// second derivative (∂²P_i/∂Δ_i∂T = −c/T², ∂²P_i/∂T² = 2Δ_i c/T³).
pub struct RateScaled {
    inner: Arc<dyn Evaluator>,
    inner_hess: Pattern,
    rate: Vec<bool>,
    intervals: f64,
}

impl RateScaled {
    /// The inner point, the factor ∂P_i/∂v_i of each inner input and ∂P_i/∂T.
    fn inner_point(&self, v: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let k = self.rate.len();
        let t = v[k];
        let c = self.intervals;
        let mut p = v[..k].to_vec();
        let mut s = vec![1.0; k];
        let mut d = vec![0.0; k];
        for i in (0..k).filter(|&i| self.rate[i]) {
            p[i] = v[i] * c / t;
            s[i] = c / t;
            d[i] = -v[i] * c / (t * t);
        }
        (p, s, d)
    }
}

impl Evaluator for RateScaled {
    fn n_in(&self) -> usize {
        self.rate.len() + 1
    }
    fn n_out(&self) -> usize {
        self.inner.n_out()
    }
    fn values(&self, v: &[f64], y: &mut [f64]) {
        self.inner.values(&self.inner_point(v).0, y)
    }
    fn jacobian(&self, v: &[f64], y: &mut [f64], jac: &mut [f64]) {
        let k = self.rate.len();
        let (p, s, d) = self.inner_point(v);
        let mut j = vec![0.0; y.len() * k];
        self.inner.jacobian(&p, y, &mut j);
        for r in 0..y.len() {
            let mut dt = 0.0;
            for c in 0..k {
                jac[r * (k + 1) + c] = j[r * k + c] * s[c];
                dt += j[r * k + c] * d[c];
            }
            jac[r * (k + 1) + k] = dt;
        }
    }
    fn hessian(&self, v: &[f64], w: &[f64], hess: &mut [f64]) {
        let k = self.rate.len();
        let n = k + 1;
        let (p, s, d) = self.inner_point(v);
        let (t, c) = (v[k], self.intervals);
        let mut h = vec![0.0; k * k];
        self.inner.hessian_with_pattern(&p, w, &self.inner_hess, &mut h);
        let mut y = vec![0.0; w.len()];
        let mut j = vec![0.0; w.len() * k];
        self.inner.jacobian(&p, &mut y, &mut j);
        let g: Vec<f64> = (0..k).map(|col| (0..w.len()).map(|r| w[r] * j[r * k + col]).sum()).collect();
        hess.fill(0.0);
        let mut tt = 0.0;
        for a in 0..k {
            let mut at = 0.0;
            for b in 0..k {
                let hab = h[a * k + b];
                hess[a * n + b] = hab * s[a] * s[b];
                at += hab * d[b];
            }
            tt += d[a] * at;
            let mut at = at * s[a];
            if self.rate[a] {
                at += g[a] * (-c / (t * t));
                tt += g[a] * 2.0 * v[a] * c / (t * t * t);
            }
            hess[a * n + k] = at;
            hess[k * n + a] = at;
        }
        hess[k * n + k] = tt;
    }
}

/// An affine map p = A z + c with sparse rows: `rows[i]` lists (index into z, coefficient).
#[derive(Clone, Debug, PartialEq)]
pub struct Affine {
    /// Size of z.
    pub n_in: usize,
    /// Sparse rows of A (one per point entry).
    pub rows: Vec<Vec<(usize, f64)>>,
    /// c.
    pub offset: Vec<f64>,
}

impl Affine {
    /// p = z.
    pub fn identity(n: usize) -> Self {
        Self { n_in: n, rows: (0..n).map(|i| vec![(i, 1.0)]).collect(), offset: vec![0.0; n] }
    }
    fn apply(&self, z: &[f64]) -> Vec<f64> {
        self.rows.iter().zip(&self.offset).map(|(r, c)| c + r.iter().map(|&(j, a)| a * z[j]).sum::<f64>()).collect()
    }
}

/// An [`ElementSum`] seen through an affine input map and an output factor:
/// y = `scale` · Σ_e S_e g_e(G_e (A z + c)). Implements [`Evaluator`] over z with
/// element-wise derivatives and an element-wise PSD Hessian.
#[derive(Clone, Debug)]
pub struct Composed {
    sum: Arc<ElementSum>,
    map: Affine,
    scale: f64,
    /// The PSD pattern as a dense mask, built on the first PSD Hessian.
    mask: std::sync::OnceLock<Vec<bool>>,
}

impl Composed {
    /// Compose `sum` with the map `map` (whose point size must be the sum's) and scale the
    /// outputs by `scale`.
    ///
    /// # Panics
    /// If the map's output size differs from the sum's point size.
    pub fn new(sum: Arc<ElementSum>, map: Affine, scale: f64) -> Self {
        assert_eq!(map.rows.len(), sum.n_in, "affine map gives {} entries, the sum reads {}", map.rows.len(), sum.n_in);
        Self { sum, map, scale, mask: std::sync::OnceLock::new() }
    }

    /// Local Jacobian pattern (n_out × z).
    pub fn jacobian_pattern(&self) -> Pattern {
        let mut entries = Vec::new();
        for e in &self.sum.elements {
            for (r, c) in e.jac_pattern.entries() {
                for &(j, _) in &self.map.rows[e.inputs[c]] {
                    entries.push((e.outputs[r], j));
                }
            }
        }
        Pattern::from_entries(self.sum.n_out, self.map.n_in, entries)
    }

    /// Upper-triangular Hessian pattern over z: the exact one, or (`psd`) the one of the
    /// PSD Hessian of [`Evaluator::hessian_psd`], which is the exact one plus the diagonal
    /// of every variable a nonlinear element reads.
    pub fn hessian_pattern(&self, psd: bool) -> Pattern {
        let mut entries = Vec::new();
        for e in &self.sum.elements {
            for (a, b) in e.hess_pattern.entries().flat_map(|(a, b)| [(a, b), (b, a)]) {
                for &(ja, _) in &self.map.rows[e.inputs[a]] {
                    for &(jb, _) in &self.map.rows[e.inputs[b]] {
                        entries.push((ja.min(jb), ja.max(jb)));
                    }
                }
            }
            if psd {
                for a in e.hess_pattern.involved() {
                    entries.extend(self.map.rows[e.inputs[a]].iter().map(|&(j, _)| (j, j)));
                }
            }
        }
        Pattern::from_entries(self.map.n_in, self.map.n_in, entries)
    }

    /// Dense n_z × n_z mask of the PSD Hessian's pattern (both triangles).
    fn psd_mask(&self) -> Vec<bool> {
        let nz = self.map.n_in;
        let mut mask = vec![false; nz * nz];
        for (a, b) in self.hessian_pattern(true).entries() {
            mask[a * nz + b] = true;
            mask[b * nz + a] = true;
        }
        mask
    }

    fn hessian_impl(&self, z: &[f64], w: &[f64], margin: Option<f64>, hess: &mut [f64]) {
        let nz = self.map.n_in;
        hess.fill(0.0);
        let p = self.map.apply(z);
        let mut local_x = Vec::new();
        let mut local_w = Vec::new();
        let mut h = Vec::new();
        for e in &self.sum.elements {
            if !e.is_nonlinear() {
                continue;
            }
            local_w.clear();
            local_w.extend(e.outputs.iter().map(|&r| w[r] * self.scale));
            if local_w.iter().all(|&v| v == 0.0) {
                continue;
            }
            local_x.clear();
            local_x.extend(e.inputs.iter().map(|&i| p[i]));
            let k = local_x.len();
            h.clear();
            h.resize(k * k, 0.0);
            e.f.hessian_with_pattern(&local_x, &local_w, &e.hess_pattern, &mut h);
            if let Some(m) = margin {
                clip_psd(&mut h, k, m);
            }
            for a in 0..k {
                for b in 0..k {
                    let v = h[a * k + b];
                    if v == 0.0 {
                        continue;
                    }
                    for &(ja, ca) in &self.map.rows[e.inputs[a]] {
                        for &(jb, cb) in &self.map.rows[e.inputs[b]] {
                            hess[ja * nz + jb] += v * ca * cb;
                        }
                    }
                }
            }
        }
        if margin.is_some() {
            // Clipping fills each element's block, and composing a filled block through
            // the map couples variables the exact Hessian never couples (gait2d: the
            // accelerations (v_b − v_a)/h couple the velocities of both nodes). Such an
            // entry c at (i, j) is moved onto the diagonal: the change is
            // |c|·(e_i − sgn(c) e_j)(e_i − sgn(c) e_j)ᵀ ⪰ 0, so the sum stays PSD, gains
            // curvature only along e_i ∓ e_j, and keeps the exact pattern.
            let mask = self.mask.get_or_init(|| self.psd_mask());
            for i in 0..nz {
                for j in i + 1..nz {
                    let c = hess[i * nz + j];
                    if c != 0.0 && !mask[i * nz + j] {
                        hess[i * nz + i] += c.abs();
                        hess[j * nz + j] += c.abs();
                        hess[i * nz + j] = 0.0;
                        hess[j * nz + i] = 0.0;
                    }
                }
            }
        }
    }
}

impl Evaluator for Composed {
    fn n_in(&self) -> usize {
        self.map.n_in
    }
    fn n_out(&self) -> usize {
        self.sum.n_out
    }
    fn values(&self, z: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        let p = self.map.apply(z);
        let mut lx = Vec::new();
        let mut ly = Vec::new();
        for e in &self.sum.elements {
            lx.clear();
            lx.extend(e.inputs.iter().map(|&i| p[i]));
            ly.clear();
            ly.resize(e.outputs.len(), 0.0);
            e.f.values(&lx, &mut ly);
            for (&r, v) in e.outputs.iter().zip(&ly) {
                y[r] += v * self.scale;
            }
        }
    }
    fn jacobian(&self, z: &[f64], y: &mut [f64], jac: &mut [f64]) {
        let nz = self.map.n_in;
        y.fill(0.0);
        jac.fill(0.0);
        let p = self.map.apply(z);
        let (mut lx, mut ly, mut lj) = (Vec::new(), Vec::new(), Vec::new());
        for e in &self.sum.elements {
            let k = e.inputs.len();
            lx.clear();
            lx.extend(e.inputs.iter().map(|&i| p[i]));
            ly.clear();
            ly.resize(e.outputs.len(), 0.0);
            lj.clear();
            lj.resize(e.outputs.len() * k, 0.0);
            e.f.jacobian(&lx, &mut ly, &mut lj);
            for (r, &row) in e.outputs.iter().enumerate() {
                y[row] += ly[r] * self.scale;
                for c in 0..k {
                    let v = lj[r * k + c] * self.scale;
                    if v != 0.0 {
                        for &(j, a) in &self.map.rows[e.inputs[c]] {
                            jac[row * nz + j] += v * a;
                        }
                    }
                }
            }
        }
    }
    fn hessian(&self, z: &[f64], w: &[f64], hess: &mut [f64]) {
        self.hessian_impl(z, w, None, hess)
    }
    fn hessian_psd(&self, z: &[f64], w: &[f64], margin: f64, hess: &mut [f64]) {
        self.hessian_impl(z, w, Some(margin), hess)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scalar;

    /// y = q·v̇ + q²: with v̇ = (v_b − v_a)/h its Hessian couples q with both velocities but
    /// never the two velocities with each other.
    struct Coupled;
    impl VectorFn for Coupled {
        fn n_in(&self) -> usize {
            2
        }
        fn n_out(&self) -> usize {
            1
        }
        fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
            y[0] = x[0] * x[1] + x[0] * x[0];
        }
    }

    fn interval() -> Composed {
        let probes = vec![vec![0.3, -0.2], vec![-0.7, 0.5]];
        let sum = ElementSum::new(2, 1, vec![Element::new(Coupled, vec![0, 1], vec![0], &probes)]);
        // z = [q, v_a, v_b], p = [q, (v_b − v_a)/h], h = 0.1
        let map = Affine { n_in: 3, rows: vec![vec![(0, 1.0)], vec![(1, -10.0), (2, 10.0)]], offset: vec![0.0; 2] };
        Composed::new(Arc::new(sum), map, 1.0)
    }

    /// f(q, q̇) with a rate input; g(q, Δ, T) = f(q, Δ·c/T) written directly.
    struct RateFn;
    impl VectorFn for RateFn {
        fn n_in(&self) -> usize {
            3
        }
        fn n_out(&self) -> usize {
            2
        }
        fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
            y[0] = x[0].sin() * x[1] * x[1] + x[2];
            y[1] = x[1].exp() * x[0] - x[2] * x[2];
        }
    }
    struct RateFnOverDuration;
    impl VectorFn for RateFnOverDuration {
        fn n_in(&self) -> usize {
            4
        }
        fn n_out(&self) -> usize {
            2
        }
        fn eval<D: Scalar>(&self, v: &[D], y: &mut [D]) {
            let rate = v[1] * 5.0 / v[3];
            RateFn.eval(&[v[0], rate, v[2]], y);
        }
    }

    #[test]
    fn rate_scaled_elements_match_the_direct_chain() {
        let probes = vec![vec![0.3, -0.2, 0.5], vec![-0.7, 0.5, 1.1]];
        // point [q, q̇, u]: q̇ is a rate
        let sum = ElementSum::new(3, 2, vec![Element::new(RateFn, vec![0, 1, 2], vec![0, 1], &probes)]);
        let scaled = sum.with_rates_over_duration(&[false, true, false], 5.0);
        assert_eq!(scaled.n_in(), 4);
        let c = Composed::new(Arc::new(scaled), Affine::identity(4), 1.0);
        let v = [0.4, 0.3, -0.6, 1.7];
        let w = [0.8, -1.3];
        let (mut y, mut yd) = (vec![0.0; 2], vec![0.0; 2]);
        let (mut j, mut jd) = (vec![0.0; 8], vec![0.0; 8]);
        c.jacobian(&v, &mut y, &mut j);
        Evaluator::jacobian(&RateFnOverDuration, &v, &mut yd, &mut jd);
        let (mut h, mut hd) = (vec![0.0; 16], vec![0.0; 16]);
        c.hessian(&v, &w, &mut h);
        Evaluator::hessian(&RateFnOverDuration, &v, &w, &mut hd);
        for (a, b) in y.iter().chain(&j).chain(&h).zip(yd.iter().chain(&jd).chain(&hd)) {
            assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
        // the patterns cover the direct ones
        let hp = c.hessian_pattern(false);
        for (a, b) in detect::hessian_pattern(&RateFnOverDuration, &[v.to_vec()]).entries() {
            assert!(hp.contains(a, b), "({a}, {b}) missing");
        }
        let jp = c.jacobian_pattern();
        for (a, b) in detect::jacobian_pattern(&RateFnOverDuration, &[v.to_vec()]).entries() {
            assert!(jp.contains(a, b), "({a}, {b}) missing");
        }
        // the PSD version is PSD
        let mut hp = vec![0.0; 16];
        c.hessian_psd(&v, &w, 0.0, &mut hp);
        let eig = nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_row_slice(4, 4, &hp)).eigenvalues;
        assert!(eig.min() >= -1e-10, "eigenvalues {eig}");
    }

    #[test]
    fn psd_hessian_keeps_the_exact_pattern_and_is_psd() {
        let c = interval();
        let exact = c.hessian_pattern(false);
        assert!(!exact.contains(1, 2), "the exact Hessian never couples v_a with v_b");
        let psd = c.hessian_pattern(true);
        for (i, j) in psd.entries() {
            assert!(i == j || exact.contains(i, j), "({i}, {j}) is outside the exact pattern");
        }
        let z = [0.4, 1.0, -2.0];
        let mut h = vec![0.0; 9];
        c.hessian_psd(&z, &[1.0], 0.0, &mut h);
        assert_eq!(h[3 + 2], 0.0);
        assert_eq!(h[2 * 3 + 1], 0.0);
        let eig = nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_row_slice(3, 3, &h)).eigenvalues;
        assert!(eig.min() >= -1e-12, "eigenvalues {eig}");
        // the exact Hessian is indefinite (q·v̇ is a saddle), so the PSD one differs from it
        let mut he = vec![0.0; 9];
        c.hessian(&z, &[1.0], &mut he);
        let eig_e = nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_row_slice(3, 3, &he)).eigenvalues;
        assert!(eig_e.min() < -1.0, "eigenvalues {eig_e}");
    }
}
