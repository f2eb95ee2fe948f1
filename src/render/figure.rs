//! The column-density figure: the map on a log colour scale with a colour bar, axes in au, sinks
//! as circles and optional velocity arrows, drawn with plotters.

use super::column::Map;
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::Path;

/// A perceptually ordered dark-to-bright ramp (black, purple, red, orange, pale yellow), by
/// linear interpolation between these stops.
const STOPS: [(f64, (u8, u8, u8)); 6] = [
    (0.0, (0, 0, 4)),
    (0.2, (50, 10, 94)),
    (0.4, (120, 28, 109)),
    (0.6, (200, 55, 80)),
    (0.8, (249, 140, 10)),
    (1.0, (252, 255, 164)),
];

/// The colour of f ∈ [0, 1] (clamped).
pub fn colour(f: f64) -> (u8, u8, u8) {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if f <= b {
            let t = (f - a) / (b - a);
            let mix = |x: u8, y: u8| (x as f64 + t * (y as f64 - x as f64)).round() as u8;
            return (mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    STOPS[STOPS.len() - 1].1
}

/// What the figure shows besides the map.
pub struct Decor<'a> {
    pub title: String,
    /// Map units to g/cm² and axis units (code length to au).
    pub to_cgs: f64,
    pub to_au: f64,
    /// log₁₀ Σ limits [g/cm²].
    pub vmin: f64,
    pub vmax: f64,
    /// Projected sink positions (code units).
    pub sinks: &'a [(f64, f64)],
    /// Arrows: (x, y, vx, vy) in code units, and the label of their scale.
    pub arrows: &'a [(f64, f64, f64, f64)],
    pub arrow_label: String,
    pub axis_names: (&'a str, &'a str),
}

/// Draw the map to `path` (PNG, 900 × 760).
pub fn draw(path: &Path, map: &Map, d: &Decor<'_>) -> Result<()> {
    let err = |e: String| Error::Run(format!("{}: plotting failed: {e}", path.display()));
    let text = crate::plot::font_ok();
    crate::plot::check_dir(path)?;
    let root = BitMapBackend::new(path, (900, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (left, right) = root.split_horizontally(760);
    let (x0, x1) = (
        map.x0 * d.to_au,
        (map.x0 + map.nx as f64 * map.dx) * d.to_au,
    );
    let (y0, y1) = (
        map.y0 * d.to_au,
        (map.y0 + map.ny as f64 * map.dy) * d.to_au,
    );
    let mut b = ChartBuilder::on(&left);
    b.margin(15).x_label_area_size(50).y_label_area_size(70);
    if text {
        b.caption(&d.title, ("sans-serif", 20));
    }
    let mut chart = b
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    let mut mesh = chart.configure_mesh();
    mesh.disable_mesh();
    if text {
        mesh.x_desc(format!("{} [au]", d.axis_names.0))
            .x_label_formatter(&crate::plot::tick)
            .y_label_formatter(&crate::plot::tick)
            .y_desc(format!("{} [au]", d.axis_names.1))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| err(e.to_string()))?;
    // the map resampled (nearest pixel) to the plotting area
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let mut buf = vec![0u8; (pw * ph * 3) as usize];
    for r in 0..ph as usize {
        let iy = ((ph as usize - 1 - r) * map.ny / ph as usize).min(map.ny - 1);
        for c in 0..pw as usize {
            let ix = (c * map.nx / pw as usize).min(map.nx - 1);
            let v = map.data[iy * map.nx + ix] * d.to_cgs;
            let f = if v > 0.0 {
                (v.log10() - d.vmin) / (d.vmax - d.vmin)
            } else {
                0.0
            };
            let (cr, cg, cb) = colour(f);
            let o = (r * pw as usize + c) * 3;
            buf[o..o + 3].copy_from_slice(&[cr, cg, cb]);
        }
    }
    let img =
        BitMapElement::<_, plotters::backend::RGBPixel>::with_owned_buffer((x0, y1), (pw, ph), buf)
            .ok_or_else(|| err("image buffer of the wrong size".into()))?;
    chart
        .draw_series(std::iter::once(img))
        .map_err(|e| err(e.to_string()))?;
    // velocity arrows: a line and a short head
    let cyan = RGBColor(120, 220, 255);
    for &(x, y, vx, vy) in d.arrows {
        let (xa, ya) = (x * d.to_au, y * d.to_au);
        let (xb, yb) = ((x + vx) * d.to_au, (y + vy) * d.to_au);
        let (hx, hy) = (0.3 * (xa - xb), 0.3 * (ya - yb));
        let head = [
            (xb + hx * 0.94 - hy * 0.34, yb + hy * 0.94 + hx * 0.34),
            (xb, yb),
            (xb + hx * 0.94 + hy * 0.34, yb + hy * 0.94 - hx * 0.34),
        ];
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(xa, ya), (xb, yb)],
                cyan.stroke_width(1),
            )))
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                head.to_vec(),
                cyan.stroke_width(1),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    if !d.arrows.is_empty() && text {
        chart
            .draw_series(std::iter::once(Text::new(
                d.arrow_label.clone(),
                (x0 + 0.03 * (x1 - x0), y0 + 0.04 * (y1 - y0)),
                ("sans-serif", 15).into_font().color(&cyan),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    // sinks: open circles
    let green = RGBColor(60, 255, 120);
    chart
        .draw_series(
            d.sinks
                .iter()
                .map(|&(x, y)| Circle::new((x * d.to_au, y * d.to_au), 7, green.stroke_width(2))),
        )
        .map_err(|e| err(e.to_string()))?;
    // colour bar: log10 Σ [g/cm²]
    let mut cb = ChartBuilder::on(&right);
    cb.margin_top(45)
        .margin_bottom(65)
        .margin_right(60)
        .y_label_area_size(0)
        .right_y_label_area_size(50);
    let mut bar = cb
        .build_cartesian_2d(0.0..1.0, d.vmin..d.vmax)
        .map_err(|e| err(e.to_string()))?
        .set_secondary_coord(0.0..1.0, d.vmin..d.vmax);
    let n = 200;
    let step = (d.vmax - d.vmin) / n as f64;
    bar.draw_series((0..n).map(|k| {
        let v = d.vmin + k as f64 * step;
        let (r, g, b) = colour((k as f64 + 0.5) / n as f64);
        Rectangle::new([(0.0, v), (1.0, v + step)], RGBColor(r, g, b).filled())
    }))
    .map_err(|e| err(e.to_string()))?;
    if text {
        bar.configure_secondary_axes()
            .y_desc("log₁₀ Σ [g/cm²]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
