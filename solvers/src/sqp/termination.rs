//! The termination test's measures: the scaled KKT errors.

use super::debug_enabled;
use crate::nlp::NlpBounds;
use crate::qp::Csc;

/// KKT errors at x for multipliers λ: (scaled dual infeasibility, scaled complementarity,
/// bound multipliers).
pub(super) fn kkt_errors(
    grad: &[f64],
    jac: &Csc,
    lambda: &[f64],
    x: &[f64],
    c: &[f64],
    b: &NlpBounds<'_>,
) -> (f64, f64, Vec<f64>) {
    let n = x.len();
    let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
    let mut r = grad.to_vec();
    jac.tmul_add(lambda, &mut r);
    let mut z = vec![0.0; n];
    let mut dual: f64 = 0.0;
    let mut compl: f64 = 0.0;
    for j in 0..n {
        // A residual pointing out of a near bound is that bound's multiplier; the
        // complementarity z·gap then measures it. The interior-point QP leaves such
        // variables ~1e-7 inside their bounds, so an activity threshold would call them
        // dual infeasible for ever (measured: a cycle at 3e-6 on the reaching problem).
        let gap_lo = x[j] - xl[j];
        let gap_hi = xu[j] - x[j];
        let zj = if r[j] > 0.0 && gap_lo < 1.0 || r[j] < 0.0 && gap_hi < 1.0 { r[j] } else { 0.0 };
        z[j] = zj;
        dual = dual.max((r[j] - zj).abs());
        if zj > 0.0 {
            compl = compl.max(zj * gap_lo);
        } else if zj < 0.0 {
            compl = compl.max(-zj * gap_hi);
        }
    }
    for i in 0..c.len() {
        if gl[i] == gu[i] {
            continue;
        }
        // λ > 0 pushes against the upper side, λ < 0 against the lower side
        let gap = if lambda[i] > 0.0 { gu[i] - c[i] } else { c[i] - gl[i] };
        if gap.is_finite() {
            compl = compl.max((lambda[i] * gap).abs());
        } else if lambda[i] != 0.0 {
            compl = compl.max(lambda[i].abs());
        }
    }
    if debug_enabled() {
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|a, b| (r[*b] - z[*b]).abs().total_cmp(&(r[*a] - z[*a]).abs()));
        let top: Vec<String> = idx
            .iter()
            .take(5)
            .map(|&j| format!("{j}:{:.2e}(x {:.3e} [{:.2e},{:.2e}])", r[j] - z[j], x[j], xl[j], xu[j]))
            .collect();
        eprintln!("  dual residual top: {}", top.join(" "));
    }
    let s_max = 100.0;
    let norm1 = lambda.iter().map(|v| v.abs()).sum::<f64>() + z.iter().map(|v| v.abs()).sum::<f64>();
    let s_d = (norm1 / ((n + lambda.len()).max(1) as f64)).max(s_max) / s_max;
    (dual / s_d, compl / s_d, z)
}
