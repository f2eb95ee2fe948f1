//! `sph plot render`: column-density images of dumps (column.rs: the map; figure.rs: the PNG).

pub mod column;
pub mod figure;

use crate::error::{Error, Result};
use crate::state::State;
use std::path::{Path, PathBuf};

pub struct RenderOpts {
    /// Projection: the two axes shown, e.g. (0, 1) for x–y.
    pub axes: (usize, usize),
    pub npix: usize,
    /// Centre and width of the view [au] (default: the gas's centre of mass and extent).
    pub centre: Option<(f64, f64)>,
    pub width: Option<f64>,
    /// Colour-bar limits, log₁₀ Σ [g/cm²] (default: the first frame's maximum and 4 decades).
    pub vmin: Option<f64>,
    pub vmax: Option<f64>,
    pub vectors: bool,
    pub movie: Option<PathBuf>,
}

/// The map of one dump on the view (x0, y0, width), code units.
pub fn map_of(st: &State, o: &RenderOpts, (x0, y0, w): (f64, f64, f64)) -> column::Map {
    let p = &st.parts;
    let (a, b) = o.axes;
    let px: Vec<f64> = p.pos.iter().map(|r| r[a]).collect();
    let py: Vec<f64> = p.pos.iter().map(|r| r[b]).collect();
    let m: Vec<f64> = (0..p.len()).map(|i| p.mass(i)).collect();
    let d = w / o.npix as f64;
    column::column_density(&px, &py, &m, &p.h, (x0, y0), (d, d), (o.npix, o.npix))
}

/// The default view: centre of mass of the gas and twice its largest projected distance.
fn view(st: &State, o: &RenderOpts) -> Result<(f64, f64, f64)> {
    let p = &st.parts;
    let au = crate::units::AU / st.units.udist;
    let (a, b) = o.axes;
    let live: Vec<usize> = (0..p.len()).filter(|&i| p.h[i] > 0.0).collect();
    if live.is_empty() {
        return Err(Error::Input(
            "plot render: the dump has no gas to draw".into(),
        ));
    }
    let (c0, c1) = match o.centre {
        Some((x, y)) => (x * au, y * au),
        None => {
            let mt: f64 = live.iter().map(|&i| p.mass(i)).sum();
            (
                live.iter().map(|&i| p.mass(i) * p.pos[i][a]).sum::<f64>() / mt,
                live.iter().map(|&i| p.mass(i) * p.pos[i][b]).sum::<f64>() / mt,
            )
        }
    };
    let w = match o.width {
        Some(w) => w * au,
        None => {
            2.0 * live
                .iter()
                .map(|&i| (p.pos[i][a] - c0).abs().max((p.pos[i][b] - c1).abs()))
                .fold(0.0, f64::max)
        }
    };
    if w.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(Error::Input("plot render: the view has no width".into()));
    }
    Ok((c0 - 0.5 * w, c1 - 0.5 * w, w))
}

/// Mass-weighted mean projected velocity on a 20 × 20 grid over the view, scaled so that the
/// longest arrow is 0.9 of a cell; returns the arrows and the longest speed in km/s.
fn arrows(
    st: &State,
    o: &RenderOpts,
    (x0, y0, w): (f64, f64, f64),
) -> (Vec<(f64, f64, f64, f64)>, f64) {
    const NG: usize = 20;
    let p = &st.parts;
    let (a, b) = o.axes;
    let mut acc = vec![(0.0, 0.0, 0.0); NG * NG];
    let cell = w / NG as f64;
    for i in 0..p.len() {
        if p.h[i] <= 0.0 {
            continue;
        }
        let (gx, gy) = ((p.pos[i][a] - x0) / cell, (p.pos[i][b] - y0) / cell);
        if gx < 0.0 || gy < 0.0 || gx >= NG as f64 || gy >= NG as f64 {
            continue;
        }
        let k = gy as usize * NG + gx as usize;
        let m = p.mass(i);
        acc[k].0 += m;
        acc[k].1 += m * p.vel[i][a];
        acc[k].2 += m * p.vel[i][b];
    }
    let vmax = acc
        .iter()
        .filter(|c| c.0 > 0.0)
        .map(|c| (c.1 / c.0).hypot(c.2 / c.0))
        .fold(0.0, f64::max);
    if vmax <= 0.0 {
        return (Vec::new(), 0.0);
    }
    let s = 0.9 * cell / vmax;
    let out = (0..NG * NG)
        .filter(|&k| acc[k].0 > 0.0)
        .map(|k| {
            let (cx, cy) = (
                x0 + ((k % NG) as f64 + 0.5) * cell,
                y0 + ((k / NG) as f64 + 0.5) * cell,
            );
            let (vx, vy) = (acc[k].1 / acc[k].0, acc[k].2 / acc[k].0);
            (cx - 0.5 * s * vx, cy - 0.5 * s * vy, s * vx, s * vy)
        })
        .collect();
    (out, vmax * st.units.unit_velocity() / 1e5)
}

