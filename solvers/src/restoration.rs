//! Feasibility restoration: a Levenberg–Marquardt method on ½‖v(x)‖², where v is the
//! constraint violation (equality residuals and the violated sides of inequalities),
//! within the variable bounds.
//!
//! The ℓ1 penalty of the main SQP has local minimisers of the violation that are not
//! feasible points — it sticks where each residual's sign pattern blocks progress. The
//! squared ℓ2 violation is smooth, and with a full-rank Jacobian its Gauss–Newton steps
//! reach a feasible point fast. Each step solves the sparse QP
//!
//! minimise ½ μ‖d‖² + ½‖r‖² subject to J d − r = −v(x), x_L ≤ x + d ≤ x_U,
//!
//! whose Hessian is diagonal (the residual r is a variable), so the QP stays as sparse
//! as the Jacobian.

use crate::nlp::{EvalError, Nlp};
use crate::qp::{Csc, Qp, QpSolver};
use ad::Pattern;

/// Outcome of a restoration phase.
pub(crate) struct Restored {
    pub x: Vec<f64>,
    pub c: Vec<f64>,
    pub iterations: usize,
    pub qp_solves: usize,
    pub qp_iterations: u64,
}

fn violation_vector(c: &[f64], gl: &[f64], gu: &[f64]) -> Vec<f64> {
    c.iter()
        .zip(gl.iter().zip(gu))
        .map(|(&ci, (&l, &u))| {
            if ci < l {
                ci - l
            } else if ci > u {
                ci - u
            } else {
                0.0
            }
        })
        .collect()
}

fn sq(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// Run restoration from `x` until the max violation is below `target` (or no progress).
pub(crate) fn restore<P: Nlp, Q: QpSolver>(
    nlp: &P,
    qp: &mut Q,
    x: &[f64],
    c: &[f64],
    target: f64,
    max_iter: usize,
) -> Result<Restored, EvalError> {
    let (n, m) = (nlp.n(), nlp.m());
    let b = nlp.bounds();
    let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
    let jpat: &Pattern = nlp.jacobian_pattern();
    let mut x = x.to_vec();
    let mut c = c.to_vec();
    let mut v = violation_vector(&c, gl, gu);
    let mut mu = 1e-4 * (1.0 + sq(&v).sqrt());
    let mut jv = vec![0.0; jpat.nnz()];
    let (mut qp_solves, mut qp_iterations) = (0, 0u64);
    let mut it = 0;
    while it < max_iter && v.iter().fold(0.0f64, |a, r| a.max(r.abs())) > target {
        it += 1;
        nlp.jacobian_values(&x, &mut jv)?;
        // rows with a violation (equalities always)
        let rows: Vec<usize> = (0..m).filter(|&i| v[i] != 0.0 || gl[i] == gu[i]).collect();
        let mut row_of = vec![usize::MAX; m];
        for (k, &i) in rows.iter().enumerate() {
            row_of[i] = k;
        }
        let mr = rows.len();
        let nz = n + mr;
        // A: [J_rows, −I] (equalities), then d ≤ hi, −d ≤ −lo
        let mut trip: Vec<(usize, usize, f64)> = Vec::with_capacity(jv.len() + mr + 2 * n);
        for (k, (i, j)) in jpat.entries().enumerate() {
            if row_of[i] != usize::MAX {
                trip.push((row_of[i], j, jv[k]));
            }
        }
        for k in 0..mr {
            trip.push((k, n + k, -1.0));
        }
        let mut bvec = vec![0.0; mr + 2 * n];
        for (k, &i) in rows.iter().enumerate() {
            bvec[k] = -v[i];
        }
        for j in 0..n {
            trip.push((mr + j, j, 1.0));
            trip.push((mr + n + j, j, -1.0));
            bvec[mr + j] = if xu[j].is_finite() { xu[j] - x[j] } else { 1e20 };
            bvec[mr + n + j] = if xl[j].is_finite() { x[j] - xl[j] } else { 1e20 };
        }
        let pat = Pattern::from_entries(mr + 2 * n, nz, trip.iter().map(|t| (t.0, t.1)));
        let mut vals = vec![0.0; pat.nnz()];
        for &(r, col, val) in &trip {
            vals[pat.find(r, col).expect("entry")] += val;
        }
        let a = Csc {
            nrows: mr + 2 * n,
            ncols: nz,
            colptr: pat.col_ptr().to_vec(),
            rowidx: pat.row_idx().to_vec(),
            values: vals,
        };
        let loop_result = loop {
            let p = Csc {
                nrows: nz,
                ncols: nz,
                colptr: (0..=nz).collect(),
                rowidx: (0..nz).collect(),
                values: (0..nz).map(|k| if k < n { mu } else { 1.0 }).collect(),
            };
            qp_solves += 1;
            let sol = match qp.solve(&Qp { p: &p, q: &vec![0.0; nz], a: &a, b: &bvec, n_eq: mr }) {
                Ok(s) => s,
                Err(_) => {
                    mu *= 10.0;
                    if mu > 1e12 {
                        break None;
                    }
                    continue;
                }
            };
            qp_iterations += sol.iterations as u64;
            let xn: Vec<f64> = (0..n).map(|j| (x[j] + sol.z[j]).clamp(xl[j], xu[j])).collect();
            let mut cn = vec![0.0; m];
            let ok = nlp.constraints(&xn, &mut cn).is_ok() && cn.iter().all(|v| v.is_finite());
            if ok {
                let vn = violation_vector(&cn, gl, gu);
                let pred = sq(&v) - sq(&sol.z[n..]);
                if sq(&vn) < sq(&v) - 1e-4 * pred.max(0.0) {
                    mu = (mu / 3.0).max(1e-12);
                    break Some((xn, cn, vn));
                }
            }
            mu *= 4.0;
            if mu > 1e12 {
                break None;
            }
        };
        match loop_result {
            Some((xn, cn, vn)) => {
                x = xn;
                c = cn;
                v = vn;
            }
            None => break,
        }
    }
    Ok(Restored { x, c, iterations: it, qp_solves, qp_iterations })
}
