//! Making the Hessian of the Lagrangian positive semidefinite without losing its sparsity.
//!
//! The Hessian of a direct-collocation NLP is block diagonal (one block per node) when the
//! duration is fixed, so its graph splits into small connected components. Each component
//! of at most `max_block` variables is made PSD exactly by clipping its eigenvalues at
//! `margin` (CasADi's `eigen-clip`, applied per component — measured to keep SQP
//! iterations long where a global shift is as large as the true curvature). Larger
//! components fall back to raising diagonal entries until every row is diagonally
//! dominant (Gershgorin), which needs no factorisation. A component whose eigenvalues are
//! all above `margin` is left untouched.

use crate::qp::Csc;
use ad::Pattern;
use nalgebra::{DMatrix, SymmetricEigen};

/// How one connected component is treated.
#[derive(Clone, Debug)]
struct Component {
    /// Global variable indices, sorted.
    vars: Vec<usize>,
    /// Clip eigenvalues (dense block) or Gershgorin shift (original pattern).
    dense: bool,
    /// For each input Hessian entry in this component: (input value index, local i, local j).
    entries: Vec<(usize, usize, usize)>,
    /// For dense components: output value index of local upper entry (i, j), row-major over i ≤ j.
    out_dense: Vec<usize>,
    /// For Gershgorin components: output value index of each input entry (same order as `entries`).
    out_sparse: Vec<usize>,
}

