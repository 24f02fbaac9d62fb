//! Minimal SVG line plots: a figure is a grid of panels, a panel holds line series,
//! shaded bands (mean ± SD) and shaded x-spans (e.g. stance phase). SVG needs no font or
//! system library, and every browser and image viewer opens it.

use crate::error::StudyError;
use std::fmt::Write as _;

/// A palette that stays distinguishable for ~14 series.
pub const PALETTE: [&str; 14] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
    "#000000", "#aec7e8", "#98df8a", "#ff9896",
];

/// One line.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// SVG colour.
    pub color: String,
    /// Dashed line.
    pub dashed: bool,
    /// Line width in px (0: no line, markers only).
    pub width: f64,
    /// A marker at every point (a scatter plot when the width is 0).
    pub marker: Option<Marker>,
}

/// Marker shapes of scatter series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// ●
    Circle,
    /// ■
    Square,
    /// ▲
    Triangle,
    /// ◆
    Diamond,
}

impl Marker {
    /// The `k`-th shape (cycling).
    pub fn nth(k: usize) -> Self {
        [Self::Circle, Self::Square, Self::Triangle, Self::Diamond][k % 4]
    }

    fn svg(self, x: f64, y: f64, r: f64, color: &str) -> String {
        match self {
            Self::Circle => format!(r#"<circle cx="{x:.2}" cy="{y:.2}" r="{r:.1}" fill="{color}"/>"#),
            Self::Square => format!(
                r#"<rect x="{:.2}" y="{:.2}" width="{:.1}" height="{:.1}" fill="{color}"/>"#,
                x - 0.85 * r,
                y - 0.85 * r,
                1.7 * r,
                1.7 * r
            ),
            Self::Triangle => format!(
                r#"<path d="M{x:.2},{:.2} L{:.2},{:.2} L{:.2},{:.2} Z" fill="{color}"/>"#,
                y - 1.1 * r,
                x + r,
                y + 0.75 * r,
                x - r,
                y + 0.75 * r
            ),
            Self::Diamond => format!(
                r#"<path d="M{x:.2},{:.2} L{:.2},{y:.2} L{x:.2},{:.2} L{:.2},{y:.2} Z" fill="{color}"/>"#,
                y - 1.2 * r,
                x + r,
                y + 1.2 * r,
                x - r
            ),
        }
    }
}

impl Series {
    /// A solid line in the `k`-th palette colour.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, k: usize) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            color: PALETTE[k % PALETTE.len()].into(),
            dashed: false,
            width: 1.6,
            marker: None,
        }
    }
    /// Points without a line, in the `k`-th palette colour, drawn as `marker`.
    pub fn points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, k: usize, marker: Marker) -> Self {
        Self { width: 0.0, marker: Some(marker), ..Self::new(label, x, y, k) }
    }
    /// The same line dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    /// With another colour.
    pub fn color(mut self, c: &str) -> Self {
        self.color = c.into();
        self
    }
}

/// A shaded band between `lower` and `upper` (e.g. mean ± SD of measured data).
#[derive(Clone, Debug)]
pub struct Band {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// Lower edge.
    pub lower: Vec<f64>,
    /// Upper edge.
    pub upper: Vec<f64>,
}

/// One panel of a figure.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x-axis label.
    pub xlabel: String,
    /// y-axis label.
    pub ylabel: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Bands, drawn below the lines.
    pub bands: Vec<Band>,
    /// Shaded x intervals, drawn below everything.
    pub spans: Vec<(f64, f64)>,
    /// Fixed x range (otherwise from the data).
    pub xlim: Option<(f64, f64)>,
    /// Fixed y range (otherwise from the data).
    pub ylim: Option<(f64, f64)>,
    /// Draw the legend.
    pub legend: bool,
}

impl Panel {
    /// An empty panel with a title and axis labels and a legend.
    pub fn new(title: impl Into<String>, xlabel: impl Into<String>, ylabel: impl Into<String>) -> Self {
        Self { title: title.into(), xlabel: xlabel.into(), ylabel: ylabel.into(), legend: true, ..Default::default() }
    }
    /// Add a line.
    pub fn line(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }
    /// Add a band.
    pub fn band(mut self, b: Band) -> Self {
        self.bands.push(b);
        self
    }
}

