//! Packing node values, initial guesses, and a solution moved onto another mesh.

use super::ProblemError;
use crate::mesh::Boundary;
use crate::trajectory::Trajectory;
use ad::detect;
use models::Model;
use solvers::Nlp;

use super::structure::*;

impl<M: Model> Transcription<M> {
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
}
