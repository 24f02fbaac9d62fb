//! gait2d against every value in `data/gait2d_reference_cases.toml` (1e-9 relative), its
//! derivatives against finite differences, and physical sanity.

use ad::check::{self, FdOptions};
use ad::{Evaluator, SingleWidth};
use models::gait2d::{Gait2d, Gait2dParams, NodeResidual};

fn reference() -> toml::Value {
    include_str!("../../../data/gait2d_reference_cases.toml").parse().unwrap()
}
fn arr(v: &toml::Value, k: &str) -> Vec<f64> {
    v[k].as_array()
        .unwrap_or_else(|| panic!("{k}"))
        .iter()
        .map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)).unwrap())
        .collect()
}
fn num(v: &toml::Value, k: &str) -> f64 {
    v[k].as_float().or_else(|| v[k].as_integer().map(|i| i as f64)).unwrap_or_else(|| panic!("{k}"))
}

/// Largest relative deviation, with an absolute floor for values near zero.
fn dev(got: &[f64], want: &[f64], floor: f64) -> f64 {
    assert_eq!(got.len(), want.len());
    got.iter().zip(want).map(|(g, w)| (g - w).abs() / w.abs().max(floor)).fold(0.0, f64::max)
}

fn model() -> Gait2d {
    Gait2d::new(Gait2dParams::recommended())
}

/// Q − c (τ = 0, no contact, no muscles) and M from the implicit EOM.
fn qmc_and_mass(m: &Gait2d, q: &[f64], qd: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let t = m.tree();
    let eom = |qdd: &[f64]| {
        let kin = t.kinematics(q, qd, qdd);
        let mut out = vec![0.0; 9];
        t.add_inertial_and_gravity(&kin, &[0.0; 6], &mut out);
        out
    };
    let qmc = eom(&[0.0; 9]);
    let mut mass = vec![0.0; 81];
    for k in 0..9 {
        let mut e = [0.0; 9];
        e[k] = 1.0;
        let col = eom(&e);
        for i in 0..9 {
            mass[i * 9 + k] = qmc[i] - col[i];
        }
    }
    (qmc, mass)
}

#[test]
fn kinematics_and_mass_matrix() {
    let m = model();
    let mut worst: f64 = 0.0;
    for c in reference()["kinematics_case"].as_array().unwrap() {
        let (q, qd) = (arr(c, "q"), arr(c, "qd"));
        let kin = m.kinematics(&q, &qd, &[0.0; 9]);
        let cp = m.contact_points(&kin);
        let pairs: Vec<(&str, [f64; 2], [f64; 2])> = vec![
            ("hip", kin[0].joint[0], kin[0].joint[1]),
            ("trunk_cm", kin[0].com[0], kin[0].com[1]),
            ("rknee", kin[2].joint[0], kin[2].joint[1]),
            ("rankle", kin[3].joint[0], kin[3].joint[1]),
            ("rheel", cp[0].0, cp[0].1),
            ("rtoe", cp[1].0, cp[1].1),
            ("lknee", kin[5].joint[0], kin[5].joint[1]),
            ("lankle", kin[6].joint[0], kin[6].joint[1]),
            ("lheel", cp[2].0, cp[2].1),
            ("ltoe", cp[3].0, cp[3].1),
        ];
        for (name, p, v) in pairs {
            let d = dev(&p, &arr(c, &format!("{name}_pos")), 1.0).max(dev(&v, &arr(c, &format!("{name}_vel")), 1.0));
            assert!(d < 1e-9, "{name}: {d:.2e}");
            worst = worst.max(d);
        }
        let (qmc, mass) = qmc_and_mass(&m, &q, &qd);
        let dm = dev(&mass, &arr(c, "mass_matrix"), 1.0);
        let dq = dev(&qmc, &arr(c, "gravity_minus_velocity_terms"), 1.0);
        assert!(dm < 1e-9 && dq < 1e-9, "mass matrix {dm:.2e}, Q - c {dq:.2e}");
        worst = worst.max(dm).max(dq);
    }
    println!("kinematics/mass matrix: largest deviation {worst:.2e}");
}

