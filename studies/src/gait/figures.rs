//! The study's figures: joint angles, moments, forces and muscles against measured data; stick figures.

use super::cycle::{aligned_to_heel_strike, cycle_period, paper_sign, read_trajectory, stance_spans};
use super::records::{start_label, StartRecord};
use super::report::shown;
use super::study_config::GaitStudyConfig;
use crate::batch::write_atomic;
use crate::error::StudyError;
use crate::gait_problem::GaitObjective;
use crate::gait_problem::{DataTable, DORSCHKY_WALKING_CSV, WINTER_WALKING_CSV};
use crate::plot::{Band, Bar, Figure, LegendEntry, Panel, Series};
use models::gait2d::{Gait2d, Gait2dParams};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Mean ± SD of a data column over the cycle in percent, times `scale` (none if the table
/// lacks it).
fn data_band(table: &DataTable, mean_col: &str, scale: f64) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let f = table.column("fraction").ok()?;
    let m = table.column(mean_col).ok()?;
    let sd = table.column(&mean_col.replace("_mean_", "_sd_")).ok()?;
    let x = f.iter().map(|v| 100.0 * v).collect();
    let lo = m.iter().zip(sd).map(|(m, s)| scale * (m - s)).collect();
    let hi = m.iter().zip(sd).map(|(m, s)| scale * (m + s)).collect();
    Some((x, lo, hi))
}

/// A muscle's name as a reader writes it: "tibialis_anterior_r" → "tibialis anterior".
fn readable_muscle(name: &str) -> String {
    name.trim_end_matches("_r").trim_end_matches("_l").replace('_', " ")
}

/// The unit a quantity of the kinematics and kinetics figure is plotted in.
#[derive(Clone, Copy)]
enum Unit {
    /// Solutions and data in rad.
    Degrees,
    /// Solutions and data in N m.
    NewtonMetres,
    /// Solutions in N, data in body weights.
    BodyWeights,
}

impl Unit {
    /// The factor from a solution's column to the unit, for a body weight `bw` [N].
    fn of_solution(self, bw: f64) -> f64 {
        match self {
            Self::Degrees => 180.0 / std::f64::consts::PI,
            Self::NewtonMetres => 1.0,
            Self::BodyWeights => 1.0 / bw,
        }
    }
    /// The factor from a data file's column to the unit.
    fn of_data(self) -> f64 {
        match self {
            Self::BodyWeights => 1.0,
            other => other.of_solution(1.0),
        }
    }
}

/// One panel of the kinematics and kinetics figure: title, simulated column, data table
/// (Winter's or Dorschky's) and column, the plotted unit, the y-axis label.
struct Quantity {
    title: &'static str,
    column: &'static str,
    dorschky: bool,
    data_column: &'static str,
    unit: Unit,
    axis: &'static str,
}

/// The paper's Figure 6 in its layout by rows: angles and the horizontal force, then moments
/// and the vertical force.
const FIGURE_6: [Quantity; 8] = [
    Quantity {
        title: "hip angle",
        column: "hip_r",
        dorschky: false,
        data_column: "hip_flexion_r_angle_mean_rad",
        unit: Unit::Degrees,
        axis: "flexion (+) [deg]",
    },
    Quantity {
        title: "knee angle",
        column: "knee_r",
        dorschky: false,
        data_column: "knee_angle_r_angle_mean_rad",
        unit: Unit::Degrees,
        axis: "flexion (+) [deg]",
    },
    Quantity {
        title: "ankle angle",
        column: "ankle_r",
        dorschky: false,
        data_column: "ankle_angle_r_angle_mean_rad",
        unit: Unit::Degrees,
        axis: "dorsiflexion (+) [deg]",
    },
    Quantity {
        title: "horizontal ground reaction force",
        column: "grf_x_r_N",
        dorschky: false,
        data_column: "GRF_x_r_GRF_mean_BW",
        unit: Unit::BodyWeights,
        axis: "forward (+) [body weights]",
    },
    Quantity {
        title: "hip moment",
        column: "moment_hip_r_Nm",
        dorschky: true,
        data_column: "hip_flexion_r_moment_mean_Nm",
        unit: Unit::NewtonMetres,
        axis: "extension (+) [N m]",
    },
    Quantity {
        title: "knee moment",
        column: "moment_knee_r_Nm",
        dorschky: true,
        data_column: "knee_angle_r_moment_mean_Nm",
        unit: Unit::NewtonMetres,
        axis: "extension (+) [N m]",
    },
    Quantity {
        title: "ankle moment",
        column: "moment_ankle_r_Nm",
        dorschky: true,
        data_column: "ankle_angle_r_moment_mean_Nm",
        unit: Unit::NewtonMetres,
        axis: "plantarflexion (+) [N m]",
    },
    Quantity {
        title: "vertical ground reaction force",
        column: "grf_y_r_N",
        dorschky: false,
        data_column: "GRF_y_r_GRF_mean_BW",
        unit: Unit::BodyWeights,
        axis: "upward (+) [body weights]",
    },
];