/// "Nice" tick positions covering [lo, hi].
fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= target as f64 + 0.5)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() * step;
    (0..)
        .map(|i| first + i as f64 * step)
        .take_while(|v| *v <= hi + 1e-9 * span)
        .map(|v| if v.abs() < 1e-12 * span { 0.0 } else { v })
        .collect()
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if lo == hi {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return Some((lo - d, hi + d));
    }
    Some((lo, hi))
}

impl Panel {
    fn render(&self, s: &mut String, ox: f64, oy: f64, w: f64, h: f64) {
        let n_labels = self.series.iter().filter(|s| !s.label.is_empty()).count() + self.bands.len();
        let outside = self.legend && n_labels > 3;
        let (ml, mr, mt, mb) = (62.0, if outside { 118.0 } else { 12.0 }, 26.0, 44.0);
        let (pw, ph) = (w - ml - mr, h - mt - mb);
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .chain(self.bands.iter().flat_map(|b| b.x.iter().copied()));
        let (x0, x1) = self.xlim.or_else(|| range(xs)).unwrap_or((0.0, 1.0));
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.y.iter().copied())
            .chain(self.bands.iter().flat_map(|b| b.lower.iter().chain(&b.upper).copied()));
        let (y0, y1) = self
            .ylim
            .or_else(|| range(ys).map(|(a, b)| (a - 0.05 * (b - a), b + 0.05 * (b - a))))
            .unwrap_or((0.0, 1.0));
        let px = |x: f64| ox + ml + (x - x0) / (x1 - x0) * pw;
        let py = |y: f64| oy + mt + (1.0 - (y - y0) / (y1 - y0)) * ph;
        let _ = writeln!(s, r#"<g font-family="sans-serif" font-size="11">"#);
        let _ = writeln!(
            s,
            r#"<clipPath id="c{}_{}"><rect x="{:.1}" y="{:.1}" width="{pw:.1}" height="{ph:.1}"/></clipPath>"#,
            ox as i64,
            oy as i64,
            ox + ml,
            oy + mt
        );
        for &(a, b) in &self.spans {
            let (a, b) = (a.max(x0), b.min(x1));
            if b > a {
                let _ = writeln!(
                    s,
                    r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{ph:.1}" fill="#eeeeee"/>"##,
                    px(a),
                    oy + mt,
                    px(b) - px(a)
                );
            }
        }
        // grid and ticks
        for t in ticks(x0, x1, 6) {
            let _ = writeln!(
                s,
                r##"<line x1="{0:.1}" x2="{0:.1}" y1="{1:.1}" y2="{2:.1}" stroke="#dddddd"/><text x="{0:.1}" y="{3:.1}" text-anchor="middle">{4}</text>"##,
                px(t),
                oy + mt,
                oy + mt + ph,
                oy + mt + ph + 14.0,
                fmt_tick(t)
            );
        }
        for t in ticks(y0, y1, 5) {
            let _ = writeln!(
                s,
                r##"<line x1="{0:.1}" x2="{1:.1}" y1="{2:.1}" y2="{2:.1}" stroke="#dddddd"/><text x="{3:.1}" y="{4:.1}" text-anchor="end">{5}</text>"##,
                ox + ml,
                ox + ml + pw,
                py(t),
                ox + ml - 4.0,
                py(t) + 4.0,
                fmt_tick(t)
            );
        }
        let clip = format!("url(#c{}_{})", ox as i64, oy as i64);
        for b in &self.bands {
            let mut d = String::new();
            for (i, (&x, &y)) in b.x.iter().zip(&b.upper).enumerate() {
                let _ = write!(d, "{}{:.2},{:.2} ", if i == 0 { "M" } else { "L" }, px(x), py(y));
            }
            for (&x, &y) in b.x.iter().zip(&b.lower).rev() {
                let _ = write!(d, "L{:.2},{:.2} ", px(x), py(y));
            }
            let _ =
                writeln!(s, r##"<path d="{d}Z" fill="#999999" fill-opacity="0.3" stroke="none" clip-path="{clip}"/>"##);
        }
        for sr in &self.series {
            let mut d = String::new();
            let mut pen = false;
            for (&x, &y) in sr.x.iter().zip(&sr.y) {
                if !(x.is_finite() && y.is_finite()) {
                    pen = false;
                    continue;
                }
                let _ = write!(d, "{}{:.2},{:.2} ", if pen { "L" } else { "M" }, px(x), py(y));
                pen = true;
            }
            let dash = if sr.dashed { r#" stroke-dasharray="5,3""# } else { "" };
            if sr.width > 0.0 {
                let _ = writeln!(
                    s,
                    r#"<path d="{d}" fill="none" stroke="{}" stroke-width="{}"{dash} clip-path="{clip}"/>"#,
                    sr.color, sr.width
                );
            }
            if let Some(m) = sr.marker {
                for (&x, &y) in sr.x.iter().zip(&sr.y).filter(|(x, y)| x.is_finite() && y.is_finite()) {
                    let _ = writeln!(s, "{}", m.svg(px(x), py(y), 4.0, &sr.color));
                }
            }
        }
        let _ = writeln!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="#333333"/>"##,
            ox + ml,
            oy + mt
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13" font-weight="bold">{}</text>"#,
            ox + ml + pw / 2.0,
            oy + 16.0,
            esc(&self.title)
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            ox + ml + pw / 2.0,
            oy + h - 8.0,
            esc(&self.xlabel)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            ox + 14.0,
            oy + mt + ph / 2.0,
            esc(&self.ylabel)
        );
        if self.legend {
            let labels: Vec<(&str, &str, bool, bool, Option<Marker>)> = self
                .bands
                .iter()
                .map(|b| (b.label.as_str(), "#999999", false, true, None))
                .chain(
                    self.series
                        .iter()
                        .filter(|s| !s.label.is_empty())
                        .map(|s| (s.label.as_str(), s.color.as_str(), s.dashed, false, s.marker)),
                )
                .collect();
            for (i, (label, color, dashed, band, marker)) in labels.iter().enumerate() {
                let (lx, ly) = if outside {
                    (ox + ml + pw + 8.0, oy + mt + 6.0 + 13.0 * i as f64)
                } else {
                    (ox + ml + 8.0, oy + mt + 12.0 + 13.0 * i as f64)
                };
                if let Some(m) = marker {
                    let _ = writeln!(s, "{}", m.svg(lx + 9.0, ly, 4.0, color));
                } else if *band {
                    let _ = writeln!(
                        s,
                        r##"<rect x="{lx:.1}" y="{:.1}" width="18" height="8" fill="#999999" fill-opacity="0.3"/>"##,
                        ly - 6.0
                    );
                } else {
                    let dash = if *dashed { r#" stroke-dasharray="5,3""# } else { "" };
                    let _ = writeln!(
                        s,
                        r#"<line x1="{lx:.1}" x2="{:.1}" y1="{ly:.1}" y2="{ly:.1}" stroke="{color}" stroke-width="2"{dash}/>"#,
                        lx + 18.0
                    );
                }
                let _ = writeln!(
                    s,
                    r#"<text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
                    lx + 22.0,
                    ly + 3.5,
                    esc(label)
                );
            }
        }
        let _ = writeln!(s, "</g>");
    }
}

/// A grid of panels, `cols` wide, each `panel_w` × `panel_h` px.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title at the top.
    pub title: String,
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub cols: usize,
    /// Panel width \[px\].
    pub panel_w: f64,
    /// Panel height \[px\].
    pub panel_h: f64,
}

impl Figure {
    /// A figure with panels of 420 × 300 px.
    pub fn new(title: impl Into<String>, cols: usize) -> Self {
        Self { title: title.into(), panels: Vec::new(), cols: cols.max(1), panel_w: 420.0, panel_h: 300.0 }
    }
    /// Add a panel.
    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }
    /// The SVG text.
    pub fn to_svg(&self) -> String {
        let rows = self.panels.len().div_ceil(self.cols).max(1);
        let (w, h) = (self.cols as f64 * self.panel_w, rows as f64 * self.panel_h + 30.0);
        let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="20" text-anchor="middle" font-family="sans-serif" font-size="15" font-weight="bold">{}</text>"#,
            w / 2.0,
            esc(&self.title)
        );
        for (i, p) in self.panels.iter().enumerate() {
            let (r, c) = (i / self.cols, i % self.cols);
            p.render(&mut s, c as f64 * self.panel_w, 30.0 + r as f64 * self.panel_h, self.panel_w, self.panel_h);
        }
        s.push_str("</svg>\n");
        s
    }
    /// Write the SVG file and its PNG rendering beside it ([`crate::render`]); both paths.
    ///
    /// # Errors
    /// An I/O or rendering error, with the file named.
    pub fn save(&self, path: &std::path::Path) -> Result<Vec<std::path::PathBuf>, StudyError> {
        crate::render::write_svg_and_png(path, &self.to_svg())
    }
}

#[cfg(test)]
mod tests {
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
}
