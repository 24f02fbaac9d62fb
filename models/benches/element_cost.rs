//! Per-element cost of the gait2d derivatives, as the structured path evaluates them (a
//! profiling aid: `cargo bench -p models --bench element_cost`).
use ad::{Evaluator, VectorFn};
use models::gait2d::{Gait2d, Gait2dParams, Gait2dPart};
use std::time::Instant;

fn main() {
    let m = Gait2d::new(Gait2dParams::recommended());
    let mut totals: Vec<(String, f64, f64, f64, usize)> = Vec::new();
    for p in m.parts() {
        let n = VectorFn::n_in(&p.f);
        let x: Vec<f64> = (0..n).map(|i| 0.3 + 0.01 * i as f64).collect();
        let w: Vec<f64> = (0..VectorFn::n_out(&p.f)).map(|i| 1.0 + 0.1 * i as f64).collect();
        let (mut y, mut j, mut h) =
            (vec![0.0; VectorFn::n_out(&p.f)], vec![0.0; n * VectorFn::n_out(&p.f)], vec![0.0; n * n]);
        let reps = 2000;
        let t = Instant::now();
        for _ in 0..reps {
            p.f.values(&x, &mut y);
        }
        let tf = t.elapsed().as_secs_f64() / reps as f64;
        let t = Instant::now();
        for _ in 0..reps {
            p.f.jacobian(&x, &mut y, &mut j);
        }
        let tj = t.elapsed().as_secs_f64() / reps as f64;
        // the path the transcription takes: chunk pairs the detected pattern proves zero
        // are skipped
        let probes: Vec<Vec<f64>> = (0..3).map(|s| x.iter().map(|v| v + 0.1 * s as f64).collect()).collect();
        let pattern = ad::detect::hessian_pattern(&p.f, &probes);
        let t = Instant::now();
        for _ in 0..reps {
            p.f.hessian_with_pattern(&x, &w, &pattern, &mut h);
        }
        let th = t.elapsed().as_secs_f64() / reps as f64;
        let name = match &p.f {
            Gait2dPart::Kinematic => "kinematic",
            Gait2dPart::Multibody(_) => "multibody",
            Gait2dPart::Contact { .. } => "contact",
            Gait2dPart::Passive(_) => "passive",
            Gait2dPart::Muscle(_) => "muscle",
            Gait2dPart::Activation(_) => "activation",
        };
        match totals.iter_mut().find(|t| t.0 == name) {
            Some(t) => {
                t.1 += tf;
                t.2 += tj;
                t.3 += th;
                t.4 += 1;
            }
            None => totals.push((name.into(), tf, tj, th, 1)),
        }
    }
    println!("{:>11} {:>5} {:>10} {:>10} {:>10}", "part", "count", "f64 [ns]", "jac [ns]", "hess [ns]");
    for (n, f, j, h, c) in totals {
        println!("{n:>11} {c:>5} {:>10.0} {:>10.0} {:>10.0}", f * 1e9, j * 1e9, h * 1e9);
    }
}
