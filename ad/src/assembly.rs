//! Assembly of many small local derivative blocks into global sparse matrices.
//!
//! A block is a local function bound to global variable indices (its inputs) and, for a
//! Jacobian, global row indices (its outputs). The global pattern is the union of the
//! blocks' local patterns mapped to global indices; it is built once, together with a
//! [`ScatterMap`] per block that sends each local nonzero to its slot in the global value
//! array. Every iteration the values are then *added* into place (blocks may share
//! entries: a node's dynamics, goal and path-constraint blocks all touch its variables).

use crate::Pattern;

/// Where each local nonzero of a dense local block goes in a global value array.
#[derive(Clone, Debug, Default)]
pub struct ScatterMap {
    /// Index into the dense row-major local block.
    pub local: Vec<usize>,
    /// Index into the global CSC value array.
    pub global: Vec<usize>,
}

impl ScatterMap {
    /// `global_values[g] += scale * local_dense[l]` for every mapped entry.
    #[inline]
    pub fn add(&self, local_dense: &[f64], scale: f64, global_values: &mut [f64]) {
        for (&l, &g) in self.local.iter().zip(&self.global) {
            global_values[g] += scale * local_dense[l];
        }
    }
}

/// The global Jacobian entries of a block: (rows\[i\], vars\[j\]) for (i, j) in `local`.
pub fn jacobian_entries<'a>(
    local: &'a Pattern,
    rows: &'a [usize],
    vars: &'a [usize],
) -> impl Iterator<Item = (usize, usize)> + 'a {
    local.entries().map(move |(i, j)| (rows[i], vars[j]))
}

/// The global upper-triangular Hessian entries of a block with local upper pattern `local`.
pub fn hessian_entries<'a>(local: &'a Pattern, vars: &'a [usize]) -> impl Iterator<Item = (usize, usize)> + 'a {
    local.entries().map(move |(i, j)| {
        let (a, b) = (vars[i], vars[j]);
        (a.min(b), a.max(b))
    })
}

/// Map of a Jacobian block (local pattern m×n, dense local layout row-major m×n).
///
/// # Panics
/// If a mapped entry is missing from `global` (the global pattern must be built from the
/// same blocks).
pub fn jacobian_map(local: &Pattern, rows: &[usize], vars: &[usize], global: &Pattern) -> ScatterMap {
    let n = local.ncols();
    let mut map = ScatterMap::default();
    for (i, j) in local.entries() {
        map.local.push(i * n + j);
        map.global.push(global.find(rows[i], vars[j]).expect("jacobian_map: entry missing from the global pattern"));
    }
    map
}

/// Map of a Hessian block (local upper pattern n×n, dense local layout row-major n×n)
/// into a global upper-triangular pattern.
///
/// # Panics
/// If `vars` repeats a global variable (a block's inputs must be distinct) or an entry is
/// missing from `global`.
pub fn hessian_map(local: &Pattern, vars: &[usize], global: &Pattern) -> ScatterMap {
    let n = local.ncols();
    let mut sorted = vars.to_vec();
    sorted.sort_unstable();
    assert!(sorted.windows(2).all(|w| w[0] != w[1]), "hessian_map: a block's variables must be distinct");
    let mut map = ScatterMap::default();
    for (i, j) in local.entries() {
        let (a, b) = (vars[i], vars[j]);
        map.local.push(i * n + j);
        map.global.push(global.find(a.min(b), a.max(b)).expect("hessian_map: entry missing from the global pattern"));
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scatter_two_overlapping_blocks() {
        // block A: inputs (global 0, 2), block B: inputs (2, 1); dense local Hessians
        let la = Pattern::dense(2, 2).upper_triangle();
        let lb = Pattern::dense(2, 2).upper_triangle();
        let (va, vb) = ([0usize, 2], [2usize, 1]);
        let global = Pattern::from_entries(3, 3, hessian_entries(&la, &va).chain(hessian_entries(&lb, &vb)));
        assert_eq!(global.nnz(), 5); // (0,0) (0,2) (2,2) (1,1) (1,2)
        let ma = hessian_map(&la, &va, &global);
        let mb = hessian_map(&lb, &vb, &global);
        let mut vals = vec![0.0; global.nnz()];
        ma.add(&[1.0, 2.0, 2.0, 3.0], 1.0, &mut vals);
        mb.add(&[10.0, 20.0, 20.0, 30.0], 0.5, &mut vals);
        assert_eq!(vals[global.find(2, 2).unwrap()], 3.0 + 5.0);
        assert_eq!(vals[global.find(1, 2).unwrap()], 10.0);
        assert_eq!(vals[global.find(1, 1).unwrap()], 15.0);
        assert_eq!(vals[global.find(0, 2).unwrap()], 2.0);
    }
}
