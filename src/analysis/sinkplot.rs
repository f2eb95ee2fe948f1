//! Sink masses and accretion rates from a sink file — ours or Phantom's `<prefix>NN.sink`, or
//! the per-sink `<prefix>Sink<iiii>N<NN>.ev` files — against Shu's 0.975 c_s³/G: M(t) per sink
//! and in total, and Ṁ from least-squares lines through M(t) in consecutive windows after each
//! sink's formation (analysis::accretion::windowed_rates).

use super::accretion::{mass_history, shu_rate, windowed_rates};
use crate::error::{Error, Result};
use crate::plot::{PALETTE, Series, linear};
use crate::units::{AU, SOLARM, Units, YEAR};
use std::path::{Path, PathBuf};

/// One sink's samples: its index (from 1), times and masses in code units.
pub type History = (usize, Vec<f64>, Vec<f64>);

/// Sink histories: per sink, the (time, mass) samples.
pub fn histories(path: &Path) -> Result<Vec<History>> {
    let mut out = Vec::new();
    if path.is_file() {
        let rows = crate::io::sinkfile::read(path)?;
        let mut ids: Vec<usize> = rows.iter().map(|r| r.0).collect();
        ids.sort_unstable();
        ids.dedup();
        for id in ids {
            let (t, m) = mass_history(&rows, id);
            out.push((id + 1, t, m));
        }
    } else {
        for (k, f) in per_sink_files(path)?.iter().enumerate() {
            let rows = crate::io::sinkfile::read(f)?;
            let (t, m) = mass_history(&rows, 0);
            out.push((k + 1, t, m));
        }
    }
    if out.iter().all(|(_, t, _)| t.is_empty()) {
        return Err(Error::Input(format!("{}: no sink rows", path.display())));
    }
    Ok(out)
}

/// `<prefix>Sink*.ev` beside a prefix, in name order (sink 1, 2, …); a clear error when none.
fn per_sink_files(prefix: &Path) -> Result<Vec<PathBuf>> {
    let dir = prefix
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = prefix
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with(&format!("{stem}Sink")) && n.ends_with(".ev")
            })
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::Input(format!(
            "{}: neither a sink file nor the prefix of {}Sink*.ev files",
            prefix.display(),
            stem
        )));
    }
    Ok(files)
}

pub struct SinkOpts {
    /// Width of the rate windows [yr].
    pub window_yr: f64,
    /// A dump of the run, for its units and c_s (else au, M☉, G = 1 and `temperature`, `mu`).
    pub dump: Option<PathBuf>,
    pub temperature: f64,
    pub mu: f64,
    /// Another run's sink file (e.g. the non-turbulent lab run beside a cluster): its total
    /// mass and rate drawn on the same figures.
    pub compare: Option<PathBuf>,
    /// Time axes from each run's first sink formation.
    pub since_formation: bool,
}

/// Colours of the ten most massive sinks (the rest are drawn in grey, unlabelled).
const TEN: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (127, 127, 127),
];
const GREY: (u8, u8, u8) = (190, 190, 190);

/// The total mass of all sinks on the union of their sample times (each sink's last mass
/// carried forward), in code units.
fn total_history(sinks: &[History]) -> (Vec<f64>, Vec<f64>) {
    let mut times: Vec<f64> = sinks.iter().flat_map(|s| s.1.iter().copied()).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let m = times
        .iter()
        .map(|&t| {
            sinks
                .iter()
                .map(|(_, ts, ms)| match ts.partition_point(|&x| x <= t) {
                    0 => 0.0,
                    k => ms[k - 1],
                })
                .sum()
        })
        .collect();
    (times, m)
}

/// Units of the figures: code time and mass to yr and M☉, and the time origin (code units).
#[derive(Clone, Copy)]
struct Axes {
    yr: f64,
    msun: f64,
    shift: f64,
}

/// One history as the two figures draw it: M(t) [kyr, M☉] and the windowed rates at the
/// windows' middles [kyr, M☉/yr].
fn curves(
    (t, m): (&[f64], &[f64]),
    rates: &[(f64, f64, f64)],
    ax: Axes,
    (mass_label, rate_label): (String, String),
    color: (u8, u8, u8),
) -> (Series, Series) {
    let kyr = |t: f64| (t - ax.shift) * ax.yr / 1e3;
    (
        Series {
            label: mass_label,
            points: t
                .iter()
                .zip(m)
                .map(|(&t, &m)| (kyr(t), m * ax.msun))
                .collect(),
            color,
            line: true,
        },
        Series {
            label: rate_label,
            points: rates
                .iter()
                .map(|(a, b, r)| (kyr(0.5 * (a + b)), r * ax.msun / ax.yr))
                .collect(),
            color,
            line: true,
        },
    )
}

