//! Minimal SVG line plots: a figure is a grid of panels, a panel holds line series,
//! shaded bands (mean ± SD), shaded x-spans and bars (e.g. stance phases); a figure may
//! have one legend for all its panels and a caption. SVG needs no font or system
//! library, and every browser and image viewer opens it.

mod figure;
mod legend;
mod panel;
mod series;

pub use figure::Figure;
pub use legend::{LegendEntry, LegendKey};
pub use panel::{Bar, Panel};
pub use series::{Band, Marker, Series, PALETTE};

/// `s` with the characters SVG text cannot hold escaped.
fn svg_text(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests;
