//! The problem builder and the transcribed NLP.

use crate::blocks::{
    regularization_elements, Convex, DynamicsBlock, EndpointBlock, EndpointGoal, Goal, GoalBlock, IntervalMap,
    NodeGoal, NodeGoalBlock, PathBlock, PathConstraint, RegularizationBlock,
};
use crate::mesh::{Boundary, Scheme, StateMap};
use crate::trajectory::Trajectory;
use ad::assembly::{self, ScatterMap};
use ad::{detect, Composed, Evaluator, Pattern};
use models::Model;
use solvers::{EvalError, Nlp, NlpBounds};
use std::sync::Arc;

/// Misuse of the builder: sizes, bounds or names that do not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// A setting is invalid.
    #[error("invalid problem: {0}")]
    Invalid(String),
    /// A name is not a state or control of the model.
    #[error("`{0}` is not a state or control of the model")]
    UnknownVariable(String),
}

/// A block and its Hessian patterns: exact, and that of its PSD version
/// ([`Evaluator::hessian_psd`]).
type BuiltBlock = (Arc<dyn Evaluator>, Pattern, Pattern);

/// Builds a goal's block for an interval kind and detects its Hessian patterns (with the
/// concrete type, so structural zeros are found exactly).
type BlockFactory<M> = Box<dyn Fn(Arc<M>, IntervalMap, &[Vec<f64>]) -> BuiltBlock + Send + Sync>;

struct GoalEntry<M> {
    name: String,
    weight: f64,
    factory: BlockFactory<M>,
}

/// Builds a path constraint's block and detects its Jacobian and Hessian patterns.
type PathFactory<M> =
    Box<dyn Fn(Arc<M>, IntervalMap, &[Vec<f64>]) -> (Arc<dyn Evaluator>, Pattern, Pattern) + Send + Sync>;

struct PathEntry<M> {
    name: String,
    bounds: Vec<(f64, f64)>,
    factory: PathFactory<M>,
}

/// Builds an endpoint goal's block (inputs, duration fixed or free) and detects its Hessian pattern.
type EndpointFactory<M> = Box<dyn Fn(Arc<M>, Option<f64>, &[Vec<f64>]) -> (Arc<dyn Evaluator>, Pattern) + Send + Sync>;

struct EndpointEntry<M> {
    name: String,
    weight: f64,
    factory: EndpointFactory<M>,
}

/// What a node goal's factory needs: the mesh size, the layout and probe points.
struct NodeGoalSetup<'a> {
    nodes: usize,
    nx: usize,
    /// Midpoint of each node variable's box (the value of variables a goal ignores).
    fill: Arc<Vec<f64>>,
    /// Probe points within the boxes of one node's variables.
    probes: &'a [Vec<f64>],
}

/// A node goal built for every node: one block per node on the detected inputs, and the
/// Hessian pattern over those inputs (the same at every node).
struct NodeGoalBuilt {
    blocks: Vec<Arc<dyn Evaluator>>,
    inputs: Vec<usize>,
    hess_pattern: Pattern,
}