/// Render each dump: `<out>.png` (one dump) or `<out>_0000.png` … with a CSV of each map
/// (Σ in g/cm², rows from the lowest y); the view and colour limits of the first dump hold for
/// all, so that frames join into a movie.
pub fn run(dumps: &[PathBuf], o: &RenderOpts, out: &Path) -> Result<Vec<String>> {
    if dumps.is_empty() {
        return Err(Error::Input(
            "usage: sph plot render DUMP... [--out PREFIX]".into(),
        ));
    }
    let names = ["x", "y", "z"];
    let mut lines = Vec::new();
    let mut fixed: Option<((f64, f64, f64), f64, f64)> = None;
    let mut frames = Vec::new();
    for (k, d) in dumps.iter().enumerate() {
        let st = crate::io::snapshot::read_state(d)?;
        let to_cgs = st.units.umass / (st.units.udist * st.units.udist);
        let to_au = st.units.udist / crate::units::AU;
        let t = std::time::Instant::now();
        let v = match fixed {
            Some((v, _, _)) => v,
            None => view(&st, o)?,
        };
        let map = map_of(&st, o, v);
        let secs = t.elapsed().as_secs_f64();
        let (lo, hi) = match fixed {
            Some((_, lo, hi)) => (lo, hi),
            None => {
                let max = map.data.iter().cloned().fold(0.0, f64::max) * to_cgs;
                if max <= 0.0 {
                    return Err(Error::Input(format!(
                        "{}: nothing in the view",
                        d.display()
                    )));
                }
                let hi = o.vmax.unwrap_or(max.log10());
                let lo = o.vmin.unwrap_or(hi - 4.0);
                if lo >= hi {
                    return Err(Error::Input(format!(
                        "plot render: --vmin ({lo}) must be below --vmax ({hi})"
                    )));
                }
                (lo, hi)
            }
        };
        fixed = Some((v, lo, hi));
        let (aw, al) = if o.vectors {
            let (a, vmax) = arrows(&st, o, v);
            (a, format!("v (longest {vmax:.3} km/s)"))
        } else {
            (Vec::new(), String::new())
        };
        let sinks: Vec<(f64, f64)> = st
            .sinks
            .iter()
            .filter(|s| s.mass > 0.0)
            .map(|s| (s.pos[o.axes.0], s.pos[o.axes.1]))
            .collect();
        let stem = if dumps.len() == 1 {
            out.to_path_buf()
        } else {
            PathBuf::from(format!("{}_{k:04}", out.display()))
        };
        let png = stem.with_extension("png");
        let csv = stem.with_extension("csv");
        let yr = st.units.utime / crate::units::YEAR;
        figure::draw(
            &png,
            &map,
            &figure::Decor {
                title: format!(
                    "{}: column density, t = {:.4} kyr",
                    d.file_name()
                        .map_or_else(String::new, |s| s.to_string_lossy().into()),
                    st.time * yr / 1e3
                ),
                to_cgs,
                to_au,
                vmin: lo,
                vmax: hi,
                sinks: &sinks,
                arrows: &aw,
                arrow_label: al,
                axis_names: (names[o.axes.0], names[o.axes.1]),
            },
        )?;
        let mut text = format!(
            "# column density [g/cm^2], {} x {} pixels, x0 = {:e} au, y0 = {:e} au, pixel = {:e} au; rows from the lowest y\n",
            map.nx,
            map.ny,
            map.x0 * to_au,
            map.y0 * to_au,
            map.dx * to_au
        );
        for r in map.data.chunks(map.nx) {
            let row: Vec<String> = r.iter().map(|v| format!("{:.6e}", v * to_cgs)).collect();
            text += &row.join(",");
            text.push('\n');
        }
        crate::io::atomic::write(&csv, text.as_bytes())?;
        let mass: f64 = map.data.iter().sum::<f64>() * map.dx * map.dy;
        lines.push(format!(
            "{}: {} particles on {}^2 pixels in {:.2} s; mass in the map {:.6e} (code units); wrote {}",
            d.display(),
            st.parts.len(),
            o.npix,
            secs,
            mass,
            png.display()
        ));
        frames.push(png);
    }
    if let Some(movie) = &o.movie {
        lines.push(make_movie(out, frames.len(), movie)?);
    }
    Ok(lines)
}

/// Join the frames with ffmpeg (a clear message when it is not installed).
fn make_movie(out: &Path, n: usize, movie: &Path) -> Result<String> {
    if std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_err()
    {
        return Err(Error::Input(format!(
            "--movie {}: ffmpeg is not installed (the frames are written; install ffmpeg, e.g. apt install ffmpeg)",
            movie.display()
        )));
    }
    let pattern = if n == 1 {
        out.with_extension("png").display().to_string()
    } else {
        format!("{}_%04d.png", out.display())
    };
    let st = std::process::Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            "5",
            "-i",
        ])
        .arg(&pattern)
        .args([
            "-vf",
            "scale=trunc(iw/2)*2:trunc(ih/2)*2",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(movie)
        .status()
        .map_err(|e| Error::io(movie, e))?;
    if !st.success() {
        return Err(Error::Run(format!(
            "--movie {}: ffmpeg failed ({st})",
            movie.display()
        )));
    }
    Ok(format!("wrote {}", movie.display()))
}
