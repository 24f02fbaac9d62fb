//! A sparse symmetric indefinite KKT matrix, factorised by faer's supernodal LDLᵀ in a
//! fill-reducing order, with an inertia test.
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
//! diagonal D is a congruence, so the inertia is that of D. In the row-first orders faer
//! is told the expected sign of every pivot, and any pivot of the wrong sign (or near
//! zero) is counted; in the AMD orders the negative pivots are counted against the rows.
//! A non-zero count means "raise δ_w and factorise again".
//!
//! What the factorisation costs is mostly the order: on the 30-node gait NLP's Newton
//! system (3 480 rows, 27 720 non-zeros) AMD over the whole matrix needs 26 Mflop, the
//! row-first orders 83 (rows before variables) and 341 (dual first), and with relaxed
//! supernodes faer's dense kernels run the AMD factor in ~4 ms
//! (`cargo bench -p transcription --bench kkt_factor`).

mod ordering;
#[cfg(test)]
mod tests;

use ordering::{elimination_tree, permuted_upper, postorder, rows_before_variables, uncurved_after_their_rows};

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltInfo, LdltRegularization};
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
    /// AMD over the whole matrix, the inertia read off the pivots' signs (Sylvester's law
    /// of inertia holds in every order). Quasi-definite matrices (a positive definite
    /// primal block) factorise in every order; for other KKT matrices see
    /// [`KktOrder::AmdCurvedFirst`].
    Amd,
    /// AMD over the whole matrix, except that every primal variable without a diagonal
    /// entry among the given entries (no curvature of its own) is eliminated just after
    /// the last of its rows, so that its pivot is not a structural zero; the inertia read
    /// off the pivots' signs. The order of a Newton system: measured on the 30-node gait
    /// NLP's (`cargo bench -p transcription --bench kkt_factor`) 26 Mflop and 243k factor
    /// non-zeros against 83 Mflop and 363k in [`KktOrder::RowsBeforeVariables`], ~4
    /// against ~22 ms. A pivot can still be numerically zero (a diagonal that cancels);
    /// that reads as a wrong inertia and the Hessian shift is raised without need, never
    /// the other way round.
    AmdCurvedFirst,
}

/// How the columns of the factor are grouped into supernodes (dense column blocks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Supernodes {
    /// Only columns with identical structure below the diagonal.
    Fundamental,
    /// faer's default amalgamation: neighbouring supernodes merged when few explicit
    /// zeros are added, so that the dense kernels work on larger blocks.
    Relaxed,
}

impl Supernodes {
    fn relax(self) -> Option<&'static [(usize, f64)]> {
        match self {
            Supernodes::Fundamental => None,
            Supernodes::Relaxed => SymbolicSupernodalParams::default().relax,
        }
    }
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
    /// Multiply-adds of one numeric factorisation with the exact (simplicial) fill.
    flops: f64,
    order: KktOrder,
}

