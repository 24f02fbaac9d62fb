//! The problem builder: model, mesh, goals, path and endpoint constraints, bounds.

use super::ProblemError;
use crate::blocks::{
    regularization_elements, Convex, EndpointBlock, EndpointGoal, Goal, GoalBlock, IntervalMap, NodeGoal,
    NodeGoalBlock, PathBlock, PathConstraint, RegularizationBlock,
};
use crate::mesh::{Boundary, Scheme};
use ad::assembly::ScatterMap;
use ad::{detect, Composed, Evaluator, Pattern};
use models::Model;
use std::sync::Arc;

/// A block and its Hessian patterns: exact, and that of its PSD version
/// ([`Evaluator::hessian_psd`]).
pub(super) type BuiltBlock = (Arc<dyn Evaluator>, Pattern, Pattern);

/// Builds a goal's block for an interval kind and detects its Hessian patterns (with the
/// concrete type, so structural zeros are found exactly).
pub(super) type BlockFactory<M> = Box<dyn Fn(Arc<M>, IntervalMap, &[Vec<f64>]) -> BuiltBlock + Send + Sync>;

pub(super) struct GoalEntry<M> {
    pub(super) name: String,
    pub(super) weight: f64,
    pub(super) factory: BlockFactory<M>,
}

/// Builds a path constraint's block and detects its Jacobian and Hessian patterns.
pub(super) type PathFactory<M> =
    Box<dyn Fn(Arc<M>, IntervalMap, &[Vec<f64>]) -> (Arc<dyn Evaluator>, Pattern, Pattern) + Send + Sync>;

pub(super) struct PathEntry<M> {
    pub(super) name: String,
    pub(super) bounds: Vec<(f64, f64)>,
    pub(super) factory: PathFactory<M>,
}

/// Builds an endpoint goal's block (inputs, duration fixed or free) and detects its Hessian pattern.
pub(super) type EndpointFactory<M> =
    Box<dyn Fn(Arc<M>, Option<f64>, &[Vec<f64>]) -> (Arc<dyn Evaluator>, Pattern) + Send + Sync>;

pub(super) struct EndpointEntry<M> {
    pub(super) name: String,
    pub(super) weight: f64,
    pub(super) factory: EndpointFactory<M>,
}

/// What a node goal's factory needs: the mesh size, the layout and probe points.
pub(super) struct NodeGoalSetup<'a> {
    pub(super) nodes: usize,
    pub(super) nx: usize,
    /// Midpoint of each node variable's box (the value of variables a goal ignores).
    pub(super) fill: Arc<Vec<f64>>,
    /// Probe points within the boxes of one node's variables.
    pub(super) probes: &'a [Vec<f64>],
}

/// A node goal built for every node: one block per node on the detected inputs, and the
/// Hessian pattern over those inputs (the same at every node).
pub(super) struct NodeGoalBuilt {
    pub(super) blocks: Vec<Arc<dyn Evaluator>>,
    pub(super) inputs: Vec<usize>,
    pub(super) hess_pattern: Pattern,
}

pub(super) type NodeGoalFactory<M> = Box<dyn Fn(Arc<M>, &NodeGoalSetup<'_>) -> NodeGoalBuilt + Send + Sync>;

pub(super) struct NodeGoalEntry<M> {
    pub(super) name: String,
    pub(super) weight: f64,
    pub(super) factory: NodeGoalFactory<M>,
}

/// A node goal in the transcription: per node its block and global variables.
pub(super) struct NodeGoalSet {
    pub(super) blocks: Vec<Arc<dyn Evaluator>>,
    pub(super) vars: Vec<Vec<usize>>,
    pub(super) hess_pattern: Pattern,
    pub(super) hess_maps: Vec<ScatterMap>,
}

/// An optimal control problem on a fixed-duration uniform mesh.
pub struct OcpProblem<M: Model> {
    pub(super) model: Arc<M>,
    pub(super) nodes: usize,
    pub(super) duration: f64,
    pub(super) scheme: Scheme,
    pub(super) boundary: Boundary,
    pub(super) goals: Vec<GoalEntry<M>>,
    pub(super) paths: Vec<PathEntry<M>>,
    pub(super) endpoints: Vec<EndpointEntry<M>>,
    pub(super) node_goals: Vec<NodeGoalEntry<M>>,
    pub(super) duration_bounds: Option<(f64, f64)>,
    pub(super) x_bounds: Vec<(f64, f64)>,
    pub(super) u_bounds: Vec<(f64, f64)>,
    pub(super) node_bounds: Vec<(usize, usize, f64, f64)>,
    pub(super) convexify_blocks: bool,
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
    pub(super) fn intervals(&self) -> usize {
        match self.boundary {
            Boundary::Open => self.nodes.saturating_sub(1),
            Boundary::Periodic(_) => self.nodes,
        }
    }
    /// Interval length h.
    pub fn step(&self) -> f64 {
        self.duration / self.intervals().max(1) as f64
    }
}
