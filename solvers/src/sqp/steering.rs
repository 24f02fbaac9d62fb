//! A lower bound on the least linearised violation within the step's box, so that penalty
//! steering solves its feasibility LP only when the LP can change what steering decides.
//!
//! Steering (Byrd, Nocedal & Waltz 2008) asks the LP for l∞, the least ℓ1 violation of the
//! constraints linearised at the iterate, c + J d, over the step's box lo ≤ d ≤ hi. It
//! raises the penalty when the QP step's linearised violation ld removes less than 10 % of
//! l0 − l∞, and calls the iterate an infeasible stationary point when l0 − l∞ ≈ 0. Any
//! lower bound b ≤ l∞ bounds l0 − l∞ ≤ l0 − b from above, so when
//!
//! ```text
//! l0 − ld ≥ 0.1 (l0 − b)   and   l0 − ld > the infeasibility test's margin
//! ```
//!
//! the LP can neither ask for a raise nor report infeasibility, and solving it changes
//! nothing. Measured on the gait effort start of seed 1 (the shipped configuration):
//! 199 feasibility LPs, 9.3 s of its 77 s, 39 % of the first stage's QP time, and one of
//! them raised the penalty.
//!
//! The bound is LP weak duality. Each row's violation v(r) = max(gl − r, r − gu, 0) is
//! convex with v(r) ≥ w r − v*(w) for every w in the domain of its conjugate: w ∈ [−1, 1]
//! for an equality or a two-sided row, [−1, 0] for a lower side only, [0, 1] for an upper
//! side only, with v*(w) = w gu for w > 0 and w gl for w < 0. Summing over the rows and
//! minimising the linear part over the box,
//!
//! ```text
//! l∞ ≥ Σᵢ (wᵢ cᵢ − vᵢ*(wᵢ)) + Σⱼ min(gⱼ loⱼ, gⱼ hiⱼ),   g = Jᵀ w,
//! ```
//!
//! valid for every such w; the best w is the LP's dual solution. Candidates that cost one
//! product with Jᵀ each: the subgradients of the violation at the QP step and at the
//! iterate, and the QP's multipliers over the penalty (the elastic QP's duals lie in
//! [−ν, ν], and at a QP solution λ/ν is a subgradient of the violation at the step).

use crate::qp::Csc;

/// The constraints linearised at the iterate: values `c`, sides `gl ≤ c ≤ gu`, Jacobian
/// `jac` (rows are constraints), and the step's box `lo ≤ d ≤ hi`.
pub(super) struct Linearised<'a> {
    pub c: &'a [f64],
    pub gl: &'a [f64],
    pub gu: &'a [f64],
    pub jac: &'a Csc,
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

