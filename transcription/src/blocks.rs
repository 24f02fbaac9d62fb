//! Interval blocks: the dynamics, each goal and the regularisation evaluated on the
//! variables `[x_a, u_a, x_b, u_b]` of one mesh interval, as `ad::VectorFn`s.

use crate::mesh::{Scheme, StateMap};
use ad::{Affine, Composed, Element, ElementSum, Evaluator, Scalar, VectorFn};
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
    /// Interval length h \[s\] (its value at the current duration when that is free).
    pub h: f64,
}

/// A constraint g_L ≤ g(x, ẋ, u) ≤ g_U at every collocation point, written once for every
/// scalar type.
pub trait PathConstraint<M: Model>: Send + Sync + 'static {
    /// Name used in reports.
    fn name(&self) -> &str;
    /// Lower and upper bound of each row.
    fn bounds(&self) -> Vec<(f64, f64)>;
    /// The constraint values at a collocation point (`g.len() == bounds().len()`).
    fn eval<D: Scalar>(&self, model: &M, p: &IntervalPoint<'_, D>, g: &mut [D]);
}

/// An objective term on the first and last node, φ(x₀, u₀, x_N, u_N, T), written once for
/// every scalar type (e.g. a distance travelled, a final-state penalty, the duration).
pub trait EndpointGoal<M: Model>: Send + Sync + 'static {
    /// Name used in reports.
    fn name(&self) -> &str;
    /// The value from the first node's and last node's states and controls and the duration.
    fn value<D: Scalar>(&self, model: &M, first: (&[D], &[D]), last: (&[D], &[D]), duration: D) -> D;
}

/// An objective term at every node, Σ_k φ(k, x_k, u_k), written once for every scalar
/// type. The node index lets a term follow node-dependent data (tracking measured
/// trajectories at each node's phase of the movement); a term that only needs the state
/// is cheaper here than as an interval [`Goal`], whose blocks see two nodes.
///
/// The variables φ depends on are detected by probing at transcription (the others are
/// held at the midpoint of their bounds while φ is evaluated), so φ must depend on the
/// same variables at every node.
pub trait NodeGoal<M: Model>: Send + Sync + 'static {
    /// Name used in reports.
    fn name(&self) -> &str;
    /// The term at node `node` (0-based, of `nodes`) with states `x` and controls `u`.
    fn value<D: Scalar>(&self, model: &M, node: usize, nodes: usize, x: &[D], u: &[D]) -> D;
}

/// An integral objective term ∫ L(x, ẋ, u) dt, written once for every scalar type.
pub trait Goal<M: Model>: Send + Sync + 'static {
    /// Name used in reports.
    fn name(&self) -> &str;
    /// The integrand L at a collocation point.
    fn integrand<D: Scalar>(&self, model: &M, p: &IntervalPoint<'_, D>) -> D;
    /// The integrand as a sum of elements over the point `[x | ẋ | u]` (one output), if
    /// the goal offers one (e.g. a per-muscle energy rate): then it is differentiated and
    /// convexified element by element, like a structured model. It must equal
    /// [`Goal::integrand`] (and must not depend on h). Default: none.
    fn elements(&self, model: &M) -> Option<Arc<ElementSum>> {
        let _ = model;
        None
    }
}

/// A block known to be convex (the regularisation: a sum of squares over h, jointly
/// convex for h > 0): its exact Hessian is already PSD, so no clipping (which would fill
/// its pattern) is needed.
pub(crate) struct Convex<F>(pub F);

impl<F: VectorFn> Evaluator for Convex<F> {
    fn n_in(&self) -> usize {
        self.0.n_in()
    }
    fn n_out(&self) -> usize {
        self.0.n_out()
    }
    fn values(&self, x: &[f64], y: &mut [f64]) {
        self.0.values(x, y)
    }
    fn jacobian(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
        self.0.jacobian(x, y, jac)
    }
    fn hessian(&self, x: &[f64], w: &[f64], hess: &mut [f64]) {
        self.0.hessian(x, w, hess)
    }
    fn hessian_psd(&self, x: &[f64], w: &[f64], _margin: f64, hess: &mut [f64]) {
        self.0.hessian(x, w, hess)
    }
    fn hessian_with_pattern(&self, x: &[f64], w: &[f64], pattern: &ad::Pattern, hess: &mut [f64]) {
        self.0.hessian_with_pattern(x, w, pattern, hess)
    }
    fn hessian_psd_with_pattern(&self, x: &[f64], w: &[f64], _margin: f64, pattern: &ad::Pattern, hess: &mut [f64]) {
        self.0.hessian_with_pattern(x, w, pattern, hess)
    }
}