type NodeGoalFactory<M> = Box<dyn Fn(Arc<M>, &NodeGoalSetup<'_>) -> NodeGoalBuilt + Send + Sync>;

struct NodeGoalEntry<M> {
    name: String,
    weight: f64,
    factory: NodeGoalFactory<M>,
}

/// A node goal in the transcription: per node its block and global variables.
struct NodeGoalSet {
    blocks: Vec<Arc<dyn Evaluator>>,
    vars: Vec<Vec<usize>>,
    hess_pattern: Pattern,
    hess_maps: Vec<ScatterMap>,
}

/// An optimal control problem on a fixed-duration uniform mesh.
pub struct OcpProblem<M: Model> {
    model: Arc<M>,
    nodes: usize,
    duration: f64,
    scheme: Scheme,
    boundary: Boundary,
    goals: Vec<GoalEntry<M>>,
    paths: Vec<PathEntry<M>>,
    endpoints: Vec<EndpointEntry<M>>,
    node_goals: Vec<NodeGoalEntry<M>>,
    duration_bounds: Option<(f64, f64)>,
    x_bounds: Vec<(f64, f64)>,
    u_bounds: Vec<(f64, f64)>,
    node_bounds: Vec<(usize, usize, f64, f64)>,
    convexify_blocks: bool,
}

impl<M: Model> OcpProblem<M> {
    /// A problem with the model's default bounds, no goals, backward Euler, open ends.
    pub fn new(model: M, nodes: usize, duration: f64) -> Self {
        let l = model.layout();
        let x_bounds = l.states.iter().map(|v| (v.lower, v.upper)).collect();
        let u_bounds = l.controls.iter().map(|v| (v.lower, v.upper)).collect();
        Self {
            model: Arc::new(model),
            nodes,
            duration,
            scheme: Scheme::BackwardEuler,
            boundary: Boundary::Open,
            goals: Vec::new(),
            paths: Vec::new(),
            endpoints: Vec::new(),
            node_goals: Vec::new(),
            duration_bounds: None,
            x_bounds,
            u_bounds,
            node_bounds: Vec::new(),
            convexify_blocks: true,
        }
    }
    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }
    /// Choose the scheme.
    pub fn scheme(&mut self, s: Scheme) -> &mut Self {
        self.scheme = s;
        self
    }
    /// Choose the boundary condition.
    pub fn boundary(&mut self, b: Boundary) -> &mut Self {
        self.boundary = b;
        self
    }
    /// Add ∫ `weight`·L dt for a goal (use weight 1/T for a time average).
    pub fn add_goal<G: Goal<M>>(&mut self, goal: G, weight: f64) -> &mut Self {
        let goal = Arc::new(goal);
        let name = goal.name().to_string();
        self.goals.push(GoalEntry {
            name,
            weight,
            factory: Box::new(move |model, map, probes| {
                // element-wise when the goal offers elements and the point is affine in
                // the interval's variables (fixed duration)
                if let (Some(sum), Some(affine)) = (goal.elements(&model), map.affine()) {
                    let c = Composed::new(sum, affine, map.h);
                    let (hp, hpsd) = (c.hessian_pattern(false), c.hessian_pattern(true));
                    return (Arc::new(c) as Arc<dyn Evaluator>, hp, hpsd);
                }
                let b = GoalBlock { model, goal: goal.clone(), map };
                let hp = detect::hessian_pattern(&b, probes);
                let hpsd = hp.dense_upper_over_involved();
                (Arc::new(b) as Arc<dyn Evaluator>, hp, hpsd)
            }),
        });
        self
    }
    /// Add a path constraint, imposed at every collocation point.
    pub fn add_path_constraint<C: PathConstraint<M>>(&mut self, c: C) -> &mut Self {
        let c = Arc::new(c);
        let bounds = c.bounds();
        let rows = bounds.len();
        self.paths.push(PathEntry {
            name: c.name().to_string(),
            bounds,
            factory: Box::new(move |model, map, probes| {
                let b = PathBlock { model, constraint: c.clone(), map, rows };
                let jp = detect::jacobian_pattern(&b, probes);
                let hp = detect::hessian_pattern(&b, probes);
                (Arc::new(b) as Arc<dyn Evaluator>, jp, hp)
            }),
        });
        self
    }
    /// Add `weight`·φ(first node, last node, T) to the objective.
    pub fn add_endpoint_goal<G: EndpointGoal<M>>(&mut self, goal: G, weight: f64) -> &mut Self {
        let goal = Arc::new(goal);
        let (nx, nu) = (self.model.layout().states.len(), self.model.layout().controls.len());
        self.endpoints.push(EndpointEntry {
            name: goal.name().to_string(),
            weight,
            factory: Box::new(move |model, duration, probes| {
                let b = EndpointBlock { model, goal: goal.clone(), nx, nu, duration };
                let hp = detect::hessian_pattern(&b, probes);
                (Arc::new(b) as Arc<dyn Evaluator>, hp)
            }),
        });
        self
    }
    /// Add `weight`·Σ_k φ(k, x_k, u_k) over the nodes (use weight 1/N for a mean over the
    /// nodes). Unlike an integral goal it does not scale with the duration.
    pub fn add_node_goal<G: NodeGoal<M>>(&mut self, goal: G, weight: f64) -> &mut Self {
        let goal = Arc::new(goal);
        let name = goal.name().to_string();
        self.node_goals.push(NodeGoalEntry {
            name,
            weight,
            factory: Box::new(move |model, setup| {
                let nv = setup.fill.len();
                let block = |node: usize, inputs: Vec<usize>| NodeGoalBlock {
                    model: model.clone(),
                    goal: goal.clone(),
                    node,
                    nodes: setup.nodes,
                    nx: setup.nx,
                    inputs,
                    fill: setup.fill.clone(),
                };
                // the inputs: union of the gradient patterns at the first, a middle and
                // the last node
                let last = setup.nodes - 1;
                let mut used = vec![false; nv];
                for node in [0, last / 2, last] {
                    let full = block(node, (0..nv).collect());
                    for (_, j) in detect::jacobian_pattern(&full, setup.probes).entries() {
                        used[j] = true;
                    }
                }
                let inputs: Vec<usize> = (0..nv).filter(|&j| used[j]).collect();
                let sub: Vec<Vec<f64>> = setup.probes.iter().map(|p| inputs.iter().map(|&i| p[i]).collect()).collect();
                let mut hess_pattern = Pattern::empty(inputs.len(), inputs.len());
                for node in [0, last] {
                    hess_pattern = hess_pattern.union(&detect::hessian_pattern(&block(node, inputs.clone()), &sub));
                }
                let blocks =
                    (0..setup.nodes).map(|k| Arc::new(block(k, inputs.clone())) as Arc<dyn Evaluator>).collect();
                NodeGoalBuilt { blocks, inputs, hess_pattern }
            }),
        });
        self
    }
    /// Make the duration a variable within [lower, upper] (the value given to `new` is the
    /// initial guess and the scale).
    pub fn set_duration_bounds(&mut self, lower: f64, upper: f64) -> &mut Self {
        self.duration_bounds = Some((lower, upper));
        self
    }
    /// Add first-order regularisation: `weight` × the mean over intervals and over all
    /// states and controls of the squared rate of change between successive nodes [1/s²].
    pub fn add_regularization(&mut self, weight: f64) -> &mut Self {
        // mean over intervals = Σ h·L / T (T at its initial value when free)
        let duration = self.duration;
        self.goals.push(GoalEntry {
            name: "regularization".into(),
            weight: weight / duration,
            factory: Box::new(|_, map, probes| {
                if let Some(c) = regularization_elements(&map) {
                    let hp = c.hessian_pattern(false);
                    return (Arc::new(c) as Arc<dyn Evaluator>, hp.clone(), hp);
                }
                let b = RegularizationBlock { map };
                let hp = detect::hessian_pattern(&b, probes);
                (Arc::new(Convex(b)) as Arc<dyn Evaluator>, hp.clone(), hp)
            }),
        });
        self
    }
    /// Bounds of a state or control (by name) at every node.
    ///
    /// # Errors
    /// [`ProblemError::UnknownVariable`].
    pub fn set_bounds(&mut self, name: &str, lower: f64, upper: f64) -> Result<&mut Self, ProblemError> {
        let l = self.model.layout();
        if let Some(i) = l.state(name) {
            self.x_bounds[i] = (lower, upper);
        } else if let Some(i) = l.control(name) {
            self.u_bounds[i] = (lower, upper);
        } else {
            return Err(ProblemError::UnknownVariable(name.into()));
        }
        Ok(self)
    }
    /// Bounds of a state or control at one node (e.g. a task constraint x(t_k) = v).
    ///
    /// # Errors
    /// [`ProblemError::UnknownVariable`], or [`ProblemError::Invalid`] for a node out of range.
    pub fn set_node_bounds(
        &mut self,
        node: usize,
        name: &str,
        lower: f64,
        upper: f64,
    ) -> Result<&mut Self, ProblemError> {
        if node >= self.nodes {
            return Err(ProblemError::Invalid(format!("node {node} out of range (mesh has {} nodes)", self.nodes)));
        }
        let l = self.model.layout();
        let idx = match (l.state(name), l.control(name)) {
            (Some(i), _) => i,
            (None, Some(j)) => l.states.len() + j,
            _ => return Err(ProblemError::UnknownVariable(name.into())),
        };
        self.node_bounds.push((node, idx, lower, upper));
        Ok(self)
    }
    /// Convexify the Hessian per interval block before assembly (default true).
    pub fn convexify_blocks(&mut self, on: bool) -> &mut Self {
        self.convexify_blocks = on;
        self
    }
    fn intervals(&self) -> usize {
        match self.boundary {
            Boundary::Open => self.nodes.saturating_sub(1),
            Boundary::Periodic(_) => self.nodes,
        }
    }
    /// Interval length h.
    pub fn step(&self) -> f64 {
        self.duration / self.intervals().max(1) as f64
    }

    /// Validate and transcribe.
    ///
    /// # Errors
    /// [`ProblemError::Invalid`] for fewer than two nodes, a non-positive duration,
    /// crossed bounds, a layout whose sizes disagree, or a periodic map of the wrong size.
    pub fn transcribe(self) -> Result<Transcription<M>, ProblemError> {
        Transcription::new(self)
    }
}

