//! Newton steps for a fixed active set: one sparse LDLᵀ factorisation per SQP iteration
//! instead of a trust-region QP (~20 interior-point iterations, each a factorisation).
//!
//! Once the QP steps stop changing which bounds are active, the SQP step is the Newton
//! step of the equality-constrained problem in the free variables, with the exact Hessian
//! of the Lagrangian (IPOPT's primal-dual system without the barrier):
//!
//! ```text
//! [ W_FF + δ_w I   J_EFᵀ  ] [ d_F ]     [ −∇f_F − W_FA d_A      ]
//! [ J_EF          −δ_c I  ] [ λ_E ]  =  [ −(c_E − t_E) − J_EA d_A ]
//! ```
//!
//! F are the free variables, A the variables held on a bound (d_A moves them onto it), E
//! the equality rows and the inequality rows active at one side t. δ_w is raised until the
//! matrix has the inertia of a minimum ([`crate::kkt`]), so the exact curvature is kept
//! wherever it is already convex on the constraints' null space; the convexified Hessian
//! of the QP steps has lost most of it (‖H − H₊‖_F/‖H‖_F ≈ 0.9 on the gait NLP), and with
//! it the fast local convergence (measured on HS106: 70 instead of 320 iterations).
//!
//! The step is used only if it confirms its active set: free variables stay inside their
//! bounds, held variables and active rows have multipliers of the right sign, dropped
//! rows stay satisfied. Otherwise the set is corrected (a few rounds) or the SQP falls
//! back to its QP step. Acceptance is an Armijo backtracking on the same ℓ1 merit
//! function as the QP steps, with one second-order correction at the full step.

use crate::kkt::{KktError, KktMatrix, KktOrder, Supernodes};
use crate::qp::Csc;
use ad::Pattern;

const NONE: usize = usize::MAX;

/// Which bounds and rows a Newton step holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ActiveSet {
    /// Per variable: 0 free, −1 held at its lower bound, +1 at its upper bound.
    pub var: Vec<i8>,
    /// Per constraint row: 2 equality, −1 / +1 inequality active at its lower / upper
    /// side, 0 dropped (inactive or free).
    pub row: Vec<i8>,
}

impl ActiveSet {
    /// The bounds and inequality sides that x and c(x) are within `tol` (relative to the
    /// variable scale, resp. absolute on the scaled rows) of.
    #[allow(clippy::too_many_arguments)]
    pub fn at(x: &[f64], xl: &[f64], xu: &[f64], scale: &[f64], c: &[f64], gl: &[f64], gu: &[f64], tol: f64) -> Self {
        let var = (0..x.len())
            .map(|j| {
                let t = tol * scale[j];
                if xl[j] == xu[j] || x[j] - xl[j] <= t {
                    -1
                } else if xu[j] - x[j] <= t {
                    1
                } else {
                    0
                }
            })
            .collect();
        let row = (0..c.len())
            .map(|i| {
                if gl[i] == gu[i] {
                    2
                } else if c[i] - gl[i] <= tol {
                    -1
                } else if gu[i] - c[i] <= tol {
                    1
                } else {
                    0
                }
            })
            .collect();
        Self { var, row }
    }
}

/// The KKT system of one active set: structure, AMD order and symbolic factor are built
/// once and reused while the set stays.
pub(crate) struct NewtonSystem {
    pub active: ActiveSet,
    kkt: KktMatrix,
    /// KKT row of each free variable / each held row (NONE otherwise).
    col_of_var: Vec<usize>,
    row_of_con: Vec<usize>,
    /// KKT slot of each Hessian / Jacobian value (NONE where a held variable is involved).
    h_slot: Vec<usize>,
    j_slot: Vec<usize>,
    n_free: usize,
    delta_c: f64,
}

impl NewtonSystem {
    pub fn new(active: ActiveSet, hpat: &Pattern, jpat: &Pattern, order: KktOrder) -> Result<Self, KktError> {
        let n = active.var.len();
        let m = active.row.len();
        let mut col_of_var = vec![NONE; n];
        let mut k = 0;
        for j in 0..n {
            if active.var[j] == 0 {
                col_of_var[j] = k;
                k += 1;
            }
        }
        let n_free = k;
        let mut row_of_con = vec![NONE; m];
        for i in 0..m {
            if active.row[i] != 0 {
                row_of_con[i] = k;
                k += 1;
            }
        }
        let dim = k;
        let mut entries = Vec::with_capacity(hpat.nnz() + jpat.nnz());
        let mut h_owner = Vec::with_capacity(hpat.nnz());
        for (r, c) in hpat.entries() {
            let (a, b) = (col_of_var[r], col_of_var[c]);
            if a != NONE && b != NONE {
                h_owner.push(entries.len());
                entries.push((a.min(b), a.max(b)));
            } else {
                h_owner.push(NONE);
            }
        }
        let mut j_owner = Vec::with_capacity(jpat.nnz());
        for (i, j) in jpat.entries() {
            let (a, b) = (col_of_var[j], row_of_con[i]);
            if a != NONE && b != NONE {
                j_owner.push(entries.len());
                entries.push((a, b));
            } else {
                j_owner.push(NONE);
            }
        }
        let (kkt, slots) = KktMatrix::with_options(dim, n_free, &entries, order, Supernodes::Relaxed)?;
        let map = |owner: Vec<usize>| owner.into_iter().map(|e| if e == NONE { NONE } else { slots[e] }).collect();
        Ok(Self {
            active,
            kkt,
            col_of_var,
            row_of_con,
            h_slot: map(h_owner),
            j_slot: map(j_owner),
            n_free,
            delta_c: 1e-8,
        })
    }

