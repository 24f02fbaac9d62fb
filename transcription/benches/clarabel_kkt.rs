//! clarabel's KKT matrix of the SQP's QP on the 30-node gait NLP, factorised the way
//! clarabel's faer backend does it (faer 0.21: clarabel's AMD order, faer's default
//! supernode relaxation and supernodal threshold, dynamic regularisation by the expected
//! pivot signs) and by the project's own LDLᵀ (faer 0.24, AMD, relaxed supernodes), per
//! form of the QP: the elastic QP the SQP solves (two slacks per equality row, each with
//! its sign row, and two rows per variable for the step box), and the same without the
//! slacks or without the box rows. Prints the order, the supernodes, nonzeros of L and the
//! median times of one numeric factorisation and one solve. An interior-point iteration of
//! clarabel costs one factorisation and three solves; that sum is also given for faer
//! 0.21's simplicial factorisation, which clarabel's threshold picks only for small factors
//! (`cargo bench -p transcription --bench clarabel_kkt`). A plain timing harness: every
//! figure is the median of repeated runs in this process, and the matrix values are
//! quasi-definite stand-ins (they do not change the work).

use f21::dyn_stack::{MemBuffer, MemStack, StackReq};
use f21::sparse::linalg::cholesky::{self as chol21, SymbolicCholeskyRaw};
use f21::sparse::linalg::SupernodalThreshold;
use faer021 as f21;
use models::gait2d::{Gait2d, Gait2dParams};
use solvers::kkt::{KktMatrix, KktOrder, Supernodes};
use solvers::Nlp;
use transcription::{Boundary, OcpProblem, Transcription};

#[path = "common/gait_cycle.rs"]
mod gait_cycle;
#[path = "common/timing.rs"]
mod timing;
use timing::time;

/// Repetitions per timed figure.
const REPS: usize = 21;

fn problem() -> Transcription<Gait2d> {
    let gait = Gait2d::new(Gait2dParams::recommended());
    let map = gait_cycle::mirror_map(&gait);
    let mut p = OcpProblem::new(gait, 30, 0.5 * gait_cycle::CYCLE_S);
    p.boundary(Boundary::Periodic(map));
    p.transcribe().expect("the gait NLP transcribes")
}

/// The upper-triangle pattern of one form of the QP's KKT matrix: variables first (d,
/// then the slacks), then one row per constraint of A, as clarabel assembles it.
struct KktForm {
    name: &'static str,
    dim: usize,
    n_primal: usize,
    entries: Vec<(usize, usize)>,
}

fn form(t: &Transcription<Gait2d>, name: &'static str, slacks: bool, step_box: bool) -> KktForm {
    let (n, m) = (t.n(), t.m());
    let n_primal = if slacks { n + 2 * m } else { n };
    let mut entries: Vec<(usize, usize)> = t.hessian_pattern().entries().map(|(r, c)| (r.min(c), r.max(c))).collect();
    let mut row = n_primal;
    // J d − p + q = −c
    entries.extend(t.jacobian_pattern().entries().map(|(i, j)| (j, row + i)));
    if slacks {
        for i in 0..m {
            entries.push((n + 2 * i, row + i));
            entries.push((n + 2 * i + 1, row + i));
        }
    }
    row += m;
    // lo ≤ d ≤ hi
    if step_box {
        for j in 0..n {
            entries.push((j, row + 2 * j));
            entries.push((j, row + 2 * j + 1));
        }
        row += 2 * n;
    }
    // p, q ≥ 0
    if slacks {
        entries.extend((0..2 * m).map(|k| (n + k, row + k)));
        row += 2 * m;
    }
    KktForm { name, dim: row, n_primal, entries }
}

