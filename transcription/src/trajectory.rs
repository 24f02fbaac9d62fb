//! Named trajectories: node times and columns of values, read and written as CSV.

use std::fmt::Write as _;
use std::path::Path;

/// A trajectory: `values[node][column]` at `time[node]`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Trajectory {
    /// Node times \[s\].
    pub time: Vec<f64>,
    /// Column names.
    pub names: Vec<String>,
    /// Rows of values, one per time.
    pub values: Vec<Vec<f64>>,
}

/// Reading or writing a trajectory failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct TrajectoryError {
    /// The file.
    pub path: String,
    /// What went wrong, with the line where known.
    pub reason: String,
}

impl Trajectory {
    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
    /// All values of a column.
    pub fn column_values(&self, c: usize) -> Vec<f64> {
        self.values.iter().map(|r| r[c]).collect()
    }
    /// Append a column.
    pub fn push_column(&mut self, name: impl Into<String>, v: &[f64]) {
        self.names.push(name.into());
        for (row, x) in self.values.iter_mut().zip(v) {
            row.push(*x);
        }
    }
    /// Linear interpolation of column `c` at time `t` (clamped to the ends).
    pub fn interpolate(&self, c: usize, t: f64) -> f64 {
        let n = self.time.len();
        if n == 0 {
            return f64::NAN;
        }
        if t <= self.time[0] {
            return self.values[0][c];
        }
        for k in 1..n {
            if t <= self.time[k] {
                let w = (t - self.time[k - 1]) / (self.time[k] - self.time[k - 1]);
                return (1.0 - w) * self.values[k - 1][c] + w * self.values[k][c];
            }
        }
        self.values[n - 1][c]
    }
    /// Write as CSV with a `time` column first.
    ///
    /// # Errors
    /// The I/O error, naming the file.
    pub fn write_csv(&self, path: &Path) -> Result<(), TrajectoryError> {
        std::fs::write(path, self.csv_text())
            .map_err(|e| TrajectoryError { path: path.display().to_string(), reason: e.to_string() })
    }
    /// The CSV text [`Trajectory::write_csv`] writes (for a caller that writes it its own
    /// way, e.g. atomically).
    pub fn csv_text(&self) -> String {
        let mut s = String::from("time");
        for n in &self.names {
            s.push(',');
            s.push_str(n);
        }
        s.push('\n');
        for (t, row) in self.time.iter().zip(&self.values) {
            let _ = write!(s, "{t}");
            for v in row {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }
    /// Read a CSV written by [`Trajectory::write_csv`] (first column `time`).
    ///
    /// # Errors
    /// A missing file, a missing `time` column, a ragged row or a value that is not a
    /// number (NaN included), naming the line and column.
    pub fn read_csv(path: &Path) -> Result<Self, TrajectoryError> {
        let err = |reason: String| TrajectoryError { path: path.display().to_string(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| err("empty file".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols.first() != Some(&"time") {
            return Err(err("the first column must be `time`".into()));
        }
        let mut t = Trajectory { names: cols[1..].iter().map(|s| s.to_string()).collect(), ..Default::default() };
        for (ln, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != cols.len() {
                return Err(err(format!("line {}: {} fields, the header has {}", ln + 1, cells.len(), cols.len())));
            }
            let mut row = Vec::with_capacity(cells.len());
            for (c, cell) in cells.iter().enumerate() {
                let v: f64 = cell
                    .parse()
                    .map_err(|_| err(format!("line {}, column `{}`: `{cell}` is not a number", ln + 1, cols[c])))?;
                if !v.is_finite() {
                    return Err(err(format!("line {}, column `{}`: value {v} is not finite", ln + 1, cols[c])));
                }
                row.push(v);
            }
            t.time.push(row[0]);
            t.values.push(row[1..].to_vec());
        }
        Ok(t)
    }
}
