//! The assembled NLP derivatives against finite differences on small meshes, and an
//! optimal control problem with a known analytic solution.

use ad::check::{self, FdOptions};
use ad::Scalar;
use models::{Layout, Model, VarInfo};
use solvers::{Nlp, NoObserver, Sqp, SqpSettings};
use transcription::{
    Boundary, EndpointGoal, Goal, IntervalPoint, NodeGoal, OcpProblem, PathConstraint, Scheme, StateMap,
};

/// A damped pendulum on a cart-free pivot with a torque, plus a nonlinear "muscle-like"
/// first-order state: x = [θ, ω, a], u = [e, τ].
struct Pendulum {
    layout: Layout,
    /// The residual as three elements (structured derivatives), or one dense block.
    structured: bool,
}

impl Pendulum {
    fn structured() -> Self {
        Self { structured: true, ..Self::new() }
    }
    fn new() -> Self {
        Self {
            structured: false,
            layout: Layout {
                states: vec![
                    VarInfo::new("theta", -10.0, 10.0, 1.0),
                    VarInfo::new("omega", -20.0, 20.0, 5.0),
                    VarInfo::new("a", 0.0, 1.0, 1.0),
                ],
                controls: vec![VarInfo::new("e", 0.0, 1.0, 1.0), VarInfo::new("tau", -5.0, 5.0, 2.0)],
                residuals: vec![
                    VarInfo::new("kin", 0.0, 0.0, 1.0),
                    VarInfo::new("dyn", 0.0, 0.0, 10.0),
                    VarInfo::new("act", 0.0, 0.0, 1.0),
                ],
            },
        }
    }
}

impl Model for Pendulum {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        f[0] = xd[0] - x[1];
        f[1] = xd[1] * 0.25 + x[0].sin() * 9.81 * 0.5 + x[1] * 0.1 - u[1] - x[2] * x[2] * 3.0;
        f[2] = xd[2] - (u[0] - x[2]) * (u[0] * 20.0 + 10.0);
    }
    fn elements(&self) -> Option<std::sync::Arc<ad::ElementSum>> {
        if !self.structured {
            return None;
        }
        // point [θ, ω, a | θ̇, ω̇, ȧ | e, τ]
        let probes = |k: usize| vec![vec![0.3; k], (0..k).map(|i| 0.1 * i as f64 - 0.4).collect()];
        let el = vec![
            ad::Element::new(KinRow, vec![3, 1], vec![0], &probes(2)),
            ad::Element::new(DynRow, vec![4, 0, 1, 7, 2], vec![1], &probes(5)),
            ad::Element::new(ActRow, vec![5, 6, 2], vec![2], &probes(3)),
        ];
        Some(std::sync::Arc::new(ad::ElementSum::new(8, 3, el)))
    }
}

/// The pendulum's residual rows as elements: θ̇ − ω.
struct KinRow;
impl ad::VectorFn for KinRow {
    fn n_in(&self) -> usize {
        2
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, v: &[D], y: &mut [D]) {
        y[0] = v[0] - v[1];
    }
}
/// The dynamics row on [ω̇, θ, ω, τ, a].
struct DynRow;
impl ad::VectorFn for DynRow {
    fn n_in(&self) -> usize {
        5
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, v: &[D], y: &mut [D]) {
        y[0] = v[0] * 0.25 + v[1].sin() * 9.81 * 0.5 + v[2] * 0.1 - v[3] - v[4] * v[4] * 3.0;
    }
}
/// The activation row on [ȧ, e, a].
struct ActRow;
impl ad::VectorFn for ActRow {
    fn n_in(&self) -> usize {
        3
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, v: &[D], y: &mut [D]) {
        y[0] = v[0] - (v[1] - v[2]) * (v[1] * 20.0 + 10.0);
    }
}

struct Effort;
impl Goal<Pendulum> for Effort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &Pendulum, p: &IntervalPoint<'_, D>) -> D {
        p.u[1] * p.u[1] + p.x[2] * p.x[2] * p.x[0].cos() + p.xdot[1] * p.xdot[1] * 0.01
    }
}

/// A nonlinear path constraint: a power-like limit on ω·τ and a bound on θ̇ + a.
struct PowerLimit;
impl PathConstraint<Pendulum> for PowerLimit {
    fn name(&self) -> &str {
        "power"
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(-2.0, 2.0), (f64::NEG_INFINITY, 5.0)]
    }
    fn eval<D: Scalar>(&self, _: &Pendulum, p: &IntervalPoint<'_, D>, g: &mut [D]) {
        g[0] = p.x[1] * p.u[1];
        g[1] = p.xdot[0] + p.x[2] * p.x[2];
    }
}

