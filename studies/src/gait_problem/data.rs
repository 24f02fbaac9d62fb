//! Measured gait data shipped with the crate, and the CSV tables they come in.

use crate::error::StudyError;
/// The mean joint angles of a gait data file (`winter_normal_walking.csv` layout: a
/// `fraction` column over one cycle and `<joint>_angle_mean_rad` columns), as functions of
/// the cycle fraction, for the data-based initial guess.
pub struct GaitData {
    fraction: Vec<f64>,
    /// hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l.
    angles: Vec<[f64; 6]>,
}

/// The Winter (2009) normal-walking data shipped with the studies.
pub const WINTER_WALKING_CSV: &str = include_str!("../../../data/winter_normal_walking.csv");

/// A CSV table of named numeric columns (the layout of the data files in `data/`:
/// one header row, `#` comment lines allowed). The one reader of those files.
pub struct DataTable {
    file: String,
    header: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// The file's line (1-based) of each data row, for messages.
    lines: Vec<usize>,
}

impl DataTable {
    /// Parse the CSV text of `file` (the name is for messages).
    ///
    /// # Errors
    /// An empty file, or a cell that is not a finite number, naming the file, row and column.
    pub fn parse(text: &str, file: &str) -> Result<Self, StudyError> {
        // (1-based line number, text) of the lines that hold the header and the data
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l))
            .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| StudyError::data(file, None, None, "empty (no header row)"))?
            .1
            .split(',')
            .map(|h| h.trim().to_string())
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        let mut row_lines = Vec::new();
        for (line_no, line) in lines {
            row_lines.push(line_no);
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                let reason = format!("{} cells, the header has {}", cells.len(), header.len());
                return Err(StudyError::data(file, Some(line_no), None, reason));
            }
            for (c, col) in columns.iter_mut().enumerate() {
                let cell = cells[c].trim();
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => col.push(v),
                    _ => {
                        let reason = format!("`{cell}` is not a finite number");
                        return Err(StudyError::data(file, Some(line_no), Some(&header[c]), reason));
                    }
                }
            }
        }
        Ok(Self { file: file.into(), header, columns, lines: row_lines })
    }

    /// The file's name, as given to [`DataTable::parse`].
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The file's line (1-based) of data row `row` (0-based).
    pub fn line(&self, row: usize) -> Option<usize> {
        self.lines.get(row).copied()
    }

    /// The values of a column that must not be negative (an SD, a force magnitude).
    ///
    /// # Errors
    /// A missing column, or a negative value, naming the file, line and column.
    pub fn non_negative_column(&self, name: &str) -> Result<&[f64], StudyError> {
        let values = self.column(name)?;
        match values.iter().position(|v| *v < 0.0) {
            None => Ok(values),
            Some(k) => {
                let reason = format!("{} is negative (the column must not be)", values[k]);
                Err(StudyError::data(&self.file, self.line(k), Some(name), reason))
            }
        }
    }

    /// The values of a column.
    ///
    /// # Errors
    /// A missing column, naming the file.
    pub fn column(&self, name: &str) -> Result<&[f64], StudyError> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|c| self.columns[c].as_slice())
            .ok_or_else(|| StudyError::data(&self.file, None, Some(name), "missing column"))
    }
}

impl GaitData {
    /// Parse the CSV text.
    ///
    /// # Errors
    /// A missing column or a value that is not a number, naming the file and row.
    pub fn parse(text: &str, file: &str) -> Result<Self, StudyError> {
        let table = DataTable::parse(text, file)?;
        let fraction = cycle_fraction(&table)?;
        let joints = ["hip_flexion", "knee_angle", "ankle_angle"];
        let side = |s: &str| -> Result<Vec<&[f64]>, StudyError> {
            joints.iter().map(|j| table.column(&format!("{j}_{s}_angle_mean_rad"))).collect()
        };
        let right = side("r")?;
        let angles = match side("l") {
            Ok(left) => (0..fraction.len())
                .map(|k| std::array::from_fn(|j| if j < 3 { right[j][k] } else { left[j - 3][k] }))
                .collect(),
            // right leg only (the P01 files): the left leg is the right half a cycle later
            Err(_) => {
                let r = Self {
                    fraction: fraction.clone(),
                    angles: (0..fraction.len()).map(|k| std::array::from_fn(|j| right[j % 3][k])).collect(),
                };
                fraction
                    .iter()
                    .map(|&f| {
                        let (now, later) = (r.angles_at(f), r.angles_at(f + 0.5));
                        std::array::from_fn(|j| if j < 3 { now[j] } else { later[j - 3] })
                    })
                    .collect()
            }
        };
        Ok(Self { fraction, angles })
    }

    /// The six joint angles at cycle fraction `f` (period 1, linear interpolation; past
    /// the last row the curve closes onto the first row one cycle later).
    pub fn angles_at(&self, f: f64) -> [f64; 6] {
        let (i, j, w) = cycle_interpolation(&self.fraction, f);
        std::array::from_fn(|c| (1.0 - w) * self.angles[i][c] + w * self.angles[j][c])
    }
}

/// The `fraction` column of a data file over one cycle.
///
/// # Errors
/// A missing column, or fractions that do not increase within one cycle.
pub(crate) fn cycle_fraction(table: &DataTable) -> Result<Vec<f64>, StudyError> {
    let fraction = table.column("fraction")?.to_vec();
    if fraction.len() < 2
        || fraction.windows(2).any(|w| w[1] <= w[0])
        || fraction[fraction.len() - 1] >= fraction[0] + 1.0
    {
        let reason = "must increase over at least two rows within one cycle";
        return Err(StudyError::data(&table.file, None, Some("fraction"), reason));
    }
    Ok(fraction)
}

/// Rows i, j and weight w such that a periodic (period 1) curve sampled at `fraction` is
/// (1 − w)·row i + w·row j at the cycle fraction `f`; past the last row it closes onto
/// the first one a cycle later.
pub(crate) fn cycle_interpolation(fraction: &[f64], f: f64) -> (usize, usize, f64) {
    let n = fraction.len();
    let f0 = fraction[0];
    let x = f0 + (f - f0).rem_euclid(1.0);
    let k = fraction.partition_point(|&v| v <= x);
    let (i, j, xi, xj) =
        if k >= n { (n - 1, 0, fraction[n - 1], f0 + 1.0) } else { (k - 1, k, fraction[k - 1], fraction[k]) };
    (i, j, (x - xi) / (xj - xi))
}

/// Measured joint moments for the figures (Dorschky et al. 2019, participant 1).
pub const DORSCHKY_WALKING_CSV: &str = include_str!("../../../data/dorschky2019_P01_walking.csv");
