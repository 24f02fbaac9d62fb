use super::step::active_set_diverges;
use super::*;
use crate::fixed::FixedProblem;
use crate::kkt::KktOrder;
use crate::nlp::NlpBounds;
use crate::qp::Csc;
use ad::Pattern;

/// Bounds of variables only (no inequality rows), for the tests' equality-constrained
/// problems.
fn var_bounds<'a>(xl: &'a [f64], xu: &'a [f64], g: &'a [f64]) -> NlpBounds<'a> {
    NlpBounds { x_lower: xl, x_upper: xu, g_lower: g, g_upper: g }
}

#[test]
fn only_a_round_that_grows_past_the_floor_ends_an_attempt() {
    // the first round's change says nothing about divergence, however large
    assert!(!active_set_diverges(None, 1800));
    // measured pattern of failed attempts: 37, 424, 1670, ...
    assert!(active_set_diverges(Some(37), 424));
    // large but shrinking rounds are a set settling
    assert!(!active_set_diverges(Some(1670), 1091));
    // growth below the floor is the usual node-by-node settling
    assert!(!active_set_diverges(Some(20), 90));
}

/// The derivatives of min ½(x0² + x1²) − x0 s.t. x0 + x1 = 1: Hessian pattern and
/// values, Jacobian pattern and matrix.
fn two_variable_qp() -> (Pattern, [f64; 2], Pattern, Csc) {
    let hpat = Pattern::from_entries(2, 2, [(0, 0), (1, 1)]);
    let jpat = Pattern::from_entries(1, 2, [(0, 0), (0, 1)]);
    let jac = Csc { nrows: 1, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 0], values: vec![1.0, 1.0] };
    (hpat, [1.0, 1.0], jpat, jac)
}

/// min ½(x0² + x1²) − x0 s.t. x0 + x1 = 1, x1 ≥ 0.8 (active): the Newton step from
/// any point lands on the solution (0.2, 0.8) with λ = 0.8.
#[test]
fn newton_step_of_a_quadratic_program_is_its_solution() {
    let (hpat, hvals, jpat, jac) = two_variable_qp();
    let (xl, xu) = ([-10.0, 0.8], [10.0, 10.0]);
    let x = [0.5, 0.8 + 1e-9];
    let b = var_bounds(&xl, &xu, &[1.0]);
    let fixed = FixedProblem { bounds: b, scale: &[1.0, 1.0], jpat: &jpat, hpat: &hpat };
    let active = ActiveSet::at(&fixed, &x, &[x[0] + x[1]], 1e-6);
    assert_eq!(active.var, vec![0, -1]);
    let mut sys = NewtonSystem::new(active, &hpat, &jpat, KktOrder::DualFirst).unwrap();
    let mut last = 0.0;
    let (delta_w, _) = sys.factorise(&hvals, &jac.values, &mut last, 0.0).unwrap();
    assert_eq!(delta_w, 0.0);
    let grad = [x[0] - 1.0, x[1]];
    let resid = [x[0] + x[1] - 1.0];
    let it = Iterate { x: &x, f: 0.0, c: &[x[0] + x[1]], grad: &grad, jac: &jac, hvals: &hvals };
    let sol = sys.solve(&it, &hpat, &resid, &b).unwrap();
    let (d, lambda) = sys.unpack(&sol, &x, &b);
    assert!((x[0] + d[0] - 0.2).abs() < 1e-9 && (x[1] + d[1] - 0.8).abs() < 1e-12, "{d:?}");
    // stationarity in x0: (x0 − 1) + λ = 0 at x0 = 0.2
    assert!((lambda[0] - 0.8).abs() < 1e-9, "{lambda:?}");
    // the bound multiplier of x1: x1 + λ = 1.6 > 0, so the bound is rightly held
    let mut rg: Vec<f64> = (0..2).map(|j| grad[j] + sym_upper_mul(&hpat, &hvals, &d)[j]).collect();
    jac.tmul_add(&lambda, &mut rg);
    let c_lin = [1.0];
    let facts = StepFacts { x: &x, d: &d, reduced_grad: &rg, c_lin: &c_lin, lambda: &lambda };
    assert!(sys.active.contradicted_by(&facts, &b, 1e-9).is_none());
}

#[test]
fn a_bound_with_a_wrong_sign_multiplier_is_released_and_a_crossed_one_is_held() {
    let active = ActiveSet { var: vec![-1, 0], row: vec![] };
    let facts = StepFacts { x: &[0.0, 0.5], d: &[0.0, -1.0], reduced_grad: &[-2.0, 0.0], c_lin: &[], lambda: &[] };
    let next = active.contradicted_by(&facts, &var_bounds(&[0.0, 0.0], &[1.0, 1.0], &[]), 1e-9).unwrap();
    assert_eq!(next.var, vec![0, -1]);
}

