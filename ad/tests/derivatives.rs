//! AD against analytic derivatives, and the finite-difference checker against both —
//! including proof that the checker catches a wrong derivative and a short pattern.

use ad::check::{self, FdOptions};
use ad::{detect, Evaluator, Pattern, Scalar, SingleWidth, VectorFn};
use proptest::prelude::*;

/// F_k(x) = exp(c_k · x) + x_k², with c_kj = sin(k + 2j) / n: dense, every derivative known.
struct ExpQuad(usize);

impl ExpQuad {
    fn c(&self, k: usize, j: usize) -> f64 {
        ((k + 2 * j) as f64).sin() / self.0 as f64
    }
    fn analytic(&self, x: &[f64], w: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.0;
        let mut jac = vec![0.0; n * n];
        let mut hess = vec![0.0; n * n];
        for k in 0..n {
            let e = (0..n).map(|j| self.c(k, j) * x[j]).sum::<f64>().exp();
            for j in 0..n {
                jac[k * n + j] = self.c(k, j) * e + if j == k { 2.0 * x[k] } else { 0.0 };
                for i in 0..n {
                    hess[i * n + j] += w[k] * self.c(k, i) * self.c(k, j) * e;
                }
            }
            hess[k * n + k] += 2.0 * w[k];
        }
        (jac, hess)
    }
}

impl VectorFn for ExpQuad {
    fn n_in(&self) -> usize {
        self.0
    }
    fn n_out(&self) -> usize {
        self.0
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        for (k, yk) in y.iter_mut().enumerate() {
            let s = x.iter().enumerate().fold(D::cst(0.0), |acc, (j, &xj)| acc + xj * self.c(k, j));
            *yk = s.exp() + x[k] * x[k];
        }
    }
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1.0)).fold(0.0, f64::max)
}

/// Sizes that exercise every dispatch branch: one pass, 16-chunks, dual2 and hyper-dual blocks.
const SIZES: [usize; 10] = [1, 2, 3, 5, 8, 9, 16, 17, 20, 33];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn ad_equals_analytic_and_fd_agrees(size_idx in 0usize..SIZES.len(), seed in 0u64..1000) {
        let n = SIZES[size_idx];
        let f = ExpQuad(n);
        let x = detect::probe_points(&vec![-1.5; n], &vec![1.5; n], 1, seed).remove(0);
        let w = detect::probe_points(&vec![-2.0; n], &vec![2.0; n], 1, seed + 1).remove(0);
        let (jac_a, hess_a) = f.analytic(&x, &w);
        let mut y = vec![0.0; n];
        let mut jac = vec![0.0; n * n];
        let mut hess = vec![0.0; n * n];
        f.jacobian(&x, &mut y, &mut jac);
        f.hessian(&x, &w, &mut hess);
        let mut yv = vec![0.0; n];
        f.values(&x, &mut yv);
        prop_assert_eq!(&y, &yv);
        prop_assert!(rel_err(&jac, &jac_a) < 1e-12, "jacobian n={} err {}", n, rel_err(&jac, &jac_a));
        prop_assert!(rel_err(&hess, &hess_a) < 1e-12, "hessian n={} err {}", n, rel_err(&hess, &hess_a));
        let o = FdOptions::default();
        let rj = check::check_jacobian(&f, &x, &o);
        prop_assert!(rj.ok && rj.max_rel < 1e-6, "{}", rj);
        let rh = check::check_hessian(&f, &x, &w, &FdOptions { rtol: 1e-5, atol: 1e-6, ..o });
        prop_assert!(rh.ok && rh.max_rel < 1e-5, "{}", rh);
        // one dual width for every size: the same derivatives, and FD agrees
        let single = SingleWidth(ExpQuad(n));
        let (mut ys, mut jac_s, mut hess_s) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * n]);
        single.jacobian(&x, &mut ys, &mut jac_s);
        single.hessian(&x, &w, &mut hess_s);
        prop_assert_eq!(&ys, &yv);
        prop_assert!(rel_err(&jac_s, &jac_a) < 1e-12, "single-width jacobian n={} err {}", n, rel_err(&jac_s, &jac_a));
        prop_assert!(rel_err(&hess_s, &hess_a) < 1e-12, "single-width hessian n={} err {}", n, rel_err(&hess_s, &hess_a));
        let rj = check::check_jacobian(&single, &x, &o);
        prop_assert!(rj.ok && rj.max_rel < 1e-6, "{}", rj);
    }

    #[test]
    fn scalar_function_gradient_and_hessian(x0 in -2.0f64..2.0, x1 in -2.0f64..2.0, x2 in 0.5f64..3.0) {
        // g = x0² x1 + sin(x2) / x2 + x1 ln x2
        struct G;
        impl VectorFn for G {
            fn n_in(&self) -> usize { 3 }
            fn n_out(&self) -> usize { 1 }
            fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
                y[0] = x[0] * x[0] * x[1] + x[2].sin() / x[2] + x[1] * x[2].ln();
            }
        }
        let x = [x0, x1, x2];
        let mut g = [0.0; 3];
        let mut v = [0.0];
        G.jacobian(&x, &mut v, &mut g);
        let (s, c) = x2.sin_cos();
        let ga = [2.0 * x0 * x1, x0 * x0 + x2.ln(), (c * x2 - s) / (x2 * x2) + x1 / x2];
        prop_assert!(rel_err(&g, &ga) < 1e-12);
        let mut h = [0.0; 9];
        G.hessian(&x, &[1.0], &mut h);
        let h22 = -s / x2 - 2.0 * c / (x2 * x2) + 2.0 * s / (x2 * x2 * x2) - x1 / (x2 * x2);
        let ha = [2.0 * x1, 2.0 * x0, 0.0, 2.0 * x0, 0.0, 1.0 / x2, 0.0, 1.0 / x2, h22];
        prop_assert!(rel_err(&h, &ha) < 1e-12, "{:?} vs {:?}", h, ha);
    }
}

