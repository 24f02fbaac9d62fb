//! A sparse symmetric indefinite KKT matrix, factorised by faer's supernodal LDLᵀ in an
//! AMD order, with an inertia test. (Supernodal instead of simplicial: on the gait NLP in
//! the dual-first order, one factorisation took 64–68 ms instead of 112–120 ms, measured
//! with relaxed supernodes, which are now off, see below.)
//!
//! The Newton steps of the SQP method (the private `newton` module) solve
//!
//! ```text
//! [ W + δ_w I    Jᵀ    ] [ d ]     [ −∇f     ]
//! [ J           −δ_c I ] [ λ ]  =  [ −c + t  ]
//! ```
//!
//! with the exact Hessian of the Lagrangian W. The step is a descent direction for the
//! merit function only if W is positive definite on the null space of J, i.e. if the
//! matrix has exactly `n_primal` positive and `dim − n_primal` negative eigenvalues
//! (IPOPT's inertia test, Wächter & Biegler 2006, §3.1). An LDLᵀ factorisation with a
//! diagonal D is a congruence, so the inertia is that of D: faer is told the expected sign
//! of every pivot, and any pivot of the wrong sign (or near zero) is counted. A non-zero
//! count means "raise δ_w and factorise again".

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{simplicial, supernodal};
use faer::sparse::linalg::SymbolicSupernodalParams;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};

/// The elimination order of a [`KktMatrix`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KktOrder {
    /// The constraint rows first, then the primal ones, each group in AMD order: the
    /// per-pivot sign test is then the inertia test even when the Hessian block has zero
    /// diagonal entries, at the price of fill (the primal Schur complement W + Jᵀδ⁻¹J is
    /// dense within each interval: on the gait NLP 579k factor non-zeros against 160k in
    /// the AMD order).
    DualFirst,
    /// Every constraint row just before the first primal variable it couples to, the
    /// primal variables in AMD order. The pivot of a variable depends
    /// only on the set eliminated before it; when all rows of a primal variable are in
    /// that set, its pivot is the one the Cholesky factor of W + Jᵀδ⁻¹J would have in the
    /// same primal order, and a row's pivot is −δ (no primal neighbour eliminated before
    /// it). So the per-pivot sign test is the inertia test, as with [`KktOrder::DualFirst`].
    /// The primal order is AMD's on the pattern of W + JᵀJ. Measured on the gait NLP's
    /// Newton systems: ~300k factor non-zeros and 21–28 ms per numeric factorisation,
    /// against ~620k and 310–370 ms dual-first.
    RowsBeforeVariables,
    /// AMD over the whole matrix. Only for quasi-definite matrices (a positive definite
    /// primal block), whose LDLᵀ exists with the right signs in every order.
    Amd,
}

/// The matrix, its fill-reducing order and its factor.
pub struct KktMatrix {
    dim: usize,
    n_primal: usize,
    /// Upper triangle of P K Pᵀ, column-compressed, rows sorted.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    /// `perm[new] = old`, `perm_inv[old] = new`.
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    /// Slot of each (original) diagonal entry.
    diag_slot: Vec<usize>,
    /// Expected pivot signs, in the permuted order.
    signs: Vec<i8>,
    /// The lower triangle (the supernodal factorisation reads it) and the slot of each
    /// upper-triangle value in it.
    lo_col_ptr: Vec<usize>,
    lo_row_idx: Vec<usize>,
    lo_values: Vec<f64>,
    lo_slot: Vec<usize>,
    symbolic: supernodal::SymbolicSupernodalCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    factorised: bool,
}

/// Why the matrix could not be set up or factorised.
#[derive(Debug, Clone, PartialEq)]
pub struct KktError(pub String);

impl KktMatrix {
    /// The structure from the upper-triangle entries `(row, col)`, `row ≤ col`, of the
    /// unpermuted matrix (duplicates allowed; the diagonal is always included). Returns
    /// the matrix (all values zero) and the value slot of every given entry, so that the
    /// caller can fill values without searching.
    pub fn new(dim: usize, n_primal: usize, entries: &[(usize, usize)]) -> Result<(Self, Vec<usize>), KktError> {
        Self::with_order(dim, n_primal, entries, KktOrder::DualFirst)
    }