/// One mesh interval and the blocks evaluated on it.
struct Interval {
    /// Global indices of the local variables [x_a, u_a, x_b, u_b, (T)].
    vars: Vec<usize>,
    wrap: bool,
    /// First row of each constraint block (dynamics, then each path constraint).
    rows0: Vec<usize>,
    /// Per constraint block: map of its Jacobian and the scale factor per entry.
    jac_maps: Vec<(ScatterMap, Vec<f64>)>,
    hess_map: ScatterMap,
}

/// The blocks of one interval kind (inner or closing).
struct KindBlocks {
    /// Dynamics first, then the path constraints.
    constraints: Vec<Arc<dyn Evaluator>>,
    goals: Vec<Arc<dyn Evaluator>>,
    jac_patterns: Vec<Pattern>,
    /// Structural Hessian pattern of each constraint block, then of each goal block: a
    /// dense block skips the chunks of its Hessian these prove zero.
    block_hess_patterns: Vec<Pattern>,
    /// Upper pattern of the combined Hessian (structural or dense over active inputs).
    hess_pattern: Pattern,
}

/// The endpoint goals on [x_0, u_0, x_last, u_last, (T)].
struct Endpoints {
    vars: Vec<usize>,
    blocks: Vec<Arc<dyn Evaluator>>,
    hess_pattern: Pattern,
    hess_map: ScatterMap,
}

/// A transcribed problem: implements [`solvers::Nlp`] in scaled variables y = x / scale.
pub struct Transcription<M: Model> {
    problem: OcpProblem<M>,
    nx: usize,
    nu: usize,
    h: f64,
    scale: Vec<f64>,
    y_lower: Vec<f64>,
    y_upper: Vec<f64>,
    g_lower: Vec<f64>,
    g_upper: Vec<f64>,
    /// Scale of each constraint row of a block (dynamics: residual scales; paths: 1).
    block_row_scale: Vec<Vec<f64>>,
    /// Index of the duration variable when free.
    t_index: Option<usize>,
    inner: KindBlocks,
    closing: Option<KindBlocks>,
    endpoints: Option<Endpoints>,
    node_goals: Vec<NodeGoalSet>,
    intervals: Vec<Interval>,
    jac: Pattern,
    hess: Pattern,
    /// Evaluate the intervals' Jacobians and Hessians on rayon's thread pool.
    parallel: bool,
}

fn finite_box(lo: f64, hi: f64) -> (f64, f64) {
    let l = if lo.is_finite() {
        lo
    } else if hi.is_finite() {
        hi - 1.0
    } else {
        -1.0
    };
    let h = if hi.is_finite() { hi } else { l + 2.0 };
    (l, h)
}

