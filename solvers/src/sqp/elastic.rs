//! The elastic QP subproblem: its fixed structure (built once per solve) and the
//! pieces that change per iteration (Jacobian values, right-hand side, linear cost).

use crate::newton::ActiveSet;
use crate::nlp::NlpBounds;
use crate::qp::Csc;
use ad::Pattern;

/// Kind of a constraint row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum RowKind {
    Equality,
    Inequality { lower: bool, upper: bool },
    Free,
}

/// The elastic QP's fixed structure: variables z = [d, slacks], rows
/// [equalities | inequality lower | inequality upper | d ≤ hi | −d ≤ −lo | −slack ≤ 0].
pub(super) struct ElasticStructure {
    n: usize,
    nz: usize,
    /// QP row of each constraint's equality / lower / upper row.
    eq_row: Vec<usize>,
    lo_row: Vec<usize>,
    up_row: Vec<usize>,
    pub(super) n_eq: usize,
    n_rows: usize,
    pub(super) a: Csc,
    /// For each Jacobian value k: the A value slots and signs it goes to.
    jmap: Vec<[(usize, f64); 2]>,
    /// First row of the d-bound block.
    bound_row: usize,
}

const NONE: usize = usize::MAX;

impl ElasticStructure {
    pub(super) fn new(n: usize, g_lower: &[f64], g_upper: &[f64], jac: &Pattern) -> Self {
        let m = g_lower.len();
        let kinds: Vec<RowKind> = (0..m)
            .map(|i| {
                let (l, u) = (g_lower[i], g_upper[i]);
                if l == u {
                    RowKind::Equality
                } else if l.is_finite() || u.is_finite() {
                    RowKind::Inequality { lower: l.is_finite(), upper: u.is_finite() }
                } else {
                    RowKind::Free
                }
            })
            .collect();
        let mut row = 0;
        let (mut eq_row, mut lo_row, mut up_row) = (vec![NONE; m], vec![NONE; m], vec![NONE; m]);
        for i in 0..m {
            if kinds[i] == RowKind::Equality {
                eq_row[i] = row;
                row += 1;
            }
        }
        let n_eq = row;
        for i in 0..m {
            if let RowKind::Inequality { lower: true, .. } = kinds[i] {
                lo_row[i] = row;
                row += 1;
            }
        }
        for i in 0..m {
            if let RowKind::Inequality { upper: true, .. } = kinds[i] {
                up_row[i] = row;
                row += 1;
            }
        }
        // slack columns
        let mut slack_entries: Vec<(usize, usize, f64)> = Vec::new(); // (row, col, value)
        let mut col = n;
        for i in 0..m {
            match kinds[i] {
                RowKind::Equality => {
                    slack_entries.push((eq_row[i], col, -1.0));
                    slack_entries.push((eq_row[i], col + 1, 1.0));
                    col += 2;
                }
                RowKind::Inequality { lower, upper } => {
                    if lower {
                        slack_entries.push((lo_row[i], col, -1.0));
                    }
                    if upper {
                        slack_entries.push((up_row[i], col, -1.0));
                    }
                    col += 1;
                }
                RowKind::Free => {}
            }
        }
        let nz = col;
        let bound_row = row;
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        for j in 0..n {
            entries.push((bound_row + j, j, 1.0));
            entries.push((bound_row + n + j, j, -1.0));
        }
        let slack_row = bound_row + 2 * n;
        for s in n..nz {
            entries.push((slack_row + s - n, s, -1.0));
        }
        let n_rows = slack_row + nz - n;
        entries.extend(slack_entries);
        let jac_entries: Vec<(usize, usize)> = jac.entries().collect();
        let mut all: Vec<(usize, usize)> = entries.iter().map(|&(r, c, _)| (r, c)).collect();
        for &(i, j) in &jac_entries {
            for r in [eq_row[i], lo_row[i], up_row[i]] {
                if r != NONE {
                    all.push((r, j));
                }
            }
        }
        let pat = Pattern::from_entries(n_rows, nz, all);
        let mut values = vec![0.0; pat.nnz()];
        for &(r, c, v) in &entries {
            values[pat.find(r, c).expect("entry")] = v;
        }
        let jmap = jac_entries
            .iter()
            .map(|&(i, j)| {
                let mut slots = [(NONE, 0.0); 2];
                let mut t = 0;
                if eq_row[i] != NONE {
                    slots[t] = (pat.find(eq_row[i], j).expect("eq"), 1.0);
                    t += 1;
                }
                if lo_row[i] != NONE {
                    slots[t] = (pat.find(lo_row[i], j).expect("lo"), -1.0);
                    t += 1;
                }
                if up_row[i] != NONE {
                    slots[t] = (pat.find(up_row[i], j).expect("up"), 1.0);
                }
                slots
            })
            .collect();
        let a =
            Csc { nrows: n_rows, ncols: nz, colptr: pat.col_ptr().to_vec(), rowidx: pat.row_idx().to_vec(), values };
        Self { n, nz, eq_row, lo_row, up_row, n_eq, n_rows, a, jmap, bound_row }
    }