    /// [`KktMatrix::new`] in the given elimination order.
    pub fn with_order(
        dim: usize,
        n_primal: usize,
        entries: &[(usize, usize)],
        order: KktOrder,
    ) -> Result<(Self, Vec<usize>), KktError> {
        if n_primal > dim {
            return Err(KktError(format!("{n_primal} primal rows in a {dim}×{dim} matrix")));
        }
        if let Some(&(r, c)) = entries.iter().find(|&&(r, c)| r > c || c >= dim) {
            return Err(KktError(format!("entry ({r}, {c}) is not in the upper triangle of a {dim}×{dim} matrix")));
        }
        // column lists of the unpermuted upper triangle, diagonal included
        let mut cols: Vec<Vec<usize>> = (0..dim).map(|j| vec![j]).collect();
        for &(r, c) in entries {
            cols[c].push(r);
        }
        for c in cols.iter_mut() {
            c.sort_unstable();
            c.dedup();
        }
        let mut up_ptr = Vec::with_capacity(dim + 1);
        let mut up_idx = Vec::new();
        up_ptr.push(0);
        for c in &cols {
            up_idx.extend_from_slice(c);
            up_ptr.push(up_idx.len());
        }
        let nnz = up_idx.len();
        let (mut perm, mut perm_inv) = (vec![0usize; dim], vec![0usize; dim]);
        // (the rows-before-variables order runs its own AMD, on the primal Schur pattern)
        if order != KktOrder::RowsBeforeVariables {
            let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(dim, nnz))
                .map_err(|e| KktError(format!("AMD workspace: {e:?}")))?;
            let a = SymbolicSparseColMatRef::new_checked(dim, dim, &up_ptr, None, &up_idx);
            amd::order(&mut perm, &mut perm_inv, a, amd::Control::default(), MemStack::new(&mut mem))
                .map_err(|e| KktError(format!("AMD ordering: {e:?}")))?;
        }
        // Dual rows first, each group in AMD order. Eliminating the constraint rows first
        // leaves W + Jᵀ δ_c⁻¹ J as the primal Schur complement, which is positive definite
        // exactly when W is on the null space of J (for small δ_c): the per-pivot sign test
        // is then the inertia test. In AMD's own order a primal pivot without curvature
        // (a variable entering only linearly) can come before its rows and fail the sign
        // test although the inertia is right (measured: every iteration on HS78 and on the
        // gait NLP).
        if order == KktOrder::DualFirst {
            let amd_order = perm.clone();
            let dual_first =
                amd_order.iter().filter(|&&o| o >= n_primal).chain(amd_order.iter().filter(|&&o| o < n_primal));
            for (k, &old) in dual_first.enumerate() {
                perm[k] = old;
                perm_inv[old] = k;
            }
        }
        if order == KktOrder::RowsBeforeVariables {
            for (k, old) in rows_before_variables(&cols, n_primal)?.into_iter().enumerate() {
                perm[k] = old;
                perm_inv[old] = k;
            }
        }
        // permuted upper triangle: entry (r, c) goes to (min, max) of (p[r], p[c])
        let mut pcols: Vec<Vec<usize>> = vec![Vec::new(); dim];
        for (c, rows) in cols.iter().enumerate() {
            for &r in rows {
                let (pr, pc) = (perm_inv[r], perm_inv[c]);
                pcols[pr.max(pc)].push(pr.min(pc));
            }
        }
        let mut col_ptr = Vec::with_capacity(dim + 1);
        let mut row_idx = Vec::with_capacity(nnz);
        col_ptr.push(0);
        for c in pcols.iter_mut() {
            c.sort_unstable();
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        let slot = |r: usize, c: usize| -> usize {
            let (pr, pc) = (perm_inv[r], perm_inv[c]);
            let (lo, hi) = (pr.min(pc), pr.max(pc));
            let range = col_ptr[hi]..col_ptr[hi + 1];
            col_ptr[hi] + row_idx[range].binary_search(&lo).expect("entry in pattern")
        };
        let slots: Vec<usize> = entries.iter().map(|&(r, c)| slot(r, c)).collect();
        let diag_slot: Vec<usize> = (0..dim).map(|j| slot(j, j)).collect();
        let signs: Vec<i8> = (0..dim).map(|new| if perm[new] < n_primal { 1 } else { -1 }).collect();
        let symbolic = {
            let mut mem = MemBuffer::try_new(StackReq::any_of(&[
                simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(dim, nnz),
                supernodal::factorize_supernodal_symbolic_cholesky_scratch::<usize>(dim),
            ]))
            .map_err(|e| KktError(format!("symbolic workspace: {e:?}")))?;
            let stack = MemStack::new(&mut mem);
            let a = SymbolicSparseColMatRef::new_checked(dim, dim, &col_ptr, None, &row_idx);
            let mut etree = vec![0isize; dim];
            let mut col_counts = vec![0usize; dim];
            simplicial::prefactorize_symbolic_cholesky(&mut etree, &mut col_counts, a, stack);
            supernodal::factorize_supernodal_symbolic_cholesky(
                a,
                // SAFETY: `etree` was just filled by `prefactorize_symbolic_cholesky` for `a`.
                unsafe { simplicial::EliminationTreeRef::from_inner(&etree) },
                &col_counts,
                stack,
                // no relaxed (amalgamated) supernodes: with them the sign test miscounted
                // on HS106 (Newton steps refused: 207 instead of 21 iterations)
                SymbolicSupernodalParams { relax: None },
            )
            .map_err(|e| KktError(format!("symbolic factorisation: {e:?}")))?
        };
        let l_values = vec![0.0; symbolic.len_val()];
        let mem = MemBuffer::try_new(StackReq::all_of(&[
            supernodal::factorize_supernodal_numeric_ldlt_scratch::<usize, f64>(
                &symbolic,
                Par::Seq,
                Default::default(),
            ),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]))
        .map_err(|e| KktError(format!("numeric workspace: {e:?}")))?;
        // the lower triangle: column c of the lower part is row c of the upper part
        let mut lo_counts = vec![0usize; dim];
        for &r in &row_idx {
            lo_counts[r] += 1;
        }
        let mut lo_col_ptr = vec![0usize; dim + 1];
        for c in 0..dim {
            lo_col_ptr[c + 1] = lo_col_ptr[c] + lo_counts[c];
        }
        let mut next = lo_col_ptr.clone();
        let mut lo_row_idx = vec![0usize; row_idx.len()];
        let mut lo_slot = vec![0usize; row_idx.len()];
        for c in 0..dim {
            for k in col_ptr[c]..col_ptr[c + 1] {
                let r = row_idx[k];
                lo_row_idx[next[r]] = c;
                lo_slot[k] = next[r];
                next[r] += 1;
            }
        }
        let lo_values = vec![0.0; row_idx.len()];
        let values = vec![0.0; row_idx.len()];
        let kkt = Self {
            dim,
            n_primal,
            col_ptr,
            row_idx,
            values,
            perm,
            perm_inv,
            diag_slot,
            signs,
            lo_col_ptr,
            lo_row_idx,
            lo_values,
            lo_slot,
            symbolic,
            l_values,
            mem,
            factorised: false,
        };
        Ok((kkt, slots))
    }

