//! `sph plot imf`: the sinks' mass function from dumps or sink files (ours or Phantom's), as
//! dN/dlog₁₀M with Poisson errors against the Salpeter, Kroupa and Chabrier IMFs
//! (analysis::imf), with the median and the peak marked; CSV and PNG.

use super::imf::{ALL, Histogram, Imf, fit};
use super::sinkplot::histories;
use crate::error::{Error, Result};
use crate::plot::{Bar, PALETTE, Series, loglog_bars};
use crate::units::SOLARM;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Salpeter's IMF is normalised to the objects above this mass [M☉].
const SALPETER_FROM: f64 = 0.5;

pub struct ImfOpts {
    /// A dump of the run, for the mass unit of sink files (else M☉: code units au, M☉, G = 1).
    pub dump: Option<PathBuf>,
    /// Lower end of the high-mass slope fit [M☉] (default: 3× the peak).
    pub tail_from: Option<f64>,
}

/// The sink masses [M☉] in one file: the sinks of a dump (ours or Phantom's), or the last mass
/// of each sink in a sink file or in a prefix's per-sink `.ev` files.
pub fn sink_masses(path: &Path, umass_msun: f64) -> Result<Vec<f64>> {
    let dump_err = match crate::io::snapshot::read_state(path) {
        Ok(st) => {
            let u = st.units.umass / SOLARM;
            return Ok(st.sinks.iter().map(|s| s.mass * u).collect());
        }
        Err(e) => e,
    };
    match histories(path) {
        Ok(h) => Ok(h
            .iter()
            .filter_map(|(_, _, m)| m.last().map(|m| m * umass_msun))
            .collect()),
        Err(sink_err) => Err(Error::Input(format!(
            "{}: neither a dump nor a sink file (as a dump: {dump_err}; as sinks: {sink_err})",
            path.display()
        ))),
    }
}

