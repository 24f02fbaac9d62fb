//! The scatter of cost of transport under the two energy models, one colour per subject.

use super::config::CorrelationConfig;
use super::records::RunRecord;
use super::report::{condition_of, cot_rm_corr};
use crate::plot::{Figure, Marker, Panel, Series};

/// A colour per subject, spread around the hue circle.
fn subject_color(k: usize, n: usize) -> String {
    let h = 360.0 * k as f64 / n.max(1) as f64;
    let (s, l) = (0.65, if k.is_multiple_of(2) { 0.42 } else { 0.55 });
    let c = (1.0 - (2.0 * l - 1.0_f64).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as usize {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

/// The paper's Figure 3: CoT under CONT18 against the original model, one colour per
/// subject, one marker per condition, the identity line dashed.
pub fn scatter(cfg: &CorrelationConfig, records: &[RunRecord]) -> Figure {
    let original = cfg.original_model.as_str();
    let shown = records.iter().filter(|r| r.included()).count();
    let stats = cot_rm_corr(records, original, "CONT18").ok();
    let title = match &stats {
        Some((r, _)) => {
            format!("Cost of transport, {shown} simulations of {} of {} subjects", r.subjects, cfg.subjects.subjects)
        }
        None => format!("Cost of transport, {shown} simulations"),
    };
    let mut p = Panel::new(title, format!("{original} [J/kg/m]"), "CONT18 [J/kg/m]");
    if let Some((r, rms)) = &stats {
        p.notes = vec![
            format!("repeated-measures r = {:.3} (95 % CI {:.3} to {:.3})", r.r, r.ci95[0], r.ci95[1]),
            format!("common slope {:.3}, RMS difference {:.3} J/kg/m", r.slope, rms),
        ];
    }
    let n = cfg.subjects.subjects;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (ci, c) in cfg.conditions.iter().enumerate() {
        for subject in 1..=n {
            let pts: Vec<(f64, f64)> = records
                .iter()
                .filter(|r| r.included() && r.subject == subject && condition_of(cfg, r) == Some(c))
                .filter_map(|r| {
                    Some((
                        *r.cost_of_transport_j_per_kg_m.get(original)?,
                        *r.cost_of_transport_j_per_kg_m.get("CONT18")?,
                    ))
                })
                .collect();
            for &(x, y) in &pts {
                lo = lo.min(x.min(y));
                hi = hi.max(x.max(y));
            }
            if !pts.is_empty() {
                let (x, y) = pts.into_iter().unzip();
                p = p.line(Series::points("", x, y, 0, Marker::nth(ci)).color(&subject_color(subject - 1, n)));
            }
        }
        // legend entry of the condition's marker
        p = p.line(
            Series::points(
                format!("{} {:.1} m/s", c.gait.as_str(), c.speed_m_per_s),
                vec![],
                vec![],
                10,
                Marker::nth(ci),
            )
            .color("#444444"),
        );
    }
    if lo < hi {
        p = p.line(Series::new("identity", vec![lo, hi], vec![lo, hi], 7).dashed());
        // the same range on both axes, with room for the markers at the ends
        let pad = 0.06 * (hi - lo);
        p.xlim = Some((lo - pad, hi + pad));
        p.ylim = Some((lo - pad, hi + pad));
    }
    let mut fig = Figure::new("Continuous versus original energy model, one colour per subject", 1).panel(p);
    fig.panel_w = 640.0;
    fig.panel_h = 500.0;
    fig
}
