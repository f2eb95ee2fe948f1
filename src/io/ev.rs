//! The `.ev` file of global quantities in Phantom's layout (phantom-formats.md §4): one header
//! line of bracketed, numbered labels, then one line of `1pe18.10` values per write.

use super::fortran_fmt::es;
use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The header line for these labels: `#` then ` [NN label(11)]  ` per column.
pub fn header(labels: &[&str]) -> String {
    let mut s = String::from("#");
    for (j, l) in labels.iter().enumerate() {
        s.push_str(&format!(" [{:02} {:>11}]  ", j + 1, l));
    }
    s
}

/// One data line: values as `1pe18.10` joined by one space.
pub fn row(values: &[f64]) -> String {
    values
        .iter()
        .map(|&v| es(v, 18, 10))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Appends lines to an `.ev` file; each line goes out in one write so that a crash leaves only
/// whole lines.
pub struct EvWriter {
    path: PathBuf,
    file: std::fs::File,
    ncols: usize,
}

impl EvWriter {
    /// Create (truncate) the file and write its header.
    pub fn create(path: &Path, labels: &[&str]) -> Result<Self> {
        let mut file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        file.write_all(format!("{}\n", header(labels)).as_bytes())
            .map_err(|e| Error::io(path, e))?;
        Ok(EvWriter {
            path: path.to_path_buf(),
            file,
            ncols: labels.len(),
        })
    }
    pub fn write(&mut self, values: &[f64]) -> Result<()> {
        debug_assert_eq!(values.len(), self.ncols);
        let line = format!("{}\n", row(values));
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// A parsed `.ev` file: labels and rows (also reads Phantom's).
pub struct EvTable {
    pub labels: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl EvTable {
    /// The column with this label (as in the header, e.g. "rho max"), if there is one.
    pub fn column(&self, label: &str) -> Option<Vec<f64>> {
        let k = self.labels.iter().position(|l| l == label)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

pub fn read(path: &Path) -> Result<EvTable> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut labels = Vec::new();
    let mut rows = Vec::new();
    for (i, l) in text.lines().enumerate() {
        if l.starts_with('#') {
            labels = l
                .split('[')
                .skip(1)
                .map(|f| {
                    let f = f.split(']').next().unwrap_or("");
                    f.get(3..).unwrap_or("").trim().to_string()
                })
                .collect();
        } else if !l.trim().is_empty() {
            let vals: std::result::Result<Vec<f64>, _> =
                l.split_whitespace().map(|x| x.parse::<f64>()).collect();
            rows.push(vals.map_err(|_| Error::parse(path, i + 1, "non-numeric value in .ev row"))?);
        }
    }
    Ok(EvTable { labels, rows })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn header_layout() {
        let h = header(&["time", "rho max"]);
        assert_eq!(h, "# [01        time]   [02     rho max]  ");
        assert_eq!(h.len(), 1 + 19 * 2);
    }
}