/// Write `<out>.csv` and `<out>.png`; returns the lines to print.
pub fn run(paths: &[PathBuf], o: &ImfOpts, out: &Path) -> Result<Vec<String>> {
    if paths.is_empty() {
        return Err(Error::Input(
            "plot imf: give at least one dump or sink file".into(),
        ));
    }
    let umass = match &o.dump {
        Some(d) => crate::io::snapshot::read_state(d)?.units.umass / SOLARM,
        None => 1.0,
    };
    let mut masses = Vec::new();
    for p in paths {
        masses.extend(sink_masses(p, umass)?.into_iter().filter(|&m| m > 0.0));
    }
    if masses.is_empty() {
        return Err(Error::Input(format!(
            "{}: no sinks with mass",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let n = masses.len();
    let h = Histogram::of(&masses);
    let f = fit(&masses, o.tail_from);
    let (lo, hi) = (h.edges[0], h.edges[h.edges.len() - 1]);
    // each IMF scaled to hold the n objects over the binned range; Salpeter's power law, which
    // he fitted from 0.4 to 10 Msun and which diverges below, to the objects above 0.5 Msun
    // (while there are any)
    let above = masses.iter().filter(|&&m| m >= SALPETER_FROM).count();
    let norm: Vec<f64> = ALL
        .iter()
        .map(|&imf| {
            if imf == Imf::Salpeter && above > 0 && SALPETER_FROM.log10() < hi {
                above as f64 / imf.integral(SALPETER_FROM.log10().max(lo), hi)
            } else {
                n as f64 / imf.integral(lo, hi)
            }
        })
        .collect();

    let mut lines = vec![format!("{n} sinks from {} file(s)", paths.len())];
    lines.push(format!("median mass {:.4e} Msun", f.median));
    let peak_txt = match f.peak {
        Some((p, e)) => format!("{p:.4e} Msun ± {e:.3} dex (mode of dN/dlog M, bootstrap error)"),
        None => "- (fewer than 3 objects)".into(),
    };
    lines.push(format!("peak {peak_txt}"));
    let slope_txt = match f.slope {
        Some((g, e, k)) => format!(
            "Gamma = {g:.3} ± {e:.3} above {:.4e} Msun ({k} objects; Salpeter -1.35)",
            f.tail_from
        ),
        None => format!("- (fewer than 5 objects above {:.4e} Msun)", f.tail_from),
    };
    lines.push(format!("high-mass slope of dN/dlog M: {slope_txt}"));

    let mut csv = String::new();
    for l in &lines {
        let _ = writeln!(csv, "# {l}");
    }
    csv += "m_lo_msun,m_hi_msun,m_centre_msun,count,dn_dlogm,error";
    for imf in ALL {
        let _ = write!(csv, ",{}", imf.key());
    }
    csv += "\n";
    for (k, (x, y, e)) in h.points().into_iter().enumerate() {
        let _ = write!(
            csv,
            "{:.6e},{:.6e},{x:.6e},{},{y:.6e},{e:.6e}",
            10f64.powf(h.edges[k]),
            10f64.powf(h.edges[k + 1]),
            h.counts[k]
        );
        for (imf, a) in ALL.iter().zip(&norm) {
            let _ = write!(csv, ",{:.6e}", a * imf.dn_dlogm(x));
        }
        csv += "\n";
    }
    let csv_path = PathBuf::from(format!("{}.csv", out.display()));
    crate::io::atomic::write(&csv_path, csv.as_bytes())?;

    // the figure: the binned sinks with their errors, the four IMFs, median and peak
    let pts = h.points();
    let ymax = pts.iter().map(|p| p.1 + p.2).fold(0.0, f64::max);
    let ymin = pts
        .iter()
        .filter(|p| p.1 > 0.0)
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .min(ymax / 30.0);
    let black = (0, 0, 0);
    let mut series = vec![Series {
        label: format!("sinks (N = {n})"),
        points: pts
            .iter()
            .filter(|p| p.1 > 0.0)
            .map(|p| (p.0, p.1))
            .collect(),
        color: black,
        line: false,
    }];
    let bars: Vec<Bar> = pts
        .iter()
        .filter(|p| p.1 > 0.0)
        .map(|p| Bar {
            x: p.0,
            lo: p.1 - p.2,
            hi: p.1 + p.2,
            color: black,
        })
        .collect();
    let g = 200;
    for (k, (imf, a)) in ALL.iter().zip(&norm).enumerate() {
        series.push(Series {
            label: if *imf == Imf::Salpeter && above > 0 {
                format!("{} (to N above {SALPETER_FROM} Msun)", imf.name())
            } else {
                imf.name().into()
            },
            points: (0..=g)
                .map(|j| {
                    let m = 10f64.powf(lo + (hi - lo) * j as f64 / g as f64);
                    (m, a * imf.dn_dlogm(m))
                })
                // (inside the data's range: Salpeter's power law climbs far above it below the
                // peak)
                .filter(|p| p.1 >= 0.3 * ymin && p.1 <= 3.0 * ymax)
                .collect(),
            color: PALETTE[k],
            line: true,
        });
    }
    let vline = |m: f64| vec![(m, 0.5 * ymin), (m, 1.5 * ymax)];
    series.push(Series {
        label: format!("median {:.3} Msun", f.median),
        points: vline(f.median),
        color: PALETTE[4],
        line: true,
    });
    if let Some((p, _)) = f.peak {
        series.push(Series {
            label: format!("peak {p:.3} Msun"),
            points: vline(p),
            color: PALETTE[5],
            line: true,
        });
    }
    let png = PathBuf::from(format!("{}.png", out.display()));
    loglog_bars(
        &png,
        &format!("Sink mass function ({n} objects)"),
        "M [Msun]",
        "dN / dlog10 M",
        &series,
        &bars,
    )?;
    lines.push(format!(
        "wrote {} and {}",
        csv_path.display(),
        png.display()
    ));
    Ok(lines)
}
