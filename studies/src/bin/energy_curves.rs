//! Curves of every muscle energy model against fibre velocity, in the style of
//! Umberger et al. (2003) Fig. 1 (soleus and rectus femoris, full activation, optimal
//! length), and the smooth shortening/lengthening velocities of the continuous model
//! against CE velocity with a zoom at zero (Koelewijn et al. 2018, Fig. 1).
//!
//! `cargo run --release -p studies --bin energy_curves [-- --output DIR]`

use models::metabolics::*;
use std::path::PathBuf;
use studies::output::{ensure_dir, write_csv, write_json, VERSION};
use studies::plot::{Figure, Panel, Series};
use studies::StudyError;

/// A muscle of Umberger 2003 Fig. 1: name, slow-twitch fraction, mass \[kg\] (F_max = 1,
/// L_opt = 1 so that k_w = 1/mass as in the published figure's provided masses).
struct FigMuscle {
    name: &'static str,
    fast_twitch: f64,
    k_w: f64,
}

const MUSCLES: [FigMuscle; 2] = [
    FigMuscle { name: "soleus", fast_twitch: 0.2, k_w: 213.64590062111803 },
    FigMuscle { name: "rectus femoris", fast_twitch: 0.65, k_w: 219.67719298245614 },
];

/// Hill force at full activation for v_n = v/v_max (A_rel = 0.25, G_max = 1.5).
fn hill_force(vn: f64) -> f64 {
    let a = 0.25;
    if vn <= 0.0 {
        a * (1.0 + vn) / (a - vn)
    } else {
        let c3 = a * 0.5 / 1.25;
        (1.5 * vn + c3) / (vn + c3)
    }
}

/// Writes the curves of every energy model over the fibre velocity (SVG and CSV).
#[derive(clap::Parser, Debug)]
#[command(name = "energy_curves", version)]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "results/energy_curves")]
    output: PathBuf,
}

fn main() {
    studies::cli::or_exit("energy_curves", run());
}

