//! Convex QP subproblems and their solution by clarabel.
//!
//! Form: minimise ½ zᵀPz + qᵀz subject to the first `n_eq` rows of A z = b and the
//! remaining rows A z ≤ b. P is positive semidefinite and given as its upper triangle.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// A compressed-sparse-column matrix with values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Csc {
    /// Rows.
    pub nrows: usize,
    /// Columns.
    pub ncols: usize,
    /// Column pointers (`ncols + 1`).
    pub colptr: Vec<usize>,
    /// Row indices, sorted within columns.
    pub rowidx: Vec<usize>,
    /// Values.
    pub values: Vec<f64>,
}

impl Csc {
    /// y += self · x.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                y[self.rowidx[k]] += self.values[k] * x[j];
            }
        }
    }
    /// y += selfᵀ · x.
    pub fn tmul_add(&self, x: &[f64], y: &mut [f64]) {
        for j in 0..self.ncols {
            let mut s = 0.0;
            for k in self.colptr[j]..self.colptr[j + 1] {
                s += self.values[k] * x[self.rowidx[k]];
            }
            y[j] += s;
        }
    }
    /// xᵀ S x for a symmetric S stored as its upper triangle in `self`.
    pub fn quad_upper(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowidx[k];
                let v = self.values[k] * x[i] * x[j];
                s += if i == j { v } else { 2.0 * v };
            }
        }
        s
    }
    /// The first `ncols` columns with their entries in the first `nrows` rows, for a
    /// matrix whose first `ncols` columns have no entry below row `nrows` (checked in
    /// debug builds): a prefix of the column pointers, row indices and values.
    pub fn leading_columns(&self, ncols: usize, nrows: usize) -> Csc {
        let nnz = self.colptr[ncols];
        debug_assert!(self.rowidx[..nnz].iter().all(|&r| r < nrows), "an entry below row {nrows}");
        Csc {
            nrows,
            ncols,
            colptr: self.colptr[..=ncols].to_vec(),
            rowidx: self.rowidx[..nnz].to_vec(),
            values: self.values[..nnz].to_vec(),
        }
    }
    fn to_clarabel(&self) -> CscMatrix<f64> {
        CscMatrix::new(self.nrows, self.ncols, self.colptr.clone(), self.rowidx.clone(), self.values.clone())
    }
}

/// A QP in the form of the module docs.
#[derive(Clone, Copy, Debug)]
pub struct Qp<'a> {
    /// P (upper triangle), n × n.
    pub p: &'a Csc,
    /// q (n).
    pub q: &'a [f64],
    /// A, (n_eq + n_in) × n.
    pub a: &'a Csc,
    /// b (n_eq + n_in).
    pub b: &'a [f64],
    /// Number of equality rows (the first rows of A).
    pub n_eq: usize,
}

/// A QP solution. Duals follow clarabel's convention: Pz + q + Aᵀy = 0 with y ≥ 0 on
/// the inequality rows.
#[derive(Clone, Debug, Default)]
pub struct QpSolution {
    /// Primal solution.
    pub z: Vec<f64>,
    /// Duals of all rows of A.
    pub y: Vec<f64>,
    /// Interior-point iterations (of both solves when it was [`retried`](Self::retried)).
    pub iterations: u32,
    /// Whether the solver reached full accuracy (`false`: reduced accuracy).
    pub full_accuracy: bool,
    /// Whether the QP was solved a second time, with iterative refinement, after the
    /// first solve without it ended short of a clean status (see [`Refinement`]).
    pub retried: bool,
    /// Rows (and columns) of the KKT matrix the solver factorised (0: not reported).
    pub kkt_dim: usize,
    /// Non-zeros of the factor L of that matrix (0: not reported).
    pub factor_nnz: usize,
}

