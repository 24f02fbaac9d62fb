//! Property tests of the energy models: AD against central differences, smoothness of the
//! continuous model across ṽ = 0 and u = a (and detection of the original's kinks), and
//! the ε → 0 limit.

use ad::check::{self, FdOptions};
use ad::{Evaluator, Scalar, SingleWidth, VectorFn};
use models::metabolics::*;
use proptest::prelude::*;

/// An energy model as a local function of (u, a, l̃, ṽ, F̃, F_iso) → (ḣ_AM, ḣ_SL, ẇ, Ė).
/// Its derivatives are taken through [`SingleWidth`]: one dual width per kind, instead of
/// the ~35 of the exact-width dispatch, for every model type these tests use (the property
/// is the model's, not the width's; `ad`'s tests compare the widths).
struct AsFn<M: EnergyModel>(M, MuscleEnergyParams);

impl<M: EnergyModel> VectorFn for AsFn<M> {
    fn n_in(&self) -> usize {
        6
    }
    fn n_out(&self) -> usize {
        4
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        let s = MuscleState {
            excitation: x[0],
            activation: x[1],
            lce_norm: x[2],
            vce_norm: x[3],
            fce_norm: x[4],
            fiso: x[5],
        };
        let r = self.0.rate(&self.1, &s);
        y.copy_from_slice(&[r.activation_maintenance, r.shortening_lengthening, r.work, r.total]);
    }
}

/// f(x0 + scale ∘ z): a change of variables for finite differences.
/// Input 5 (F_iso) is not free: it is the Gaussian force–length factor of input 2 (l̃).
struct Scaled<F> {
    inner: F,
    x0: [f64; 6],
    scale: [f64; 6],
    width: f64,
}

impl<F: VectorFn> VectorFn for Scaled<F> {
    fn n_in(&self) -> usize {
        6
    }
    fn n_out(&self) -> usize {
        self.inner.n_out()
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let mut x: Vec<D> = (0..6).map(|k| z[k] * self.scale[k] + self.x0[k]).collect();
        let dl = (x[2] - 1.0) / self.width;
        x[5] = (-(dl * dl)).exp();
        self.inner.eval(&x, y)
    }
}

fn params(ft: f64) -> MuscleEnergyParams {
    MuscleEnergyParams {
        fmax: 3000.0,
        lceopt: 0.1,
        mass: 3000.0 / 0.25e6 * 1059.7 * 0.1,
        fast_twitch: ft,
        vmax_ft: 12.0,
        arel: 0.25,
        gmax: 1.5,
    }
}

const EPS: [f64; 3] = [1e-2, 1e-3, 1e-4];

/// |difference| ≤ tol · max(1, largest entry of the derivative matrix).
fn assert_close_scaled(rep: &check::CheckReport, matrix: &[f64], tol: f64) -> Result<(), TestCaseError> {
    let scale = matrix.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    prop_assert!(rep.max_abs <= tol * scale, "{} (scale {scale:.3e})", rep);
    Ok(())
}

