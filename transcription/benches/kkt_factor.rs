//! The sparse LDLᵀ of the SQP's Newton system on the 30-node gait NLP (effort goal,
//! mirror periodicity, regularisation 0.012): factor non-zeros, symbolic analysis and
//! numeric factorisation per elimination order and supernode partition, and the per
//! interior-point cost of one clarabel QP shaped like the SQP's
//! (`cargo bench -p transcription --bench kkt_factor`). A plain timing harness: every
//! figure is the median of repeated runs in this process.

use solvers::kkt::{KktMatrix, KktOrder, Supernodes};
use solvers::Nlp;

#[path = "common/gait_cycle.rs"]
mod gait_cycle;
#[path = "common/kkt_shapes.rs"]
mod kkt_shapes;
#[path = "common/timing.rs"]
mod timing;
use timing::time;

fn main() {
    newton_systems(0.012);
    // without regularisation (the gait study's last stage) 30 variables have no Hessian
    // diagonal entry; here the shift δ_w gives them a pivot, in the SQP δ_w may be 0
    newton_systems(0.0);
}

/// The Newton system of the gait NLP with the given regularisation weight, per order, and
/// clarabel's KKT of the SQP's elastic QP on the same Hessian and Jacobian patterns.
fn newton_systems(regularization: f64) {
    let t = kkt_shapes::gait_nlp(30, regularization);
    let (n, m) = (t.n(), t.m());
    let y = t.random_guess(1);
    let lambda: Vec<f64> = (0..m).map(|i| ((i * 7) % 11) as f64 / 11.0 - 0.5).collect();
    let hp = t.hessian_pattern();
    let jp = t.jacobian_pattern();
    let mut hv = vec![0.0; hp.nnz()];
    let mut jv = vec![0.0; jp.nnz()];
    t.hessian_values(&y, 1.0, &lambda, &mut hv).expect("Hessian");
    t.jacobian_values(&y, &mut jv).expect("Jacobian");
    // the Newton system with every variable free and every row held
    let entries = kkt_shapes::newton_entries(&t);
    let vals: Vec<f64> = hv.iter().chain(&jv).copied().collect();
    let kkt_nnz = {
        let mut e = entries.clone();
        e.extend((0..n + m).map(|j| (j, j)));
        e.sort_unstable();
        e.dedup();
        e.len()
    };
    let curved = {
        let mut d = vec![false; n];
        hp.entries().filter(|(r, c)| r == c).for_each(|(r, _)| d[r] = true);
        d.iter().filter(|&&x| x).count()
    };
    println!(
        "\nNewton KKT of the 30-node gait NLP, regularisation {regularization}: order {} ({n} primal, {curved} with a Hessian diagonal, {m} rows), {kkt_nnz} non-zeros in its upper triangle",
        n + m
    );
    // the smallest shift δ_w of the ladder 1e-4·8^k that gives the inertia of a minimum
    let shift = {
        let (mut k, slots) = KktMatrix::with_order(n + m, n, &entries, KktOrder::RowsBeforeVariables).expect("KKT");
        let mut delta = 1e-4;
        loop {
            let v = k.values_mut();
            v.fill(0.0);
            for (s, x) in slots.iter().zip(&vals) {
                v[*s] += x;
            }
            for j in 0..n {
                k.add_to_diagonal(j, delta);
            }
            for r in n..n + m {
                k.add_to_diagonal(r, -1e-8);
            }
            if k.factorise(1e-20).expect("factorise") == 0 || delta > 1e12 {
                break delta;
            }
            delta *= 8.0;
        }
    };
    println!(
        "Hessian shift for the inertia of a minimum: {shift:.3e}; wrong: pivots off that inertia (all {}: a zero pivot stopped the factorisation)",
        n + m
    );
    println!(
        "{:>22} {:>12} {:>10} {:>14} {:>14} {:>8} {:>8}",
        "order", "supernodes", "nnz(L)", "symbolic [ms]", "numeric [ms]", "wrong", "Mflop"
    );
    for order in [KktOrder::RowsBeforeVariables, KktOrder::DualFirst, KktOrder::Amd, KktOrder::AmdCurvedFirst] {
        for sn in [Supernodes::Fundamental, Supernodes::Relaxed] {
            let mut built = None;
            let ts = time(5, || built = Some(KktMatrix::with_options(n + m, n, &entries, order, sn).expect("KKT")));
            let (mut k, slots) = built.expect("built");
            for (s, v) in slots.iter().zip(&vals) {
                k.values_mut()[*s] += v;
            }
            for j in 0..n {
                k.add_to_diagonal(j, shift);
            }
            for r in n..n + m {
                k.add_to_diagonal(r, -1e-8);
            }
            let mut wrong = 0;
            let tf = time(21, || wrong = k.factorise(1e-20).expect("factorise"));
            println!(
                "{:>22} {:>12} {:>10} {:>14.2} {:>14.2} {:>8} {:>8.1}",
                format!("{order:?}"),
                format!("{sn:?}"),
                k.factor_nnz(),
                ts * 1e3,
                tf * 1e3,
                wrong,
                k.factor_flops() * 1e-6
            );
        }
    }

    // clarabel's KKT of the SQP's elastic QP, as clarabel assembles it
    let (qe, row, nz) = kkt_shapes::elastic_qp_entries(&t);
    let (k, _) = KktMatrix::with_options(row, nz, &qe, KktOrder::Amd, Supernodes::Relaxed).expect("QP KKT");
    println!(
        "clarabel's KKT of the elastic QP (AMD, relaxed supernodes): order {row} ({nz} variables, {} rows), nnz(L) {}, {:.1} Mflop",
        row - nz,
        k.factor_nnz(),
        k.factor_flops() * 1e-6
    );
}
