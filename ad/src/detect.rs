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
    for p in probes {
        entries.extend(dependences_at(f, p));
    }
    Pattern::from_entries(m, n, entries)
}

/// The (output, input) pairs with ∂f_i/∂x_j structurally nonzero at the probe `p`.
fn dependences_at<F: VectorFn + ?Sized>(f: &F, p: &[f64]) -> Vec<(usize, usize)> {
    let (n, m) = (f.n_in(), f.n_out());
    assert_eq!(p.len(), n, "pattern detection: probe has {} entries, the function takes {n}", p.len());
    let mut entries = Vec::new();
    let mut y = vec![DualSVec64::<1>::from_re(0.0); m];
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
    entries
}

/// The upper-triangular n×n pattern of the Hessian of wᵀf for arbitrary w (union over
/// outputs and probe points).
///
/// A second derivative in x_i and x_j can be nonzero only where f depends on both, so at
/// each probe only the pairs of the inputs f depends on there are evaluated: one pass per
/// input and one per such pair, instead of one per pair of all n inputs. A path constraint
/// of the gait problem (132 inputs, of which a handful reach its outputs) was 8 778
/// hyper-dual evaluations per probe, and its detection a second of every transcription.
pub fn hessian_pattern<F: VectorFn + ?Sized>(f: &F, probes: &[Vec<f64>]) -> Pattern {
    let n = f.n_in();
    let mut entries = Vec::new();
    let mut y = vec![HyperDualSVec64::<1, 1>::from_re(0.0); f.n_out()];
    for p in probes {
        let mut involved: Vec<usize> = dependences_at(f, p).into_iter().map(|(_, j)| j).collect();
        involved.sort_unstable();
        involved.dedup();
        for (a, &i) in involved.iter().enumerate() {
            entries.extend(involved[a..].iter().filter(|&&j| curvature_at(f, p, i, j, &mut y)).map(|&j| (i, j)));
        }
    }
    Pattern::from_entries(n, n, entries)
}

/// Whether ∂²f_k/∂x_i∂x_j is structurally nonzero at the probe `p` for some output k: one
/// hyper-dual pass seeding x_i and x_j (`y` is its output buffer).
fn curvature_at<F: VectorFn + ?Sized>(f: &F, p: &[f64], i: usize, j: usize, y: &mut [HyperDualSVec64<1, 1>]) -> bool {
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
    f.eval(&x, y);
    y.iter().any(|yi| yi.eps1eps2.0.is_some())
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

    /// Every pair of inputs probed, as the detection did before it skipped the inputs f
    /// does not depend on: the reference the faster detection must equal.
    fn exhaustive_hessian_pattern<F: VectorFn>(f: &F, probes: &[Vec<f64>]) -> Pattern {
        let n = f.n_in();
        let mut y = vec![HyperDualSVec64::<1, 1>::from_re(0.0); f.n_out()];
        let mut entries = Vec::new();
        for p in probes {
            for i in 0..n {
                entries.extend((i..n).filter(|&j| curvature_at(f, p, i, j, &mut y)).map(|j| (i, j)));
            }
        }
        Pattern::from_entries(n, n, entries)
    }

    /// Inputs reached through every kind of operation, some only linearly, one not at
    /// all, one only on one side of a branch.
    struct Mixed;
    impl VectorFn for Mixed {
        fn n_in(&self) -> usize {
            10
        }
        fn n_out(&self) -> usize {
            4
        }
        fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
            y[0] = x[0].exp() * x[3].ln() + x[1] * 2.0 - x[9];
            y[1] = (x[2] * x[2] + 1.0).sqrt() / (x[4].tanh() + 2.0) + x[5].powi(3);
            y[2] = x[6].sin() * x[7].cos() + x[1].powf(1.5) + x[4].recip();
            y[3] = if x[2].value() > 0.0 { x[3] * x[6] } else { x[0] * 4.0 };
        }
    }

    #[test]
    fn probing_only_the_inputs_f_depends_on_finds_every_second_derivative() {
        let probes = probe_points(&[0.1; 10], &[2.0; 10], 3, 5);
        let mut both = probes.clone();
        both.push(probes[0].iter().enumerate().map(|(k, &v)| if k == 2 { -v } else { v }).collect());
        for ps in [&probes, &both] {
            let (fast, slow) = (hessian_pattern(&Mixed, ps), exhaustive_hessian_pattern(&Mixed, ps));
            assert_eq!(fast.entries().collect::<Vec<_>>(), slow.entries().collect::<Vec<_>>());
        }
        // x8 is never used, x9 only linearly: no Hessian entries for them
        let h = hessian_pattern(&Mixed, &both);
        assert!(h.entries().all(|(i, j)| i != 8 && j != 8 && i != 9 && j != 9));
        assert!(h.contains(0, 3) && h.contains(3, 6) && h.contains(1, 1) && h.contains(6, 7));
        let sparse = [vec![1.0, 2.0, 3.0, 4.0], vec![-1.0, 2.0, 3.0, 4.0]];
        assert_eq!(hessian_pattern(&Sparse, &sparse), exhaustive_hessian_pattern(&Sparse, &sparse));
    }

    #[test]
    fn probes_are_deterministic_and_inside() {
        let a = probe_points(&[0.0, -1.0], &[1.0, 1.0], 5, 7);
        assert_eq!(a, probe_points(&[0.0, -1.0], &[1.0, 1.0], 5, 7));
        assert!(a.iter().all(|p| (0.0..=1.0).contains(&p[0]) && (-1.0..=1.0).contains(&p[1])));
    }
}
