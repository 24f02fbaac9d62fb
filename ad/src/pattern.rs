//! Sparsity patterns in compressed sparse column (CSC) form, indices only.
//!
//! A pattern is fixed before the first solver iteration (Ipopt's structure-then-values
//! convention); values live in separate `Vec<f64>`s laid out in the pattern's order, so
//! a solver can rewrite them in place every iteration.

/// A CSC sparsity pattern: row indices sorted within each column, no duplicates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern {
    nrows: usize,
    ncols: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl Pattern {
    /// The empty m×n pattern.
    pub fn empty(nrows: usize, ncols: usize) -> Self {
        Self { nrows, ncols, col_ptr: vec![0; ncols + 1], row_idx: Vec::new() }
    }

    /// Every entry of an m×n matrix.
    pub fn dense(nrows: usize, ncols: usize) -> Self {
        Self::from_entries(nrows, ncols, (0..ncols).flat_map(|j| (0..nrows).map(move |i| (i, j))))
    }

    /// Build from (row, column) pairs in any order; duplicates are merged.
    ///
    /// # Panics
    /// If an entry lies outside the m×n matrix (a programming error, not bad input).
    pub fn from_entries(nrows: usize, ncols: usize, entries: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); ncols];
        for (i, j) in entries {
            assert!(i < nrows && j < ncols, "pattern entry ({i}, {j}) outside {nrows}x{ncols}");
            cols[j].push(i);
        }
        let mut col_ptr = Vec::with_capacity(ncols + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for mut c in cols {
            c.sort_unstable();
            c.dedup();
            row_idx.extend_from_slice(&c);
            col_ptr.push(row_idx.len());
        }
        Self { nrows, ncols, col_ptr, row_idx }
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.nrows
    }
    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }
    /// Number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }
    /// CSC column pointers (length `ncols + 1`).
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }
    /// CSC row indices (length `nnz`).
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// Position of entry (i, j) in the value array, if it is in the pattern.
    pub fn find(&self, i: usize, j: usize) -> Option<usize> {
        if j >= self.ncols {
            return None;
        }
        let (s, e) = (self.col_ptr[j], self.col_ptr[j + 1]);
        self.row_idx[s..e].binary_search(&i).ok().map(|k| s + k)
    }

    /// Whether (i, j) is a structural nonzero.
    pub fn contains(&self, i: usize, j: usize) -> bool {
        self.find(i, j).is_some()
    }

    /// Iterate over (row, column) in storage order.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.ncols)
            .flat_map(move |j| self.row_idx[self.col_ptr[j]..self.col_ptr[j + 1]].iter().map(move |&i| (i, j)))
    }

    /// The union of two patterns of the same shape.
    ///
    /// # Panics
    /// If the shapes differ.
    pub fn union(&self, other: &Pattern) -> Pattern {
        assert_eq!((self.nrows, self.ncols), (other.nrows, other.ncols), "pattern shapes differ");
        Pattern::from_entries(self.nrows, self.ncols, self.entries().chain(other.entries()))
    }

    /// The entries with row ≤ column (the form clarabel's P and symmetric factorisations take).
    pub fn upper_triangle(&self) -> Pattern {
        Pattern::from_entries(self.nrows, self.ncols, self.entries().filter(|&(i, j)| i <= j))
    }

    /// The indices that occur as a row or a column of an entry, in order (for a square
    /// Hessian pattern: the inputs with any curvature).
    pub fn involved(&self) -> Vec<usize> {
        let mut on = vec![false; self.nrows.max(self.ncols)];
        for (i, j) in self.entries() {
            on[i] = true;
            on[j] = true;
        }
        (0..on.len()).filter(|&i| on[i]).collect()
    }

    /// The upper-triangular pattern dense over [`Pattern::involved`]: what a symmetric
    /// block has after an eigenvalue clipping of it as a whole.
    pub fn dense_upper_over_involved(&self) -> Pattern {
        let act = self.involved();
        Pattern::from_entries(
            self.nrows,
            self.ncols,
            act.iter().flat_map(|&i| act.iter().filter(move |&&j| j >= i).map(move |&j| (i, j))),
        )
    }

    /// This pattern plus the diagonal entry of every index it involves (where a margin is
    /// added to make a PSD Hessian definite).
    pub fn with_involved_diagonal(&self) -> Pattern {
        Pattern::from_entries(self.nrows, self.ncols, self.entries().chain(self.involved().into_iter().map(|i| (i, i))))
    }

    /// For a pattern of a symmetric matrix given by any mix of lower and upper entries,
    /// the upper-triangular pattern of the full symmetric matrix.
    pub fn symmetric_upper(&self) -> Pattern {
        Pattern::from_entries(self.nrows, self.ncols, self.entries().map(|(i, j)| (i.min(j), i.max(j))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn build_find_union() {
        let p = Pattern::from_entries(3, 3, [(2, 0), (0, 0), (1, 2), (2, 0)]);
        assert_eq!(p.nnz(), 3);
        assert_eq!(p.col_ptr(), &[0, 2, 2, 3]);
        assert_eq!(p.find(2, 0), Some(1));
        assert_eq!(p.find(1, 1), None);
        let q = Pattern::from_entries(3, 3, [(1, 1), (0, 0)]);
        let u = p.union(&q);
        assert_eq!(u.nnz(), 4);
        assert!(u.contains(1, 1));
        assert_eq!(Pattern::dense(2, 3).nnz(), 6);
        assert_eq!(Pattern::dense(3, 3).upper_triangle().nnz(), 6);
        assert_eq!(p.symmetric_upper().entries().collect::<Vec<_>>(), vec![(0, 0), (0, 2), (1, 2)]);
    }
}