    /// Order of the matrix.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of primal rows (the first ones).
    pub fn n_primal(&self) -> usize {
        self.n_primal
    }

    /// Non-zeros of the factor L (fill included).
    pub fn factor_nnz(&self) -> usize {
        self.l_values.len()
    }

    /// The value slots, to be filled through the slots [`KktMatrix::new`] returned.
    pub fn values_mut(&mut self) -> &mut [f64] {
        self.factorised = false;
        &mut self.values
    }

    /// Adds `shift` to the diagonal entry of original row `j`.
    pub fn add_to_diagonal(&mut self, j: usize, shift: f64) {
        self.factorised = false;
        self.values[self.diag_slot[j]] += shift;
    }

    /// Factorises the current values. Returns the number of pivots whose sign differs
    /// from the expected inertia (`n_primal` positive, the rest negative) or whose
    /// magnitude is below `pivot_tol`; zero means the inertia is right.
    pub fn factorise(&mut self, pivot_tol: f64) -> Result<usize, KktError> {
        for (k, &v) in self.values.iter().enumerate() {
            self.lo_values[self.lo_slot[k]] = v;
        }
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(self.dim, self.dim, &self.lo_col_ptr, None, &self.lo_row_idx),
            &self.lo_values,
        );
        let reg = LdltRegularization {
            dynamic_regularization_signs: Some(&self.signs),
            // a wrong pivot is replaced (and counted) so that the factorisation completes
            dynamic_regularization_delta: 1.0,
            dynamic_regularization_epsilon: pivot_tol,
        };
        let info = supernodal::factorize_supernodal_numeric_ldlt::<usize, f64>(
            &mut self.l_values,
            a,
            reg,
            &self.symbolic,
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        // a pivot that grew to infinity after an earlier wrong one is a wrong inertia too
        let wrong = match info {
            Ok(info) => info.dynamic_regularization_count,
            Err(_) => self.dim.max(1),
        };
        self.factorised = wrong == 0;
        Ok(wrong)
    }

    /// Solves K x = b in place (original ordering), after a successful
    /// [`KktMatrix::factorise`].
    pub fn solve(&mut self, b: &mut [f64]) -> Result<(), KktError> {
        if !self.factorised {
            return Err(KktError("solve without a factorisation of the right inertia".into()));
        }
        if b.len() != self.dim {
            return Err(KktError(format!("right-hand side of length {} for order {}", b.len(), self.dim)));
        }
        let mut x: Vec<f64> = (0..self.dim).map(|new| b[self.perm[new]]).collect();
        let ldlt = supernodal::SupernodalLdltRef::<'_, usize, f64>::new(&self.symbolic, &self.l_values);
        ldlt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, self.dim, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
        for (old, v) in b.iter_mut().enumerate() {
            *v = x[self.perm_inv[old]];
        }
        Ok(())
    }

