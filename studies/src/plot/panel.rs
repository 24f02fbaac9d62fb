//! One panel: axes, ticks, grid, bands, lines, bars and an optional legend of its own.

use super::legend::LegendEntry;
use super::series::{Band, Series};
use super::svg_text as esc;
use std::fmt::Write as _;

/// A thick horizontal bar along the bottom of a panel from `from` to `to` on the x axis
/// (e.g. a stance phase), in lane `lane` (0 lowest), so that several solutions' intervals
/// can be shown apart from each other and from the data.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    /// Start on the x axis.
    pub from: f64,
    /// End on the x axis.
    pub to: f64,
    /// SVG colour.
    pub color: String,
    /// Lane, counted from the bottom.
    pub lane: usize,
}

/// Height of a bar lane \[px\].
const LANE_H: f64 = 6.0;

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
    /// Bars along the bottom (the y range makes room for them).
    pub bars: Vec<Bar>,
    /// Lines of text in the panel's lower right corner (e.g. a fit's statistics).
    pub notes: Vec<String>,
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
    /// Without a legend of its own (the figure's shared legend names the series).
    pub fn without_legend(mut self) -> Self {
        self.legend = false;
        self
    }
    /// The legend entries of its bands and labelled series, in drawing order.
    pub fn legend_entries(&self) -> Vec<LegendEntry> {
        self.bands
            .iter()
            .map(|b| LegendEntry::band(b.label.clone()))
            .chain(self.series.iter().filter(|s| !s.label.is_empty()).map(LegendEntry::of_series))
            .collect()
    }
}

/// "Nice" tick positions covering [lo, hi].
pub(super) fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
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

pub(super) fn fmt_tick(v: f64) -> String {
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
    pub(super) fn render(&self, s: &mut String, ox: f64, oy: f64, w: f64, h: f64) {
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
        // room below the data for the bars' lanes
        let lanes = self.bars.iter().map(|b| b.lane + 1).max().unwrap_or(0);
        let y0 = if lanes > 0 && self.ylim.is_none() {
            let room = (lanes as f64 * LANE_H + 4.0) / ph;
            y0 - room / (1.0 - room) * (y1 - y0)
        } else {
            y0
        };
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
        for b in &self.bars {
            let (a, e) = (b.from.max(x0), b.to.min(x1));
            if e > a {
                let _ = writeln!(
                    s,
                    r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"/>"#,
                    px(a),
                    oy + mt + ph - (b.lane + 1) as f64 * LANE_H - 1.0,
                    px(e) - px(a),
                    LANE_H - 1.5,
                    b.color
                );
            }
        }
        for (i, line) in self.notes.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="end" font-size="12">{}</text>"#,
                ox + ml + pw - 10.0,
                oy + mt + ph - 12.0 - 16.0 * (self.notes.len() - 1 - i) as f64,
                esc(line)
            );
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
            for (i, e) in self.legend_entries().iter().enumerate() {
                let (lx, ly) = if outside {
                    (ox + ml + pw + 8.0, oy + mt + 6.0 + 13.0 * i as f64)
                } else {
                    (ox + ml + 8.0, oy + mt + 12.0 + 13.0 * i as f64)
                };
                e.draw(s, lx, ly, 10.0);
            }
        }
        let _ = writeln!(s, "</g>");
    }
}