/// An evaluator whose derivatives are deliberately wrong in one entry.
struct Wrong {
    jac_bias: f64,
    hess_bias: f64,
}

impl Evaluator for Wrong {
    fn n_in(&self) -> usize {
        2
    }
    fn n_out(&self) -> usize {
        1
    }
    fn values(&self, x: &[f64], y: &mut [f64]) {
        y[0] = x[0] * x[0] * x[1];
    }
    fn jacobian(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
        self.values(x, y);
        jac[0] = 2.0 * x[0] * x[1] + self.jac_bias;
        jac[1] = x[0] * x[0];
    }
    fn hessian(&self, x: &[f64], w: &[f64], h: &mut [f64]) {
        h.copy_from_slice(&[2.0 * x[1] * w[0], 2.0 * x[0] * w[0], 2.0 * x[0] * w[0], self.hess_bias]);
    }
}

#[test]
fn checker_accepts_right_and_rejects_wrong_derivatives() {
    let o = FdOptions::default();
    let x = [0.7, -1.3];
    let right = Wrong { jac_bias: 0.0, hess_bias: 0.0 };
    check::check_jacobian(&right, &x, &o).assert_ok();
    check::check_hessian(&right, &x, &[1.5], &FdOptions { rtol: 1e-5, atol: 1e-6, ..o }).assert_ok();

    let bad_j = check::check_jacobian(&Wrong { jac_bias: 1e-4, hess_bias: 0.0 }, &x, &o);
    assert!(!bad_j.ok, "a 1e-4 error in a Jacobian entry went unnoticed: {bad_j}");
    assert_eq!(bad_j.worst.map(|w| (w.0, w.1)), Some((0, 0)));
    let bad_h = check::check_hessian(
        &Wrong { jac_bias: 0.0, hess_bias: 1e-3 },
        &x,
        &[1.5],
        &FdOptions { rtol: 1e-5, atol: 1e-6, ..o },
    );
    assert!(!bad_h.ok, "a 1e-3 error in a Hessian entry went unnoticed: {bad_h}");
    assert_eq!(bad_h.worst.map(|w| (w.0, w.1)), Some((1, 1)));
}

