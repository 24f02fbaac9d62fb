//! The transcribed NLP's structure: variables, rows, blocks and patterns, built once.

use super::ProblemError;
use crate::blocks::{DynamicsBlock, IntervalMap};
use crate::mesh::{Boundary, StateMap};
use ad::assembly::{self, ScatterMap};
use ad::{detect, Composed, Evaluator, Pattern};
use models::Model;
use std::sync::Arc;

use super::builder::*;

/// One mesh interval and the blocks evaluated on it.
pub(super) struct Interval {
    /// Global indices of the local variables [x_a, u_a, x_b, u_b, (T)].
    pub(super) vars: Vec<usize>,
    pub(super) wrap: bool,
    /// First row of each constraint block (dynamics, then each path constraint).
    pub(super) rows0: Vec<usize>,
    /// Per constraint block: map of its Jacobian and the scale factor per entry.
    pub(super) jac_maps: Vec<(ScatterMap, Vec<f64>)>,
    pub(super) hess_map: ScatterMap,
}

/// The blocks of one interval kind (inner or closing).
pub(super) struct KindBlocks {
    /// Dynamics first, then the path constraints.
    pub(super) constraints: Vec<Arc<dyn Evaluator>>,
    pub(super) goals: Vec<Arc<dyn Evaluator>>,
    pub(super) jac_patterns: Vec<Pattern>,
    /// Structural Hessian pattern of each constraint block, then of each goal block: a
    /// dense block skips the chunks of its Hessian these prove zero.
    pub(super) block_hess_patterns: Vec<Pattern>,
    /// Upper pattern of the combined Hessian (structural or dense over active inputs).
    pub(super) hess_pattern: Pattern,
}

/// The endpoint goals on [x_0, u_0, x_last, u_last, (T)].
pub(super) struct Endpoints {
    pub(super) vars: Vec<usize>,
    pub(super) blocks: Vec<Arc<dyn Evaluator>>,
    pub(super) hess_pattern: Pattern,
    pub(super) hess_map: ScatterMap,
}

/// A transcribed problem: implements [`solvers::Nlp`] in scaled variables y = x / scale.
pub struct Transcription<M: Model> {
    pub(super) problem: OcpProblem<M>,
    pub(super) nx: usize,
    pub(super) nu: usize,
    pub(super) h: f64,
    pub(super) scale: Vec<f64>,
    pub(super) y_lower: Vec<f64>,
    pub(super) y_upper: Vec<f64>,
    pub(super) g_lower: Vec<f64>,
    pub(super) g_upper: Vec<f64>,
    /// Scale of each constraint row of a block (dynamics: residual scales; paths: 1).
    pub(super) block_row_scale: Vec<Vec<f64>>,
    /// Index of the duration variable when free.
    pub(super) t_index: Option<usize>,
    pub(super) inner: KindBlocks,
    pub(super) closing: Option<KindBlocks>,
    pub(super) endpoints: Option<Endpoints>,
    pub(super) node_goals: Vec<NodeGoalSet>,
    pub(super) intervals: Vec<Interval>,
    pub(super) jac: Pattern,
    pub(super) hess: Pattern,
    /// Evaluate the intervals' Jacobians and Hessians on rayon's thread pool.
    pub(super) parallel: bool,
}

pub(super) fn finite_box(lo: f64, hi: f64) -> (f64, f64) {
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
    pub(super) fn new(p: OcpProblem<M>) -> Result<Self, ProblemError> {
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
    pub(super) fn per_interval<T: Send>(&self, f: impl Fn(&Interval) -> T + Sync + Send) -> Vec<T> {
        if self.parallel {
            use rayon::prelude::*;
            self.intervals.par_iter().map(f).collect()
        } else {
            self.intervals.iter().map(f).collect()
        }
    }

    pub(super) fn kind(&self, iv: &Interval) -> &KindBlocks {
        if iv.wrap {
            self.closing.as_ref().expect("closing blocks")
        } else {
            &self.inner
        }
    }

    /// Unscaled local variables of a block.
    pub(super) fn local(&self, vars: &[usize], y: &[f64]) -> Vec<f64> {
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
}

impl<M: Model> OcpProblem<M> {
    /// Validate and transcribe.
    ///
    /// # Errors
    /// [`ProblemError::Invalid`] for fewer than two nodes, a non-positive duration,
    /// crossed bounds, a layout whose sizes disagree, or a periodic map of the wrong size.
    pub fn transcribe(self) -> Result<Transcription<M>, ProblemError> {
        Transcription::new(self)
    }
}