/// An endpoint term coupling the first and last nodes and the duration.
struct EndCost;
impl EndpointGoal<Pendulum> for EndCost {
    fn name(&self) -> &str {
        "end"
    }
    fn value<D: Scalar>(&self, _: &Pendulum, first: (&[D], &[D]), last: (&[D], &[D]), t: D) -> D {
        (last.0[0] - first.0[0]) * (last.0[0] - first.0[0]) + t * t * 0.3 + last.1[1] * first.0[1]
    }
}

/// A node-dependent tracking term: θ_k follows sin(k), plus a coupling of ω and a whose
/// weight grows along the mesh. It ignores the controls.
struct Track;
impl NodeGoal<Pendulum> for Track {
    fn name(&self) -> &str {
        "track"
    }
    fn value<D: Scalar>(&self, _: &Pendulum, node: usize, nodes: usize, x: &[D], _u: &[D]) -> D {
        let target = (node as f64).sin();
        (x[0] - target) * (x[0] - target) + x[1] * x[2] * ((node + 1) as f64 / nodes as f64)
    }
}

fn problem(scheme: Scheme, periodic: bool, nodes: usize) -> OcpProblem<Pendulum> {
    problem_of(Pendulum::new(), scheme, periodic, nodes)
}

fn problem_of(model: Pendulum, scheme: Scheme, periodic: bool, nodes: usize) -> OcpProblem<Pendulum> {
    let mut p = OcpProblem::new(model, nodes, 1.0);
    p.scheme(scheme)
        .add_goal(Effort, 0.7)
        .add_regularization(0.01)
        .add_path_constraint(PowerLimit)
        .add_endpoint_goal(EndCost, 0.5)
        .add_node_goal(Track, 0.25);
    if periodic {
        // a signed permutation with shift (θ → θ + 2π, the rest unchanged but mapped)
        p.boundary(Boundary::Periodic(StateMap {
            x_index: vec![0, 1, 2],
            x_sign: vec![1.0, -1.0, 1.0],
            x_shift: vec![std::f64::consts::TAU, 0.0, 0.0],
            x_shift_per_second: vec![0.5, 0.0, 0.0],
            u_index: vec![0, 1],
        }));
    }
    p
}

fn check_all(scheme: Scheme, periodic: bool, convex: bool, free_duration: bool) {
    check_model(Pendulum::new(), scheme, periodic, convex, free_duration);
}

fn check_model(model: Pendulum, scheme: Scheme, periodic: bool, convex: bool, free_duration: bool) {
    let mut p = problem_of(model, scheme, periodic, 4);
    p.convexify_blocks(convex);
    if free_duration {
        p.set_duration_bounds(0.5, 2.0);
    }
    let mut t = p.transcribe().unwrap();
    let (n, m) = (t.n(), t.m());
    let o = FdOptions::default();
    for seed in 0..3 {
        // serial and parallel evaluation agree bit for bit
        {
            let y = t.random_guess(seed);
            let lambda: Vec<f64> = (0..m).map(|i| (i % 3) as f64 - 1.0).collect();
            let eval = |t: &transcription::Transcription<Pendulum>| {
                let mut jv = vec![0.0; t.jacobian_pattern().nnz()];
                let mut hv = vec![0.0; t.hessian_pattern().nnz()];
                t.jacobian_values(&y, &mut jv).unwrap();
                t.hessian_values(&y, 0.9, &lambda, &mut hv).unwrap();
                (jv, hv)
            };
            t.set_parallel(false);
            let serial = eval(&t);
            t.set_parallel(true);
            assert_eq!(serial, eval(&t), "serial and parallel derivatives differ");
        }
        let y = t.random_guess(seed);
        let lambda: Vec<f64> = (0..m).map(|i| ((i * 7 + seed as usize) % 5) as f64 - 2.0).collect();
        // Jacobian (dense comparison)
        let mut jv = vec![0.0; t.jacobian_pattern().nnz()];
        t.jacobian_values(&y, &mut jv).unwrap();
        let mut dense = vec![0.0; m * n];
        for (k, (i, j)) in t.jacobian_pattern().entries().enumerate() {
            dense[i * n + j] += jv[k];
        }
        let fd = check::fd_jacobian(|y, c| t.constraints(y, c).unwrap(), &y, m, &o);
        check::compare("assembled jacobian", &dense, &fd, n, &o).assert_ok();
        check::check_jacobian_pattern(|y, c| t.constraints(y, c).unwrap(), t.jacobian_pattern(), &y, 1e-9).unwrap();
        // gradient
        let mut g = vec![0.0; n];
        t.gradient(&y, &mut g).unwrap();
        let fdg = check::fd_jacobian(|y, f| f[0] = t.objective(y).unwrap(), &y, 1, &o);
        check::compare("gradient", &g, &fdg, n, &o).assert_ok();
        // Hessian of the Lagrangian
        let lag = |y: &[f64]| {
            let mut c = vec![0.0; m];
            t.constraints(y, &mut c).unwrap();
            0.9 * t.objective(y).unwrap() + c.iter().zip(&lambda).map(|(a, b)| a * b).sum::<f64>()
        };
        let mut hv = vec![0.0; t.hessian_pattern().nnz()];
        t.hessian_values(&y, 0.9, &lambda, &mut hv).unwrap();
        let mut hd = vec![0.0; n * n];
        for (k, (i, j)) in t.hessian_pattern().entries().enumerate() {
            hd[i * n + j] += hv[k];
            if i != j {
                hd[j * n + i] += hv[k];
            }
        }
        let fdh = check::fd_hessian(lag, &y, &o);
        check::compare("assembled hessian", &hd, &fdh, n, &FdOptions { rtol: 1e-5, atol: 1e-5, ..o }).assert_ok();
        check::check_hessian_pattern(lag, t.hessian_pattern(), &y, 1e-4).unwrap();
        // the convexified Hessian is PSD
        if convex {
            let mut cv = vec![0.0; hv.len()];
            t.convex_hessian_values(&y, 0.9, &lambda, 1e-8, &mut cv).unwrap().unwrap();
            let mut cd = nalgebra::DMatrix::<f64>::zeros(n, n);
            for (k, (i, j)) in t.hessian_pattern().entries().enumerate() {
                cd[(i, j)] += cv[k];
                if i != j {
                    cd[(j, i)] += cv[k];
                }
            }
            let min = nalgebra::SymmetricEigen::new(cd).eigenvalues.min();
            assert!(min > -1e-9, "convexified Hessian has eigenvalue {min}");
        }
    }
}

