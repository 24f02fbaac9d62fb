//! Elimination orders of a KKT matrix and the structures they are computed from.

use super::KktError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::simplicial;
use faer::sparse::SymbolicSparseColMatRef;

/// `order` (new position → old index) with every primal variable `j` that is not
/// `curved[j]` moved to just after the last of its rows (a variable without rows stays).
pub(super) fn uncurved_after_their_rows(order: &[usize], cols: &[Vec<usize>], curved: &[bool]) -> Vec<usize> {
    let (dim, n_primal) = (cols.len(), curved.len());
    let mut position = vec![0usize; dim];
    for (k, &old) in order.iter().enumerate() {
        position[old] = k;
    }
    // the last row (in `order`) of each uncurved variable; entries (r, c) have r ≤ c
    let mut last_row: Vec<Option<usize>> = vec![None; n_primal];
    for (c, rows) in cols.iter().enumerate().skip(n_primal) {
        for &r in rows.iter().filter(|&&r| r < n_primal && !curved[r]) {
            if last_row[r].is_none_or(|l| position[c] > position[l]) {
                last_row[r] = Some(c);
            }
        }
    }
    let mut after: Vec<Vec<usize>> = vec![Vec::new(); dim];
    for (j, row) in last_row.iter().enumerate() {
        if let Some(r) = row {
            after[*r].push(j);
        }
    }
    let mut out = Vec::with_capacity(dim);
    for &old in order {
        if old < n_primal && last_row[old].is_some() {
            continue;
        }
        out.push(old);
        out.extend_from_slice(&after[old]);
    }
    out
}

/// The upper triangle of P K Pᵀ (column pointers, sorted row indices) for the column
/// lists `cols` of the unpermuted upper triangle and `perm_inv[old] = new`.
pub(super) fn permuted_upper(cols: &[Vec<usize>], perm_inv: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let dim = cols.len();
    let mut pcols: Vec<Vec<usize>> = vec![Vec::new(); dim];
    for (c, rows) in cols.iter().enumerate() {
        for &r in rows {
            let (pr, pc) = (perm_inv[r], perm_inv[c]);
            pcols[pr.max(pc)].push(pr.min(pc));
        }
    }
    let mut col_ptr = Vec::with_capacity(dim + 1);
    let mut row_idx = Vec::with_capacity(cols.iter().map(Vec::len).sum());
    col_ptr.push(0);
    for c in pcols.iter_mut() {
        c.sort_unstable();
        row_idx.extend_from_slice(c);
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx)
}

/// The elimination tree of the upper triangle (`parent[j]`, `None` for a root).
pub(super) fn elimination_tree(
    dim: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Result<Vec<Option<usize>>, KktError> {
    let mut mem = MemBuffer::try_new(simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(dim, row_idx.len()))
        .map_err(|e| KktError::Faer { stage: "elimination tree workspace", detail: format!("{e:?}") })?;
    let a = SymbolicSparseColMatRef::new_checked(dim, dim, col_ptr, None, row_idx);
    let mut etree = vec![0isize; dim];
    let mut col_counts = vec![0usize; dim];
    simplicial::prefactorize_symbolic_cholesky(&mut etree, &mut col_counts, a, MemStack::new(&mut mem));
    Ok(etree.into_iter().map(|p| usize::try_from(p).ok()).collect())
}

/// A postorder of a forest given by its parents: `post[new] = old`, children in their
/// original order, each subtree contiguous and ending at its root.
pub(super) fn postorder(parent: &[Option<usize>]) -> Vec<usize> {
    let n = parent.len();
    // children as linked lists, built backwards so that they come out in ascending order
    let (mut head, mut next) = (vec![usize::MAX; n], vec![usize::MAX; n]);
    let mut roots = Vec::new();
    for j in (0..n).rev() {
        match parent[j] {
            Some(p) => {
                next[j] = head[p];
                head[p] = j;
            }
            None => roots.push(j),
        }
    }
    roots.reverse();
    let mut post = Vec::with_capacity(n);
    let mut stack: Vec<usize> = Vec::new();
    for root in roots {
        stack.push(root);
        while let Some(&top) = stack.last() {
            let child = head[top];
            if child == usize::MAX {
                post.push(top);
                stack.pop();
            } else {
                // detach the child so that the node is finished once all have been visited
                head[top] = next[child];
                stack.push(child);
            }
        }
    }
    post
}

/// The elimination order of [`KktOrder::RowsBeforeVariables`] (new position → old index)
/// for the column lists `cols` of the unpermuted upper triangle.
pub(super) fn rows_before_variables(cols: &[Vec<usize>], n_primal: usize) -> Result<Vec<usize>, KktError> {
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
        .map_err(|e| KktError::Faer { stage: "AMD workspace", detail: format!("{e:?}") })?;
    let a = SymbolicSparseColMatRef::new_checked(n_primal, n_primal, &s_ptr, None, &s_idx);
    amd::order(&mut primal_order, &mut primal_inv, a, amd::Control::default(), MemStack::new(&mut mem))
        .map_err(|e| KktError::Faer { stage: "AMD ordering", detail: format!("{e:?}") })?;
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
