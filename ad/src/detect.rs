//! Structural-zero detection inside a local function.
//!
//! `num-dual` keeps a derivative part as `None` until a seeded variable reaches it, so one
//! `DualSVec64<1>` pass per input shows which outputs depend on it, and one
//! `HyperDualSVec64<1, 1>` pass per input pair shows which second derivatives can be
//! nonzero. Dependencies that appear only on one side of a branch (`if x > 0`) are found
//! only at probes on that side, so the result is the union over several probe points;
//! models should in any case use [`crate::smooth`] instead of branches.

use crate::{Pattern, VectorFn};
use num_dual::{DualSVec64, HyperDualSVec64};

/// The m×n pattern of ∂f/∂x: union over the probe points.
pub fn jacobian_pattern<F: VectorFn + ?Sized>(f: &F, probes: &[Vec<f64>]) -> Pattern {
    let (n, m) = (f.n_in(), f.n_out());
    let mut entries = Vec::new();
    let mut y = vec![DualSVec64::<1>::from_re(0.0); m];
    for p in probes {
        assert_eq!(p.len(), n, "jacobian_pattern: probe has {} entries, the function takes {n}", p.len());
        for j in 0..n {
            let x: Vec<DualSVec64<1>> = p
                .iter()
                .enumerate()
                .map(|(k, &v)| {
                    let d = DualSVec64::<1>::from_re(v);
                    if k == j {
                        d.derivative(0)
                    } else {
                        d
                    }
                })
                .collect();
            f.eval(&x, &mut y);
            entries.extend(y.iter().enumerate().filter(|(_, yi)| yi.eps.0.is_some()).map(|(i, _)| (i, j)));
        }
    }
    Pattern::from_entries(m, n, entries)
}

/// The upper-triangular n×n pattern of the Hessian of wᵀf for arbitrary w (union over
/// outputs and probe points).
pub fn hessian_pattern<F: VectorFn + ?Sized>(f: &F, probes: &[Vec<f64>]) -> Pattern {
    let (n, m) = (f.n_in(), f.n_out());
    let mut entries = Vec::new();
    let mut y = vec![HyperDualSVec64::<1, 1>::from_re(0.0); m];
    for p in probes {
        assert_eq!(p.len(), n, "hessian_pattern: probe has {} entries, the function takes {n}", p.len());
        for i in 0..n {
            for j in i..n {
                let x: Vec<HyperDualSVec64<1, 1>> = p
                    .iter()
                    .enumerate()
                    .map(|(k, &v)| {
                        let mut d = HyperDualSVec64::<1, 1>::from_re(v);
                        if k == i {
                            d = d.derivative1(0);
                        }
                        if k == j {
                            d = d.derivative2(0);
                        }
                        d
                    })
                    .collect();
                f.eval(&x, &mut y);
                if y.iter().any(|yi| yi.eps1eps2.0.is_some()) {
                    entries.push((i, j));
                }
            }
        }
    }
    Pattern::from_entries(n, n, entries)
}

/// Deterministic probe points: `count` points drawn uniformly in the box
/// `[lower_j, upper_j]` by a fixed linear congruential sequence (no `rand` dependency,
/// same points on every machine).
pub fn probe_points(lower: &[f64], upper: &[f64], count: usize, seed: u64) -> Vec<Vec<f64>> {
    assert_eq!(lower.len(), upper.len(), "probe_points: bound vectors differ in length");
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    (0..count).map(|_| lower.iter().zip(upper).map(|(&l, &u)| l + (u - l) * next()).collect()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scalar;

    struct Sparse;
    impl VectorFn for Sparse {
        fn n_in(&self) -> usize {
            4
        }
        fn n_out(&self) -> usize {
            3
        }
        fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
            y[0] = x[0] * x[1];
            y[1] = x[2].sin() + x[0] * 3.0;
            // branch: x[3] appears only when x[0] > 0
            y[2] = if x[0].value() > 0.0 { x[3] * x[3] } else { D::cst(1.0) };
        }
    }

    #[test]
    fn detects_structure_and_unions_branches() {
        let pos = vec![vec![1.0, 2.0, 3.0, 4.0]];
        let neg = vec![vec![-1.0, 2.0, 3.0, 4.0]];
        let j = jacobian_pattern(&Sparse, &pos);
        let expect = [(0, 0), (0, 1), (1, 0), (1, 2), (2, 3)];
        assert_eq!(j.nnz(), expect.len());
        for (i, k) in expect {
            assert!(j.contains(i, k));
        }
        assert!(!jacobian_pattern(&Sparse, &neg).contains(2, 3));
        let both = [pos[0].clone(), neg[0].clone()];
        assert!(jacobian_pattern(&Sparse, &both).contains(2, 3));
        let h = hessian_pattern(&Sparse, &pos);
        let expect_h = [(0, 1), (2, 2), (3, 3)];
        assert_eq!(h.nnz(), expect_h.len(), "{:?}", h.entries().collect::<Vec<_>>());
        for (i, k) in expect_h {
            assert!(h.contains(i, k));
        }
    }

    #[test]
    fn probes_are_deterministic_and_inside() {
        let a = probe_points(&[0.0, -1.0], &[1.0, 1.0], 5, 7);
        assert_eq!(a, probe_points(&[0.0, -1.0], &[1.0, 1.0], 5, 7));
        assert!(a.iter().all(|p| (0.0..=1.0).contains(&p[0]) && (-1.0..=1.0).contains(&p[1])));
    }
}