#[test]
fn derivatives_backward_euler_open() {
    check_all(Scheme::BackwardEuler, false, false, false);
}
#[test]
fn derivatives_backward_euler_periodic_mapped() {
    check_all(Scheme::BackwardEuler, true, true, false);
}
#[test]
fn derivatives_midpoint_open() {
    check_all(Scheme::Midpoint, false, true, false);
}
#[test]
fn derivatives_midpoint_periodic_mapped() {
    check_all(Scheme::Midpoint, true, false, false);
}
#[test]
fn derivatives_free_duration() {
    check_all(Scheme::BackwardEuler, true, true, true);
    check_all(Scheme::Midpoint, false, false, true);
}
#[test]
fn derivatives_structured_model() {
    check_model(Pendulum::structured(), Scheme::BackwardEuler, true, true, false);
    check_model(Pendulum::structured(), Scheme::Midpoint, false, false, false);
}
#[test]
fn derivatives_structured_model_free_duration() {
    // the element-wise path with rates over T (ad::ElementSum::with_rates_over_duration)
    check_model(Pendulum::structured(), Scheme::BackwardEuler, true, true, true);
    check_model(Pendulum::structured(), Scheme::BackwardEuler, true, false, true);
    check_model(Pendulum::structured(), Scheme::Midpoint, true, false, true);
    check_model(Pendulum::structured(), Scheme::Midpoint, false, true, true);
}

/// Minimum time for the double integrator from rest at 0 to rest at 1 with |F| ≤ 1:
/// bang-bang, T* = 2.
struct Duration;
impl EndpointGoal<DoubleIntegrator> for Duration {
    fn name(&self) -> &str {
        "duration"
    }
    fn value<D: Scalar>(&self, _: &DoubleIntegrator, _: (&[D], &[D]), _: (&[D], &[D]), t: D) -> D {
        t
    }
}

#[test]
fn node_goal_is_the_weighted_sum_over_nodes() {
    let t = problem(Scheme::BackwardEuler, true, 5).transcribe().unwrap();
    let y = t.random_guess(4);
    let traj = t.unpack(&y);
    let expected: f64 = traj
        .values
        .iter()
        .enumerate()
        .map(|(k, v)| 0.25 * ((v[0] - (k as f64).sin()).powi(2) + v[1] * v[2] * (k + 1) as f64 / 5.0))
        .sum();
    let got = t.goal_values(&y).into_iter().find(|(n, _)| n == "track").unwrap().1;
    assert!((got - expected).abs() < 1e-12 * expected.abs().max(1.0), "{got} vs {expected}");
}