impl<M: Model> Transcription<M> {
    fn new(p: OcpProblem<M>) -> Result<Self, ProblemError> {
        let bad = |s: String| Err(ProblemError::Invalid(s));
        let layout = p.model.layout().clone();
        let (nx, nu, n_res) = (layout.states.len(), layout.controls.len(), layout.residuals.len());
        if p.nodes < 2 {
            return bad(format!("{} nodes: at least 2 are needed", p.nodes));
        }
        if !(p.duration.is_finite() && p.duration > 0.0) {
            return bad(format!("duration {} must be positive", p.duration));
        }
        if let Some((lo, hi)) = p.duration_bounds {
            if !(lo > 0.0 && lo <= p.duration && p.duration <= hi) {
                return bad(format!(
                    "duration bounds [{lo}, {hi}] must be positive and contain the initial duration {}",
                    p.duration
                ));
            }
        }
        if n_res != nx {
            return bad(format!(
                "the model has {nx} states but {n_res} residual rows (implicit dynamics must be square)"
            ));
        }
        for (i, v) in layout.states.iter().chain(&layout.controls).chain(&layout.residuals).enumerate() {
            if !(v.scale.is_finite() && v.scale > 0.0) {
                return bad(format!("scale of `{}` (entry {i}) must be positive, got {}", v.name, v.scale));
            }
        }
        if let Boundary::Periodic(m) = &p.boundary {
            let ok = m.x_index.len() == nx
                && m.x_sign.len() == nx
                && m.x_shift.len() == nx
                && m.x_shift_per_second.len() == nx
                && m.u_index.len() == nu;
            if !ok || m.x_index.iter().any(|&i| i >= nx) || m.u_index.iter().any(|&i| i >= nu) {
                return bad("periodic state map does not fit the model's states and controls".into());
            }
        }
        for c in &p.paths {
            if let Some((l, u)) = c.bounds.iter().find(|(l, u)| l.is_nan() || u.is_nan() || l > u) {
                return bad(format!("path constraint `{}` has bounds [{l}, {u}]", c.name));
            }
        }
        let nv = nx + nu;
        let free = p.duration_bounds.is_some();
        let n = p.nodes * nv + usize::from(free);
        let t_index = free.then_some(p.nodes * nv);
        let var_scale: Vec<f64> = layout.states.iter().chain(&layout.controls).map(|v| v.scale).collect();
        let mut scale: Vec<f64> = (0..p.nodes * nv).map(|k| var_scale[k % nv]).collect();
        let mut lower = vec![0.0; p.nodes * nv];
        let mut upper = vec![0.0; p.nodes * nv];
        for k in 0..p.nodes {
            for i in 0..nv {
                let (l, u) = if i < nx { p.x_bounds[i] } else { p.u_bounds[i - nx] };
                lower[k * nv + i] = l;
                upper[k * nv + i] = u;
            }
        }
        for &(k, i, l, u) in &p.node_bounds {
            lower[k * nv + i] = l;
            upper[k * nv + i] = u;
        }
        if let Some(j) = (0..p.nodes * nv).find(|&j| lower[j].is_nan() || upper[j].is_nan() || lower[j] > upper[j]) {
            let name = if j % nv < nx { &layout.states[j % nv].name } else { &layout.controls[j % nv - nx].name };
            return bad(format!("bounds of `{name}` at node {} are [{}, {}]", j / nv, lower[j], upper[j]));
        }
        if let Some((lo, hi)) = p.duration_bounds {
            scale.push(p.duration);
            lower.push(lo);
            upper.push(hi);
        }
        let n_int = p.intervals();
        let h = p.step();
        let res_scale: Vec<f64> = layout.residuals.iter().map(|v| v.scale).collect();
        let mut block_row_scale = vec![res_scale.clone()];
        block_row_scale.extend(p.paths.iter().map(|c| vec![1.0; c.bounds.len()]));

        // Probe points within the variable boxes of one interval (and T).
        let node_box: Vec<(f64, f64)> = (0..nv)
            .map(|i| {
                finite_box(
                    if i < nx { p.x_bounds[i].0 } else { p.u_bounds[i - nx].0 },
                    if i < nx { p.x_bounds[i].1 } else { p.u_bounds[i - nx].1 },
                )
            })
            .collect();
        let probes_for = |count: usize, seed: u64| -> Vec<Vec<f64>> {
            let mut lo: Vec<f64> = node_box.iter().chain(&node_box).map(|b| b.0).collect();
            let mut hi: Vec<f64> = node_box.iter().chain(&node_box).map(|b| b.1).collect();
            if let Some((l, u)) = p.duration_bounds {
                lo.push(l);
                hi.push(u);
            }
            detect::probe_points(&lo, &hi, count, seed)
        };
        let make_kind = |wrap: Option<Arc<StateMap>>| -> KindBlocks {
            let is_wrap = wrap.is_some();
            let map = IntervalMap { nx, nu, h, free_intervals: free.then_some(n_int), scheme: p.scheme, wrap };
            let probes = probes_for(5, if is_wrap { 17 } else { 11 });
            let psd = p.convexify_blocks;
            // the dynamics element by element when the model is structured and the point
            // is affine in the interval's variables, else as one dense block
            let (dyn_ev, dyn_jp, dyn_hp, dyn_hpsd): (Arc<dyn Evaluator>, Pattern, Pattern, Pattern) =
                match (p.model.elements(), map.affine(), map.affine_over_duration()) {
                    (Some(sum), Some(affine), _) => {
                        let c = Composed::new(sum, affine, 1.0);
                        let (jp, hp, hpsd) = (c.jacobian_pattern(), c.hessian_pattern(false), c.hessian_pattern(true));
                        (Arc::new(c), jp, hp, hpsd)
                    }
                    // free duration: the rates are differences over T, element by element
                    (Some(sum), None, Some(affine)) => {
                        let rates: Vec<bool> = (0..sum.n_in()).map(|i| (nx..2 * nx).contains(&i)).collect();
                        let sum = Arc::new(sum.with_rates_over_duration(&rates, n_int as f64));
                        let c = Composed::new(sum, affine, 1.0);
                        let (jp, hp, hpsd) = (c.jacobian_pattern(), c.hessian_pattern(false), c.hessian_pattern(true));
                        (Arc::new(c), jp, hp, hpsd)
                    }
                    _ => {
                        let b = DynamicsBlock { model: p.model.clone(), map: map.clone(), n_res };
                        let jp = detect::jacobian_pattern(&b, &probes);
                        let hp = detect::hessian_pattern(&b, &probes);
                        let hpsd = hp.dense_upper_over_involved();
                        (Arc::new(b), jp, hp, hpsd)
                    }
                };
            let mut jac_patterns = vec![dyn_jp];
            let mut block_hess_patterns = vec![dyn_hp.clone()];
            let mut hp = if psd { dyn_hpsd } else { dyn_hp };
            let mut constraints: Vec<Arc<dyn Evaluator>> = vec![dyn_ev];
            for c in &p.paths {
                let (ev, jp, chp) = (c.factory)(p.model.clone(), map.clone(), &probes);
                jac_patterns.push(jp);
                hp = hp.union(&if psd { chp.dense_upper_over_involved() } else { chp.clone() });
                block_hess_patterns.push(chp);
                constraints.push(ev);
            }
            let mut goals: Vec<Arc<dyn Evaluator>> = Vec::new();
            for g in &p.goals {
                let (ev, gp, gpsd) = (g.factory)(p.model.clone(), map.clone(), &probes);
                hp = hp.union(if psd { &gpsd } else { &gp });
                block_hess_patterns.push(gp);
                goals.push(ev);
            }
            // the PSD Hessian gets a margin on the diagonal of every variable it involves
            let hess_pattern = if psd { hp.with_involved_diagonal() } else { hp };
            KindBlocks { constraints, goals, jac_patterns, block_hess_patterns, hess_pattern }
        };
        let inner = make_kind(None);
        let closing = match &p.boundary {
            Boundary::Periodic(m) => Some(make_kind(Some(Arc::new(m.clone())))),
            Boundary::Open => None,
        };
        // rows: per interval, the dynamics then each path constraint
        let rows_per_interval: usize = n_res + p.paths.iter().map(|c| c.bounds.len()).sum::<usize>();
        let m = n_int * rows_per_interval;
        let mut g_lower = Vec::with_capacity(m);
        let mut g_upper = Vec::with_capacity(m);
        for _ in 0..n_int {
            g_lower.extend(std::iter::repeat_n(0.0, n_res));
            g_upper.extend(std::iter::repeat_n(0.0, n_res));
            for c in &p.paths {
                g_lower.extend(c.bounds.iter().map(|b| b.0));
                g_upper.extend(c.bounds.iter().map(|b| b.1));
            }
        }
        let mut intervals: Vec<Interval> = (0..n_int)
            .map(|i| {
                let (a, b) = (i, (i + 1) % p.nodes);
                let mut vars: Vec<usize> = (0..nv).map(|k| a * nv + k).chain((0..nv).map(|k| b * nv + k)).collect();
                vars.extend(t_index);
                let mut rows0 = vec![i * rows_per_interval];
                let mut r = i * rows_per_interval + n_res;
                for c in &p.paths {
                    rows0.push(r);
                    r += c.bounds.len();
                }
                Interval {
                    vars,
                    wrap: closing.is_some() && i == n_int - 1,
                    rows0,
                    jac_maps: Vec::new(),
                    hess_map: ScatterMap::default(),
                }
            })
            .collect();
        // Endpoint goals on [first node, last node, (T)].
        let endpoints = if p.endpoints.is_empty() {
            None
        } else {
            let probes = probes_for(5, 23);
            let mut hp = Pattern::empty(2 * nv + usize::from(free), 2 * nv + usize::from(free));
            let mut blocks = Vec::new();
            for e in &p.endpoints {
                let (ev, ep) = (e.factory)(p.model.clone(), (!free).then_some(p.duration), &probes);
                hp = hp.union(&ep);
                blocks.push(ev);
            }
            let last = p.nodes - 1;
            let mut vars: Vec<usize> = (0..nv).chain((0..nv).map(|k| last * nv + k)).collect();
            vars.extend(t_index);
            let hess_pattern =
                if p.convexify_blocks { hp.dense_upper_over_involved().with_involved_diagonal() } else { hp };
            Some(Endpoints { vars, blocks, hess_pattern, hess_map: ScatterMap::default() })
        };
        // Node goals on each node's variables.
        let node_fill: Arc<Vec<f64>> = Arc::new(node_box.iter().map(|b| 0.5 * (b.0 + b.1)).collect());
        let node_probes = {
            let lo: Vec<f64> = node_box.iter().map(|b| b.0).collect();
            let hi: Vec<f64> = node_box.iter().map(|b| b.1).collect();
            detect::probe_points(&lo, &hi, 5, 29)
        };
        let setup = NodeGoalSetup { nodes: p.nodes, nx, fill: node_fill, probes: &node_probes };
        let mut node_goals: Vec<NodeGoalSet> = p
            .node_goals
            .iter()
            .map(|e| {
                let built = (e.factory)(p.model.clone(), &setup);
                let hess_pattern = if p.convexify_blocks {
                    built.hess_pattern.dense_upper_over_involved().with_involved_diagonal()
                } else {
                    built.hess_pattern
                };
                let vars = (0..p.nodes).map(|k| built.inputs.iter().map(|&i| k * nv + i).collect()).collect();
                NodeGoalSet { blocks: built.blocks, vars, hess_pattern, hess_maps: Vec::new() }
            })
            .collect();
        let kind_of = |iv: &Interval| if iv.wrap { closing.as_ref().expect("closing blocks") } else { &inner };
        let mut jac_entries = Vec::new();
        let mut hess_entries = Vec::new();
        for iv in &intervals {
            let kb = kind_of(iv);
            for (c, jp) in kb.jac_patterns.iter().enumerate() {
                let rows: Vec<usize> = (0..jp.nrows()).map(|r| iv.rows0[c] + r).collect();
                jac_entries.extend(assembly::jacobian_entries(jp, &rows, &iv.vars));
            }
            hess_entries.extend(assembly::hessian_entries(&kb.hess_pattern, &iv.vars));
        }
        if let Some(e) = &endpoints {
            hess_entries.extend(assembly::hessian_entries(&e.hess_pattern, &e.vars));
        }
        for set in &node_goals {
            for vars in &set.vars {
                hess_entries.extend(assembly::hessian_entries(&set.hess_pattern, vars));
            }
        }
        let jac = Pattern::from_entries(m, n, jac_entries);
        let hess = Pattern::from_entries(n, n, hess_entries);
        for iv in &mut intervals {
            let kb = if iv.wrap { closing.as_ref().expect("closing blocks") } else { &inner };
            iv.jac_maps = kb
                .jac_patterns
                .iter()
                .enumerate()
                .map(|(c, jp)| {
                    let rows: Vec<usize> = (0..jp.nrows()).map(|r| iv.rows0[c] + r).collect();
                    let map = assembly::jacobian_map(jp, &rows, &iv.vars, &jac);
                    let factor = jp.entries().map(|(r, j)| scale[iv.vars[j]] / block_row_scale[c][r]).collect();
                    (map, factor)
                })
                .collect();
            iv.hess_map = assembly::hessian_map(&kb.hess_pattern, &iv.vars, &hess);
        }
        let endpoints = endpoints.map(|mut e| {
            e.hess_map = assembly::hessian_map(&e.hess_pattern, &e.vars, &hess);
            e
        });
        for set in &mut node_goals {
            set.hess_maps = set.vars.iter().map(|vars| assembly::hessian_map(&set.hess_pattern, vars, &hess)).collect();
        }
        let y_lower = (0..n).map(|j| lower[j] / scale[j]).collect();
        let y_upper = (0..n).map(|j| upper[j] / scale[j]).collect();
        Ok(Self {
            nx,
            nu,
            h,
            scale,
            y_lower,
            y_upper,
            g_lower,
            g_upper,
            block_row_scale,
            t_index,
            inner,
            closing,
            endpoints,
            node_goals,
            intervals,
            jac,
            hess,
            parallel: true,
            problem: p,
        })
    }