/// How an interval's raw variables map to its collocation point.
#[derive(Clone, Debug)]
pub(crate) struct IntervalMap {
    pub nx: usize,
    pub nu: usize,
    /// Fixed interval length (when the duration is fixed).
    pub h: f64,
    /// Free duration: the local vector ends with T, and h = T / intervals.
    pub free_intervals: Option<usize>,
    pub scheme: Scheme,
    /// For the closing interval of a periodic problem: node b is the first node seen
    /// through this map.
    pub wrap: Option<Arc<StateMap>>,
}

impl IntervalMap {
    pub fn n_local(&self) -> usize {
        2 * (self.nx + self.nu) + usize::from(self.free_intervals.is_some())
    }

    /// Interval length as a scalar (a variable when the duration is free).
    pub fn h<D: Scalar>(&self, z: &[D]) -> D {
        match self.free_intervals {
            None => D::cst(self.h),
            Some(k) => z[2 * (self.nx + self.nu)] / k as f64,
        }
    }

    /// The effective variables of node b (after the periodic map, if any).
    pub fn node_b<D: Scalar>(&self, z: &[D]) -> (Vec<D>, Vec<D>) {
        let (nx, nu) = (self.nx, self.nu);
        let off = nx + nu;
        match &self.wrap {
            None => (z[off..off + nx].to_vec(), z[off + nx..off + nx + nu].to_vec()),
            Some(m) => {
                // the shift may grow with the duration (a forward translation v·T/2)
                let t = match self.free_intervals {
                    None => D::cst(self.h * 0.0),
                    Some(_) => z[2 * off],
                };
                (
                    (0..nx)
                        .map(|i| {
                            let fixed = z[off + m.x_index[i]] * m.x_sign[i] + m.x_shift[i];
                            if self.free_intervals.is_some() {
                                fixed + t * m.x_shift_per_second[i]
                            } else {
                                fixed
                            }
                        })
                        .collect(),
                    (0..nu).map(|i| z[off + nx + m.u_index[i]]).collect(),
                )
            }
        }
    }

    /// The collocation point `[x | ẋ | u]` as an affine map of the interval's local
    /// variables, or `None` when the duration is free (ẋ is then not affine in them).
    /// Structured models and goals are differentiated through it element by element.
    pub fn affine(&self) -> Option<Affine> {
        if self.free_intervals.is_some() {
            return None;
        }
        let (nx, nu) = (self.nx, self.nu);
        let off = nx + nu;
        let xb = |i: usize| match &self.wrap {
            None => (off + i, 1.0, 0.0),
            Some(m) => (off + m.x_index[i], m.x_sign[i], m.x_shift[i]),
        };
        let ub = |i: usize| match &self.wrap {
            None => off + nx + i,
            Some(m) => off + nx + m.u_index[i],
        };
        let mut rows = Vec::with_capacity(2 * nx + nu);
        let mut offset = Vec::with_capacity(2 * nx + nu);
        for i in 0..nx {
            let (j, sign, shift) = xb(i);
            match self.scheme {
                Scheme::BackwardEuler => {
                    rows.push(vec![(j, sign)]);
                    offset.push(shift);
                }
                Scheme::Midpoint => {
                    rows.push(vec![(i, 0.5), (j, 0.5 * sign)]);
                    offset.push(0.5 * shift);
                }
            }
        }
        for i in 0..nx {
            let (j, sign, shift) = xb(i);
            rows.push(vec![(j, sign / self.h), (i, -1.0 / self.h)]);
            offset.push(shift / self.h);
        }
        for i in 0..nu {
            match self.scheme {
                Scheme::BackwardEuler => rows.push(vec![(ub(i), 1.0)]),
                Scheme::Midpoint => rows.push(vec![(nx + i, 0.5), (ub(i), 0.5)]),
            }
            offset.push(0.0);
        }
        Some(Affine { n_in: self.n_local(), rows, offset })
    }

