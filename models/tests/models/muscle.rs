//! The Hill muscle against the muscle and activation cases of
//! `data/gait2d_reference_cases.toml`, and its derivatives against finite differences.

use ad::check::{self, FdOptions};
use ad::{Evaluator, Scalar, SingleWidth, VectorFn};
use models::muscle::HillMuscle;
use models::muscle_table::gait2d_muscles;
use proptest::prelude::*;

fn reference() -> toml::Value {
    include_str!("../../../data/gait2d_reference_cases.toml").parse().expect("reference file parses")
}

fn f(v: &toml::Value, k: &str) -> f64 {
    v[k].as_float().or_else(|| v[k].as_integer().map(|i| i as f64)).unwrap_or_else(|| panic!("field {k}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn muscle_cases_reproduced() {
    let muscles = gait2d_muscles();
    let cases = reference()["muscle_case"].as_array().unwrap().clone();
    assert_eq!(cases.len(), 16);
    let mut worst: f64 = 0.0;
    for c in &cases {
        let m = &muscles[c["muscle"].as_integer().unwrap() as usize];
        let q: Vec<f64> = c["joint_angles_rad"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
        let lmt = m.l0 - m.moment_arms.iter().zip(&q).map(|(d, q)| d * q).sum::<f64>();
        let (a, l, v) = (f(c, "a"), f(c, "Lce_norm"), f(c, "Lcedot_norm_per_s"));
        let out = m.hill.eval(a, l, v, lmt);
        for (what, got, want) in [
            ("Lmt", lmt, f(c, "Lmt_m")),
            ("imbalance", out.residual, f(c, "f_imbalance_norm")),
            ("F_see", out.force_n, f(c, "F_see_N")),
            ("F_ce", out.ce_force * m.hill.fmax, f(c, "F_ce_N")),
            ("P_ce", out.ce_power_w, f(c, "P_ce_W")),
        ] {
            let e = rel(got, want);
            assert!(e < 1e-9, "{} {what}: {got:.15e} vs {want:.15e} (rel {e:.2e})", m.hill.name);
            worst = worst.max(e);
        }
    }
    println!("muscle cases: largest relative deviation {worst:.2e}");
}

#[test]
fn activation_cases_reproduced() {
    let m = &gait2d_muscles()[0].hill;
    for c in reference()["activation_case"].as_array().unwrap() {
        let got = m.activation_rate(f(c, "u"), f(c, "a"));
        assert!((got - f(c, "adot")).abs() <= 1e-9 * f(c, "adot").abs().max(1.0), "{got} vs {}", f(c, "adot"));
    }
}

#[test]
fn static_equilibrium_matches_sanity_table() {
    // gait2d.md §8.7: L̃ at q = 0, ṽ = 0, a = 1 and a = 0
    let expect = [
        (0.970, 1.120),
        (0.540, 0.885),
        (0.334, 0.836),
        (0.698, 1.169),
        (0.436, 0.958),
        (0.842, 1.213),
        (0.510, 0.955),
        (0.642, 0.990),
    ];
    for (m, (l1, l0)) in gait2d_muscles().iter().zip(expect) {
        assert!((m.hill.static_equilibrium(1.0, m.l0) - l1).abs() < 1e-3, "{}", m.hill.name);
        assert!((m.hill.static_equilibrium(0.0, m.l0) - l0).abs() < 1e-3, "{}", m.hill.name);
    }
}

#[test]
fn invalid_parameters_are_named() {
    let mut m = gait2d_muscles()[4].hill.clone();
    m.tdeact = 0.005;
    let e = m.validate().unwrap_err().to_string();
    assert!(e.contains("vasti_r") && e.contains("Tdeact_s"), "{e}");
    m.tdeact = 0.03;
    m.fast_twitch = 1.2;
    assert!(m.validate().unwrap_err().to_string().contains("fast_twitch_fraction"));
    m.fast_twitch = 0.5;
    m.lceopt = f64::NAN;
    assert!(m.validate().unwrap_err().to_string().contains("Lceopt_m"));
}

/// (u, a, l̃, ṽ, L_mt) → (ȧ, residual, F_see, P_ce) of one muscle.
struct MuscleFn(HillMuscle);

impl VectorFn for MuscleFn {
    fn n_in(&self) -> usize {
        5
    }
    fn n_out(&self) -> usize {
        4
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        let o = self.0.eval(x[1], x[2], x[3], x[4]);
        y[0] = self.0.activation_rate(x[0], x[1]);
        y[1] = o.residual;
        y[2] = o.force_n;
        y[3] = o.ce_power_w;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn muscle_derivatives_match_finite_differences(
        k in 0usize..16, u in 0.0f64..1.0, a in 0.0f64..1.0, l in 0.3f64..1.8,
        v in prop_oneof![-12.0f64..-1e-3, 1e-3f64..12.0], dl in prop_oneof![-0.05f64..-1e-3, 1e-3f64..0.05],
    ) {
        let pm = &gait2d_muscles()[k];
        let fun = SingleWidth(MuscleFn(pm.hill.clone()));
        // L_mt around the slack length of the tendon at this fibre length
        let lmt = pm.hill.see_slack + l * pm.hill.lceopt + dl;
        let x = [u, a, l, v, lmt];
        // F–V, PEE and SEE switch at ṽ = 0 and at the slack lengths (C¹, not C²): the
        // strategies keep ṽ and the tendon elongation away from zero
        prop_assume!((l - pm.hill.pee_slack).abs() > 1e-3);
        let (mut yv, mut jac) = ([0.0; 4], [0.0; 20]);
        fun.jacobian(&x, &mut yv, &mut jac);
        let scale = jac.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let rj = check::check_jacobian(&fun, &x, &FdOptions::default());
        prop_assert!(rj.max_abs <= 1e-6 * scale, "{}", rj);
        let w = [0.3, 1.0, 1e-3, 1e-2];
        let mut h = [0.0; 25];
        fun.hessian(&x, &w, &mut h);
        let hs = h.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let rh = check::check_hessian(&fun, &x, &w, &FdOptions::default());
        prop_assert!(rh.max_abs <= 1e-4 * hs, "{}", rh);
    }
}