/// Why the matrix could not be set up, factorised or solved with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KktError {
    /// More primal rows than the matrix has.
    #[error("{n_primal} primal rows in a {dim}×{dim} matrix")]
    PrimalRows {
        /// Primal rows asked for.
        n_primal: usize,
        /// The matrix's order.
        dim: usize,
    },
    /// An entry outside the upper triangle or the matrix.
    #[error("entry ({row}, {col}) is not in the upper triangle of a {dim}×{dim} matrix")]
    NotUpperTriangle {
        /// Its row.
        row: usize,
        /// Its column.
        col: usize,
        /// The matrix's order.
        dim: usize,
    },
    /// faer could not allocate a workspace or order or analyse the matrix.
    #[error("{stage}: {detail}")]
    Faer {
        /// What was being done (`"AMD ordering"`, `"symbolic factorisation"`, …).
        stage: &'static str,
        /// faer's error.
        detail: String,
    },
    /// A solve before a factorisation with the right inertia.
    #[error("solve without a factorisation of the right inertia")]
    NotFactorised,
    /// A right-hand side of the wrong length.
    #[error("right-hand side of length {len} for order {dim}")]
    RightHandSide {
        /// Its length.
        len: usize,
        /// The matrix's order.
        dim: usize,
    },
    /// No inertia shift of the Hessian block up to 1e20 gave the inertia of a minimum.
    #[error("no Hessian shift up to 1e20 gives the inertia of a minimum ({wrong_pivots} wrong pivots)")]
    NoInertiaShift {
        /// Pivots of the wrong sign at the largest shift.
        wrong_pivots: usize,
    },
}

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
        Self::with_options(dim, n_primal, entries, order, Supernodes::Fundamental)
    }

    /// [`KktMatrix::new`] in the given elimination order and supernode partition.
    pub fn with_options(
        dim: usize,
        n_primal: usize,
        entries: &[(usize, usize)],
        order: KktOrder,
        supernodes: Supernodes,
    ) -> Result<(Self, Vec<usize>), KktError> {
        if n_primal > dim {
            return Err(KktError::PrimalRows { n_primal, dim });
        }
        if let Some(&(r, c)) = entries.iter().find(|&&(r, c)| r > c || c >= dim) {
            return Err(KktError::NotUpperTriangle { row: r, col: c, dim });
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
        if matches!(order, KktOrder::Amd | KktOrder::AmdCurvedFirst | KktOrder::DualFirst) {
            let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(dim, nnz))
                .map_err(|e| KktError::Faer { stage: "AMD workspace", detail: format!("{e:?}") })?;
            let a = SymbolicSparseColMatRef::new_checked(dim, dim, &up_ptr, None, &up_idx);
            amd::order(&mut perm, &mut perm_inv, a, amd::Control::default(), MemStack::new(&mut mem))
                .map_err(|e| KktError::Faer { stage: "AMD ordering", detail: format!("{e:?}") })?;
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
        if order == KktOrder::AmdCurvedFirst {
            let mut curved = vec![false; n_primal];
            for &(r, c) in entries {
                if r == c && r < n_primal {
                    curved[r] = true;
                }
            }
            for (k, old) in uncurved_after_their_rows(&perm, &cols, &curved).into_iter().enumerate() {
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
        let (mut col_ptr, mut row_idx) = permuted_upper(&cols, &perm_inv);
        // The elimination tree in postorder: the same pivots (a pivot depends only on its
        // descendants in the tree, and a postorder keeps every column's descendants before
        // it), so the sign test is unchanged, but the columns of each subtree are
        // contiguous and faer can amalgamate neighbouring supernodes into dense blocks.
        // (On the gait NLP's Newton system the AMD and rows-before-variables orders are
        // postorders already; the dual-first one is not: 790k → 830k factor non-zeros.)
        if supernodes == Supernodes::Relaxed {
            let etree = elimination_tree(dim, &col_ptr, &row_idx)?;
            let post = postorder(&etree);
            if post.iter().enumerate().any(|(k, &p)| k != p) {
                let old_perm = perm.clone();
                for (k, &p) in post.iter().enumerate() {
                    perm[k] = old_perm[p];
                    perm_inv[perm[k]] = k;
                }
                (col_ptr, row_idx) = permuted_upper(&cols, &perm_inv);
            }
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
        let flops;
        let symbolic = {
            let mut mem = MemBuffer::try_new(StackReq::any_of(&[
                simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(dim, nnz),
                supernodal::factorize_supernodal_symbolic_cholesky_scratch::<usize>(dim),
            ]))
            .map_err(|e| KktError::Faer { stage: "symbolic workspace", detail: format!("{e:?}") })?;
            let stack = MemStack::new(&mut mem);
            let a = SymbolicSparseColMatRef::new_checked(dim, dim, &col_ptr, None, &row_idx);
            let mut etree = vec![0isize; dim];
            let mut col_counts = vec![0usize; dim];
            simplicial::prefactorize_symbolic_cholesky(&mut etree, &mut col_counts, a, stack);
            // column j of L has c_j entries below and on the diagonal: c_j² multiply-adds
            flops = col_counts.iter().map(|&c| (c as f64) * (c as f64)).sum();
            supernodal::factorize_supernodal_symbolic_cholesky(
                a,
                // SAFETY: `etree` was just filled by `prefactorize_symbolic_cholesky` for `a`.
                unsafe { simplicial::EliminationTreeRef::from_inner(&etree) },
                &col_counts,
                stack,
                // relaxed (amalgamated) supernodes only on a postordered tree (above): on the
                // rows-before-variables order as it was, they made the sign test miscount on
                // HS106 (Newton steps refused: 207 instead of 21 iterations)
                SymbolicSupernodalParams { relax: supernodes.relax() },
            )
            .map_err(|e| KktError::Faer { stage: "symbolic factorisation", detail: format!("{e:?}") })?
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
        .map_err(|e| KktError::Faer { stage: "numeric workspace", detail: format!("{e:?}") })?;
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
            flops,
            order,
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

    /// Multiply-adds of one numeric factorisation (Σ of the squared column counts of L
    /// with the exact fill; relaxed supernodes add explicit zeros on top).
    pub fn factor_flops(&self) -> f64 {
        self.flops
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
        if matches!(self.order, KktOrder::Amd | KktOrder::AmdCurvedFirst) {
            return Ok(self.factorise_counting_negative_pivots(pivot_tol));
        }
        let signs = std::mem::take(&mut self.signs);
        let info = self.numeric(LdltRegularization {
            dynamic_regularization_signs: Some(&signs),
            // a wrong pivot is replaced (and counted) so that the factorisation completes
            dynamic_regularization_delta: 1.0,
            dynamic_regularization_epsilon: pivot_tol,
        });
        self.signs = signs;
        // a pivot that grew to infinity after an earlier wrong one is a wrong inertia too
        let wrong = match info {
            Ok(info) => info.dynamic_regularization_count,
            Err(_) => self.dim.max(1),
        };
        self.factorised = wrong == 0;
        Ok(wrong)
    }

    /// faer's numeric factorisation of the current lower-triangle values into `l_values`.
    fn numeric(&mut self, reg: LdltRegularization<'_, f64>) -> Result<LdltInfo, LdltError> {
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(self.dim, self.dim, &self.lo_col_ptr, None, &self.lo_row_idx),
            &self.lo_values,
        );
        supernodal::factorize_supernodal_numeric_ldlt::<usize, f64>(
            &mut self.l_values,
            a,
            reg,
            &self.symbolic,
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        )
    }

    /// The factorisation in an order without the rows-first property: no pivot is
    /// replaced, and the inertia is read off D (Sylvester's law of inertia: an LDLᵀ
    /// congruence keeps it, whatever the order). Returns |negative pivots − rows| plus the
    /// pivots below `pivot_tol` in magnitude, or `dim` if a pivot is zero or not finite.
    fn factorise_counting_negative_pivots(&mut self, pivot_tol: f64) -> usize {
        let info = self.numeric(LdltRegularization {
            dynamic_regularization_signs: None,
            dynamic_regularization_delta: 0.0,
            dynamic_regularization_epsilon: 0.0,
        });
        if info.is_err() {
            self.factorised = false;
            return self.dim.max(1);
        }
        let (mut negative, mut tiny) = (0usize, 0usize);
        let (begin, end) = (self.symbolic.supernode_begin(), self.symbolic.supernode_end());
        let (row_ptr, val_ptr) = (self.symbolic.col_ptr_for_row_idx(), self.symbolic.col_ptr_for_val());
        for s in 0..self.symbolic.n_supernodes() {
            let ncols = end[s] - begin[s];
            let nrows = ncols + (row_ptr[s + 1] - row_ptr[s]);
            for j in 0..ncols {
                let d = self.l_values[val_ptr[s] + j * nrows + j];
                if d < 0.0 {
                    negative += 1;
                }
                if d.abs() <= pivot_tol {
                    tiny += 1;
                }
            }
        }
        let wrong = negative.abs_diff(self.dim - self.n_primal) + tiny;
        self.factorised = wrong == 0;
        wrong
    }

    /// Solves K x = b in place (original ordering), after a successful
    /// [`KktMatrix::factorise`].
    pub fn solve(&mut self, b: &mut [f64]) -> Result<(), KktError> {
        if !self.factorised {
            return Err(KktError::NotFactorised);
        }
        if b.len() != self.dim {
            return Err(KktError::RightHandSide { len: b.len(), dim: self.dim });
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