    /// With a free duration: the point `[x | Δ | u | T]` as an affine map of the
    /// interval's local variables (whose last entry is T), where Δ = x_b − x_a is the
    /// state difference, so that ẋ = Δ·intervals/T (see
    /// [`ad::ElementSum::with_rates_over_duration`]). `None` for a fixed duration.
    pub fn affine_over_duration(&self) -> Option<Affine> {
        self.free_intervals?;
        let (nx, nu) = (self.nx, self.nu);
        let off = nx + nu;
        let t = 2 * off;
        // x_b as (index, sign, shift, shift per second of T)
        let xb = |i: usize| match &self.wrap {
            None => (off + i, 1.0, 0.0, 0.0),
            Some(m) => (off + m.x_index[i], m.x_sign[i], m.x_shift[i], m.x_shift_per_second[i]),
        };
        let ub = |i: usize| match &self.wrap {
            None => off + nx + i,
            Some(m) => off + nx + m.u_index[i],
        };
        let with_t = |mut row: Vec<(usize, f64)>, per_second: f64| {
            if per_second != 0.0 {
                row.push((t, per_second));
            }
            row
        };
        let mut rows = Vec::with_capacity(2 * nx + nu + 1);
        let mut offset = Vec::with_capacity(2 * nx + nu + 1);
        for i in 0..nx {
            let (j, sign, shift, ps) = xb(i);
            match self.scheme {
                Scheme::BackwardEuler => {
                    rows.push(with_t(vec![(j, sign)], ps));
                    offset.push(shift);
                }
                Scheme::Midpoint => {
                    rows.push(with_t(vec![(i, 0.5), (j, 0.5 * sign)], 0.5 * ps));
                    offset.push(0.5 * shift);
                }
            }
        }
        for i in 0..nx {
            let (j, sign, shift, ps) = xb(i);
            rows.push(with_t(vec![(j, sign), (i, -1.0)], ps));
            offset.push(shift);
        }
        for i in 0..nu {
            match self.scheme {
                Scheme::BackwardEuler => rows.push(vec![(ub(i), 1.0)]),
                Scheme::Midpoint => rows.push(vec![(nx + i, 0.5), (ub(i), 0.5)]),
            }
            offset.push(0.0);
        }
        rows.push(vec![(t, 1.0)]);
        offset.push(0.0);
        Some(Affine { n_in: self.n_local(), rows, offset })
    }

    /// (x, ẋ, u) of the collocation point.
    pub fn point<D: Scalar>(&self, z: &[D]) -> (Vec<D>, Vec<D>, Vec<D>) {
        let (nx, nu) = (self.nx, self.nu);
        let (xa, ua) = (&z[..nx], &z[nx..nx + nu]);
        let (xb, ub) = self.node_b(z);
        let h = self.h(z);
        let xdot: Vec<D> = (0..nx).map(|i| (xb[i] - xa[i]) / h).collect();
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

/// The path constraints of one kind on one interval.
pub(crate) struct PathBlock<M: Model, C: PathConstraint<M>> {
    pub model: Arc<M>,
    pub constraint: Arc<C>,
    pub map: IntervalMap,
    pub rows: usize,
}

impl<M: Model, C: PathConstraint<M>> VectorFn for PathBlock<M, C> {
    fn n_in(&self) -> usize {
        self.map.n_local()
    }
    fn n_out(&self) -> usize {
        self.rows
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let (x, xdot, u) = self.map.point(z);
        let h = self.map.h(z).value();
        self.constraint.eval(&self.model, &IntervalPoint { x: &x, xdot: &xdot, u: &u, h }, y);
    }
}

/// An endpoint goal on [x_first, u_first, x_last, u_last, (T)].
pub(crate) struct EndpointBlock<M: Model, G: EndpointGoal<M>> {
    pub model: Arc<M>,
    pub goal: Arc<G>,
    pub nx: usize,
    pub nu: usize,
    /// Fixed duration, or `None` when T is the last local input.
    pub duration: Option<f64>,
}

impl<M: Model, G: EndpointGoal<M>> VectorFn for EndpointBlock<M, G> {
    fn n_in(&self) -> usize {
        2 * (self.nx + self.nu) + usize::from(self.duration.is_none())
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let (nx, nu) = (self.nx, self.nu);
        let nv = nx + nu;
        let t = self.duration.map_or_else(|| z[2 * nv], D::cst);
        y[0] = self.goal.value(&self.model, (&z[..nx], &z[nx..nv]), (&z[nv..nv + nx], &z[nv + nx..2 * nv]), t);
    }
}

/// A node goal at one node, on the node variables it depends on (`inputs`, indices into
/// `[x | u]`); the others are held at `fill`.
pub(crate) struct NodeGoalBlock<M: Model, G: NodeGoal<M>> {
    pub model: Arc<M>,
    pub goal: Arc<G>,
    pub node: usize,
    pub nodes: usize,
    pub nx: usize,
    pub inputs: Vec<usize>,
    pub fill: Arc<Vec<f64>>,
}

impl<M: Model, G: NodeGoal<M>> VectorFn for NodeGoalBlock<M, G> {
    fn n_in(&self) -> usize {
        self.inputs.len()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let mut v: Vec<D> = self.fill.iter().map(|&f| D::cst(f)).collect();
        for (&i, &zi) in self.inputs.iter().zip(z) {
            v[i] = zi;
        }
        y[0] = self.goal.value(&self.model, self.node, self.nodes, &v[..self.nx], &v[self.nx..]);
    }
}

/// One goal's integrand on one interval, times the interval length: h·L.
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
        let h = self.map.h(z);
        y[0] = self.goal.integrand(&self.model, &IntervalPoint { x: &x, xdot: &xdot, u: &u, h: h.value() }) * h;
    }
}

