//! Columns of `.ev` files (ours or Phantom's, several files of one run joined in order) against
//! time or any other column.

use crate::error::{Error, Result};
use crate::plot::{PALETTE, Series, linear, loglog};
use std::path::{Path, PathBuf};

pub struct EvOpts {
    pub y: Vec<String>,
    pub x: String,
    pub log: bool,
}

/// Index of the column named `name` (as in the header, case and spaces ignored).
fn column(labels: &[String], name: &str, file: &Path) -> Result<usize> {
    let norm = |s: &str| s.to_lowercase().replace([' ', '_'], "");
    labels
        .iter()
        .position(|l| norm(l) == norm(name))
        .ok_or_else(|| {
            Error::Input(format!(
                "{}: no column '{name}' (the columns are: {})",
                file.display(),
                labels.join(", ")
            ))
        })
}

/// Write `<out>.csv` and `<out>.png`; returns the lines to print.
pub fn run(files: &[PathBuf], o: &EvOpts, out: &Path) -> Result<Vec<String>> {
    if files.is_empty() || o.y.is_empty() {
        return Err(Error::Input(
            "plot ev: give one or more .ev files and --y with at least one column".into(),
        ));
    }
    let mut labels: Vec<String> = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for f in files {
        let t = crate::io::ev::read(f)?;
        if labels.is_empty() {
            labels = t.labels;
        } else if t.labels != labels {
            return Err(Error::Input(format!(
                "{}: its columns differ from those of {}",
                f.display(),
                files[0].display()
            )));
        }
        rows.extend(t.rows);
    }
    let xi = column(&labels, &o.x, &files[0])?;
    let yi: Vec<usize> =
        o.y.iter()
            .map(|y| column(&labels, y, &files[0]))
            .collect::<Result<_>>()?;
    let mut csv = labels[xi].clone();
    for &k in &yi {
        csv += &format!(",{}", labels[k]);
    }
    csv.push('\n');
    for r in &rows {
        csv += &format!("{:e}", r.get(xi).copied().unwrap_or(f64::NAN));
        for &k in &yi {
            csv += &format!(",{:e}", r.get(k).copied().unwrap_or(f64::NAN));
        }
        csv.push('\n');
    }
    let series: Vec<Series> = yi
        .iter()
        .enumerate()
        .map(|(s, &k)| Series {
            label: labels[k].clone(),
            points: rows
                .iter()
                .filter_map(|r| Some((*r.get(xi)?, *r.get(k)?)))
                .collect(),
            color: PALETTE[s % PALETTE.len()],
            line: true,
        })
        .collect();
    let csv_path = out.with_extension("csv");
    let png_path = out.with_extension("png");
    crate::io::atomic::write(&csv_path, csv.as_bytes())?;
    let title = format!("{} ({} rows)", files[0].display(), rows.len());
    let ylab = "value [code units]";
    if o.log {
        loglog(&png_path, &title, &labels[xi], ylab, &series)?;
    } else {
        linear(&png_path, &title, &labels[xi], ylab, &series)?;
    }
    Ok(vec![
        format!("wrote {}", csv_path.display()),
        format!("wrote {}", png_path.display()),
    ])
}