#[test]
fn pattern_check_finds_a_missing_entry() {
    let f = ExpQuad(3);
    let x = [0.1, 0.2, 0.3];
    let full = detect::jacobian_pattern(&f, &[x.to_vec()]);
    assert_eq!(full.nnz(), 9);
    let vals = |x: &[f64], y: &mut [f64]| f.values(x, y);
    assert!(check::check_jacobian_pattern(vals, &full, &x, 1e-10).is_ok());
    let short = Pattern::from_entries(3, 3, full.entries().filter(|&e| e != (2, 1)));
    assert_eq!(check::check_jacobian_pattern(vals, &short, &x, 1e-10), Err(vec![(2, 1)]));

    let hp = detect::hessian_pattern(&f, &[x.to_vec()]);
    assert_eq!(hp.nnz(), 6);
    let scalar = |x: &[f64]| {
        let mut y = [0.0; 3];
        f.values(x, &mut y);
        y.iter().sum::<f64>()
    };
    assert!(check::check_hessian_pattern(scalar, &hp, &x, 1e-6).is_ok());
    let short_h = Pattern::from_entries(3, 3, hp.entries().filter(|&e| e != (0, 2)));
    assert_eq!(check::check_hessian_pattern(scalar, &short_h, &x, 1e-6), Err(vec![(0, 2)]));
}

/// A function of 40 inputs whose curvature involves only inputs 17–27 (like a contact
/// force on one node of an interval block), with a negative eigenvalue to clip.
struct FewOfMany;

impl VectorFn for FewOfMany {
    fn n_in(&self) -> usize {
        40
    }
    fn n_out(&self) -> usize {
        2
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        y[0] = x[17] * x[22] - (x[20] * x[20]) * 0.5 + x[3];
        y[1] = (x[27] * x[18]).sin() + x[30] * 2.0;
    }
}

/// The Hessians given the structural pattern equal the dense ones: the exact one, and the
/// PSD one (clipped over the same involved inputs), while skipping the chunk pairs the
/// pattern proves zero.
#[test]
fn hessians_with_a_pattern_equal_the_dense_ones() {
    let f = FewOfMany;
    let probes = detect::probe_points(&[-1.0; 40], &[1.0; 40], 4, 7);
    let pattern = detect::hessian_pattern(&f, &probes);
    let x: Vec<f64> = (0..40).map(|i| 0.1 * i as f64 - 1.3).collect();
    let w = [1.5, -0.7];
    let (mut dense, mut with) = (vec![0.0; 1600], vec![0.0; 1600]);
    f.hessian(&x, &w, &mut dense);
    f.hessian_with_pattern(&x, &w, &pattern, &mut with);
    assert!(rel_err(&dense, &with) < 1e-14, "exact: {}", rel_err(&dense, &with));
    f.hessian_psd(&x, &w, 1e-8, &mut dense);
    f.hessian_psd_with_pattern(&x, &w, 1e-8, &pattern, &mut with);
    assert!(rel_err(&dense, &with) < 1e-12, "PSD: {}", rel_err(&dense, &with));
    // the clipping did something, and only on the involved inputs
    let mut exact = vec![0.0; 1600];
    f.hessian(&x, &w, &mut exact);
    assert!(rel_err(&exact, &with) > 1e-3);
    assert!((0..40).filter(|i| !(17..=27).contains(i)).all(|i| (0..40).all(|j| with[i * 40 + j] == 0.0)));
}

/// The Jacobian given the structural pattern equals the dense one (inputs 3 and 17–30 of
/// 40: chunks 0 and 1 of the three 16-wide passes), values included; a pattern with no
/// entries still gives the values.
#[test]
fn jacobians_with_a_pattern_equal_the_dense_ones() {
    let f = FewOfMany;
    let probes = detect::probe_points(&[-1.0; 40], &[1.0; 40], 4, 7);
    let pattern = detect::jacobian_pattern(&f, &probes);
    assert!(pattern.entries().all(|(_, j)| j < 32), "the third pass is not needed");
    let x: Vec<f64> = (0..40).map(|i| 0.1 * i as f64 - 1.3).collect();
    let (mut y_dense, mut y_with) = ([0.0; 2], [7.0; 2]);
    let (mut dense, mut with) = (vec![0.0; 80], vec![9.0; 80]);
    f.jacobian(&x, &mut y_dense, &mut dense);
    f.jacobian_with_pattern(&x, &mut y_with, &pattern, &mut with);
    assert_eq!((dense.clone(), y_dense), (with, y_with));
    let (mut y_none, mut none) = ([7.0; 2], vec![9.0; 80]);
    f.jacobian_with_pattern(&x, &mut y_none, &Pattern::empty(2, 40), &mut none);
    assert_eq!(y_none, y_dense);
    assert!(none.iter().all(|&v| v == 0.0));
}