/// One variable's term of the regularisation, (v_b − v_a)²·`factor`.
#[derive(Clone)]
struct SquaredChange {
    factor: f64,
}

impl VectorFn for SquaredChange {
    fn n_in(&self) -> usize {
        2
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let d = z[1] - z[0];
        y[0] = d * d * self.factor;
    }
}

/// The regularisation of an interval with a fixed length as one element per variable
/// (h·L = Σ_i (v_b,i − v_a,i)² / (h·n_v)), composed through the map to the effective
/// node-b variables: a sparse, exactly convex Hessian instead of one dense block over all
/// the interval's variables. `None` when the duration is free.
pub(crate) fn regularization_elements(map: &IntervalMap) -> Option<Composed> {
    if map.free_intervals.is_some() {
        return None;
    }
    let (nx, nu) = (map.nx, map.nu);
    let (nv, off) = (nx + nu, nx + nu);
    let mut rows: Vec<Vec<(usize, f64)>> = (0..nv).map(|i| vec![(i, 1.0)]).collect();
    let mut offset = vec![0.0; 2 * nv];
    for i in 0..nx {
        match &map.wrap {
            None => rows.push(vec![(off + i, 1.0)]),
            Some(m) => {
                rows.push(vec![(off + m.x_index[i], m.x_sign[i])]);
                offset[nv + i] = m.x_shift[i];
            }
        }
    }
    for i in 0..nu {
        rows.push(vec![(off + nx + map.wrap.as_ref().map_or(i, |m| m.u_index[i]), 1.0)]);
    }
    let f = SquaredChange { factor: 1.0 / (map.h * nv as f64) };
    let probes = [vec![0.1, 0.7], vec![-0.4, 0.2]];
    let elements = (0..nv).map(|i| Element::new(f.clone(), vec![i, nv + i], vec![0], &probes)).collect();
    let sum = Arc::new(ElementSum::new(2 * nv, 1, elements));
    Some(Composed::new(sum, Affine { n_in: map.n_local(), rows, offset }, 1.0))
}

/// First-order regularisation term h·L: L = Σ over states and controls of the squared
/// rate of change between the interval's nodes, ((v_b − v_a)/h)², divided by the
/// variable count (a mean over variables).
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
        let h = self.map.h(z);
        let mut s = D::cst(0.0);
        for i in 0..nx {
            let r = (xb[i] - z[i]) / h;
            s += r * r;
        }
        for i in 0..nu {
            let r = (ub[i] - z[nx + i]) / h;
            s += r * r;
        }
        y[0] = s / (nx + nu) as f64 * h;
    }
}
