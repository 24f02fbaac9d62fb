//! The gait NLP's two KKT systems as the SQP factorises them: the Newton system (every
//! variable free, every row held) and clarabel's KKT of the elastic QP, by their
//! upper-triangle entries.

use models::gait2d::{Gait2d, Gait2dParams};
use solvers::Nlp;
use transcription::{Boundary, OcpProblem, Transcription};

use super::gait_cycle;

/// The gait NLP of the benchmarks on `nodes` nodes per half cycle, with the regularisation
/// weight `regularization` (0: none).
pub fn gait_nlp(nodes: usize, regularization: f64) -> Transcription<Gait2d> {
    let gait = Gait2d::new(Gait2dParams::recommended());
    let map = gait_cycle::mirror_map(&gait);
    let mut p = OcpProblem::new(gait, nodes, 0.5 * gait_cycle::CYCLE_S);
    p.boundary(Boundary::Periodic(map));
    if regularization > 0.0 {
        p.add_regularization(regularization);
    }
    p.transcribe().expect("the gait NLP transcribes")
}

/// The Newton system's upper-triangle entries: the Hessian's over the primal block, the
/// Jacobian's as column j, row n + i.
pub fn newton_entries(t: &Transcription<Gait2d>) -> Vec<(usize, usize)> {
    let n = t.n();
    let mut entries: Vec<(usize, usize)> = t.hessian_pattern().entries().map(|(r, c)| (r.min(c), r.max(c))).collect();
    entries.extend(t.jacobian_pattern().entries().map(|(i, j)| (j, n + i)));
    entries
}

/// clarabel's KKT of the SQP's elastic QP: variables [d, p, q] (two slacks per equality
/// row), rows [J d − p + q = −c | ±d ≤ box | −p, −q ≤ 0], every row of A a dual row of the
/// quasi-definite matrix as clarabel assembles it. Returns the entries, the order and
/// the number of variables.
pub fn elastic_qp_entries(t: &Transcription<Gait2d>) -> (Vec<(usize, usize)>, usize, usize) {
    let (n, m) = (t.n(), t.m());
    let nz = n + 2 * m;
    let mut qe: Vec<(usize, usize)> = t.hessian_pattern().entries().map(|(r, c)| (r.min(c), r.max(c))).collect();
    let mut row = nz;
    for (i, j) in t.jacobian_pattern().entries() {
        qe.push((j, row + i));
    }
    for i in 0..m {
        qe.push((n + 2 * i, row + i));
        qe.push((n + 2 * i + 1, row + i));
    }
    row += m;
    for j in 0..n {
        qe.push((j, row + 2 * j));
        qe.push((j, row + 2 * j + 1));
    }
    row += 2 * n;
    for k in 0..2 * m {
        qe.push((n + k, row + k));
    }
    row += 2 * m;
    (qe, row, nz)
}