/// W = diag(1, −2), J = [1, 0], the row held: the free direction x1 has negative
/// curvature, so any shift above 2 gives the inertia of a minimum.
fn negative_curvature_system() -> NewtonSystem {
    let hpat = Pattern::from_entries(2, 2, [(0, 0), (1, 1)]);
    let jpat = Pattern::from_entries(1, 2, [(0, 0)]);
    let active = ActiveSet { var: vec![0, 0], row: vec![2] };
    NewtonSystem::new(active, &hpat, &jpat, KktOrder::DualFirst).unwrap()
}

#[test]
fn a_negative_curvature_on_the_null_space_is_shifted_away() {
    let mut sys = negative_curvature_system();
    let mut last = 0.0;
    let (delta_w, f) = sys.factorise(&[1.0, -2.0], &[1.0], &mut last, 0.0).unwrap();
    assert!(delta_w > 2.0 && f > 1 && last == delta_w, "δ_w = {delta_w}, {f} factorisations");
}

#[test]
fn a_failed_proximal_shift_is_followed_by_a_third_of_the_last_shift() {
    // a proximal shift of 0.01 and a last shift of 9: 0.01 fails, 3 = 9 / 3 works (the
    // ladder from 0.01 would try 0.08, 0.64 and 5.12)
    let mut sys = negative_curvature_system();
    let mut last = 9.0;
    let (delta_w, f) = sys.factorise(&[1.0, -2.0], &[1.0], &mut last, 0.01).unwrap();
    assert!((delta_w - 3.0).abs() < 1e-12 && f == 2 && last == delta_w, "δ_w = {delta_w}, {f} factorisations");
}

/// A cached system serves an active set of the same structure held at other sides,
/// with the solution a freshly built system gives; another structure is built.
#[test]
fn the_cache_reuses_a_system_for_the_same_structure_and_builds_another() {
    let (hpat, hvals, jpat, jac) = two_variable_qp();
    let build = |active: &ActiveSet| NewtonSystem::new(active.clone(), &hpat, &jpat, KktOrder::AmdCurvedFirst);
    let solve = |sys: &mut NewtonSystem, x: &[f64], xl: &[f64], xu: &[f64]| {
        let mut last = 0.0;
        sys.factorise(&hvals, &jac.values, &mut last, 0.0).unwrap();
        let grad = [x[0] - 1.0, x[1]];
        let b = var_bounds(xl, xu, &[1.0]);
        let it = Iterate { x, f: 0.0, c: &[x[0] + x[1]], grad: &grad, jac: &jac, hvals: &hvals };
        let sol = sys.solve(&it, &hpat, &[x[0] + x[1] - 1.0], &b).unwrap();
        sys.unpack(&sol, x, &b)
    };
    let mut cache = SystemCache::new(2);
    let at_lower = ActiveSet { var: vec![0, -1], row: vec![2] };
    assert!(cache.select(&at_lower, || build(&at_lower)).unwrap());
    // x1 held at its upper bound 0.3 instead: same structure, no new system
    let at_upper = ActiveSet { var: vec![0, 1], row: vec![2] };
    assert!(!cache.select(&at_upper, || panic!("the structure is cached")).unwrap());
    let (x, xl, xu) = ([0.5, 0.2], [-10.0, -10.0], [10.0, 0.3]);
    let cached = solve(cache.current().unwrap(), &x, &xl, &xu);
    let fresh = solve(&mut build(&at_upper).unwrap(), &x, &xl, &xu);
    assert_eq!(cached, fresh);
    assert!((x[1] + cached.0[1] - 0.3).abs() < 1e-12 && (x[0] + cached.0[0] - 0.7).abs() < 1e-9, "{cached:?}");
    // both variables free: another structure
    let free = ActiveSet { var: vec![0, 0], row: vec![2] };
    assert!(cache.select(&free, || build(&free)).unwrap());
    // capacity 2: the first structure is still there, a third one evicts the oldest
    assert!(!cache.select(&at_lower, || panic!("still cached")).unwrap());
    let none_held = ActiveSet { var: vec![0, 0], row: vec![0] };
    assert!(cache.select(&none_held, || build(&none_held)).unwrap());
    assert!(cache.select(&free, || build(&free)).unwrap());
}
