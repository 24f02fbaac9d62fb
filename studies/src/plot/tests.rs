//! Tests of the plots' SVG.

use super::panel::{fmt_tick, ticks};
use super::*;

#[test]
fn ticks_are_nice_and_cover() {
    let t = ticks(0.0, 1.0, 5);
    assert_eq!(t.len(), 6);
    assert!(t.iter().zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]).all(|(a, b)| (a - b).abs() < 1e-12), "{t:?}");
    let t = ticks(-12.0, 12.0, 6);
    assert!(t.contains(&0.0) && t.len() >= 5 && t.len() <= 8, "{t:?}");
    assert_eq!(fmt_tick(0.25), "0.25");
    assert_eq!(fmt_tick(1e-6), "1e-6");
}

#[test]
fn svg_contains_every_series_and_skips_nan() {
    let p = Panel::new("t<1>", "x", "y")
        .line(Series::new("a", vec![0.0, 1.0, 2.0], vec![0.0, f64::NAN, 1.0], 0))
        .line(Series::new("b", vec![0.0, 1.0], vec![1.0, 2.0], 1).dashed());
    let svg = Figure::new("fig", 1).panel(p).to_svg();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("t&lt;1&gt;") && svg.contains(">a<") && svg.contains(">b<"));
    assert!(!svg.contains("NaN"));
}

#[test]
fn scatter_series_draw_markers_and_no_line() {
    let p = Panel::new("s", "x", "y").line(Series::points(
        "pts",
        vec![0.0, 1.0, 2.0],
        vec![1.0, 0.0, 2.0],
        0,
        Marker::Square,
    ));
    let svg = Figure::new("fig", 1).panel(p).to_svg();
    // three points and one legend symbol (squares of 1.7 × 4 px), no polyline
    assert_eq!(svg.matches(r#"width="6.8" height="6.8""#).count(), 4, "{svg}");
    assert!(!svg.contains("stroke-width=\"0\""));
}

/// A shared legend replaces the panels' own: each label once, the panels' legends off;
/// bars make room below the data and are drawn in their colour.
#[test]
fn a_shared_legend_names_each_series_once_and_bars_are_drawn() {
    let line = |k| Series::new("solution", vec![0.0, 100.0], vec![0.0, 1.0], k);
    let bar = Bar { from: 0.0, to: 60.0, color: "#123456".into(), lane: 0 };
    let panel = |t: &str| Panel { bars: vec![bar.clone()], ..Panel::new(t, "x", "y").line(line(0)) };
    let fig = Figure::new("fig", 2)
        .panel(panel("p1"))
        .panel(panel("p2"))
        .shared_legend(vec![LegendEntry::line("solution", PALETTE[0], false), LegendEntry::bar("stance", "#123456")])
        .caption("signs: flexion positive");
    let svg = fig.to_svg();
    assert_eq!(svg.matches(">solution<").count(), 1, "{svg}");
    assert_eq!(svg.matches(r##"fill="#123456""##).count(), 3, "two bars and the legend key: {svg}");
    assert!(svg.contains("signs: flexion positive"));
    assert!(fig.panels.iter().all(|p| !p.legend));
}