/// The CSV rows of one history's windowed rates, tagged (a sink id, `total`, `compare`).
fn csv_rows(csv: &mut String, tag: &str, rates: &[(f64, f64, f64)], ax: Axes, shu: f64) {
    for (a, b, r) in rates {
        let r = r * ax.msun / ax.yr;
        *csv += &format!(
            "{tag},{:e},{:e},{r:e},{:e}\n",
            a * ax.yr,
            b * ax.yr,
            r / shu
        );
    }
}

/// Write `<out>_mass.png`, `<out>_rate.png`, `<out>.csv`; returns the lines to print.
pub fn run(path: &Path, o: &SinkOpts, out: &Path) -> Result<Vec<String>> {
    if o.window_yr.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(Error::Input(format!(
            "plot sinks: --window must be a positive number of years, not {}",
            o.window_yr
        )));
    }
    let sinks = histories(path)?;
    let mut lines = Vec::new();
    let (units, cs_cgs) = match &o.dump {
        Some(d) => {
            let st = crate::io::snapshot::read_state(d)?;
            // the isothermal (low-density) sound speed: c_s² = polyk for ieos 1 and 8
            let cs = st.eos.polyk().sqrt() * st.units.unit_velocity();
            lines.push(format!(
                "units and c_s = {:.4e} cm/s from {}",
                cs,
                d.display()
            ));
            (st.units, cs)
        }
        None => {
            let cs = crate::units::sound_speed_cgs(o.temperature, o.mu);
            lines.push(format!(
                "no --dump: code units taken as au, Msun, G = 1; c_s = {cs:.4e} cm/s from T = {} K, mu = {}",
                o.temperature, o.mu
            ));
            (Units::with_g_one(AU, SOLARM), cs)
        }
    };
    let yr = units.utime / YEAR;
    let msun = units.umass / SOLARM;
    let shu = shu_rate(cs_cgs, crate::units::GG) / SOLARM * YEAR;
    lines.push(format!("Shu 0.975 c_s^3/G = {shu:.4e} Msun/yr"));
    let mut csv = String::from("sink,t0_yr,t1_yr,mdot_msun_per_yr,ratio_to_shu\n");
    let (mut mass_series, mut rate_series) = (Vec::new(), Vec::new());
    let (tt, mt) = total_history(&sinks);
    // times from the first formation (--since-formation: runs of different clocks side by side)
    let shift = if o.since_formation { tt[0] } else { 0.0 };
    let tlabel = if o.since_formation {
        "t - t(first sink) [kyr]"
    } else {
        "t [kyr]"
    };
    let ax = Axes { yr, msun, shift };
    // the ten most massive sinks in colour and in the legend, the others grey
    let mut order: Vec<usize> = (0..sinks.len()).collect();
    let last = |k: usize| sinks[k].2.last().copied().unwrap_or(0.0);
    order.sort_by(|&a, &b| last(b).total_cmp(&last(a)).then(a.cmp(&b)));
    let mut rank = vec![usize::MAX; sinks.len()];
    for (r, &k) in order.iter().enumerate() {
        rank[k] = r;
    }
    let many = sinks.len() > TEN.len();
    for (k, (id, t, m)) in sinks.iter().enumerate() {
        if t.is_empty() {
            continue;
        }
        let (color, labelled) = if many {
            (
                TEN.get(rank[k]).copied().unwrap_or(GREY),
                rank[k] < TEN.len(),
            )
        } else {
            (PALETTE[k % PALETTE.len()], true)
        };
        let label = if labelled {
            format!("sink {id}")
        } else {
            String::new()
        };
        let (t0, tn) = (t[0], *t.last().unwrap());
        let rates = windowed_rates(t, m, t0, o.window_yr / yr);
        let mut vals: Vec<f64> = rates.iter().map(|r| r.2 * msun / yr).collect();
        csv_rows(&mut csv, &id.to_string(), &rates, ax, shu);
        vals.sort_by(f64::total_cmp);
        let mean = if tn > t0 {
            (m.last().unwrap() - m[0]) / (tn - t0) * msun / yr
        } else {
            f64::NAN
        };
        let median = vals.get(vals.len() / 2).copied().unwrap_or(f64::NAN);
        lines.push(format!(
            "sink {id}: formed t = {:.1} yr at {:.4e} Msun; at t = {:.1} yr {:.4e} Msun; \
             mean dM/dt {mean:.4e} Msun/yr ({:.2} x Shu); median of {} windows of {} yr {median:.4e} ({:.2} x Shu)",
            t0 * yr,
            m[0] * msun,
            tn * yr,
            m.last().unwrap() * msun,
            mean / shu,
            vals.len(),
            o.window_yr,
            median / shu
        ));
        let (ms, rs) = curves((t, m), &rates, ax, (label.clone(), label), color);
        mass_series.push(ms);
        rate_series.push(rs);
    }
    if sinks.len() > 1 {
        // the total, its rate in the same windows from the first formation
        let rates = windowed_rates(&tt, &mt, tt[0], o.window_yr / yr);
        csv_rows(&mut csv, "total", &rates, ax, shu);
        let labels = (format!("total ({} sinks)", sinks.len()), "total".into());
        let (ms, rs) = curves((&tt, &mt), &rates, ax, labels, (0, 0, 0));
        mass_series.push(ms);
        rate_series.push(rs);
    }
    if let Some(c) = &o.compare {
        // another run (same units assumed): its total mass and rate
        let other = histories(c)?;
        let (tc, mc) = total_history(&other);
        let axc = Axes {
            shift: if o.since_formation { tc[0] } else { 0.0 },
            ..ax
        };
        let name = c.file_name().map_or_else(
            || c.display().to_string(),
            |n| n.to_string_lossy().to_string(),
        );
        let rates = windowed_rates(&tc, &mc, tc[0], o.window_yr / yr);
        csv_rows(&mut csv, "compare", &rates, ax, shu);
        let labels = (
            format!("{name}: total ({} sinks)", other.len()),
            format!("{name}: total"),
        );
        let (ms, rs) = curves((&tc, &mc), &rates, axc, labels, (0, 110, 110));
        mass_series.push(ms);
        rate_series.push(rs);
        lines.push(format!(
            "compared with {}: {} sinks, {:.4e} Msun at t = {:.1} yr",
            c.display(),
            other.len(),
            mc.last().copied().unwrap_or(0.0) * msun,
            tc.last().copied().unwrap_or(0.0) * yr
        ));
    }
    let (ta, tb) = rate_series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    if ta <= tb {
        rate_series.push(Series {
            label: format!("Shu 0.975 c_s³/G = {shu:.3e} M☉/yr"),
            points: vec![(ta, shu), (tb, shu)],
            color: (120, 120, 120),
            line: true,
        });
    }
    let csv_path = out.with_extension("csv");
    let mpng = PathBuf::from(format!("{}_mass.png", out.display()));
    let rpng = PathBuf::from(format!("{}_rate.png", out.display()));
    crate::io::atomic::write(&csv_path, csv.as_bytes())?;
    linear(&mpng, "sink masses", tlabel, "M [M☉]", &mass_series)?;
    if rate_series.len() > 1 {
        linear(
            &rpng,
            &format!("accretion rates ({} yr windows)", o.window_yr),
            tlabel,
            "dM/dt [M☉/yr]",
            &rate_series,
        )?;
        lines.push(format!("wrote {}", rpng.display()));
    } else {
        lines.push(format!(
            "no rate plot: no sink lives longer than one {} yr window",
            o.window_yr
        ));
    }
    lines.push(format!("wrote {}", mpng.display()));
    lines.push(format!("wrote {}", csv_path.display()));
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic .sink file with M(t) = M0 + Ṁ t gives back Ṁ, per sink, with the per-sink
    /// id column of the .sink layout.
    #[test]
    fn synthetic_sink_file() {
        let dir = std::env::temp_dir().join(format!("sph-sinkplot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("x01.sink");
        let mut text = String::from("# header\n");
        for k in 0..400 {
            let t = 10.0 * k as f64;
            for id in 1..=2 {
                let mut row = [0.0; 20];
                row[0] = t;
                row[4] = 0.01 * id as f64 + 1e-6 * id as f64 * t;
                row[18] = id as f64;
                text += &row
                    .iter()
                    .map(|x| format!("{x:.10e}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                text.push('\n');
            }
        }
        std::fs::write(&f, text).unwrap();
        // the per-sink .ev layout (no sink-id column), found from the prefix
        for id in 1..=2 {
            let mut t = String::from("# [01 time] ...\n");
            for k in 0..400 {
                let mut row = [0.0; 18];
                row[0] = 10.0 * k as f64;
                row[4] = 0.01 * id as f64 + 1e-6 * id as f64 * row[0];
                t += &row.map(|x| format!("{x:.10e}")).join(" ");
                t.push('\n');
            }
            std::fs::write(dir.join(format!("xSink000{id}N01.ev")), t).unwrap();
        }
        let per = histories(&dir.join("x")).unwrap();
        assert_eq!(per.len(), 2);
        assert_eq!(per[1].0, 2);
        assert!((per[1].2[10] - (0.02 + 2e-6 * 100.0)).abs() < 1e-12);
        assert!(histories(&dir.join("nosuch")).is_err());
        let h = histories(&f).unwrap();
        assert_eq!(h.len(), 2);
        for (id, t, m) in &h {
            let r = windowed_rates(t, m, t[0], 500.0);
            assert!(r.len() >= 7);
            for (_, _, s) in r {
                assert!((s / (1e-6 * *id as f64) - 1.0).abs() < 1e-9, "{s}");
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