fn run() -> Result<(), StudyError> {
    let dir = ensure_dir(&<Args as clap::Parser>::parse().output)?;
    let mut names: Vec<&str> = PRESET_NAMES.to_vec();
    names.push("MIN97");
    let eps = 1e-3;
    let models: Vec<AnyEnergyModel> = names
        .iter()
        .map(|n| AnyEnergyModel::from_name(n, eps))
        .collect::<Result<_, _>>()
        .map_err(|e| StudyError::model("energy model", e))?;
    let vns: Vec<f64> = (0..=300).map(|i| -1.0 + 1.25 * i as f64 / 300.0).collect();
    let mut fig = Figure::new(format!("Energy rates vs fibre velocity (a = u = 1, l = l_opt, S = 1, eps = {eps})"), 2);
    fig.panel_w = 500.0;
    let mut files = Vec::new();
    for m in &MUSCLES {
        let p = MuscleEnergyParams {
            fmax: 1.0,
            lceopt: 1.0,
            mass: 1.0 / m.k_w,
            fast_twitch: m.fast_twitch,
            vmax_ft: 12.0,
            arel: 0.25,
            gmax: 1.5,
        };
        let mut total_panel = Panel::new(
            format!("{} (FT {:.0} %): total", m.name, 100.0 * m.fast_twitch),
            "fibre velocity v / v_max (+ lengthening)",
            "energy rate [W/kg muscle]",
        );
        let mut heat_panel =
            Panel::new(format!("{}: heat rate", m.name), "fibre velocity v / v_max", "heat rate [W/kg muscle]");
        let mut columns: Vec<Vec<f64>> = vec![vns.clone()];
        let mut header = vec!["v_over_vmax".to_string()];
        for (k, model) in models.iter().enumerate() {
            // Umberger-family presets use the anaerobic S = 1 of the published figure.
            let model = match model {
                AnyEnergyModel::Umberger(u) => AnyEnergyModel::Umberger(u.clone().with_aerobic_s(1.0)),
                AnyEnergyModel::Continuous(c) => {
                    AnyEnergyModel::Continuous(Continuous2018 { aerobic_s: 1.0, ..c.clone() })
                }
                other => other.clone(),
            };
            let (mut tot, mut heat) = (Vec::new(), Vec::new());
            for &vn in &vns {
                let s = MuscleState {
                    excitation: 1.0,
                    activation: 1.0,
                    lce_norm: 1.0,
                    vce_norm: vn * 12.0,
                    fce_norm: hill_force(vn),
                    fiso: 1.0,
                };
                let r = model.rate_checked(&p, &s).map_err(|e| StudyError::model(model.name(), e))?;
                tot.push(r.total);
                heat.push(r.activation_maintenance + r.shortening_lengthening);
            }
            let mut line = Series::new(model.name(), vns.clone(), tot.clone(), k);
            let mut hline = Series::new(model.name(), vns.clone(), heat.clone(), k);
            if k >= 7 {
                line = line.dashed();
                hline = hline.dashed();
            }
            total_panel = total_panel.line(line);
            heat_panel = heat_panel.line(hline);
            header.push(format!("{}_total", model.name()));
            header.push(format!("{}_heat", model.name()));
            columns.push(tot);
            columns.push(heat);
        }
        fig = fig.panel(total_panel).panel(heat_panel);
        let csv = dir.join(format!("energy_vs_velocity_{}.csv", m.name.replace(' ', "_")));
        let cols: Vec<&[f64]> = columns.iter().map(|c| c.as_slice()).collect();
        let hdr: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        write_csv(&csv, &hdr, &cols)?;
        files.push(csv);
    }
    let svg = dir.join("energy_vs_velocity.svg");
    files.extend(fig.save(&svg)?);

    // Smooth shortening / lengthening velocity (paper Fig. 1), with a zoom at zero.
    let mut fig1 = Figure::new("Smooth lengthening and shortening velocities of the continuous model", 3);
    for (title, half) in [("full range", 1.0), ("zoom at zero", 0.02), ("zoom, eps = 1e-3", 0.004)] {
        let v: Vec<f64> = (0..=400).map(|i| -half + 2.0 * half * i as f64 / 400.0).collect();
        let mut p = Panel::new(title, "CE velocity [l_opt/s]", "velocity [l_opt/s]");
        p = p.line(Series::new("max(v, 0)", v.clone(), v.iter().map(|x| x.max(0.0)).collect(), 10).dashed());
        p = p.line(Series::new("min(v, 0)", v.clone(), v.iter().map(|x| x.min(0.0)).collect(), 7).dashed());
        for (k, e) in [1e-2, 1e-3].iter().enumerate() {
            p = p.line(Series::new(
                format!("v_L, eps = {e}"),
                v.clone(),
                v.iter().map(|&x| ad::smooth::smooth_max0(x, *e)).collect(),
                2 * k,
            ));
            p = p.line(Series::new(
                format!("v_S, eps = {e}"),
                v.clone(),
                v.iter().map(|&x| ad::smooth::smooth_min0(x, *e)).collect(),
                2 * k + 1,
            ));
        }
        fig1 = fig1.panel(p);
    }
    let svg1 = dir.join("smooth_velocities.svg");
    files.extend(fig1.save(&svg1)?);
    let summary = serde_json::json!({
        "study": "energy_curves", "version": VERSION, "epsilon": eps,
        "models": names, "muscles": MUSCLES.iter().map(|m| serde_json::json!({"name": m.name, "fast_twitch": m.fast_twitch, "k_w_J_per_kg": m.k_w})).collect::<Vec<_>>(),
        "conditions": "a = u = 1, l = l_opt, S = 1 (Umberger family and CONT18), v_max = 12 l_opt/s, Hill force A_rel 0.25, G_max 1.5",
    });
    let js = dir.join("summary.json");
    write_json(&js, &summary)?;
    files.push(js);
    println!("energy_curves: wrote");
    for f in &files {
        println!("  {}", f.display());
    }
    Ok(())
}
