//! The claims the paper's Results make about its Figure 6, measured on the lowest-objective
//! converged, plausible start of each objective of a gait study folder, against the
//! measured data the figure shows (Winter's angles and ground reaction forces, Dorschky et
//! al.'s joint moments). Prints a Markdown table: the quantity, its value for the effort
//! and the metabolic solution, the data's, the paper's claim and whether the solutions agree.
//!
//! ```sh
//! cargo run --release -p studies --example figure6_claims -- FOLDER [EFFORT_FOLDER]
//! ```
//!
//! FOLDER holds `starts/` (and `settings.json`) of a study with a metabolic objective; the
//! effort solution comes from EFFORT_FOLDER if given (a study of another energy model has
//! no effort starts of its own), else from FOLDER.
//!
//! Sign convention, the paper's: hip and knee flexion and ankle dorsiflexion angles
//! positive, extension and plantarflexion moments positive. gait2d measures the knee angle
//! positive in extension and every moment positive in the direction of its angle, so the
//! knee angle, the hip and ankle moments change sign. Every quantity is of the right leg,
//! over one cycle from its heel strike (stance from the vertical force above 5 % of body
//! weight).

use std::path::{Path, PathBuf};
use studies::batch::read_records;
use studies::gait::{aligned_to_heel_strike, paper_sign, StartRecord};
use studies::gait_problem::{DataTable, GaitObjective, PlausibilityLimits};

const WINTER: &str = include_str!("../../data/winter_normal_walking.csv");
const DORSCHKY: &str = include_str!("../../data/dorschky2019_P01_walking.csv");

/// One solution's cycle, in the paper's conventions.
struct Cycle {
    label: String,
    objective_value: f64,
    /// Cycle fraction of each node, 0 at heel strike.
    fraction: Vec<f64>,
    columns: std::collections::BTreeMap<String, Vec<f64>>,
    stance_fraction: f64,
    rates: std::collections::BTreeMap<String, f64>,
}

