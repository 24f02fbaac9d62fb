use super::*;

/// K = [[4, 1, 1], [1, 3, 2], [1, 2, 0]] with one constraint row: inertia (2, 1).
fn small() -> KktMatrix {
    let entries = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2)];
    let (mut k, slots) = KktMatrix::new(3, 2, &entries).unwrap();
    let vals = [4.0, 1.0, 3.0, 1.0, 2.0];
    for (s, v) in slots.iter().zip(vals) {
        k.values_mut()[*s] += v;
    }
    // the dual block's regularisation −δ_c: the dual pivots come first
    k.add_to_diagonal(2, -1e-6);
    k
}

#[test]
fn solves_a_quasidefinite_system_and_reports_the_right_inertia() {
    let mut k = small();
    assert_eq!(k.factorise(1e-14).unwrap(), 0);
    let x_true = [1.0, -2.0, 0.5];
    let mut b = vec![0.0; 3];
    k.mul_add(&x_true, &mut b);
    k.solve(&mut b).unwrap();
    for (a, e) in b.iter().zip(x_true) {
        assert!((a - e).abs() < 1e-9, "{b:?}");
    }
}

#[test]
fn both_orders_solve_a_quasidefinite_system_alike() {
    // D = diag(2, 3, 4) positive, two constraint rows: quasi-definite, so the AMD order
    // (which may take a primal pivot first) factorises it with the right signs too
    let entries = [(0, 0), (1, 1), (2, 2), (0, 3), (1, 3), (1, 4), (2, 4)];
    let vals = [2.0, 3.0, 4.0, 1.0, -1.0, 2.0, 1.0];
    let x_true = [0.3, -1.0, 2.0, 0.7, -0.4];
    let mut solutions = Vec::new();
    for order in [KktOrder::DualFirst, KktOrder::Amd, KktOrder::RowsBeforeVariables] {
        let (mut k, slots) = KktMatrix::with_order(5, 3, &entries, order).unwrap();
        for (s, v) in slots.iter().zip(vals) {
            k.values_mut()[*s] += v;
        }
        k.add_to_diagonal(3, -1e-9);
        k.add_to_diagonal(4, -1e-9);
        assert_eq!(k.factorise(1e-14).unwrap(), 0, "{order:?}");
        let mut b = vec![0.0; 5];
        k.mul_add(&x_true, &mut b);
        k.solve(&mut b).unwrap();
        solutions.push(b);
    }
    // dual-first eliminates the −1e-9 pivots first (entries of 1e9 in the Schur
    // complement): accurate to ~1e-7 before the refinement the Newton solves add
    for (a, e) in solutions[0].iter().zip(x_true) {
        assert!((a - e).abs() < 1e-6, "{solutions:?}");
    }
    for sol in &solutions[1..] {
        for (a, e) in sol.iter().zip(x_true) {
            assert!((a - e).abs() < 1e-6, "{solutions:?}");
        }
    }
}

#[test]
fn a_variable_without_curvature_but_with_a_constraint_passes_the_inertia_test() {
    // W = diag(0, 1), J = [1, 0]: W is positive on the null space of J (the second
    // variable), so the inertia is (2, 1) although W₀₀ = 0
    let (mut k, slots) = KktMatrix::new(3, 2, &[(0, 0), (1, 1), (0, 2)]).unwrap();
    for (s, v) in slots.iter().zip([0.0, 1.0, 1.0]) {
        k.values_mut()[*s] += v;
    }
    k.add_to_diagonal(2, -1e-8);
    assert_eq!(k.factorise(1e-20).unwrap(), 0);
}

#[test]
fn counts_wrong_pivots_when_the_hessian_block_is_indefinite_on_the_null_space() {
    // W = diag(1, −5), J = [1, 0]: on the null space of J (the second variable) W is
    // negative, so the inertia is (1, 2) instead of (2, 1).
    let entries = [(0, 0), (1, 1), (0, 2)];
    let (mut k, slots) = KktMatrix::new(3, 2, &entries).unwrap();
    for (s, v) in slots.iter().zip([1.0, -5.0, 1.0]) {
        k.values_mut()[*s] += v;
    }
    k.add_to_diagonal(2, -1e-10);
    assert!(k.factorise(1e-14).unwrap() > 0);
    assert!(k.solve(&mut [0.0; 3]).is_err(), "a wrong-inertia factor must not be used");
    // a shift of 6 on the primal diagonal makes it positive definite there
    k.add_to_diagonal(0, 6.0);
    k.add_to_diagonal(1, 6.0);
    assert_eq!(k.factorise(1e-14).unwrap(), 0);
}