/// A shown solution: its label, colour and cycle from the right heel strike.
struct Shown {
    objective: GaitObjective,
    label: String,
    color: &'static str,
    cycle: transcription::Trajectory,
    stance: Vec<(f64, f64)>,
}

impl Shown {
    fn percent(&self) -> Vec<f64> {
        let period = cycle_period(&self.cycle);
        self.cycle.time.iter().map(|x| 100.0 * x / period).collect()
    }
    fn column(&self, name: &str) -> Option<Vec<f64>> {
        self.cycle.column(name).map(|c| self.cycle.column_values(c))
    }
    /// Its stance phases as bars in lane `lane`.
    fn bars(&self, lane: usize) -> Vec<Bar> {
        self.stance.iter().map(|&(from, to)| Bar { from, to, color: self.color.into(), lane }).collect()
    }
    /// "stance, effort: 0–57 %".
    fn stance_label(&self) -> String {
        let spans: Vec<String> = self.stance.iter().map(|(a, b)| format!("{a:.0}–{b:.0} %")).collect();
        format!(
            "right stance, {}: {}",
            self.objective.as_str(),
            if spans.is_empty() { "none".into() } else { spans.join(", ") }
        )
    }
}

/// The legend both gait figures share: each solution, its stance phase.
fn solutions_legend(shown: &[Shown]) -> Vec<LegendEntry> {
    shown
        .iter()
        .map(|s| LegendEntry::line(s.label.clone(), s.color, false))
        .chain(shown.iter().map(|s| LegendEntry::bar(s.stance_label(), s.color)))
        .collect()
}