/// Quasi-definite values for the pattern: off-diagonals 0.1, diagonals dominant, positive
/// on the variables and negative on the rows. Returns the upper triangle column by column
/// (rows sorted, the diagonal included).
fn values(f: &KktForm) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); f.dim];
    let mut off = vec![0.0; f.dim];
    for &(r, c) in &f.entries {
        if r != c {
            cols[c].push((r, 0.1));
            off[r] += 0.1;
            off[c] += 0.1;
        }
    }
    for (j, col) in cols.iter_mut().enumerate() {
        col.push((j, diagonal(f, j, off[j])));
        col.sort_by_key(|e| e.0);
        col.dedup_by_key(|e| e.0);
    }
    let mut col_ptr = vec![0];
    let (mut row_idx, mut vals) = (Vec::new(), Vec::new());
    for col in &cols {
        row_idx.extend(col.iter().map(|e| e.0));
        vals.extend(col.iter().map(|e| e.1));
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, vals)
}

fn diagonal(f: &KktForm, j: usize, off: f64) -> f64 {
    if j < f.n_primal {
        1.0 + off
    } else {
        -1.0 - off
    }
}

/// The upper triangle of P A Pᵀ (`new_of[old]` the new index), rows sorted.
fn permuted_upper(
    col_ptr: &[usize],
    row_idx: &[usize],
    vals: &[f64],
    new_of: &[usize],
) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let n = new_of.len();
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for c in 0..n {
        for k in col_ptr[c]..col_ptr[c + 1] {
            let (r, c) = (new_of[row_idx[k]], new_of[c]);
            cols[r.max(c)].push((r.min(c), vals[k]));
        }
    }
    let mut out = (vec![0], Vec::new(), Vec::new());
    for col in &mut cols {
        col.sort_by_key(|e| e.0);
        out.1.extend(col.iter().map(|e| e.0));
        out.2.extend(col.iter().map(|e| e.1));
        out.0.push(out.1.len());
    }
    out
}

/// faer 0.21 as clarabel's backend calls it, with the given supernodal threshold
/// (clarabel's is `AUTO`): (supernodes or "simplicial", stored values of L below the
/// diagonal, factorisation ms, solve ms).
fn faer021(f: &KktForm, threshold: SupernodalThreshold) -> (String, usize, f64, f64) {
    let (col_ptr, row_idx, vals) = values(f);
    // clarabel's order: the amd crate with its dense-row threshold raised 1.5×, the matrix
    // permuted before faer sees it (faer then keeps the identity order)
    let mut control = amd::Control::default();
    control.dense *= 1.5;
    let (perm, iperm, _) = amd::order(f.dim, &col_ptr, &row_idx, &control).expect("AMD order");
    let (col_ptr, row_idx, vals) = permuted_upper(&col_ptr, &row_idx, &vals, &iperm);
    let signs: Vec<i8> = perm.iter().map(|&old| if old < f.n_primal { 1 } else { -1 }).collect();
    let pattern = f21::sparse::SymbolicSparseColMatRef::new_checked(f.dim, f.dim, &col_ptr, None, &row_idx);
    let params = chol21::CholeskySymbolicParams { supernodal_flop_ratio_threshold: threshold, ..Default::default() };
    let symbolic =
        chol21::factorize_symbolic_cholesky(pattern, f21::Side::Upper, chol21::SymmetricOrdering::Identity, params)
            .expect("faer 0.21 symbolic analysis");
    let kind = match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => "simplicial".to_string(),
        SymbolicCholeskyRaw::Supernodal(s) => format!("{}", s.n_supernodes()),
    };
    let par = f21::Par::Seq;
    let ldlt_params = Default::default();
    let mut work = MemBuffer::new(StackReq::any_of(&[
        symbolic.factorize_numeric_ldlt_scratch::<f64>(par, ldlt_params),
        symbolic.solve_in_place_scratch::<f64>(1, par),
    ]));
    let a = f21::sparse::SparseColMatRef::new(pattern, &vals);
    let mut l = vec![0.0; symbolic.len_val()];
    let factorise = |l: &mut [f64], work: &mut MemBuffer| {
        // clarabel's dynamic regularisation (its default delta and epsilon)
        let reg = f21::linalg::cholesky::ldlt::factor::LdltRegularization {
            dynamic_regularization_signs: Some(&signs),
            dynamic_regularization_delta: 2e-7,
            dynamic_regularization_epsilon: 1e-13,
        };
        symbolic
            .factorize_numeric_ldlt(l, a, f21::Side::Upper, reg, par, MemStack::new(work), ldlt_params)
            .expect("faer 0.21 numeric factorisation");
    };
    let t_factor = time(REPS, || factorise(&mut l, &mut work));
    let mut b = vec![1.0; f.dim];
    let ldlt = chol21::LdltRef::new(&symbolic, &l);
    let t_solve = time(REPS, || {
        // a fresh right-hand side each time (repeated solves in place would shrink it
        // towards subnormal numbers)
        b.fill(1.0);
        ldlt.solve_in_place_with_conj(
            f21::Conj::No,
            f21::MatMut::from_column_major_slice_mut(&mut b, f.dim, 1),
            par,
            MemStack::new(&mut work),
        )
    });
    (kind, symbolic.len_val() - f.dim, 1e3 * t_factor, 1e3 * t_solve)
}

