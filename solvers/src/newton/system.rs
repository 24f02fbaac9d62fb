//! The KKT system of one active set and a cache of the last few.

use super::{ActiveSet, Counters, Iterate, NONE};
use crate::kkt::{KktError, KktMatrix, KktOrder, Supernodes};
use crate::nlp::NlpBounds;
use ad::Pattern;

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
                return Err(KktError::NoInertiaShift { wrong_pivots: wrong });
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
    pub fn solve(
        &mut self,
        it: &Iterate<'_>,
        hpat: &Pattern,
        resid: &[f64],
        b: &NlpBounds<'_>,
    ) -> Result<Vec<f64>, KktError> {
        let (x, grad, jac, hvals) = (it.x, it.grad, it.jac, it.hvals);
        let (xl, xu) = (b.x_lower, b.x_upper);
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
    pub fn projected(&mut self, x: &[f64], c: &[f64], b: &NlpBounds<'_>, counters: &mut Counters) -> Option<Vec<f64>> {
        let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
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
    pub fn unpack(&self, sol: &[f64], x: &[f64], b: &NlpBounds<'_>) -> (Vec<f64>, Vec<f64>) {
        let (xl, xu) = (b.x_lower, b.x_upper);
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
