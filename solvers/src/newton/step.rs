//! One Newton iteration: the step on a corrected active set and its line search.

use super::{sym_upper_mul, ActiveSet, NewtonSystem, StepFacts, SystemCache};
use crate::fixed::FixedProblem;
use crate::kkt::{KktError, KktOrder};
use crate::qp::Csc;
use std::time::Instant;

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

/// The penalty ν of the merit function f + ν·ℓ1(c) at the iterate, and the most it may
/// be raised to.
#[derive(Clone, Copy)]
pub(crate) struct MeritPenalty {
    pub value: f64,
    pub max: f64,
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
const NEWTON_SYSTEMS: usize = 8;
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
pub(super) fn active_set_diverges(before: Option<usize>, changes: usize) -> bool {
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
    #[error("the Newton system: {0}")]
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

/// What the Newton steps remember from one iteration to the next: the systems of the last
/// active-set structures, the last successful inertia shift δ_w and the proximal shift δ_p.
pub(crate) struct NewtonSteps {
    cache: SystemCache,
    delta_w_last: f64,
    prox: f64,
}

impl NewtonSteps {
    /// No system built yet, no shift.
    pub fn new() -> Self {
        Self { cache: SystemCache::new(NEWTON_SYSTEMS), delta_w_last: 0.0, prox: 0.0 }
    }

    /// The proximal shift δ_p the next attempt starts from.
    pub fn proximal_shift(&self) -> f64 {
        self.prox
    }

    /// One Newton iteration from `it` with the active set `active`: the step (correcting
    /// the active set a few rounds if the step contradicts it) and an Armijo line search on
    /// φ = f + ν·ℓ1(c), with `eval` giving (f, c) at a trial point. `Err` says why the QP
    /// step must be taken instead.
    pub fn attempt(
        &mut self,
        mut active: ActiveSet,
        it: &Iterate<'_>,
        fixed: &FixedProblem<'_>,
        penalty: MeritPenalty,
        eval: &mut dyn FnMut(Vec<f64>) -> Option<(f64, Vec<f64>)>,
        counters: &mut Counters,
    ) -> Result<Accepted, Declined> {
        let Self { cache, delta_w_last, prox } = self;
        let b = &fixed.bounds;
        let (n, m) = (it.x.len(), it.c.len());
        let target = |i: usize, row: i8| if row == 1 { b.g_upper[i] } else { b.g_lower[i] };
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
                .select(&active, || NewtonSystem::new(active.clone(), fixed.hpat, fixed.jpat, KktOrder::AmdCurvedFirst))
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
                sys.solve(it, fixed.hpat, &resid, b)
            });
            counters.time_kkt += t0.elapsed().as_secs_f64();
            let sol = sol.map_err(Declined::System)?;
            let (d, lambda) = sys.unpack(&sol, it.x, b);
            if d.iter().chain(&lambda).any(|v| !v.is_finite()) {
                return Err(Declined::NonFinite);
            }
            let wd = sym_upper_mul(fixed.hpat, it.hvals, &d);
            let mut rg: Vec<f64> = (0..n).map(|j| wd[j] + it.grad[j]).collect();
            it.jac.tmul_add(&lambda, &mut rg);
            let mut c_lin = it.c.to_vec();
            it.jac.mul_add(&d, &mut c_lin);
            // whether anti-cycling kept a bound or row held that the multipliers would release
            let mut overridden = false;
            let corrected = active
                .contradicted_by(
                    &StepFacts { x: it.x, d: &d, reduced_grad: &rg, c_lin: &c_lin, lambda: &lambda },
                    b,
                    mult_tol,
                )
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
        let (l0, _) = b.violation(it.c);
        let gd: f64 = it.grad.iter().zip(&d).map(|(g, d)| g * d).sum();
        let dwd: f64 = wd.iter().zip(&d).map(|(a, b)| a * b).sum();
        let mut nu = penalty.value;
        if l0 > 0.0 {
            // pred = −(∇fᵀd + ½dᵀWd) + ν·l0 ≥ ½ν·l0, as for the QP steps
            let need = (gd + 0.5 * dwd.max(0.0)) / (0.5 * l0);
            if need > nu {
                nu = need.min(penalty.max);
            }
        }
        let dphi = gd - nu * l0;
        if dphi >= 0.0 && l0 > 0.0 {
            return Err(Declined::NotDescent);
        }
        let phi0 = it.f + nu * l0;
        let noise = 1e-13 * (1.0 + phi0.abs());
        let step_of = |d: &[f64]| (0..n).map(|j| d[j].abs() / fixed.scale[j]).fold(0.0, f64::max);
        let mut try_point = |xs: Vec<f64>, counters: &mut Counters| {
            let t0 = Instant::now();
            let r = eval(xs.clone());
            counters.time_functions += t0.elapsed().as_secs_f64();
            r.map(|(f, c)| {
                let l1 = b.violation(&c).0;
                (xs, f, c, l1, f + nu * l1)
            })
        };
        let clamp = |j: usize, v: f64| b.clamp(j, v);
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
                let Some(xp) = sys.projected(&xs, &c, b, counters) else { break };
                point = try_point(xp, counters).filter(|p| p.3 < 0.5 * l1);
            }
            alpha *= 0.5;
        }
        Err(Declined::LineSearch)
    }
}