    /// Fills the matrix with W + δ_w I and J and factorises it, raising δ_w until the
    /// inertia is right (IPOPT's rule): first δ_w = `delta_min`, then a third of the last
    /// successful shift `delta_w_last` (at least 8 `delta_min`), then ×8 (×100 while no
    /// shift has succeeded yet). `delta_w_last` is updated.
    pub fn factorise(
        &mut self,
        hvals: &[f64],
        jvals: &[f64],
        delta_w_last: &mut f64,
        delta_min: f64,
    ) -> Result<(f64, usize), KktError> {
        let dim = self.kkt.dim();
        let v = self.kkt.values_mut();
        v.fill(0.0);
        for (k, &s) in self.h_slot.iter().enumerate() {
            if s != NONE {
                v[s] += hvals[k];
            }
        }
        for (k, &s) in self.j_slot.iter().enumerate() {
            if s != NONE {
                v[s] += jvals[k];
            }
        }
        for r in self.n_free..dim {
            self.kkt.add_to_diagonal(r, -self.delta_c);
        }
        let mut factorisations = 0;
        let (mut delta_w, mut applied) = (delta_min, 0.0);
        loop {
            for j in 0..self.n_free {
                self.kkt.add_to_diagonal(j, delta_w - applied);
            }
            applied = delta_w;
            factorisations += 1;
            let wrong = self.kkt.factorise(1e-20)?;
            if crate::debug::debug_enabled() {
                eprintln!("  factorise δw {delta_w:.2e}: {wrong} wrong pivots");
            }
            if wrong == 0 {
                if delta_w > 0.0 {
                    *delta_w_last = delta_w;
                }
                return Ok((delta_w, factorisations));
            }
            delta_w = if delta_w == delta_min && *delta_w_last > 0.0 {
                // from a third of the last successful shift (a larger proximal shift
                // alone used to start the ladder from itself, 4 factorisations a round)
                (*delta_w_last / 3.0).max(8.0 * delta_min).max(1e-20)
            } else if delta_w == 0.0 {
                1e-4
            } else if *delta_w_last == 0.0 {
                delta_w * 100.0
            } else {
                delta_w * 8.0
            };
            if delta_w > 1e20 {
                return Err(KktError(format!(
                    "no Hessian shift up to 1e20 gives the inertia of a minimum ({wrong} wrong pivots)"
                )));
            }
        }
    }

    /// Non-zeros of the factor.
    pub fn factor_nnz(&self) -> usize {
        self.kkt.factor_nnz()
    }

    /// Solves for the step and multipliers with the factor of [`NewtonSystem::factorise`].
    /// `resid[i]` is c_i − t_i for a held row (the linearised rows are driven to
    /// t); `x` with the bounds gives the moves d_A of held variables onto their bounds.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        hpat: &Pattern,
        hvals: &[f64],
        jac: &Csc,
        grad: &[f64],
        resid: &[f64],
        x: &[f64],
        xl: &[f64],
        xu: &[f64],
    ) -> Result<Vec<f64>, KktError> {
        let n = self.col_of_var.len();
        let dim = self.kkt.dim();
        let mut d_held = vec![0.0; n];
        for j in 0..n {
            d_held[j] = match self.active.var[j] {
                -1 => xl[j] - x[j],
                1 => xu[j] - x[j],
                _ => 0.0,
            };
        }
        let mut b = vec![0.0; dim];
        for j in 0..n {
            if self.col_of_var[j] != NONE {
                b[self.col_of_var[j]] = -grad[j];
            }
        }
        for (i, &r) in self.row_of_con.iter().enumerate() {
            if r != NONE {
                b[r] = -resid[i];
            }
        }
        // move the held variables' contribution to the right-hand side
        for (k, (r, c)) in hpat.entries().enumerate() {
            let (fr, fc) = (self.col_of_var[r], self.col_of_var[c]);
            if fr != NONE && fc == NONE {
                b[fr] -= hvals[k] * d_held[c];
            } else if fc != NONE && fr == NONE {
                b[fc] -= hvals[k] * d_held[r];
            }
        }
        for j in 0..n {
            if self.col_of_var[j] != NONE || d_held[j] == 0.0 {
                continue;
            }
            for k in jac.colptr[j]..jac.colptr[j + 1] {
                let r = self.row_of_con[jac.rowidx[k]];
                if r != NONE {
                    b[r] -= jac.values[k] * d_held[j];
                }
            }
        }
        self.solve_system(&b)
    }

    /// One chord step from the point (x, c(x)) back onto the held rows: x + p (inside
    /// the bounds), where J p = −(c − t) on the held rows (t their lower or upper side)
    /// with the least ½pᵀWp, free variables only, on the current factor. None if the
    /// solve fails or is not finite.
    #[allow(clippy::too_many_arguments)]
    pub fn projected(
        &mut self,
        x: &[f64],
        c: &[f64],
        xl: &[f64],
        xu: &[f64],
        gl: &[f64],
        gu: &[f64],
        counters: &mut Counters,
    ) -> Option<Vec<f64>> {
        let t0 = std::time::Instant::now();
        let mut b = vec![0.0; self.kkt.dim()];
        for (i, &r) in self.row_of_con.iter().enumerate() {
            if r != NONE {
                b[r] = -(c[i] - if self.active.row[i] == 1 { gu[i] } else { gl[i] });
            }
        }
        let sol = self.solve_system(&b);
        counters.time_kkt += t0.elapsed().as_secs_f64();
        let sol = sol.ok()?;
        let p: Vec<f64> = self.col_of_var.iter().map(|&k| if k == NONE { 0.0 } else { sol[k] }).collect();
        p.iter().all(|v| v.is_finite()).then(|| (0..x.len()).map(|j| (x[j] + p[j]).clamp(xl[j], xu[j])).collect())
    }

    /// K⁻¹b with the current factor, refined against the matrix without the dual
    /// regularisation.
    fn solve_system(&mut self, b: &[f64]) -> Result<Vec<f64>, KktError> {
        let dim = self.kkt.dim();
        let mut sol = b.to_vec();
        self.kkt.solve(&mut sol)?;
        for _ in 0..5 {
            let mut kx = vec![0.0; dim];
            self.kkt.mul_add(&sol, &mut kx);
            let mut r: Vec<f64> = (0..dim).map(|i| b[i] - kx[i]).collect();
            for i in self.n_free..dim {
                r[i] -= self.delta_c * sol[i];
            }
            let rmax = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if rmax <= 1e-14 * (1.0 + b.iter().fold(0.0f64, |a, v| a.max(v.abs()))) {
                break;
            }
            self.kkt.solve(&mut r)?;
            for i in 0..dim {
                sol[i] += r[i];
            }
        }
        Ok(sol)
    }

    /// Splits a solution into the full step and the multipliers of all rows.
    pub fn unpack(&self, sol: &[f64], x: &[f64], xl: &[f64], xu: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.col_of_var.len();
        let d = (0..n)
            .map(|j| match self.active.var[j] {
                -1 => xl[j] - x[j],
                1 => xu[j] - x[j],
                _ => sol[self.col_of_var[j]],
            })
            .collect();
        let lambda = self.row_of_con.iter().map(|&r| if r == NONE { 0.0 } else { sol[r] }).collect();
        (d, lambda)
    }
}