/// The paper's Figure 6 for the shown start of each objective (each cycle from its right
/// heel strike, [`aligned_to_heel_strike`]), the muscles' forces and activations, and stick
/// figures of each.
pub(super) fn figures(
    cfg: &GaitStudyConfig,
    params: &Gait2dParams,
    records: &[StartRecord],
) -> Result<Vec<PathBuf>, StudyError> {
    let mut files = Vec::new();
    let bw = params.body.1 * params.gravity;
    let picked: Vec<(GaitObjective, &StartRecord, bool, transcription::Trajectory)> = cfg
        .objectives
        .iter()
        .filter_map(|&o| shown(records, o).and_then(|(r, ok)| read_trajectory(cfg, r).map(|t| (o, r, ok, t))))
        .collect();
    if picked.is_empty() {
        return Ok(files);
    }
    let label = |o: GaitObjective, r: &StartRecord, ok: bool| {
        format!("{} ({}{})", o.as_str(), start_label(r.seed), if ok { "" } else { ", NOT converged" })
    };
    let shown: Vec<Shown> = picked
        .iter()
        .enumerate()
        .map(|(k, (o, r, ok, t))| {
            let cycle = aligned_to_heel_strike(t, &cfg.plausibility, bw);
            let stance = stance_spans(&cycle, &cfg.plausibility, bw);
            Shown { objective: *o, label: label(*o, r, *ok), color: crate::plot::PALETTE[k % 2], cycle, stance }
        })
        .collect();
    let winter = DataTable::parse(WINTER_WALKING_CSV, "winter_normal_walking.csv").ok();
    let dorschky = DataTable::parse(DORSCHKY_WALKING_CSV, "dorschky2019_P01_walking.csv").ok();
    let mut fig = Figure::new("Predicted gait of the right leg against measured walking", 4);
    for q in &FIGURE_6 {
        let sign = paper_sign(q.column);
        let mut p = Panel::new(q.title, "gait cycle from right heel strike [%]", q.axis);
        let table = if q.dorschky { &dorschky } else { &winter };
        if let Some((x, lo, hi)) = table.as_ref().and_then(|t| data_band(t, q.data_column, sign * q.unit.of_data())) {
            // a negative sign swaps the band's edges, which the drawing does not mind
            p = p.band(Band { label: MEASURED.into(), x, lower: lo, upper: hi });
        }
        let factor = sign * q.unit.of_solution(bw);
        for (k, s) in shown.iter().enumerate() {
            if let Some(v) = s.column(q.column) {
                p = p
                    .line(Series::new(&s.label, s.percent(), v.iter().map(|x| x * factor).collect(), k).color(s.color));
            }
            p.bars.extend(s.bars(shown.len() - 1 - k));
        }
        fig = fig.panel(p);
    }
    let mut legend = vec![LegendEntry::band(MEASURED)];
    legend.extend(solutions_legend(&shown));
    let fig = fig.shared_legend(legend).caption(
        "Measured: angles and ground reaction forces Winter's normal walking, moments Dorschky et al. (2019), participant P01. \
         Signs as in the paper: flexion and dorsiflexion angles, extension and plantarflexion moments positive.",
    );
    files.extend(fig.save(&cfg.output.join("gait_kinematics_kinetics.svg"))?);
    // forces and activations of the 8 right-leg muscles, a muscle's two panels side by side
    let mut fig = Figure::new("Right-leg muscle forces and activations", 4);
    for m in params.muscles.iter().take(8) {
        let muscle = readable_muscle(&m.hill.name);
        for (column, title, axis) in [
            (format!("force_{}_N", m.hill.name), format!("{muscle}: force"), "force [N]"),
            (format!("a_{}", m.hill.name), format!("{muscle}: activation"), "activation [0–1]"),
        ] {
            let mut p = Panel::new(title, "gait cycle from right heel strike [%]", axis);
            for (k, s) in shown.iter().enumerate() {
                if let Some(v) = s.column(&column) {
                    p = p.line(Series::new(&s.label, s.percent(), v, k).color(s.color));
                }
                p.bars.extend(s.bars(shown.len() - 1 - k));
            }
            fig = fig.panel(p);
        }
    }
    let fig = fig.shared_legend(solutions_legend(&shown));
    files.extend(fig.save(&cfg.output.join("gait_muscles.svg"))?);
    let model = Gait2d::new(params.clone());
    for ((o, _, _, t), s) in picked.iter().zip(&shown) {
        let path = cfg.output.join(format!("stick_{}.svg", o.as_str()));
        write_atomic(&path, stick_animation(&model, t, &s.label).as_bytes())?;
        files.push(path);
        let strip = stick_strip(&model, &s.cycle, &s.label);
        files.extend(crate::render::write_svg_and_png(
            &cfg.output.join(format!("stick_strip_{}.svg", o.as_str())),
            &strip,
        )?);
    }
    Ok(files)
}

/// The measured data's legend label.
const MEASURED: &str = "measured, mean ± SD";