    /// Evaluate the intervals' Jacobian and Hessian blocks in parallel on rayon's thread
    /// pool (the default) or one after another. The results are the same bit for bit:
    /// the blocks are always added into the global arrays in interval order.
    pub fn set_parallel(&mut self, parallel: bool) -> &mut Self {
        self.parallel = parallel;
        self
    }

    /// `f` for every interval, in interval order, on rayon's pool when parallel.
    fn per_interval<T: Send>(&self, f: impl Fn(&Interval) -> T + Sync + Send) -> Vec<T> {
        if self.parallel {
            use rayon::prelude::*;
            self.intervals.par_iter().map(f).collect()
        } else {
            self.intervals.iter().map(f).collect()
        }
    }

    fn kind(&self, iv: &Interval) -> &KindBlocks {
        if iv.wrap {
            self.closing.as_ref().expect("closing blocks")
        } else {
            &self.inner
        }
    }

    /// Unscaled local variables of a block.
    fn local(&self, vars: &[usize], y: &[f64]) -> Vec<f64> {
        vars.iter().map(|&j| y[j] * self.scale[j]).collect()
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.problem.nodes
    }
    /// The problem this was built from.
    pub fn problem(&self) -> &OcpProblem<M> {
        &self.problem
    }
    /// The duration \[s\] at `y` (the fixed duration when it is not a variable).
    pub fn duration(&self, y: &[f64]) -> f64 {
        self.t_index.map_or(self.problem.duration, |t| y[t] * self.scale[t])
    }
    /// Interval length \[s\] at the initial (or fixed) duration.
    pub fn step(&self) -> f64 {
        self.h
    }
    /// Node times t_k = k·h \[s\] at the initial (or fixed) duration.
    pub fn times(&self) -> Vec<f64> {
        (0..self.problem.nodes).map(|k| k as f64 * self.h).collect()
    }
    /// What constraint row `row` is, for messages: `interval 12: activation_soleus_r` (a
    /// dynamics residual of the interval from node 12 to 13; the last interval closes the
    /// periodicity) or `interval 3: <path constraint>[k]`.
    pub fn constraint_name(&self, row: usize) -> String {
        let residuals = &self.problem.model.layout().residuals;
        let per: usize = residuals.len() + self.problem.paths.iter().map(|c| c.bounds.len()).sum::<usize>();
        if row >= self.g_lower.len() {
            return format!("row {row} (the problem has {})", self.g_lower.len());
        }
        let (interval, mut r) = (row / per.max(1), row % per.max(1));
        if r < residuals.len() {
            return format!("interval {interval}: {}", residuals[r].name);
        }
        r -= residuals.len();
        for c in &self.problem.paths {
            if r < c.bounds.len() {
                return format!("interval {interval}: {}[{r}]", c.name);
            }
            r -= c.bounds.len();
        }
        format!("row {row}")
    }