/// The Newton systems of the last few active-set structures, most recent first.
///
/// A system's structure (pattern, AMD order, symbolic factor) depends only on which
/// variables are free and which rows are held, not on the side a bound or row is held at,
/// and its numeric factorisation starts from zero every time, so a system found here is
/// the one [`NewtonSystem::new`] would build: reusing it changes no result, only the time.
/// The saving is small: active sets seldom return to a structure seen before (measured on
/// the effort start of seed 1: 1 465 Newton and projection systems built for 2 653
/// factorisations, against 1 443 Newton systems alone without the cache).
pub(crate) struct SystemCache {
    systems: Vec<NewtonSystem>,
    capacity: usize,
}

impl SystemCache {
    /// A cache of at most `capacity` (≥ 1) systems.
    pub fn new(capacity: usize) -> Self {
        Self { systems: Vec::new(), capacity: capacity.max(1) }
    }

    /// Makes the system of `active`'s structure the current one, built by `build` when
    /// no cached system has it; returns whether it was built.
    ///
    /// # Errors
    /// What `build` returns.
    pub fn select(
        &mut self,
        active: &ActiveSet,
        build: impl FnOnce() -> Result<NewtonSystem, KktError>,
    ) -> Result<bool, KktError> {
        if let Some(k) = self.systems.iter().position(|s| same_structure(&s.active, active)) {
            let mut sys = self.systems.remove(k);
            sys.active.clone_from(active);
            self.systems.insert(0, sys);
            return Ok(false);
        }
        let sys = build()?;
        self.systems.insert(0, sys);
        self.systems.truncate(self.capacity);
        Ok(true)
    }

    /// The system [`SystemCache::select`] made current (`None` before the first).
    pub fn current(&mut self) -> Option<&mut NewtonSystem> {
        self.systems.first_mut()
    }
}

/// Whether two active sets free the same variables and hold the same rows (the sides
/// they are held at may differ).
fn same_structure(a: &ActiveSet, b: &ActiveSet) -> bool {
    a.var.len() == b.var.len()
        && a.row.len() == b.row.len()
        && a.var.iter().zip(&b.var).all(|(x, y)| (*x == 0) == (*y == 0))
        && a.row.iter().zip(&b.row).all(|(x, y)| (*x == 0) == (*y == 0))
}

/// What contradicts an active set after a Newton step, as a corrected set (None: the
/// step confirms it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn corrected_active_set(
    active: &ActiveSet,
    x: &[f64],
    d: &[f64],
    xl: &[f64],
    xu: &[f64],
    reduced_grad: &[f64],
    c_lin: &[f64],
    lambda: &[f64],
    gl: &[f64],
    gu: &[f64],
    mult_tol: f64,
) -> Option<ActiveSet> {
    let mut next = active.clone();
    let mut changed = false;
    for j in 0..x.len() {
        match active.var[j] {
            0 => {
                if x[j] + d[j] < xl[j] {
                    next.var[j] = -1;
                    changed = true;
                } else if x[j] + d[j] > xu[j] {
                    next.var[j] = 1;
                    changed = true;
                }
            }
            // ∇f + W d + Jᵀλ is the bound multiplier z (z ≥ 0 at a lower bound: the
            // objective would fall by moving inwards otherwise)
            -1 if xl[j] < xu[j] && reduced_grad[j] < -mult_tol => {
                next.var[j] = 0;
                changed = true;
            }
            1 if xl[j] < xu[j] && reduced_grad[j] > mult_tol => {
                next.var[j] = 0;
                changed = true;
            }
            _ => {}
        }
    }
    for i in 0..c_lin.len() {
        match active.row[i] {
            0 => {
                if c_lin[i] < gl[i] {
                    next.row[i] = -1;
                    changed = true;
                } else if c_lin[i] > gu[i] {
                    next.row[i] = 1;
                    changed = true;
                }
            }
            // λ > 0 pushes against the upper side, λ < 0 against the lower one
            -1 if lambda[i] > mult_tol => {
                next.row[i] = 0;
                changed = true;
            }
            1 if lambda[i] < -mult_tol => {
                next.row[i] = 0;
                changed = true;
            }
            _ => {}
        }
    }
    changed.then_some(next)
}

