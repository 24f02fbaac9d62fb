//! Trial points projected back onto the constraints.

use super::{ActiveSet, Counters, NewtonSystem, SystemCache};
use crate::fixed::FixedProblem;
use crate::kkt::KktOrder;
use crate::qp::Csc;
use ad::Pattern;
use std::time::Instant;

/// Projection systems a [`Projector`] keeps.
const PROJECTOR_SYSTEMS: usize = 4;
/// Gauss–Newton steps per projection.
const MAX_STEPS: usize = 3;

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

    /// Up to three Gauss–Newton (chord) steps p with J(x) p = −(c − t) on the
    /// equality rows and the violated inequality sides, least ‖p‖ in the variable scales,
    /// the variables on a bound held. Each step must halve the ℓ1 violation; returns the
    /// last point that did (None if the first did not).
    pub fn project(
        &mut self,
        (x, c): (Vec<f64>, Vec<f64>),
        jac: &Csc,
        fixed: &FixedProblem<'_>,
        eval: &mut dyn FnMut(Vec<f64>) -> Option<(f64, Vec<f64>)>,
        counters: &mut Counters,
    ) -> Option<(Vec<f64>, f64, Vec<f64>)> {
        let (b, jpat) = (&fixed.bounds, fixed.jpat);
        let (xl, xu, gl, gu) = (b.x_lower, b.x_upper, b.g_lower, b.g_upper);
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
        let mut l1 = b.violation(&c).0;
        let mut best: Option<(Vec<f64>, f64, Vec<f64>)> = None;
        for _ in 0..MAX_STEPS {
            let Some(xp) = sys.projected(&x, &c, b, counters) else { break };
            let t0 = Instant::now();
            let r = eval(xp.clone());
            counters.time_functions += t0.elapsed().as_secs_f64();
            let Some((f, cp)) = r else { break };
            let l1p = b.violation(&cp).0;
            if l1p > 0.5 * l1 {
                break;
            }
            (x, c, l1) = (xp, cp, l1p);
            best = Some((x.clone(), f, c.clone()));
        }
        best
    }
}