    /// Names of the node variables: states then controls.
    pub fn variable_names(&self) -> Vec<String> {
        let l = self.problem.model.layout();
        l.states.iter().chain(&l.controls).map(|v| v.name.clone()).collect()
    }

    /// Scaled NLP vector from unscaled node values `values[node][var]` (the duration, if
    /// free, at its initial value).
    pub fn pack(&self, values: &[Vec<f64>]) -> Vec<f64> {
        let nv = self.nx + self.nu;
        let mut y = vec![0.0; self.scale.len()];
        for (k, row) in values.iter().enumerate().take(self.problem.nodes) {
            for i in 0..nv.min(row.len()) {
                y[k * nv + i] = row[i] / self.scale[k * nv + i];
            }
        }
        if let Some(t) = self.t_index {
            y[t] = 1.0;
        }
        y
    }

    /// The guess at the midpoint of the bounds (0 where unbounded), scaled; the duration,
    /// if free, at its initial value.
    pub fn midpoint_guess(&self) -> Vec<f64> {
        let mut y: Vec<f64> = (0..self.scale.len())
            .map(|j| {
                let (l, u) = (self.y_lower[j], self.y_upper[j]);
                match (l.is_finite(), u.is_finite()) {
                    (true, true) => 0.5 * (l + u),
                    (true, false) => l,
                    (false, true) => u,
                    _ => 0.0,
                }
            })
            .collect();
        if let Some(t) = self.t_index {
            y[t] = 1.0;
        }
        y
    }

    /// A guess drawn uniformly within the bounds by a seeded generator (scaled); unbounded
    /// sides are replaced by ±1 scale around the other bound or zero.
    pub fn random_guess(&self, seed: u64) -> Vec<f64> {
        let boxes: Vec<(f64, f64)> =
            (0..self.scale.len()).map(|j| finite_box(self.y_lower[j], self.y_upper[j])).collect();
        let lo: Vec<f64> = boxes.iter().map(|b| b.0).collect();
        let hi: Vec<f64> = boxes.iter().map(|b| b.1).collect();
        detect::probe_points(&lo, &hi, 1, seed).remove(0)
    }

    /// The solution (or any NLP vector) as a trajectory of unscaled states and controls,
    /// at the node times of its duration.
    pub fn unpack(&self, y: &[f64]) -> Trajectory {
        let nv = self.nx + self.nu;
        let h = self.duration(y) / self.intervals.len().max(1) as f64;
        let values = (0..self.problem.nodes)
            .map(|k| (0..nv).map(|i| y[k * nv + i] * self.scale[k * nv + i]).collect())
            .collect();
        Trajectory {
            time: (0..self.problem.nodes).map(|k| k as f64 * h).collect(),
            names: self.variable_names(),
            values,
        }
    }

    /// A scaled NLP vector from a trajectory with (at least) the state and control columns,
    /// linearly interpolated onto the node times.
    ///
    /// # Errors
    /// [`ProblemError::UnknownVariable`] for a missing column.
    pub fn guess_from(&self, t: &Trajectory) -> Result<Vec<f64>, ProblemError> {
        let names = self.variable_names();
        let cols: Vec<usize> = names
            .iter()
            .map(|n| t.column(n).ok_or_else(|| ProblemError::UnknownVariable(n.clone())))
            .collect::<Result<_, _>>()?;
        let times = self.times();
        let values: Vec<Vec<f64>> =
            times.iter().map(|&tk| cols.iter().map(|&c| t.interpolate(c, tk)).collect()).collect();
        Ok(self.pack(&values))
    }