/// y = H x for a symmetric H stored as its upper triangle on `pat`.
pub(crate) fn sym_upper_mul(pat: &Pattern, vals: &[f64], x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    for (k, (r, c)) in pat.entries().enumerate() {
        y[r] += vals[k] * x[c];
        if r != c {
            y[c] += vals[k] * x[r];
        }
    }
    y
}

/// The current iterate, as the Newton iteration sees it.
pub(crate) struct Iterate<'a> {
    pub x: &'a [f64],
    pub f: f64,
    pub c: &'a [f64],
    pub grad: &'a [f64],
    pub jac: &'a Csc,
    /// Exact Hessian of the Lagrangian at (x, λ), on `hpat`.
    pub hvals: &'a [f64],
}

/// The problem's fixed data.
pub(crate) struct Bounds<'a> {
    pub xl: &'a [f64],
    pub xu: &'a [f64],
    pub gl: &'a [f64],
    pub gu: &'a [f64],
    pub scale: &'a [f64],
    pub hpat: &'a Pattern,
    pub jpat: &'a Pattern,
}

/// An accepted Newton step.
pub(crate) struct Accepted {
    pub x: Vec<f64>,
    pub f: f64,
    pub c: Vec<f64>,
    pub lambda: Vec<f64>,
    /// Scaled max-norm of the step taken.
    pub step: f64,
    /// Line-search step length (1: the full step; a second-order correction reports 1).
    pub alpha: f64,
    pub penalty: f64,
    pub soc: bool,
    /// Taken although its active set did not settle: its multipliers belong to an active
    /// set that is not the solution's, and the next iteration takes a QP step.
    pub unsettled: bool,
    /// The active set the step settled on (`None` when unsettled).
    pub active: Option<ActiveSet>,
}

/// Counters the SQP statistics take over.
#[derive(Default)]
pub(crate) struct Counters {
    pub factorisations: usize,
    /// Newton systems built (each an ordering and a symbolic factorisation).
    pub symbolic_analyses: usize,
    pub time_kkt: f64,
    pub time_functions: f64,
}

/// Rounds of active-set correction before the last round's step is taken as it is (12).
/// On a trajectory the rounds hold crossed bounds one node after the next (the same
/// muscle's activation at successive nodes), so few rounds rarely settle. Measured on the
/// gait effort stage 2 from a stage-1 solution, 500 iterations: 4 rounds ended at objective
/// 0.16265 with 714 QPs, 12 rounds at 0.158160 with 434 QPs (but 4534 instead of 2073
/// factorisations: each round is a new symbolic analysis).
const MAX_ACTIVE_SET_ROUNDS: usize = 12;
/// Newton systems an SQP solve keeps ([`SystemCache`]).
pub(crate) const NEWTON_SYSTEMS: usize = 8;
/// Projection systems a [`Projector`] keeps.
const PROJECTOR_SYSTEMS: usize = 4;
/// An attempt is given up when a round changes more than this many bounds and rows and
/// more than twice the round before: its step is far longer than the region where the
/// linearisation holds, and it crosses bounds all over the trajectory. Measured on the gait
/// effort start from seed 1 (`gait_last_stage`, the 30-node stage: 294 attempts): all 30
/// attempts with a round of more than 100 changes failed (their rounds grow, e.g. 37, 424,
/// 1670, …, then shrink over the remaining rounds, and the line search rejects the step),
/// no accepted step had a round of more than 91; a failed attempt cost 11.8
/// factorisations on average, an accepted one 3.5.
const DIVERGING_ROUND_FLOOR: usize = 100;

/// Whether a round that changes `changes` bounds and rows, after a round that changed
/// `before` (none: this is the first round), shows a diverging active set
/// ([`DIVERGING_ROUND_FLOOR`]).
fn active_set_diverges(before: Option<usize>, changes: usize) -> bool {
    before.is_some_and(|b| changes > DIVERGING_ROUND_FLOOR && changes > 2 * b)
}
/// The proximal shift δ_p: the Newton matrix is W + max(δ_p, inertia shift)·I. A Newton
/// step whose active set does not settle raises δ_p to at least `PROX_FIRST` and by
/// `PROX_GROWTH`; a full step accepted lowers it by that factor (to 0 below
/// `PROX_FIRST`·1e-6). Why: where the reduced Hessian has tiny eigenvalues (the gait's
/// later homotopy stages, little regularisation) the exact Newton step is long, crosses
/// many bounds and never settles its active set; a shifted one is shorter and still uses
/// the exact curvature where it is large. Measured (gait effort stage 2 from a stage-1
/// solution, 500 iterations, before unsettled steps kept their multipliers): without the
/// shift objective 0.1909 and 507 s, with it 0.18239 and 145 s; the final code converges
/// there in 434 iterations (220 s). Raising it also after line-search rejections converged
/// that stage (496 iterations) but took HS7 to its maximum and HS106 to the iteration limit.
const PROX_FIRST: f64 = 1e-2;
const PROX_GROWTH: f64 = 4.0;
/// Below this shift a failed Newton attempt is retried at the next iteration.
pub(crate) const PROX_MAX_RETRY: f64 = 1e3;
/// Step lengths tried by the line search (1, ½, … 1/32).
const LINE_SEARCH_TRIALS: usize = 6;
/// Projections onto the held rows per line-search trial.
const MAX_PROJECTIONS: usize = 3;

/// Why a Newton iteration declined, so that the iteration takes the QP step instead.
#[derive(Debug, thiserror::Error)]
pub(crate) enum Declined {
    /// The Newton system could not be factorised or solved.
    #[error("the Newton system: {}", .0.0)]
    System(KktError),
    /// The step or its multipliers are not finite.
    #[error("non-finite Newton step")]
    NonFinite,
    /// Correcting the active set changes more bounds and rows each round.
    #[error("the active set diverges: round {round} changes {changes} bounds and rows (the round before {before})")]
    ActiveSetDiverges {
        /// The correction round.
        round: usize,
        /// Bounds and rows changed in it.
        changes: usize,
        /// Changed in the round before.
        before: usize,
    },
    /// The step does not descend the merit function.
    #[error("the Newton step is not a descent direction of the merit function")]
    NotDescent,
    /// The line search rejected every trial step.
    #[error("the line search rejected the Newton step")]
    LineSearch,
}

