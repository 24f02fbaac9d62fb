//! Cost of a Jacobian and of a Hessian of wᵀf relative to one `f64` evaluation, for local
//! functions of 4, 8, 16 and 32 inputs (the sizes of muscle, contact and node blocks).
//!
//! `cargo bench -p ad` runs the criterion measurements and then prints the ratios, read
//! back from criterion's estimates of this same run.

use ad::{Evaluator, Scalar, VectorFn};
use criterion::{criterion_group, BenchmarkId, Criterion};
use std::hint::black_box;

/// A dense, muscle-like test function: every output depends nonlinearly on all inputs.
struct Mix(usize);

impl VectorFn for Mix {
    fn n_in(&self) -> usize {
        self.0
    }
    fn n_out(&self) -> usize {
        self.0
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        let n = self.0;
        let s: D = x.iter().fold(D::cst(0.0), |acc, &v| acc + v * v);
        for i in 0..n {
            let a = x[i];
            let b = x[(i + 1) % n];
            y[i] = a * b + a.sin() + (b * 0.1).exp() + (s + 1.0).sqrt() * a;
        }
    }
}

const SIZES: [usize; 4] = [4, 8, 16, 32];

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("ad");
    for &n in &SIZES {
        let f = Mix(n);
        let x: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let w: Vec<f64> = (0..n).map(|i| 1.0 - 0.05 * i as f64).collect();
        let mut y = vec![0.0; n];
        let mut jac = vec![0.0; n * n];
        let mut hess = vec![0.0; n * n];
        g.bench_with_input(BenchmarkId::new("f64", n), &n, |b, _| {
            b.iter(|| f.values(black_box(&x), black_box(&mut y)))
        });
        g.bench_with_input(BenchmarkId::new("jacobian", n), &n, |b, _| {
            b.iter(|| f.jacobian(black_box(&x), &mut y, black_box(&mut jac)))
        });
        g.bench_with_input(BenchmarkId::new("hessian", n), &n, |b, _| {
            b.iter(|| f.hessian(black_box(&x), black_box(&w), black_box(&mut hess)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    println!("\nderivative cost relative to one f64 evaluation (same run)");
    println!(
        "{:>6} {:>12} {:>12} {:>12} {:>10} {:>10}",
        "inputs", "f64 [ns]", "jac [ns]", "hess [ns]", "jac/f64", "hess/f64"
    );
    let dir = ad::bench_support::target_dir(env!("CARGO_MANIFEST_DIR"));
    for &n in &SIZES {
        let est = |kind: &str| ad::bench_support::criterion_mean_ns(&dir, "ad", kind, &n.to_string());
        if let (Some(f), Some(j), Some(h)) = (est("f64"), est("jacobian"), est("hessian")) {
            println!("{n:>6} {f:>12.1} {j:>12.1} {h:>12.1} {:>10.1} {:>10.1}", j / f, h / f);
        }
    }
}