    /// Rows of the tight QP: the elastic QP's rows without the slacks' sign rows.
    fn tight_rows(&self) -> usize {
        self.bound_row + 2 * self.n
    }

    /// The elastic QP (P over z, q, b) without its slacks, the constraints linearised as
    /// they are: A, P and q over d, A and b without the slacks' sign rows. Its solution,
    /// widened ([`ElasticStructure::widen`]), is the elastic QP's whenever that has zero
    /// slacks. Built per call: only a tight attempt pays for it.
    pub(super) fn tight_qp(&self, p: &Csc, q: &[f64], b: &[f64]) -> (Csc, Csc, Vec<f64>, Vec<f64>) {
        let (n, rows) = (self.n, self.tight_rows());
        (self.a.leading_columns(n, rows), p.leading_columns(n, n), q[..n].to_vec(), b[..rows].to_vec())
    }

    /// A tight QP's solution (z over d, y over its rows) as a solution of the elastic QP
    /// with linear cost `q`: zero slacks, and the slacks' sign-row duals from their
    /// stationarity, q_s + Σ A_rs y_r − y_sign = 0. `None` when a dual would be negative,
    /// i.e. when a multiplier exceeds its slack's penalty and the elastic QP's solution
    /// pays for violation instead (exact-penalty theory: otherwise the two coincide).
    pub(super) fn widen(&self, z: &[f64], y: &[f64], q: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        let (n, rows) = (self.n, self.tight_rows());
        let mut zw = z.to_vec();
        zw.resize(self.nz, 0.0);
        let mut yw = y.to_vec();
        yw.resize(self.n_rows, 0.0);
        for s in n..self.nz {
            let mut dual = q[s];
            for k in self.a.colptr[s]..self.a.colptr[s + 1] {
                let r = self.a.rowidx[k];
                if r < rows {
                    dual += self.a.values[k] * y[r];
                }
            }
            if dual < -1e-9 * (1.0 + q[s].abs()) {
                return None;
            }
            yw[rows + s - n] = dual.max(0.0);
        }
        Some((zw, yw))
    }

    /// Whether the elastic QP's solution `z` pays for no violation (its slacks are zero to
    /// the QP's tolerance): then the next QP is likely to be solved tight.
    pub(super) fn slacks_vanish(&self, z: &[f64]) -> bool {
        z[self.n..].iter().all(|s| s.abs() <= 1e-8)
    }

    pub(super) fn set_jacobian(&mut self, jv: &[f64]) {
        for (k, slots) in self.jmap.iter().enumerate() {
            for &(s, sign) in slots {
                if s != NONE {
                    self.a.values[s] = sign * jv[k];
                }
            }
        }
    }

    /// Right-hand side for constraint values `c` and the step box [lo, hi].
    pub(super) fn rhs(&self, c: &[f64], bounds: &NlpBounds<'_>, lo: &[f64], hi: &[f64]) -> Vec<f64> {
        let (gl, gu) = (bounds.g_lower, bounds.g_upper);
        let mut b = vec![0.0; self.n_rows];
        for i in 0..c.len() {
            if self.eq_row[i] != NONE {
                b[self.eq_row[i]] = gl[i] - c[i];
            }
            if self.lo_row[i] != NONE {
                b[self.lo_row[i]] = c[i] - gl[i];
            }
            if self.up_row[i] != NONE {
                b[self.up_row[i]] = gu[i] - c[i];
            }
        }
        for j in 0..self.n {
            b[self.bound_row + j] = hi[j];
            b[self.bound_row + self.n + j] = -lo[j];
        }
        b
    }

    /// Objective vector: `g` (or zero) for d, `penalty` for every slack.
    pub(super) fn linear_cost(&self, g: Option<&[f64]>, penalty: f64) -> Vec<f64> {
        let mut q = vec![penalty; self.nz];
        match g {
            Some(g) => q[..self.n].copy_from_slice(g),
            None => q[..self.n].fill(0.0),
        }
        q
    }

    /// P over z from the convexified Hessian over d (optionally scaled).
    pub(super) fn quad(&self, h: &Csc, scale: f64) -> Csc {
        let mut colptr = h.colptr.clone();
        let last = *colptr.last().unwrap_or(&0);
        colptr.resize(self.nz + 1, last);
        Csc {
            nrows: self.nz,
            ncols: self.nz,
            colptr,
            rowidx: h.rowidx.clone(),
            values: h.values.iter().map(|v| v * scale).collect(),
        }
    }

