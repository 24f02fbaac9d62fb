//! The structured (element-wise) derivatives of gait2d against dense AD over the whole
//! node and against finite differences, on random states that include both sides of every
//! smoothed switch: slack and taut tendons, feet above and in the ground, joints inside and
//! beyond their range of motion. Also: the element-wise PSD Hessian is PSD and its pattern
//! holds every entry of the exact one.

use ad::check::{self, FdOptions};
use ad::{Affine, Composed, Evaluator, SingleWidth};
use models::gait2d::{Gait2d, Gait2dParams, NodeResidual};
use models::Model;
use proptest::prelude::*;
use std::sync::OnceLock;

fn model() -> &'static Gait2d {
    static M: OnceLock<Gait2d> = OnceLock::new();
    M.get_or_init(|| Gait2d::new(Gait2dParams::recommended()))
}

fn structured() -> Composed {
    Composed::new(model().elements().expect("gait2d has elements"), Affine::identity(116), 1.0)
}

/// A node point [x, ẋ, u] from unit random numbers: hip height 0.85–1.05 m (feet from
/// ~10 cm above to ~5 cm into the ground), joint angles up to 20° beyond their ranges,
/// fibre lengths 0.3–1.9 (slack and taut tendons), speeds and rates of a few per second.
fn point(r: &[f64]) -> Vec<f64> {
    let deg = std::f64::consts::PI / 180.0;
    let lerp = |t: f64, a: f64, b: f64| a + (b - a) * t;
    let mut z = vec![0.0; 116];
    z[0] = lerp(r[0], -0.5, 0.5);
    z[1] = lerp(r[1], 0.85, 1.05);
    z[2] = lerp(r[2], -20.0, 20.0) * deg;
    let ranges = [(-50.0, 80.0), (-140.0, 20.0), (-50.0, 50.0)];
    for side in 0..2 {
        for (k, (lo, hi)) in ranges.iter().enumerate() {
            z[3 + 3 * side + k] = lerp(r[3 + 3 * side + k], lo - 20.0, hi + 20.0) * deg;
        }
    }
    for i in 9..18 {
        z[i] = lerp(r[i], -3.0, 3.0);
    }
    for j in 0..16 {
        z[18 + j] = lerp(r[18 + j], 0.3, 1.9);
        z[34 + j] = lerp(r[34 + j], 0.01, 0.99);
    }
    for i in 50..100 {
        z[i] = lerp(r[i], -4.0, 4.0);
    }
    z[100..116].copy_from_slice(&r[100..116]);
    z
}

fn rel_dev(a: &[f64], b: &[f64]) -> f64 {
    let s = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn structured_derivatives_equal_dense_ad(r in prop::collection::vec(0.0f64..1.0, 116),
                                             wr in prop::collection::vec(-1.0f64..1.0, 50)) {
        let z = point(&r);
        let dense = SingleWidth(NodeResidual(model().clone())); // one dual width per kind: see gait2d.rs
        let s = structured();
        let (mut y1, mut y2) = (vec![0.0; 50], vec![0.0; 50]);
        let (mut j1, mut j2) = (vec![0.0; 50 * 116], vec![0.0; 50 * 116]);
        dense.jacobian(&z, &mut y1, &mut j1);
        s.jacobian(&z, &mut y2, &mut j2);
        prop_assert!(rel_dev(&y2, &y1) < 1e-12, "values {}", rel_dev(&y2, &y1));
        prop_assert!(rel_dev(&j2, &j1) < 1e-12, "jacobian {}", rel_dev(&j2, &j1));
        let (mut h1, mut h2) = (vec![0.0; 116 * 116], vec![0.0; 116 * 116]);
        dense.hessian(&z, &wr, &mut h1);
        s.hessian(&z, &wr, &mut h2);
        prop_assert!(rel_dev(&h2, &h1) < 1e-12, "hessian {}", rel_dev(&h2, &h1));
    }

    #[test]
    fn psd_hessian_is_psd_and_inside_its_pattern(r in prop::collection::vec(0.0f64..1.0, 116),
                                                 wr in prop::collection::vec(-1.0f64..1.0, 50)) {
        let z = point(&r);
        let s = structured();
        let mut h = vec![0.0; 116 * 116];
        s.hessian_psd(&z, &wr, 0.0, &mut h);
        let m = nalgebra::DMatrix::from_row_slice(116, 116, &h);
        let scale = h.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let min = nalgebra::SymmetricEigen::new(m).eigenvalues.min();
        prop_assert!(min >= -1e-10 * scale, "min eigenvalue {min} (scale {scale})");
        let pat = s.hessian_pattern(true);
        for i in 0..116 {
            for j in i..116 {
                if h[i * 116 + j] != 0.0 {
                    prop_assert!(pat.contains(i, j), "({i}, {j}) = {} outside the PSD pattern", h[i * 116 + j]);
                }
            }
        }
    }
}

#[test]
fn structured_derivatives_match_finite_differences_and_patterns() {
    let s = structured();
    for seed in 0..4u64 {
        let r: Vec<f64> = (0..116).map(|i| ((i as u64 * 7919 + seed * 104729) % 1000) as f64 / 1000.0).collect();
        let z = point(&r);
        let mut y = vec![0.0; 50];
        let mut jac = vec![0.0; 50 * 116];
        s.jacobian(&z, &mut y, &mut jac);
        let scale = jac.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let rep = check::check_jacobian(&s, &z, &FdOptions::default());
        assert!(rep.max_abs <= 1e-6 * scale, "seed {seed}: {rep}");
        check::check_jacobian_pattern(|z, y| s.values(z, y), &s.jacobian_pattern(), &z, 1e-8 * scale).unwrap();
        let w: Vec<f64> = (0..50).map(|i| ((i * 13 + seed as usize) % 7) as f64 / 7.0 - 0.4).collect();
        let mut h = vec![0.0; 116 * 116];
        s.hessian(&z, &w, &mut h);
        let hs = h.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let fd = FdOptions { rel_step2: 1e-5, ..Default::default() };
        let rh = check::check_hessian(&s, &z, &w, &fd);
        assert!(rh.max_abs <= 1e-4 * hs, "seed {seed}: {rh}");
        let exact = s.hessian_pattern(false);
        let wsum = |z: &[f64]| {
            let mut y = vec![0.0; 50];
            s.values(z, &mut y);
            y.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
        };
        check::check_hessian_pattern(wsum, &exact, &z, 1e-3 * hs).unwrap();
        // the PSD pattern is the exact one plus diagonal entries
        let psd = s.hessian_pattern(true);
        for (i, j) in exact.entries() {
            assert!(psd.contains(i, j), "({i}, {j})");
        }
        for (i, j) in psd.entries() {
            assert!(i == j || exact.contains(i, j), "({i}, {j}) is in the PSD pattern only");
        }
    }
}
