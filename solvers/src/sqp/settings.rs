//! The solver's settings, each with its default and, where it was measured, why.

/// Settings of the SQP solver. `Default` gives the values documented per field.
#[derive(Clone, Debug)]
pub struct SqpSettings {
    /// Maximal major iterations (500).
    pub max_iter: usize,
    /// Tolerance on the constraint violation, max norm (1e-6).
    pub tol_primal: f64,
    /// Tolerance on the scaled dual infeasibility (1e-6), IPOPT's scaling.
    pub tol_dual: f64,
    /// Tolerance on the scaled complementarity (1e-6).
    pub tol_compl: f64,
    /// Initial trust-region radius in units of the variable scales (1).
    pub initial_radius: f64,
    /// Largest radius (1e6).
    pub max_radius: f64,
    /// Smallest radius before giving up (1e-12).
    pub min_radius: f64,
    /// Initial penalty parameter ν (10).
    pub penalty_init: f64,
    /// Largest penalty parameter (1e12).
    pub penalty_max: f64,
    /// Largest Hessian component convexified by eigenvalue clipping (200).
    pub max_block: usize,
    /// Eigenvalue floor of the convexified Hessian (1e-8).
    pub eig_margin: f64,
    /// Try a second-order correction when a step is rejected (true).
    pub second_order_correction: bool,
    /// Solve a QP first without its elastic slacks when the last QP paid for no
    /// violation (false): the same solution whenever no multiplier exceeds the penalty,
    /// from a KKT matrix without the slacks' columns and sign rows; the elastic QP is
    /// solved when the tight one is infeasible, fails or has a multiplier above the
    /// penalty. Off by default: on the gait problem's 30-node stage an interior-point
    /// iteration costs ~0.6 of an elastic one (11.4 against 17.8 ms in one run), but
    /// the directions differ at roundoff level and the paths with them, and over the
    /// whole starts measured side by side no gain showed (docs/solver.md).
    pub tight_qps: bool,
    /// Leave out a penalty-steering feasibility LP when a lower bound on its value (LP
    /// duality) shows it cannot change the decision (true). The iterates are the same
    /// either way; false solves every LP, for comparison.
    pub skip_decided_feasibility_lps: bool,
    /// Consecutive Newton steps after which, when they have not halved the dual
    /// infeasibility, ten QP steps come before the next Newton attempt (30; 0: never).
    /// Measured on the metabolic gait last stage of seed 11: without it 700 Newton steps
    /// of ~5e-6, each releasing ~40 bounds with wrong-sign multipliers and holding them
    /// again at a Hessian shift of 50–135, crept on at a dual infeasibility of 5e-4 to
    /// the iteration limit (1 000 iterations, 97 s, objective 4.5143); with it the stage
    /// converged after 516 (52.7 s, 4.4945).
    pub newton_stall_window: usize,
    /// Most corrections per rejected step, each from the previous corrected point while
    /// each at least halves the violation (1). Measured: near feasibility on the gait
    /// problem (ν = 10, steps ~1e-3) one correction takes the ℓ1 violation of a rejected
    /// step from 6.9e-3 to 1.1e-4 and its ratio from −85 to −0.35, and a second one makes
    /// it acceptable; but over whole solves 2 corrections gave no faster gait stage and
    /// 25–42 % more iterations on the reaching metabolic problems, so the default is 1.
    pub max_second_order_corrections: usize,
    /// After this many second-order corrections in a row failed, only every
    /// `soc_retry_every`-th step that would be corrected is (10), until one succeeds
    /// again; 0 (the default) corrects every time. Each correction is a QP, and on the
    /// gait stages they mostly fail: over effort seeds 1–8, 186 of 782 succeeded on 10
    /// nodes, 1 of 143 on 15 and 9 of 181 on 30. With 3, those eight starts took 3 400
    /// instead of 4 421 QPs and 0.872 of the time (median ratio per seed), but the first
    /// three metabolic seeds 2 279 instead of 1 600 QPs, and seed 1's effort start (the
    /// demo's) ended at an implausible minimum (docs/solver.md).
    pub soc_skip_after_failures: usize,
    /// See `soc_skip_after_failures`.
    pub soc_retry_every: usize,
    /// Wall-time limit in seconds (none).
    pub max_time_s: Option<f64>,
    /// Trust-region scale of each variable (default max(1, |x0_j|)).
    pub variable_scale: Option<Vec<f64>>,
    /// Gradient-based scaling of the objective and each constraint at x0, as IPOPT does:
    /// factor min(1, `scaling_max_gradient` / ‖∇·‖∞). The tolerances then apply to the
    /// scaled problem (IPOPT's convention); results are reported unscaled.
    pub gradient_scaling: bool,
    /// Largest gradient entry after scaling (100).
    pub scaling_max_gradient: f64,
    /// Expand the radius after a step on its boundary with reduction ratio above this (0.5).
    pub radius_expand_ratio: f64,
    /// Shrink the radius after an accepted step with reduction ratio below this (0.05).
    /// With 0.25 the gait problem's radius decays to ~1e-4 on accepted steps whose ratio
    /// is only moderately poor (kinks of the tendon and force–velocity curves).
    pub radius_shrink_ratio: f64,
    /// Expansion factor (2).
    pub radius_expand_factor: f64,
    /// Shrink factor after a rejected step (0.5). With 0.75 / 0.25 the reaching problem
    /// settles at radii where every step has ratio ≈ 0.7 and needs 3× more iterations.
    pub radius_shrink_factor: f64,
    /// Feasibility restorations allowed per solve when the SQP stalls infeasible (3).
    pub max_restorations: usize,
    /// Levenberg–Marquardt iterations per restoration (100).
    pub restoration_max_iter: usize,
    /// Restore feasibility before the first SQP iteration when x0 is infeasible (false).
    pub restore_at_start: bool,
    /// Lower ν to max(`penalty_floor`, 2‖λ‖∞) at feasible iterates (true).
    pub penalty_decrease: bool,
    /// Smallest penalty the decrease rule goes to (1e-8). Exactness needs only ν > ‖λ‖∞;
    /// a floor far above the multipliers (e.g. ν₀ for an objective of size 1e-4) makes
    /// the merit function count second-order constraint errors far more than objective
    /// progress, and the iteration crawls with tiny trust regions (measured on the 50-node
    /// reaching effort problem: no convergence in 3000 iterations with floor 10,
    /// convergence in 622 with floor 1e-8).
    pub penalty_floor: f64,
    /// Watchdog on infeasibility: when the constraint violation (max norm) has not fallen
    /// by 10 % over this many iterations while the iterate is infeasible, ν rises tenfold
    /// (0: off, the default). Measured: on the gait problem from a random guess the
    /// violation stalls near 1 at ν = 10; the watchdog takes ν to 1e9 within 100
    /// iterations without moving it, and on the reaching metabolic problems it doubles the
    /// iterations (50 nodes: 843 instead of ~300). Kept as an option for experiments.
    pub stall_window: usize,
    /// Non-monotone acceptance (Toint 1997): a step is also accepted when it reduces the
    /// largest merit value of the last `nonmonotone_memory` accepted iterates by a tenth
    /// of the predicted reduction plus the allowed increase (0: monotone). Measured on the
    /// gait problem: a slack tendon's linearisation predicts no force change, so a step
    /// that takes it taut raises the merit once and is rejected by the monotone test; the
    /// trust region then shrinks until no tendon crosses (radii ~1e-3 for hundreds of
    /// iterations). The next linearisation, on the taut side, repairs such a step.
    /// Default 3: on the reaching benchmark 3 and 5 both halve the QPs; 5 lands HS116 in
    /// a different KKT point.
    pub nonmonotone_memory: usize,
    /// Also accept a step that a filter of (ℓ1 violation, objective) pairs accepts
    /// ([Wächter & Biegler 2006](https://doi.org/10.1007/s10107-004-0559-y), their
    /// constants, and a violation at most 10× the current one), when the merit tests
    /// reject it (true). Measured (solver benchmark, reaching from the specified guess):
    /// near feasibility the ℓ1 merit with ν ≫ ‖λ‖∞ rejects steps whose objective
    /// decrease is as predicted because of second-order constraint errors; with the
    /// filter the effort solves need 166–168 instead of 279–285 iterations and the
    /// 200-node metabolic solve 5.5 s instead of 16.7 s (in a lower minimum, 0.859 W/kg).
    pub filter: bool,
    /// Try a Newton step with the exact Hessian, one sparse LDLᵀ factorisation
    /// (`crate::newton`), before the trust-region QP, at points with a violation at most
    /// `newton_max_violation`; after a failed attempt the next one waits 1, 2, 4, … 64
    /// iterations (true). Measured on the Hock–Schittkowski bank: HS106 24 instead
    /// of 286 iterations, HS78 4 instead of 6, HS116 40 either way.
    pub newton_steps: bool,
    /// Newton steps are tried only at points with a constraint violation (max norm, scaled
    /// problem) at most this (∞: at every point). Far out the active set is rarely
    /// settled, but Newton steps are still accepted there (measured: on a correlation
    /// tracking solve from the reference, from points with violations of 109, 20 and 5.4
    /// in its first ten iterations), and the back-off after failed attempts limits their
    /// cost.
    pub newton_max_violation: f64,
    /// Stop with [`SqpStatus::Acceptable`](super::SqpStatus::Acceptable) after this many consecutive iterations that
    /// meet the acceptable tolerances (15; 0: never), as IPOPT's "solved to acceptable
    /// level". Measured on the gait stage 1 from the Winter guess: after ~450 iterations
    /// the iterate slides along a flat valley of a strongly curved constraint (fibre
    /// lengths of tibialis anterior and gastrocnemius at the periodic wrap-around), the
    /// objective changing by 1e-9 per iteration with the dual infeasibility at 2–4e-5
    /// for hundreds of iterations.
    pub acceptable_iter: usize,
    /// When a QP step is rejected because the violation grew, first project the trial
    /// point back onto the constraints with up to 3 Gauss–Newton steps on the Jacobian at
    /// the iterate (one sparse factorisation, `crate::newton::Projector`) and test the
    /// projected point (true): a cheap second-order correction for strongly curved
    /// constraints.
    pub projection: bool,
    /// Projections are tried only from iterates with a violation (max norm, scaled
    /// problem) at most this (1e-2). Measured on the Hock–Schittkowski bank: without the
    /// limit HS116 lands in another local minimum (97.591 instead of 97.5875) after a
    /// projection from a violation of 1e-2.
    pub projection_max_violation: f64,
    /// A QP step whose violation grew and which neither its projection, the non-monotone
    /// and filter tests nor a second-order correction made acceptable: shorter steps
    /// along it (halving each time, up to this many, 3) are projected and tested before a
    /// new QP is solved on a smaller trust region. A trial costs a function evaluation and
    /// a projection (one Newton-system factorisation); the QP it replaces costs a whole
    /// interior-point solve, and its second-order correction often another. Unlike plain
    /// backtracking (`backtracking_trials`), the projection removes the curvature error
    /// that makes short unprojected steps fail too. Tried before the second-order
    /// correction, it preempted corrections that would have succeeded: HS106 without
    /// Newton steps then crawled at a trust radius of ~5e-6 to the iteration limit. 0: none.
    pub projected_backtracking_trials: usize,
    /// Projected backtracking only from iterates with a violation (max norm, scaled
    /// problem) at most this (1e-3). Measured on the gait effort start of seed 1, with
    /// projected backtracking tried before the second-order correction: from violations
    /// up to 1e-2 it also shortened 162 steps of the contact-continuation stages, which
    /// then ended in another basin (the last stage stuck at objective 0.37 with a
    /// violation of 2e-2); from ≤ 1e-3 it leaves the first contact stage alone and the
    /// start reaches its usual minimum (0.163328).
    pub projected_backtracking_max_violation: f64,
    /// Shorter steps tried along a rejected QP step, halving each time, before the trust
    /// region shrinks and a new QP is solved (0: none, the default). A trial costs one
    /// function evaluation; a QP costs a whole interior-point solve. With a convex model
    /// the predicted reduction of α·d is at least α times that of d, so the ratio test
    /// stays meaningful (Nocedal & Yuan 1998, trust-region steps with backtracking).
    /// Measured on the gait effort stage 2 from a stage-1 solution (500 iterations, both
    /// runs side by side): 6 trials took 60 steps by backtracking and needed 631 instead of
    /// 714 QPs (281 s instead of 304 s), neither run converged; 2 trials never succeed there
    /// (a rejected step's curvature error is ~6× its predicted reduction, so only α < ⅙
    /// passes). With 6 trials HS116 without Newton steps lands in another local minimum.
    pub backtracking_trials: usize,
    /// Scaled dual infeasibility and complementarity of an acceptable iterate (1e-4).
    pub acceptable_tol_dual: f64,
    /// Largest relative change of the objective over the acceptable iterations (1e-8).
    pub acceptable_obj_change: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 500,
            tol_primal: 1e-6,
            tol_dual: 1e-6,
            tol_compl: 1e-6,
            initial_radius: 1.0,
            max_radius: 1e6,
            min_radius: 1e-12,
            penalty_init: 10.0,
            penalty_max: 1e12,
            max_block: 200,
            eig_margin: 1e-8,
            second_order_correction: true,
            tight_qps: false,
            skip_decided_feasibility_lps: true,
            newton_stall_window: 30,
            max_second_order_corrections: 1,
            soc_skip_after_failures: 0,
            soc_retry_every: 10,
            backtracking_trials: 0,
            max_time_s: None,
            variable_scale: None,
            gradient_scaling: true,
            scaling_max_gradient: 100.0,
            radius_expand_ratio: 0.5,
            radius_expand_factor: 2.0,
            radius_shrink_ratio: 0.05,
            radius_shrink_factor: 0.5,
            max_restorations: 3,
            restoration_max_iter: 100,
            restore_at_start: false,
            penalty_decrease: true,
            penalty_floor: 1e-8,
            stall_window: 0,
            nonmonotone_memory: 3,
            filter: true,
            newton_steps: true,
            newton_max_violation: f64::INFINITY,
            acceptable_iter: 15,
            projection: true,
            projection_max_violation: 1e-2,
            projected_backtracking_trials: 3,
            projected_backtracking_max_violation: 1e-3,
            acceptable_tol_dual: 1e-4,
            acceptable_obj_change: 1e-8,
        }
    }
}
