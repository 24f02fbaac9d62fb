//! Legend entries, drawn in a panel or once for a whole figure.

use super::series::{Marker, Series};
use super::svg_text;
use std::fmt::Write as _;

/// The symbol in front of a legend label.
#[derive(Clone, Debug, PartialEq)]
pub enum LegendKey {
    /// A line segment (dashed or solid).
    Line {
        /// SVG colour.
        color: String,
        /// Dashed.
        dashed: bool,
    },
    /// A grey band, as [`super::Band`]s are drawn.
    Band,
    /// A thick short bar, as a panel's [`super::Bar`]s are drawn.
    Bar {
        /// SVG colour.
        color: String,
    },
    /// A scatter marker.
    Marker {
        /// Shape.
        marker: Marker,
        /// SVG colour.
        color: String,
    },
}

/// One legend label and its symbol.
#[derive(Clone, Debug, PartialEq)]
pub struct LegendEntry {
    /// The text.
    pub label: String,
    /// The symbol.
    pub key: LegendKey,
}

/// Width of a legend row's text per character at font size 10–11 \[px\] (sans-serif, on average).
const CHAR_W: f64 = 6.0;

impl LegendEntry {
    /// The entry of a line or scatter series (its colour, dash and marker).
    pub fn of_series(s: &Series) -> Self {
        let key = match s.marker {
            Some(marker) if s.width == 0.0 => LegendKey::Marker { marker, color: s.color.clone() },
            _ => LegendKey::Line { color: s.color.clone(), dashed: s.dashed },
        };
        Self { label: s.label.clone(), key }
    }
    /// The entry of a band.
    pub fn band(label: impl Into<String>) -> Self {
        Self { label: label.into(), key: LegendKey::Band }
    }
    /// The entry of a bar colour.
    pub fn bar(label: impl Into<String>, color: &str) -> Self {
        Self { label: label.into(), key: LegendKey::Bar { color: color.into() } }
    }
    /// A line entry.
    pub fn line(label: impl Into<String>, color: &str, dashed: bool) -> Self {
        Self { label: label.into(), key: LegendKey::Line { color: color.into(), dashed } }
    }

    /// The entry's width when laid out in a row \[px\].
    pub(super) fn width(&self, font_size: f64) -> f64 {
        26.0 + self.label.chars().count() as f64 * CHAR_W * font_size / 10.5 + 14.0
    }

    /// Draws the symbol at (x, y) (its left end, vertically centred) and the label after it.
    pub(super) fn draw(&self, s: &mut String, x: f64, y: f64, font_size: f64) {
        match &self.key {
            LegendKey::Marker { marker, color } => {
                let _ = writeln!(s, "{}", marker.svg(x + 9.0, y, 4.0, color));
            }
            LegendKey::Band => {
                let _ = writeln!(
                    s,
                    r##"<rect x="{x:.1}" y="{:.1}" width="18" height="9" fill="#999999" fill-opacity="0.35"/>"##,
                    y - 4.5
                );
            }
            LegendKey::Bar { color } => {
                let _ = writeln!(s, r#"<rect x="{x:.1}" y="{:.1}" width="18" height="5" fill="{color}"/>"#, y - 2.5);
            }
            LegendKey::Line { color, dashed } => {
                let dash = if *dashed { r#" stroke-dasharray="5,3""# } else { "" };
                let _ = writeln!(
                    s,
                    r#"<line x1="{x:.1}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="{color}" stroke-width="2"{dash}/>"#,
                    x + 18.0
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="{font_size}">{}</text>"#,
            x + 22.0,
            y + 0.35 * font_size,
            svg_text(&self.label)
        );
    }
}

/// Lays `entries` out in rows no wider than `width`, starting at `x0`: the (x, row) of each.
pub(super) fn rows(entries: &[LegendEntry], x0: f64, width: f64, font_size: f64) -> Vec<(f64, usize)> {
    let mut out = Vec::with_capacity(entries.len());
    let (mut x, mut row) = (x0, 0);
    for e in entries {
        let w = e.width(font_size);
        if x > x0 && x + w > x0 + width {
            x = x0;
            row += 1;
        }
        out.push((x, row));
        x += w;
    }
    out
}