/// One Newton iteration from `it` with the active set `active`: the step (correcting the
/// active set a few rounds if the step contradicts it) and an Armijo line search on
/// φ = f + ν·ℓ1(c). `Err` says why the QP step must be taken instead.
#[allow(clippy::too_many_arguments)]
pub(crate) fn newton_iteration(
    cache: &mut SystemCache,
    mut active: ActiveSet,
    it: &Iterate<'_>,
    b: &Bounds<'_>,
    penalty: f64,
    penalty_max: f64,
    delta_w_last: &mut f64,
    prox: &mut f64,
    eval: &mut dyn FnMut(Vec<f64>) -> Option<(f64, Vec<f64>)>,
    counters: &mut Counters,
) -> Result<Accepted, Declined> {
    use std::time::Instant;
    let (n, m) = (it.x.len(), it.c.len());
    let target = |i: usize, row: i8| if row == 1 { b.gu[i] } else { b.gl[i] };
    let gmax = it.grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mult_tol = 1e-8 * (1.0 + gmax);
    let mut rounds = 0;
    let mut round_shift = 0.0;
    let mut unsettled = false;
    let (mut released_var, mut released_row) = (vec![false; n], vec![false; m]);
    // bounds and rows the previous round changed
    let mut last_changes: Option<usize> = None;
    let (d, lambda, wd) = loop {
        let ts = Instant::now();
        let built = cache
            .select(&active, || NewtonSystem::new(active.clone(), b.hpat, b.jpat, KktOrder::AmdCurvedFirst))
            .map_err(Declined::System)?;
        // the symbolic analysis is part of the Newton systems' time
        counters.time_kkt += ts.elapsed().as_secs_f64();
        let sys = cache.current().expect("just selected");
        if built {
            counters.symbolic_analyses += 1;
            if crate::debug::debug_enabled() {
                eprintln!("  symbolic {:.1} ms, factor nnz {}", 1e3 * ts.elapsed().as_secs_f64(), sys.factor_nnz());
            }
        }
        let t0 = Instant::now();
        // Rounds after the first start at the shift the last round needed: W is the same,
        // only the active set moved, and the ladder from the proximal shift up took 4
        // factorisations again in every round (measured on the correlation tracking solve).
        let fact = sys.factorise(it.hvals, &it.jac.values, delta_w_last, (*prox).max(round_shift));
        if let Ok((shift, _)) = &fact {
            round_shift = *shift;
        }
        let resid: Vec<f64> =
            (0..m).map(|i| if active.row[i] != 0 { it.c[i] - target(i, active.row[i]) } else { 0.0 }).collect();
        let sol = fact.and_then(|(_, k)| {
            counters.factorisations += k;
            sys.solve(b.hpat, it.hvals, it.jac, it.grad, &resid, it.x, b.xl, b.xu)
        });
        counters.time_kkt += t0.elapsed().as_secs_f64();
        let sol = sol.map_err(Declined::System)?;
        let (d, lambda) = sys.unpack(&sol, it.x, b.xl, b.xu);
        if d.iter().chain(&lambda).any(|v| !v.is_finite()) {
            return Err(Declined::NonFinite);
        }
        let wd = sym_upper_mul(b.hpat, it.hvals, &d);
        let mut rg: Vec<f64> = (0..n).map(|j| wd[j] + it.grad[j]).collect();
        it.jac.tmul_add(&lambda, &mut rg);
        let mut c_lin = it.c.to_vec();
        it.jac.mul_add(&d, &mut c_lin);
        // whether anti-cycling kept a bound or row held that the multipliers would release
        let mut overridden = false;
        let corrected = corrected_active_set(&active, it.x, &d, b.xl, b.xu, &rg, &c_lin, &lambda, b.gl, b.gu, mult_tol)
            .and_then(|mut next| {
                // Anti-cycling: a bound or row released once in this iteration and held
                // again stays held (measured on the gait stages 2-3: a variable at its bound
                // released for its multiplier, then crossed by the step through its
                // coupling, round after round).
                for j in 0..n {
                    if active.var[j] != 0 && next.var[j] == 0 {
                        if released_var[j] {
                            next.var[j] = active.var[j];
                            overridden = true;
                        }
                        released_var[j] = true;
                    }
                }
                for i in 0..m {
                    if active.row[i] != 0 && next.row[i] == 0 {
                        if released_row[i] {
                            next.row[i] = active.row[i];
                            overridden = true;
                        }
                        released_row[i] = true;
                    }
                }
                (next != active).then_some(next)
            });
        let settled = match corrected {
            None => !overridden,
            Some(next) => {
                let changes = (0..n).filter(|&j| active.var[j] != next.var[j]).count()
                    + (0..m).filter(|&i| active.row[i] != next.row[i]).count();
                if active_set_diverges(last_changes, changes) {
                    // as for a step that does not settle: the next attempt is shorter
                    *prox = (PROX_GROWTH * *prox).max(PROX_FIRST);
                    return Err(Declined::ActiveSetDiverges {
                        round: rounds,
                        changes,
                        before: last_changes.unwrap_or(0),
                    });
                }
                last_changes = Some(changes);
                if crate::debug::debug_enabled() {
                    let mut held = Vec::new();
                    let mut released = Vec::new();
                    for j in 0..n {
                        if active.var[j] == 0 && next.var[j] != 0 {
                            held.push(format!("{}@{}", j % 66, j / 66));
                        } else if active.var[j] != 0 && next.var[j] == 0 {
                            released.push(format!("{}@{}({:.1e})", j % 66, j / 66, rg[j]));
                        }
                    }
                    let rows = (0..m).filter(|&i| active.row[i] != next.row[i]).count();
                    eprintln!("  round {rounds}: hold {:?} release {:?} rows {rows}", held, released);
                }
                rounds += 1;
                if rounds < MAX_ACTIVE_SET_ROUNDS {
                    active = next;
                    continue;
                }
                false
            }
        };
        if !settled {
            // The rounds ran out, or the set stopped changing only because anti-cycling
            // holds a bound whose multiplier has the wrong sign. Take the last round's
            // step: the line search keeps it within the bounds and tests descent; the
            // shift grows so that the next step is shorter and crosses fewer bounds. The
            // caller keeps its multipliers and takes a QP step next (which re-estimates
            // the active set). Measured, gait effort stage 2 from a stage-1 solution: with
            // the step given up for a QP step, objective 0.2312 after 100 iterations; with
            // it taken (4 rounds), 0.16265 after 500. Taking the step with its multipliers
            // and without the QP step after it stalled the 50-node reaching effort problem
            // (3748 iterations instead of 192) and took HS116 to another point. Treating
            // an anti-cycling stop as settled left HS73 at dual infeasibility 9.8 for 1000
            // iterations once 12 rounds were allowed.
            *prox = (PROX_GROWTH * *prox).max(PROX_FIRST);
            unsettled = true;
        }
        break (d, lambda, wd);
    };
    // --- merit function and its directional derivative
    let (l0, _) = crate::nlp::violation(it.c, b.gl, b.gu);
    let gd: f64 = it.grad.iter().zip(&d).map(|(g, d)| g * d).sum();
    let dwd: f64 = wd.iter().zip(&d).map(|(a, b)| a * b).sum();
    let mut nu = penalty;
    if l0 > 0.0 {
        // pred = −(∇fᵀd + ½dᵀWd) + ν·l0 ≥ ½ν·l0, as for the QP steps
        let need = (gd + 0.5 * dwd.max(0.0)) / (0.5 * l0);
        if need > nu {
            nu = need.min(penalty_max);
        }
    }
    let dphi = gd - nu * l0;
    if dphi >= 0.0 && l0 > 0.0 {
        return Err(Declined::NotDescent);
    }
    let phi0 = it.f + nu * l0;
    let noise = 1e-13 * (1.0 + phi0.abs());
    let step_of = |d: &[f64]| (0..n).map(|j| d[j].abs() / b.scale[j]).fold(0.0, f64::max);
    let mut try_point = |xs: Vec<f64>, counters: &mut Counters| {
        let t0 = Instant::now();
        let r = eval(xs.clone());
        counters.time_functions += t0.elapsed().as_secs_f64();
        r.map(|(f, c)| {
            let l1 = crate::nlp::violation(&c, b.gl, b.gu).0;
            (xs, f, c, l1, f + nu * l1)
        })
    };
    let clamp = |j: usize, v: f64| v.clamp(b.xl[j], b.xu[j]);
    let debug = crate::debug::debug_enabled();
    let mut alpha = 1.0;
    for _ in 0..LINE_SEARCH_TRIALS {
        let armijo = phi0 + 1e-4 * alpha * dphi.min(0.0) + noise;
        let xs: Vec<f64> = (0..n).map(|j| clamp(j, it.x[j] + alpha * d[j])).collect();
        let mut point = try_point(xs, counters);
        // Projections back onto the held rows (second-order corrections with the same
        // factor): on a strongly curved constraint the violation of a trial point grows
        // with the square of the step (measured on the gait stage 1 near its solution:
        // curvature ~1e4 in scaled variables, so a Newton step of 7e-4 leaves the rows
        // violated by 3e-3 while the objective falls by 7e-8), and a projection removes
        // that to third order while keeping the step's progress in the objective.
        for projection in 0..=MAX_PROJECTIONS {
            let Some((xs, f, c, l1, phi)) = point else { break };
            if debug {
                eprintln!(
                    "  Newton trial α {alpha:.3e} projection {projection}: Δf {:.3e} l0 {l0:.3e} l1 {l1:.3e} ν {nu:.3e} dφ {dphi:.3e} step {:.3e}",
                    f - it.f,
                    step_of(&(0..n).map(|j| xs[j] - it.x[j]).collect::<Vec<_>>())
                );
            }
            if phi <= armijo {
                if alpha == 1.0 {
                    *prox = if *prox > PROX_FIRST * 1e-6 { *prox / PROX_GROWTH } else { 0.0 };
                }
                let step = step_of(&(0..n).map(|j| xs[j] - it.x[j]).collect::<Vec<_>>());
                let active = (!unsettled).then_some(active);
                return Ok(Accepted {
                    x: xs,
                    f,
                    c,
                    lambda,
                    step,
                    alpha,
                    penalty: nu,
                    soc: projection > 0,
                    unsettled,
                    active,
                });
            }
            if projection == MAX_PROJECTIONS || l1 <= l0 {
                break;
            }
            let sys = cache.current().expect("selected above");
            let Some(xp) = sys.projected(&xs, &c, b.xl, b.xu, b.gl, b.gu, counters) else { break };
            point = try_point(xp, counters).filter(|p| p.3 < 0.5 * l1);
        }
        alpha *= 0.5;
    }
    Err(Declined::LineSearch)
}

