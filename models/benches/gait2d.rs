//! Cost of the gait2d residual at one node: one f64 evaluation, its Jacobian and the
//! Hessian of λᵀf, as ratios to the f64 evaluation (`cargo bench -p models`). Also the
//! per-muscle block (the Hill muscle and one energy model), the unit the studies' goals
//! are built from.

use ad::{Evaluator, Scalar, VectorFn};
use criterion::{criterion_group, BenchmarkId, Criterion};
use models::gait2d::{Gait2d, Gait2dParams, NodeResidual};
use models::metabolics::{Continuous2018, EnergyModel, MuscleEnergyParams, MuscleState};
use models::Model;
use std::hint::black_box;

/// One muscle's contraction residual and CONT18 rate from (u, a, l̃, ṽ, L_mt).
struct MuscleBlock(models::muscle::HillMuscle, MuscleEnergyParams);
impl VectorFn for MuscleBlock {
    fn n_in(&self) -> usize {
        5
    }
    fn n_out(&self) -> usize {
        2
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let o = self.0.eval(z[1], z[2], z[3], z[4]);
        y[0] = o.residual;
        y[1] = Continuous2018::new(1e-3).rate(&self.1, &MuscleState::from_hill(z[0], z[1], z[2], z[3], &o)).total;
    }
}

fn bench(c: &mut Criterion) {
    let m = Gait2d::new(Gait2dParams::recommended());
    let mut z = vec![0.1; 116];
    z[1] = 0.93;
    for j in 0..16 {
        z[18 + j] = 1.0;
        z[34 + j] = 0.3;
    }
    let r = NodeResidual(m.clone());
    let w: Vec<f64> = (0..50).map(|i| 1.0 + 0.01 * i as f64).collect();
    let (mut y, mut jac, mut h) = (vec![0.0; 50], vec![0.0; 50 * 116], vec![0.0; 116 * 116]);
    let mut g = c.benchmark_group("gait2d");
    g.bench_function(BenchmarkId::new("f64", "node"), |b| b.iter(|| r.values(black_box(&z), &mut y)));
    g.bench_function(BenchmarkId::new("jacobian", "node"), |b| b.iter(|| r.jacobian(black_box(&z), &mut y, &mut jac)));
    g.sample_size(20);
    g.bench_function(BenchmarkId::new("hessian", "node"), |b| {
        b.iter(|| r.hessian(black_box(&z), black_box(&w), &mut h))
    });
    g.sample_size(100);
    // the same node through its elements (each differentiated at its own width)
    let s = ad::Composed::new(m.elements().expect("gait2d elements"), ad::Affine::identity(116), 1.0);
    g.bench_function(BenchmarkId::new("f64", "node_structured"), |b| b.iter(|| s.values(black_box(&z), &mut y)));
    g.bench_function(BenchmarkId::new("jacobian", "node_structured"), |b| {
        b.iter(|| s.jacobian(black_box(&z), &mut y, &mut jac))
    });
    g.bench_function(BenchmarkId::new("hessian", "node_structured"), |b| {
        b.iter(|| s.hessian(black_box(&z), black_box(&w), &mut h))
    });
    g.bench_function(BenchmarkId::new("hessian_psd", "node_structured"), |b| {
        b.iter(|| s.hessian_psd(black_box(&z), black_box(&w), 0.0, &mut h))
    });
    // the metabolic goal: 16 CONT18 parts, one per muscle, over the same point
    let energy = models::metabolics::AnyEnergyModel::from_name("CONT18", 1e-2).expect("CONT18");
    let parts = m.metabolic_parts(&energy);
    let goal = ad::Composed::new(
        std::sync::Arc::new(models::element_sum_rows(m.layout(), &parts, 1)),
        ad::Affine::identity(116),
        1.0,
    );
    let (mut yg, mut jg, mut hg) = ([0.0; 1], vec![0.0; 116], vec![0.0; 116 * 116]);
    g.bench_function(BenchmarkId::new("f64", "metabolic_goal"), |b| {
        b.iter(|| models::sum_parts(&parts, black_box(&z[..50]), &z[50..100], &z[100..], &mut yg))
    });
    g.bench_function(BenchmarkId::new("jacobian", "metabolic_goal"), |b| {
        b.iter(|| goal.jacobian(black_box(&z), &mut yg, &mut jg))
    });
    g.bench_function(BenchmarkId::new("hessian", "metabolic_goal"), |b| {
        b.iter(|| goal.hessian(black_box(&z), &[1.0], &mut hg))
    });
    let mb = MuscleBlock(m.params.muscles[4].hill.clone(), (&m.params.muscles[4].hill).into());
    let zm = [0.4, 0.3, 0.9, -1.2, 0.3];
    let (mut ym, mut jm, mut hm) = ([0.0; 2], [0.0; 10], [0.0; 25]);
    g.bench_function(BenchmarkId::new("f64", "muscle"), |b| b.iter(|| mb.values(black_box(&zm), &mut ym)));
    g.bench_function(BenchmarkId::new("jacobian", "muscle"), |b| {
        b.iter(|| mb.jacobian(black_box(&zm), &mut ym, &mut jm))
    });
    g.bench_function(BenchmarkId::new("hessian", "muscle"), |b| {
        b.iter(|| mb.hessian(black_box(&zm), &[1.0, 1.0], &mut hm))
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let dir = ad::bench_support::target_dir(env!("CARGO_MANIFEST_DIR"));
    println!("\ngait2d derivative cost relative to one f64 evaluation (same run)");
    println!(
        "{:>8} {:>12} {:>12} {:>12} {:>9} {:>9}",
        "block", "f64 [ns]", "jac [ns]", "hess [ns]", "jac/f64", "hess/f64"
    );
    let est = |kind: &str, block: &str| ad::bench_support::criterion_mean_ns(&dir, "gait2d", kind, block);
    for block in ["node", "muscle", "metabolic_goal"] {
        if let (Some(f), Some(j), Some(h)) = (est("f64", block), est("jacobian", block), est("hessian", block)) {
            println!("{block:>8} {f:>12.0} {j:>12.0} {h:>12.0} {:>9.1} {:>9.1}", j / f, h / f);
        }
    }
    // structured: ratios to the plain node residual's f64 evaluation (the same function)
    if let (Some(f), Some(j), Some(h), Some(hp)) = (
        est("f64", "node"),
        est("jacobian", "node_structured"),
        est("hessian", "node_structured"),
        est("hessian_psd", "node_structured"),
    ) {
        println!(
            "structured node (elements): jacobian {j:.0} ns = {:.1}x, hessian {h:.0} ns = {:.1}x, \
             PSD hessian {hp:.0} ns = {:.1}x the f64 node residual",
            j / f,
            h / f,
            hp / f
        );
    }
}