#[test]
fn forward_dynamics() {
    let m = model();
    for c in reference()["forward_dynamics_case"].as_array().unwrap() {
        let (q, qd, tau, qdd_ref) = (arr(c, "q"), arr(c, "qd"), arr(c, "tau"), arr(c, "qdd"));
        let (qmc, mass) = qmc_and_mass(&m, &q, &qd);
        let rhs: Vec<f64> = (0..9).map(|i| qmc[i] + if i >= 3 { tau[i - 3] } else { 0.0 }).collect();
        let mm = nalgebra::DMatrix::from_row_slice(9, 9, &mass);
        let qdd = mm.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
        let d = dev(qdd.as_slice(), &qdd_ref, 1.0);
        assert!(d < 1e-9, "qdd deviates {d:.2e}");
    }
}

#[test]
fn contact_and_passive() {
    let m = model();
    for c in reference()["contact_case"].as_array().unwrap() {
        let f = m.params.contact.force(num(c, "y"), num(c, "xdot"), num(c, "ydot"));
        assert!(dev(&f, &[num(c, "Fx"), num(c, "Fy")], 1.0) < 1e-9, "{c:?}: {f:?}");
    }
    for c in reference()["passive_case"].as_array().unwrap() {
        let j = num(c, "joint") as usize;
        let mo = m.params.passive[j].moment(num(c, "angle_rad"), num(c, "angvel_rad_s"));
        assert!(dev(&[mo], &[num(c, "moment_Nm")], 1.0) < 1e-9, "joint {j}: {mo}");
    }
}

#[test]
fn full_residuals_and_outputs() {
    let m = model();
    let mut worst: f64 = 0.0;
    for c in reference()["residual_case"].as_array().unwrap() {
        let (x, xd, u) = (arr(c, "x"), arr(c, "xdot"), arr(c, "u"));
        let mut f = vec![0.0; 50];
        let out = m.evaluate(&x, &xd, &u, &mut f);
        for (what, got, want) in [
            ("residual", f.clone(), arr(c, "f")),
            ("grf", out.grf.to_vec(), arr(c, "grf_N")),
            ("joint moments", out.joint_moments.to_vec(), arr(c, "joint_moments_Nm")),
            ("muscle forces", out.muscle_forces.clone(), arr(c, "muscle_forces_N")),
        ] {
            let d = dev(&got, &want, 1.0);
            assert!(d < 1e-9, "{what}: {d:.2e}\n got {got:?}\nwant {want:?}");
            worst = worst.max(d);
        }
    }
    println!("full residuals: largest deviation {worst:.2e}");
}