/// A projection of a trial point back onto the constraints: the least-squares system of
/// the Jacobian at the current iterate (in the variable scales), factorised once.
pub(crate) struct Projector {
    diag: Pattern,
    diag_vals: Vec<f64>,
    cache: SystemCache,
}

impl Projector {
    pub fn new(scale: &[f64]) -> Self {
        let n = scale.len();
        Self {
            diag: Pattern::from_entries(n, n, (0..n).map(|j| (j, j))),
            diag_vals: scale.iter().map(|s| 1.0 / (s * s)).collect(),
            cache: SystemCache::new(PROJECTOR_SYSTEMS),
        }
    }

    /// Up to `max_steps` Gauss–Newton (chord) steps p with J(x) p = −(c − t) on the
    /// equality rows and the violated inequality sides, least ‖p‖ in the variable scales,
    /// the variables on a bound held. Each step must halve the ℓ1 violation; returns the
    /// last point that did (None if the first did not).
    #[allow(clippy::too_many_arguments)]
    pub fn project(
        &mut self,
        x: Vec<f64>,
        c: Vec<f64>,
        jac: &Csc,
        jpat: &Pattern,
        b: (&[f64], &[f64], &[f64], &[f64]),
        max_steps: usize,
        eval: &mut dyn FnMut(Vec<f64>) -> Option<(f64, Vec<f64>)>,
        counters: &mut Counters,
    ) -> Option<(Vec<f64>, f64, Vec<f64>)> {
        use std::time::Instant;
        let (xl, xu, gl, gu) = b;
        let (n, m) = (x.len(), c.len());
        let var: Vec<i8> = (0..n)
            .map(|j| {
                if x[j] <= xl[j] {
                    -1
                } else if x[j] >= xu[j] {
                    1
                } else {
                    0
                }
            })
            .collect();
        let row: Vec<i8> = (0..m)
            .map(|i| {
                if gl[i] == gu[i] {
                    2
                } else if c[i] < gl[i] {
                    -1
                } else if c[i] > gu[i] {
                    1
                } else {
                    0
                }
            })
            .collect();
        let active = ActiveSet { var, row };
        let t0 = Instant::now();
        // the primal block is a positive diagonal: quasi-definite, any order works
        // (measured on the gait NLP: 160k factor non-zeros, ~10 ms per factorisation;
        // dual-first: 579k non-zeros, 64–120 ms)
        let built =
            self.cache.select(&active, || NewtonSystem::new(active.clone(), &self.diag, jpat, KktOrder::Amd)).ok()?;
        counters.symbolic_analyses += usize::from(built);
        let sys = self.cache.current()?;
        let mut shift = 0.0;
        let fact = sys.factorise(&self.diag_vals, &jac.values, &mut shift, 0.0);
        counters.time_kkt += t0.elapsed().as_secs_f64();
        counters.factorisations += fact.as_ref().map_or(1, |(_, k)| *k);
        fact.ok()?;
        let (mut x, mut c) = (x, c);
        let mut l1 = crate::nlp::violation(&c, gl, gu).0;
        let mut best: Option<(Vec<f64>, f64, Vec<f64>)> = None;
        for _ in 0..max_steps {
            let Some(xp) = sys.projected(&x, &c, xl, xu, gl, gu, counters) else { break };
            let t0 = Instant::now();
            let r = eval(xp.clone());
            counters.time_functions += t0.elapsed().as_secs_f64();
            let Some((f, cp)) = r else { break };
            let l1p = crate::nlp::violation(&cp, gl, gu).0;
            if l1p > 0.5 * l1 {
                break;
            }
            (x, c, l1) = (xp, cp, l1p);
            best = Some((x.clone(), f, c.clone()));
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_round_that_grows_past_the_floor_ends_an_attempt() {
        // the first round's change says nothing about divergence, however large
        assert!(!active_set_diverges(None, 1800));
        // measured pattern of failed attempts: 37, 424, 1670, ...
        assert!(active_set_diverges(Some(37), 424));
        // large but shrinking rounds are a set settling
        assert!(!active_set_diverges(Some(1670), 1091));
        // growth below the floor is the usual node-by-node settling
        assert!(!active_set_diverges(Some(20), 90));
    }

    /// The derivatives of min ½(x0² + x1²) − x0 s.t. x0 + x1 = 1: Hessian pattern and
    /// values, Jacobian pattern and matrix.
    fn two_variable_qp() -> (Pattern, [f64; 2], Pattern, Csc) {
        let hpat = Pattern::from_entries(2, 2, [(0, 0), (1, 1)]);
        let jpat = Pattern::from_entries(1, 2, [(0, 0), (0, 1)]);
        let jac = Csc { nrows: 1, ncols: 2, colptr: vec![0, 1, 2], rowidx: vec![0, 0], values: vec![1.0, 1.0] };
        (hpat, [1.0, 1.0], jpat, jac)
    }

    /// min ½(x0² + x1²) − x0 s.t. x0 + x1 = 1, x1 ≥ 0.8 (active): the Newton step from
    /// any point lands on the solution (0.2, 0.8) with λ = 0.8.
    #[test]
    fn newton_step_of_a_quadratic_program_is_its_solution() {
        let (hpat, hvals, jpat, jac) = two_variable_qp();
        let (xl, xu) = ([-10.0, 0.8], [10.0, 10.0]);
        let x = [0.5, 0.8 + 1e-9];
        let active = ActiveSet::at(&x, &xl, &xu, &[1.0, 1.0], &[x[0] + x[1]], &[1.0], &[1.0], 1e-6);
        assert_eq!(active.var, vec![0, -1]);
        let mut sys = NewtonSystem::new(active, &hpat, &jpat, KktOrder::DualFirst).unwrap();
        let mut last = 0.0;
        let (delta_w, _) = sys.factorise(&hvals, &jac.values, &mut last, 0.0).unwrap();
        assert_eq!(delta_w, 0.0);
        let grad = [x[0] - 1.0, x[1]];
        let resid = [x[0] + x[1] - 1.0];
        let sol = sys.solve(&hpat, &hvals, &jac, &grad, &resid, &x, &xl, &xu).unwrap();
        let (d, lambda) = sys.unpack(&sol, &x, &xl, &xu);
        assert!((x[0] + d[0] - 0.2).abs() < 1e-9 && (x[1] + d[1] - 0.8).abs() < 1e-12, "{d:?}");
        // stationarity in x0: (x0 − 1) + λ = 0 at x0 = 0.2
        assert!((lambda[0] - 0.8).abs() < 1e-9, "{lambda:?}");
        // the bound multiplier of x1: x1 + λ = 1.6 > 0, so the bound is rightly held
        let mut rg: Vec<f64> = (0..2).map(|j| grad[j] + sym_upper_mul(&hpat, &hvals, &d)[j]).collect();
        jac.tmul_add(&lambda, &mut rg);
        let c_lin = [1.0];
        assert!(
            corrected_active_set(&sys.active, &x, &d, &xl, &xu, &rg, &c_lin, &lambda, &[1.0], &[1.0], 1e-9).is_none()
        );
    }

    #[test]
    fn a_bound_with_a_wrong_sign_multiplier_is_released_and_a_crossed_one_is_held() {
        let active = ActiveSet { var: vec![-1, 0], row: vec![] };
        let next = corrected_active_set(
            &active,
            &[0.0, 0.5],
            &[0.0, -1.0],
            &[0.0, 0.0],
            &[1.0, 1.0],
            &[-2.0, 0.0],
            &[],
            &[],
            &[],
            &[],
            1e-9,
        )
        .unwrap();
        assert_eq!(next.var, vec![0, -1]);
    }

    /// W = diag(1, −2), J = [1, 0], the row held: the free direction x1 has negative
    /// curvature, so any shift above 2 gives the inertia of a minimum.
    fn negative_curvature_system() -> NewtonSystem {
        let hpat = Pattern::from_entries(2, 2, [(0, 0), (1, 1)]);
        let jpat = Pattern::from_entries(1, 2, [(0, 0)]);
        let active = ActiveSet { var: vec![0, 0], row: vec![2] };
        NewtonSystem::new(active, &hpat, &jpat, KktOrder::DualFirst).unwrap()
    }

    #[test]
    fn a_negative_curvature_on_the_null_space_is_shifted_away() {
        let mut sys = negative_curvature_system();
        let mut last = 0.0;
        let (delta_w, f) = sys.factorise(&[1.0, -2.0], &[1.0], &mut last, 0.0).unwrap();
        assert!(delta_w > 2.0 && f > 1 && last == delta_w, "δ_w = {delta_w}, {f} factorisations");
    }

    #[test]
    fn a_failed_proximal_shift_is_followed_by_a_third_of_the_last_shift() {
        // a proximal shift of 0.01 and a last shift of 9: 0.01 fails, 3 = 9 / 3 works (the
        // ladder from 0.01 would try 0.08, 0.64 and 5.12)
        let mut sys = negative_curvature_system();
        let mut last = 9.0;
        let (delta_w, f) = sys.factorise(&[1.0, -2.0], &[1.0], &mut last, 0.01).unwrap();
        assert!((delta_w - 3.0).abs() < 1e-12 && f == 2 && last == delta_w, "δ_w = {delta_w}, {f} factorisations");
    }

    /// A cached system serves an active set of the same structure held at other sides,
    /// with the solution a freshly built system gives; another structure is built.
    #[test]
    fn the_cache_reuses_a_system_for_the_same_structure_and_builds_another() {
        let (hpat, hvals, jpat, jac) = two_variable_qp();
        let build = |active: &ActiveSet| NewtonSystem::new(active.clone(), &hpat, &jpat, KktOrder::AmdCurvedFirst);
        let solve = |sys: &mut NewtonSystem, x: &[f64], xl: &[f64], xu: &[f64]| {
            let mut last = 0.0;
            sys.factorise(&hvals, &jac.values, &mut last, 0.0).unwrap();
            let grad = [x[0] - 1.0, x[1]];
            let sol = sys.solve(&hpat, &hvals, &jac, &grad, &[x[0] + x[1] - 1.0], x, xl, xu).unwrap();
            sys.unpack(&sol, x, xl, xu)
        };
        let mut cache = SystemCache::new(2);
        let at_lower = ActiveSet { var: vec![0, -1], row: vec![2] };
        assert!(cache.select(&at_lower, || build(&at_lower)).unwrap());
        // x1 held at its upper bound 0.3 instead: same structure, no new system
        let at_upper = ActiveSet { var: vec![0, 1], row: vec![2] };
        assert!(!cache.select(&at_upper, || panic!("the structure is cached")).unwrap());
        let (x, xl, xu) = ([0.5, 0.2], [-10.0, -10.0], [10.0, 0.3]);
        let cached = solve(cache.current().unwrap(), &x, &xl, &xu);
        let fresh = solve(&mut build(&at_upper).unwrap(), &x, &xl, &xu);
        assert_eq!(cached, fresh);
        assert!((x[1] + cached.0[1] - 0.3).abs() < 1e-12 && (x[0] + cached.0[0] - 0.7).abs() < 1e-9, "{cached:?}");
        // both variables free: another structure
        let free = ActiveSet { var: vec![0, 0], row: vec![2] };
        assert!(cache.select(&free, || build(&free)).unwrap());
        // capacity 2: the first structure is still there, a third one evicts the oldest
        assert!(!cache.select(&at_lower, || panic!("still cached")).unwrap());
        let none_held = ActiveSet { var: vec![0, 0], row: vec![0] };
        assert!(cache.select(&none_held, || build(&none_held)).unwrap());
        assert!(cache.select(&free, || build(&free)).unwrap());
    }
}
