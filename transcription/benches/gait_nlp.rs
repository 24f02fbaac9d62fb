//! The 30-node gait NLP of the gait study (half cycle, mirror periodicity, effort goal,
//! regularisation 0.012): derivative times, Hessian patterns and one clarabel QP on the
//! convexified Hessian, for gait2d differentiated element by element (the default) and as
//! one dense block over the whole node (`cargo bench -p transcription --bench gait_nlp`).
//! A plain timing harness: every figure is the median of repeated runs in this process.

use ad::{Element, ElementSum, Scalar, VectorFn};
use models::gait2d::{Gait2d, Gait2dParams};
use models::{Layout, Model};
use solvers::qp::Csc;
use solvers::{ClarabelQp, KktFactor, Nlp, Qp, QpSolver, Refinement};
use std::sync::Arc;
use std::time::Instant;
use transcription::{Boundary, Goal, IntervalPoint, OcpProblem, Transcription};

#[path = "common/gait_cycle.rs"]
mod gait_cycle;
#[path = "common/timing.rs"]
mod timing;
use timing::time;

/// gait2d without its elements: the transcription differentiates it as one dense block.
struct Dense(Gait2d);
impl Model for Dense {
    fn layout(&self) -> &Layout {
        self.0.layout()
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        self.0.residual(x, xd, u, f)
    }
}

/// a² of one muscle (an element of the effort goal).
#[derive(Clone)]
struct Square;
impl VectorFn for Square {
    fn n_in(&self) -> usize {
        1
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        y[0] = x[0] * x[0];
    }
}

/// Σ_j a_j², with one element per muscle when `structured`.
struct Effort {
    structured: bool,
}
impl<M: Model> Goal<M> for Effort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &M, p: &IntervalPoint<'_, D>) -> D {
        (34..50).fold(D::cst(0.0), |s, i| s + p.x[i] * p.x[i])
    }
    fn elements(&self, _: &M) -> Option<Arc<ElementSum>> {
        let probes = [vec![0.3], vec![0.7]];
        let el = (0..16).map(|j| Element::new(Square, vec![34 + j], vec![0], &probes)).collect();
        self.structured.then(|| Arc::new(ElementSum::new(116, 1, el)))
    }
}

fn problem<M: Model>(model: M, structured: bool, convex: bool) -> Transcription<M> {
    let map = gait_cycle::mirror_map(&Gait2d::new(Gait2dParams::recommended()));
    let t = gait_cycle::CYCLE_S;
    let mut p = OcpProblem::new(model, 30, 0.5 * t);
    p.boundary(Boundary::Periodic(map))
        .add_goal(Effort { structured }, 1.0 / t)
        .add_regularization(0.012)
        .convexify_blocks(convex);
    p.transcribe().unwrap()
}

