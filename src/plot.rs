//! Figures as PNG: log–log and linear line/point plots with axes, labels and a legend, drawn with
//! plotters' bitmap backend. Text needs a TrueType font: the first of a few common system fonts
//! (DejaVu Sans, Liberation Sans), or the file named by `SPH_FONT`.

use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// One plotted series.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: (u8, u8, u8),
    /// Join the points with a line (else markers only).
    pub line: bool,
}

/// A vertical error bar from `lo` to `hi` at `x`.
pub struct Bar {
    pub x: f64,
    pub lo: f64,
    pub hi: f64,
    pub color: (u8, u8, u8),
}

/// Series colours, in order (one per dump, sink or column).
pub const PALETTE: [(u8, u8, u8); 6] = [
    (200, 30, 30),
    (30, 30, 200),
    (30, 150, 30),
    (160, 90, 20),
    (130, 30, 160),
    (20, 140, 160),
];

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Register a font once; false when none is found (the plot is then drawn without text).
pub(crate) fn font_ok() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let env = std::env::var("SPH_FONT").ok();
        let paths = env
            .iter()
            .map(String::as_str)
            .chain(FONT_PATHS.iter().copied());
        for p in paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        eprintln!("warning: no TrueType font found (set SPH_FONT); plots are drawn without text");
        false
    })
}

/// A log–log plot of the series to `path` (PNG, 900 × 650).
pub fn loglog(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<()> {
    loglog_bars(path, title, xlabel, ylabel, series, &[])
}

/// [`loglog`] with vertical error bars (a bar's lower end at or below 0 is drawn to the
/// bottom of the plot).
pub fn loglog_bars(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    bars: &[Bar],
) -> Result<()> {
    // drawn on linear axes of log₁₀ x and log₁₀ y, labelled at whole decades: plotters' own
    // log axes leave out the ticks of ranges far below 1 (e.g. densities of 1e-24 g/cm³)
    let logged: Vec<Series> = series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            points: s
                .points
                .iter()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .map(|p| (p.0.log10(), p.1.log10()))
                .collect(),
            color: s.color,
            line: s.line,
        })
        .collect();
    let fin = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (x0, x1, y0, y1) = bounds(path, &logged, fin)?;
    let pad = |a: f64, b: f64| {
        let d = (b - a).max(0.2);
        (a - 0.04 * d, b + 0.04 * d)
    };
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let bars: Vec<Bar> = bars
        .iter()
        .filter(|b| b.x > 0.0 && b.hi > 0.0)
        .map(|b| Bar {
            x: b.x.log10(),
            lo: if b.lo > 0.0 { b.lo.log10().max(y0) } else { y0 },
            hi: b.hi.log10(),
            color: b.color,
        })
        .collect();
    // an axis under about a decade long would get no label at all: then every tick is labelled
    let narrow = (x1 - x0).min(y1 - y0) < 1.2;
    let every = |v: &f64| tick(&sig2(10f64.powf(*v)));
    draw(
        path,
        (title, xlabel, ylabel),
        (&logged, &bars),
        fin,
        (x0..x1, y0..y1),
        &|v: &f64| if narrow { every(v) } else { decade(v) },
    )
}

/// Two significant digits.
fn sig2(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = 10f64.powi(x.abs().log10().floor() as i32 - 1);
    (x / e).round() * e
}

/// The label of a log₁₀ axis position: the value at whole decades, nothing in between.
fn decade(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        tick(&10f64.powi(v.round() as i32))
    } else {
        String::new()
    }
}

/// A plot with linear axes of the series to `path` (PNG, 900 × 650).
pub fn linear(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<()> {
    let fin = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (x0, x1, y0, y1) = bounds(path, series, fin)?;
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-12 * a.abs().max(1.0));
        (a - 0.05 * d, b + 0.05 * d)
    };
    let (x0, x1) = pad(x0, x1);
    let (y0, y1) = pad(y0.min(0.0), y1);
    draw(
        path,
        (title, xlabel, ylabel),
        (series, &[]),
        fin,
        (x0..x1, y0..y1),
        &tick,
    )
}

/// Tick labels that stay short at any magnitude: plain numbers from 0.001 to 10⁵, otherwise
/// the shortest e-format that tells neighbouring ticks apart (1e-13, 2.5e-6).
pub(crate) fn tick(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        return s.to_string();
    }
    for d in 0..4 {
        let s = format!("{v:.d$e}");
        if (s.parse::<f64>().unwrap_or(f64::NAN) / v - 1.0).abs() < 1e-6 || d == 3 {
            return s;
        }
    }
    format!("{v:e}")
}

fn bounds(
    path: &Path,
    series: &[Series],
    keep: impl Fn(&(f64, f64)) -> bool,
) -> Result<(f64, f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|p| keep(p))
        .collect();
    if pts.is_empty() {
        return Err(Error::Input(format!("{}: nothing to plot", path.display())));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    Ok((x0, x1, y0, y1))
}

/// A clear error before drawing when the PNG's directory does not exist (the plotting backend
/// would only say "No such file or directory" after drawing).
pub(crate) fn check_dir(path: &Path) -> Result<()> {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() && !d.is_dir() => Err(Error::Input(format!(
            "{}: the directory {} does not exist",
            path.display(),
            d.display()
        ))),
        _ => Ok(()),
    }
}

fn draw(
    path: &Path,
    (title, xlabel, ylabel): (&str, &str, &str),
    (series, bars): (&[Series], &[Bar]),
    keep: impl Fn(&(f64, f64)) -> bool,
    (xr, yr): (std::ops::Range<f64>, std::ops::Range<f64>),
    label: &dyn Fn(&f64) -> String,
) -> Result<()> {
    check_dir(path)?;
    let text = font_ok();
    let err = |e: String| Error::Run(format!("{}: plotting failed: {e}", path.display()));
    let root = BitMapBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut b = ChartBuilder::on(&root);
    b.margin(20).x_label_area_size(55).y_label_area_size(80);
    if text {
        b.caption(title, ("sans-serif", 24));
    }
    let mut chart = b
        .build_cartesian_2d(xr, yr)
        .map_err(|e| err(e.to_string()))?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc(xlabel)
            .y_desc(ylabel)
            .x_labels(12)
            .y_labels(12)
            .x_label_formatter(label)
            .y_label_formatter(label)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18));
    } else {
        mesh.disable_x_mesh()
            .disable_y_mesh()
            .x_labels(0)
            .y_labels(0);
    }
    mesh.draw().map_err(|e| err(e.to_string()))?;
    for b in bars {
        let c = RGBColor(b.color.0, b.color.1, b.color.2);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(b.x, b.lo), (b.x, b.hi)],
                c.stroke_width(2),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    for s in series {
        let c = RGBColor(s.color.0, s.color.1, s.color.2);
        let data: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| keep(p)).collect();
        if s.line {
            chart
                .draw_series(LineSeries::new(data.clone(), c.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?;
        }
        // long time series are lines only: markers on thousands of points hide the curve
        let marked: &[(f64, f64)] = if s.line && data.len() > 60 {
            &[]
        } else {
            &data
        };
        let ann = chart
            .draw_series(marked.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(|e| err(e.to_string()))?;
        if text && !s.label.is_empty() {
            ann.label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
