//! A figure: a title, an optional shared legend and caption, and a grid of panels.

use super::legend::{self, LegendEntry};
use super::panel::Panel;
use super::svg_text;
use crate::error::StudyError;
use std::fmt::Write as _;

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
    /// One legend for every panel, in rows under the title (empty: none).
    pub legend: Vec<LegendEntry>,
    /// Caption lines under the legend (sources, sign conventions).
    pub caption: Vec<String>,
}

/// Font size of the shared legend and the caption.
const LEGEND_FONT: f64 = 12.0;
/// Height of a row of the shared legend or the caption \[px\].
const ROW_H: f64 = 18.0;

impl Figure {
    /// A figure with panels of 420 × 300 px.
    pub fn new(title: impl Into<String>, cols: usize) -> Self {
        Self {
            title: title.into(),
            panels: Vec::new(),
            cols: cols.max(1),
            panel_w: 420.0,
            panel_h: 300.0,
            legend: Vec::new(),
            caption: Vec::new(),
        }
    }
    /// Add a panel.
    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }
    /// A shared legend instead of one per panel: the given entries (the panels' own legends
    /// switched off).
    pub fn shared_legend(mut self, entries: Vec<LegendEntry>) -> Self {
        self.panels.iter_mut().for_each(|p| p.legend = false);
        self.legend = entries;
        self
    }
    /// Add a caption line.
    pub fn caption(mut self, line: impl Into<String>) -> Self {
        self.caption.push(line.into());
        self
    }
    /// The SVG text.
    pub fn to_svg(&self) -> String {
        let rows = self.panels.len().div_ceil(self.cols).max(1);
        let w = self.cols as f64 * self.panel_w;
        let placed = legend::rows(&self.legend, 20.0, w - 40.0, LEGEND_FONT);
        let legend_rows = placed.iter().map(|p| p.1 + 1).max().unwrap_or(0);
        let top = 30.0 + ROW_H * (legend_rows + self.caption.len()) as f64 + if legend_rows > 0 { 6.0 } else { 0.0 };
        let h = rows as f64 * self.panel_h + top;
        let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="20" text-anchor="middle" font-family="sans-serif" font-size="15" font-weight="bold">{}</text>"#,
            w / 2.0,
            svg_text(&self.title)
        );
        let _ = writeln!(s, r#"<g font-family="sans-serif">"#);
        // centre each legend row
        for row in 0..legend_rows {
            let in_row: Vec<usize> = (0..placed.len()).filter(|&i| placed[i].1 == row).collect();
            let (first, last) = (in_row[0], in_row[in_row.len() - 1]);
            let used = placed[last].0 + self.legend[last].width(LEGEND_FONT) - placed[first].0;
            let shift = ((w - 40.0) - used).max(0.0) / 2.0;
            for &i in &in_row {
                self.legend[i].draw(&mut s, placed[i].0 + shift, 40.0 + ROW_H * row as f64, LEGEND_FONT);
            }
        }
        for (i, line) in self.caption.iter().enumerate() {
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="{}" fill="#333333">{}</text>"##,
                w / 2.0,
                40.0 + ROW_H * (legend_rows + i) as f64 + 4.0,
                LEGEND_FONT - 1.0,
                svg_text(line)
            );
        }
        let _ = writeln!(s, "</g>");
        for (i, p) in self.panels.iter().enumerate() {
            let (r, c) = (i / self.cols, i % self.cols);
            p.render(&mut s, c as f64 * self.panel_w, top + r as f64 * self.panel_h, self.panel_w, self.panel_h);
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