fn report<M: Model>(label: &str, t: &Transcription<M>, reps: usize) -> f64 {
    let y = t.random_guess(1);
    let lambda: Vec<f64> = (0..t.m()).map(|i| ((i * 7) % 11) as f64 / 11.0 - 0.5).collect();
    let (mut g, mut c) = (vec![0.0; t.n()], vec![0.0; t.m()]);
    let mut jv = vec![0.0; t.jacobian_pattern().nnz()];
    let mut hv = vec![0.0; t.hessian_pattern().nnz()];
    let tc = time(reps, || t.constraints(&y, &mut c).unwrap());
    let tj = time(reps, || t.jacobian_values(&y, &mut jv).unwrap());
    let th = time(reps, || t.hessian_values(&y, 1.0, &lambda, &mut hv).unwrap());
    let h_exact = hv.clone();
    let tp = time(reps, || t.convex_hessian_values(&y, 1.0, &lambda, 1e-8, &mut hv).unwrap().unwrap());
    // how much the convexification changes the Hessian (same pattern for both)
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let diff: Vec<f64> = h_exact.iter().zip(&hv).map(|(a, b)| a - b).collect();
    let changed = frob(&diff) / frob(&h_exact);
    t.gradient(&y, &mut g).unwrap();
    // one QP: min ½dᵀHd + gᵀd, J d = 0, the variable bounds as a box on d
    let (n, m) = (t.n(), t.m());
    let hp = t.hessian_pattern();
    let p =
        Csc { nrows: n, ncols: n, colptr: hp.col_ptr().to_vec(), rowidx: hp.row_idx().to_vec(), values: hv.clone() };
    let jp = t.jacobian_pattern();
    let b = t.bounds();
    let mut entries: Vec<(usize, usize, f64)> = jp.entries().zip(&jv).map(|((i, j), &v)| (i, j, v)).collect();
    for j in 0..n {
        entries.push((m + j, j, 1.0));
        entries.push((m + n + j, j, -1.0));
    }
    let ap = ad::Pattern::from_entries(m + 2 * n, n, entries.iter().map(|&(i, j, _)| (i, j)));
    let mut av = vec![0.0; ap.nnz()];
    for &(i, j, v) in &entries {
        av[ap.find(i, j).unwrap()] += v;
    }
    let a =
        Csc { nrows: m + 2 * n, ncols: n, colptr: ap.col_ptr().to_vec(), rowidx: ap.row_idx().to_vec(), values: av };
    // J d = 0 keeps the QP feasible at any point (d = 0), so its time is a solve's
    let mut rhs: Vec<f64> = vec![0.0; m];
    rhs.extend((0..n).map(|j| b.x_upper[j] - y[j]));
    rhs.extend((0..n).map(|j| y[j] - b.x_lower[j]));
    let mut ipit = 0;
    let mut qp_time = |factor, refinement| {
        let mut qp = ClarabelQp { factor, refinement, ..ClarabelQp::default() };
        time(3, || {
            let s = qp.solve(&Qp { p: &p, q: &g, a: &a, b: &rhs, n_eq: m });
            ipit = s.map(|s| s.iterations).unwrap_or(0);
        })
    };
    let tq_qdldl = qp_time(KktFactor::Qdldl, Refinement::OnFailure);
    let tq_refined = qp_time(KktFactor::Faer, Refinement::Always);
    let tq = qp_time(KktFactor::Faer, Refinement::OnFailure);
    println!(
        "{label:>11} {:>9} {:>10} {:>10.3} {:>10.2} {:>10.2} {:>10.2} {:>11.1} {:>13.1} {:>11.1} {:>6}",
        jp.nnz(),
        hp.nnz(),
        tc * 1e3,
        tj * 1e3,
        th * 1e3,
        tp * 1e3,
        tq_qdldl * 1e3,
        tq_refined * 1e3,
        tq * 1e3,
        ipit
    );
    changed
}

fn main() {
    println!("30-node gait NLP (1980 variables, 1500 constraints): median times [ms]");
    println!(
        "{:>11} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10} {:>11} {:>13} {:>11} {:>6}",
        "gait2d as",
        "jac nnz",
        "hess nnz",
        "constr",
        "jacobian",
        "hessian",
        "PSD hess",
        "QP qdldl",
        "QP faer+refine",
        "QP faer",
        "IP it"
    );
    let t0 = Instant::now();
    let mut s = problem(Gait2d::new(Gait2dParams::recommended()), true, true);
    let ts = t0.elapsed().as_secs_f64();
    let changed = report("elements", &s, 21);
    s.set_parallel(false);
    report("serial", &s, 21);
    s.set_parallel(true);
    let t0 = Instant::now();
    let d = problem(Dense(Gait2d::new(Gait2dParams::recommended())), false, true);
    let td = t0.elapsed().as_secs_f64();
    let changed_dense = report("dense node", &d, 3);
    let exact = problem(Gait2d::new(Gait2dParams::recommended()), true, false);
    println!("transcription (pattern detection): elements {ts:.2} s, dense {td:.2} s");
    println!(
        "Hessian pattern: exact {} nonzeros; convexified element-wise {}; convexified per dense interval block {}",
        exact.hessian_pattern().nnz(),
        s.hessian_pattern().nnz(),
        d.hessian_pattern().nnz()
    );
    println!(
        "convexification at the random point, ‖H − H₊‖_F / ‖H‖_F: element-wise {changed:.3}, per dense interval block {changed_dense:.3}"
    );
    println!(
        "(\"elements\" evaluates the intervals on rayon's pool, {} threads; \"serial\" one after another)",
        rayon_threads()
    );
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