impl Linearised<'_> {
    /// `w` clipped into the domain of the violation's conjugate, row by row.
    fn dual_feasible(&self, w: &[f64]) -> Vec<f64> {
        w.iter()
            .zip(self.gl.iter().zip(self.gu))
            .map(|(&w, (&l, &u))| {
                let low = if l.is_finite() { -1.0 } else { 0.0 };
                let high = if u.is_finite() { 1.0 } else { 0.0 };
                if w.is_finite() {
                    w.clamp(low, high)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The weak-duality lower bound on the least ℓ1 violation of c + J d over the box,
    /// for the dual vector `w` (clipped into its domain first, so any `w` gives a valid
    /// bound).
    pub fn least_violation_bound(&self, w: &[f64]) -> f64 {
        let w = self.dual_feasible(w);
        let mut bound = 0.0;
        for (i, &wi) in w.iter().enumerate() {
            if wi > 0.0 {
                bound += wi * (self.c[i] - self.gu[i]);
            } else if wi < 0.0 {
                bound += wi * (self.c[i] - self.gl[i]);
            }
        }
        let mut g = vec![0.0; self.jac.ncols];
        self.jac.tmul_add(&w, &mut g);
        for (j, &gj) in g.iter().enumerate() {
            bound += (gj * self.lo[j]).min(gj * self.hi[j]);
        }
        bound
    }

    /// The subgradient of the violation at the linearised residual after step `d` that is
    /// ±1 on violated rows and 0 elsewhere (`d = None`: at the iterate).
    pub fn violation_signs(&self, d: Option<&[f64]>) -> Vec<f64> {
        let mut r = self.c.to_vec();
        if let Some(d) = d {
            self.jac.mul_add(d, &mut r);
        }
        r.iter()
            .zip(self.gl.iter().zip(self.gu))
            .map(|(&r, (&l, &u))| {
                if r > u {
                    1.0
                } else if r < l {
                    -1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The best of the bounds for the candidate dual vectors: the violation's subgradients
    /// at the step `d` and at the iterate, and `lambda / penalty`.
    pub fn best_bound(&self, d: &[f64], lambda: &[f64], penalty: f64) -> f64 {
        let scaled: Vec<f64> = lambda.iter().map(|l| l / penalty).collect();
        [self.violation_signs(Some(d)), self.violation_signs(None), scaled]
            .iter()
            .map(|w| self.least_violation_bound(w))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::violation;
    use proptest::prelude::*;

    /// A dense m × n matrix as a Csc.
    fn csc(m: usize, n: usize, a: &[f64]) -> Csc {
        let (mut colptr, mut rowidx, mut values) = (vec![0], vec![], vec![]);
        for j in 0..n {
            for i in 0..m {
                if a[i * n + j] != 0.0 {
                    rowidx.push(i);
                    values.push(a[i * n + j]);
                }
            }
            colptr.push(rowidx.len());
        }
        Csc { nrows: m, ncols: n, colptr, rowidx, values }
    }

    /// The least ℓ1 violation over the box by brute force: the minimum of a convex
    /// piecewise-linear function of two variables lies at a vertex of the arrangement of
    /// the box sides and the rows' breakpoint lines, so try all pairwise intersections.
    fn least_violation_2d(lin: &Linearised) -> f64 {
        let mut lines: Vec<(f64, f64, f64)> =
            vec![(1.0, 0.0, lin.lo[0]), (1.0, 0.0, lin.hi[0]), (0.0, 1.0, lin.lo[1]), (0.0, 1.0, lin.hi[1])];
        let row = |i: usize, j: usize| {
            (lin.jac.colptr[j]..lin.jac.colptr[j + 1])
                .find(|&k| lin.jac.rowidx[k] == i)
                .map_or(0.0, |k| lin.jac.values[k])
        };
        for i in 0..lin.c.len() {
            for side in [lin.gl[i], lin.gu[i]] {
                if side.is_finite() {
                    lines.push((row(i, 0), row(i, 1), side - lin.c[i]));
                }
            }
        }
        let value = |d: [f64; 2]| {
            let mut r = lin.c.to_vec();
            lin.jac.mul_add(&d, &mut r);
            violation(&r, lin.gl, lin.gu).0
        };
        let mut best = f64::INFINITY;
        for (a, p) in lines.iter().enumerate() {
            for q in &lines[a + 1..] {
                let det = p.0 * q.1 - p.1 * q.0;
                if det.abs() < 1e-12 {
                    continue;
                }
                let d = [(p.2 * q.1 - p.1 * q.2) / det, (p.0 * q.2 - p.2 * q.0) / det];
                let inside = (0..2).all(|j| d[j] >= lin.lo[j] - 1e-12 && d[j] <= lin.hi[j] + 1e-12);
                if inside {
                    best = best.min(value(d));
                }
            }
        }
        best
    }

    #[test]
    fn the_lp_dual_gives_the_least_violation_itself() {
        // |1 + d0| over |d0| ≤ 0.25: least violation 0.75, attained by the dual w = 1
        let jac = csc(1, 1, &[1.0]);
        let lin = Linearised { c: &[1.0], gl: &[0.0], gu: &[0.0], jac: &jac, lo: &[-0.25], hi: &[0.25] };
        assert!((lin.least_violation_bound(&[1.0]) - 0.75).abs() < 1e-15);
        // a dual outside [-1, 1] is clipped, not trusted
        assert!((lin.least_violation_bound(&[7.0]) - 0.75).abs() < 1e-15);
        assert_eq!(lin.least_violation_bound(&[0.0]), 0.0);
        // a lower side only: max(0, 2 − (c + d)) with c = 1, d ≤ 0.5: least 0.5 at w = −1;
        // the positive sign is outside that row's domain and gives the trivial bound
        let lin = Linearised { c: &[1.0], gl: &[2.0], gu: &[f64::INFINITY], jac: &jac, lo: &[-1.0], hi: &[0.5] };
        assert!((lin.least_violation_bound(&[-1.0]) - 0.5).abs() < 1e-15);
        assert_eq!(lin.least_violation_bound(&[1.0]), 0.0);
        assert!((lin.best_bound(&[0.5], &[0.0], 1.0) - 0.5).abs() < 1e-15);
    }

    proptest! {
        /// Every dual vector gives a bound no larger than the least violation, and the best
        /// of the candidates is never above it either (three rows of every kind, two
        /// variables, random boxes).
        #[test]
        fn the_bound_never_exceeds_the_least_violation(
            a in proptest::collection::vec(-2.0f64..2.0, 6),
            c in proptest::collection::vec(-3.0f64..3.0, 3),
            kinds in proptest::collection::vec(0usize..4, 3),
            lo in proptest::collection::vec(-1.0f64..0.0, 2),
            hi in proptest::collection::vec(0.0f64..1.0, 2),
            w in proptest::collection::vec(-1.5f64..1.5, 3),
            d in proptest::collection::vec(-1.0f64..1.0, 2),
        ) {
            let (mut gl, mut gu) = (vec![0.0; 3], vec![0.0; 3]);
            for i in 0..3 {
                (gl[i], gu[i]) = match kinds[i] {
                    0 => (0.5, 0.5),
                    1 => (-0.5, f64::INFINITY),
                    2 => (f64::NEG_INFINITY, 0.5),
                    _ => (-0.5, 0.5),
                };
            }
            let jac = csc(3, 2, &a);
            let lin = Linearised { c: &c, gl: &gl, gu: &gu, jac: &jac, lo: &lo, hi: &hi };
            let least = least_violation_2d(&lin);
            let tol = 1e-9 * (1.0 + least);
            prop_assert!(lin.least_violation_bound(&w) <= least + tol, "w {:?}: {} > {}", w, lin.least_violation_bound(&w), least);
            let d: Vec<f64> = (0..2).map(|j| d[j].clamp(lo[j], hi[j])).collect();
            prop_assert!(lin.best_bound(&d, &w, 0.7) <= least + tol);
        }
    }
}
