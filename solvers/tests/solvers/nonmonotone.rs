//! Non-monotone acceptance on a problem with the kink that stalls the gait problem: a
//! "tendon" whose force is nearly zero while slack and rises quadratically once taut
//! (C¹, second derivative jumping from 0 to 2k). From the slack side the linearisation
//! predicts no force change, so the step that makes it taut raises the merit function.

use super::edited;
use ad::{Scalar, VectorFn};
use solvers::{DenseNlp, NoObserver, Sqp, SqpSettings};

/// minimise (x0 − 2)² + (x1 − 1)² subject to tendon(x0) − x1 = 0 with
/// tendon(y) = 0.001·y + k·max(y, 0)².
struct SlackTendon {
    stiffness: f64,
}

impl VectorFn for SlackTendon {
    fn n_in(&self) -> usize {
        2
    }
    fn n_out(&self) -> usize {
        2
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        let taut = if x[0].value() > 0.0 { x[0] } else { x[0] * 0.0 };
        y[0] = (x[0] - 2.0) * (x[0] - 2.0) + (x[1] - 1.0) * (x[1] - 1.0);
        y[1] = x[0] * 0.001 + taut * taut * self.stiffness - x[1];
    }
}

fn solve(stiffness: f64, memory: usize, x0: [f64; 2]) -> solvers::SqpResult {
    let nlp = DenseNlp::new(SlackTendon { stiffness }, vec![-10.0, -10.0], vec![10.0, 10.0], vec![0.0], vec![0.0]);
    // the trust-region QP steps' acceptance is under test: Newton steps (which cross the
    // kink by their own line search) off, and projected backtracking off: with it, the
    // three solves below converge to the same solutions, but on paths that take no
    // non-monotone step
    let settings = edited(SqpSettings::default(), |s| {
        s.acceptance.nonmonotone_memory = memory;
        s.newton.enabled = false;
        s.acceptance.projected_backtracking_trials = 0;
    });
    Sqp::new(settings).solve(&nlp, &x0, &mut NoObserver)
}

#[test]
fn nonmonotone_steps_cross_the_kink_and_reach_the_same_solution() {
    let mut nonmonotone_steps = 0;
    for (stiffness, x0) in [(100.0, [-1.0, 0.5]), (1000.0, [-2.0, 3.0]), (1e4, [-0.5, 2.0])] {
        let mono = solve(stiffness, 0, x0);
        let nm = solve(stiffness, 3, x0);
        assert!(mono.status.is_converged(), "monotone, k = {stiffness}: {:?}", mono.status);
        assert!(nm.status.is_converged(), "non-monotone, k = {stiffness}: {:?}", nm.status);
        for j in 0..2 {
            assert!((mono.x[j] - nm.x[j]).abs() < 1e-6, "k = {stiffness}: {:?} vs {:?}", mono.x, nm.x);
        }
        // the solution is on the taut side and satisfies the constraint
        let y = nm.x[0];
        assert!(y > 0.0, "k = {stiffness}: x0 = {y}");
        assert!((0.001 * y + stiffness * y * y - nm.x[1]).abs() < 1e-6);
        nonmonotone_steps += nm.stats.nonmonotone_steps;
        println!(
            "k = {stiffness:e}: monotone {} iterations, non-monotone {} iterations ({} non-monotone steps)",
            mono.stats.iterations, nm.stats.iterations, nm.stats.nonmonotone_steps
        );
    }
    assert!(nonmonotone_steps > 0, "the test never exercised the non-monotone test");
}

#[test]
fn newton_steps_reach_the_same_solution_across_the_kink() {
    for (stiffness, x0) in [(100.0, [-1.0, 0.5]), (1000.0, [-2.0, 3.0]), (1e4, [-0.5, 2.0])] {
        let qp = solve(stiffness, 3, x0);
        let nlp = DenseNlp::new(SlackTendon { stiffness }, vec![-10.0, -10.0], vec![10.0, 10.0], vec![0.0], vec![0.0]);
        let newton = Sqp::new(SqpSettings::default()).solve(&nlp, &x0, &mut NoObserver);
        assert!(newton.status.is_converged(), "k = {stiffness}: {:?}", newton.status);
        for j in 0..2 {
            assert!((qp.x[j] - newton.x[j]).abs() < 1e-6, "k = {stiffness}: {:?} vs {:?}", qp.x, newton.x);
        }
    }
}

#[test]
fn monotone_setting_takes_no_nonmonotone_step() {
    let r = solve(1000.0, 0, [-2.0, 3.0]);
    assert_eq!(r.stats.nonmonotone_steps, 0);
}