#[test]
fn minimum_time_double_integrator() {
    let layout = Layout {
        states: vec![VarInfo::new("p", -10.0, 10.0, 1.0), VarInfo::new("v", -10.0, 10.0, 1.0)],
        controls: vec![VarInfo::new("F", -1.0, 1.0, 1.0)],
        residuals: vec![VarInfo::new("p", 0.0, 0.0, 1.0), VarInfo::new("v", 0.0, 0.0, 1.0)],
    };
    let nodes = 41;
    let mut p = OcpProblem::new(DoubleIntegrator { layout }, nodes, 3.0);
    p.scheme(Scheme::Midpoint)
        .set_duration_bounds(0.5, 10.0)
        .add_endpoint_goal(Duration, 1.0)
        .add_goal(ForceSquared, 1e-4);
    for (name, v) in [("p", 0.0), ("v", 0.0)] {
        p.set_node_bounds(0, name, v, v).unwrap();
    }
    p.set_node_bounds(nodes - 1, "p", 1.0, 1.0).unwrap().set_node_bounds(nodes - 1, "v", 0.0, 0.0).unwrap();
    let t = p.transcribe().unwrap();
    let r = Sqp::new(SqpSettings::default()).solve(&t, &t.midpoint_guess(), &mut NoObserver);
    assert!(r.status.is_converged(), "{:?}", r.status);
    let dur = t.duration(&r.x);
    println!("minimum time: T = {dur:.6} (analytic 2), {} iterations", r.stats.iterations);
    assert!((dur - 2.0).abs() < 0.02, "T = {dur}");
    assert!((t.unpack(&r.x).time[nodes - 1] - dur).abs() < 1e-12);
}

/// Double integrator p̈ = F, minimum ∫F² from rest at 0 to rest at 1 in T = 1:
/// analytic F*(t) = 6 − 12t, J* = 12.
struct DoubleIntegrator {
    layout: Layout,
}

impl Model for DoubleIntegrator {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        f[0] = xd[0] - x[1];
        f[1] = xd[1] - u[0];
    }
}

struct ForceSquared;
impl Goal<DoubleIntegrator> for ForceSquared {
    fn name(&self) -> &str {
        "force^2"
    }
    fn integrand<D: Scalar>(&self, _: &DoubleIntegrator, p: &IntervalPoint<'_, D>) -> D {
        p.u[0] * p.u[0]
    }
}

fn double_integrator(nodes: usize, scheme: Scheme) -> (f64, f64) {
    let layout = Layout {
        states: vec![VarInfo::new("p", -10.0, 10.0, 1.0), VarInfo::new("v", -10.0, 10.0, 1.0)],
        controls: vec![VarInfo::new("F", -100.0, 100.0, 10.0)],
        residuals: vec![VarInfo::new("p", 0.0, 0.0, 1.0), VarInfo::new("v", 0.0, 0.0, 1.0)],
    };
    let mut p = OcpProblem::new(DoubleIntegrator { layout }, nodes, 1.0);
    p.scheme(scheme).add_goal(ForceSquared, 1.0);
    for (name, v) in [("p", 0.0), ("v", 0.0)] {
        p.set_node_bounds(0, name, v, v).unwrap();
    }
    p.set_node_bounds(nodes - 1, "p", 1.0, 1.0).unwrap();
    p.set_node_bounds(nodes - 1, "v", 0.0, 0.0).unwrap();
    let t = p.transcribe().unwrap();
    let r = Sqp::new(SqpSettings::default()).solve(&t, &t.midpoint_guess(), &mut NoObserver);
    assert!(r.status.is_converged(), "{:?}", r.status);
    let traj = t.unpack(&r.x);
    let f = traj.column("F").unwrap();
    // control error against 6 − 12t at the collocation times
    let h = t.step();
    let err = (1..nodes)
        .map(|k| {
            let tc = match scheme {
                Scheme::BackwardEuler => k as f64 * h,
                Scheme::Midpoint => (k as f64 - 0.5) * h,
            };
            let fk = match scheme {
                Scheme::BackwardEuler => traj.values[k][f],
                Scheme::Midpoint => 0.5 * (traj.values[k][f] + traj.values[k - 1][f]),
            };
            (fk - (6.0 - 12.0 * tc)).abs()
        })
        .fold(0.0, f64::max);
    (r.objective, err)
}