/// Why a QP produced no usable solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QpError {
    /// The QP is infeasible.
    #[error("QP infeasible")]
    Infeasible,
    /// The QP is unbounded below.
    #[error("QP unbounded")]
    Unbounded,
    /// Numerical trouble, iteration or time limit, or bad data.
    #[error("QP failed: {0}")]
    Failed(String),
}

/// Something that solves [`Qp`]s.
pub trait QpSolver {
    /// Solve one QP.
    ///
    /// # Errors
    /// [`QpError`] when no usable solution was found.
    fn solve(&mut self, qp: &Qp<'_>) -> Result<QpSolution, QpError>;
}

/// The sparse LDLᵀ that factorises clarabel's KKT system in every interior-point iteration.
///
/// Measured on the 30-node gait tracking problem (30 SQP iterations, the same 54 QPs and
/// ~1 080 interior-point iterations either way): 36.6 ms per interior-point iteration with
/// QDLDL, 20.6 ms with faer. Half of faer's time is the factorisation, a third the
/// solves of clarabel's iterative refinement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KktFactor {
    /// clarabel's own QDLDL (simplicial, one column at a time).
    Qdldl,
    /// faer's sparse LDLᵀ (supernodal where the factor is dense enough, dense kernels inside).
    Faer,
}

impl KktFactor {
    fn clarabel_name(self) -> &'static str {
        match self {
            KktFactor::Qdldl => "qdldl",
            KktFactor::Faer => "faer",
        }
    }
}

/// When clarabel refines the solutions of its regularised KKT systems.
///
/// clarabel adds a small static regularisation to its KKT matrix and, by default,
/// corrects every solve with the unregularised matrix by iterative refinement: a KKT
/// product and another solve per step, three systems per interior-point iteration. Its
/// termination tests measure the QP's own residuals, so a QP reported solved meets the
/// tolerances either way; refinement only sharpens the search directions, which the
/// well-scaled QPs of the SQP rarely need. Measured on the last stage of the seed-1 gait
/// effort start (30 nodes, clarabel's KKT 13 800 rows, nnz(L) 270 294; the two runs one
/// after the other): 23.0 ms per interior-point iteration with `Always`, 18.5 ms
/// with `OnFailure` (6 of 107 QPs solved again), the stage 67.4 → 56.7 s, the same
/// objective (0.1581240). On 10 of the stage's QPs solved alone: 23.3 → 16.6 ms per
/// interior-point iteration, the same 172 iterations, solutions equal to 4e-8.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refinement {
    /// Refine every solve (clarabel's default).
    Always,
    /// Solve without refinement; solve again with it when the first solve ends with
    /// reduced accuracy, a numerical error or an iteration limit, or finds the QP only
    /// almost infeasible.
    OnFailure,
}

/// clarabel's interior-point solver with quiet, accurate settings. Each QP is solved
/// cold (clarabel takes no starting point).
#[derive(Clone, Debug)]
pub struct ClarabelQp {
    /// Maximal interior-point iterations.
    pub max_iter: u32,
    /// Absolute and relative tolerances.
    pub tol: f64,
    /// The KKT factorisation.
    pub factor: KktFactor,
    /// When the KKT solves are refined.
    pub refinement: Refinement,
    /// Largest cost coefficient clarabel is given (10): a QP whose ‖q‖∞ is larger has its
    /// cost (P and q) divided by ‖q‖∞ / `max_cost` first, and the duals are scaled back.
    /// The solution is the same; the point is clarabel's own cost scaling, which stops at
    /// a factor of 1e-4 (its `equilibrate_min_scaling`), so that an elastic QP with a
    /// penalty of 1e8 still reached it with costs of ~1e4. Measured on the reaching
    /// problem's 20-node effort stage from the specified guess (the penalty rises to 1e8
    /// there): 45 interior-point iterations per QP and 6.9 s without, 17 and 2.1 s with;
    /// the whole 200-node effort solve 12.6 → 3.3 s. `f64::INFINITY`: never.
    pub max_cost: f64,
}

