//! Per-sink text output in Phantom's layout (phantom-formats.md §5): with sink creation on, one
//! `<log stem>.sink` file for all sinks (a note line, then the header); otherwise one
//! `<prefix>Sink<iiii>N<NN>.ev` file per sink. Lines go out whole, one write each.

use crate::error::{Error, Result};
use crate::io::ev::header;
use crate::io::fortran_fmt::es;
use crate::particles::{Sink, V3};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Phantom's first line of a `.sink` file.
pub const NOTE: &str = "To extract one file per sink: make sinks; ./phantomsinks ";

pub const LABELS: [&str; 20] = [
    "time", "x", "y", "z", "mass", "vx", "vy", "vz", "spinx", "spiny", "spinz", "macc", "fx", "fy",
    "fz", "fssx", "fssy", "fssz", "sink ID", "nptmass",
];

/// One data line: 18 reals as `1pe18.9`, then (single-file layout) two `I18` integers.
pub fn line(t: f64, s: &Sink, acc: V3, fss: V3, id: Option<(usize, usize)>) -> String {
    let v = [
        t,
        s.pos[0],
        s.pos[1],
        s.pos[2],
        s.mass,
        s.vel[0],
        s.vel[1],
        s.vel[2],
        s.spin[0],
        s.spin[1],
        s.spin[2],
        s.maccreted,
        acc[0],
        acc[1],
        acc[2],
        fss[0],
        fss[1],
        fss[2],
    ];
    let mut out: Vec<String> = v.iter().map(|&x| es(x, 18, 9)).collect();
    if let Some((k, n)) = id {
        out.push(format!("{k:>18}"));
        out.push(format!("{n:>18}"));
    }
    out.join(" ")
}

/// The sink output of one run (one log number).
pub struct SinkOutput {
    single: bool,
    /// `<log stem>.sink` (single) or the directory + prefix + log number (per sink).
    single_path: PathBuf,
    dir: PathBuf,
    prefix: String,
    lognum: String,
    single_file: Option<std::fs::File>,
    per_sink: Vec<std::fs::File>,
}

impl SinkOutput {
    /// `logfile` is the `.in`'s (e.g. `iso01.log`); `prefix` the dump prefix.
    pub fn new(dir: &Path, logfile: &str, prefix: &str, create_sinks: bool) -> SinkOutput {
        let (stem, lognum) = super::naming::log_number(logfile);
        SinkOutput {
            single: create_sinks,
            single_path: dir.join(format!("{stem}.sink")),
            dir: dir.to_path_buf(),
            prefix: prefix.to_string(),
            lognum: if lognum.is_empty() {
                "01".into()
            } else {
                lognum.to_string()
            },
            single_file: None,
            per_sink: Vec::new(),
        }
    }

    pub fn path_of_sink(&self, k: usize) -> PathBuf {
        self.dir.join(format!(
            "{}Sink{:04}N{}.ev",
            self.prefix,
            k + 1,
            self.lognum
        ))
    }

    pub fn single_path(&self) -> &Path {
        &self.single_path
    }

    /// Write one line per live sink at time `t`.
    pub fn write(&mut self, t: f64, sinks: &[Sink], acc: &[V3], fss: &[V3]) -> Result<()> {
        if sinks.is_empty() {
            return Ok(());
        }
        let get = |v: &[V3], k: usize| v.get(k).copied().unwrap_or_else(V3::zeros);
        if self.single {
            if self.single_file.is_none() {
                let p = &self.single_path;
                let mut f = std::fs::File::create(p).map_err(|e| Error::io(p, e))?;
                let head = format!("{NOTE}\n{}\n", header(&LABELS));
                f.write_all(head.as_bytes()).map_err(|e| Error::io(p, e))?;
                self.single_file = Some(f);
            }
            let mut text = String::new();
            for (k, s) in sinks.iter().enumerate() {
                if s.mass > 0.0 {
                    text += &line(t, s, get(acc, k), get(fss, k), Some((k + 1, sinks.len())));
                    text.push('\n');
                }
            }
            let p = self.single_path.clone();
            self.single_file
                .as_mut()
                .unwrap()
                .write_all(text.as_bytes())
                .map_err(|e| Error::io(&p, e))?;
        } else {
            while self.per_sink.len() < sinks.len() {
                let p = self.path_of_sink(self.per_sink.len());
                let mut f = std::fs::File::create(&p).map_err(|e| Error::io(&p, e))?;
                f.write_all(format!("{}\n", header(&LABELS[..18])).as_bytes())
                    .map_err(|e| Error::io(&p, e))?;
                self.per_sink.push(f);
            }
            for (k, s) in sinks.iter().enumerate() {
                if s.mass > 0.0 {
                    let l = format!("{}\n", line(t, s, get(acc, k), get(fss, k), None));
                    let p = self.path_of_sink(k);
                    self.per_sink[k]
                        .write_all(l.as_bytes())
                        .map_err(|e| Error::io(&p, e))?;
                }
            }
        }
        Ok(())
    }
}

/// Read a `.sink` file or a per-sink `.ev` file: rows of (time, sink index (0-based), columns).
pub fn read(path: &Path) -> Result<Vec<(usize, Vec<f64>)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut rows = Vec::new();
    for (ln, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') || t.starts_with("To extract") {
            continue;
        }
        let v: std::result::Result<Vec<f64>, _> =
            t.split_whitespace().map(|x| x.parse::<f64>()).collect();
        let v = v.map_err(|_| Error::parse(path, ln + 1, "expected a row of numbers"))?;
        let id = if v.len() >= 20 { v[18] as usize - 1 } else { 0 };
        rows.push((id, v));
    }
    Ok(rows)
}
