//! How the two KKT systems of the gait NLP grow with the mesh: for 10, 30, 60 and 100
//! nodes per half cycle, the factor non-zeros nnz(L) and the multiply-adds of one numeric
//! factorisation of the Newton system (in the SQP's order, AMD with the curved variables
//! first, relaxed supernodes) and of clarabel's KKT of the elastic QP (AMD), with the
//! Newton system's numeric factorisation time, each also per node. Linear growth shows as
//! constant per-node columns (`cargo bench -p transcription --bench kkt_scaling`).

use solvers::kkt::{KktMatrix, KktOrder, Supernodes};
use solvers::Nlp;

#[path = "common/gait_cycle.rs"]
mod gait_cycle;
#[path = "common/kkt_shapes.rs"]
mod kkt_shapes;
#[path = "common/timing.rs"]
mod timing;

fn main() {
    println!(
        "{:>6} {:>8} {:>8} | {:>10} {:>10} {:>9} {:>11} {:>11} | {:>10} {:>10} {:>9} {:>11}",
        "nodes",
        "n",
        "m",
        "Newton L",
        "L / node",
        "Mflop",
        "Mflop/node",
        "factor [ms]",
        "QP L",
        "L / node",
        "Mflop",
        "Mflop/node"
    );
    for nodes in [10, 30, 60, 100] {
        let t = kkt_shapes::gait_nlp(nodes, 0.012);
        let (n, m) = (t.n(), t.m());
        let entries = kkt_shapes::newton_entries(&t);
        let (mut k, slots) =
            KktMatrix::with_options(n + m, n, &entries, KktOrder::AmdCurvedFirst, Supernodes::Relaxed).expect("KKT");
        // a quasi-definite matrix (unit primal diagonal, −1e-8 on the rows): the numeric
        // factorisation's cost depends on the pattern only
        for s in &slots {
            k.values_mut()[*s] += 1e-3;
        }
        for j in 0..n {
            k.add_to_diagonal(j, 1.0);
        }
        for r in n..n + m {
            k.add_to_diagonal(r, -1e-8);
        }
        let tf = timing::time(7, || {
            k.factorise(1e-20).expect("factorise");
        });
        let (qe, dim, nz) = kkt_shapes::elastic_qp_entries(&t);
        let (q, _) = KktMatrix::with_options(dim, nz, &qe, KktOrder::Amd, Supernodes::Relaxed).expect("QP KKT");
        let per = |x: f64| x / nodes as f64;
        println!(
            "{:>6} {:>8} {:>8} | {:>10} {:>10.0} {:>9.1} {:>11.3} {:>11.2} | {:>10} {:>10.0} {:>9.1} {:>11.3}",
            nodes,
            n,
            m,
            k.factor_nnz(),
            per(k.factor_nnz() as f64),
            k.factor_flops() * 1e-6,
            per(k.factor_flops() * 1e-6),
            tf * 1e3,
            q.factor_nnz(),
            per(q.factor_nnz() as f64),
            q.factor_flops() * 1e-6,
            per(q.factor_flops() * 1e-6)
        );
    }
}
