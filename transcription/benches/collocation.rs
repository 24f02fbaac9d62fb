//! The 200-node reaching-sized collocation NLP (8 variables a node, backward Euler,
//! periodic): cost of its derivative evaluations, and one SQP run from the study's
//! initial guess with the time per iteration split into derivatives, QP assembly and the
//! clarabel solves (`cargo bench -p transcription`).

use ad::Scalar;
use criterion::{criterion_group, Criterion};
use models::arm::TwoMuscleArm;
use solvers::{Nlp, NoObserver, Sqp, SqpSettings};
use std::hint::black_box;
use transcription::{Boundary, Goal, IntervalPoint, OcpProblem, StateMap, Transcription};

struct Effort;
impl Goal<TwoMuscleArm> for Effort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &TwoMuscleArm, p: &IntervalPoint<'_, D>) -> D {
        p.x[2] * p.x[2] + p.x[3] * p.x[3]
    }
}

fn problem(nodes: usize) -> Transcription<TwoMuscleArm> {
    let mut p = OcpProblem::new(TwoMuscleArm::paper(), nodes, 5.0);
    p.boundary(Boundary::Periodic(StateMap::identity(6, 2))).add_goal(Effort, 0.2);
    p.set_node_bounds(0, "theta", 0.0, 0.0).unwrap().set_node_bounds(0, "omega", 0.0, 0.0).unwrap();
    let pi2 = std::f64::consts::FRAC_PI_2;
    p.set_node_bounds(nodes / 2, "theta", pi2, pi2).unwrap().set_node_bounds(nodes / 2, "omega", 0.0, 0.0).unwrap();
    p.transcribe().unwrap()
}

fn guess(t: &Transcription<TwoMuscleArm>) -> Vec<f64> {
    let mut y = t.midpoint_guess();
    for k in 0..t.nodes() {
        y[k * 8 + 6] = 1e-4;
        y[k * 8 + 7] = 1e-4;
    }
    y
}

fn bench(c: &mut Criterion) {
    let t = problem(200);
    let y = guess(&t);
    let lambda = vec![0.5; t.m()];
    let (mut g, mut cv, mut jv, mut hv) = (
        vec![0.0; t.n()],
        vec![0.0; t.m()],
        vec![0.0; t.jacobian_pattern().nnz()],
        vec![0.0; t.hessian_pattern().nnz()],
    );
    let mut grp = c.benchmark_group("collocation200");
    grp.bench_function("objective_gradient", |b| b.iter(|| t.gradient(black_box(&y), &mut g).unwrap()));
    grp.bench_function("constraints", |b| b.iter(|| t.constraints(black_box(&y), &mut cv).unwrap()));
    grp.bench_function("jacobian", |b| b.iter(|| t.jacobian_values(black_box(&y), &mut jv).unwrap()));
    grp.bench_function("hessian", |b| b.iter(|| t.hessian_values(black_box(&y), 1.0, &lambda, &mut hv).unwrap()));
    grp.bench_function("hessian_convexified", |b| {
        b.iter(|| t.convex_hessian_values(black_box(&y), 1.0, &lambda, 1e-8, &mut hv).unwrap().unwrap())
    });
    grp.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let t = problem(200);
    println!(
        "\n200-node reaching-sized NLP: {} variables, {} constraints, Jacobian nnz {}, Hessian nnz (upper, dense interval blocks) {}",
        t.n(),
        t.m(),
        t.jacobian_pattern().nnz(),
        t.hessian_pattern().nnz()
    );
    let iters = 30;
    let mut settings = SqpSettings::default();
    settings.termination.max_iter = iters;
    let r = Sqp::new(settings).solve(&t, &guess(&t), &mut NoObserver);
    let s = &r.stats;
    let k = s.iterations.max(1) as f64;
    println!(
        "SQP from the study's initial guess, {} iterations (capped at {iters}), status {}",
        s.iterations,
        r.status.as_str()
    );
    println!("  per iteration: derivatives {:.2} ms, QP assembly {:.2} ms, clarabel {:.2} ms ({:.1} QPs, {:.0} IP iterations), total {:.2} ms", 1e3 * s.time_derivatives / k, 1e3 * s.time_qp_assembly / k, 1e3 * s.time_qp_solve / k, s.qp_solves as f64 / k, s.qp_iterations as f64 / k, 1e3 * s.time_total / k);
    println!("  fraction of time in clarabel: {:.0} %", 100.0 * s.time_qp_solve / s.time_total);
}