#[test]
fn standing_on_the_ground_carries_body_weight() {
    // Static standing: find the hip height at which the four contact points carry the
    // weight with zero vertical acceleration; then Σ F_y = m g.
    let m = model();
    let weight = 75.0 * m.params.gravity;
    let fy = |y: f64| {
        let q = [0.0, y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let kin = m.kinematics(&q, &[0.0; 9], &[0.0; 9]);
        m.contact_points(&kin).iter().map(|(p, v)| m.params.contact.force(p[1], v[0], v[1])[1]).sum::<f64>()
    };
    let (mut lo, mut hi) = (0.9, 1.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if fy(mid) > weight {
            lo = mid
        } else {
            hi = mid
        }
    }
    let y = 0.5 * (lo + hi);
    // with this height the vertical EOM row balances (no muscle or joint moments at q = 0 for x, y rows)
    let mut x = vec![0.0; 50];
    x[1] = y;
    let mut f = vec![0.0; 50];
    let out = m.evaluate(&x, &[0.0; 50], &[0.0; 16], &mut f);
    let total = out.grf[1] + out.grf[3];
    assert!((total - weight).abs() < 1e-6 * weight, "GRF {total} vs weight {weight}");
    assert!(f[10].abs() < 1e-6 * weight, "vertical EOM residual {}", f[10]);
    // the penetration is the ~1.3 mm of gait2d.md §6.1
    let heel = m.contact_points(&m.kinematics(&x[..9], &[0.0; 9], &[0.0; 9]))[0].0[1];
    assert!(heel < 0.0 && heel > -0.003, "heel height {heel}");
}

/// The full residual as a local function of (x, ẋ, u): 116 inputs. Its derivatives in one
/// dual width per kind ([`SingleWidth`]): the exact-width dispatch would compile the whole
/// model for ~35 scalar types in this test alone.

#[test]
fn residual_derivatives_match_finite_differences() {
    let cases = reference();
    let c = &cases["residual_case"].as_array().unwrap()[0];
    let z: Vec<f64> = arr(c, "x").into_iter().chain(arr(c, "xdot")).chain(arr(c, "u")).collect();
    let r = SingleWidth(NodeResidual(model()));
    let mut y = vec![0.0; 50];
    let mut jac = vec![0.0; 50 * 116];
    r.jacobian(&z, &mut y, &mut jac);
    let scale = jac.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let rep = check::check_jacobian(&r, &z, &FdOptions::default());
    assert!(rep.max_abs <= 1e-6 * scale, "{rep}");
    let pat = ad::detect::jacobian_pattern(&r.0, std::slice::from_ref(&z));
    check::check_jacobian_pattern(|z, y| r.values(z, y), &pat, &z, 1e-8 * scale).unwrap();
    // Hessian of a weighted sum of the rows
    let w: Vec<f64> = (0..50).map(|i| ((i * 13) % 7) as f64 / 7.0 - 0.4).collect();
    let mut h = vec![0.0; 116 * 116];
    r.hessian(&z, &w, &mut h);
    let hs = h.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    // second differences need steps well below the contact's smoothing width y0 = 2 mm
    let rh = check::check_hessian(&r, &z, &w, &FdOptions { rel_step2: 1e-5, ..Default::default() });
    assert!(rh.max_abs <= 1e-4 * hs, "{rh}");
}

#[test]
fn scaling_reproduces_the_reference_subject_and_validates() {
    let p = Gait2dParams::recommended();
    let s = p.scaled(1.8, 75.0).unwrap();
    for (a, b) in [(p.trunk, s.trunk), (p.thigh, s.thigh), (p.shank, s.shank), (p.foot, s.foot)] {
        assert!(
            dev(
                &[a.mass, a.inertia, a.com[0], a.com[1], a.length],
                &[b.mass, b.inertia, b.com[0], b.com[1], b.length],
                1e-3
            ) < 1e-12,
            "{a:?} vs {b:?}"
        );
    }
    assert!(dev(&p.contact_points, &s.contact_points, 1e-3) < 1e-9, "{:?} {:?}", p.contact_points, s.contact_points);
    let tall = p.scaled(1.9, 80.0).unwrap();
    assert!(tall.thigh.length > p.thigh.length && tall.trunk.mass > p.trunk.mass);
    assert!(p.scaled(-1.0, 70.0).is_err());
    let mut bad = p.clone();
    bad.thigh.mass = -2.0;
    assert!(bad.validate().unwrap_err().to_string().contains("thigh"));
    let toml = include_str!("../../../data/gait2d_parameters.toml").replace("mass_kg = 7.5", "mass_kg = \"heavy\"");
    let e = Gait2dParams::from_toml_and_csv(&toml, include_str!("../../../data/gait2d_muscles.csv"), "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("segments.thigh.mass_kg"), "{e}");
    // a NaN or a negative number in the muscle table: the file, the line and the column
    let toml = include_str!("../../../data/gait2d_parameters.toml");
    let csv = include_str!("../../../data/gait2d_muscles.csv");
    let lines: Vec<&str> = csv.lines().collect();
    let header = lines.iter().position(|l| l.contains("Fmax_N")).expect("a header row");
    let column = lines[header].split(',').position(|c| c.trim() == "Fmax_N").unwrap();
    for bad in ["NaN", "-300", "inf"] {
        let mut rows: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        let mut cells: Vec<String> = rows[header + 1].split(',').map(str::to_string).collect();
        cells[column] = bad.into();
        rows[header + 1] = cells.join(",");
        let e = Gait2dParams::from_toml_and_csv(toml, &rows.join("\n"), "p.toml").unwrap_err().to_string();
        let at = format!(
            "parameter `Fmax_N` of muscle `{}` (the muscle table of p.toml, line {})",
            cells[1].trim(),
            header + 2
        );
        assert!(e.starts_with(&at) && e.contains("must be"), "{bad}: {e}");
    }
}

/// A subject continuation's intermediate subjects: the ends are the two sets, the middle
/// is the mean of every number, and sets of different muscles are refused.
#[test]
fn interpolated_parameters_run_from_one_set_to_the_other() {
    let p = Gait2dParams::recommended();
    let mut q = p.scaled(1.9, 80.0).unwrap();
    q.muscles[3].hill.fmax *= 1.1;
    q.muscles[3].moment_arms.iter_mut().for_each(|d| *d *= 0.95);
    q.passive[1].damping *= 2.0;
    assert_eq!(p.interpolated(&q, 0.0).unwrap(), p);
    assert_eq!(p.interpolated(&q, 1.0).unwrap(), q);
    let mid = p.interpolated(&q, 0.5).unwrap();
    let mean = |a: f64, b: f64| 0.5 * (a + b);
    assert!((mid.trunk.mass - mean(p.trunk.mass, q.trunk.mass)).abs() < 1e-12);
    assert!((mid.foot.inertia - mean(p.foot.inertia, q.foot.inertia)).abs() < 1e-15);
    assert!((mid.muscles[3].hill.fmax - mean(p.muscles[3].hill.fmax, q.muscles[3].hill.fmax)).abs() < 1e-9);
    let (a, b, m) = (&p.muscles[3].moment_arms, &q.muscles[3].moment_arms, &mid.muscles[3].moment_arms);
    assert!(a.iter().zip(b).zip(m).all(|((x, y), z)| (z - mean(*x, *y)).abs() < 1e-15));
    assert!((mid.passive[1].damping - 1.5 * p.passive[1].damping).abs() < 1e-12);
    assert!((mid.body.0 - mean(p.body.0, q.body.0)).abs() < 1e-12);
    // outside [0, 1], other muscles, other joints crossed: errors naming what differs
    assert!(p.interpolated(&q, 1.5).unwrap_err().to_string().contains("[0, 1]"));
    let mut fewer = q.clone();
    fewer.muscles.pop();
    assert!(p.interpolated(&fewer, 0.5).unwrap_err().to_string().contains("muscles"));
    let mut other = q.clone();
    let j = other.muscles[0].moment_arms.iter().position(|d| *d == 0.0).unwrap();
    other.muscles[0].moment_arms[j] = 0.01;
    let e = p.interpolated(&other, 0.5).unwrap_err().to_string();
    assert!(e.contains(&p.muscles[0].hill.name) && e.contains("joints"), "{e}");
}

#[test]
fn mirror_map_swaps_sides() {
    let (xs, us) = model().mirror();
    assert_eq!(xs[3], 6);
    assert_eq!(xs[8], 5);
    assert_eq!(xs[0], 0);
    assert_eq!(xs[18], 26);
    assert_eq!(xs[49], 41);
    assert_eq!(us[0], 8);
    assert!((0..50).all(|i| xs[xs[i]] == i));
}