    /// Mesh continuation: the solution `y_coarse` of the same problem on another (usually
    /// coarser) mesh, interpolated onto this one's nodes. Times are matched relative to
    /// each problem's duration; for a periodic problem the node after the last is the
    /// first node seen through the periodic map, so the last interval interpolates towards
    /// it instead of holding the last value. A free duration takes the coarse one.
    ///
    /// Solving on a coarse mesh first and finishing here is far cheaper than solving here
    /// from a poor guess: the coarse solve finds the shape of the motion at a fraction of
    /// the cost, and the fine solve then only refines it.
    ///
    /// # Errors
    /// [`ProblemError::Invalid`] when the two problems have different variables or
    /// `y_coarse` has the wrong length.
    pub fn refine_from(&self, coarse: &Transcription<M>, y_coarse: &[f64]) -> Result<Vec<f64>, ProblemError> {
        if coarse.variable_names() != self.variable_names() {
            return Err(ProblemError::Invalid("mesh continuation between problems with different variables".into()));
        }
        if y_coarse.len() != coarse.n() {
            return Err(ProblemError::Invalid(format!(
                "coarse solution has {} entries, its problem {}",
                y_coarse.len(),
                coarse.n()
            )));
        }
        let t_coarse = coarse.duration(y_coarse);
        let mut traj = coarse.unpack(y_coarse);
        if let Boundary::Periodic(m) = &coarse.problem.boundary {
            let first = traj.values[0].clone();
            let (nx, nu) = (self.nx, self.nu);
            let mut wrapped = vec![0.0; nx + nu];
            for i in 0..nx {
                wrapped[i] = first[m.x_index[i]] * m.x_sign[i] + m.x_shift[i] + m.x_shift_per_second[i] * t_coarse;
            }
            for i in 0..nu {
                wrapped[nx + i] = first[nx + m.u_index[i]];
            }
            traj.time.push(t_coarse);
            traj.values.push(wrapped);
        }
        // this mesh's node times mapped onto the coarse time axis
        let ratio = t_coarse / self.problem.duration;
        let times: Vec<f64> = self.times().iter().map(|t| t * ratio).collect();
        let nv = self.nx + self.nu;
        let values: Vec<Vec<f64>> =
            times.iter().map(|&tk| (0..nv).map(|c| traj.interpolate(c, tk)).collect()).collect();
        let mut y = self.pack(&values);
        if let Some(ti) = self.t_index {
            y[ti] = (t_coarse / self.scale[ti]).clamp(self.y_lower[ti], self.y_upper[ti]);
        }
        Ok(y)
    }

    fn interval_map(&self, iv: &Interval) -> IntervalMap {
        let wrap = match (&self.problem.boundary, iv.wrap) {
            (Boundary::Periodic(m), true) => Some(Arc::new(m.clone())),
            _ => None,
        };
        IntervalMap {
            nx: self.nx,
            nu: self.nu,
            h: self.h,
            free_intervals: self.t_index.map(|_| self.intervals.len()),
            scheme: self.problem.scheme,
            wrap,
        }
    }