/// The project's LDLᵀ (faer 0.24): (nnz(L), Mflop, factorisation ms, solve ms).
fn faer024(f: &KktForm) -> (usize, f64, f64, f64) {
    let (mut k, slots) = KktMatrix::with_options(f.dim, f.n_primal, &f.entries, KktOrder::Amd, Supernodes::Relaxed)
        .expect("the KKT structure");
    let mut off = vec![0.0; f.dim];
    {
        let v = k.values_mut();
        for (&(r, c), &s) in f.entries.iter().zip(&slots) {
            if r != c {
                v[s] = 0.1;
                off[r] += 0.1;
                off[c] += 0.1;
            }
        }
    }
    for (j, &o) in off.iter().enumerate() {
        k.add_to_diagonal(j, diagonal(f, j, o));
    }
    let t_factor = time(REPS, || {
        assert_eq!(k.factorise(0.0).expect("factorisation"), 0, "quasi-definite values have the expected inertia");
    });
    let mut b = vec![1.0; f.dim];
    let t_solve = time(REPS, || {
        b.fill(1.0);
        k.solve(&mut b).expect("solve")
    });
    (k.factor_nnz(), 1e-6 * k.factor_flops(), 1e3 * t_factor, 1e3 * t_solve)
}

fn main() {
    let t = problem();
    println!(
        "clarabel's KKT matrix of the QP on the 30-node gait NLP ({} variables, {} constraints); times in ms, medians of {REPS}",
        t.n(),
        t.m()
    );
    println!(
        "{:<34} {:>6} | {:>11} {:>8} {:>7} {:>6} {:>9} {:>11} | {:>8} {:>6} {:>7} {:>6} {:>9}",
        "form",
        "order",
        "supernodes",
        "nnz(L)",
        "factor",
        "solve",
        "IP iter",
        "simplicial",
        "nnz(L)",
        "Mflop",
        "factor",
        "solve",
        "IP iter"
    );
    println!("{:<41} | {:^58} | {:^41}", "", "faer 0.21 (clarabel's backend)", "faer 0.24 (the Newton systems')");
    for (name, slacks, step_box) in [
        ("elastic, step box (the SQP's QP)", true, true),
        ("elastic, no step box rows", true, false),
        ("tight (no slacks), step box", false, true),
        ("tight, no step box rows", false, false),
    ] {
        let f = form(&t, name, slacks, step_box);
        let (kind, nnz21, f21_ms, s21_ms) = faer021(&f, SupernodalThreshold::AUTO);
        // what an interior-point iteration would cost if clarabel let faer factorise
        // simplicially (its threshold is not a setting)
        let (_, _, fs_ms, ss_ms) = faer021(&f, SupernodalThreshold::FORCE_SIMPLICIAL);
        let (nnz24, mflop, f24_ms, s24_ms) = faer024(&f);
        println!(
            "{:<34} {:>6} | {:>11} {:>8} {:>7.2} {:>6.2} {:>9.2} {:>11.2} | {:>8} {:>6.1} {:>7.2} {:>6.2} {:>9.2}",
            f.name,
            f.dim,
            kind,
            nnz21,
            f21_ms,
            s21_ms,
            f21_ms + 3.0 * s21_ms,
            fs_ms + 3.0 * ss_ms,
            nnz24,
            mflop,
            f24_ms,
            s24_ms,
            f24_ms + 3.0 * s24_ms
        );
    }
}