    /// y += K x (original ordering, current values).
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for pc in 0..self.dim {
            let c = self.perm[pc];
            for k in self.col_ptr[pc]..self.col_ptr[pc + 1] {
                let r = self.perm[self.row_idx[k]];
                let v = self.values[k];
                y[r] += v * x[c];
                if r != c {
                    y[c] += v * x[r];
                }
            }
        }
    }
}

/// The elimination order of [`KktOrder::RowsBeforeVariables`] (new position → old index)
/// for the column lists `cols` of the unpermuted upper triangle.
fn rows_before_variables(cols: &[Vec<usize>], n_primal: usize) -> Result<Vec<usize>, KktError> {
    let dim = cols.len();
    // the rows coupled to each primal variable (entries (r, c) have r ≤ c)
    let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); n_primal];
    for (c, rows) in cols.iter().enumerate().skip(n_primal) {
        for &r in rows.iter().filter(|&&r| r < n_primal) {
            rows_of[r].push(c);
        }
    }
    let mut vars_of_row: Vec<Vec<usize>> = vec![Vec::new(); dim - n_primal];
    for (j, rows) in rows_of.iter().enumerate() {
        for &r in rows {
            vars_of_row[r - n_primal].push(j);
        }
    }
    // AMD over the pattern of the primal Schur complement: W and each row's clique, built
    // column by column with a marker (upper triangle, rows sorted): a list of all clique
    // pairs, sorted, took most of the symbolic setup of the gait NLP's Newton systems
    let mut mark = vec![usize::MAX; n_primal];
    let mut s_ptr = Vec::with_capacity(n_primal + 1);
    let mut s_idx: Vec<usize> = Vec::new();
    s_ptr.push(0);
    for (c, rows) in cols.iter().enumerate().take(n_primal) {
        let start = s_idx.len();
        let mut add = |v: usize, s_idx: &mut Vec<usize>| {
            if mark[v] != c {
                mark[v] = c;
                s_idx.push(v);
            }
        };
        for &r in rows.iter().filter(|&&r| r < n_primal) {
            add(r, &mut s_idx);
        }
        for &row in &rows_of[c] {
            for &v in vars_of_row[row - n_primal].iter().filter(|&&v| v <= c) {
                add(v, &mut s_idx);
            }
        }
        s_idx[start..].sort_unstable();
        s_ptr.push(s_idx.len());
    }
    let (mut primal_order, mut primal_inv) = (vec![0usize; n_primal], vec![0usize; n_primal]);
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n_primal, s_idx.len()))
        .map_err(|e| KktError(format!("AMD workspace: {e:?}")))?;
    let a = SymbolicSparseColMatRef::new_checked(n_primal, n_primal, &s_ptr, None, &s_idx);
    amd::order(&mut primal_order, &mut primal_inv, a, amd::Control::default(), MemStack::new(&mut mem))
        .map_err(|e| KktError(format!("AMD ordering: {e:?}")))?;
    // rows coupled to no primal variable first, then each variable after its rows
    let mut order = Vec::with_capacity(dim);
    let mut placed = vec![false; dim];
    let mut place = |old: usize, order: &mut Vec<usize>| {
        if !placed[old] {
            placed[old] = true;
            order.push(old);
        }
    };
    for r in (n_primal..dim).filter(|&r| vars_of_row[r - n_primal].is_empty()) {
        place(r, &mut order);
    }
    for &j in &primal_order {
        for &r in &rows_of[j] {
            place(r, &mut order);
        }
        place(j, &mut order);
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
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

    /// The sign test of both row-first orders is the inertia test: on random KKT matrices
    /// (W with zero diagonal entries, sparse J, δ_c = 1e-8) it passes exactly when K has
    /// n positive and m negative eigenvalues (dense eigenvalues of the same K).
    #[test]
    fn row_first_orders_pass_the_sign_test_exactly_when_the_inertia_is_right() {
        let (n, m) = (7, 3);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut right, mut wrong) = (0, 0);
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
            for order in [KktOrder::DualFirst, KktOrder::RowsBeforeVariables] {
                let (mut k, slots) = KktMatrix::with_order(dim, n, &entries, order).unwrap();
                for (s, v) in slots.iter().zip(&vals) {
                    k.values_mut()[*s] += v;
                }
                for r in 0..m {
                    k.add_to_diagonal(n + r, -1e-8);
                }
                let passed = k.factorise(1e-20).unwrap() == 0;
                assert_eq!(passed, inertia_right, "{order:?}, eigenvalues {eig:?}");
            }
        }
        assert!(right > 20 && wrong > 20, "both cases exercised: {right} right, {wrong} wrong");
    }

    #[test]
    fn rejects_entries_outside_the_upper_triangle() {
        assert!(KktMatrix::new(2, 1, &[(1, 0)]).is_err());
        assert!(KktMatrix::new(2, 1, &[(0, 2)]).is_err());
        assert!(KktMatrix::new(2, 3, &[]).is_err());
    }
}