    /// The collocation points (x, ẋ, u) of every interval, unscaled, for analysis.
    pub fn collocation_points(&self, y: &[f64]) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        self.intervals.iter().map(|iv| self.interval_map(iv).point(&self.local(&iv.vars, y))).collect()
    }

    /// Value of each goal (name, weighted value) at `y`.
    pub fn goal_values(&self, y: &[f64]) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = self
            .problem
            .goals
            .iter()
            .enumerate()
            .map(|(g, e)| {
                let s: f64 = self
                    .intervals
                    .iter()
                    .map(|iv| {
                        let mut v = [0.0];
                        self.kind(iv).goals[g].values(&self.local(&iv.vars, y), &mut v);
                        v[0]
                    })
                    .sum();
                (e.name.clone(), s * e.weight)
            })
            .collect();
        if let Some(ep) = &self.endpoints {
            let z = self.local(&ep.vars, y);
            for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                let mut v = [0.0];
                b.values(&z, &mut v);
                out.push((e.name.clone(), v[0] * e.weight));
            }
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            let s: f64 = set
                .blocks
                .iter()
                .zip(&set.vars)
                .map(|(b, vars)| {
                    let mut v = [0.0];
                    b.values(&self.local(vars, y), &mut v);
                    v[0]
                })
                .sum();
            out.push((e.name.clone(), s * e.weight));
        }
        out
    }

    fn hessian_impl(
        &self,
        y: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: Option<f64>,
        v: &mut [f64],
    ) -> Result<(), EvalError> {
        v.fill(0.0);
        let psd = margin.is_some();
        // the scaled local Hessian of one block: `blocks` adds its terms into `local`
        let block = |vars: &[usize], blocks: &LocalHessianSum<'_>, pattern: &Pattern| {
            let nl = vars.len();
            let mut local = vec![0.0; nl * nl];
            let mut tmp = vec![0.0; nl * nl];
            let z = self.local(vars, y);
            blocks(&z, &mut local, &mut tmp);
            for i in 0..nl {
                for j in 0..nl {
                    local[i * nl + j] *= self.scale[vars[i]] * self.scale[vars[j]];
                }
            }
            // each block's Hessian is PSD already (clipped element by element or as a
            // whole); a margin on the diagonal, in scaled variables, makes it definite
            if let Some(margin) = margin {
                for (i, j) in pattern.entries() {
                    if i == j {
                        local[i * nl + i] += margin;
                    }
                }
            }
            local
        };
        let hess_of = |ev: &Arc<dyn Evaluator>, pattern: &Pattern, z: &[f64], w: &[f64], out: &mut [f64]| {
            if psd {
                ev.hessian_psd_with_pattern(z, w, 0.0, pattern, out)
            } else {
                ev.hessian_with_pattern(z, w, pattern, out)
            }
        };
        let locals = self.per_interval(|iv| {
            let kb = self.kind(iv);
            let sum = |z: &[f64], local: &mut [f64], tmp: &mut [f64]| {
                let nc = kb.constraints.len();
                for (c, ev) in kb.constraints.iter().enumerate() {
                    let w: Vec<f64> =
                        (0..ev.n_out()).map(|r| lambda[iv.rows0[c] + r] / self.block_row_scale[c][r]).collect();
                    hess_of(ev, &kb.block_hess_patterns[c], z, &w, tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
                for (g, ev) in kb.goals.iter().enumerate() {
                    hess_of(ev, &kb.block_hess_patterns[nc + g], z, &[sigma * self.problem.goals[g].weight], tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
            };
            block(&iv.vars, &sum, &kb.hess_pattern)
        });
        for (iv, local) in self.intervals.iter().zip(&locals) {
            iv.hess_map.add(local, 1.0, v);
        }
        if let Some(ep) = &self.endpoints {
            let sum = |z: &[f64], local: &mut [f64], tmp: &mut [f64]| {
                for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                    // the blocks' combined pattern contains each block's
                    hess_of(b, &ep.hess_pattern, z, &[sigma * e.weight], tmp);
                    local.iter_mut().zip(tmp.iter()).for_each(|(a, b)| *a += b);
                }
            };
            let local = block(&ep.vars, &sum, &ep.hess_pattern);
            ep.hess_map.add(&local, 1.0, v);
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            for ((b, vars), map) in set.blocks.iter().zip(&set.vars).zip(&set.hess_maps) {
                let sum = |z: &[f64], local: &mut [f64], _tmp: &mut [f64]| {
                    hess_of(b, &set.hess_pattern, z, &[sigma * e.weight], local)
                };
                map.add(&block(vars, &sum, &set.hess_pattern), 1.0, v);
            }
        }
        solvers::nlp::finite("hessian", v)
    }
}

/// Adds a block's weighted local Hessians into `local` (dense n×n) using `tmp` as scratch.
type LocalHessianSum<'a> = dyn Fn(&[f64], &mut [f64], &mut [f64]) + 'a;

impl<M: Model> Nlp for Transcription<M> {
    fn n(&self) -> usize {
        self.scale.len()
    }
    fn m(&self) -> usize {
        self.g_lower.len()
    }
    fn bounds(&self) -> NlpBounds<'_> {
        NlpBounds { x_lower: &self.y_lower, x_upper: &self.y_upper, g_lower: &self.g_lower, g_upper: &self.g_upper }
    }
    fn jacobian_pattern(&self) -> &Pattern {
        &self.jac
    }
    fn hessian_pattern(&self) -> &Pattern {
        &self.hess
    }
    fn objective(&self, y: &[f64]) -> Result<f64, EvalError> {
        let f: f64 = self.goal_values(y).iter().map(|(_, v)| v).sum();
        if f.is_finite() {
            Ok(f)
        } else {
            Err(EvalError(format!("objective = {f}")))
        }
    }
    fn gradient(&self, y: &[f64], grad: &mut [f64]) -> Result<(), EvalError> {
        grad.fill(0.0);
        let add = |vars: &[usize], ev: &Arc<dyn Evaluator>, w: f64, grad: &mut [f64]| {
            let z = self.local(vars, y);
            let mut j = vec![0.0; z.len()];
            let mut v = [0.0];
            ev.jacobian(&z, &mut v, &mut j);
            for (k, &var) in vars.iter().enumerate() {
                grad[var] += w * j[k] * self.scale[var];
            }
        };
        for iv in &self.intervals {
            for (g, ev) in self.kind(iv).goals.iter().enumerate() {
                add(&iv.vars, ev, self.problem.goals[g].weight, grad);
            }
        }
        if let Some(ep) = &self.endpoints {
            for (b, e) in ep.blocks.iter().zip(&self.problem.endpoints) {
                add(&ep.vars, b, e.weight, grad);
            }
        }
        for (set, e) in self.node_goals.iter().zip(&self.problem.node_goals) {
            for (b, vars) in set.blocks.iter().zip(&set.vars) {
                add(vars, b, e.weight, grad);
            }
        }
        solvers::nlp::finite("gradient", grad)
    }
    fn constraints(&self, y: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        for iv in &self.intervals {
            let z = self.local(&iv.vars, y);
            for (k, ev) in self.kind(iv).constraints.iter().enumerate() {
                let out = &mut c[iv.rows0[k]..iv.rows0[k] + ev.n_out()];
                ev.values(&z, out);
                out.iter_mut().zip(&self.block_row_scale[k]).for_each(|(v, s)| *v /= s);
            }
        }
        solvers::nlp::finite("constraint", c)
    }
    fn jacobian_values(&self, y: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        v.fill(0.0);
        let blocks = self.per_interval(|iv| {
            let z = self.local(&iv.vars, y);
            let kind = self.kind(iv);
            kind.constraints
                .iter()
                .zip(&kind.jac_patterns)
                .map(|(ev, pattern)| {
                    let mut local = vec![0.0; ev.n_out() * z.len()];
                    let mut res = vec![0.0; ev.n_out()];
                    ev.jacobian_with_pattern(&z, &mut res, pattern, &mut local);
                    local
                })
                .collect::<Vec<_>>()
        });
        for (iv, locals) in self.intervals.iter().zip(&blocks) {
            for (local, (map, factor)) in locals.iter().zip(&iv.jac_maps) {
                for ((&l, &g), &f) in map.local.iter().zip(&map.global).zip(factor) {
                    v[g] += local[l] * f;
                }
            }
        }
        solvers::nlp::finite("jacobian", v)
    }
    fn hessian_values(&self, y: &[f64], sigma: f64, lambda: &[f64], v: &mut [f64]) -> Result<(), EvalError> {
        self.hessian_impl(y, sigma, lambda, None, v)
    }
    fn convex_hessian_values(
        &self,
        y: &[f64],
        sigma: f64,
        lambda: &[f64],
        margin: f64,
        v: &mut [f64],
    ) -> Option<Result<(), EvalError>> {
        if self.problem.convexify_blocks {
            Some(self.hessian_impl(y, sigma, lambda, Some(margin), v))
        } else {
            None
        }
    }
}
