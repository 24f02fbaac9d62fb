//! gait2d through the transcription: the assembled NLP Jacobian and Hessian of the
//! Lagrangian equal finite differences on a 3-node periodic mesh with the left/right
//! mirror map, and the declared patterns contain every nonzero finite differences see.

use ad::check::{self, FdOptions};
use models::gait2d::{Gait2d, Gait2dParams};
use solvers::Nlp;
use transcription::{Boundary, OcpProblem, StateMap};

#[test]
fn gait_nlp_derivatives_match_finite_differences() {
    let model = Gait2d::new(Gait2dParams::recommended());
    let (xs, us) = model.mirror();
    let mut shift = vec![0.0; 50];
    shift[0] = 0.5 * 1.325 * 1.1396;
    let map =
        StateMap { x_index: xs, x_sign: vec![1.0; 50], x_shift: shift, x_shift_per_second: vec![0.0; 50], u_index: us };
    let mut p = OcpProblem::new(model, 3, 0.3);
    p.boundary(Boundary::Periodic(map)).add_regularization(0.01).convexify_blocks(false);
    let t = p.transcribe().unwrap();
    let (n, m) = (t.n(), t.m());
    assert_eq!((n, m), (3 * 66, 3 * 50));
    let mut y = t.random_guess(3);
    // a plausible posture: hip above the ground, fibres near optimal length and moving
    // (ṽ = 0 or l̃ = PEE slack exactly would sit on a kink of the C¹ muscle curves)
    for k in 0..3 {
        y[k * 66 + 1] = 0.93;
        for j in 0..16 {
            y[k * 66 + 18 + j] = 0.9 + 0.013 * j as f64 + 0.071 * k as f64;
        }
    }
    let o = FdOptions::default();
    let mut jv = vec![0.0; t.jacobian_pattern().nnz()];
    t.jacobian_values(&y, &mut jv).unwrap();
    let mut dense = vec![0.0; m * n];
    for (k, (i, j)) in t.jacobian_pattern().entries().enumerate() {
        dense[i * n + j] = jv[k];
    }
    let fd = check::fd_jacobian(|y, c| t.constraints(y, c).unwrap(), &y, m, &o);
    let scale = dense.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let rep = check::compare("gait NLP jacobian", &dense, &fd, n, &o);
    assert!(rep.max_abs <= 1e-6 * scale, "{rep}");
    check::check_jacobian_pattern(|y, c| t.constraints(y, c).unwrap(), t.jacobian_pattern(), &y, 1e-8 * scale).unwrap();
    // Hessian-vector products of the Lagrangian against differences of its gradient
    let lambda: Vec<f64> = (0..m).map(|i| ((i * 5) % 9) as f64 / 9.0 - 0.4).collect();
    let mut hv = vec![0.0; t.hessian_pattern().nnz()];
    t.hessian_values(&y, 1.0, &lambda, &mut hv).unwrap();
    let grad_l = |y: &[f64]| {
        let mut g = vec![0.0; n];
        t.gradient(y, &mut g).unwrap();
        let mut j = vec![0.0; t.jacobian_pattern().nnz()];
        t.jacobian_values(y, &mut j).unwrap();
        for (k, (i, c)) in t.jacobian_pattern().entries().enumerate() {
            g[c] += lambda[i] * j[k];
        }
        g
    };
    let mut hd = vec![0.0; n * n];
    for (k, (i, j)) in t.hessian_pattern().entries().enumerate() {
        hd[i * n + j] += hv[k];
        if i != j {
            hd[j * n + i] += hv[k];
        }
    }
    let fdh = check::fd_jacobian(|y, g| g.copy_from_slice(&grad_l(y)), &y, n, &FdOptions { rel_step: 1e-7, ..o });
    let hs = hd.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let rh = check::compare("gait NLP hessian", &hd, &fdh, n, &o);
    assert!(rh.max_abs <= 1e-5 * hs, "{rh}");
    // every entry the differences see is in the declared upper pattern
    let missing: Vec<(usize, usize)> = (0..n * n)
        .map(|q| (q / n, q % n))
        .filter(|&(i, j)| i <= j && fdh[i * n + j].abs() > 1e-6 * hs && !t.hessian_pattern().contains(i, j))
        .collect();
    assert!(missing.is_empty(), "Hessian entries outside the pattern: {:?}", &missing[..missing.len().min(10)]);
}

/// The convexified Lagrangian Hessian of the gait NLP (element-wise clipping) is PSD, lies
/// inside its declared pattern, and that pattern stays close to the exact one instead of
/// filling each 132-variable interval block.
#[test]
fn convexified_gait_hessian_is_psd_and_sparse() {
    let build = |convex: bool| {
        let model = Gait2d::new(Gait2dParams::recommended());
        let (xs, us) = model.mirror();
        let mut shift = vec![0.0; 50];
        shift[0] = 0.5 * 1.325 * 1.1396;
        let map = StateMap {
            x_index: xs,
            x_sign: vec![1.0; 50],
            x_shift: shift,
            x_shift_per_second: vec![0.0; 50],
            u_index: us,
        };
        let mut p = OcpProblem::new(model, 4, 0.4);
        p.boundary(Boundary::Periodic(map)).add_regularization(0.01).convexify_blocks(convex);
        p.transcribe().unwrap()
    };
    let (exact, convex) = (build(false), build(true));
    let (ne, nc) = (exact.hessian_pattern().nnz(), convex.hessian_pattern().nnz());
    let n = convex.n();
    // dense interval blocks would give ~4 · 132²/2 ≈ 35 000 entries
    assert!(nc < 2 * ne, "convexified pattern {nc} entries, exact {ne}");
    for (i, j) in exact.hessian_pattern().entries() {
        assert!(convex.hessian_pattern().contains(i, j), "exact entry ({i}, {j}) missing");
    }
    let y = convex.random_guess(5);
    let lambda: Vec<f64> = (0..convex.m()).map(|i| ((i * 7) % 11) as f64 / 11.0 - 0.5).collect();
    let mut hv = vec![0.0; nc];
    assert!(convex.convex_hessian_values(&y, 1.0, &lambda, 1e-8, &mut hv).unwrap().is_ok());
    let mut hd = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (k, (i, j)) in convex.hessian_pattern().entries().enumerate() {
        hd[(i, j)] += hv[k];
        if i != j {
            hd[(j, i)] += hv[k];
        }
    }
    let scale = hv.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let min = nalgebra::SymmetricEigen::new(hd).eigenvalues.min();
    assert!(min >= -1e-9 * scale, "min eigenvalue {min}, scale {scale}");
}
