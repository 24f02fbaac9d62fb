//! The gait2d metabolic parts (one CONT18 element per muscle): their sum equals the
//! whole-body rate computed muscle by muscle from the energy model, and their structured
//! gradient and Hessian agree with central finite differences, on random states that
//! cross the smoothed switches (shortening and lengthening fibres, slack and taut tendons).

use ad::check::{self, FdOptions};
use ad::{Affine, Composed, Evaluator};
use models::gait2d::{Gait2d, Gait2dParams};
use models::metabolics::{AnyEnergyModel, EnergyModel, MuscleEnergyParams};
use models::{element_sum_rows, sum_parts, Model};
use proptest::prelude::*;
use std::sync::Arc;

fn point(r: &[f64]) -> Vec<f64> {
    let lerp = |t: f64, a: f64, b: f64| a + (b - a) * t;
    let mut z = vec![0.0; 116];
    for i in 3..9 {
        z[i] = lerp(r[i], -1.0, 0.8);
    }
    for j in 0..16 {
        z[18 + j] = lerp(r[18 + j], 0.4, 1.6);
        z[34 + j] = lerp(r[34 + j], 0.02, 0.98);
        z[68 + j] = lerp(r[68 + j], -3.0, 3.0); // dl̃/dt, both signs
        z[100 + j] = lerp(r[100 + j], 0.02, 0.98);
    }
    z
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    #[test]
    fn metabolic_parts_equal_the_rate_and_their_derivatives_the_differences(
        r in proptest::collection::vec(0.0f64..1.0, 116)
    ) {
        let model = Gait2d::new(Gait2dParams::recommended());
        let energy = AnyEnergyModel::from_name("CONT18", 1e-2).unwrap();
        let parts = model.metabolic_parts(&energy);
        let z = point(&r);
        let (x, xd, u) = (&z[..50], &z[50..100], &z[100..]);
        let mut total = [0.0];
        sum_parts(&parts, x, xd, u, &mut total);
        let states = model.muscle_states(x, xd, u);
        let direct: f64 = model.params.muscles.iter().zip(&states).map(|(m, s)| {
            let p = MuscleEnergyParams::from(&m.hill);
            energy.rate(&p, s).total * p.mass
        }).sum::<f64>() / model.params.body.1;
        prop_assert!((total[0] - direct).abs() <= 1e-12 * direct.abs().max(1.0), "{} vs {direct}", total[0]);
        let c = Composed::new(Arc::new(element_sum_rows(model.layout(), &parts, 1)), Affine::identity(116), 1.0);
        let (mut y, mut g) = (vec![0.0], vec![0.0; 116]);
        c.jacobian(&z, &mut y, &mut g);
        prop_assert!((y[0] - total[0]).abs() <= 1e-12 * total[0].abs().max(1.0));
        let o = FdOptions::default();
        let fd = check::fd_jacobian(|p, out| c.values(p, out), &z, 1, &o);
        let scale = fd.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let dev = g.iter().zip(&fd).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        prop_assert!(dev <= 1e-5 * scale, "gradient deviates by {dev} (scale {scale})");
        let mut h = vec![0.0; 116 * 116];
        c.hessian(&z, &[1.0], &mut h);
        let fdh = check::fd_jacobian(|p, out| { let mut v = [0.0]; c.jacobian(p, &mut v, out) }, &z, 116, &o);
        let hs = fdh.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let hd = h.iter().zip(&fdh).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        prop_assert!(hd <= 1e-4 * hs, "Hessian deviates by {hd} (scale {hs})");
    }
}