    /// The active set a QP solution shows: bounds (not trust-region sides) and
    /// inequality sides with a positive multiplier.
    pub(super) fn active_set(&self, y: &[f64], lo: &[f64], hi: &[f64], bounds: &NlpBounds<'_>, x: &[f64]) -> ActiveSet {
        let (xl, xu) = (bounds.x_lower, bounds.x_upper);
        let n = self.n;
        let ymax = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = 1e-6 * (1.0 + ymax);
        let var = (0..n)
            .map(|j| {
                if xl[j] == xu[j] {
                    -1
                } else if y[self.bound_row + j] > tol && hi[j] == xu[j] - x[j] {
                    1
                } else if y[self.bound_row + n + j] > tol && lo[j] == xl[j] - x[j] {
                    -1
                } else {
                    0
                }
            })
            .collect();
        let row = (0..self.eq_row.len())
            .map(|i| {
                if self.eq_row[i] != NONE {
                    2
                } else if self.lo_row[i] != NONE && y[self.lo_row[i]] > tol {
                    -1
                } else if self.up_row[i] != NONE && y[self.up_row[i]] > tol {
                    1
                } else {
                    0
                }
            })
            .collect();
        ActiveSet { var, row }
    }

    /// Constraint multipliers from the QP duals.
    pub(super) fn multipliers(&self, y: &[f64], m: usize) -> Vec<f64> {
        (0..m)
            .map(|i| {
                let mut l = 0.0;
                if self.eq_row[i] != NONE {
                    l += y[self.eq_row[i]];
                }
                if self.lo_row[i] != NONE {
                    l -= y[self.lo_row[i]];
                }
                if self.up_row[i] != NONE {
                    l += y[self.up_row[i]];
                }
                l
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{ClarabelQp, Qp, QpSolver};

    /// min ½|d|² + gᵀd, g = (−4, 0), s.t. d0 + d1 = 1 and d0 − d1 ≤ 0.5 (linearised at
    /// c = 0), |d|∞ ≤ 10: the solution is d = (0.75, 0.25) with multipliers λ = 1.5 on the
    /// equality and 1.75 on the inequality. Returns the elastic structure, P, the right-hand
    /// side and the linear cost for the penalty `nu`.
    fn small_qp(nu: f64) -> (ElasticStructure, Csc, Vec<f64>, Vec<f64>) {
        let (gl, gu) = ([1.0, f64::NEG_INFINITY], [1.0, 0.5]);
        let jpat = Pattern::from_entries(2, 2, [(0, 0), (1, 0), (0, 1), (1, 1)]);
        let mut es = ElasticStructure::new(2, &gl, &gu, &jpat);
        let jv: Vec<f64> = jpat.entries().map(|(i, j)| if i == 1 && j == 1 { -1.0 } else { 1.0 }).collect();
        es.set_jacobian(&jv);
        let h = Csc { nrows: 2, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 1], values: vec![1.0, 1.0] };
        let p = es.quad(&h, 1.0);
        let bounds = NlpBounds { x_lower: &[], x_upper: &[], g_lower: &gl, g_upper: &gu };
        let b = es.rhs(&[0.0, 0.0], &bounds, &[-10.0, -10.0], &[10.0, 10.0]);
        let q = es.linear_cost(Some(&[-4.0, 0.0]), nu);
        (es, p, b, q)
    }

    fn solve(es: &ElasticStructure, a: &Csc, p: &Csc, q: &[f64], b: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let s = ClarabelQp::default().solve(&Qp { p, q, a, b, n_eq: es.n_eq }).expect("solved");
        (s.z, s.y)
    }

    #[test]
    fn the_tight_qp_widened_is_the_elastic_solution_when_the_penalty_covers_the_multipliers() {
        let (es, p, b, q) = small_qp(10.0);
        let (at, pt, qt, bt) = es.tight_qp(&p, &q, &b);
        let (zt, yt) = solve(&es, &at, &pt, &qt, &bt);
        let (zw, yw) = es.widen(&zt, &yt, &q).expect("multipliers below the penalty");
        let (ze, ye) = solve(&es, &es.a, &p, &q, &b);
        assert!(es.slacks_vanish(&ze) && es.slacks_vanish(&zw), "{ze:?}");
        for (w, e) in zw.iter().zip(&ze).chain(yw.iter().zip(&ye)) {
            assert!((w - e).abs() < 1e-6, "widened {zw:?} {yw:?}\nelastic {ze:?} {ye:?}");
        }
        assert!((zw[0] - 0.75).abs() < 1e-7 && (zw[1] - 0.25).abs() < 1e-7, "{zw:?}");
        let lambda = es.multipliers(&yw, 2);
        assert!((lambda[0] - 1.5).abs() < 1e-6 && (lambda[1] - 1.75).abs() < 1e-6, "{lambda:?}");
    }

    #[test]
    fn a_multiplier_above_the_penalty_sends_the_qp_back_to_its_slacks() {
        // ν = 1 < 1.75: the elastic QP pays for violating the inequality instead
        let (es, p, b, q) = small_qp(1.0);
        let (at, pt, qt, bt) = es.tight_qp(&p, &q, &b);
        let (zt, yt) = solve(&es, &at, &pt, &qt, &bt);
        assert!(es.widen(&zt, &yt, &q).is_none());
        let (ze, _) = solve(&es, &es.a, &p, &q, &b);
        assert!(!es.slacks_vanish(&ze), "{ze:?}");
    }
}