impl Cycle {
    fn col(&self, name: &str) -> &[f64] {
        self.columns.get(name).map_or(&[], |v| v.as_slice())
    }
    /// Values of `name` over the cycle fractions [from, to).
    fn window(&self, name: &str, from: f64, to: f64) -> Vec<f64> {
        self.fraction.iter().zip(self.col(name)).filter(|(f, _)| **f >= from && **f < to).map(|(_, v)| *v).collect()
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}
fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn best(dir: &Path, objective: GaitObjective) -> Result<StartRecord, String> {
    let (records, _) = read_records::<StartRecord>(&dir.join("starts"));
    records
        .into_iter()
        .map(|(_, r)| r)
        .filter(|r| r.objective == objective && r.converged() && r.plausibility.plausible)
        .min_by(|a, b| a.objective_value.total_cmp(&b.objective_value))
        .ok_or_else(|| format!("{}: no converged, plausible {} start", dir.display(), objective.as_str()))
}

fn cycle(dir: &Path, r: &StartRecord) -> Result<Cycle, String> {
    let path = studies::batch::path_inside(dir, &r.trajectory_csv)?;
    let t = transcription::Trajectory::read_csv(&path).map_err(|e| e.to_string())?;
    let params = models::gait2d::Gait2dParams::recommended();
    let bw = params.body.1 * params.gravity;
    let limits = PlausibilityLimits::default();
    let t = aligned_to_heel_strike(&t, &limits, bw);
    let n = t.time.len();
    let mut columns = std::collections::BTreeMap::new();
    for (k, name) in t.names.iter().enumerate() {
        let s = paper_sign(name);
        columns.insert(name.clone(), t.values.iter().map(|row| s * row[k]).collect::<Vec<f64>>());
    }
    let grf = columns.get("grf_y_r_N").cloned().unwrap_or_default();
    let stance = limits.stance(&grf, bw);
    Ok(Cycle {
        label: format!("{} seed {}", r.objective.as_str(), r.seed),
        objective_value: r.objective_value,
        fraction: (0..n).map(|k| k as f64 / n as f64).collect(),
        stance_fraction: stance.iter().filter(|s| **s).count() as f64 / n as f64,
        columns,
        rates: r.metabolic_rate_w_per_kg.clone(),
    })
}

/// The data's mean and SD of a column at the cycle fractions, in the paper's signs.
struct Normal {
    fraction: Vec<f64>,
    mean: std::collections::BTreeMap<&'static str, Vec<f64>>,
    sd: std::collections::BTreeMap<&'static str, Vec<f64>>,
}

fn normal() -> Result<Normal, String> {
    let w = DataTable::parse(WINTER, "winter_normal_walking.csv").map_err(|e| e.to_string())?;
    let d = DataTable::parse(DORSCHKY, "dorschky2019_P01_walking.csv").map_err(|e| e.to_string())?;
    let mut mean = std::collections::BTreeMap::new();
    let mut sd = std::collections::BTreeMap::new();
    let fraction = w.column("fraction").map_err(|e| e.to_string())?.to_vec();
    let deg = 180.0 / std::f64::consts::PI;
    // (our name, table, data column, factor): knee data are negative in flexion, like gait2d
    let cols: [(&'static str, &DataTable, &str, f64); 8] = [
        ("hip_r", &w, "hip_flexion_r_angle", deg),
        ("knee_r", &w, "knee_angle_r_angle", -deg),
        ("ankle_r", &w, "ankle_angle_r_angle", deg),
        ("grf_x_r", &w, "GRF_x_r_GRF", 1.0),
        ("grf_y_r", &w, "GRF_y_r_GRF", 1.0),
        ("moment_hip_r", &d, "hip_flexion_r_moment", -1.0),
        ("moment_knee_r", &d, "knee_angle_r_moment", 1.0),
        ("moment_ankle_r", &d, "ankle_angle_r_moment", -1.0),
    ];
    for (name, table, col, factor) in cols {
        let m = table.column(&format!("{col}_mean_{}", unit(col))).map_err(|e| e.to_string())?;
        let s = table.column(&format!("{col}_sd_{}", unit(col))).map_err(|e| e.to_string())?;
        let frac = table.column("fraction").map_err(|e| e.to_string())?;
        let at = |v: &[f64], f: f64| {
            let k = frac.iter().position(|x| *x >= f).unwrap_or(frac.len() - 1);
            v[k]
        };
        mean.insert(name, fraction.iter().map(|&f| factor * at(m, f)).collect());
        sd.insert(name, fraction.iter().map(|&f| factor.abs() * at(s, f)).collect());
    }
    Ok(Normal { fraction, mean, sd })
}

fn unit(col: &str) -> &'static str {
    if col.ends_with("angle") {
        "rad"
    } else if col.ends_with("moment") {
        "Nm"
    } else {
        "BW"
    }
}

impl Normal {
    fn window(&self, name: &str, from: f64, to: f64) -> Vec<f64> {
        self.fraction.iter().zip(&self.mean[name]).filter(|(f, _)| **f >= from && **f < to).map(|(_, v)| *v).collect()
    }
    /// (mean − SD, mean + SD) at the fraction where the mean of `name` is largest.
    fn at_peak(&self, name: &str) -> (f64, f64, f64) {
        let m = &self.mean[name];
        let k = (0..m.len()).max_by(|&i, &j| m[i].total_cmp(&m[j])).unwrap_or(0);
        (m[k], m[k] - self.sd[name][k], m[k] + self.sd[name][k])
    }
}

struct Row {
    claim: &'static str,
    quantity: String,
    effort: String,
    metabolic: String,
    normal: String,
    agrees: bool,
}

fn yes(b: bool) -> &'static str {
    if b {
        "agree"
    } else {
        "disagree"
    }
}

