//! The reaching figure (the paper's Figures 4 and 5): the solutions on the main mesh over
//! time.

use super::solution::ReachingSolution;
use crate::error::StudyError;
use crate::plot::{Figure, LegendEntry, Panel, Series, PALETTE};
use std::path::{Path, PathBuf};

/// One panel: title, column, factor to the plotted unit, y-axis label.
const PANELS: [(&str, &str, f64, &str); 7] = [
    ("angle", "theta", DEG, "angle [deg]"),
    ("angular velocity", "omega", DEG, "angular velocity [deg/s]"),
    ("flexor: stimulation (dashed) and activation", "a_flexor", 1.0, "stimulation, activation [0–1]"),
    ("extensor: stimulation (dashed) and activation", "a_extensor", 1.0, "stimulation, activation [0–1]"),
    ("flexor force", "F_flexor_N", 1.0, "force [N]"),
    ("extensor force", "F_extensor_N", 1.0, "force [N]"),
    ("metabolic rate (CONT18)", "Edot_total_CONT18_W_per_kg", 1.0, "rate [W per kg of arm]"),
];

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// `∫ y dt` from the first node, by the trapezoidal rule.
fn running_integral(t: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(y.len());
    let mut sum = 0.0;
    for k in 0..y.len() {
        if k > 0 {
            sum += 0.5 * (y[k] + y[k - 1]) * (t[k] - t[k - 1]);
        }
        out.push(sum);
    }
    out
}

/// The figure of the solutions on `nodes` nodes, written as `reaching.svg` and `.png` in
/// `output`: angle, angular velocity, each muscle's stimulation and activation, forces,
/// metabolic rate and the energy spent since the start.
///
/// # Errors
/// A solution's trajectory without a column the figure needs, or an I/O error.
pub fn figures(output: &Path, nodes: usize, sols: &[ReachingSolution]) -> Result<Vec<PathBuf>, StudyError> {
    let main: Vec<&ReachingSolution> = sols.iter().filter(|s| s.nodes == nodes).collect();
    let mut fig = Figure::new("Reaching: minimum effort against minimum metabolic rate", 2);
    let column = |s: &ReachingSolution, c: &str| {
        let t = &s.trajectory;
        t.column(c)
            .map(|i| t.column_values(i))
            .ok_or_else(|| StudyError::data(&s.name, None, Some(c), "missing column"))
    };
    for (title, col, factor, unit) in PANELS {
        let mut p = Panel::new(title, "time [s]", unit);
        for (k, s) in main.iter().enumerate() {
            let v: Vec<f64> = column(s, col)?.iter().map(|x| x * factor).collect();
            p = p.line(Series::new(&s.name, s.trajectory.time.clone(), v, k));
            if col.starts_with("a_") {
                let u = column(s, &col.replacen("a_", "u_", 1))?;
                p = p.line(Series::new(format!("{} (u)", s.name), s.trajectory.time.clone(), u, k).dashed());
            }
        }
        fig = fig.panel(p);
    }
    let mut energy = Panel::new("metabolic energy since the start (CONT18)", "time [s]", "energy [J per kg of arm]");
    for (k, s) in main.iter().enumerate() {
        let rate = column(s, "Edot_total_CONT18_W_per_kg")?;
        energy = energy.line(Series::new(
            &s.name,
            s.trajectory.time.clone(),
            running_integral(&s.trajectory.time, &rate),
            k,
        ));
    }
    fig = fig.panel(energy);
    let mut legend: Vec<LegendEntry> =
        main.iter().enumerate().map(|(k, s)| LegendEntry::line(s.name.clone(), PALETTE[k], false)).collect();
    legend.push(LegendEntry::line("stimulation u (dashed; solid: activation a)", "#555555", true));
    let fig = fig.shared_legend(legend).caption(format!(
        "The arm ({} kg, forearm and hand) moves from 0 to 90° and back in 5 s; rates and energy per kg of arm.",
        models::arm::TwoMuscleArm::paper().mass
    ));
    fig.save(&output.join("reaching.svg"))
}

#[cfg(test)]
mod tests {
    use super::running_integral;

    #[test]
    fn the_running_integral_is_trapezoidal() {
        let t = [0.0, 1.0, 3.0];
        assert_eq!(running_integral(&t, &[2.0, 4.0, 0.0]), [0.0, 3.0, 7.0]);
    }
}