/// The sign test of both row-first orders, and the pivot count of the curved-first AMD
/// order, are the inertia test: on random KKT matrices (W with zero diagonal entries,
/// sparse J, δ_c = 1e-8) they pass exactly when K has n positive and m negative
/// eigenvalues (dense eigenvalues of the same K). Plain AMD never passes a wrong one.
#[test]
fn the_inertia_tests_pass_exactly_when_the_inertia_is_right() {
    let (n, m) = (7, 3);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut right, mut wrong) = (0, 0);
    let mut amd_zero_pivots = 0;
    for _ in 0..300 {
        let dim = n + m;
        let mut dense = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut entries = Vec::new();
        let mut vals = Vec::new();
        for j in 0..n {
            for i in 0..=j {
                let v = next();
                // a sparse W, some diagonals exactly zero
                if (i == j && v.abs() > 0.3) || (i != j && v.abs() < 0.2) {
                    let w = if i == j { 1.2 + 2.0 * next() } else { next() };
                    entries.push((i, j));
                    vals.push(w);
                    dense[(i, j)] += w;
                    if i != j {
                        dense[(j, i)] += w;
                    }
                }
            }
        }
        for r in 0..m {
            for j in 0..n {
                if next().abs() < 0.4 || j == (r * 2) % n {
                    let a = next() + 1.5;
                    entries.push((j, n + r));
                    vals.push(a);
                    dense[(j, n + r)] += a;
                    dense[(n + r, j)] += a;
                }
            }
            dense[(n + r, n + r)] -= 1e-8;
        }
        let eig = nalgebra::SymmetricEigen::new(dense).eigenvalues;
        if eig.iter().any(|l| l.abs() < 1e-3) {
            continue;
        }
        let inertia_right = eig.iter().filter(|&&l| l > 0.0).count() == n;
        if inertia_right {
            right += 1;
        } else {
            wrong += 1;
        }
        for (order, supernodes) in [
            (KktOrder::DualFirst, Supernodes::Fundamental),
            (KktOrder::RowsBeforeVariables, Supernodes::Fundamental),
            (KktOrder::RowsBeforeVariables, Supernodes::Relaxed),
            (KktOrder::Amd, Supernodes::Relaxed),
            (KktOrder::AmdCurvedFirst, Supernodes::Relaxed),
        ] {
            let (mut k, slots) = KktMatrix::with_options(dim, n, &entries, order, supernodes).unwrap();
            for (s, v) in slots.iter().zip(&vals) {
                k.values_mut()[*s] += v;
            }
            for r in 0..m {
                k.add_to_diagonal(n + r, -1e-8);
            }
            let passed = k.factorise(1e-20).unwrap() == 0;
            if order == KktOrder::Amd && !passed && inertia_right {
                amd_zero_pivots += 1;
                continue;
            }
            assert_eq!(passed, inertia_right, "{order:?} {supernodes:?}, eigenvalues {eig:?}");
        }
    }
    assert!(right > 20 && wrong > 20, "both cases exercised: {right} right, {wrong} wrong");
    // plain AMD eliminates some variables without curvature before their rows: a zero
    // pivot, read as a wrong inertia (measured: 30 of 57 right inertias here)
    assert!(amd_zero_pivots > 0, "the test exercises variables without curvature");
}

#[test]
fn rejects_entries_outside_the_upper_triangle() {
    assert!(KktMatrix::new(2, 1, &[(1, 0)]).is_err());
    assert!(KktMatrix::new(2, 1, &[(0, 2)]).is_err());
    assert!(KktMatrix::new(2, 3, &[]).is_err());
}
