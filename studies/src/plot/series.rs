//! What a panel draws: lines and scatter markers, shaded bands.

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

    pub(super) fn svg(self, x: f64, y: f64, r: f64, color: &str) -> String {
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
