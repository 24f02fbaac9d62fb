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
