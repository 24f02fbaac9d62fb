//! Feasibility restoration: at the start when asked for, and after a failed step while
//! infeasible.

use super::state::{Point, Run};
use crate::nlp::Nlp;
use crate::qp::QpSolver;
use std::time::Instant;

impl<P: Nlp, Q: QpSolver> Run<'_, P, Q> {
    /// One feasibility restoration from the iterate, with its work counted.
    pub(super) fn restore(&mut self) -> Option<crate::restoration::Restored> {
        let t = Instant::now();
        let r = crate::restoration::restore(
            self.problem.nlp,
            &mut *self.qp,
            &self.iterate.pt.x,
            &self.iterate.pt.c,
            0.1 * self.set.termination.tol_primal,
            self.set.restoration.max_iter,
        )
        .ok();
        self.stats.time_qp_solve += t.elapsed().as_secs_f64();
        self.stats.restorations += 1;
        if let Some(r) = &r {
            self.stats.qp_solves += r.qp_solves;
            self.stats.qp_iterations += r.qp_iterations;
            self.stats.restoration_iterations += r.iterations;
        }
        r
    }

    /// After a failed step while infeasible: restore feasibility with Levenberg–Marquardt
    /// on ½‖violation‖² and resume from the restored point, if that halves the ℓ1
    /// violation. `false`: no restoration (or none that helped); the solve stops.
    pub(super) fn restore_after_stall(&mut self) -> bool {
        let (l1, linf) = self.problem.bounds.violation(&self.iterate.pt.c);
        if linf <= self.set.termination.tol_primal || self.glob.restorations >= self.set.restoration.max_per_solve {
            return false;
        }
        self.glob.restorations += 1;
        let Some(r) = self.restore() else { return false };
        let (l1n, _) = self.problem.bounds.violation(&r.c);
        if l1n >= 0.5 * l1 {
            return false;
        }
        let Ok(f) = self.problem.nlp.objective(&r.x) else { return false };
        self.iterate.pt = Point { x: r.x, f, c: r.c };
        self.iterate.lambda.fill(0.0);
        self.glob.penalty = self.set.penalty.initial;
        self.glob.radius = self.set.trust_region.initial_radius;
        (self.log.step, self.log.ratio) = (0.0, f64::NAN);
        self.glob.null_steps = 0;
        self.newton.active_now = self.active_of(&self.iterate.pt);
        true
    }
}