/// Per-component convexification of a Hessian with a fixed upper-triangular pattern.
#[derive(Clone, Debug)]
pub struct Convexifier {
    components: Vec<Component>,
    out_pattern: Pattern,
    margin: f64,
    /// Counters of the last call: components clipped, components shifted.
    pub last_modified: (usize, usize),
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl Convexifier {
    /// Prepare for Hessians with upper-triangular pattern `hess` (n × n).
    pub fn new(hess: &Pattern, max_block: usize, margin: f64) -> Self {
        let n = hess.ncols();
        let mut parent: Vec<usize> = (0..n).collect();
        let mut used = vec![false; n];
        for (i, j) in hess.entries() {
            used[i] = true;
            used[j] = true;
            let (a, b) = (find(&mut parent, i), find(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
        let mut comp_of = vec![usize::MAX; n];
        let mut comps: Vec<Vec<usize>> = Vec::new();
        for v in 0..n {
            if !used[v] {
                continue;
            }
            let r = find(&mut parent, v);
            if comp_of[r] == usize::MAX {
                comp_of[r] = comps.len();
                comps.push(Vec::new());
            }
            comp_of[v] = comp_of[r];
            comps[comp_of[v]].push(v);
        }
        let local: Vec<usize> = {
            let mut l = vec![usize::MAX; n];
            for c in &comps {
                for (k, &v) in c.iter().enumerate() {
                    l[v] = k;
                }
            }
            l
        };
        let mut components: Vec<Component> = comps
            .into_iter()
            .map(|vars| {
                let dense = vars.len() <= max_block;
                Component { vars, dense, entries: Vec::new(), out_dense: Vec::new(), out_sparse: Vec::new() }
            })
            .collect();
        for (k, (i, j)) in hess.entries().enumerate() {
            let c = comp_of[i];
            components[c].entries.push((k, local[i], local[j]));
        }
        // Output pattern: dense upper blocks for clipped components, the input pattern plus
        // the diagonal for shifted ones.
        let mut out = Vec::new();
        for c in &components {
            if c.dense {
                for (a, &vi) in c.vars.iter().enumerate() {
                    for &vj in &c.vars[a..] {
                        out.push((vi, vj));
                    }
                }
            } else {
                out.extend(c.entries.iter().map(|&(_, li, lj)| (c.vars[li], c.vars[lj])));
                out.extend(c.vars.iter().map(|&v| (v, v)));
            }
        }
        let out_pattern = Pattern::from_entries(n, n, out);
        for c in &mut components {
            if c.dense {
                for (a, &vi) in c.vars.iter().enumerate() {
                    for &vj in &c.vars[a..] {
                        c.out_dense.push(out_pattern.find(vi, vj).expect("in output pattern"));
                    }
                }
            } else {
                c.out_sparse = c
                    .entries
                    .iter()
                    .map(|&(_, li, lj)| out_pattern.find(c.vars[li], c.vars[lj]).expect("in pattern"))
                    .collect();
            }
        }
        Self { components, out_pattern, margin, last_modified: (0, 0) }
    }

    /// The upper-triangular pattern of the convexified Hessian.
    pub fn pattern(&self) -> &Pattern {
        &self.out_pattern
    }

    /// Number of components (dense, shifted).
    pub fn component_counts(&self) -> (usize, usize) {
        let d = self.components.iter().filter(|c| c.dense).count();
        (d, self.components.len() - d)
    }

    /// The convexified Hessian as an upper-triangular CSC matrix in [`Self::pattern`].
    pub fn apply(&mut self, hess_values: &[f64]) -> Csc {
        let p = &self.out_pattern;
        let mut values = vec![0.0; p.nnz()];
        let (mut clipped, mut shifted) = (0, 0);
        for c in &self.components {
            let k = c.vars.len();
            if c.dense {
                let mut m = DMatrix::<f64>::zeros(k, k);
                for &(idx, i, j) in &c.entries {
                    m[(i, j)] += hess_values[idx];
                    if i != j {
                        m[(j, i)] += hess_values[idx];
                    }
                }
                let eig = SymmetricEigen::new(m.clone());
                if eig.eigenvalues.iter().any(|&l| l < self.margin) {
                    clipped += 1;
                    let d = eig.eigenvalues.map(|l| l.max(self.margin));
                    m = &eig.eigenvectors * DMatrix::from_diagonal(&d) * eig.eigenvectors.transpose();
                }
                let mut t = 0;
                for a in 0..k {
                    for b in a..k {
                        values[c.out_dense[t]] = m[(a, b)];
                        t += 1;
                    }
                }
            } else {
                let mut off = vec![0.0; k];
                let mut diag = vec![0.0; k];
                for (e, &(idx, i, j)) in c.entries.iter().enumerate() {
                    values[c.out_sparse[e]] += hess_values[idx];
                    if i == j {
                        diag[i] += hess_values[idx];
                    } else {
                        off[i] += hess_values[idx].abs();
                        off[j] += hess_values[idx].abs();
                    }
                }
                let mut any = false;
                for (a, &v) in c.vars.iter().enumerate() {
                    let need = off[a] + self.margin - diag[a];
                    if need > 0.0 {
                        any = true;
                        values[p.find(v, v).expect("diagonal in pattern")] += need;
                    }
                }
                if any {
                    shifted += 1;
                }
            }
        }
        self.last_modified = (clipped, shifted);
        Csc { nrows: p.nrows(), ncols: p.ncols(), colptr: p.col_ptr().to_vec(), rowidx: p.row_idx().to_vec(), values }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min_eig_dense(c: &Csc, n: usize) -> f64 {
        let mut m = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            for k in c.colptr[j]..c.colptr[j + 1] {
                let i = c.rowidx[k];
                m[(i, j)] = c.values[k];
                m[(j, i)] = c.values[k];
            }
        }
        SymmetricEigen::new(m).eigenvalues.min()
    }

    #[test]
    fn clips_indefinite_blocks_and_keeps_definite_ones() {
        // blocks {0,1} indefinite, {2} positive, {3,4} chain handled by Gershgorin (max_block 1)
        let pat = Pattern::from_entries(5, 5, [(0, 0), (0, 1), (1, 1), (2, 2), (3, 4), (3, 3)]);
        let ordered: Vec<(usize, usize)> = pat.entries().collect();
        assert_eq!(ordered, vec![(0, 0), (0, 1), (1, 1), (2, 2), (3, 3), (3, 4)]);
        let v = [1.0, 3.0, 1.0, 5.0, -1.0, 2.0];
        let mut cx = Convexifier::new(&pat, 2, 1e-6);
        let h = cx.apply(&v);
        assert!(min_eig_dense(&h, 5) >= -1e-12);
        assert_eq!(cx.last_modified, (2, 0)); // {0,1} has eigenvalues −2, 4; {3,4}: −2.56, 1.56
        assert_eq!(h.values[cx.pattern().find(2, 2).unwrap()], 5.0);
        let mut small = Convexifier::new(&pat, 1, 1e-6);
        let h = small.apply(&v);
        assert!(min_eig_dense(&h, 5) >= -1e-12);
        assert!(small.last_modified.1 >= 1);
    }
}