/// The Jacobian (to 1e-6) and the Hessian of the outputs weighted by `w` (to 1e-4) of
/// `fun` at its origin equal central differences, relative to the matrices' scale.
fn derivatives_match_differences<F: VectorFn>(fun: &SingleWidth<F>, w: [f64; 4]) -> Result<(), TestCaseError> {
    let z = [0.0; 6];
    let o = FdOptions::default();
    let mut y = [0.0; 4];
    let mut jac = [0.0; 24];
    fun.jacobian(&z, &mut y, &mut jac);
    assert_close_scaled(&check::check_jacobian(fun, &z, &o), &jac, 1e-6)?;
    let mut h = [0.0; 36];
    fun.hessian(&z, &w, &mut h);
    assert_close_scaled(&check::check_hessian(fun, &z, &w, &o), &h, 1e-4)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// CONT18's gradient and Hessian equal central finite differences over the
    /// physiological ranges, for each ε, with F_iso the Gaussian force–length curve of l̃
    /// (so that l̃ = 1 is the C¹ switch it is in a real muscle). The check runs in coordinates scaled by the local
    /// length scale of each smoothing (√(ṽ² + ε²) for ṽ, √(d² + ε²) for u and a), so that
    /// one step size resolves both the ε-wide kinks and the smooth regions.
    #[test]
    fn cont18_derivatives_match_finite_differences(
        u in 0.0f64..1.0, a in 0.0f64..1.0, l in 0.3f64..1.8, v in -12.0f64..12.0,
        f in 0.0f64..1.5, width in 0.4f64..1.5, ft in 0.0f64..1.0, ei in 0usize..3,
        pm in proptest::bool::ANY,
    ) {
        let eps = EPS[ei];
        let fiso = (-((l - 1.0) / width).powi(2)).exp();
        let mut m = Continuous2018::new(eps);
        if pm { m.work_form = WorkForm::PowerMax; }
        let p = params(ft);
        let x0 = [u, a, l, v, f, fiso];
        let s_ua = (((a - u) / 2.0).powi(2) + eps * eps).sqrt().min(1.0);
        let mut scale = [s_ua, s_ua, 1.0, (v * v + eps * eps).sqrt().min(1.0), 1.0, 1.0];
        if pm {
            let (kw, wbar) = (p.k_w(), -f * v * p.k_w());
            let sw = (wbar * wbar + eps * eps).sqrt();
            scale[3] = scale[3].min(sw / (kw * f.max(1e-3)));
            scale[4] = (sw / (kw * v.abs().max(1e-3))).min(1.0);
        }
        let fun = SingleWidth(Scaled { inner: AsFn(m, p), x0, scale, width });
        // Second derivatives jump at l̃ = 1 (F_iso,1 switches to the Gaussian: C¹, not C²)
        // and at the ST cap; differences straddling them are not comparable.
        let v_s = 0.5 * (v - (v * v + eps * eps).sqrt());
        let cap = -v_s * 100.0 / 4.8 * (1.0 - ft);
        prop_assume!((l - 1.0).abs() > 1e-3 && (cap - 100.0).abs() > 1.0);
        // The Hessian of the heat terms only when the work is a smooth max of the power:
        // its curvature, k_w²/ε in the unscaled variables, is beyond what second differences
        // resolve in double precision.
        derivatives_match_differences(&fun, [1.0, 0.7, if pm { 0.0 } else { 1.0 }, 0.0])?;
    }

    /// Every other model's AD Jacobian equals central differences (away from the measure-
    /// zero switch points of the published, unsmoothed forms).
    #[test]
    fn every_model_derivative_matches_finite_differences(
        u in 0.01f64..1.0, a in 0.01f64..1.0, l in 0.3f64..1.8, v in -10.0f64..10.0,
        f in 0.0f64..1.5, fiso in 0.05f64..1.0, ft in 0.0f64..1.0, which in 0usize..PRESET_NAMES.len() + 1,
    ) {
        let name = if which == PRESET_NAMES.len() { "MIN97" } else { PRESET_NAMES[which] };
        let model = AnyEnergyModel::from_name(name, 1e-2).unwrap();
        let fun = SingleWidth(AsFn(model, params(ft)));
        let x = [u, a, l, v, f, fiso];
        // Stay clear of kinks by more than the step, where the one-sided slopes differ.
        prop_assume!((u - a).abs() > 1e-4 && v.abs() > 1e-4 && (l - 1.0).abs() > 1e-4 && (l - 0.5).abs() > 1e-4 && (l - 1.5).abs() > 1e-4);
        let mut y = [0.0; 4];
        let mut jac = [0.0; 24];
        fun.jacobian(&x, &mut y, &mut jac);
        prop_assert!(y.iter().all(|v| v.is_finite()), "{name}: non-finite rate {:?}", y);
        let rep = check::check_jacobian(&fun, &x, &FdOptions { rel_step: 1e-7, ..Default::default() });
        // Kinks inside the cap or floor are crossed with probability ~1e-6; the tolerance is
        // relative to the matrix scale.
        let scale = jac.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        prop_assert!(rep.max_abs <= 1e-5 * scale, "{name}: {rep}");
    }

    /// CONT18TRC's gradient and Hessian equal central differences across its recruitment
    /// switch a = 1 − f_FT (within a few widths of it), for each width and ε, in
    /// coordinates scaled as for CONT18, the activation also by √(x² + ε_r²).
    #[test]
    fn cont18trc_derivatives_match_finite_differences_across_the_switch(
        u in 0.0f64..1.0, dx in -4.0f64..4.0, l in 0.3f64..1.8, v in -12.0f64..12.0,
        f in 0.0f64..1.5, width in 0.4f64..1.5, ft in 0.1f64..0.9, ei in 0usize..3, wi in 0usize..3,
    ) {
        let (eps, er) = (EPS[ei], [3e-2, 1e-2, 1e-3][wi]);
        let a = (1.0 - ft + dx * er).clamp(0.0, 1.0);
        let x = a - (1.0 - ft);
        let fiso = (-((l - 1.0) / width).powi(2)).exp();
        let m = Continuous2018 { recruitment: ContinuousRecruitment::Smooth { width: er }, ..Continuous2018::new(eps) };
        let p = params(ft);
        let x0 = [u, a, l, v, f, fiso];
        let s_ua = (((a - u) / 2.0).powi(2) + eps * eps).sqrt().min(1.0);
        let s_a = s_ua.min((x * x + er * er).sqrt());
        let scale = [s_ua, s_a, 1.0, (v * v + eps * eps).sqrt().min(1.0), 1.0, 1.0];
        let fun = SingleWidth(Scaled { inner: AsFn(m, p), x0, scale, width });
        let v_s = 0.5 * (v - (v * v + eps * eps).sqrt());
        let cap = -v_s * 100.0 / 4.8 * (1.0 - ft);
        prop_assume!((l - 1.0).abs() > 1e-3 && (cap - 100.0).abs() > 1.0);
        derivatives_match_differences(&fun, [1.0, 0.7, 1.0, 0.0])?;
    }

    /// As its width ε_r → 0, CONT18TRC tends to CONT18TR away from the switch: the
    /// fast-twitch weight is within ε_r²/(4x²) of the threshold's at x = a − (1 − f_FT).
    #[test]
    fn cont18trc_tends_to_the_threshold_away_from_the_switch(
        u in 0.05f64..1.0, a in 0.05f64..1.0, l in 0.3f64..1.8, v in -12.0f64..12.0,
        f in 0.0f64..1.5, fiso in 0.05f64..1.0, ft in 0.05f64..0.95,
    ) {
        let x = a - (1.0 - ft);
        prop_assume!(x.abs() > 0.02);
        let p = params(ft);
        let s = MuscleState { excitation: u, activation: a, lce_norm: l, vce_norm: v, fce_norm: f, fiso };
        let eps = 1e-3;
        let tr = Continuous2018 { recruitment: ContinuousRecruitment::Threshold, ..Continuous2018::new(eps) };
        let threshold = tr.rate(&p, &s).total;
        // the fast-twitch terms' size: 128·f_FT·S (maintenance) and α_FT·f_FT·|ṽ|·S (shortening)
        let ft_terms = 1.5 * ft * (128.0 + 153.0 / 12.0 * v.abs());
        let mut last = f64::INFINITY;
        for width in [1e-2, 1e-3, 1e-4] {
            let trc = Continuous2018 { recruitment: ContinuousRecruitment::Smooth { width }, ..Continuous2018::new(eps) };
            let e = (trc.rate(&p, &s).total - threshold).abs();
            prop_assert!(e <= ft_terms * width * width / (4.0 * x * x) + 1e-12, "width {width}: off by {e}");
            prop_assert!(e <= last, "width {width}: {e} after {last}");
            last = e;
        }
    }

    /// As ε → 0, CONT18 tends to the original model with A² lengthening heat (constant
    /// fibre fractions, no floor) with an error of order ε.
    #[test]
    fn cont18_tends_to_original_with_order_eps(
        u in 0.05f64..1.0, a in 0.05f64..1.0, l in 0.3f64..1.8, v in -12.0f64..12.0,
        f in 0.0f64..1.5, fiso in 0.05f64..1.0, ft in 0.0f64..1.0,
    ) {
        let p = params(ft);
        let s = MuscleState { excitation: u, activation: a, lce_norm: l, vce_norm: v, fce_norm: f, fiso };
        let limit = Umberger::continuous_limit().rate(&p, &s).total;
        for eps in EPS {
            let e = Continuous2018::new(eps).rate(&p, &s).total;
            // each smoothed quantity is biased by at most ε/2 times coefficients of
            // order 10² (heat rates) and k_w·F̃ ≈ 350 (work)
            prop_assert!((e - limit).abs() <= 1e3 * eps, "eps {eps}: {e} vs limit {limit}");
        }
    }
}