/// Poses of a stick figure in points of [`Gait2d::stick_points`] at every row of `t`.
fn stick_frames(model: &Gait2d, t: &transcription::Trajectory) -> Vec<Vec<[f64; 2]>> {
    let q_cols: Vec<Option<usize>> =
        ["trunk_x", "trunk_y", "trunk_angle", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
            .iter()
            .map(|n| t.column(n))
            .collect();
    t.values
        .iter()
        .map(|row| {
            let q: Vec<f64> = q_cols.iter().map(|c| c.map_or(0.0, |c| row[c])).collect();
            model.stick_points(&q)
        })
        .collect()
}

/// The stick figure's segments: trunk, right leg (green), left leg (orange; colours apart
/// from the objectives' blue and red in the other figures), as chains of
/// [`Gait2d::stick_points`] indices (0 trunk COM, 1 hip, 2 knee r, 3 ankle r, 4 heel r, 5
/// toe r, 6 knee l, 7 ankle l, 8 heel l, 9 toe l, 10 shoulder).
const STICK_CHAINS: [(&[usize], &str); 3] =
    [(&[10, 1], "#333"), (&[1, 2, 3, 4, 5, 3], RIGHT_LEG), (&[1, 6, 7, 8, 9, 7], LEFT_LEG)];

/// Colour of the right leg in stick figures.
const RIGHT_LEG: &str = "#009e73";
/// Colour of the left leg in stick figures.
const LEFT_LEG: &str = "#e69f00";

/// One pose as SVG polylines, `map` taking model coordinates \[m\] to the page.
fn stick_polylines(out: &mut String, pose: &[[f64; 2]], map: &dyn Fn(&[f64; 2]) -> (f64, f64)) {
    for (chain, color) in STICK_CHAINS {
        let pts: Vec<String> = chain.iter().map(|&i| map(&pose[i])).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = write!(
            out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"4\" stroke-linejoin=\"round\"/>",
            pts.join(" ")
        );
    }
}

/// A static strip of stick figures over one cycle (from the right heel strike when `t` is
/// aligned), each pose moved back by its hip's forward travel and set at even spacing, so
/// that the poses do not overlap: what the animation shows, on one page and in a PNG.
pub fn stick_strip(model: &Gait2d, t: &transcription::Trajectory, title: &str) -> String {
    const POSES: usize = 10;
    let frames = stick_frames(model, t);
    let n = frames.len();
    let period = cycle_period(t);
    // 150 px per metre; poses 0.9 m apart (a leg reaches ~0.45 m either side of the hip);
    // the height from the highest point of any pose, 30 px of ground and labels below it
    // and 44 px of title above
    let (s, spacing) = (150.0, 0.9);
    let top = frames.iter().flatten().map(|p| p[1]).fold(1.0_f64, f64::max);
    let h = (top * s + 30.0 + 44.0).ceil();
    let w = POSES as f64 * spacing * s + 40.0;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h}\" viewBox=\"0 0 {w:.0} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"20\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">{title}: one gait cycle ({period:.2} s) from the right heel strike, every {:.0} % (right leg green, left leg orange)</text>\n<line x1=\"0\" y1=\"{}\" x2=\"{w:.0}\" y2=\"{}\" stroke=\"#555\" stroke-width=\"2\"/>\n",
        100.0 / POSES as f64,
        h - 30.0,
        h - 30.0
    );
    if n == 0 {
        out.push_str("</svg>\n");
        return out;
    }
    for j in 0..POSES {
        let k = (j * n) / POSES;
        let f = &frames[k];
        let ox = 20.0 + (j as f64 + 0.5) * spacing * s - f[1][0] * s;
        let map = |p: &[f64; 2]| (ox + p[0] * s, h - 30.0 - p[1] * s);
        stick_polylines(&mut out, f, &map);
        let _ = writeln!(
            out,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"12\">{:.0} %</text>",
            ox + f[1][0] * s,
            h - 10.0,
            100.0 * t.time[k] / period
        );
    }
    out.push_str("</svg>\n");
    out
}

/// An animated SVG stick figure (SMIL, loops over the cycle; opens in any browser).
pub fn stick_animation(model: &Gait2d, t: &transcription::Trajectory, title: &str) -> String {
    let frames = stick_frames(model, t);
    let n = frames.len().max(1);
    let period = cycle_period(t);
    let (xmin, xmax) =
        frames.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (w, h, s): (f64, f64, f64) = (900.0, 420.0, 220.0);
    let ox = 40.0 - xmin * s;
    let map = |p: &[f64; 2]| (ox + p[0] * s, h - 40.0 - p[1] * s);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{h}\" viewBox=\"0 0 {} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"20\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">{title}: one gait cycle, {period:.2} s, looping (right leg green, left leg orange)</text>\n<line x1=\"0\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#555\" stroke-width=\"2\"/>\n",
        w.max(ox + xmax * s + 40.0),
        w.max(ox + xmax * s + 40.0),
        h - 40.0,
        w.max(ox + xmax * s + 40.0),
        h - 40.0
    );
    for (k, f) in frames.iter().enumerate() {
        let values: Vec<&str> = (0..n).map(|j| if j == k { "visible" } else { "hidden" }).collect();
        let _ = write!(out, "<g visibility=\"{}\">", if k == 0 { "visible" } else { "hidden" });
        stick_polylines(&mut out, f, &map);
        let _ = writeln!(
            out,
            "<animate attributeName=\"visibility\" values=\"{}\" dur=\"{period:.3}s\" calcMode=\"discrete\" repeatCount=\"indefinite\"/></g>",
            values.join(";")
        );
    }
    out.push_str("</svg>\n");
    out
}