impl Default for ClarabelQp {
    fn default() -> Self {
        Self { max_iter: 200, tol: 1e-9, factor: KktFactor::Faer, refinement: Refinement::OnFailure, max_cost: 10.0 }
    }
}

impl ClarabelQp {
    /// One clarabel solve of the (cost-scaled) QP.
    fn run(
        &self,
        p: &CscMatrix<f64>,
        q: &[f64],
        qp: &Qp<'_>,
        cones: &[SupportedConeT<f64>],
        refine: bool,
    ) -> Result<DefaultSolver<f64>, QpError> {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(self.max_iter)
            .tol_gap_abs(self.tol)
            .tol_gap_rel(self.tol)
            .tol_feas(self.tol)
            .presolve_enable(false)
            .iterative_refinement_enable(refine)
            .direct_solve_method(self.factor.clarabel_name().to_string())
            // one thread: measured on the 30-node gait tracking problem, faer's parallel
            // kernels made an interior-point iteration 1.6× dearer (36.5 vs 22.9 ms), and
            // the studies run their starts in parallel anyway
            .max_threads(1)
            .build()
            .map_err(|e| QpError::Failed(format!("settings: {e:?}")))?;
        let mut solver = DefaultSolver::new(p, q, &qp.a.to_clarabel(), qp.b, cones, settings)
            .map_err(|e| QpError::Failed(format!("setup: {e}")))?;
        solver.solve();
        Ok(solver)
    }
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, qp: &Qp<'_>) -> Result<QpSolution, QpError> {
        let m = qp.a.nrows;
        let mut cones = Vec::new();
        if qp.n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(qp.n_eq));
        }
        if m > qp.n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(m - qp.n_eq));
        }
        let q_max = qp.q.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let cost_scale = if q_max > self.max_cost { self.max_cost / q_max } else { 1.0 };
        let mut p = qp.p.to_clarabel();
        let mut q = std::borrow::Cow::Borrowed(qp.q);
        if cost_scale != 1.0 {
            p.nzval.iter_mut().chain(q.to_mut().iter_mut()).for_each(|v| *v *= cost_scale);
        }
        let refine_first = self.refinement == Refinement::Always;
        let mut solver = self.run(&p, &q, qp, &cones, refine_first)?;
        let mut iterations = solver.solution.iterations;
        let clean = matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::PrimalInfeasible | SolverStatus::DualInfeasible
        );
        let retried = !refine_first && !clean;
        if retried {
            solver = self.run(&p, &q, qp, &cones, true)?;
            iterations += solver.solution.iterations;
        }
        let full = match solver.solution.status {
            SolverStatus::Solved => true,
            SolverStatus::AlmostSolved => false,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Err(QpError::Infeasible),
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => return Err(QpError::Unbounded),
            other => return Err(QpError::Failed(format!("{other:?}"))),
        };
        Ok(QpSolution {
            z: solver.solution.x.clone(),
            y: solver.solution.z.iter().map(|y| y / cost_scale).collect(),
            iterations,
            full_accuracy: full,
            retried,
            kkt_dim: qp.a.ncols + m,
            factor_nnz: solver.info.linsolver.nnzL,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_qp_with_equality_and_inequality() {
        // min ½(z0² + z1²) − z0 s.t. z0 + z1 = 1, z0 ≤ 0.3  → z = (0.3, 0.7)
        let p = Csc { nrows: 2, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 1], values: vec![1.0, 1.0] };
        let a = Csc { nrows: 2, ncols: 2, colptr: vec![0, 2, 3], rowidx: vec![0, 1, 0], values: vec![1.0, 1.0, 1.0] };
        let sol = ClarabelQp::default().solve(&Qp { p: &p, q: &[-1.0, 0.0], a: &a, b: &[1.0, 0.3], n_eq: 1 }).unwrap();
        assert!((sol.z[0] - 0.3).abs() < 1e-7 && (sol.z[1] - 0.7).abs() < 1e-7, "{:?}", sol.z);
        // KKT: P z + q + Aᵀ y = 0
        let r0 = sol.z[0] - 1.0 + sol.y[0] + sol.y[1];
        let r1 = sol.z[1] + sol.y[0];
        assert!(r0.abs() < 1e-7 && r1.abs() < 1e-7 && sol.y[1] >= 0.0);
        // z0 + z1 = 1 with z0 ≤ 0 and z1 ≤ 0 is infeasible
        let a2 = Csc { nrows: 3, ncols: 2, colptr: vec![0, 2, 4], rowidx: vec![0, 1, 0, 2], values: vec![1.0; 4] };
        let r = ClarabelQp::default().solve(&Qp { p: &p, q: &[0.0, 0.0], a: &a2, b: &[1.0, 0.0, 0.0], n_eq: 1 });
        assert_eq!(r.unwrap_err(), QpError::Infeasible);
    }

    #[test]
    fn refinement_on_failure_solves_a_clean_qp_once_and_as_always_refining_does() {
        // the QP of the first test, with both policies
        let p = Csc { nrows: 2, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 1], values: vec![1.0, 1.0] };
        let a = Csc { nrows: 2, ncols: 2, colptr: vec![0, 2, 3], rowidx: vec![0, 1, 0], values: vec![1.0, 1.0, 1.0] };
        let qp = Qp { p: &p, q: &[-1.0, 0.0], a: &a, b: &[1.0, 0.3], n_eq: 1 };
        let lazy = ClarabelQp { refinement: Refinement::OnFailure, ..ClarabelQp::default() }.solve(&qp).unwrap();
        let always = ClarabelQp { refinement: Refinement::Always, ..ClarabelQp::default() }.solve(&qp).unwrap();
        assert!(!lazy.retried && !always.retried && lazy.full_accuracy);
        for (l, r) in lazy.z.iter().chain(&lazy.y).zip(always.z.iter().chain(&always.y)) {
            assert!((l - r).abs() < 1e-7, "{lazy:?} vs {always:?}");
        }
    }

    #[test]
    fn a_large_cost_is_scaled_down_for_clarabel_and_the_duals_back() {
        // min ½·1e6(z0² + z1²) − 1e8 z0 s.t. z0 + z1 = 1, z0 ≤ 0.3 → z = (0.3, 0.7), as above
        // with the cost times 1e6 (and −1e8 for −1 to make ‖q‖∞ large): the duals scale by 1e6
        let p = Csc { nrows: 2, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 1], values: vec![1e6, 1e6] };
        let a = Csc { nrows: 2, ncols: 2, colptr: vec![0, 2, 3], rowidx: vec![0, 1, 0], values: vec![1.0, 1.0, 1.0] };
        let q = [-1e8, 0.0];
        let qp = Qp { p: &p, q: &q, a: &a, b: &[1.0, 0.3], n_eq: 1 };
        let scaled = ClarabelQp::default().solve(&qp).unwrap();
        let unscaled = ClarabelQp { max_cost: f64::INFINITY, ..ClarabelQp::default() }.solve(&qp).unwrap();
        for s in [&scaled, &unscaled] {
            assert!((s.z[0] - 0.3).abs() < 1e-6 && (s.z[1] - 0.7).abs() < 1e-6, "{:?}", s.z);
            // KKT: P z + q + Aᵀ y = 0
            let r0 = 1e6 * s.z[0] - 1e8 + s.y[0] + s.y[1];
            let r1 = 1e6 * s.z[1] + s.y[0];
            assert!(r0.abs() < 1e-3 * 1e8 && r1.abs() < 1e-3 * 1e8, "{:?}", s.y);
        }
        for (ys, yu) in scaled.y.iter().zip(&unscaled.y) {
            assert!((ys - yu).abs() <= 1e-6 * yu.abs().max(1.0), "{:?} vs {:?}", scaled.y, unscaled.y);
        }
    }
}