#[allow(clippy::too_many_lines)]
fn rows(e: &Cycle, m: &Cycle, n: &Normal, effort_rates: &[(u64, f64, f64)]) -> Vec<Row> {
    let bw = {
        let p = models::gait2d::Gait2dParams::recommended();
        p.body.1 * p.gravity
    };
    let f1 = |v: f64| format!("{v:.2}");
    let f0 = |v: f64| format!("{v:.0}");
    let mut out = Vec::new();
    // 1. ground reaction forces and stance
    let peak_y = |c: &Cycle| max(&c.window("grf_y_r_N", 0.0, 0.2)) / bw;
    let normal_y = max(&n.window("grf_y_r", 0.0, 0.2));
    out.push(Row {
        claim: "1. peak vertical GRF at heel strike larger than normal, both",
        quantity: "max vertical GRF, 0–20 % of the cycle [BW]".into(),
        effort: f1(peak_y(e)),
        metabolic: f1(peak_y(m)),
        normal: f1(normal_y),
        agrees: peak_y(e) > normal_y && peak_y(m) > normal_y,
    });
    let peak_x = |c: &Cycle| -min(&c.window("grf_x_r_N", 0.0, 0.2)) / bw;
    let normal_x = -min(&n.window("grf_x_r", 0.0, 0.2));
    out.push(Row {
        claim: "1. peak horizontal (braking) GRF at heel strike twice normal",
        quantity: "max braking GRF, 0–20 % [BW]".into(),
        effort: f1(peak_x(e)),
        metabolic: f1(peak_x(m)),
        normal: f1(normal_x),
        agrees: peak_x(e) > 1.5 * normal_x && peak_x(m) > 1.5 * normal_x,
    });
    let normal_stance = {
        let y = &n.mean["grf_y_r"];
        y.iter().filter(|v| **v > 0.05).count() as f64 / y.len() as f64
    };
    out.push(Row {
        claim: "1. stance shorter than normal, both",
        quantity: "stance [% of the cycle]".into(),
        effort: f0(100.0 * e.stance_fraction),
        metabolic: f0(100.0 * m.stance_fraction),
        normal: f0(100.0 * normal_stance),
        agrees: e.stance_fraction < normal_stance && m.stance_fraction < normal_stance,
    });
    // 2. hip
    let range = |c: &Cycle| max(c.col("hip_r")) - min(c.col("hip_r"));
    let deg = |c: &Cycle, name: &str| c.col(name).iter().map(|v| v.to_degrees()).collect::<Vec<f64>>();
    let hip_range = |c: &Cycle| range(c).to_degrees();
    let normal_hip_range = max(&n.mean["hip_r"]) - min(&n.mean["hip_r"]);
    out.push(Row {
        claim: "2. hip range close to normal, both",
        quantity: "hip flexion range [°]".into(),
        effort: f0(hip_range(e)),
        metabolic: f0(hip_range(m)),
        normal: f0(normal_hip_range),
        agrees: (hip_range(e) - normal_hip_range).abs() < 0.25 * normal_hip_range
            && (hip_range(m) - normal_hip_range).abs() < 0.25 * normal_hip_range,
    });
    let (hip_mean, _, hip_hi) = n.at_peak("hip_r");
    let peak_hip = |c: &Cycle| max(&deg(c, "hip_r"));
    out.push(Row {
        claim: "2. only the min.-effort peak hip flexion beyond 1 SD",
        quantity: "peak hip flexion [°] (normal mean, +1 SD)".into(),
        effort: f0(peak_hip(e)),
        metabolic: f0(peak_hip(m)),
        normal: format!("{hip_mean:.0}, {hip_hi:.0}"),
        agrees: peak_hip(e) > hip_hi && peak_hip(m) <= hip_hi,
    });
    // 3. knee
    let swing_knee = |c: &Cycle| max(&c.window("knee_r", c.stance_fraction, 1.0)).to_degrees();
    let stance_knee = |c: &Cycle| max(&c.window("knee_r", 0.0, 0.4)).to_degrees();
    let normal_swing = max(&n.window("knee_r", 0.55, 1.0));
    let normal_stance_knee = max(&n.window("knee_r", 0.0, 0.4));
    out.push(Row {
        claim: "3. min. energy: smaller peak (swing) knee flexion; min. effort: less swing flexion",
        quantity: "peak swing knee flexion [°]".into(),
        effort: f0(swing_knee(e)),
        metabolic: f0(swing_knee(m)),
        normal: f0(normal_swing),
        agrees: swing_knee(e) < normal_swing && swing_knee(m) < normal_swing,
    });
    out.push(Row {
        claim: "3. min. effort: more stance knee flexion than normal",
        quantity: "peak stance knee flexion, 0–40 % [°]".into(),
        effort: f0(stance_knee(e)),
        metabolic: f0(stance_knee(m)),
        normal: f0(normal_stance_knee),
        agrees: stance_knee(e) > normal_stance_knee,
    });
    // 4. ankle
    let dorsi = |c: &Cycle| max(&deg(c, "ankle_r"));
    let plantar = |c: &Cycle| -min(&deg(c, "ankle_r"));
    let normal_dorsi = max(&n.mean["ankle_r"]);
    let normal_plantar = -min(&n.mean["ankle_r"]);
    out.push(Row {
        claim: "4. peak ankle dorsiflexion smaller than normal, both",
        quantity: "peak dorsiflexion [°]".into(),
        effort: f0(dorsi(e)),
        metabolic: f0(dorsi(m)),
        normal: f0(normal_dorsi),
        agrees: dorsi(e) < normal_dorsi && dorsi(m) < normal_dorsi,
    });
    out.push(Row {
        claim: "4. min. effort: very high plantarflexion at push-off",
        quantity: "peak plantarflexion [°]".into(),
        effort: f0(plantar(e)),
        metabolic: f0(plantar(m)),
        normal: f0(normal_plantar),
        agrees: plantar(e) > normal_plantar && plantar(e) > plantar(m),
    });
    // 5. moments
    let quiet = |c: &Cycle, name: &str| {
        let v = c.col(name);
        100.0 * v.iter().filter(|x| x.abs() < 5.0).count() as f64 / v.len().max(1) as f64
    };
    let quiet_both = |c: &Cycle| 0.5 * (quiet(c, "moment_hip_r_Nm") + quiet(c, "moment_knee_r_Nm"));
    out.push(Row {
        claim: "5. min. energy hip and knee moments: bursts separated by no moment; min. effort: non-zero throughout",
        quantity: "cycle with hip and knee moments below 5 N·m in size, mean of the two [%]".into(),
        effort: f0(quiet_both(e)),
        metabolic: f0(quiet_both(m)),
        normal: "—".into(),
        agrees: quiet_both(m) > 2.0 * quiet_both(e).max(5.0),
    });
    let knee_ext = |c: &Cycle| max(&c.window("moment_knee_r_Nm", 0.0, 0.3));
    let normal_knee_ext = max(&n.window("moment_knee_r", 0.0, 0.3));
    out.push(Row {
        claim: "5. min. energy: no knee extension moment in stance; min. effort: similar to normal",
        quantity: "peak knee extension moment, 0–30 % [N·m]".into(),
        effort: f0(knee_ext(e)),
        metabolic: f0(knee_ext(m)),
        normal: f0(normal_knee_ext),
        agrees: knee_ext(m) < 10.0 && knee_ext(e) > 0.5 * normal_knee_ext,
    });
    let early_ankle = |c: &Cycle| max(&c.window("moment_ankle_r_Nm", 0.0, 0.2));
    let normal_early_ankle = max(&n.window("moment_ankle_r", 0.0, 0.2));
    out.push(Row {
        claim: "5. ankle moment: an extra early-stance peak, both",
        quantity: "peak plantarflexion moment, 0–20 % [N·m] (local maximum?)".into(),
        effort: format!("{:.0}{}", early_ankle(e), if local_peak(e, 0.2) { ", peak" } else { "" }),
        metabolic: format!("{:.0}{}", early_ankle(m), if local_peak(m, 0.2) { ", peak" } else { "" }),
        normal: f0(normal_early_ankle),
        agrees: local_peak(e, 0.2) && local_peak(m, 0.2),
    });
    // 6. muscles
    let peak_force = |c: &Cycle, mus: &str| max(c.col(&format!("force_{mus}_r_N")));
    let pair = |mus: &str| (peak_force(e, mus), peak_force(m, mus));
    let (ve, vm) = pair("vasti");
    let (he, hm) = pair("hamstrings");
    out.push(Row {
        claim: "6. vasti and hamstrings not used in the min.-energy solution",
        quantity: "peak vasti / hamstrings force [N]".into(),
        effort: format!("{ve:.0} / {he:.0}"),
        metabolic: format!("{vm:.0} / {hm:.0}"),
        normal: "—".into(),
        agrees: vm < 100.0 && hm < 100.0,
    });
    let ta_hs = |c: &Cycle| max(&c.window("force_tibialis_anterior_r_N", 0.0, 0.1));
    out.push(Row {
        claim: "6. no tibialis anterior at heel strike (min. energy)",
        quantity: "tibialis anterior force, 0–10 % [N]".into(),
        effort: f0(ta_hs(e)),
        metabolic: f0(ta_hs(m)),
        normal: "—".into(),
        agrees: ta_hs(m) < 50.0,
    });
    for mus in ["iliopsoas", "glutei", "soleus"] {
        let (fe, fm) = pair(mus);
        out.push(Row {
            claim: "6. peak iliopsoas, gluteal, soleus force higher in the min.-energy solution",
            quantity: format!("peak {mus} force [N]"),
            effort: f0(fe),
            metabolic: f0(fm),
            normal: "—".into(),
            agrees: fm > fe,
        });
    }
    let (ge, gm) = pair("gastrocnemius");
    out.push(Row {
        claim: "6. peak gastrocnemius force higher in the min.-effort solution",
        quantity: "peak gastrocnemius force [N]".into(),
        effort: f0(ge),
        metabolic: f0(gm),
        normal: "—".into(),
        agrees: ge > gm,
    });
    let activity = |c: &Cycle| {
        let muscles = [
            "iliopsoas",
            "glutei",
            "hamstrings",
            "rectus_femoris",
            "vasti",
            "gastrocnemius",
            "soleus",
            "tibialis_anterior",
        ];
        let (mut on, mut peak) = (0.0, 0.0);
        for mus in muscles {
            let a = c.col(&format!("a_{mus}_r"));
            on += a.iter().filter(|x| **x > 0.05).count() as f64 / a.len().max(1) as f64;
            peak += max(a);
        }
        (100.0 * on / muscles.len() as f64, peak / muscles.len() as f64)
    };
    let ((oe, pe), (om, pm)) = (activity(e), activity(m));
    out.push(Row {
        claim: "6. min. energy: short bursts of large activity; min. effort: longer activity, smaller peaks",
        quantity: "cycle with activation > 0.05 [%] / peak activation, mean over the 8 muscles".into(),
        effort: format!("{oe:.0} / {pe:.2}"),
        metabolic: format!("{om:.0} / {pm:.2}"),
        normal: "—".into(),
        agrees: om < oe && pm > pe,
    });
    // 7. the lowest-effort solution's metabolic rate among the effort solutions
    let lowest = effort_rates.iter().min_by(|a, b| a.1.total_cmp(&b.1));
    let cheapest = effort_rates.iter().min_by(|a, b| a.2.total_cmp(&b.2));
    if let (Some(l), Some(c)) = (lowest, cheapest) {
        out.push(Row {
            claim: "7. the lowest-effort solution has the lowest metabolic rate of the effort solutions",
            quantity: "UMB10 rate of the lowest-effort start / the lowest among effort starts [W/kg]".into(),
            effort: format!("seed {} {:.3} / seed {} {:.3}", l.0, l.2, c.0, c.2),
            metabolic: "—".into(),
            normal: "—".into(),
            agrees: l.0 == c.0,
        });
    }
    out
}