#[test]
fn double_integrator_reaches_the_analytic_optimum() {
    for scheme in [Scheme::BackwardEuler, Scheme::Midpoint] {
        let (j1, e1) = double_integrator(21, scheme);
        let (j2, e2) = double_integrator(81, scheme);
        println!("{scheme:?}: N=21 J={j1:.6} err={e1:.3e}; N=81 J={j2:.6} err={e2:.3e}");
        assert!((j2 - 12.0).abs() < 0.05 * 12.0, "{scheme:?} J = {j2}");
        assert!((j2 - 12.0).abs() < (j1 - 12.0).abs() + 1e-9, "{scheme:?}: refining the mesh must approach J* = 12");
        assert!(e2 < 0.6 * e1 + 1e-6, "{scheme:?}: control error must fall with h ({e1} → {e2})");
        assert!(e2 < 0.5, "{scheme:?}: control error {e2}");
    }
}

#[test]
fn bad_problems_are_errors() {
    let mut p = problem(Scheme::BackwardEuler, false, 4);
    assert!(p.set_bounds("nope", 0.0, 1.0).is_err());
    assert!(p.set_node_bounds(9, "theta", 0.0, 1.0).is_err());
    p.set_bounds("a", 1.0, 0.0).unwrap();
    let e = p.transcribe().err().unwrap().to_string();
    assert!(e.contains("`a`") && e.contains("node 0"), "{e}");
    assert!(OcpProblem::new(Pendulum::new(), 1, 1.0).transcribe().is_err());
    assert!(OcpProblem::new(Pendulum::new(), 5, 0.0).transcribe().is_err());
    let mut p = problem(Scheme::BackwardEuler, false, 4);
    p.boundary(Boundary::Periodic(StateMap::identity(2, 2)));
    assert!(p.transcribe().is_err());
    let mut p = problem(Scheme::BackwardEuler, false, 4);
    p.set_duration_bounds(2.0, 3.0);
    assert!(p.transcribe().err().unwrap().to_string().contains("duration bounds"));
}

/// Mesh continuation: a coarse periodic solution is interpolated onto a finer mesh, with
/// the last interval running towards the first node seen through the periodic map (here
/// θ → θ + 2π, ω → −ω), and bad input is an error.
#[test]
fn refine_from_interpolates_through_the_periodic_wrap() {
    let coarse = problem(Scheme::BackwardEuler, true, 4).transcribe().unwrap();
    let fine = problem(Scheme::BackwardEuler, true, 8).transcribe().unwrap();
    // node k of the coarse mesh (t = k/4): θ = k, ω = 1 + k, a = 0.1 k, e = 0.2, τ = −k
    let values: Vec<Vec<f64>> =
        (0..4).map(|k| vec![k as f64, 1.0 + k as f64, 0.1 * k as f64, 0.2, -(k as f64)]).collect();
    let yc = coarse.pack(&values);
    let yf = fine.refine_from(&coarse, &yc).unwrap();
    let tf = fine.unpack(&yf);
    // fine node 2j is coarse node j; fine node 2j + 1 is the midpoint
    for j in 0..3 {
        for (c, (&a, &b)) in values[j].iter().zip(&values[j + 1]).enumerate() {
            assert!((tf.values[2 * j][c] - a).abs() < 1e-12, "node {} column {c}", 2 * j);
            assert!((tf.values[2 * j + 1][c] - 0.5 * (a + b)).abs() < 1e-12, "node {} column {c}", 2 * j + 1);
        }
    }
    // the last fine node lies between coarse node 3 and the mapped first node:
    // θ(T) = θ₀ + 2π + 0.5·T, ω(T) = −ω₀, controls unchanged
    let last = &tf.values[7];
    let wrapped = [std::f64::consts::TAU + 0.5, -1.0, 0.0, 0.2, 0.0];
    for (c, (&got, (&before, &after))) in last.iter().zip(values[3].iter().zip(&wrapped)).enumerate() {
        assert!((got - 0.5 * (before + after)).abs() < 1e-12, "column {c}: {got}");
    }
    assert!(fine.refine_from(&coarse, &yc[..3]).is_err());
}

#[test]
fn constraint_rows_are_named_by_interval_and_equation() {
    let t = problem(Scheme::BackwardEuler, true, 5).transcribe().unwrap();
    // per interval: the three residuals, then the two rows of the power constraint
    assert_eq!(t.m(), 5 * 5);
    assert_eq!(t.constraint_name(0), "interval 0: kin");
    assert_eq!(t.constraint_name(5 + 2), "interval 1: act");
    assert_eq!(t.constraint_name(4 * 5 + 4), "interval 4: power[1]");
    assert_eq!(t.constraint_name(25), "row 25 (the problem has 25)");
}
