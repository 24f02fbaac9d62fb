//! Interval blocks: the dynamics, each goal and the regularisation evaluated on the
//! variables `[x_a, u_a, x_b, u_b]` of one mesh interval, as `ad::VectorFn`s.

use crate::problem::{Scheme, StateMap};
use ad::{Scalar, VectorFn};
use models::Model;
use std::sync::Arc;

/// The collocation point of an interval: states, their derivative and controls as the
/// scheme defines them, and the interval length.
#[derive(Clone, Copy, Debug)]
pub struct IntervalPoint<'a, D> {
    /// States at the collocation point.
    pub x: &'a [D],
    /// State derivatives (the scheme's difference quotient).
    pub xdot: &'a [D],
    /// Controls at the collocation point.
    pub u: &'a [D],
    /// Interval length h [s].
    pub h: f64,
}

/// An integral objective term ∫ L(x, ẋ, u) dt, written once for every scalar type.
pub trait Goal<M: Model>: Send + Sync + 'static {
    /// Name used in reports.
    fn name(&self) -> &str;
    /// The integrand L at a collocation point.
    fn integrand<D: Scalar>(&self, model: &M, p: &IntervalPoint<'_, D>) -> D;
}

/// How an interval's raw variables map to its collocation point.
#[derive(Clone, Debug)]
pub(crate) struct IntervalMap {
    pub nx: usize,
    pub nu: usize,
    pub h: f64,
    pub scheme: Scheme,
    /// For the closing interval of a periodic problem: node b is the first node seen
    /// through this map.
    pub wrap: Option<Arc<StateMap>>,
}

impl IntervalMap {
    pub fn n_local(&self) -> usize {
        2 * (self.nx + self.nu)
    }

    /// The effective variables of node b (after the periodic map, if any).
    pub fn node_b<D: Scalar>(&self, z: &[D]) -> (Vec<D>, Vec<D>) {
        let (nx, nu) = (self.nx, self.nu);
        let off = nx + nu;
        match &self.wrap {
            None => (z[off..off + nx].to_vec(), z[off + nx..off + nx + nu].to_vec()),
            Some(m) => (
                (0..nx).map(|i| z[off + m.x_index[i]] * m.x_sign[i] + m.x_shift[i]).collect(),
                (0..nu).map(|i| z[off + nx + m.u_index[i]]).collect(),
            ),
        }
    }

    /// (x, ẋ, u) of the collocation point.
    pub fn point<D: Scalar>(&self, z: &[D]) -> (Vec<D>, Vec<D>, Vec<D>) {
        let (nx, nu) = (self.nx, self.nu);
        let (xa, ua) = (&z[..nx], &z[nx..nx + nu]);
        let (xb, ub) = self.node_b(z);
        let xdot: Vec<D> = (0..nx).map(|i| (xb[i] - xa[i]) / self.h).collect();
        match self.scheme {
            Scheme::BackwardEuler => (xb, xdot, ub),
            Scheme::Midpoint => {
                let x = (0..nx).map(|i| (xa[i] + xb[i]) * 0.5).collect();
                let u = (0..nu).map(|i| (ua[i] + ub[i]) * 0.5).collect();
                (x, xdot, u)
            }
        }
    }
}

/// The dynamics residual on one interval.
pub(crate) struct DynamicsBlock<M: Model> {
    pub model: Arc<M>,
    pub map: IntervalMap,
    pub n_res: usize,
}

impl<M: Model> VectorFn for DynamicsBlock<M> {
    fn n_in(&self) -> usize {
        self.map.n_local()
    }
    fn n_out(&self) -> usize {
        self.n_res
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let (x, xdot, u) = self.map.point(z);
        self.model.residual(&x, &xdot, &u, y);
    }
}

/// One goal's integrand on one interval (not yet weighted by h).
pub(crate) struct GoalBlock<M: Model, G: Goal<M>> {
    pub model: Arc<M>,
    pub goal: Arc<G>,
    pub map: IntervalMap,
}

impl<M: Model, G: Goal<M>> VectorFn for GoalBlock<M, G> {
    fn n_in(&self) -> usize {
        self.map.n_local()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let (x, xdot, u) = self.map.point(z);
        y[0] = self.goal.integrand(&self.model, &IntervalPoint { x: &x, xdot: &xdot, u: &u, h: self.map.h });
    }
}

/// First-order regularisation integrand: Σ over states and controls of the squared rate
/// of change between the interval's nodes, ((v_b − v_a)/h)² (divided by the variable
/// count, so that the goal is a mean over variables).
pub(crate) struct RegularizationBlock {
    pub map: IntervalMap,
}

impl VectorFn for RegularizationBlock {
    fn n_in(&self) -> usize {
        self.map.n_local()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let (nx, nu) = (self.map.nx, self.map.nu);
        let (xb, ub) = self.map.node_b(z);
        let mut s = D::cst(0.0);
        for i in 0..nx {
            let r = (xb[i] - z[i]) / self.map.h;
            s += r * r;
        }
        for i in 0..nu {
            let r = (ub[i] - z[nx + i]) / self.map.h;
            s += r * r;
        }
        y[0] = s / (nx + nu) as f64;
    }
}