/// Whether the plantarflexion moment has a local maximum before `until` of the cycle
/// (a peak, not a rise into the push-off peak).
fn local_peak(c: &Cycle, until: f64) -> bool {
    let v = c.window("moment_ankle_r_Nm", 0.0, until + 0.05);
    (1..v.len().saturating_sub(1)).any(|k| v[k] > v[k - 1] && v[k] >= v[k + 1] && v[k] > 10.0 && c.fraction[k] < until)
}

fn main() {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: figure6_claims FOLDER [EFFORT_FOLDER]");
        std::process::exit(2);
    };
    let effort_dir = args.get(1).unwrap_or(dir);
    let run = || -> Result<(), String> {
        let (er, mr) = (best(effort_dir, GaitObjective::Effort)?, best(dir, GaitObjective::Metabolic)?);
        let (e, m) = (cycle(effort_dir, &er)?, cycle(dir, &mr)?);
        let (all, _) = read_records::<StartRecord>(&effort_dir.join("starts"));
        let effort_rates: Vec<(u64, f64, f64)> = all
            .iter()
            .map(|(_, r)| r)
            .filter(|r| r.objective == GaitObjective::Effort && r.converged() && r.plausibility.plausible)
            .filter_map(|r| r.metabolic_rate_w_per_kg.get("UMB10").map(|u| (r.seed, r.objective_value, *u)))
            .collect();
        let n = normal()?;
        println!(
            "effort: {} (objective {:.6}), metabolic: {} (objective {:.5})\n",
            e.label, e.objective_value, m.label, m.objective_value
        );
        println!("| claim (paper) | quantity | min. effort | min. metabolic | normal | |");
        println!("|---|---|---|---|---|---|");
        for r in rows(&e, &m, &n, &effort_rates) {
            println!(
                "| {} | {} | {} | {} | {} | {} |",
                r.claim,
                r.quantity,
                r.effort,
                r.metabolic,
                r.normal,
                yes(r.agrees)
            );
        }
        println!();
        for (c, what) in [(&e, "effort"), (&m, "metabolic")] {
            let rates: Vec<String> = ["CONT18", "UMB10", "KDB18", "CONT18TR", "CONT18TRC"]
                .iter()
                .filter_map(|k| c.rates.get(*k).map(|v| format!("{k} {v:.3}")))
                .collect();
            println!("{what} solution's rates [W/kg]: {}", rates.join(", "));
        }
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("figure6_claims: {e}");
        std::process::exit(1);
    }
}