/// Jump of the AD gradient of Ė with respect to input `k` across a switch at `x0`, where
/// input `k` is displaced by ±δ (or, with `shift_u`, u − a = ±δ).
fn gradient_jump<M: EnergyModel>(m: &M, x0: [f64; 6], k: usize, delta: f64) -> f64 {
    let fun = SingleWidth(AsFn(m, params(0.45)));
    let grad = |x: [f64; 6]| {
        let (mut y, mut j) = ([0.0; 4], [0.0; 24]);
        fun.jacobian(&x, &mut y, &mut j);
        j[18..24].to_vec() // ∂Ė/∂x
    };
    let (mut xp, mut xm) = (x0, x0);
    xp[k] += delta;
    xm[k] -= delta;
    grad(xp).iter().zip(grad(xm)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

/// The C¹ test: the gradient jump across the switch must vanish like δ.
fn is_c1_across<M: EnergyModel>(m: &M, x0: [f64; 6], k: usize) -> bool {
    let jumps: Vec<f64> = [1e-6, 1e-8, 1e-10].iter().map(|&d| gradient_jump(m, x0, k, d)).collect();
    jumps[2] < 1e-3 && jumps[2] < 0.05 * jumps[0].max(1e-300) + 1e-6
}

#[test]
fn continuous_model_is_c1_and_the_original_is_not() {
    // switch 1: ṽ = 0 (u = 0.7 > a = 0.4); switch 2: u = a (ṽ = −1)
    let at_v0 = [0.7, 0.4, 0.95, 0.0, 0.6, 0.9];
    let at_ua = [0.5, 0.5, 0.95, -1.0, 0.6, 0.9];
    for eps in EPS {
        let c = Continuous2018::new(eps);
        assert!(is_c1_across(&c, at_v0, 3), "CONT18 (eps {eps}) has a derivative jump at v = 0");
        assert!(is_c1_across(&c, at_ua, 0), "CONT18 (eps {eps}) has a derivative jump at u = a");
        assert!(is_c1_across(&c, at_ua, 1), "CONT18 (eps {eps}) has a derivative jump at u = a (in a)");
    }
    let umb = Umberger::umb10();
    assert!(!is_c1_across(&umb, at_v0, 3), "the test failed to see UMB10's jump at v = 0");
    assert!(!is_c1_across(&umb, at_ua, 0), "the test failed to see UMB10's jump at u = a");
    // and the jump it sees is the analytic one: ∂ḣ_SL/∂ṽ from −(α_ST f_ST + α_FT f_FT)A²S
    // to α_L·A·S, plus the work slope F̃·k_w, at A = u = 0.7
    let (ft, big_a, s) = (0.45, 0.7, 1.5);
    let expected =
        (20.8333333333 * (1.0 - ft) + 12.75 * ft) * big_a * big_a * s + 6.25 * big_a * s + 0.6 * params(ft).k_w();
    let jump = gradient_jump(&umb, at_v0, 3, 1e-10);
    assert!((jump - expected).abs() < 1e-3 * expected, "jump {jump} vs analytic {expected}");
}

/// The smoothed threshold recruitment is C¹ across its switch a = 1 − f_FT; the authors'
/// threshold is not (the test sees its jump).
#[test]
fn smoothed_threshold_recruitment_is_c1_and_the_threshold_is_not() {
    // f_FT = 0.45 (gradient_jump's muscle): the switch is at a = 0.55
    let at_switch = [0.7, 0.55, 0.95, -1.0, 0.6, 0.9];
    for width in [3e-2, 1e-2, 1e-3] {
        let m = Continuous2018 { recruitment: ContinuousRecruitment::Smooth { width }, ..Continuous2018::new(1e-2) };
        assert!(is_c1_across(&m, at_switch, 1), "CONT18TRC (width {width}) has a derivative jump in a");
    }
    let tr = Continuous2018 { recruitment: ContinuousRecruitment::Threshold, ..Continuous2018::new(1e-2) };
    assert!(!is_c1_across(&tr, at_switch, 1), "the test failed to see CONT18TR's jump at a = 1 − f_FT");
    // the preset and its width
    let named = AnyEnergyModel::from_name("cont18trc:0.01", 1e-3).unwrap();
    assert_eq!(named.name(), "CONT18TRC");
    let AnyEnergyModel::Continuous(c) = named else { panic!("not the continuous model") };
    assert_eq!(c.recruitment, ContinuousRecruitment::Smooth { width: 0.01 });
    let AnyEnergyModel::Continuous(c) = AnyEnergyModel::from_name("CONT18TRC", 1e-3).unwrap() else { panic!() };
    assert_eq!(c.recruitment, ContinuousRecruitment::Smooth { width: DEFAULT_RECRUITMENT_WIDTH });
    for bad in ["CONT18TRC:0", "CONT18TRC:wide", "CONT18TRCX"] {
        assert!(AnyEnergyModel::from_name(bad, 1e-3).is_err(), "{bad}");
    }
}

#[test]
fn bad_input_is_an_error_not_a_nan() {
    let p = params(0.5);
    let good = MuscleState { excitation: 0.5, activation: 0.5, lce_norm: 1.0, vce_norm: 0.0, fce_norm: 0.5, fiso: 1.0 };
    let m = AnyEnergyModel::from_name("CONT18", 1e-3).unwrap();
    assert!(m.rate_checked(&p, &good).is_ok());
    let e = m.rate_checked(&p, &MuscleState { activation: f64::NAN, ..good }).unwrap_err().to_string();
    assert!(e.contains("activation") && e.contains("finite"), "{e}");
    let e = m.rate_checked(&p, &MuscleState { activation: -0.1, ..good }).unwrap_err().to_string();
    assert!(e.contains("activation") && e.contains("[0, 1]"), "{e}");
    let e = m.rate_checked(&p, &MuscleState { lce_norm: 0.0, ..good }).unwrap_err().to_string();
    assert!(e.contains("lce_norm"), "{e}");
    let e = m.rate_checked(&MuscleEnergyParams { mass: -1.0, ..p }, &good).unwrap_err().to_string();
    assert!(e.contains("mass"), "{e}");
    let e = AnyEnergyModel::from_name("UMB11", 1e-3).unwrap_err().to_string();
    assert!(e.contains("UMB11") && e.contains("UMB10") && e.contains("CONT18"), "{e}");
    assert!(AnyEnergyModel::from_name("CONT18", 0.0).is_err());
    assert!(AnyEnergyModel::from_name("cont18", 1e-3).is_ok());
}

#[test]
fn whole_body_rate_integrates_and_validates() {
    let p = vec![params(0.5), params(0.2)];
    let s = MuscleState { excitation: 0.5, activation: 0.5, lce_norm: 1.0, vce_norm: 0.0, fce_norm: 0.5, fiso: 1.0 };
    let states = vec![vec![s, s]; 10];
    let q = Quadrature::uniform_periodic(10, 2.0);
    let m = Umberger::umb10();
    let r = whole_body_rate(&m, &p, &states, &q, 75.0).unwrap();
    let per = m.rate(&p[0], &s).total * p[0].mass + m.rate(&p[1], &s).total * p[1].mass;
    assert!((r.rate_w_per_kg - per / 75.0).abs() < 1e-12);
    assert!((cost_of_transport(r.rate_w_per_kg, 1.25).unwrap() - per / 75.0 / 1.25).abs() < 1e-12);
    let mut bad = states.clone();
    bad[3][1].vce_norm = f64::NAN;
    let e = whole_body_rate(&m, &p, &bad, &q, 75.0).unwrap_err().to_string();
    assert!(e.contains("muscle 1") && e.contains("node 3"), "{e}");
    assert!(whole_body_rate(&m, &p, &states, &Quadrature::uniform_periodic(9, 2.0), 75.0).is_err());
    assert!(whole_body_rate(&m, &p, &states, &q, 0.0).is_err());
    assert!(cost_of_transport(1.0, 0.0).is_err());
    let t: Vec<f64> = (0..10).map(|k| k as f64 * 0.2).collect();
    assert!((Quadrature::trapezoid(&t).duration() - 1.8).abs() < 1e-12);
}
